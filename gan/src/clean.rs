//! The paper's cleaning pipeline around a trained generator.
//!
//! `resize` mode: confidence filter → floating-cell removal → resize to the model size
//! (remembering H×W) → generator → resize back → round to trinary. `tiled` mode runs the
//! generator over overlapping model-size tiles at native resolution and blends them with a
//! tent window, so large buildings are not squeezed. Resolution and origin are kept. After
//! the generator, the output stays within reach of what was observed, leaks through glass are
//! cut and furniture shadows filled ([`edits`]).
use std::path::Path;

use burn::tensor::{Device, Tensor, TensorData};
use ogm::{Cell, Grid, ProbGrid, Thresholds, TrinaryGrid};

use crate::GanError;
use crate::config::{InitType, ModelConfig};
use crate::data::{input_planes, resize, time_image};
use crate::nets::Generator;
use crate::train::load_module;

mod edits;
pub use edits::{
    DEFAULT_FILL_HOLES_M2, DEFAULT_LEAK_CUT, LeakCut, cut_leaks, fill_enclosed_unknown,
    remove_floating,
};

/// A tile waiting for the generator: its corner (x, y), map values and time plane.
type PendingTile = (usize, usize, Vec<f32>, Option<Vec<f32>>);

/// How the map meets the generator.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Mode {
    /// Squeeze the whole map to the model size and back (the paper).
    Resize,
    /// Overlapping model-size tiles at native resolution, blended.
    Tiled,
}

#[derive(Clone, Debug, PartialEq)]
pub struct CleanOptions {
    pub mode: Mode,
    /// Confidence filter for probability maps: `p > occupied` → occupied, `p < free` → free,
    /// anything between → unknown.
    pub thresholds: Thresholds,
    /// Floating-cell removal: a known cell with at most this many equal 4-neighbours becomes
    /// unknown. Off by default (`None`): the paper's 2 erases every 1-cell-thick wall (each wall
    /// cell has exactly 2 equal neighbours), and even 1 erases every diagonal 1-cell wall (its
    /// cells touch only by corners) — on rotated 5 cm maps an identity generator behind it lost
    /// a sixth of the wall F1 (0.293 → 0.240). `Some(2)` is the paper's rule.
    pub floating_max_equal: Option<usize>,
    /// Tile overlap as a fraction of the tile side (tiled mode).
    pub overlap: f64,
    /// Keep the generator's output only within this many cells (Chebyshev) of a cell known in
    /// the input; farther cells stay unknown. A cleaner should draw what the robot saw, not
    /// rooms it never came near: unchecked, the generator paints free blobs into empty map
    /// corners. 3 matches `paired_radius`, the reach the shipped model was trained on. `None`
    /// keeps everything (the paper).
    pub reach: Option<usize>,
    /// After the generator: unknown pockets enclosed by known cells, at most this many m² and
    /// bordered by free cells for at least a quarter of their rim, become free
    /// ([`fill_enclosed_unknown`]): the shadows behind furniture, which a floor plan draws as
    /// floor. `None` leaves them.
    pub fill_holes_m2: Option<f64>,
    /// After the generator, before the shadow fill: free regions cut off by walls and rimmed
    /// mostly by unknown become unknown ([`cut_leaks`]): rays through glass and open doors.
    /// `None` leaves them.
    pub cut_leaks: Option<LeakCut>,
}

impl Default for CleanOptions {
    fn default() -> Self {
        CleanOptions {
            mode: Mode::Resize,
            thresholds: Thresholds::default(),
            floating_max_equal: None,
            overlap: 0.5,
            reach: Some(3),
            fill_holes_m2: Some(DEFAULT_FILL_HOLES_M2),
            cut_leaks: Some(DEFAULT_LEAK_CUT),
        }
    }
}

/// Grid → tensor values, top row first (the image orientation the model was trained on).
pub fn grid_to_image(grid: &TrinaryGrid) -> Vec<f32> {
    grid.rows_top_down()
        .flat_map(|r| r.iter().map(|c| c.to_tensor()))
        .collect()
}

