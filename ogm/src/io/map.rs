//! Loading and saving map_server maps: YAML + image → `OccupancyGrid` values and back.
use std::fmt;
use std::path::{Path, PathBuf};
use std::str::FromStr;

use image::ExtendedColorType;

use super::pixels::{self, Pixels};
use super::{MapIoError, write_atomic, yaml};
use crate::{Cell, Grid, GridMeta, Pose2, ProbGrid, Thresholds, TrinaryGrid};

/// How pixel values become occupancy values (map_server's `mode` key).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash)]
pub enum MapMode {
    /// `occ > occupied_thresh → 100`, `occ < free_thresh → 0`, else −1.
    #[default]
    Trinary,
    /// As trinary at the ends, `rint((occ − free)/(occupied − free)·100)` in between; a pixel
    /// that is not fully opaque is −1.
    Scale,
    /// `round(shade·255)` if in 0..=100, else −1.
    Raw,
}

impl fmt::Display for MapMode {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(match self {
            MapMode::Trinary => "trinary",
            MapMode::Scale => "scale",
            MapMode::Raw => "raw",
        })
    }
}

impl FromStr for MapMode {
    type Err = String;

    /// Case-insensitive, as Nav2's `map_mode_from_string`.
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        match s.trim().to_ascii_lowercase().as_str() {
            "trinary" => Ok(MapMode::Trinary),
            "scale" => Ok(MapMode::Scale),
            "raw" => Ok(MapMode::Raw),
            _ => Err(format!(
                "unknown map mode {s:?}; expected trinary, scale or raw"
            )),
        }
    }
}

/// What a map_server YAML says besides the image name.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct MapParams {
    /// Metres per cell.
    pub resolution: f64,
    /// Pose of the bottom-left corner of cell (0, 0).
    pub origin: Pose2,
    pub negate: bool,
    pub thresholds: Thresholds,
    pub mode: MapMode,
}

impl MapParams {
    /// map_server's fallbacks: origin (0, 0, 0), negate 0, thresholds 0.65 / 0.196, trinary.
    pub fn new(resolution: f64) -> Self {
        MapParams {
            resolution,
            origin: Pose2::default(),
            negate: false,
            thresholds: Thresholds::default(),
            mode: MapMode::Trinary,
        }
    }
}

/// A loaded map: geometry, how it was interpreted, and the `nav_msgs/OccupancyGrid` values.
#[derive(Clone, Debug)]
pub struct MapFile {
    /// The YAML it came from (`None` for [`load_image_as_map`]).
    pub yaml_path: Option<PathBuf>,
    pub image_path: PathBuf,
    pub meta: GridMeta,
    pub mode: MapMode,
    pub negate: bool,
    pub thresholds: Thresholds,
    /// −1 unknown, 0..=100 occupancy, row 0 at the bottom, exactly as Nav2's map_server fills
    /// `OccupancyGrid.data`.
    pub occupancy: Grid<i8>,
    /// The per-pixel `occ` that the mode thresholds (`negate ? shade : 1 − shade`, alpha averaged
    /// in for trinary), before classification; NaN where scale mode sees a non-opaque pixel. This
    /// is the exact (8-bit) inverse of [`save_prob_map`].
    pub image_occ: ProbGrid,
}

impl MapFile {
    /// Trinary classes. Trinary and raw modes: −1 → Unknown, 0 → Free, 100 → Occupied, values in
    /// between (raw) → Unknown. Scale mode: the image's `occ` against the thresholds (as Nav2's
    /// end classes; a value that merely rounds to 0 or 100 stays Unknown), transparent → Unknown.
    pub fn to_trinary(&self) -> TrinaryGrid {
        if self.mode == MapMode::Scale {
            return self.image_occ.to_trinary(&self.thresholds);
        }
        self.occupancy.map(|&v| match v {
            0 => Cell::Free,
            100 => Cell::Occupied,
            _ => Cell::Unknown,
        })
    }

    /// `OccupancyGrid` value / 100, NaN for −1 (what a ROS consumer of the grid sees).
    pub fn to_prob(&self) -> ProbGrid {
        self.occupancy.map(|&v| {
            if v < 0 {
                f32::NAN
            } else {
                f32::from(v) / 100.0
            }
        })
    }

    /// Number of (unknown, free, occupied) cells of [`MapFile::to_trinary`].
    pub fn counts(&self) -> (usize, usize, usize) {
        self.to_trinary().counts()
    }
}

