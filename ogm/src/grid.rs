use crate::{Cell, Thresholds};

/// A planar pose in metres and radians (x right, y up, yaw counter-clockwise from +x).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Pose2 {
    pub x: f64,
    pub y: f64,
    pub yaw: f64,
}

impl Pose2 {
    pub const fn new(x: f64, y: f64, yaw: f64) -> Self {
        Pose2 { x, y, yaw }
    }

    /// `self ∘ other`: with `self = world_from_a` and `other = a_from_b`, gives `world_from_b`.
    pub fn compose(&self, other: &Pose2) -> Pose2 {
        let (s, c) = self.yaw.sin_cos();
        Pose2 {
            x: self.x + c * other.x - s * other.y,
            y: self.y + s * other.x + c * other.y,
            yaw: wrap_angle(self.yaw + other.yaw),
        }
    }

    pub fn inverse(&self) -> Pose2 {
        let (s, c) = self.yaw.sin_cos();
        Pose2 {
            x: -(c * self.x + s * self.y),
            y: -(-s * self.x + c * self.y),
            yaw: wrap_angle(-self.yaw),
        }
    }

    /// Apply to a point: `world_from_a * p_a`.
    pub fn transform(&self, x: f64, y: f64) -> (f64, f64) {
        let (s, c) = self.yaw.sin_cos();
        (self.x + c * x - s * y, self.y + s * x + c * y)
    }
}

/// Wrap an angle to [-π, π).
pub fn wrap_angle(a: f64) -> f64 {
    let tau = std::f64::consts::TAU;
    let w = (a + std::f64::consts::PI).rem_euclid(tau) - std::f64::consts::PI;
    if w >= std::f64::consts::PI {
        w - tau
    } else {
        w
    }
}

/// Geometry of a grid, as map_server's YAML: size in cells, metres per cell, and the pose of the
/// bottom-left corner of cell (0, 0). Cells are axis-aligned in the origin's frame; a non-zero
/// yaw rotates the whole raster (map_server keeps it, few tools honour it).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct GridMeta {
    pub width: usize,
    pub height: usize,
    pub resolution: f64,
    pub origin: Pose2,
}

impl GridMeta {
    pub fn new(width: usize, height: usize, resolution: f64, origin: Pose2) -> Self {
        GridMeta {
            width,
            height,
            resolution,
            origin,
        }
    }

    pub fn len(&self) -> usize {
        self.width * self.height
    }

    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// Continuous cell coordinates of a world point (cell (ix, iy) spans [ix, ix+1) × [iy, iy+1)).
    pub fn world_to_grid(&self, x: f64, y: f64) -> (f64, f64) {
        let (gx, gy) = self.origin.inverse().transform(x, y);
        (gx / self.resolution, gy / self.resolution)
    }

    /// The cell containing a world point, possibly outside the grid.
    pub fn world_to_cell_unbounded(&self, x: f64, y: f64) -> (i64, i64) {
        let (fx, fy) = self.world_to_grid(x, y);
        (fx.floor() as i64, fy.floor() as i64)
    }

    /// The cell containing a world point, if inside the grid.
    pub fn world_to_cell(&self, x: f64, y: f64) -> Option<(usize, usize)> {
        let (ix, iy) = self.world_to_cell_unbounded(x, y);
        self.checked(ix, iy)
    }

    /// World coordinates of a cell's centre.
    pub fn cell_center(&self, ix: usize, iy: usize) -> (f64, f64) {
        self.origin.transform(
            (ix as f64 + 0.5) * self.resolution,
            (iy as f64 + 0.5) * self.resolution,
        )
    }

    pub fn checked(&self, ix: i64, iy: i64) -> Option<(usize, usize)> {
        (ix >= 0 && iy >= 0 && (ix as usize) < self.width && (iy as usize) < self.height)
            .then_some((ix as usize, iy as usize))
    }

    pub fn index(&self, ix: usize, iy: usize) -> usize {
        iy * self.width + ix
    }
}

/// The most cells a grid sized by a file or a config may have: 2^28 (1 GiB of `f32`). Sizes
/// are checked against it before anything is allocated (docs/reliability.md).
pub const MAX_CELLS: usize = 1 << 28;

/// `Ok` when a `width × height` grid (sizes as computed, possibly huge or NaN) stays within
/// [`MAX_CELLS`]; else the reason, for an error that names the file or key.
pub fn check_cells(width: f64, height: f64) -> Result<(), String> {
    let cells = width * height;
    if width.is_finite()
        && height.is_finite()
        && width >= 0.0
        && height >= 0.0
        && cells <= MAX_CELLS as f64
    {
        return Ok(());
    }
    Err(format!(
        "a {width:.0} × {height:.0} cell grid ({cells:.3e} cells) exceeds the limit of 2^28 = {MAX_CELLS} cells"
    ))
}

