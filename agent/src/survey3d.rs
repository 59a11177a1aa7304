//! A synthetic 3-D LiDAR survey of a plan, with its ground truth (`ganslam simulate-3d`).
//!
//! An exploration policy drives the 2-D simulator through the plan error-free (no furniture, so
//! nothing it avoids is missing from the 3-D world); at every true sub-pose of that drive a
//! synthetic VLP-16 ([`sim::vlp16`]) sweeps the plan extruded to 3-D, with seeded boxes placed
//! away from the path and a little roll/pitch wobble. The result is what the 3-D front end of
//! the mapper reads (a folder of KITTI `.bin` clouds with `times.txt`), plus what scores it: the
//! true 6-DoF poses (`poses_true.tum`) and the plan's clean map in the same world frame
//! (`truth.pgm` + `truth.yaml`).
use std::path::{Path, PathBuf};

use houseexpo::Plan;
use nalgebra::{Isometry3, Translation3, UnitQuaternion};
use ogm::TrinaryGrid;
use ogm::io::{OutDir, Overlay, SaveOptions, save_map, write_atomic, write_png_preview};
use rand::{Rng as _, SeedableRng as _};
use rand_chacha::ChaCha8Rng;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};
use sim::vlp16::{Aabb, Vlp16Config, World3};
use sim::{SimConfig, World};

use crate::episode::{AgentSpec, run_episode};
use crate::generate::SimRef;
use crate::seed::sub_seed;
use crate::{AgentError, FrontierParams, PolicyKind};

/// `configs/sim3d/*.json`. Unknown keys are rejected; missing ones take these defaults.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct Survey3dConfig {
    pub comment: String,
    /// 2-D simulator of the drive (a path relative to this file, or inline). Its error models
    /// and furniture are switched off: the drive is the ground truth.
    pub sim: SimRef,
    /// Exploration policy of the drive (`frontier`, `random`, `learned:PATH`).
    pub policy: String,
    /// Discrete actions of the drive; one sweep per true sub-pose.
    pub steps: usize,
    /// Wall height of the extruded plan (m).
    pub wall_height_m: f64,
    /// Sensor height above the floor (m).
    pub sensor_height_m: f64,
    /// Roll and pitch wobble, each uniform in ±this (degrees), drawn per sweep.
    pub tilt_deg: f64,
    /// Boxes (0.4–1.2 m footprint, 0.5–1.5 m tall) placed inside the plan, off the path.
    pub boxes: usize,
    /// Least distance of a box from every pose of the path (m).
    pub box_clearance_m: f64,
    /// Seconds between sweeps (`times.txt`).
    pub period_s: f64,
    pub sensor: Vlp16Config,
    pub frontier: FrontierParams,
}

impl Default for Survey3dConfig {
    fn default() -> Self {
        Survey3dConfig {
            comment: String::new(),
            sim: SimRef::Path("../sim/gan-slam.json".into()),
            policy: "frontier".into(),
            steps: 120,
            wall_height_m: 2.7,
            sensor_height_m: 0.7,
            tilt_deg: 0.5,
            boxes: 8,
            box_clearance_m: 0.6,
            period_s: 0.1,
            sensor: Vlp16Config::default(),
            frontier: FrontierParams::default(),
        }
    }
}

/// A survey config with its simulator config loaded (and made error- and furniture-free).
#[derive(Clone, Debug, PartialEq)]
pub struct Survey3dResolved {
    pub config: Survey3dConfig,
    pub sim: SimConfig,
}

impl Survey3dConfig {
    pub fn from_json(text: &str, source: &Path) -> Result<Survey3dResolved, AgentError> {
        let config: Survey3dConfig = serde_json::from_str(text).map_err(|e| AgentError::File {
            path: source.to_path_buf(),
            msg: format!(
                "line {} column {}: {e} (expected a 3-D survey config like configs/sim3d/vlp16-survey.json)",
                e.line(),
                e.column()
            ),
        })?;
        let sim = config.sim.resolve(source)?;
        let mut sim = crate::episode::scaled_errors(&sim, 0.0);
        sim.furniture.count = 0;
        let r = Survey3dResolved { config, sim };
        r.validate()?;
        Ok(r)
    }