/// The largest map YAML read (map_server files are a few hundred bytes).
const MAX_YAML_BYTES: u64 = 1 << 20;

fn read(path: &Path) -> Result<Vec<u8>, MapIoError> {
    std::fs::read(path).map_err(|e| MapIoError::io("cannot read", path, e))
}

/// Read a YAML, at most [`MAX_YAML_BYTES`] (a device such as /dev/zero ends there).
fn read_yaml(path: &Path) -> Result<Vec<u8>, MapIoError> {
    use std::io::Read as _;
    let f = std::fs::File::open(path).map_err(|e| MapIoError::io("cannot read", path, e))?;
    let mut bytes = Vec::new();
    f.take(MAX_YAML_BYTES + 1)
        .read_to_end(&mut bytes)
        .map_err(|e| MapIoError::io("cannot read", path, e))?;
    if bytes.len() as u64 > MAX_YAML_BYTES {
        return Err(MapIoError::invalid(
            path,
            format!("longer than {MAX_YAML_BYTES} bytes; not a map_server YAML"),
        ));
    }
    Ok(bytes)
}

/// Load a map_server YAML and its image as Nav2 does.
pub fn load_map(yaml_path: impl AsRef<Path>) -> Result<MapFile, MapIoError> {
    let yaml_path = yaml_path.as_ref();
    let bytes = read_yaml(yaml_path)?;
    let text = String::from_utf8(bytes).map_err(|e| MapIoError::YamlSyntax {
        path: yaml_path.to_path_buf(),
        message: format!("not UTF-8 text (byte {})", e.utf8_error().valid_up_to()),
    })?;
    let y = yaml::parse(yaml_path, &text)?;
    if !y.image.is_file() {
        let why = if y.image.exists() {
            "is not a regular file"
        } else {
            "does not exist"
        };
        return Err(MapIoError::MissingImage {
            yaml: yaml_path.to_path_buf(),
            image: y.image,
            why,
        });
    }
    let mut map = load_image_as_map(&y.image, &y.params).map_err(|e| match e {
        MapIoError::Image { path, problem } => MapIoError::Image {
            problem: format!("{problem} (the image of {})", yaml_path.display()),
            path,
        },
        other => other,
    })?;
    map.yaml_path = Some(yaml_path.to_path_buf());
    Ok(map)
}

/// Load an image with parameters given in code, for maps shipped without a YAML (e.g.
/// `willow-full.pgm` at 0.1 m/px: `load_image_as_map(p, &MapParams::new(0.1))`).
pub fn load_image_as_map(
    image_path: impl AsRef<Path>,
    params: &MapParams,
) -> Result<MapFile, MapIoError> {
    let image_path = image_path.as_ref();
    check_params(image_path, params)?;
    let px = pixels::decode(image_path, &read(image_path)?)?;
    let meta = GridMeta::new(px.width, px.height, params.resolution, params.origin);
    let (occupancy, image_occ) = interpret(&px, params);
    let occupancy = Grid::from_vec(meta, occupancy).ok_or_else(|| {
        MapIoError::image(image_path, "decoded pixel count does not match its size")
    })?;
    let image_occ = Grid::from_vec(meta, image_occ).ok_or_else(|| {
        MapIoError::image(image_path, "decoded pixel count does not match its size")
    })?;
    Ok(MapFile {
        yaml_path: None,
        image_path: image_path.to_path_buf(),
        meta,
        mode: params.mode,
        negate: params.negate,
        thresholds: params.thresholds,
        occupancy,
        image_occ,
    })
}

fn check_params(path: &Path, p: &MapParams) -> Result<(), MapIoError> {
    let t = p.thresholds;
    if !(p.resolution.is_finite() && p.resolution > 0.0) {
        return Err(MapIoError::invalid(
            path,
            format!(
                "resolution must be a finite number of metres per cell > 0, not {}",
                p.resolution
            ),
        ));
    }
    if !(p.origin.x.is_finite() && p.origin.y.is_finite() && p.origin.yaw.is_finite()) {
        return Err(MapIoError::invalid(
            path,
            format!("origin must be finite, not {:?}", p.origin),
        ));
    }
    if !(0.0..=1.0).contains(&t.free) || !(0.0..=1.0).contains(&t.occupied) || t.free > t.occupied {
        return Err(MapIoError::invalid(
            path,
            format!(
                "thresholds must satisfy 0 ≤ free ({}) ≤ occupied ({}) ≤ 1",
                t.free, t.occupied
            ),
        ));
    }
    if p.mode == MapMode::Scale && t.free >= t.occupied {
        return Err(MapIoError::invalid(
            path,
            "scale mode needs free_thresh < occupied_thresh",
        ));
    }
    Ok(())
}