/// A dense raster over [`GridMeta`], row-major with row 0 at the bottom (y up).
#[derive(Clone, Debug, PartialEq)]
pub struct Grid<T> {
    meta: GridMeta,
    data: Vec<T>,
}

/// A trinary map.
pub type TrinaryGrid = Grid<Cell>;
/// Occupancy probabilities in [0, 1]; `NaN` marks cells never observed.
pub type ProbGrid = Grid<f32>;

impl<T: Clone> Grid<T> {
    pub fn new(meta: GridMeta, fill: T) -> Self {
        Grid {
            data: vec![fill; meta.len()],
            meta,
        }
    }

    /// This grid sampled onto `meta`'s cells (nearest neighbour at each cell centre), where
    /// `self_from_meta` moves a point of `meta`'s world frame into this grid's world frame
    /// (identity when both grids share one world); cells falling outside this grid get `fill`.
    pub fn resampled(&self, meta: GridMeta, self_from_meta: &Pose2, fill: T) -> Grid<T> {
        let mut data = Vec::with_capacity(meta.len());
        for iy in 0..meta.height {
            for ix in 0..meta.width {
                let (x, y) = meta.cell_center(ix, iy);
                let (x, y) = self_from_meta.transform(x, y);
                data.push(match self.meta.world_to_cell(x, y) {
                    Some((sx, sy)) => self.data[self.meta.index(sx, sy)].clone(),
                    None => fill.clone(),
                });
            }
        }
        Grid { meta, data }
    }

    /// A grid of the same geometry whose cells are `f(cell)`.
    pub fn map<U>(&self, f: impl Fn(&T) -> U) -> Grid<U> {
        Grid {
            meta: self.meta,
            data: self.data.iter().map(f).collect(),
        }
    }

    /// Copy of the sub-rectangle starting at cell (x0, y0); its origin moves with it.
    pub fn crop(&self, x0: usize, y0: usize, width: usize, height: usize) -> Option<Grid<T>> {
        if x0 + width > self.meta.width || y0 + height > self.meta.height {
            return None;
        }
        let origin = self.meta.origin.compose(&Pose2::new(
            x0 as f64 * self.meta.resolution,
            y0 as f64 * self.meta.resolution,
            0.0,
        ));
        let meta = GridMeta::new(width, height, self.meta.resolution, origin);
        let mut data = Vec::with_capacity(width * height);
        for iy in y0..y0 + height {
            let start = self.meta.index(x0, iy);
            data.extend_from_slice(&self.data[start..start + width]);
        }
        Some(Grid { meta, data })
    }
}

impl<T> Grid<T> {
    /// Build from row-major data (row 0 at the bottom); `None` if the length does not match.
    pub fn from_vec(meta: GridMeta, data: Vec<T>) -> Option<Self> {
        (data.len() == meta.len()).then_some(Grid { meta, data })
    }

    pub fn meta(&self) -> &GridMeta {
        &self.meta
    }

    /// Change resolution/origin without touching cells (size must stay).
    pub fn set_meta(&mut self, meta: GridMeta) -> bool {
        if meta.width == self.meta.width && meta.height == self.meta.height {
            self.meta = meta;
            true
        } else {
            false
        }
    }

    pub fn width(&self) -> usize {
        self.meta.width
    }

    pub fn height(&self) -> usize {
        self.meta.height
    }

    pub fn resolution(&self) -> f64 {
        self.meta.resolution
    }

    pub fn data(&self) -> &[T] {
        &self.data
    }

    pub fn data_mut(&mut self) -> &mut [T] {
        &mut self.data
    }

    pub fn into_data(self) -> Vec<T> {
        self.data
    }

    pub fn get(&self, ix: usize, iy: usize) -> Option<&T> {
        (ix < self.meta.width && iy < self.meta.height).then(|| &self.data[self.meta.index(ix, iy)])
    }

    pub fn get_mut(&mut self, ix: usize, iy: usize) -> Option<&mut T> {
        if ix < self.meta.width && iy < self.meta.height {
            let i = self.meta.index(ix, iy);
            Some(&mut self.data[i])
        } else {
            None
        }
    }

    /// Signed lookup: `None` outside the grid.
    pub fn get_i(&self, ix: i64, iy: i64) -> Option<&T> {
        let (x, y) = self.meta.checked(ix, iy)?;
        self.get(x, y)
    }

    pub fn set(&mut self, ix: usize, iy: usize, v: T) -> bool {
        match self.get_mut(ix, iy) {
            Some(c) => {
                *c = v;
                true
            }
            None => false,
        }
    }