/// Tensor values (top row first) → grid with `like`'s metadata, rounded to trinary.
pub fn image_to_grid(data: &[f32], like: &TrinaryGrid) -> TrinaryGrid {
    let (w, h) = (like.width(), like.height());
    let mut out = Grid::new(*like.meta(), Cell::Unknown);
    for r in 0..h {
        for x in 0..w {
            out.set(x, h - 1 - r, Cell::from_tensor(data[r * w + x]));
        }
    }
    out
}

/// A loaded generator ready to clean maps (no autodiff).
pub struct Cleaner {
    g: Generator,
    model: ModelConfig,
    dev: Device,
}

impl Cleaner {
    /// Load `path` (burnpack) with its shapes from the sibling `<stem>.json`.
    pub fn load(path: &Path, dev: &Device) -> Result<Self, GanError> {
        if !path.is_file() {
            return Err(GanError::io(
                path,
                std::io::Error::new(std::io::ErrorKind::NotFound, "no generator weights here"),
            ));
        }
        let json = path.with_extension("json");
        let text = std::fs::read_to_string(&json).map_err(|e| GanError::io(&json, e))?;
        let model: ModelConfig = serde_json::from_str(&text).map_err(|e| GanError::Config {
            path: json.display().to_string(),
            msg: format!("line {} column {}: {e}", e.line(), e.column()),
        })?;
        model.validate().map_err(|msg| GanError::Config {
            path: json.display().to_string(),
            msg,
        })?;
        let dev = dev.clone().inner();
        let g = Generator::new(&model, InitType::Xavier, 0.02, &dev);
        let g = load_module(g, path)?;
        Ok(Cleaner { g, model, dev })
    }

    pub fn from_generator(g: Generator, model: ModelConfig, dev: &Device) -> Self {
        Cleaner {
            g,
            model,
            dev: dev.clone(),
        }
    }

    pub fn model(&self) -> &ModelConfig {
        &self.model
    }

    /// Run the generator on one `size×size` image (values top row first).
    pub fn translate(&self, data: &[f32]) -> Vec<f32> {
        self.translate_batch(&[data]).pop().unwrap_or_default()
    }

    /// Run the generator on several `size×size` images in one pass (one batch), without time
    /// channels.
    pub fn translate_batch(&self, images: &[&[f32]]) -> Vec<Vec<f32>> {
        let with: Vec<(&[f32], Option<&[f32]>)> = images.iter().map(|&m| (m, None)).collect();
        self.translate_batch_with_time(&with)
    }

    /// [`Self::translate_batch`] of `(map, time features)` pairs ([`crate::data::time_image`]);
    /// the time is used by a model with `time_channel` and ignored by others.
    pub fn translate_batch_with_time(&self, images: &[(&[f32], Option<&[f32]>)]) -> Vec<Vec<f32>> {
        let m = &self.model;
        let (s, c, b) = (m.size, m.in_channels(), images.len());
        if b == 0 {
            return Vec::new();
        }
        let v: Vec<f32> = images
            .iter()
            .flat_map(|(map, t)| input_planes(map, m.input_nc, *t, m.time_channel))
            .collect();
        let x = Tensor::<4>::from_data(TensorData::new(v, [b, c, s, s]), &self.dev);
        let y = self.g.forward(x).narrow(1, 0, 1);
        let y = y.into_data().try_into_vec_as::<f32>().unwrap_or_default();
        y.chunks(s * s).map(<[f32]>::to_vec).collect()
    }

    /// The mode this generator was trained for: tiled for a model trained on native-resolution
    /// tiles (`model.native_tiles`), else the paper's resize.
    pub fn default_mode(&self) -> Mode {
        if self.model.native_tiles {
            Mode::Tiled
        } else {
            Mode::Resize
        }
    }

    /// Clean a trinary map with the default options in the generator's own mode.
    pub fn clean(&self, grid: &TrinaryGrid) -> TrinaryGrid {
        self.clean_timed(grid, None)
    }

    /// [`Self::clean`] with the map's time channel, if it has one.
    pub fn clean_timed(&self, grid: &TrinaryGrid, time: Option<&ProbGrid>) -> TrinaryGrid {
        let opts = CleanOptions {
            mode: self.default_mode(),
            ..CleanOptions::default()
        };
        self.clean_with_time(grid, time, &opts)
    }