    pub fn load(path: &Path) -> Result<Survey3dResolved, AgentError> {
        Self::from_json(&crate::generate::read_text(path)?, path)
    }
}

impl Survey3dResolved {
    pub fn validate(&self) -> Result<(), AgentError> {
        let c = &self.config;
        let bad = |key: &str, msg: String| {
            Err(AgentError::Config {
                key: key.into(),
                msg,
            })
        };
        PolicyKind::parse(&c.policy).map_err(|e| AgentError::Config {
            key: "policy".into(),
            msg: e.to_string(),
        })?;
        if c.steps == 0 || c.steps > 100_000 {
            return bad("steps", format!("expected 1..=100000, got {}", c.steps));
        }
        if !(c.wall_height_m > 0.0 && c.wall_height_m <= 10.0) {
            return bad(
                "wall_height_m",
                format!("expected (0, 10] m, got {}", c.wall_height_m),
            );
        }
        if !(c.sensor_height_m > 0.0 && c.sensor_height_m < c.wall_height_m) {
            return bad(
                "sensor_height_m",
                format!(
                    "expected between the floor and the ceiling (0, {}) m, got {}",
                    c.wall_height_m, c.sensor_height_m
                ),
            );
        }
        if !(c.tilt_deg >= 0.0 && c.tilt_deg <= 10.0) {
            return bad(
                "tilt_deg",
                format!("expected [0, 10] degrees, got {}", c.tilt_deg),
            );
        }
        if c.boxes > 1000 || !(c.box_clearance_m >= 0.0 && c.box_clearance_m.is_finite()) {
            return bad(
                "boxes",
                format!(
                    "expected at most 1000 boxes and a finite box_clearance_m ≥ 0, got {} and {}",
                    c.boxes, c.box_clearance_m
                ),
            );
        }
        if !(c.period_s > 0.0 && c.period_s.is_finite()) {
            return bad("period_s", format!("expected > 0 s, got {}", c.period_s));
        }
        c.sensor.validate().map_err(|e| AgentError::Config {
            key: "sensor".into(),
            msg: e.to_string(),
        })?;
        Ok(())
    }
}

/// One survey: sweeps at the true poses, and the truth to score a mapper against.
#[derive(Clone, Debug)]
pub struct Survey3d {
    pub plan_id: String,
    /// Seconds, `i · period_s`.
    pub stamps: Vec<f64>,
    /// True sensor poses in the plan's frame (metres, x right, y up, z up from the floor).
    pub world_from_sensor: Vec<Isometry3<f64>>,
    /// Points in the sensor frame, one cloud per pose.
    pub clouds: Vec<Vec<[f32; 3]>>,
    /// The plan's clean map (free inside, walls, unknown outside), world frame.
    pub truth: TrinaryGrid,
    pub boxes: Vec<Aabb>,
    /// Actions of the drive, and the share of the plan's free area its 2-D laser observed.
    pub steps: usize,
    pub coverage: f64,
}

