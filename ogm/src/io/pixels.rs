//! Image decoding to one pixel model (RGBA at the file's own bit depth) and PGM/PNG encoding.
use std::path::Path;

use image::{DynamicImage, ExtendedColorType, ImageEncoder};

use super::MapIoError;

/// Decoded pixels, top row first, each `[r, g, b, a]` in `0..=max`; grey images have r = g = b.
pub(crate) struct Pixels {
    pub width: usize,
    pub height: usize,
    pub max: u16,
    pub has_alpha: bool,
    pub data: Vec<[u16; 4]>,
}

/// Decode a map image: our own reader for PGM (P2/P5, any maxval, precise truncation errors),
/// the `image` crate for everything else it knows (PNG of any colour type, PPM/PAM).
pub(crate) fn decode(path: &Path, bytes: &[u8]) -> Result<Pixels, MapIoError> {
    if bytes.starts_with(b"P2") || bytes.starts_with(b"P5") {
        return decode_pgm(path, bytes);
    }
    let img = image::load_from_memory(bytes).map_err(|e| {
        MapIoError::image(
            path,
            format!("cannot decode image (expected 8-bit PGM or PNG): {e}"),
        )
    })?;
    Ok(from_dynamic(img))
}

fn from_dynamic(img: DynamicImage) -> Pixels {
    let has_alpha = img.color().has_alpha();
    let (width, height) = (img.width() as usize, img.height() as usize);
    let eight_bit = matches!(
        img,
        DynamicImage::ImageLuma8(_)
            | DynamicImage::ImageLumaA8(_)
            | DynamicImage::ImageRgb8(_)
            | DynamicImage::ImageRgba8(_)
    );
    if eight_bit {
        let rgba = img.to_rgba8();
        let data = rgba.pixels().map(|p| p.0.map(u16::from)).collect();
        Pixels {
            width,
            height,
            max: 255,
            has_alpha,
            data,
        }
    } else {
        let rgba = img.to_rgba16();
        let data = rgba.pixels().map(|p| p.0).collect();
        Pixels {
            width,
            height,
            max: u16::MAX,
            has_alpha,
            data,
        }
    }
}

/// A byte cursor over a PNM header: whitespace and `#` comments separate tokens.
struct Header<'a> {
    bytes: &'a [u8],
    pos: usize,
}

impl Header<'_> {
    fn skip_space(&mut self) {
        while self.pos < self.bytes.len() {
            match self.bytes[self.pos] {
                b'#' => {
                    while self.pos < self.bytes.len() && self.bytes[self.pos] != b'\n' {
                        self.pos += 1;
                    }
                }
                c if c.is_ascii_whitespace() => self.pos += 1,
                _ => break,
            }
        }
    }

    fn number(&mut self) -> Option<u64> {
        self.skip_space();
        let start = self.pos;
        while self.pos < self.bytes.len() && self.bytes[self.pos].is_ascii_digit() {
            self.pos += 1;
        }
        std::str::from_utf8(&self.bytes[start..self.pos])
            .ok()?
            .parse()
            .ok()
    }
}

fn decode_pgm(path: &Path, bytes: &[u8]) -> Result<Pixels, MapIoError> {
    let ascii = bytes.starts_with(b"P2");
    let mut h = Header { bytes, pos: 2 };
    let field = |h: &mut Header<'_>, name: &str| {
        h.number().ok_or_else(|| {
            MapIoError::image(
                path,
                format!("PGM header: expected the {name} as a decimal number"),
            )
        })
    };
    let width = field(&mut h, "width")?;
    let height = field(&mut h, "height")?;
    let maxval = field(&mut h, "maximum grey value")?;
    if width == 0 || height == 0 {
        return Err(MapIoError::image(
            path,
            format!("PGM header: image is {width}×{height}; expected at least 1×1"),
        ));
    }
    if maxval == 0 || maxval > 65535 {
        return Err(MapIoError::image(
            path,
            format!("PGM header: maximum grey value {maxval}; expected 1..=65535"),
        ));
    }
    let n = width
        .checked_mul(height)
        .filter(|&n| n <= crate::MAX_CELLS as u64)
        .ok_or_else(|| {
            MapIoError::image(
                path,
                format!(
                    "PGM header: {width}×{height} is more than the limit of 2^28 = {} cells",
                    crate::MAX_CELLS
                ),
            )
        })? as usize;
    // A P2 value takes at least two bytes (a digit and a separator): checked before allocating.
    if ascii && n > bytes.len().saturating_sub(h.pos) / 2 {
        return Err(MapIoError::image(
            path,
            format!(
                "truncated P2 PGM: {width}×{height} needs {n} grey values, the file has only {} bytes after the header",
                bytes.len().saturating_sub(h.pos)
            ),
        ));
    }
    let max = maxval as u16;
    // Every pixel takes at least one byte of the file: the allocation follows the bytes present.
    let mut data = Vec::with_capacity(n.min(bytes.len()));
    if ascii {
        for i in 0..n {
            let v = h.number().ok_or_else(|| {
                MapIoError::image(path, format!("truncated or malformed P2 PGM: expected {n} grey values, pixel {i} is missing or not a number"))
            })?;
            if v > maxval {
                return Err(MapIoError::image(
                    path,
                    format!("P2 PGM: pixel {i} is {v}, above the maximum grey value {maxval}"),
                ));
            }
            data.push([v as u16, v as u16, v as u16, max]);
        }
    } else {
        // Exactly one whitespace byte separates maxval from the raster.
        let start = h.pos + 1;
        let depth = if maxval < 256 { 1 } else { 2 };
        let need = n * depth;
        let have = bytes.len().saturating_sub(start);
        if have < need {
            return Err(MapIoError::image(
                path,
                format!(
                    "truncated P5 PGM: {width}×{height} at {depth} byte(s)/pixel needs {need} bytes after the header, found {have}"
                ),
            ));
        }
        let raster = &bytes[start..start + need];
        for i in 0..n {
            let v = if depth == 1 {
                u16::from(raster[i])
            } else {
                u16::from_be_bytes([raster[2 * i], raster[2 * i + 1]])
            };
            if u64::from(v) > maxval {
                return Err(MapIoError::image(
                    path,
                    format!("P5 PGM: pixel {i} is {v}, above the maximum grey value {maxval}"),
                ));
            }
            data.push([v, v, v, max]);
        }
    }
    Ok(Pixels {
        width: width as usize,
        height: height as usize,
        max,
        has_alpha: false,
        data,
    })
}

