//! A synthetic Velodyne VLP-16 in a HouseExpo plan extruded to 3-D.
//!
//! The plan's polygon edges become vertical walls from the floor (z = 0) to the ceiling
//! (z = `height`), the floor and ceiling are planes, and axis-aligned boxes stand on the floor.
//! The sensor has `rings` beams spread evenly over [`min_elevation`, `max_elevation`] (VLP-16:
//! 16 over ±15°, 2° apart) and fires every `azimuth_step` (0.2° at 10 Hz). Ranges get Gaussian
//! noise of σ `range_sigma`; every scan is seeded from `(seed, scan index)`, so the same inputs
//! give the same clouds.

use houseexpo::Plan;
use nalgebra::{Isometry3, Translation3, UnitQuaternion, Vector3};
use rand::{Rng as _, SeedableRng as _};
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution as _, Normal};
use serde::{Deserialize, Serialize};

/// An axis-aligned box (metres, world frame).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Aabb {
    pub min: [f64; 3],
    pub max: [f64; 3],
}

/// The extruded plan.
#[derive(Clone, Debug, PartialEq)]
pub struct World3 {
    /// Wall segments in x–y; each spans z ∈ [0, height].
    pub walls: Vec<[[f64; 2]; 2]>,
    pub height: f64,
    pub boxes: Vec<Aabb>,
    /// The plan polygon (for inside tests).
    pub polygon: Vec<[f64; 2]>,
}

#[derive(Debug, thiserror::Error)]
pub enum Vlp16Error {
    #[error("plan {id}: needs at least 3 vertices, has {n}")]
    TooFewVertices { id: String, n: usize },
    #[error(
        "wall height {0} m out of range (expected 2.5–3 m like a room, anything in (0, 10] accepted)"
    )]
    Height(f64),
    #[error("invalid sensor config: {0}")]
    Config(String),
}

impl World3 {
    /// Extrudes `plan` to walls of `height` metres, with the given boxes.
    pub fn from_plan(plan: &Plan, height: f64, boxes: Vec<Aabb>) -> Result<Self, Vlp16Error> {
        Self::from_polygon(&plan.verts, height, boxes).map_err(|e| match e {
            Vlp16Error::TooFewVertices { n, .. } => Vlp16Error::TooFewVertices {
                id: plan.id.clone(),
                n,
            },
            e => e,
        })
    }

    /// Extrudes a closed polygon (consecutive vertices, closing edge implicit).
    pub fn from_polygon(
        verts: &[[f64; 2]],
        height: f64,
        boxes: Vec<Aabb>,
    ) -> Result<Self, Vlp16Error> {
        if verts.len() < 3 {
            return Err(Vlp16Error::TooFewVertices {
                id: String::new(),
                n: verts.len(),
            });
        }
        if !(height > 0.0 && height <= 10.0) {
            return Err(Vlp16Error::Height(height));
        }
        let walls = (0..verts.len())
            .map(|i| [verts[i], verts[(i + 1) % verts.len()]])
            .collect();
        Ok(World3 {
            walls,
            height,
            boxes,
            polygon: verts.to_vec(),
        })
    }

    /// Is (x, y) inside the plan polygon (even–odd rule)?
    pub fn inside(&self, x: f64, y: f64) -> bool {
        point_in_polygon(&self.polygon, x, y)
    }

