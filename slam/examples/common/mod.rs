//! Shared by the Intel benchmark and diagnostics.
use std::error::Error;
use std::path::Path;

use ogm::Pose2;
use slam::{LaserScan, Mapper2d, OdometryNoise, ReadOptions};

/// The noise model with its seed replaced by `seed` (a command-line argument) when given.
pub fn with_seed(
    noise: OdometryNoise,
    seed: Option<&String>,
) -> Result<OdometryNoise, Box<dyn Error>> {
    let mut noise = noise;
    if let Some(s) = seed {
        noise.seed = s.parse()?;
    }
    Ok(noise)
}

/// The scans of a corrected CARMEN log with seeded noisy odometry, and the corrected poses they
/// carried.
pub fn noisy_log(
    log: &Path,
    noise: &OdometryNoise,
) -> Result<(Vec<LaserScan>, Vec<Pose2>), Box<dyn Error>> {
    let mut scans = slam::read_log(log, &ReadOptions::default())?.scans;
    let truth = noise.perturb_scans(&mut scans);
    Ok((scans, truth))
}

/// Feed every scan with its odometry to the mapper; the index in `scans` of each node's scan.
pub fn insert_all(mapper: &mut Mapper2d, scans: &[LaserScan]) -> Vec<usize> {
    scans
        .iter()
        .enumerate()
        .filter_map(|(i, s)| mapper.insert(s, s.odom).map(|_| i))
        .collect()
}