/// Drives the survey of `plan`; `seed` fixes the start pose, the policy's choices, the boxes,
/// the wobble and the range noise. `on_sweep(done, total)` reports progress.
pub fn run_survey(
    plan: &Plan,
    cfg: &Survey3dResolved,
    seed: u64,
    on_sweep: &(dyn Fn(usize, usize) + Sync),
) -> Result<Survey3d, AgentError> {
    let c = &cfg.config;
    let sim_err = |msg: String| AgentError::Sim {
        plan: plan.id.clone(),
        msg,
    };
    let world =
        World::from_plan(plan, &cfg.sim, sub_seed(seed, 10)).map_err(|e| sim_err(e.to_string()))?;
    let spec = AgentSpec {
        policy: c.policy.clone(),
        steps: c.steps,
        severity: 0.0,
    };
    let ep = run_episode(&world, &cfg.sim, &spec, &c.frontier, sub_seed(seed, 11))?;
    // One sweep per distinct true sub-pose (a blocked step repeats the pose).
    let mut path: Vec<[f64; 3]> = Vec::with_capacity(ep.trajectory_true.len());
    for p in &ep.trajectory_true {
        if path.last() != Some(&[p.x, p.y, p.yaw]) {
            path.push([p.x, p.y, p.yaw]);
        }
    }
    let mut rng = ChaCha8Rng::seed_from_u64(sub_seed(seed, 12));
    let tilt = c.tilt_deg.to_radians();
    let poses: Vec<Isometry3<f64>> = path
        .iter()
        .map(|&[x, y, yaw]| {
            let (roll, pitch) = if tilt > 0.0 {
                (
                    rng.random_range(-tilt..=tilt),
                    rng.random_range(-tilt..=tilt),
                )
            } else {
                (0.0, 0.0)
            };
            Isometry3::from_parts(
                Translation3::new(x, y, c.sensor_height_m),
                UnitQuaternion::from_euler_angles(roll, pitch, yaw),
            )
        })
        .collect();
    let mut world3 =
        World3::from_plan(plan, c.wall_height_m, vec![]).map_err(|e| sim_err(e.to_string()))?;
    let keep: Vec<[f64; 2]> = path.iter().map(|p| [p[0], p[1]]).collect();
    world3.add_random_boxes(c.boxes, sub_seed(seed, 13), &keep, c.box_clearance_m);
    let sensor = Vlp16Config {
        seed: sub_seed(seed, 14),
        ..c.sensor
    };
    let done = std::sync::atomic::AtomicUsize::new(0);
    let clouds = poses
        .par_iter()
        .enumerate()
        .map(|(i, p)| {
            let cloud = sim::vlp16::scan(&world3, p, &sensor, i as u64);
            on_sweep(
                done.fetch_add(1, std::sync::atomic::Ordering::Relaxed) + 1,
                poses.len(),
            );
            cloud
        })
        .collect::<Result<Vec<_>, _>>()
        .map_err(|e| sim_err(e.to_string()))?;
    Ok(Survey3d {
        plan_id: plan.id.clone(),
        stamps: (0..poses.len()).map(|i| i as f64 * c.period_s).collect(),
        world_from_sensor: poses,
        clouds,
        truth: ep.clean,
        boxes: world3.boxes,
        steps: ep.steps,
        coverage: ep.coverage,
    })
}

/// A cloud as KITTI Velodyne `.bin` bytes: little-endian f32 `x y z intensity` per point
/// (intensity 0: the simulator has none).
pub fn kitti_bin(points: &[[f32; 3]]) -> Vec<u8> {
    let mut b = Vec::with_capacity(points.len() * 16);
    for p in points {
        for v in [p[0], p[1], p[2], 0.0] {
            b.extend_from_slice(&v.to_le_bytes());
        }
    }
    b
}

/// TUM trajectory text (`t x y z qx qy qz qw` per line).
pub fn tum_text(stamps: &[f64], poses: &[Isometry3<f64>], what: &str) -> String {
    let mut s = format!("# timestamp x y z qx qy qz qw ({what})\n");
    for (t, p) in stamps.iter().zip(poses) {
        let v = p.translation.vector;
        let q = p.rotation;
        s.push_str(&format!(
            "{t:.6} {:.6} {:.6} {:.6} {:.9} {:.9} {:.9} {:.9}\n",
            v.x, v.y, v.z, q.i, q.j, q.k, q.w
        ));
    }
    s
}