    /// Adds `n` boxes (0.4–1.2 m footprint, 0.5–1.5 m tall) at seeded random places fully
    /// inside the plan and at least `clearance` metres from every point of `keep_clear`.
    pub fn add_random_boxes(
        &mut self,
        n: usize,
        seed: u64,
        keep_clear: &[[f64; 2]],
        clearance: f64,
    ) {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let (mut lo, mut hi) = ([f64::INFINITY; 2], [f64::NEG_INFINITY; 2]);
        for v in &self.polygon {
            for k in 0..2 {
                lo[k] = lo[k].min(v[k]);
                hi[k] = hi[k].max(v[k]);
            }
        }
        let mut placed = 0;
        for _ in 0..n * 200 {
            if placed == n {
                break;
            }
            let sx = rng.random_range(0.4..1.2);
            let sy = rng.random_range(0.4..1.2);
            let sz = rng.random_range(0.5..1.5);
            let x = rng.random_range(lo[0]..hi[0].max(lo[0] + 1e-9));
            let y = rng.random_range(lo[1]..hi[1].max(lo[1] + 1e-9));
            let b = Aabb {
                min: [x, y, 0.0],
                max: [x + sx, y + sy, sz],
            };
            let corners = [
                [b.min[0], b.min[1]],
                [b.max[0], b.min[1]],
                [b.max[0], b.max[1]],
                [b.min[0], b.max[1]],
            ];
            if !corners.iter().all(|c| self.inside(c[0], c[1])) {
                continue;
            }
            // No wall may cross the box footprint.
            if self.walls.iter().any(|w| segment_hits_rect(w, &b)) {
                continue;
            }
            let clear = keep_clear.iter().all(|p| {
                let dx = (b.min[0] - p[0]).max(0.0).max(p[0] - b.max[0]);
                let dy = (b.min[1] - p[1]).max(0.0).max(p[1] - b.max[1]);
                dx.hypot(dy) >= clearance
            });
            if clear {
                self.boxes.push(b);
                placed += 1;
            }
        }
    }

    /// Distance along the unit ray `o + t d` to the first surface, if any.
    pub fn raycast(&self, o: &Vector3<f64>, d: &Vector3<f64>) -> Option<f64> {
        let mut best = f64::INFINITY;
        // Floor z = 0 and ceiling z = height: the sensor is inside, so a floor/ceiling hit
        // outside the polygon is always preceded by a wall hit.
        if d.z < -1e-12 {
            best = best.min(-o.z / d.z);
        } else if d.z > 1e-12 {
            best = best.min((self.height - o.z) / d.z);
        }
        for w in &self.walls {
            if let Some(t) = ray_segment(o, d, w)
                && t < best
            {
                let z = o.z + t * d.z;
                if (0.0..=self.height).contains(&z) {
                    best = t;
                }
            }
        }
        for b in &self.boxes {
            if let Some(t) = ray_aabb(o, d, b) {
                best = best.min(t);
            }
        }
        (best.is_finite() && best > 0.0).then_some(best)
    }
}

fn point_in_polygon(poly: &[[f64; 2]], x: f64, y: f64) -> bool {
    let mut inside = false;
    let n = poly.len();
    for i in 0..n {
        let (a, b) = (poly[i], poly[(i + 1) % n]);
        if (a[1] > y) != (b[1] > y) {
            let xc = a[0] + (y - a[1]) / (b[1] - a[1]) * (b[0] - a[0]);
            if x < xc {
                inside = !inside;
            }
        }
    }
    inside
}

fn segment_hits_rect(w: &[[f64; 2]; 2], b: &Aabb) -> bool {
    // Liang–Barsky clip of the segment against the footprint.
    let (x0, y0) = (w[0][0], w[0][1]);
    let (dx, dy) = (w[1][0] - x0, w[1][1] - y0);
    let (mut t0, mut t1) = (0.0f64, 1.0f64);
    for (p, q) in [
        (-dx, x0 - b.min[0]),
        (dx, b.max[0] - x0),
        (-dy, y0 - b.min[1]),
        (dy, b.max[1] - y0),
    ] {
        if p.abs() < 1e-15 {
            if q < 0.0 {
                return false;
            }
        } else {
            let r = q / p;
            if p < 0.0 {
                t0 = t0.max(r);
            } else {
                t1 = t1.min(r);
            }
        }
    }
    t0 <= t1
}

/// Ray (3-D origin, unit direction) against a vertical wall: intersect in x–y; returns the 3-D
/// distance (t scales the full direction, so z follows).
fn ray_segment(o: &Vector3<f64>, d: &Vector3<f64>, w: &[[f64; 2]; 2]) -> Option<f64> {
    let (ex, ey) = (w[1][0] - w[0][0], w[1][1] - w[0][1]);
    let den = d.x * ey - d.y * ex;
    if den.abs() < 1e-12 {
        return None;
    }
    let (wx, wy) = (w[0][0] - o.x, w[0][1] - o.y);
    let t = (wx * ey - wy * ex) / den;
    let s = (wx * d.y - wy * d.x) / den;
    (t > 1e-9 && (0.0..=1.0).contains(&s)).then_some(t)
}