    /// Clean a probability map: the confidence filter first, then [`Cleaner::clean_with`].
    pub fn clean_prob(&self, grid: &ProbGrid, opts: &CleanOptions) -> TrinaryGrid {
        self.clean_with(&grid.to_trinary(&opts.thresholds), opts)
    }

    pub fn clean_with(&self, grid: &TrinaryGrid, opts: &CleanOptions) -> TrinaryGrid {
        self.clean_with_time(grid, None, opts)
    }

    /// Clean a map with its time channel (`ogm::io::load_time_png`), if it has one. A model
    /// without `time_channel` ignores it; one with it reads a missing channel as zeros, as it
    /// was trained to with `time_dropout`. A channel of another size is not used.
    pub fn clean_with_time(
        &self,
        grid: &TrinaryGrid,
        time: Option<&ProbGrid>,
        opts: &CleanOptions,
    ) -> TrinaryGrid {
        if grid.width() == 0 || grid.height() == 0 {
            return grid.clone();
        }
        let time = time
            .filter(|t| {
                self.model.time_channel && t.width() == grid.width() && t.height() == grid.height()
            })
            .map(time_image);
        let pre = match opts.floating_max_equal {
            Some(m) => remove_floating(grid, m),
            None => grid.clone(),
        };
        let img = grid_to_image(&pre);
        let (w, h) = (grid.width(), grid.height());
        let out = match opts.mode {
            Mode::Resize => {
                let s = self.model.size;
                let small = resize(&img, w, h, s, s);
                let small_t = time.as_ref().map(|t| resize(t, w, h, s, s));
                let y = self
                    .translate_batch_with_time(&[(&small, small_t.as_deref())])
                    .pop()
                    .unwrap_or_default();
                resize_classes(&y, s, s, w, h)
            }
            Mode::Tiled => self.tiled(&img, time.as_deref(), w, h, opts.overlap),
        };
        let out = match opts.reach {
            Some(r) => {
                let known: Vec<bool> = img.iter().map(|&v| v != 0.0).collect();
                let near = crate::data::dilate_mask(&known, w, h, r);
                out.iter()
                    .zip(&near)
                    .map(|(&v, &n)| if n { v } else { 0.0 })
                    .collect()
            }
            None => out,
        };
        let mut cleaned = image_to_grid(&out, grid);
        if let Some(p) = &opts.cut_leaks {
            cleaned = cut_leaks(&cleaned, p);
        }
        match opts.fill_holes_m2 {
            Some(a) if a > 0.0 => {
                let cells = a / (grid.resolution() * grid.resolution());
                fill_enclosed_unknown(
                    &cleaned,
                    cells.min((grid.width() * grid.height()) as f64) as usize,
                )
            }
            _ => cleaned,
        }
    }