/// Writes the survey into the claimed cloud folder `out`: `NNNNNN.bin`, `times.txt`,
/// `poses_true.tum`, `truth.pgm` + `truth.yaml` (+ `truth.png` with the true path) and
/// `survey.json` (last, so its presence means a complete survey). Each file is written
/// atomically; in a folder that is ours, clouds of an earlier longer survey are removed. Returns
/// the number of `NNNNNN.bin` files beyond this survey that were kept because the folder is not
/// ours (`--force`).
pub fn write_survey(
    s: &Survey3d,
    cfg: &Survey3dResolved,
    seed: u64,
    out: &OutDir,
) -> Result<usize, AgentError> {
    let io = |path: &Path| {
        let path: PathBuf = path.to_path_buf();
        move |source: std::io::Error| AgentError::Io { path, source }
    };
    let dir = out.path();
    let summary_path = dir.join("survey.json");
    // A folder without survey.json is never mistaken for a complete survey midway.
    if summary_path.exists() && out.is_ours() {
        std::fs::remove_file(&summary_path).map_err(io(&summary_path))?;
    }
    s.clouds.par_iter().enumerate().try_for_each(|(i, c)| {
        let p = dir.join(format!("{i:06}.bin"));
        write_atomic(&p, &kitti_bin(c)).map_err(io(&p))
    })?;
    let times: String = s.stamps.iter().map(|t| format!("{t:.6}\n")).collect();
    let p = dir.join("times.txt");
    write_atomic(&p, times.as_bytes()).map_err(io(&p))?;
    let p = dir.join("poses_true.tum");
    let tum = tum_text(&s.stamps, &s.world_from_sensor, "true world_from_sensor");
    write_atomic(&p, tum.as_bytes()).map_err(io(&p))?;
    let p = dir.join("truth.yaml");
    save_map(&p, &s.truth, &SaveOptions::default()).map_err(|e| AgentError::File {
        path: p.clone(),
        msg: e.to_string(),
    })?;
    let p = dir.join("truth.png");
    let path = s
        .world_from_sensor
        .iter()
        .map(|q| (q.translation.x, q.translation.y))
        .collect();
    write_png_preview(
        &p,
        &s.truth,
        &[Overlay::Polyline {
            points: path,
            color: [30, 160, 60],
        }],
    )
    .map_err(|e| AgentError::File {
        path: p.clone(),
        msg: e.to_string(),
    })?;
    let points: usize = s.clouds.iter().map(Vec::len).sum();
    let summary = serde_json::json!({
        "plan": s.plan_id,
        "seed": seed,
        "sweeps": s.clouds.len(),
        "mean_points": points as f64 / s.clouds.len().max(1) as f64,
        "steps": s.steps,
        "coverage_2d": s.coverage,
        "boxes": s.boxes,
        "config": cfg.config,
    });
    let kept = remove_stale_clouds(out, s.clouds.len())?;
    let p = summary_path;
    let text = serde_json::to_string_pretty(&summary).map_err(|e| AgentError::File {
        path: p.clone(),
        msg: e.to_string(),
    })?;
    write_atomic(&p, text.as_bytes()).map_err(io(&p))?;
    Ok(kept)
}