fn ray_aabb(o: &Vector3<f64>, d: &Vector3<f64>, b: &Aabb) -> Option<f64> {
    let (mut t0, mut t1) = (0.0f64, f64::INFINITY);
    for k in 0..3 {
        if d[k].abs() < 1e-15 {
            if o[k] < b.min[k] || o[k] > b.max[k] {
                return None;
            }
        } else {
            let a = (b.min[k] - o[k]) / d[k];
            let c = (b.max[k] - o[k]) / d[k];
            t0 = t0.max(a.min(c));
            t1 = t1.min(a.max(c));
        }
    }
    (t0 <= t1 && t0 > 1e-9).then_some(t0)
}

/// Sensor model. Defaults are a VLP-16's.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct Vlp16Config {
    pub rings: usize,
    pub min_elevation_deg: f64,
    pub max_elevation_deg: f64,
    pub azimuth_step_deg: f64,
    pub range_min: f64,
    pub range_max: f64,
    /// Range noise σ (m); the VLP-16 datasheet says ±3 cm accuracy.
    pub range_sigma: f64,
    pub seed: u64,
}

impl Default for Vlp16Config {
    fn default() -> Self {
        Vlp16Config {
            rings: 16,
            min_elevation_deg: -15.0,
            max_elevation_deg: 15.0,
            azimuth_step_deg: 0.2,
            range_min: 0.4,
            range_max: 100.0,
            range_sigma: 0.01,
            seed: 0,
        }
    }
}

impl Vlp16Config {
    /// Checks rings, azimuth step and ranges.
    pub fn validate(&self) -> Result<(), Vlp16Error> {
        // Bounded so a sweep stays within 128 × 36 000 beams (docs/reliability.md).
        if !(1..=128).contains(&self.rings) || !(0.01..=360.0).contains(&self.azimuth_step_deg) {
            return Err(Vlp16Error::Config(format!(
                "rings {} must be in 1..=128 and azimuth_step_deg {} in [0.01, 360]",
                self.rings, self.azimuth_step_deg
            )));
        }
        let elev = -90.0..=90.0;
        if !(elev.contains(&self.min_elevation_deg)
            && elev.contains(&self.max_elevation_deg)
            && self.min_elevation_deg <= self.max_elevation_deg)
        {
            return Err(Vlp16Error::Config(format!(
                "need -90 ≤ min_elevation_deg ≤ max_elevation_deg ≤ 90 (got {}, {})",
                self.min_elevation_deg, self.max_elevation_deg
            )));
        }
        if !(self.range_sigma >= 0.0
            && self.range_sigma <= 10.0
            && self.range_min >= 0.0
            && self.range_max > self.range_min
            && self.range_max <= 1000.0)
        {
            return Err(Vlp16Error::Config(format!(
                "need 0 ≤ range_sigma ≤ 10 and 0 ≤ range_min < range_max ≤ 1000 (got {}, {}, {})",
                self.range_sigma, self.range_min, self.range_max
            )));
        }
        Ok(())
    }
}

