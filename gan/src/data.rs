//! The `generate` dataset folder convention and the tensor image encoding.
//!
//! `DATASET/trainA/*.png` (erroneous maps), `trainB/*.png` (clean maps), `testA/`, `testB/`,
//! optional `pairedB/` (the clean map of each trainA file, same name). Images are grey PNG/PGM
//! in the map_saver palette (free 254, occupied 0, unknown 205), top row first; tensors use
//! free +1, occupied −1, unknown 0 (`ogm::Cell::to_tensor`).
//!
//! Optional `trainA_time/` and `testA_time/` hold each erroneous map's time channel
//! (`ogm::io::encode_time_png`), fed to a generator with `model.time_channel` as
//! [`time_feature`].
use std::path::{Path, PathBuf};

use ogm::{Cell, Thresholds};

use crate::GanError;

mod paired;
pub use paired::{PairedTarget, Registered, paired_target, registered_target};

/// A square single-channel image in tensor values, top row first.
#[derive(Clone, Debug, PartialEq)]
pub struct MapImage {
    pub name: String,
    pub size: usize,
    pub data: Vec<f32>,
    /// The map's time channel as [`time_feature`] values (same layout), where it has one.
    pub time: Option<Vec<f32>>,
}

/// The generator's time input for a cell first observed at fraction `t` of the run:
/// 1 for the first scan down to 0.1 for the last, and 0 where never observed or where the map
/// has no time channel (so "no channel" reads as "nothing known about time").
pub fn time_feature(t: f32) -> f32 {
    if t.is_nan() {
        0.0
    } else {
        1.0 - 0.9 * t.clamp(0.0, 1.0)
    }
}

/// The time features of a grid (bottom row first) as an image (top row first).
pub fn time_image(time: &ogm::ProbGrid) -> Vec<f32> {
    let w = time.width();
    (0..time.height())
        .rev()
        .flat_map(|r| {
            time.data()[r * w..(r + 1) * w]
                .iter()
                .map(|&t| time_feature(t))
        })
        .collect()
}

/// The generator's input planes of a map image: the map (repeated for `input_nc` channels),
/// then, with `time_channel`, its time features or zeros where it has none.
pub fn input_planes(
    map: &[f32],
    input_nc: usize,
    time: Option<&[f32]>,
    time_channel: bool,
) -> Vec<f32> {
    let mut v: Vec<f32> = (0..input_nc).flat_map(|_| map.iter().copied()).collect();
    if time_channel {
        match time {
            Some(t) if t.len() == map.len() => v.extend_from_slice(t),
            _ => v.extend(std::iter::repeat_n(0.0, map.len())),
        }
    }
    v
}

/// Grey level → tensor value through map_server's default thresholds (so 254/0/205 map exactly
/// to +1/−1/0, and other greys to the class map_server would give them).
pub fn grey_to_tensor(v: u8) -> f32 {
    let p = (255.0 - v as f64) / 255.0;
    Thresholds::default().classify(p).to_tensor()
}

/// Tensor value → display grey: −1 → 0, 0 → 205, +1 → 254, piecewise linear between.
pub fn tensor_to_grey(v: f32) -> u8 {
    let v = v.clamp(-1.0, 1.0);
    let g = if v < 0.0 {
        205.0 * (1.0 + v)
    } else {
        205.0 + 49.0 * v
    };
    g.round() as u8
}

/// Read a grey map image as tensor values (width, height, data top row first).
pub fn read_map_png(path: &Path) -> Result<(usize, usize, Vec<f32>), GanError> {
    let img = image::open(path)
        .map_err(|e| GanError::Image {
            path: path.display().to_string(),
            msg: e.to_string(),
        })?
        .to_luma8();
    let (w, h) = (img.width() as usize, img.height() as usize);
    Ok((
        w,
        h,
        img.into_raw().into_iter().map(grey_to_tensor).collect(),
    ))
}

