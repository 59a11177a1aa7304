//! DLO odometry without IMU: S2S GICP, then S2M GICP from that guess; keyframes and submaps.
//!
//! Per scan (`vectr-ucla/direct_lidar_odometry` `odom.cc`, see the README):
//! crop + voxel → covariances (once, reused by S2S and S2M) → S2S against the previous scan
//! (constant-velocity or identity guess; optional) → guess = previous pose · S2S → submap (k nearest +
//! k nearest convex-hull keyframes), rebuilt only when its keyframe set changes → S2M → keyframe
//! update with a spaciousness-adaptive distance threshold.

use std::time::Instant;

use nalgebra::{Isometry3, UnitQuaternion, Vector3};
use serde::{Deserialize, Serialize};

use super::Point;
use super::cov::{CovCloud, CovError};
use super::filter::{crop_box, voxel_grid};
use super::gicp::{GicpParams, align, renormalized};

/// How the S2S stage is initialised.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum S2sGuess {
    /// DLO without IMU.
    Identity,
    /// The previous scan's relative motion (the default: same accuracy as identity on every
    /// bench, ≈ 15 % fewer S2S iterations; see the README).
    ConstantVelocity,
}

/// DLO settings. Defaults are DLO's shipped `cfg/params.yaml` / `cfg/dlo.yaml` values, not its
/// C++ fallbacks (see the reference notes), except `s2s_guess` (DLO without IMU: identity).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct OdometryConfig {
    /// Half-size of the crop cube removed around the sensor (m; `cropBoxFilter/size`).
    pub crop_half_size: f32,
    /// Scan voxel leaf (m; `voxelFilter/scan/res`).
    pub scan_voxel: f64,
    /// Keyframe/submap voxel leaf (m; `voxelFilter/submap/res`).
    pub submap_voxel: f64,
    /// Scans with fewer points after filtering are skipped (`gicp/minNumPoints`).
    pub min_points: usize,
    /// Neighbours for scan covariances (`gicp/s2s/kCorrespondences`).
    pub s2s_k: usize,
    /// Neighbours for keyframe covariances (`gicp/s2m/kCorrespondences`).
    pub s2m_k: usize,
    pub s2s: GicpParams,
    pub s2m: GicpParams,
    pub s2s_guess: S2sGuess,
    /// Run S2S before S2M (DLO). `false`: S2M starts from the previous pose · the `s2s_guess`
    /// motion and S2S is skipped, ≈ 20 % less CPU per scan; on the synthetic benches as accurate
    /// or slightly better, but 9 % higher ATE on the end-to-end test's 0.5 m / 20° steps (see the
    /// README), so DLO's two-stage default stays.
    pub scan_to_scan: bool,
    /// Keyframe distance threshold (m; `keyframe/threshD`), overridden by `adaptive`.
    pub keyframe_thresh_d: f64,
    /// Keyframe rotation threshold (degrees; `keyframe/threshR`).
    pub keyframe_thresh_r_deg: f64,
    /// Spaciousness-adaptive keyframe distance (`adaptiveParams`).
    pub adaptive: bool,
    /// Nearest keyframes in the submap (`submap/keyframe/knn`).
    pub submap_knn: usize,
    /// Nearest convex-hull keyframes in the submap (`submap/keyframe/kcv`).
    pub submap_kcv: usize,
}

impl Default for OdometryConfig {
    fn default() -> Self {
        // Convergence as DLO: its `transformationEpsilon` 0.01 m and NanoGICP's rotation
        // epsilon 2e-3 (small_gicp's 1 mm / 0.1° cost ≈ 25 % more S2M iterations here for
        // 0.06 mm of ATE on the hall bench).
        let base = GicpParams {
            max_iterations: 32,
            rotation_eps: 2e-3,
            translation_eps: 0.01,
            ..GicpParams::default()
        };
        OdometryConfig {
            crop_half_size: 1.0,
            scan_voxel: 0.25,
            submap_voxel: 0.5,
            min_points: 10,
            s2s_k: 10,
            s2m_k: 20,
            s2s: GicpParams {
                max_correspondence_distance: 1.0,
                ..base
            },
            s2m: GicpParams {
                max_correspondence_distance: 0.5,
                ..base
            },
            s2s_guess: S2sGuess::ConstantVelocity,
            scan_to_scan: true,
            keyframe_thresh_d: 5.0,
            keyframe_thresh_r_deg: 45.0,
            adaptive: true,
            submap_knn: 10,
            submap_kcv: 10,
        }
    }
}