/// One sweep from `world_from_sensor`: points in the sensor frame (no return → no point).
pub fn scan(
    world: &World3,
    world_from_sensor: &Isometry3<f64>,
    cfg: &Vlp16Config,
    scan_index: u64,
) -> Result<Vec<[f32; 3]>, Vlp16Error> {
    cfg.validate()?;
    let mut rng =
        ChaCha8Rng::seed_from_u64(cfg.seed ^ scan_index.wrapping_mul(0x9E37_79B9_7F4A_7C15));
    let noise = Normal::new(0.0, cfg.range_sigma.max(1e-12))
        .map_err(|e| Vlp16Error::Config(e.to_string()))?;
    let n_az = (360.0 / cfg.azimuth_step_deg).round().max(1.0) as usize;
    let o = world_from_sensor.translation.vector;
    let r = world_from_sensor.rotation;
    let mut out = Vec::with_capacity(n_az * cfg.rings);
    for a in 0..n_az {
        let az = (a as f64 * cfg.azimuth_step_deg).to_radians();
        for ring in 0..cfg.rings {
            let el = if cfg.rings == 1 {
                0.5 * (cfg.min_elevation_deg + cfg.max_elevation_deg)
            } else {
                cfg.min_elevation_deg
                    + (cfg.max_elevation_deg - cfg.min_elevation_deg) * ring as f64
                        / (cfg.rings - 1) as f64
            }
            .to_radians();
            let ds = Vector3::new(el.cos() * az.cos(), el.cos() * az.sin(), el.sin());
            let dw = r * ds;
            let Some(t) = world.raycast(&o, &dw) else {
                continue;
            };
            if t < cfg.range_min || t > cfg.range_max {
                continue;
            }
            let tn = if cfg.range_sigma > 0.0 {
                t + noise.sample(&mut rng)
            } else {
                t
            };
            let p = ds * tn;
            out.push([p.x as f32, p.y as f32, p.z as f32]);
        }
    }
    Ok(out)
}

/// Scans along a trajectory; cloud `i` is seeded with index `i`.
pub fn simulate(
    world: &World3,
    poses: &[Isometry3<f64>],
    cfg: &Vlp16Config,
) -> Result<Vec<Vec<[f32; 3]>>, Vlp16Error> {
    poses
        .iter()
        .enumerate()
        .map(|(i, p)| scan(world, p, cfg, i as u64))
        .collect()
}

/// A ground trajectory through `waypoints` at sensor height `z`: straight legs sampled every
/// `step` metres facing the direction of travel, turning in place at corners by at most
/// `max_turn` radians per pose. A little seeded roll/pitch wobble (σ `tilt_sigma` rad) mimics an
/// uneven floor.
pub fn waypoint_trajectory(
    waypoints: &[[f64; 2]],
    z: f64,
    step: f64,
    max_turn: f64,
    tilt_sigma: f64,
    seed: u64,
) -> Vec<Isometry3<f64>> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let tilt = |rng: &mut ChaCha8Rng| {
        if tilt_sigma > 0.0 {
            (
                rng.random_range(-1.0..1.0) * tilt_sigma,
                rng.random_range(-1.0..1.0) * tilt_sigma,
            )
        } else {
            (0.0, 0.0)
        }
    };
    let mut poses = Vec::new();
    if waypoints.len() < 2 || step <= 0.0 {
        return poses;
    }
    let heading = |a: [f64; 2], b: [f64; 2]| (b[1] - a[1]).atan2(b[0] - a[0]);
    let mut yaw = heading(waypoints[0], waypoints[1]);
    let push = |x: f64, y: f64, yaw: f64, rng: &mut ChaCha8Rng, poses: &mut Vec<Isometry3<f64>>| {
        let (roll, pitch) = tilt(rng);
        poses.push(Isometry3::from_parts(
            Translation3::new(x, y, z),
            UnitQuaternion::from_euler_angles(roll, pitch, yaw),
        ));
    };
    for leg in waypoints.windows(2) {
        let (a, b) = (leg[0], leg[1]);
        let target = heading(a, b);
        // Turn in place towards the new heading.
        let mut dyaw = (target - yaw + std::f64::consts::PI).rem_euclid(std::f64::consts::TAU)
            - std::f64::consts::PI;
        while dyaw.abs() > max_turn.max(1e-3) {
            yaw += max_turn.copysign(dyaw);
            dyaw -= max_turn.copysign(dyaw);
            push(a[0], a[1], yaw, &mut rng, &mut poses);
        }
        yaw = target;
        let len = (b[0] - a[0]).hypot(b[1] - a[1]);
        let n = (len / step).ceil().max(1.0) as usize;
        for k in 0..n {
            let s = k as f64 / n as f64;
            push(
                a[0] + s * (b[0] - a[0]),
                a[1] + s * (b[1] - a[1]),
                yaw,
                &mut rng,
                &mut poses,
            );
        }
    }
    if let Some(last) = waypoints.last() {
        push(last[0], last[1], yaw, &mut rng, &mut poses);
    }
    poses
}

