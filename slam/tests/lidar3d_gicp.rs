//! GICP recovers known rigid transforms; filters keep the expected counts.

use nalgebra::{Isometry3, Point3, Translation3, UnitQuaternion};
use rand::{Rng as _, SeedableRng as _};
use rand_chacha::ChaCha8Rng;
use slam::lidar3d::{CovCloud, GicpParams, align, crop_box, voxel_grid};

/// A structured scene: floor, three walls, a box and a pole, sampled randomly (seeded), so every
/// direction of SE(3) is constrained.
fn scene(seed: u64, n: usize) -> Vec<[f32; 3]> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut pts = Vec::with_capacity(n);
    for i in 0..n {
        let (u, v): (f64, f64) = (rng.random_range(0.0..1.0), rng.random_range(0.0..1.0));
        let p = match i % 6 {
            0 => [u * 10.0 - 5.0, v * 8.0 - 4.0, -1.0], // floor
            1 => [-5.0, v * 8.0 - 4.0, u * 3.0 - 1.0],  // wall x = -5
            2 => [u * 10.0 - 5.0, 4.0, v * 3.0 - 1.0],  // wall y = 4
            3 => [5.0 - 0.5 * v, u * 8.0 - 4.0, v * 3.0 - 1.0], // slanted wall
            4 => [1.0 + u, -2.0, -1.0 + v * 1.2],       // box face
            _ => {
                let a = u * std::f64::consts::TAU;
                [-2.0 + 0.2 * a.cos(), 1.0 + 0.2 * a.sin(), v * 3.0 - 1.0] // pole
            }
        };
        pts.push([p[0] as f32, p[1] as f32, p[2] as f32]);
    }
    pts
}

fn transform(t: &Isometry3<f64>, pts: &[[f32; 3]]) -> Vec<[f32; 3]> {
    pts.iter()
        .map(|p| {
            let q = t * Point3::new(p[0] as f64, p[1] as f64, p[2] as f64);
            [q.x as f32, q.y as f32, q.z as f32]
        })
        .collect()
}

fn pose_error(a: &Isometry3<f64>, b: &Isometry3<f64>) -> (f64, f64) {
    let d = a.inverse() * b;
    (d.translation.vector.norm(), d.rotation.angle())
}

#[test]
fn recovers_a_known_rigid_transform_to_1e4() {
    let target_pts = scene(1, 6000);
    let target_from_source = Isometry3::from_parts(
        Translation3::new(0.32, -0.21, 0.08),
        UnitQuaternion::from_euler_angles(0.02, -0.03, 0.15),
    );
    // source = target expressed in the source frame: p_s = source_from_target * p_t.
    let source_pts = transform(&target_from_source.inverse(), &target_pts);
    let target = CovCloud::new(target_pts, 20).unwrap();
    let source = CovCloud::new(source_pts, 20).unwrap();
    let params = GicpParams {
        rotation_eps: 1e-7,
        translation_eps: 1e-7,
        max_iterations: 50,
        ..GicpParams::default()
    };
    let r = align(&source, &target, &Isometry3::identity(), &params);
    let (et, er) = pose_error(&r.target_from_source, &target_from_source);
    assert!(r.converged, "{r:?}");
    assert!(et < 1e-4, "translation error {et}");
    assert!(er < 1e-4, "rotation error {er}");
    assert!(r.num_inliers > 5900, "{}", r.num_inliers);
    // A wrong answer must be measurably wrong: a far start with a short correspondence
    // distance cannot converge to the truth.
    let short = GicpParams {
        max_correspondence_distance: 0.05,
        max_iterations: 3,
        ..params
    };
    let bad = align(&source, &target, &Isometry3::identity(), &short);
    assert!(pose_error(&bad.target_from_source, &target_from_source).0 > 1e-3);
}