/// Encode tensor values (top row first) as a grey PNG.
pub fn encode_png(w: usize, h: usize, data: &[f32]) -> Result<Vec<u8>, GanError> {
    if w.checked_mul(h) != Some(data.len()) {
        return Err(GanError::Shape(format!(
            "{w}×{h} image from {} values",
            data.len()
        )));
    }
    let grey: Vec<u8> = data.iter().map(|&v| tensor_to_grey(v)).collect();
    ogm::io::encode_grey_png(Path::new("<png encoder>"), w, h, &grey).map_err(|e| GanError::Image {
        path: "<png encoder>".into(),
        msg: e.to_string(),
    })
}

/// Per-axis resampling weights: area (box) averaging when shrinking, bilinear with half-pixel
/// centres and edge clamping when enlarging.
fn axis_weights(src: usize, dst: usize) -> Vec<Vec<(usize, f32)>> {
    let scale = src as f64 / dst as f64;
    (0..dst)
        .map(|j| {
            if scale > 1.0 {
                let (a, b) = (j as f64 * scale, (j + 1) as f64 * scale);
                let mut ws = Vec::new();
                let mut i = a.floor() as usize;
                while (i as f64) < b && i < src {
                    let lo = a.max(i as f64);
                    let hi = b.min(i as f64 + 1.0);
                    if hi > lo {
                        ws.push((i, ((hi - lo) / scale) as f32));
                    }
                    i += 1;
                }
                ws
            } else {
                let s = ((j as f64 + 0.5) * scale - 0.5).max(0.0);
                let i0 = (s.floor() as usize).min(src - 1);
                let i1 = (i0 + 1).min(src - 1);
                let t = (s - i0 as f64) as f32;
                vec![(i0, 1.0 - t), (i1, t)]
            }
        })
        .collect()
}

/// Separable resize of a `sw×sh` image (row-major) to `dw×dh`.
pub fn resize(src: &[f32], sw: usize, sh: usize, dw: usize, dh: usize) -> Vec<f32> {
    if sw == dw && sh == dh {
        return src.to_vec();
    }
    let wx = axis_weights(sw, dw);
    let wy = axis_weights(sh, dh);
    let mut tmp = vec![0.0f32; dw * sh];
    for y in 0..sh {
        let row = &src[y * sw..(y + 1) * sw];
        for (x, ws) in wx.iter().enumerate() {
            tmp[y * dw + x] = ws.iter().map(|&(i, w)| row[i] * w).sum();
        }
    }
    let mut out = vec![0.0f32; dw * dh];
    for (y, ws) in wy.iter().enumerate() {
        for x in 0..dw {
            out[y * dw + x] = ws.iter().map(|&(i, w)| tmp[i * dw + x] * w).sum();
        }
    }
    out
}

/// The time channel of `dir/name` (`<dir>_time/<name>`), resized to `size`, if there is one.
fn load_time(dir: &Path, name: &str, size: usize) -> Result<Option<Vec<f32>>, GanError> {
    let Some(path) = ogm::io::time_in_dataset(&dir.join(name)).filter(|p| p.is_file()) else {
        return Ok(None);
    };
    let bytes = std::fs::read(&path).map_err(|e| GanError::io(&path, e))?;
    let (w, h, t) = ogm::io::decode_time_png(&path, &bytes).map_err(|e| GanError::Image {
        path: path.display().to_string(),
        msg: e.to_string(),
    })?;
    let f: Vec<f32> = t.into_iter().map(time_feature).collect();
    Ok(Some(resize(&f, w, h, size, size)))
}

/// One split of a dataset folder, loaded and resized to the model size.
fn load_folder(dir: &Path, size: usize) -> Result<Vec<MapImage>, GanError> {
    let mut files: Vec<PathBuf> = std::fs::read_dir(dir)
        .map_err(|e| GanError::io(dir, e))?
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| {
            p.extension()
                .and_then(|e| e.to_str())
                .is_some_and(|e| matches!(e.to_ascii_lowercase().as_str(), "png" | "pgm"))
        })
        .collect();
    files.sort();
    files
        .iter()
        .map(|p| {
            let (w, h, d) = read_map_png(p)?;
            let name = p
                .file_name()
                .map(|n| n.to_string_lossy().into_owned())
                .unwrap_or_default();
            let time = load_time(dir, &name, size)?;
            Ok(MapImage {
                name,
                size,
                data: resize(&d, w, h, size, size),
                time,
            })
        })
        .collect()
}