    /// Iterate over `((ix, iy), &value)`.
    pub fn iter_cells(&self) -> impl Iterator<Item = ((usize, usize), &T)> {
        let w = self.meta.width;
        self.data
            .iter()
            .enumerate()
            .map(move |(i, v)| ((i % w, i / w), v))
    }

    /// Rows from the top (image order), each `width` long.
    pub fn rows_top_down(&self) -> impl Iterator<Item = &[T]> {
        self.data.chunks(self.meta.width.max(1)).rev()
    }
}

impl TrinaryGrid {
    /// Number of (unknown, free, occupied) cells.
    pub fn counts(&self) -> (usize, usize, usize) {
        let mut c = (0, 0, 0);
        for v in &self.data {
            match v {
                Cell::Unknown => c.0 += 1,
                Cell::Free => c.1 += 1,
                Cell::Occupied => c.2 += 1,
            }
        }
        c
    }
}

impl ProbGrid {
    /// Probability → trinary with map_server thresholds (NaN → Unknown).
    pub fn to_trinary(&self, thresholds: &Thresholds) -> TrinaryGrid {
        self.map(|&p| thresholds.classify(p as f64))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn world_cell_round_trip_with_rotated_origin() {
        let meta = GridMeta::new(10, 20, 0.5, Pose2::new(1.0, -2.0, 0.3));
        for (ix, iy) in [(0, 0), (9, 19), (3, 7)] {
            let (x, y) = meta.cell_center(ix, iy);
            assert_eq!(meta.world_to_cell(x, y), Some((ix, iy)));
        }
        assert_eq!(meta.world_to_cell(-100.0, 0.0), None);
    }

    #[test]
    fn pose_compose_inverse_is_identity() {
        let a = Pose2::new(1.0, 2.0, 0.7);
        let b = Pose2::new(-0.5, 0.25, -2.0);
        let ab = a.compose(&b);
        let back = a.inverse().compose(&ab);
        assert!((back.x - b.x).abs() < 1e-12 && (back.y - b.y).abs() < 1e-12);
        assert!((back.yaw - b.yaw).abs() < 1e-12);
        assert!(
            (wrap_angle(3.5 * std::f64::consts::PI) + 0.5 * std::f64::consts::PI).abs() < 1e-12
        );
    }

    #[test]
    fn crop_moves_origin_and_copies_rows() {
        let meta = GridMeta::new(4, 3, 1.0, Pose2::default());
        let g = Grid::from_vec(meta, (0..12).collect::<Vec<i32>>()).unwrap();
        let c = g.crop(1, 1, 2, 2).unwrap();
        assert_eq!(c.data(), &[5, 6, 9, 10]);
        assert_eq!(c.meta().origin, Pose2::new(1.0, 1.0, 0.0));
        assert!(g.crop(3, 0, 2, 1).is_none());
    }

    #[test]
    fn resampled_moves_and_rotates_cells() {
        // Source: 4 × 3 cells of 1 m at origin (10, 20), values = index.
        let src = Grid::from_vec(
            GridMeta::new(4, 3, 1.0, Pose2::new(10.0, 20.0, 0.0)),
            (0..12).collect::<Vec<i32>>(),
        )
        .unwrap();
        // Same world, target shifted by one cell right: column k takes source column k + 1.
        let t = src.resampled(
            GridMeta::new(4, 3, 1.0, Pose2::new(11.0, 20.0, 0.0)),
            &Pose2::default(),
            -1,
        );
        assert_eq!(t.data(), &[1, 2, 3, -1, 5, 6, 7, -1, 9, 10, 11, -1]);
        // A target frame whose points map into the source frame by a quarter turn about the
        // source origin: target (x, y) → source (−y, x). Target cell (ix, 0) at y = 0.5 → the
        // source's first column (x = 10.5 after the shift below), row ix.
        let quarter = Pose2::new(10.0, 20.0, std::f64::consts::FRAC_PI_2)
            .compose(&Pose2::new(0.0, -1.0, 0.0));
        let t = src.resampled(GridMeta::new(3, 1, 1.0, Pose2::default()), &quarter, -1);
        assert_eq!(t.data(), &[0, 4, 8]);
    }

    #[test]
    fn prob_to_trinary_uses_strict_thresholds() {
        let meta = GridMeta::new(4, 1, 1.0, Pose2::default());
        let g = Grid::from_vec(meta, vec![0.1, 0.65, 0.9, f32::NAN]).unwrap();
        let t = g.to_trinary(&Thresholds::default());
        assert_eq!(
            t.data(),
            &[Cell::Free, Cell::Unknown, Cell::Occupied, Cell::Unknown]
        );
    }
}