#[test]
fn noisy_partial_overlap_and_thread_independence() {
    let full = scene(2, 8000);
    let mut rng = ChaCha8Rng::seed_from_u64(7);
    let target_from_source = Isometry3::from_parts(
        Translation3::new(-0.4, 0.25, 0.0),
        UnitQuaternion::from_euler_angles(0.0, 0.0, -0.2),
    );
    // Different samples of the same scene with 1 cm noise; source misses the slanted wall.
    let target_pts: Vec<[f32; 3]> = full[..4000].to_vec();
    let src_world: Vec<[f32; 3]> = scene(3, 6000)
        .into_iter()
        .enumerate()
        .filter(|(i, _)| i % 6 != 3)
        .map(|(_, p)| {
            let mut q = p;
            for v in &mut q {
                *v += rng.random_range(-0.01f32..0.01);
            }
            q
        })
        .collect();
    let source_pts = transform(&target_from_source.inverse(), &src_world);
    let target = CovCloud::new(target_pts, 20).unwrap();
    let source = CovCloud::new(source_pts, 20).unwrap();
    let params = GicpParams::default();
    let r = align(&source, &target, &Isometry3::identity(), &params);
    let (et, er) = pose_error(&r.target_from_source, &target_from_source);
    assert!(et < 0.01 && er < 0.2f64.to_radians(), "{et} {er}");
    // Deterministic reduction: one thread gives the same bits as many.
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(1)
        .build()
        .unwrap();
    let r1 = pool.install(|| align(&source, &target, &Isometry3::identity(), &params));
    assert_eq!(r1.target_from_source, r.target_from_source);
}

#[test]
fn filters_reduce_counts_as_dlo() {
    let pts = scene(4, 30_000);
    let near: Vec<[f32; 3]> = (0..500).map(|i| [0.001 * i as f32, -0.5, 0.3]).collect();
    let all: Vec<[f32; 3]> = pts.iter().chain(&near).copied().collect();
    let cropped = crop_box(&all, 1.0);
    assert_eq!(
        cropped.len(),
        pts.iter()
            .filter(|p| p.iter().any(|v| v.abs() > 1.0))
            .count()
    );
    let v = voxel_grid(&cropped, 0.25);
    assert!(v.len() < cropped.len() / 2 && v.len() > 1000, "{}", v.len());
    // Voxels are at most one per 0.25 m cell.
    let mut keys: Vec<(i64, i64, i64)> = v
        .iter()
        .map(|p| {
            (
                (p[0] / 0.25).floor() as i64,
                (p[1] / 0.25).floor() as i64,
                (p[2] / 0.25).floor() as i64,
            )
        })
        .collect();
    let n = keys.len();
    keys.sort();
    keys.dedup();
    assert_eq!(keys.len(), n);
}

/// A guess whose quaternion has drifted off the unit sphere (composing poses with their
/// inverses, as the constant-velocity guess does, multiplies the norm error, see the README)
/// must be read as the rotation it denotes, not as a rotation scaled by |q|²: the answer is the
/// truth and its quaternion is unit.
#[test]
fn non_unit_guess_quaternion_is_normalised() {
    let target_pts = scene(5, 6000);
    let target_from_source = Isometry3::from_parts(
        Translation3::new(0.10, 0.01, -0.002),
        UnitQuaternion::from_euler_angles(0.004, -0.003, 0.01),
    );
    let source_pts = transform(&target_from_source.inverse(), &target_pts);
    let target = CovCloud::new(target_pts, 20).unwrap();
    let source = CovCloud::new(source_pts, 20).unwrap();
    // Near the truth but 1 % off the unit sphere: as a rotation matrix it would shrink the
    // cloud by 2 %, ≈ 10 cm at 5 m.
    let drifted = UnitQuaternion::new_unchecked(
        UnitQuaternion::from_euler_angles(0.0, 0.0, 0.012).into_inner() * 0.99,
    );
    let guess = Isometry3::from_parts(Translation3::new(0.09, 0.0, 0.0), drifted);
    let params = GicpParams {
        rotation_eps: 1e-7,
        translation_eps: 1e-7,
        max_iterations: 50,
        ..GicpParams::default()
    };
    let r = align(&source, &target, &guess, &params);
    let (et, er) = pose_error(&r.target_from_source, &target_from_source);
    assert!(et < 1e-4, "translation error {et}");
    assert!(er < 1e-4, "rotation error {er}");
    let qn = r.target_from_source.rotation.quaternion().norm();
    assert!((qn - 1.0).abs() < 1e-12, "|q| = {qn}");
}