#[cfg(test)]
mod tests {
    use super::*;

    fn room() -> World3 {
        World3::from_polygon(
            &[[0.0, 0.0], [10.0, 0.0], [10.0, 6.0], [0.0, 6.0]],
            2.7,
            vec![],
        )
        .unwrap()
    }

    #[test]
    fn raycast_hits_walls_floor_ceiling_and_boxes() {
        let mut w = room();
        let o = Vector3::new(2.0, 3.0, 1.0);
        assert!((w.raycast(&o, &Vector3::x()).unwrap() - 8.0).abs() < 1e-9);
        assert!((w.raycast(&o, &-Vector3::y()).unwrap() - 3.0).abs() < 1e-9);
        assert!((w.raycast(&o, &-Vector3::z()).unwrap() - 1.0).abs() < 1e-9);
        assert!((w.raycast(&o, &Vector3::z()).unwrap() - 1.7).abs() < 1e-9);
        w.boxes.push(Aabb {
            min: [5.0, 2.5, 0.0],
            max: [6.0, 3.5, 1.5],
        });
        assert!((w.raycast(&o, &Vector3::x()).unwrap() - 3.0).abs() < 1e-9);
        // Slanted upward ray over the box reaches the far wall below the ceiling.
        let d = Vector3::new(1.0, 0.0, 0.2).normalize();
        let t = w.raycast(&o, &d).unwrap();
        assert!((t * d.x - 8.0).abs() < 1e-9);
    }

    #[test]
    fn vlp16_scan_geometry_and_determinism() {
        let w = room();
        let pose =
            Isometry3::from_parts(Translation3::new(5.0, 3.0, 0.8), UnitQuaternion::identity());
        let cfg = Vlp16Config {
            azimuth_step_deg: 1.0,
            range_sigma: 0.0,
            ..Default::default()
        };
        let pts = scan(&w, &pose, &cfg, 0).unwrap();
        assert_eq!(pts.len(), 360 * 16); // closed room: every beam returns
        for p in &pts {
            let q = pose * nalgebra::Point3::new(p[0] as f64, p[1] as f64, p[2] as f64);
            let on_wall = q.x.abs() < 1e-3
                || (q.x - 10.0).abs() < 1e-3
                || q.y.abs() < 1e-3
                || (q.y - 6.0).abs() < 1e-3;
            let on_floor = q.z.abs() < 1e-3 || (q.z - 2.7).abs() < 1e-3;
            assert!(on_wall || on_floor, "{q:?}");
        }
        let noisy = Vlp16Config {
            range_sigma: 0.02,
            seed: 3,
            ..cfg
        };
        assert_eq!(
            scan(&w, &pose, &noisy, 5).unwrap(),
            scan(&w, &pose, &noisy, 5).unwrap()
        );
        assert_ne!(
            scan(&w, &pose, &noisy, 5).unwrap(),
            scan(&w, &pose, &noisy, 6).unwrap()
        );
    }

    #[test]
    fn trajectory_turns_in_place_and_boxes_stay_clear() {
        let wp = [[1.0, 1.0], [5.0, 1.0], [5.0, 4.0]];
        let t = waypoint_trajectory(&wp, 0.8, 0.5, 0.2, 0.0, 1);
        // 8 poses along the first leg, 7 turning steps (π/2 / 0.2), 6 along the second, 1 final.
        assert_eq!(t.len(), 8 + 7 + 6 + 1);
        let mut w = room();
        w.add_random_boxes(4, 9, &wp, 0.8);
        assert_eq!(w.boxes.len(), 4);
        for b in &w.boxes {
            assert!(w.inside(b.min[0], b.min[1]) && w.inside(b.max[0], b.max[1]));
        }
    }
}
