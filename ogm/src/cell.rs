/// A trinary occupancy cell, as map_server's trinary mode and the GAN tensors see it.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash)]
#[repr(u8)]
pub enum Cell {
    #[default]
    Unknown = 0,
    Free = 1,
    Occupied = 2,
}

impl Cell {
    /// ROS map_saver trinary grey level: free 254, occupied 0, unknown 205.
    pub const fn to_pgm(self) -> u8 {
        match self {
            Cell::Free => 254,
            Cell::Occupied => 0,
            Cell::Unknown => 205,
        }
    }

    /// `nav_msgs/OccupancyGrid` value: free 0, occupied 100, unknown -1.
    pub const fn to_occupancy(self) -> i8 {
        match self {
            Cell::Free => 0,
            Cell::Occupied => 100,
            Cell::Unknown => -1,
        }
    }

    /// Network tensor encoding: free +1, occupied −1, unknown 0.
    pub const fn to_tensor(self) -> f32 {
        match self {
            Cell::Free => 1.0,
            Cell::Occupied => -1.0,
            Cell::Unknown => 0.0,
        }
    }

    /// Nearest trinary class of a tensor value in [-1, 1] (rounding, ties to unknown).
    pub fn from_tensor(v: f32) -> Cell {
        if v > 0.5 {
            Cell::Free
        } else if v < -0.5 {
            Cell::Occupied
        } else {
            Cell::Unknown
        }
    }
}

/// Occupancy-probability thresholds of map_server: `p > occupied → Occupied`, `p < free → Free`,
/// else Unknown. Defaults are ROS1 map_saver's (0.65 / 0.196), which make the trinary palette
/// (254 / 0 / 205) load back to exactly the same classes.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Thresholds {
    pub occupied: f64,
    pub free: f64,
}

impl Default for Thresholds {
    fn default() -> Self {
        Thresholds {
            occupied: 0.65,
            free: 0.196,
        }
    }
}

impl Thresholds {
    /// Classify one occupancy probability; NaN (never observed) is Unknown.
    pub fn classify(&self, p: f64) -> Cell {
        if p.is_nan() {
            Cell::Unknown
        } else if p > self.occupied {
            Cell::Occupied
        } else if p < self.free {
            Cell::Free
        } else {
            Cell::Unknown
        }
    }
}