#[derive(Debug, thiserror::Error)]
pub enum OdometryError {
    #[error(transparent)]
    Cov(#[from] CovError),
}

/// What happened to one scan.
#[derive(Clone, Debug, PartialEq)]
pub struct FrameStats {
    pub world_from_sensor: Isometry3<f64>,
    pub raw_points: usize,
    pub cropped_points: usize,
    pub filtered_points: usize,
    /// False when the scan had fewer than `min_points` and the pose was extrapolated.
    pub registered: bool,
    pub s2s_iterations: usize,
    pub s2m_iterations: usize,
    pub s2m_inliers: usize,
    pub new_keyframe: bool,
    pub submap_rebuilt: bool,
    pub keyframes: usize,
    pub spaciousness: f64,
    pub keyframe_thresh_d: f64,
    /// Wall time of the whole scan (filters included), seconds.
    pub seconds: f64,
    /// Stage times in seconds: [filters, covariances, S2S, submap, S2M, keyframe update].
    pub stage_seconds: [f64; 6],
}

struct Keyframe {
    world_from_sensor: Isometry3<f64>,
    /// Submap-voxelised scan in world coordinates, with its covariance normals (world frame).
    points: Vec<Point>,
    normals: Vec<Vector3<f64>>,
}

/// The running odometry state.
pub struct Odometry {
    cfg: OdometryConfig,
    prev: Option<CovCloud>,
    world_from_sensor: Isometry3<f64>,
    last_delta: Isometry3<f64>,
    keyframes: Vec<Keyframe>,
    submap_ids: Vec<usize>,
    submap: Option<CovCloud>,
    spaciousness: Option<f64>,
    thresh_d: f64,
}

impl Odometry {
    pub fn new(cfg: OdometryConfig) -> Self {
        let thresh_d = cfg.keyframe_thresh_d;
        Odometry {
            cfg,
            prev: None,
            world_from_sensor: Isometry3::identity(),
            last_delta: Isometry3::identity(),
            keyframes: Vec::new(),
            submap_ids: Vec::new(),
            submap: None,
            spaciousness: None,
            thresh_d,
        }
    }

    pub fn config(&self) -> &OdometryConfig {
        &self.cfg
    }

    pub fn pose(&self) -> Isometry3<f64> {
        self.world_from_sensor
    }

    pub fn num_keyframes(&self) -> usize {
        self.keyframes.len()
    }

    /// Keyframe poses, in order of creation.
    pub fn keyframe_poses(&self) -> Vec<Isometry3<f64>> {
        self.keyframes.iter().map(|k| k.world_from_sensor).collect()
    }

    /// Registers one raw scan (sensor frame) and returns its pose and statistics.
    pub fn process(&mut self, raw: &[Point]) -> Result<FrameStats, OdometryError> {
        let t0 = Instant::now();
        let cropped = crop_box(raw, self.cfg.crop_half_size);
        let filtered = voxel_grid(&cropped, self.cfg.scan_voxel);
        let mut stats = FrameStats {
            world_from_sensor: self.world_from_sensor,
            raw_points: raw.len(),
            cropped_points: cropped.len(),
            filtered_points: filtered.len(),
            registered: false,
            s2s_iterations: 0,
            s2m_iterations: 0,
            s2m_inliers: 0,
            new_keyframe: false,
            submap_rebuilt: false,
            keyframes: self.keyframes.len(),
            spaciousness: self.spaciousness.unwrap_or(0.0),
            keyframe_thresh_d: self.thresh_d,
            seconds: 0.0,
            stage_seconds: [0.0; 6],
        };
        let mut lap = t0;
        let mut stage = |k: usize, st: &mut FrameStats| {
            let now = Instant::now();
            st.stage_seconds[k] = (now - lap).as_secs_f64();
            lap = now;
        };
        stage(0, &mut stats);
        if filtered.len() < self.cfg.min_points.max(1) {
            // DLO drops the scan; keep the motion model running so the next one has a guess.
            self.world_from_sensor = renormalized(&(self.world_from_sensor * self.last_delta));
            stats.world_from_sensor = self.world_from_sensor;
            stats.seconds = t0.elapsed().as_secs_f64();
            return Ok(stats);
        }
        self.update_spaciousness(&filtered);
        let scan = CovCloud::new(filtered, self.cfg.s2s_k)?;
        stage(1, &mut stats);

        let Some(prev) = self.prev.take() else {
            // First scan: S2S target and first keyframe.
            self.add_keyframe(&scan, Isometry3::identity())?;
            self.prev = Some(scan);
            stats.registered = true;
            stats.new_keyframe = true;
            stats.keyframes = 1;
            stats.spaciousness = self.spaciousness.unwrap_or(0.0);
            stats.keyframe_thresh_d = self.thresh_d;
            stats.seconds = t0.elapsed().as_secs_f64();
            return Ok(stats);
        };

        let s2s_guess = match self.cfg.s2s_guess {
            S2sGuess::Identity => Isometry3::identity(),
            S2sGuess::ConstantVelocity => self.last_delta,
        };
        let prev_from_curr = if self.cfg.scan_to_scan {
            let s2s = align(&scan, &prev, &s2s_guess, &self.cfg.s2s);
            stats.s2s_iterations = s2s.iterations;
            s2s.target_from_source
        } else {
            s2s_guess
        };
        let guess = renormalized(&(self.world_from_sensor * prev_from_curr));
        stage(2, &mut stats);

        stats.submap_rebuilt = self.build_submap(&guess)?;
        stage(3, &mut stats);
        let world_from_sensor = match &self.submap {
            Some(submap) => {
                let s2m = align(&scan, submap, &guess, &self.cfg.s2m);
                stats.s2m_iterations = s2m.iterations;
                stats.s2m_inliers = s2m.num_inliers;
                s2m.target_from_source
            }
            None => guess,
        };
        stage(4, &mut stats);
        // Renormalised: see `gicp::renormalized` (this product is where the norm error doubled).
        self.last_delta = renormalized(&(self.world_from_sensor.inverse() * world_from_sensor));
        self.world_from_sensor = world_from_sensor;
        stats.new_keyframe = self.update_keyframes(&scan)?;
        stage(5, &mut stats);
        // The scan, its tree and covariances become the next S2S target (DLO's swap).
        self.prev = Some(scan);
        stats.registered = true;
        stats.world_from_sensor = world_from_sensor;
        stats.keyframes = self.keyframes.len();
        stats.spaciousness = self.spaciousness.unwrap_or(0.0);
        stats.keyframe_thresh_d = self.thresh_d;
        stats.seconds = t0.elapsed().as_secs_f64();
        Ok(stats)
    }

