//! Bootstrap training pairs before `generate` exists: clean maps rasterized from HouseExpo's
//! reference renders (100 px/m, 0 = obstacle/outside, 255 = free) and synthetically damaged
//! copies with the paper's error kinds (incomplete observations, wall gaps, sensor noise,
//! offset/rotated duplicate walls, leaks through walls).
use std::path::Path;

use rand::seq::{IndexedRandom, SliceRandom};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

use crate::data::encode_png;
use crate::{GanError, write_atomic};

const FREE: f32 = 1.0;
const OCC: f32 = -1.0;
const UNK: f32 = 0.0;

/// Rasterize a render into a `size×size` clean map (top row first): the plan is padded to a
/// square (plus a 3-cell margin), a cell is free when at least half its pixels are free,
/// occupied when it is not free but 8-touches a free cell (1-cell walls), unknown otherwise.
pub fn clean_from_render(free: &[bool], w: usize, h: usize, size: usize) -> Vec<f32> {
    // Bounding box of the free pixels: the plan proper (the render has a 25 px border).
    let (mut x0, mut y0, mut x1, mut y1) = (w, h, 0, 0);
    for y in 0..h {
        for x in 0..w {
            if free[y * w + x] {
                x0 = x0.min(x);
                y0 = y0.min(y);
                x1 = x1.max(x + 1);
                y1 = y1.max(y + 1);
            }
        }
    }
    if x1 <= x0 || y1 <= y0 {
        return vec![UNK; size * size];
    }
    let margin = 3.0;
    let side = (x1 - x0).max(y1 - y0) as f64;
    let cell = side / (size as f64 - 2.0 * margin); // source pixels per output cell
    let cx = (x0 + x1) as f64 / 2.0;
    let cy = (y0 + y1) as f64 / 2.0;
    let mut is_free = vec![false; size * size];
    for oy in 0..size {
        for ox in 0..size {
            let sx0 = cx + (ox as f64 - size as f64 / 2.0) * cell;
            let sy0 = cy + (oy as f64 - size as f64 / 2.0) * cell;
            let (mut n, mut f) = (0usize, 0usize);
            let steps = (cell.ceil() as usize).clamp(1, 8);
            for j in 0..steps {
                for i in 0..steps {
                    let sx = sx0 + (i as f64 + 0.5) * cell / steps as f64;
                    let sy = sy0 + (j as f64 + 0.5) * cell / steps as f64;
                    if sx >= 0.0 && sy >= 0.0 && (sx as usize) < w && (sy as usize) < h {
                        n += 1;
                        f += free[sy as usize * w + sx as usize] as usize;
                    } else {
                        n += 1;
                    }
                }
            }
            is_free[oy * size + ox] = 2 * f >= n && f > 0;
        }
    }
    let mut out = vec![UNK; size * size];
    for y in 0..size {
        for x in 0..size {
            let i = y * size + x;
            if is_free[i] {
                out[i] = FREE;
                continue;
            }
            let touches = (-1i64..=1).any(|dy| {
                (-1i64..=1).any(|dx| {
                    let (nx, ny) = (x as i64 + dx, y as i64 + dy);
                    nx >= 0
                        && ny >= 0
                        && (nx as usize) < size
                        && (ny as usize) < size
                        && is_free[ny as usize * size + nx as usize]
                })
            });
            if touches {
                out[i] = OCC;
            }
        }
    }
    out
}

