//! The loss curves of a training run as a PNG (`OUT/losses.png`), so a run can be judged at a
//! glance without a plotting tool: one panel per loss that is non-zero somewhere, each a
//! running mean over 1 % of the run on its own scale, with the iteration axis shared.
use crate::GanError;
use crate::train::StepLosses;

const W: usize = 720;
const PANEL_H: usize = 120;
const MARGIN: usize = 8;

type Rgb = [u8; 3];

/// One loss to draw: name, colour, value.
type Series = (&'static str, Rgb, fn(&StepLosses) -> f32);

/// The losses to draw.
fn series() -> [Series; 5] {
    [
        ("paired", [30, 110, 200], |l| l.paired),
        ("nce_x", [40, 160, 60], |l| l.nce_x),
        ("nce_y", [120, 190, 60], |l| l.nce_y),
        ("g_gan", [210, 90, 30], |l| l.g_gan),
        ("d", [150, 60, 160], |l| l.d),
    ]
}

/// Running mean over a window of `k` values (shorter at the start).
fn smooth(v: &[f32], k: usize) -> Vec<f32> {
    let k = k.max(1);
    let mut out = Vec::with_capacity(v.len());
    let mut sum = 0.0f64;
    for (i, &x) in v.iter().enumerate() {
        sum += x as f64;
        if i >= k {
            sum -= v[i - k] as f64;
        }
        out.push((sum / (i + 1).min(k) as f64) as f32);
    }
    out
}

fn line(px: &mut [u8], a: (i64, i64), b: (i64, i64), c: Rgb, h: usize) {
    ogm::line_cells(a, b, |x, y| {
        if x >= 0 && y >= 0 && (x as usize) < W && (y as usize) < h {
            let i = 3 * (y as usize * W + x as usize);
            px[i..i + 3].copy_from_slice(&c);
        }
    });
}

/// The PNG of `losses` (in iteration order). Panels are stacked top to bottom in the order
/// paired, nce_x, nce_y, g_gan, d; each spans its series' min..max, framed in grey, the
/// iteration axis left to right over the whole log. Returns the names drawn, in order.
pub fn loss_curve_png(losses: &[StepLosses]) -> Result<(Vec<u8>, Vec<&'static str>), GanError> {
    let drawn: Vec<_> = series()
        .into_iter()
        .filter(|(_, _, f)| losses.iter().any(|l| f(l) != 0.0 && f(l).is_finite()))
        .collect();
    let h = (drawn.len().max(1)) * PANEL_H;
    let mut px = vec![255u8; W * h * 3];
    let (first, last) = match (losses.first(), losses.last()) {
        (Some(a), Some(b)) => (a.iter as f64, (b.iter as f64).max(a.iter as f64 + 1.0)),
        _ => (0.0, 1.0),
    };
    let k = losses.len() / 100;
    for (p, (_, colour, f)) in drawn.iter().enumerate() {
        let top = p * PANEL_H + MARGIN;
        let bottom = (p + 1) * PANEL_H - MARGIN;
        let (l, r) = (MARGIN as i64, (W - MARGIN) as i64);
        let grey = [190, 190, 190];
        for (a, b) in [
            ((l, top), (r, top)),
            ((l, bottom), (r, bottom)),
            ((l, top), (l, bottom)),
            ((r, top), (r, bottom)),
        ] {
            line(&mut px, (a.0, a.1 as i64), (b.0, b.1 as i64), grey, h);
        }
        let v: Vec<f32> = losses.iter().map(f).collect();
        let v = smooth(&v, k);
        let (lo, hi) = v
            .iter()
            .filter(|x| x.is_finite())
            .fold((f32::INFINITY, f32::NEG_INFINITY), |(a, b), &x| {
                (a.min(x), b.max(x))
            });
        let span = (hi - lo).max(1e-12);
        let at = |i: usize, y: f32| {
            let t = (losses[i].iter as f64 - first) / (last - first);
            let x = l as f64 + t * (r - l) as f64;
            let yy = bottom as f64 - ((y - lo) / span) as f64 * (bottom - top) as f64;
            (x.round() as i64, yy.round() as i64)
        };
        for i in 1..v.len() {
            if v[i - 1].is_finite() && v[i].is_finite() {
                line(&mut px, at(i - 1, v[i - 1]), at(i, v[i]), *colour, h);
            }
        }
    }
    let mut out = Vec::new();
    use image::ImageEncoder;
    image::codecs::png::PngEncoder::new(&mut out)
        .write_image(&px, W as u32, h as u32, image::ExtendedColorType::Rgb8)
        .map_err(|e| GanError::Image {
            path: "losses.png".into(),
            msg: e.to_string(),
        })?;
    Ok((out, drawn.iter().map(|(n, _, _)| *n).collect()))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn draws_one_panel_per_logged_loss() {
        let losses: Vec<StepLosses> = (1..=200)
            .map(|i| StepLosses {
                iter: i,
                paired: 1.0 / i as f32,
                nce_x: if i > 100 { 2.0 } else { 0.0 },
                ..StepLosses::default()
            })
            .collect();
        let (png, names) = loss_curve_png(&losses).unwrap();
        assert_eq!(names, ["paired", "nce_x"]);
        let img = image::load_from_memory(&png).unwrap().to_rgb8();
        assert_eq!(
            (img.width() as usize, img.height() as usize),
            (W, 2 * PANEL_H)
        );
        // The falling paired curve starts high at the left and ends low at the right.
        let blue = |x: u32| (0..PANEL_H as u32).find(|&y| img.get_pixel(x, y).0 == [30, 110, 200]);
        let (start, end) = (blue(MARGIN as u32 + 1), blue((W - MARGIN - 2) as u32));
        assert!(start.unwrap() < end.unwrap(), "{start:?} {end:?}");
        assert_eq!(smooth(&[1.0, 3.0, 5.0], 2), vec![1.0, 2.0, 4.0]);
    }
}