/// Nav2 `loadMapFromFile`, pixel by pixel, with the row flip (image top row → highest `iy`).
fn interpret(px: &Pixels, p: &MapParams) -> (Vec<i8>, Vec<f32>) {
    let (w, h) = (px.width, px.height);
    let max = f64::from(px.max);
    let (occ_t, free_t) = (p.thresholds.occupied, p.thresholds.free);
    let mut occupancy = vec![-1i8; w * h];
    let mut image_occ = vec![f32::NAN; w * h];
    for row in 0..h {
        let iy = h - 1 - row;
        for ix in 0..w {
            let [r, g, b, a] = px.data[row * w + ix];
            let mut sum = f64::from(r) + f64::from(g) + f64::from(b);
            let mut n = 3.0;
            if p.mode == MapMode::Trinary && px.has_alpha {
                // Nav2 (and ROS1) average the alpha channel in, "to preserve existing behavior".
                sum += f64::from(a);
                n = 4.0;
            }
            let shade = sum / n / max;
            let occ = if p.negate { shade } else { 1.0 - shade };
            let opaque = !px.has_alpha || a == px.max;
            let v: i8 = match p.mode {
                MapMode::Trinary => classify(occ, occ_t, free_t).unwrap_or(-1),
                MapMode::Scale if !opaque => -1,
                MapMode::Scale => classify(occ, occ_t, free_t).unwrap_or_else(|| {
                    ((occ - free_t) / (occ_t - free_t) * 100.0).round_ties_even() as i8
                }),
                MapMode::Raw => {
                    let v = (shade * 255.0).round();
                    if (0.0..=100.0).contains(&v) {
                        v as i8
                    } else {
                        -1
                    }
                }
            };
            let i = iy * w + ix;
            occupancy[i] = v;
            if p.mode != MapMode::Scale || opaque {
                image_occ[i] = occ as f32;
            }
        }
    }
    (occupancy, image_occ)
}

/// 100 above the occupied threshold, 0 below the free one (both strict, as Nav2).
fn classify(occ: f64, occ_t: f64, free_t: f64) -> Option<i8> {
    if occ_t < occ {
        Some(100)
    } else if occ < free_t {
        Some(0)
    } else {
        None
    }
}

/// How [`save_map`] and [`save_prob_map`] name and threshold their files.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct SaveOptions {
    /// The image file, relative to the YAML's folder (or absolute); its extension picks the
    /// format (`.pgm` or `.png`). Default: the YAML's stem + `.pgm` (trinary) / `.png` (scale).
    pub image: Option<PathBuf>,
    /// Thresholds written by [`save_prob_map`]. Trinary maps always write map_saver's
    /// 0.65 / 0.196, the only pair the 254/0/205 palette loads back from unchanged.
    pub prob_thresholds: Thresholds,
}

impl SaveOptions {
    /// Name the image file (relative to the YAML's folder); `.pgm` or `.png`.
    pub fn with_image(image: impl Into<PathBuf>) -> Self {
        SaveOptions {
            image: Some(image.into()),
            ..SaveOptions::default()
        }
    }
}

enum Format {
    Pgm,
    Png,
}

/// The image path relative to the YAML (as written into it) and on disk.
fn image_paths(
    yaml_path: &Path,
    opts: &SaveOptions,
    default_ext: &str,
) -> Result<(PathBuf, PathBuf, Format), MapIoError> {
    let rel = match &opts.image {
        Some(p) => p.clone(),
        None => {
            let stem = yaml_path
                .file_stem()
                .ok_or_else(|| MapIoError::invalid(yaml_path, "not a file path"))?;
            PathBuf::from(stem).with_extension(default_ext)
        }
    };
    let ext = rel
        .extension()
        .and_then(|e| e.to_str())
        .map(str::to_ascii_lowercase);
    let format = match ext.as_deref() {
        Some("pgm") => Format::Pgm,
        Some("png") => Format::Png,
        _ => {
            return Err(MapIoError::invalid(
                &rel,
                "image file must end in .pgm or .png (the extension picks the format)",
            ));
        }
    };
    let full = if rel.is_absolute() {
        rel.clone()
    } else {
        yaml_path.parent().unwrap_or(Path::new("")).join(&rel)
    };
    Ok((rel, full, format))
}