/// Apply the synthetic SLAM errors to a clean `size×size` map.
pub fn damage(clean: &[f32], size: usize, rng: &mut impl Rng) -> Vec<f32> {
    let s = size as i64;
    let idx = |x: i64, y: i64| (y * s + x) as usize;
    let inside = |x: i64, y: i64| x >= 0 && y >= 0 && x < s && y < s;
    let mut m = clean.to_vec();
    let walls: Vec<(i64, i64)> = (0..s)
        .flat_map(|y| (0..s).map(move |x| (x, y)))
        .filter(|&(x, y)| clean[idx(x, y)] == OCC)
        .collect();

    // Offset / rotated duplicates of wall fragments (linear and angular SLAM drift).
    for _ in 0..rng.random_range(1..=3) {
        let (cx, cy) = (rng.random_range(0..s), rng.random_range(0..s));
        let half = rng.random_range(s / 8..=s / 4);
        let (dx, dy) = (
            rng.random_range(-4..=4) as f64,
            rng.random_range(-4..=4) as f64,
        );
        let th: f64 = rng.random_range(-0.08..0.08);
        let (c, sn) = (th.cos(), th.sin());
        for &(x, y) in &walls {
            if (x - cx).abs() > half || (y - cy).abs() > half {
                continue;
            }
            let (rx, ry) = ((x - cx) as f64, (y - cy) as f64);
            let nx = (cx as f64 + c * rx - sn * ry + dx).round() as i64;
            let ny = (cy as f64 + sn * rx + c * ry + dy).round() as i64;
            if inside(nx, ny) {
                m[idx(nx, ny)] = OCC;
            }
        }
    }
    // Gaps in walls.
    for _ in 0..rng.random_range(2..=6) {
        if let Some(&(x, y)) = walls.choose(rng) {
            let len = rng.random_range(2..=6);
            let horiz = rng.random_bool(0.5);
            let fill = if rng.random_bool(0.5) { FREE } else { UNK };
            for k in -len..=len {
                let (nx, ny) = if horiz { (x + k, y) } else { (x, y + k) };
                if inside(nx, ny) && m[idx(nx, ny)] == OCC {
                    m[idx(nx, ny)] = fill;
                }
            }
        }
    }
    // Leaks: free rays escaping through walls into the unknown outside (glass, doorways).
    for _ in 0..rng.random_range(1..=4) {
        if let Some(&(x, y)) = walls.choose(rng) {
            let a: f64 = rng.random_range(0.0..std::f64::consts::TAU);
            let len = rng.random_range(3..=12);
            let width = rng.random_range(0..=2);
            for t in 1..=len {
                for w in -width..=width {
                    let nx = (x as f64 + a.cos() * t as f64 - a.sin() * w as f64).round() as i64;
                    let ny = (y as f64 + a.sin() * t as f64 + a.cos() * w as f64).round() as i64;
                    if inside(nx, ny) && m[idx(nx, ny)] == UNK {
                        m[idx(nx, ny)] = FREE;
                    }
                }
            }
        }
    }
    // Incomplete observations: unknown rectangles.
    for _ in 0..rng.random_range(1..=4) {
        let (w, h) = (
            rng.random_range(s / 10..=s / 4),
            rng.random_range(s / 10..=s / 4),
        );
        let (x0, y0) = (rng.random_range(0..s - w), rng.random_range(0..s - h));
        for y in y0..y0 + h {
            for x in x0..x0 + w {
                m[idx(x, y)] = UNK;
            }
        }
    }
    // Sensor noise: salt in free space, pepper on walls.
    let p = rng.random_range(0.005..0.02);
    for v in m.iter_mut() {
        if *v == FREE && rng.random_bool(p) {
            *v = OCC;
        } else if *v == OCC && rng.random_bool(p * 2.0) {
            *v = FREE;
        }
    }
    m
}

/// Rotate a square image by `k` quarter turns and optionally mirror it.
pub fn orient(data: &[f32], size: usize, k: usize, mirror: bool) -> Vec<f32> {
    let mut out = vec![0.0; data.len()];
    for y in 0..size {
        for x in 0..size {
            let (mut sx, mut sy) = (x, y);
            for _ in 0..k % 4 {
                (sx, sy) = (sy, size - 1 - sx);
            }
            if mirror {
                sx = size - 1 - sx;
            }
            out[y * size + x] = data[sy * size + sx];
        }
    }
    out
}

#[derive(Clone, Debug)]
pub struct BootstrapOptions {
    pub size: usize,
    /// Damaged variants per plan (each with a random orientation).
    pub variants: usize,
    /// Plans held out for testA/testB.
    pub n_test: usize,
    pub seed: u64,
}

/// Build `out/{trainA,trainB,pairedB,testA,testB}` from the renders in `png_dir`. Returns
/// (train pairs, test pairs).
pub fn build_dataset(
    png_dir: &Path,
    out: &Path,
    o: &BootstrapOptions,
) -> Result<(usize, usize), GanError> {
    let mut files: Vec<_> = std::fs::read_dir(png_dir)
        .map_err(|e| GanError::io(png_dir, e))?
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.extension().is_some_and(|e| e == "png"))
        .collect();
    files.sort();
    if files.is_empty() {
        return Err(GanError::Dataset(format!(
            "{}: no .png renders",
            png_dir.display()
        )));
    }
    let mut rng = ChaCha8Rng::seed_from_u64(o.seed);
    let mut order = files.clone();
    order.shuffle(&mut rng);
    let n_test = o.n_test.min(files.len().saturating_sub(1));
    let (test, train) = order.split_at(n_test);
    let mut counts = (0, 0);
    for (split, list) in [("train", train), ("test", test)] {
        for p in list {
            let img = image::open(p)
                .map_err(|e| GanError::Image {
                    path: p.display().to_string(),
                    msg: e.to_string(),
                })?
                .to_luma8();
            let (w, h) = (img.width() as usize, img.height() as usize);
            let free: Vec<bool> = img.into_raw().into_iter().map(|v| v > 127).collect();
            let clean = clean_from_render(&free, w, h, o.size);
            let stem = p
                .file_stem()
                .map(|s| s.to_string_lossy().into_owned())
                .unwrap_or_default();
            let n = if split == "train" { o.variants } else { 1 };
            for k in 0..n {
                let b = orient(&clean, o.size, rng.random_range(0..4), rng.random_bool(0.5));
                let a = damage(&b, o.size, &mut rng);
                let name = format!("{stem}_{k:02}.png");
                let pa = encode_png(o.size, o.size, &a)?;
                let pb = encode_png(o.size, o.size, &b)?;
                if split == "train" {
                    write_atomic(&out.join("trainA").join(&name), &pa)?;
                    write_atomic(&out.join("trainB").join(&name), &pb)?;
                    write_atomic(&out.join("pairedB").join(&name), &pb)?;
                    counts.0 += 1;
                } else {
                    write_atomic(&out.join("testA").join(&name), &pa)?;
                    write_atomic(&out.join("testB").join(&name), &pb)?;
                    counts.1 += 1;
                }
            }
        }
    }
    Ok(counts)
}