/// A `generate`-style dataset, held in memory at the model size.
#[derive(Clone, Debug)]
pub struct Dataset {
    pub root: PathBuf,
    pub train_a: Vec<MapImage>,
    pub train_b: Vec<MapImage>,
    pub test_a: Vec<MapImage>,
    /// True maps of `test_a` images (pairedB/ of the same name), where there is one.
    pub test_pairs: Vec<(usize, MapImage)>,
    /// The true map of each `train_a` image (pairedB/ of the same name), where there is one.
    pub train_pairs: Vec<Option<MapImage>>,
    pub size: usize,
}

impl Dataset {
    /// Load `root/{trainA,trainB}` (required, non-empty) and `testA`/`testB` (optional).
    pub fn open(root: &Path, size: usize) -> Result<Self, GanError> {
        let need = |name: &str| -> Result<Vec<MapImage>, GanError> {
            let dir = root.join(name);
            if !dir.is_dir() {
                return Err(GanError::Dataset(format!(
                    "{}: missing folder (expected trainA/ and trainB/ with map PNGs)",
                    dir.display()
                )));
            }
            let v = load_folder(&dir, size)?;
            if v.is_empty() {
                return Err(GanError::Dataset(format!(
                    "{}: no .png/.pgm images",
                    dir.display()
                )));
            }
            Ok(v)
        };
        let opt = |name: &str| -> Result<Vec<MapImage>, GanError> {
            let dir = root.join(name);
            if dir.is_dir() {
                load_folder(&dir, size)
            } else {
                Ok(Vec::new())
            }
        };
        let train_a = need("trainA")?;
        let train_b = need("trainB")?;
        let test_a = opt("testA")?;
        let paired_b = opt("pairedB")?;
        // Only pairedB/ is a sample's truth: testB/ holds the same names, but each is an
        // independent crop of the clean map (the unpaired domain), not the input's frame.
        let by_name: std::collections::HashMap<&str, &MapImage> =
            paired_b.iter().map(|b| (b.name.as_str(), b)).collect();
        let test_pairs = test_a
            .iter()
            .enumerate()
            .filter_map(|(i, a)| by_name.get(a.name.as_str()).map(|&b| (i, b.clone())))
            .collect();
        let train_pairs = train_a
            .iter()
            .map(|a| by_name.get(a.name.as_str()).map(|&b| b.clone()))
            .collect();
        Ok(Dataset {
            root: root.to_path_buf(),
            train_a,
            train_b,
            test_a,
            test_pairs,
            train_pairs,
            size,
        })
    }
}

/// Square (Chebyshev) dilation of a `w×h` mask (row-major) by `radius` cells, separable: rows,
/// then columns, each as a running count over the window.
pub fn dilate_mask(m: &[bool], w: usize, h: usize, radius: usize) -> Vec<bool> {
    if radius == 0 || w == 0 || h == 0 {
        return m.to_vec();
    }
    // One pass along a line of `n` cells read through `get`: out[c] = any(line[c−r..=c+r]).
    let line = |n: usize, get: &dyn Fn(usize) -> bool, put: &mut dyn FnMut(usize, bool)| {
        let mut count = 0usize;
        for k in 0..radius.min(n) {
            count += get(k) as usize;
        }
        for c in 0..n {
            if c + radius < n {
                count += get(c + radius) as usize;
            }
            if c > radius {
                count -= get(c - radius - 1) as usize;
            }
            put(c, count > 0);
        }
    };
    let mut rows = vec![false; m.len()];
    for y in 0..h {
        line(w, &|x| m[y * w + x], &mut |x, v| rows[y * w + x] = v);
    }
    let mut out = vec![false; m.len()];
    for x in 0..w {
        line(h, &|y| rows[y * w + x], &mut |y, v| out[y * w + x] = v);
    }
    out
}

/// Fraction of known (free or occupied) cells of an image in tensor values.
pub fn known_fraction(data: &[f32]) -> f64 {
    if data.is_empty() {
        return 0.0;
    }
    let known = data
        .iter()
        .filter(|&&v| Cell::from_tensor(v) != Cell::Unknown)
        .count();
    known as f64 / data.len() as f64
}