    /// Overlapping tiles, blended with a tent window that never reaches 0 inside a tile.
    fn tiled(
        &self,
        img: &[f32],
        time: Option<&[f32]>,
        w: usize,
        h: usize,
        overlap: f64,
    ) -> Vec<f32> {
        let s = self.model.size;
        let stride = ((s as f64 * (1.0 - overlap.clamp(0.0, 0.9))).round() as usize).max(1);
        let starts = |n: usize| -> Vec<usize> {
            if n <= s {
                return vec![0];
            }
            let mut v: Vec<usize> = (0..)
                .map(|i| i * stride)
                .take_while(|&x| x + s < n)
                .collect();
            v.push(n - s);
            v
        };
        let win: Vec<f32> = (0..s)
            .map(|i| {
                let d = (i as f32 + 0.5).min(s as f32 - i as f32 - 0.5);
                d / (s as f32 / 2.0)
            })
            .collect();
        let mut acc = vec![0.0f32; w * h];
        let mut wsum = vec![0.0f32; w * h];
        // Tiles past a small map's border are padded with unknown (0). Tiles with nothing
        // observed are skipped: nothing to clean, and what the generator would paint there is
        // not from the map; the blend takes the overlapping tiles, and cells no other tile
        // covers stay unknown. Up to `TILE_BATCH` tiles go through the generator per pass (the
        // per-tile work at the model size is too small to keep both cores busy); only that
        // many are held at once, however large the map.
        let mut run = |batch: &mut Vec<PendingTile>| {
            let inputs: Vec<(&[f32], Option<&[f32]>)> = batch
                .iter()
                .map(|(_, _, t, tt)| (t.as_slice(), tt.as_deref()))
                .collect();
            for ((y0, x0, _, _), out) in batch.iter().zip(self.translate_batch_with_time(&inputs)) {
                for ty in 0..s.min(h - y0) {
                    for tx in 0..s.min(w - x0) {
                        let wt = win[ty] * win[tx];
                        let i = (y0 + ty) * w + x0 + tx;
                        acc[i] += wt * out[ty * s + tx];
                        wsum[i] += wt;
                    }
                }
            }
            batch.clear();
        };
        let mut batch = Vec::with_capacity(TILE_BATCH);
        let cut = |plane: &[f32], y0: usize, x0: usize| {
            let mut tile = vec![0.0f32; s * s];
            for ty in 0..s.min(h - y0) {
                for tx in 0..s.min(w - x0) {
                    tile[ty * s + tx] = plane[(y0 + ty) * w + x0 + tx];
                }
            }
            tile
        };
        let xs = starts(w);
        for &y0 in &starts(h) {
            for &x0 in &xs {
                let tile = cut(img, y0, x0);
                if tile.iter().any(|&v| v != 0.0) {
                    batch.push((y0, x0, tile, time.map(|t| cut(t, y0, x0))));
                }
                if batch.len() == TILE_BATCH {
                    run(&mut batch);
                }
            }
        }
        run(&mut batch);
        acc.iter()
            .zip(&wsum)
            .map(|(a, ws)| if *ws > 0.0 { a / ws } else { 0.0 })
            .collect()
    }
}

/// Tiles per generator pass in tiled mode.
const TILE_BATCH: usize = 8;

/// Resize a generator output (free +1, occupied −1, unknown 0) class by class: each class's
/// membership (`max(y, 0)`, `max(−y, 0)`, `1 − |y|`) is resized and the strongest class wins.
/// Resizing the signed value itself would pass through 0 between a wall and free space and
/// leave a band of unknown cells along every wall.
pub fn resize_classes(y: &[f32], sw: usize, sh: usize, dw: usize, dh: usize) -> Vec<f32> {
    let free: Vec<f32> = y.iter().map(|v| v.clamp(0.0, 1.0)).collect();
    let occ: Vec<f32> = y.iter().map(|v| (-v).clamp(0.0, 1.0)).collect();
    let unk: Vec<f32> = y.iter().map(|v| 1.0 - v.abs().min(1.0)).collect();
    let (free, occ, unk) = (
        resize(&free, sw, sh, dw, dh),
        resize(&occ, sw, sh, dw, dh),
        resize(&unk, sw, sh, dw, dh),
    );
    free.iter()
        .zip(&occ)
        .zip(&unk)
        .map(|((&f, &o), &u)| {
            if u >= f && u >= o {
                0.0
            } else if f >= o {
                1.0
            } else {
                -1.0
            }
        })
        .collect()
}

#[cfg(test)]
mod resize_tests {
    use super::resize_classes;

    #[test]
    fn upsampled_wall_keeps_free_next_to_occupied() {
        // A 4-cell row: free, free, wall, free → 16 cells.
        let y = [1.0, 1.0, -1.0, 1.0];
        let up = resize_classes(&y, 4, 1, 16, 1);
        assert!(up.iter().all(|v| *v == 1.0 || *v == -1.0), "{up:?}");
        assert!(up.iter().any(|v| *v == -1.0));
        // Every occupied run touches a free cell: no unknown band.
        for (i, v) in up.iter().enumerate() {
            if *v == -1.0 {
                let l = i.checked_sub(1).map(|j| up[j]);
                let r = up.get(i + 1).copied();
                assert!(l == Some(1.0) || r == Some(1.0) || l == Some(-1.0) || r == Some(-1.0));
            }
        }
        // Unknown stays unknown where the generator says so.
        let up = resize_classes(&[0.0, 0.0], 2, 1, 4, 1);
        assert_eq!(up, vec![0.0; 4]);
    }
}
