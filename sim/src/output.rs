//! Writing one episode: the three maps (PGM + map_server YAML), trajectories (CSV), the drawn
//! error parameters (JSON) and a PNG preview. Every file is written atomically.

use std::path::{Path, PathBuf};

use ogm::TrinaryGrid;
use ogm::io::{Overlay, SaveOptions, write_png_preview};
use serde::Serialize;

use crate::SimError;
use crate::error_models::{ErrorEvent, ErrorParams};
use crate::simulator::{Simulator, TrajectoryPoint};

fn io_err(path: &Path, e: impl std::fmt::Display) -> SimError {
    SimError::Io {
        path: path.display().to_string(),
        message: e.to_string(),
    }
}

fn write_atomic(path: &Path, bytes: &[u8]) -> Result<(), SimError> {
    ogm::io::write_atomic(path, bytes).map_err(|e| io_err(path, e))
}

/// `<dir>/<stem>.pgm` and `<dir>/<stem>.yaml` (map_server trinary, via `ogm::io`).
pub fn save_map(dir: &Path, stem: &str, grid: &TrinaryGrid) -> Result<PathBuf, SimError> {
    let yaml = dir.join(format!("{stem}.yaml"));
    ogm::io::save_map(&yaml, grid, &SaveOptions::default()).map_err(|e| io_err(&yaml, e))?;
    Ok(yaml)
}

pub fn trajectory_csv(points: &[TrajectoryPoint]) -> String {
    let mut s = String::from("step,x_m,y_m,yaw_rad\n");
    for p in points {
        s.push_str(&format!("{},{:.6},{:.6},{:.6}\n", p.step, p.x, p.y, p.yaw));
    }
    s
}

/// The erroneous map with the true (green) and estimated (red) trajectories, each ending in a dot.
pub fn write_preview(
    path: &Path,
    grid: &TrinaryGrid,
    true_traj: &[TrajectoryPoint],
    est_traj: &[TrajectoryPoint],
) -> Result<(), SimError> {
    let mut overlays = Vec::new();
    for (traj, color) in [(true_traj, [0, 170, 0]), (est_traj, [220, 0, 0])] {
        let points: Vec<(f64, f64)> = traj.iter().map(|p| (p.x, p.y)).collect();
        if let Some(&last) = points.last() {
            overlays.push(Overlay::Points {
                points: vec![last],
                color,
                radius: 1,
            });
        }
        overlays.push(Overlay::Polyline { points, color });
    }
    write_png_preview(path, grid, &overlays).map_err(|e| io_err(path, e))
}

/// errors.json: what was drawn for the episode and what happened.
#[derive(Serialize)]
pub struct ErrorReport<'a> {
    pub plan: &'a str,
    pub seed: u64,
    pub steps: usize,
    pub coverage: f64,
    pub crashed: bool,
    pub params: &'a ErrorParams,
    pub events: &'a [ErrorEvent],
    pub glass_segments: usize,
    pub final_true_pose: [f64; 3],
    pub final_estimated_pose: [f64; 3],
}

/// Write every output of an episode into `dir` (created if missing).
pub fn write_episode(sim: &Simulator, seed: u64, dir: &Path) -> Result<(), SimError> {
    std::fs::create_dir_all(dir).map_err(|e| io_err(dir, e))?;
    let observed = sim.observed_map();
    save_map(dir, "erroneous", &observed)?;
    save_map(dir, "error_free", &sim.error_free_map())?;
    save_map(dir, "clean", &sim.clean_map())?;
    write_atomic(
        &dir.join("trajectory_true.csv"),
        trajectory_csv(sim.trajectory_true()).as_bytes(),
    )?;
    write_atomic(
        &dir.join("trajectory_estimated.csv"),
        trajectory_csv(sim.trajectory_estimated()).as_bytes(),
    )?;
    let (t, e) = (sim.true_pose(), sim.estimated_pose());
    let report = ErrorReport {
        plan: sim.world().plan_id(),
        seed,
        steps: sim.steps(),
        coverage: sim.coverage(),
        crashed: sim.crashed(),
        params: sim.error_params(),
        events: sim.error_events(),
        glass_segments: sim.glass_segments().iter().filter(|&&g| g).count(),
        final_true_pose: [t.x, t.y, t.yaw],
        final_estimated_pose: [e.x, e.y, e.yaw],
    };
    let json =
        serde_json::to_string_pretty(&report).map_err(|e| io_err(&dir.join("errors.json"), e))?;
    write_atomic(&dir.join("errors.json"), json.as_bytes())?;
    write_preview(
        &dir.join("preview.png"),
        &observed,
        sim.trajectory_true(),
        sim.trajectory_estimated(),
    )?;
    Ok(())
}