fn check_meta(path: &Path, meta: &GridMeta) -> Result<(), MapIoError> {
    if meta.is_empty() {
        return Err(MapIoError::invalid(
            path,
            format!("cannot save an empty {}×{} map", meta.width, meta.height),
        ));
    }
    check_params(
        path,
        &MapParams::new(meta.resolution).with_origin(meta.origin),
    )
}

impl MapParams {
    fn with_origin(mut self, origin: Pose2) -> Self {
        self.origin = origin;
        self
    }
}

fn write(path: &Path, bytes: &[u8]) -> Result<(), MapIoError> {
    write_atomic(path, bytes).map_err(|e| MapIoError::io("cannot write", path, e))
}

fn write_yaml(yaml_path: &Path, image_rel: &Path, params: &MapParams) -> Result<(), MapIoError> {
    let name = image_rel.to_string_lossy().replace('\\', "/");
    write(yaml_path, yaml::render(&name, params).as_bytes())
}

/// Save a trinary map as map_saver does: image (palette free 254, occupied 0, unknown 205) first,
/// then the YAML (`mode trinary`, `negate 0`, `occupied_thresh 0.65`, `free_thresh 0.196`), each
/// atomically. Returns the image's path.
pub fn save_map(
    yaml_path: impl AsRef<Path>,
    grid: &TrinaryGrid,
    opts: &SaveOptions,
) -> Result<PathBuf, MapIoError> {
    let yaml_path = yaml_path.as_ref();
    let meta = *grid.meta();
    check_meta(yaml_path, &meta)?;
    let (rel, full, format) = image_paths(yaml_path, opts, "pgm")?;
    let grey: Vec<u8> = grid
        .rows_top_down()
        .flat_map(|row| row.iter().map(|c| c.to_pgm()))
        .collect();
    let bytes = match format {
        Format::Pgm => pixels::encode_pgm(meta.width, meta.height, meta.resolution, &grey),
        Format::Png => {
            pixels::encode_png(&full, meta.width, meta.height, ExtendedColorType::L8, &grey)?
        }
    };
    write(&full, &bytes)?;
    let params = MapParams {
        origin: meta.origin,
        ..MapParams::new(meta.resolution)
    };
    write_yaml(yaml_path, &rel, &params)?;
    Ok(full)
}

/// Save occupancy probabilities as a `mode: scale` map: grey+alpha PNG with grey
/// `round((1 − p)·255)` (p clamped to [0, 1]) and alpha 0 for NaN (unknown), then the YAML with
/// `opts.prob_thresholds`. Loading it back gives `image_occ` = p to within 1/510.
pub fn save_prob_map(
    yaml_path: impl AsRef<Path>,
    grid: &ProbGrid,
    opts: &SaveOptions,
) -> Result<PathBuf, MapIoError> {
    let yaml_path = yaml_path.as_ref();
    let meta = *grid.meta();
    check_meta(yaml_path, &meta)?;
    let params = MapParams {
        origin: meta.origin,
        thresholds: opts.prob_thresholds,
        mode: MapMode::Scale,
        ..MapParams::new(meta.resolution)
    };
    check_params(yaml_path, &params)?;
    let (rel, full, format) = image_paths(yaml_path, opts, "png")?;
    if !matches!(format, Format::Png) {
        return Err(MapIoError::invalid(
            &rel,
            "a probability map needs a .png image (PGM has no alpha channel for unknown cells)",
        ));
    }
    let mut la = Vec::with_capacity(meta.len() * 2);
    for row in grid.rows_top_down() {
        for &p in row {
            if p.is_nan() {
                la.extend_from_slice(&[128, 0]);
            } else {
                let grey = ((1.0 - f64::from(p).clamp(0.0, 1.0)) * 255.0).round() as u8;
                la.extend_from_slice(&[grey, 255]);
            }
        }
    }
    let bytes = pixels::encode_png(&full, meta.width, meta.height, ExtendedColorType::La8, &la)?;
    write(&full, &bytes)?;
    write_yaml(yaml_path, &rel, &params)?;
    Ok(full)
}