/// An 8-bit P5 PGM with map_saver's header comment.
pub(crate) fn encode_pgm(width: usize, height: usize, resolution: f64, grey: &[u8]) -> Vec<u8> {
    let mut out = format!(
        "P5\n# CREATOR: ganslam (map_saver format) {resolution:.3} m/pix\n{width} {height}\n255\n"
    )
    .into_bytes();
    out.extend_from_slice(grey);
    out
}

/// A PNG of 8-bit grey pixels (top row first), e.g. a dataset image or a picture grid; `path`
/// names the destination in errors.
pub fn encode_grey_png(
    path: &Path,
    width: usize,
    height: usize,
    grey: &[u8],
) -> Result<Vec<u8>, MapIoError> {
    if width.checked_mul(height) != Some(grey.len()) {
        return Err(MapIoError::invalid(
            path,
            format!("{} grey values for a {width} × {height} image", grey.len()),
        ));
    }
    encode_png(path, width, height, ExtendedColorType::L8, grey)
}

/// A PNG of 8-bit grey (`L8`), grey+alpha (`La8`) or RGB (`Rgb8`) pixels.
pub(crate) fn encode_png(
    path: &Path,
    width: usize,
    height: usize,
    color: ExtendedColorType,
    data: &[u8],
) -> Result<Vec<u8>, MapIoError> {
    let mut out = Vec::new();
    let (w, h) = (
        u32::try_from(width)
            .map_err(|_| MapIoError::invalid(path, "image wider than 2^32 pixels"))?,
        u32::try_from(height)
            .map_err(|_| MapIoError::invalid(path, "image taller than 2^32 pixels"))?,
    );
    image::codecs::png::PngEncoder::new(&mut out)
        .write_image(data, w, h, color)
        .map_err(|e| MapIoError::image(path, format!("cannot encode PNG: {e}")))?;
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn p2_and_p5_decode_to_the_same_pixels() {
        let p = Path::new("x.pgm");
        let p2 = decode(p, b"P2\n# c\n3 2\n255\n0 205 254\n1 2 255\n").unwrap();
        let p5 = decode(p, b"P5 3 2 255\n\x00\xcd\xfe\x01\x02\xff").unwrap();
        assert_eq!((p2.width, p2.height, p2.max), (3, 2, 255));
        assert_eq!(p2.data, p5.data);
        assert_eq!(p2.data[1], [205, 205, 205, 255]);
    }

    #[test]
    fn truncated_p5_reports_sizes() {
        let e = decode(Path::new("t.pgm"), b"P5\n4 4\n255\n\x00\x00")
            .err()
            .unwrap()
            .to_string();
        assert!(
            e.starts_with("t.pgm: truncated P5 PGM")
                && e.contains("needs 16 bytes")
                && e.contains("found 2"),
            "{e}"
        );
        let e = decode(Path::new("t.pgm"), b"P5\n4")
            .err()
            .unwrap()
            .to_string();
        assert!(e.contains("height"), "{e}");
    }

    #[test]
    fn sixteen_bit_pgm_keeps_its_maxval() {
        let px = decode(Path::new("x.pgm"), b"P5 1 1 1000\n\x01\xf4").unwrap();
        assert_eq!((px.max, px.data[0][0]), (1000, 500));
    }
}