    /// Median horizontal range, low-passed 0.95/0.05, then DLO's threshold table.
    fn update_spaciousness(&mut self, pts: &[Point]) {
        let mut r: Vec<f32> = pts.iter().map(|p| p[0].hypot(p[1])).collect();
        let mid = r.len() / 2;
        let (_, m, _) = r.select_nth_unstable_by(mid, f32::total_cmp);
        let m = *m as f64;
        let s = match self.spaciousness {
            Some(prev) => 0.95 * prev + 0.05 * m,
            None => m,
        };
        self.spaciousness = Some(s);
        if self.cfg.adaptive {
            self.thresh_d = if s > 20.0 {
                10.0
            } else if s > 10.0 {
                5.0
            } else if s > 5.0 {
                1.0
            } else {
                0.5
            };
        }
    }

    fn add_keyframe(
        &mut self,
        scan: &CovCloud,
        world_from_sensor: Isometry3<f64>,
    ) -> Result<(), CovError> {
        let world: Vec<Point> = scan
            .points
            .iter()
            .map(|p| {
                let q = world_from_sensor
                    * nalgebra::Point3::new(p[0] as f64, p[1] as f64, p[2] as f64);
                [q.x as f32, q.y as f32, q.z as f32]
            })
            .collect();
        let pts = voxel_grid(&world, self.cfg.submap_voxel);
        // Covariances computed once per keyframe, cached for every submap that uses it.
        let kc = CovCloud::new(pts, self.cfg.s2m_k)?;
        self.keyframes.push(Keyframe {
            world_from_sensor,
            points: kc.points,
            normals: kc.normals,
        });
        Ok(())
    }

    /// DLO's keyframe rule against the closest keyframe.
    fn update_keyframes(&mut self, scan: &CovCloud) -> Result<bool, CovError> {
        let pos = self.world_from_sensor.translation.vector;
        let mut closest = 0;
        let mut best = f64::INFINITY;
        let mut nearby = 0;
        for (i, k) in self.keyframes.iter().enumerate() {
            let d = (k.world_from_sensor.translation.vector - pos).norm();
            if d < best {
                best = d;
                closest = i;
            }
            if d <= 1.5 * self.thresh_d {
                nearby += 1;
            }
        }
        let theta_deg = match self.keyframes.get(closest) {
            Some(k) => rotation_angle(
                &k.world_from_sensor.rotation,
                &self.world_from_sensor.rotation,
            )
            .to_degrees(),
            None => 0.0,
        };
        let new =
            best > self.thresh_d || (theta_deg > self.cfg.keyframe_thresh_r_deg && nearby <= 1);
        if new {
            self.add_keyframe(scan, self.world_from_sensor)?;
        }
        Ok(new)
    }