/// Remove `NNNNNN.bin` clouds numbered `n` and above (an earlier, longer survey of ours); in a
/// folder that is not ours they are only counted.
fn remove_stale_clouds(out: &OutDir, n: usize) -> Result<usize, AgentError> {
    let dir = out.path();
    let rd = std::fs::read_dir(dir).map_err(|source| AgentError::Io {
        path: dir.to_path_buf(),
        source,
    })?;
    let mut kept = 0;
    for entry in rd.flatten() {
        let name = entry.file_name().to_string_lossy().into_owned();
        let Some(stem) = name.strip_suffix(".bin") else {
            continue;
        };
        let stale = stem.len() == 6 && stem.parse::<usize>().is_ok_and(|i| i >= n);
        if !stale {
            continue;
        }
        if out.is_ours() {
            let p = entry.path();
            std::fs::remove_file(&p).map_err(|source| AgentError::Io { path: p, source })?;
        } else {
            kept += 1;
        }
    }
    Ok(kept)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn square_plan() -> Plan {
        Plan::from_json_slice(
            br#"{"id": "sq", "verts": [[0,0],[8,0],[8,5],[0,5]], "room_num": 1,
                "bbox": {"min": [0,0], "max": [8,5]}, "room_category": {}}"#,
            "sq.json",
        )
        .unwrap()
    }

    fn cfg(steps: usize) -> Survey3dResolved {
        let text = format!(
            r#"{{"sim": "../configs/sim/gan-slam.json", "steps": {steps}, "boxes": 3,
                 "sensor": {{"azimuth_step_deg": 2.0}}}}"#
        );
        Survey3dConfig::from_json(&text, &Path::new(env!("CARGO_MANIFEST_DIR")).join("x.json"))
            .unwrap()
    }

    #[test]
    fn survey_poses_follow_the_drive_and_clouds_see_the_walls() {
        let plan = square_plan();
        let c = cfg(20);
        let s = run_survey(&plan, &c, 3, &|_, _| {}).unwrap();
        assert_eq!(s.clouds.len(), s.world_from_sensor.len());
        assert!(s.clouds.len() >= 20, "{} sweeps", s.clouds.len());
        for (p, cloud) in s.world_from_sensor.iter().zip(&s.clouds) {
            let t = p.translation.vector;
            assert!((t.z - 0.7).abs() < 1e-12);
            assert!(t.x > 0.0 && t.x < 8.0 && t.y > 0.0 && t.y < 5.0, "{t:?}");
            // Every point lies on a surface of the 8 × 5 × 2.7 m box or on a box.
            for q in cloud.iter().step_by(17) {
                let w = p * nalgebra::Point3::new(q[0] as f64, q[1] as f64, q[2] as f64);
                let on_surface = [w.x, 8.0 - w.x, w.y, 5.0 - w.y, w.z, 2.7 - w.z]
                    .iter()
                    .any(|d| d.abs() < 0.1);
                let on_box = s
                    .boxes
                    .iter()
                    .any(|b| (0..3).all(|k| w[k] > b.min[k] - 0.1 && w[k] < b.max[k] + 0.1));
                assert!(on_surface || on_box, "point {w:?} on no surface");
            }
        }
        // Boxes stay clear of the path.
        for b in &s.boxes {
            for p in &s.world_from_sensor {
                let t = p.translation.vector;
                let dx = (b.min[0] - t.x).max(0.0).max(t.x - b.max[0]);
                let dy = (b.min[1] - t.y).max(0.0).max(t.y - b.max[1]);
                assert!(dx.hypot(dy) >= 0.6 - 1e-9);
            }
        }
        // Same seed, same bytes; another seed, another survey.
        let again = run_survey(&plan, &c, 3, &|_, _| {}).unwrap();
        assert_eq!(again.clouds, s.clouds);
        let other = run_survey(&plan, &c, 4, &|_, _| {}).unwrap();
        assert_ne!(other.clouds, s.clouds);
    }

    #[test]
    fn bad_configs_name_the_key() {
        let base = Path::new(env!("CARGO_MANIFEST_DIR")).join("x.json");
        for (text, key) in [
            (
                r#"{"sim": "../configs/sim/gan-slam.json", "steps": 0}"#,
                "steps",
            ),
            (
                r#"{"sim": "../configs/sim/gan-slam.json", "sensor_height_m": 3.0}"#,
                "sensor_height_m",
            ),
            (
                r#"{"sim": "../configs/sim/gan-slam.json", "policy": "walk"}"#,
                "policy",
            ),
            (
                r#"{"sim": "../configs/sim/gan-slam.json", "sensor": {"rings": 0}}"#,
                "sensor",
            ),
        ] {
            let e = Survey3dConfig::from_json(text, &base)
                .unwrap_err()
                .to_string();
            assert!(e.contains(key), "{text}: {e}");
        }
        let e = Survey3dConfig::from_json(r#"{"stepz": 3}"#, &base)
            .unwrap_err()
            .to_string();
        assert!(e.contains("x.json") && e.contains("stepz"), "{e}");
    }

    #[test]
    fn shipped_preset_loads_with_the_documented_values() {
        let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../configs/sim3d/vlp16-survey.json");
        let r = Survey3dConfig::load(&path).unwrap();
        let c = &r.config;
        assert_eq!((c.policy.as_str(), c.steps, c.boxes), ("frontier", 120, 8));
        assert_eq!((c.sensor.rings, c.sensor.azimuth_step_deg), (16, 0.4));
        // The drive is the ground truth: no errors, no furniture.
        assert_eq!(r.sim.furniture.count, 0);
        assert_eq!(r.sim.errors.odometry.severity, 0.0);
        assert_eq!(r.sim.errors.sensor_noise.severity, 0.0);
    }

    #[test]
    fn kitti_bin_layout() {
        let b = kitti_bin(&[[1.0, -2.0, 0.5]]);
        assert_eq!(b.len(), 16);
        assert_eq!(f32::from_le_bytes([b[4], b[5], b[6], b[7]]), -2.0);
        assert_eq!(f32::from_le_bytes([b[12], b[13], b[14], b[15]]), 0.0);
    }
}
