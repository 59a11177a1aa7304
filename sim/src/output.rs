//! Writing one episode: the three maps (PGM + map_server YAML), trajectories (CSV), the drawn
//! error parameters (JSON) and a PNG preview. Every file is written atomically.

use std::io::Write;
use std::path::{Path, PathBuf};

use ogm::{Cell, TrinaryGrid};
use serde::Serialize;

use crate::SimError;
use crate::errors::{ErrorEvent, ErrorParams};
use crate::simulator::{Simulator, TrajectoryPoint};

fn io_err(path: &Path, e: impl std::fmt::Display) -> SimError {
    SimError::Io {
        path: path.display().to_string(),
        message: e.to_string(),
    }
}

/// Write `bytes` to `path` through a temporary file in the same folder and a rename, so a
/// reader never sees a half-written file.
pub fn write_atomic(path: &Path, bytes: &[u8]) -> Result<(), SimError> {
    let dir = path
        .parent()
        .filter(|p| !p.as_os_str().is_empty())
        .unwrap_or(Path::new("."));
    let name = path
        .file_name()
        .map(|n| n.to_string_lossy().to_string())
        .unwrap_or_default();
    let tmp = dir.join(format!(".{name}.tmp{}", std::process::id()));
    let result = (|| {
        let mut f = std::fs::File::create(&tmp)?;
        f.write_all(bytes)?;
        f.sync_all()?;
        std::fs::rename(&tmp, path)
    })();
    if let Err(e) = result {
        let _ = std::fs::remove_file(&tmp);
        return Err(io_err(path, e));
    }
    Ok(())
}

/// Binary PGM (P5) in ROS map_saver's trinary palette, top row first.
pub fn pgm_bytes(grid: &TrinaryGrid) -> Vec<u8> {
    let mut out = format!("P5\n{} {}\n255\n", grid.width(), grid.height()).into_bytes();
    for row in grid.rows_top_down() {
        out.extend(row.iter().map(|c| c.to_pgm()));
    }
    out
}

/// map_server YAML for an image written beside it.
pub fn map_yaml(image: &str, grid: &TrinaryGrid) -> String {
    let m = grid.meta();
    format!(
        "image: {image}\nmode: trinary\nresolution: {}\norigin: [{}, {}, {}]\nnegate: 0\noccupied_thresh: 0.65\nfree_thresh: 0.196\n",
        m.resolution, m.origin.x, m.origin.y, m.origin.yaw
    )
}

/// `<dir>/<stem>.pgm` and `<dir>/<stem>.yaml`.
pub fn save_map(dir: &Path, stem: &str, grid: &TrinaryGrid) -> Result<PathBuf, SimError> {
    let img = format!("{stem}.pgm");
    write_atomic(&dir.join(&img), &pgm_bytes(grid))?;
    let yaml = dir.join(format!("{stem}.yaml"));
    write_atomic(&yaml, map_yaml(&img, grid).as_bytes())?;
    Ok(yaml)
}

pub fn trajectory_csv(points: &[TrajectoryPoint]) -> String {
    let mut s = String::from("step,x_m,y_m,yaw_rad\n");
    for p in points {
        s.push_str(&format!("{},{:.6},{:.6},{:.6}\n", p.step, p.x, p.y, p.yaw));
    }
    s
}

/// The erroneous map with the true (green) and estimated (red) trajectories.
pub fn preview_png(
    grid: &TrinaryGrid,
    true_traj: &[TrajectoryPoint],
    est_traj: &[TrajectoryPoint],
) -> Result<Vec<u8>, SimError> {
    let (w, h) = (grid.width() as u32, grid.height() as u32);
    let mut img = image::RgbImage::new(w.max(1), h.max(1));
    for ((ix, iy), c) in grid.iter_cells() {
        let v = match c {
            Cell::Free => 255,
            Cell::Occupied => 0,
            Cell::Unknown => 190,
        };
        img.put_pixel(ix as u32, h - 1 - iy as u32, image::Rgb([v, v, v]));
    }
    let meta = *grid.meta();
    let mut draw = |traj: &[TrajectoryPoint], color: [u8; 3]| {
        let to_px = |p: &TrajectoryPoint| {
            let (gx, gy) = meta.world_to_grid(p.x, p.y);
            (gx, gy)
        };
        for pair in traj.windows(2) {
            let (a, b) = (to_px(&pair[0]), to_px(&pair[1]));
            for (ix, iy) in ogm::ray_cells(a.0, a.1, b.0, b.1) {
                if let Some((x, y)) = meta.checked(ix, iy) {
                    img.put_pixel(x as u32, h - 1 - y as u32, image::Rgb(color));
                }
            }
        }
        if let Some(last) = traj.last() {
            let (gx, gy) = to_px(last);
            for dy in -1..=1 {
                for dx in -1..=1 {
                    if let Some((x, y)) =
                        meta.checked(gx.floor() as i64 + dx, gy.floor() as i64 + dy)
                    {
                        img.put_pixel(x as u32, h - 1 - y as u32, image::Rgb(color));
                    }
                }
            }
        }
    };
    draw(true_traj, [0, 170, 0]);
    draw(est_traj, [220, 0, 0]);
    let mut bytes = Vec::new();
    image::DynamicImage::ImageRgb8(img)
        .write_to(
            &mut std::io::Cursor::new(&mut bytes),
            image::ImageFormat::Png,
        )
        .map_err(|e| io_err(Path::new("preview.png"), e))?;
    Ok(bytes)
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
    let png = preview_png(&observed, sim.trajectory_true(), sim.trajectory_estimated())?;
    write_atomic(&dir.join("preview.png"), &png)?;
    Ok(())
}