    /// Chooses the submap keyframes around `guess`; rebuilds the submap cloud and tree only if
    /// the set changed. Returns whether it was rebuilt.
    fn build_submap(&mut self, guess: &Isometry3<f64>) -> Result<bool, CovError> {
        let pos = guess.translation.vector;
        let dist: Vec<f64> = self
            .keyframes
            .iter()
            .map(|k| (k.world_from_sensor.translation.vector - pos).norm())
            .collect();
        let all: Vec<usize> = (0..self.keyframes.len()).collect();
        let mut ids = k_nearest(&all, &dist, self.cfg.submap_knn);
        let xy: Vec<[f64; 2]> = self
            .keyframes
            .iter()
            .map(|k| {
                [
                    k.world_from_sensor.translation.x,
                    k.world_from_sensor.translation.y,
                ]
            })
            .collect();
        let hull = convex_hull_2d(&xy);
        ids.extend(k_nearest(&hull, &dist, self.cfg.submap_kcv));
        ids.sort_unstable();
        ids.dedup();
        if self.submap.is_some() && ids == self.submap_ids {
            return Ok(false);
        }
        let mut pts = Vec::new();
        let mut normals = Vec::new();
        for &i in &ids {
            pts.extend_from_slice(&self.keyframes[i].points);
            normals.extend_from_slice(&self.keyframes[i].normals);
        }
        self.submap = Some(CovCloud::with_normals(pts, normals)?);
        self.submap_ids = ids;
        Ok(true)
    }
}

/// Angle of `a⁻¹ b` in radians (`2 atan2(|vec|, |w|)`).
pub fn rotation_angle(a: &UnitQuaternion<f64>, b: &UnitQuaternion<f64>) -> f64 {
    let d = a.inverse() * b;
    2.0 * d.imag().norm().atan2(d.w.abs())
}

/// The `k` candidates with the smallest distance (ties broken by index).
fn k_nearest(candidates: &[usize], dist: &[f64], k: usize) -> Vec<usize> {
    let mut c: Vec<usize> = candidates.to_vec();
    c.sort_by(|&a, &b| dist[a].total_cmp(&dist[b]).then(a.cmp(&b)));
    c.truncate(k);
    c
}

/// Indices of the 2-D convex hull vertices (Andrew's monotone chain); empty below 3 points or
/// when all points are collinear. DLO takes a 3-D hull of keyframe positions, which is degenerate
/// for a ground robot whose keyframes lie in a plane, so the hull is taken in x–y.
pub fn convex_hull_2d(p: &[[f64; 2]]) -> Vec<usize> {
    if p.len() < 3 {
        return Vec::new();
    }
    let mut idx: Vec<usize> = (0..p.len()).collect();
    idx.sort_by(|&a, &b| {
        p[a][0]
            .total_cmp(&p[b][0])
            .then(p[a][1].total_cmp(&p[b][1]))
    });
    let cross = |o: usize, a: usize, b: usize| {
        (p[a][0] - p[o][0]) * (p[b][1] - p[o][1]) - (p[a][1] - p[o][1]) * (p[b][0] - p[o][0])
    };
    let mut hull: Vec<usize> = Vec::new();
    for pass in 0..2 {
        let start = hull.len();
        let seq: Vec<usize> = if pass == 0 {
            idx.clone()
        } else {
            idx.iter().rev().copied().collect()
        };
        for &i in &seq {
            while hull.len() >= start + 2
                && cross(hull[hull.len() - 2], hull[hull.len() - 1], i) <= 1e-12
            {
                hull.pop();
            }
            hull.push(i);
        }
        hull.pop();
    }
    if hull.len() < 3 {
        return Vec::new();
    }
    hull
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn hull_of_square_with_interior_points() {
        let p = [
            [0.0, 0.0],
            [1.0, 0.0],
            [0.5, 0.5],
            [1.0, 1.0],
            [0.0, 1.0],
            [0.2, 0.7],
            [0.5, 0.0],
        ];
        let mut h = convex_hull_2d(&p);
        h.sort();
        assert_eq!(h, vec![0, 1, 3, 4]);
        assert!(convex_hull_2d(&[[0.0, 0.0], [1.0, 1.0], [2.0, 2.0]]).is_empty());
    }

    #[test]
    fn knn_is_ordered_and_truncated() {
        let d = [3.0, 1.0, 2.0, 0.5];
        assert_eq!(k_nearest(&[0, 1, 2, 3], &d, 2), vec![3, 1]);
        assert_eq!(k_nearest(&[0, 2], &d, 5), vec![2, 0]);
    }
}