/// Flip a square image horizontally and/or vertically.
pub fn flip(data: &[f32], size: usize, h: bool, v: bool) -> Vec<f32> {
    let mut out = vec![0.0; data.len()];
    for y in 0..size {
        for x in 0..size {
            let sx = if h { size - 1 - x } else { x };
            let sy = if v { size - 1 - y } else { y };
            out[y * size + x] = data[sy * size + sx];
        }
    }
    out
}

/// Agreement of a predicted map with its target, both rounded to trinary: the plain pixel
/// agreement, and the floor-plan scorecard judged by what the input observed.
#[derive(Clone, Copy, Debug, Default, PartialEq, serde::Serialize)]
pub struct MapScore {
    /// Fraction of cells with the same class.
    pub accuracy: f64,
    /// IoU of the occupied (wall) cells.
    pub wall_iou: f64,
    /// IoU of the free cells.
    pub free_iou: f64,
    /// [`ogm::metrics::scorecard`] of the prediction against the target.
    #[serde(flatten)]
    pub card: FlatScorecard,
}

/// The scorecard's headline numbers under the report keys `ganslam eval` uses.
#[derive(Clone, Copy, Debug, Default, PartialEq, serde::Serialize)]
pub struct FlatScorecard {
    pub wall_f1_1: f64,
    pub wall_f1_2: f64,
    pub false_walls: f64,
    pub leak: f64,
    pub free_recall_hull: f64,
}

impl FlatScorecard {
    /// `self + k · o`, for means.
    pub fn add_scaled(&mut self, o: &FlatScorecard, k: f64) {
        self.wall_f1_1 += k * o.wall_f1_1;
        self.wall_f1_2 += k * o.wall_f1_2;
        self.false_walls += k * o.false_walls;
        self.leak += k * o.leak;
        self.free_recall_hull += k * o.free_recall_hull;
    }
}

/// A square tensor image (values top row first) as a trinary grid; the scorecard is invariant
/// to the row order, so rows are taken as they come.
fn tensor_grid(data: &[f32]) -> Option<ogm::TrinaryGrid> {
    let side = (data.len() as f64).sqrt().round() as usize;
    let meta = ogm::GridMeta::new(side, side, 1.0, ogm::Pose2::default());
    ogm::Grid::from_vec(meta, data.iter().map(|&v| Cell::from_tensor(v)).collect())
}

/// Score `pred` against `target` (same size); recall and hull fill are judged by `input`.
pub fn score(pred: &[f32], input: &[f32], target: &[f32]) -> MapScore {
    let (mut same, mut wi, mut wu, mut fi, mut fu) = (0usize, 0usize, 0usize, 0usize, 0usize);
    for (&p, &t) in pred.iter().zip(target) {
        let (p, t) = (Cell::from_tensor(p), Cell::from_tensor(t));
        same += (p == t) as usize;
        let (po, to) = (p == Cell::Occupied, t == Cell::Occupied);
        wi += (po && to) as usize;
        wu += (po || to) as usize;
        let (pf, tf) = (p == Cell::Free, t == Cell::Free);
        fi += (pf && tf) as usize;
        fu += (pf || tf) as usize;
    }
    let r = |a: usize, b: usize| if b == 0 { 1.0 } else { a as f64 / b as f64 };
    let card = match (tensor_grid(pred), tensor_grid(input), tensor_grid(target)) {
        (Some(p), Some(i), Some(t)) => ogm::metrics::scorecard::scorecard(&p, &i, &t)
            .map(|c| FlatScorecard {
                wall_f1_1: c.wall_f1_1.f1,
                wall_f1_2: c.wall_f1_2.f1,
                false_walls: c.false_walls,
                leak: c.leak,
                free_recall_hull: c.free_recall_hull,
            })
            .unwrap_or_default(),
        _ => FlatScorecard::default(),
    };
    MapScore {
        accuracy: r(same, pred.len()),
        wall_iou: r(wi, wu),
        free_iou: r(fi, fu),
        card,
    }
}

#[cfg(test)]
mod paired_tests;
