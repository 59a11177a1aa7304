//! Benchmarks, not tests: `#[ignore]`d, run by `scripts/gicp_compare.py` in release mode:
//! `cargo test --release -p slam --test lidar3d_bench -- --ignored --nocapture --test-threads 1`.
//! Each prints one `BENCH {json}` line; nothing here asserts on time.

use std::path::Path;
use std::time::Instant;

use nalgebra::{Isometry3, Matrix4};
use sim::vlp16::{Aabb, Vlp16Config, World3, simulate, waypoint_trajectory};
use slam::lidar3d::{
    CovCloud, GicpParams, Odometry, OdometryConfig, align, read_cloud, voxel_grid,
};

const DATA: &str = "../shared/data/real/lidar3d";

fn data_dir(sub: &str) -> Option<std::path::PathBuf> {
    let p = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("..")
        .join(DATA)
        .join(sub);
    if p.is_dir() {
        Some(p)
    } else {
        eprintln!("skipping: {} not found", p.display());
        None
    }
}

fn one_thread<T: Send>(f: impl FnOnce() -> T + Send) -> T {
    rayon::ThreadPoolBuilder::new()
        .num_threads(1)
        .build()
        .expect("rayon pool")
        .install(f)
}

/// CPU time of the calling thread in seconds (Linux `/proc/thread-self/schedstat`, ns on CPU),
/// so that time the shared box gives to other processes is not counted; `None` elsewhere.
fn thread_cpu_seconds() -> Option<f64> {
    let s = std::fs::read_to_string("/proc/thread-self/schedstat").ok()?;
    let ns: f64 = s.split_whitespace().next()?.parse().ok()?;
    Some(ns * 1e-9)
}

/// Thread CPU time where the OS reports it, else wall time.
struct Clock(Instant, Option<f64>);

impl Clock {
    fn start() -> Self {
        Clock(Instant::now(), thread_cpu_seconds())
    }

    fn seconds(&self) -> f64 {
        match (self.1, thread_cpu_seconds()) {
            (Some(a), Some(b)) => b - a,
            _ => self.0.elapsed().as_secs_f64(),
        }
    }
}

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

fn read_matrix(path: &Path) -> Matrix4<f64> {
    let text = std::fs::read_to_string(path).expect("reference transform");
    let v: Vec<f64> = text
        .split_whitespace()
        .map(|t| t.parse().expect("number"))
        .collect();
    Matrix4::from_row_slice(&v[..16])
}

fn iso_error(a: &Isometry3<f64>, b: &Matrix4<f64>) -> (f64, f64) {
    let d = a.to_homogeneous().try_inverse().expect("invertible") * b;
    let t = d.fixed_view::<3, 1>(0, 3).norm();
    let r = d.fixed_view::<3, 3>(0, 0).into_owned();
    let ang = ((r.trace() - 1.0) / 2.0).clamp(-1.0, 1.0).acos();
    (t, ang)
}

/// small_gicp's `align()` settings: voxel 0.25, k = 10 covariances, max correspondence 1 m,
/// 20 LM iterations, 0.1° / 1 mm convergence, one thread.
#[test]
#[ignore]
fn bench_small_gicp_pair() {
    let Some(dir) = data_dir("small_gicp") else {
        return;
    };
    let src_raw = read_cloud(&dir.join("source.ply")).expect("source.ply");
    let tgt_raw = read_cloud(&dir.join("target.ply")).expect("target.ply");
    let reference = read_matrix(&dir.join("T_target_source.txt"));
    let params = GicpParams::default();
    let reps = 15;
    let (mut t_pre, mut t_reg, mut t_all) = (Vec::new(), Vec::new(), Vec::new());
    let mut last = None;
    for _ in 0..reps {
        let (pre, reg, res) = one_thread(|| {
            let t0 = Instant::now();
            let tgt = CovCloud::new(voxel_grid(&tgt_raw, 0.25), 10).expect("target");
            let src = CovCloud::new(voxel_grid(&src_raw, 0.25), 10).expect("source");
            let t1 = Instant::now();
            let r = align(&src, &tgt, &Isometry3::identity(), &params);
            let t2 = Instant::now();
            (
                (t1 - t0).as_secs_f64(),
                (t2 - t1).as_secs_f64(),
                (r, src.len(), tgt.len()),
            )
        });
        t_pre.push(pre * 1e3);
        t_reg.push(reg * 1e3);
        t_all.push((pre + reg) * 1e3);
        last = Some(res);
    }
    let Some((r, ns, nt)) = last else { return };
    let (et, er) = iso_error(&r.target_from_source, &reference);
    let m = r.target_from_source.to_homogeneous();
    println!(
        "BENCH {{\"name\":\"small_gicp_pair\",\"source_points\":{ns},\"target_points\":{nt},\"iterations\":{},\"converged\":{},\"trans_err_m\":{et:.6e},\"rot_err_rad\":{er:.6e},\"preprocess_ms\":{:.3},\"register_ms\":{:.3},\"total_ms\":{:.3},\"T\":{:?}}}",
        r.iterations,
        r.converged,
        median(t_pre),
        median(t_reg),
        median(t_all),
        m.transpose().as_slice()
    );
}

/// Frame-to-frame motion on the 4 KITTI frames: S2S GICP (voxel 0.25, k 10, 1 m) and the full
/// DLO odometry with default settings.
#[test]
#[ignore]
fn bench_kitti_frames() {
    let Some(dir) = data_dir("kitti_patchwork") else {
        return;
    };
    let frames: Vec<Vec<[f32; 3]>> = (0..4)
        .map(|i| read_cloud(&dir.join(format!("{i:06}.bin"))).expect("kitti frame"))
        .collect();
    let cfg = default_cfg();
    let guess = cfg.s2s_guess;
    let mut odo = Odometry::new(cfg);
    let mut poses = Vec::new();
    let mut times = Vec::new();
    for f in &frames {
        let s = one_thread(|| odo.process(f)).expect("odometry");
        times.push(s.seconds * 1e3);
        poses.push(s.world_from_sensor);
        eprintln!(
            "kitti frame: {} raw → {} cropped → {} voxelised",
            s.raw_points, s.cropped_points, s.filtered_points
        );
    }
    let mut s2s = Vec::new();
    for w in frames.windows(2) {
        let tgt = CovCloud::new(voxel_grid(&crop(&w[0]), 0.25), 10).expect("target");
        let src = CovCloud::new(voxel_grid(&crop(&w[1]), 0.25), 10).expect("source");
        let r = align(&src, &tgt, &Isometry3::identity(), &GicpParams::default());
        s2s.push(r.target_from_source);
    }
    let fmt = |v: &[Isometry3<f64>]| -> String {
        let items: Vec<String> = v
            .iter()
            .map(|t| {
                let (_, _, yaw) = t.rotation.euler_angles();
                format!(
                    "[{:.5},{:.5},{:.5},{:.5}]",
                    t.translation.x, t.translation.y, t.translation.z, yaw
                )
            })
            .collect();
        format!("[{}]", items.join(","))
    };
    let rel: Vec<Isometry3<f64>> = poses.windows(2).map(|w| w[0].inverse() * w[1]).collect();
    println!(
        "BENCH {{\"name\":\"kitti_frames\",\"s2s_guess\":\"{guess:?}\",\"dlo_rel\":{},\"s2s_rel\":{},\"dlo_ms\":{:?}}}",
        fmt(&rel),
        fmt(&s2s),
        times
            .iter()
            .map(|t| (t * 1000.0).round() / 1000.0)
            .collect::<Vec<_>>()
    );
}

fn crop(p: &[[f32; 3]]) -> Vec<[f32; 3]> {
    slam::lidar3d::crop_box(p, 1.0)
}

/// Per-scan odometry time on full-resolution synthetic VLP-16 sweeps (0.2° azimuth, 28,800
/// beams) in an indoor flat, one thread, DLO defaults. Wall time (`ms_*`, what the stage split
/// uses) and the thread's CPU time (`cpu_ms_*`, immune to other load on a shared box).
#[test]
#[ignore]
fn bench_vlp16_odometry() {
    let poly = [
        [0.0, 0.0],
        [12.0, 0.0],
        [12.0, 5.0],
        [7.0, 5.0],
        [7.0, 10.0],
        [0.0, 10.0],
    ];
    let boxes = vec![
        Aabb {
            min: [3.0, 0.0, 0.0],
            max: [4.0, 0.6, 1.0],
        },
        Aabb {
            min: [10.5, 3.8, 0.0],
            max: [12.0, 5.0, 2.0],
        },
        Aabb {
            min: [0.0, 6.0, 0.0],
            max: [0.8, 7.5, 1.8],
        },
    ];
    let w = World3::from_polygon(&poly, 2.7, boxes).expect("world");
    run_vlp16(
        "vlp16_odometry",
        &w,
        &FLAT_WAYPOINTS,
        0.5f64.to_radians(),
        default_cfg(),
    );
}

const FLAT_WAYPOINTS: [[f64; 2]; 5] = [[2.0, 2.0], [9.5, 2.0], [9.5, 3.2], [4.5, 3.2], [4.5, 8.0]];

/// The configuration the VLP-16 and KITTI benches run: the defaults, `GANSLAM_S2S_GUESS=identity`
/// or `constant_velocity` overriding the S2S guess and `GANSLAM_SCAN_TO_SCAN=false` skipping S2S
/// (to compare the variants on the same binary).
fn default_cfg() -> OdometryConfig {
    let mut cfg = OdometryConfig::default();
    if let Ok(g) = std::env::var("GANSLAM_S2S_GUESS") {
        cfg.s2s_guess = serde_json::from_value(serde_json::Value::String(g.clone()))
            .unwrap_or_else(|e| panic!("GANSLAM_S2S_GUESS={g}: {e}"));
    }
    if let Ok(v) = std::env::var("GANSLAM_SCAN_TO_SCAN") {
        cfg.scan_to_scan = v
            .parse()
            .unwrap_or_else(|e| panic!("GANSLAM_SCAN_TO_SCAN={v}: {e} (true or false)"));
    }
    cfg
}

/// The size: a VLP-16 in a 48 × 36 m L-shaped hall (9 m high, rack rows and pillars)
/// leaves ≈ 7,500 points after the 0.25 m voxel grid. Same settings as `bench_vlp16_odometry`.
#[test]
#[ignore]
fn bench_vlp16_odometry_large() {
    let (w, wp) = hall();
    run_vlp16(
        "vlp16_odometry_large",
        &w,
        &wp,
        0.5f64.to_radians(),
        default_cfg(),
    );
}

/// Writes the large-hall sweeps for `scripts/gicp_compare.py`'s per-scan small_gicp run, into
/// `$GANSLAM_HALL_DUMP` (skips without it): `NNNNNN.bin` (raw sweeps, KITTI layout with zero
/// intensity), `keyframes.txt` (the indices of the scans where our odometry made a keyframe)
/// and `truth.txt` (the simulator's poses relative to the first, one row-major 3×4 per scan).
#[test]
#[ignore]
fn dump_hall_sweeps() {
    let Some(dir) = std::env::var_os("GANSLAM_HALL_DUMP") else {
        eprintln!("skipping: set GANSLAM_HALL_DUMP to a folder");
        return;
    };
    let dir = std::path::PathBuf::from(dir);
    std::fs::create_dir_all(&dir).expect("dump folder");
    let (w, wp) = hall();
    let (truth, clouds) = bench_sweeps(&w, &wp, 0.5f64.to_radians(), usize::MAX);
    let mut odo = Odometry::new(default_cfg());
    let (mut keys, mut gt) = (String::new(), String::new());
    let row = |t: &Isometry3<f64>| {
        let m = t.to_homogeneous();
        let v: Vec<String> = (0..3)
            .flat_map(|r| (0..4).map(move |k| (r, k)))
            .map(|(r, k)| format!("{:.9}", m[(r, k)]))
            .collect();
        v.join(" ") + "\n"
    };
    let first_from_world = truth[0].inverse();
    // One single-thread pool for the whole run, as the benches use.
    one_thread(|| {
        for (i, (c, t)) in clouds.iter().zip(&truth).enumerate() {
            let s = odo.process(c).expect("odometry");
            gt.push_str(&row(&(first_from_world * t)));
            if s.new_keyframe {
                keys.push_str(&format!("{i}\n"));
            }
            std::fs::write(
                dir.join(format!("{i:06}.bin")),
                slam::lidar3d::io::kitti_bin_bytes(c),
            )
            .expect("write sweep");
        }
    });
    std::fs::write(dir.join("keyframes.txt"), keys).expect("write keyframes");
    std::fs::write(dir.join("truth.txt"), gt).expect("write truth");
    println!("wrote {} sweeps to {}", clouds.len(), dir.display());
}

/// The large-hall world and its waypoints.
fn hall() -> (World3, [[f64; 2]; 4]) {
    let poly = [
        [0.0, 0.0],
        [48.0, 0.0],
        [48.0, 21.6],
        [31.2, 21.6],
        [31.2, 36.0],
        [0.0, 36.0],
    ];
    let mut boxes = Vec::new();
    // Rack rows and pillars: vertical structure at every range, as in a warehouse.
    for (row, y) in [(0, 13.2), (1, 28.8)] {
        for i in 0..5 - 2 * row {
            let x = 6.0 + 7.8 * i as f64;
            boxes.push(Aabb {
                min: [x, y, 0.0],
                max: [x + 3.0, y + 1.2, 2.5],
            });
        }
    }
    for i in 0..4 {
        for j in 0..2 {
            let (x, y) = (3.6 + 36.0 * j as f64, 3.6 + 4.8 * i as f64);
            boxes.push(Aabb {
                min: [x, y, 0.0],
                max: [x + 0.5, y + 0.5, 9.0],
            });
        }
    }
    let w = World3::from_polygon(&poly, 9.0, boxes).expect("world");
    (w, [[7.2, 8.0], [26.4, 8.0], [26.4, 10.0], [17.6, 10.0]])
}

/// Stage costs on the first 40 large-hall sweeps, each the best of 7 one-thread runs (the
/// minimum is what a quiet core gives, whatever the load on a shared box): covariances
/// (`CovCloud::new`, k = 10) and S2S GICP between consecutive sweeps from identity.
#[test]
#[ignore]
fn micro_hall_stages() {
    let (w, wp) = hall();
    let (_, clouds) = bench_sweeps(&w, &wp, 0.5f64.to_radians(), 40);
    let cfg = OdometryConfig::default();
    let filtered: Vec<Vec<[f32; 3]>> = clouds
        .iter()
        .map(|c| {
            voxel_grid(
                &slam::lidar3d::crop_box(c, cfg.crop_half_size),
                cfg.scan_voxel,
            )
        })
        .collect();
    let best =
        |f: &(dyn Fn() -> f64 + Sync)| (0..7).map(|_| one_thread(f)).fold(f64::INFINITY, f64::min);
    let t_cov = best(&|| {
        let t = Clock::start();
        for f in &filtered {
            std::hint::black_box(CovCloud::new(f.clone(), cfg.s2s_k).expect("cov"));
        }
        t.seconds()
    });
    let scans: Vec<CovCloud> = filtered
        .iter()
        .map(|f| CovCloud::new(f.clone(), cfg.s2s_k).expect("cov"))
        .collect();
    let iters = std::sync::atomic::AtomicUsize::new(0);
    let t_s2s = best(&|| {
        let t = Clock::start();
        let mut it = 0;
        for p in scans.windows(2) {
            it += align(&p[1], &p[0], &Isometry3::identity(), &cfg.s2s).iterations;
        }
        iters.store(it, std::sync::atomic::Ordering::Relaxed);
        t.seconds()
    });
    // The same pairs from the constant-velocity guess: each pair starts from the previous
    // pair's answer (S2S only, so the guess does not depend on S2M).
    let iters_cv = std::sync::atomic::AtomicUsize::new(0);
    let t_s2s_cv = best(&|| {
        let t = Clock::start();
        let mut it = 0;
        let mut guess = Isometry3::identity();
        for p in scans.windows(2) {
            let r = align(&p[1], &p[0], &guess, &cfg.s2s);
            it += r.iterations;
            guess = r.target_from_source;
        }
        iters_cv.store(it, std::sync::atomic::Ordering::Relaxed);
        t.seconds()
    });
    let n = filtered.len() as f64;
    let per_pair = |v: &std::sync::atomic::AtomicUsize| {
        v.load(std::sync::atomic::Ordering::Relaxed) as f64 / (n - 1.0)
    };
    println!(
        "BENCH {{\"name\":\"hall_stages\",\"points_mean\":{:.0},\"cov_ms\":{:.3},\"s2s_ms\":{:.3},\"s2s_iterations_mean\":{:.2},\"s2s_cv_ms\":{:.3},\"s2s_cv_iterations_mean\":{:.2}}}",
        filtered.iter().map(|f| f.len()).sum::<usize>() as f64 / n,
        t_cov * 1e3 / n,
        t_s2s * 1e3 / (n - 1.0),
        per_pair(&iters),
        t_s2s_cv * 1e3 / (n - 1.0),
        per_pair(&iters_cv)
    );
}

/// The benches' drive through `wp` (sensor 0.8 m up, a pose every 0.1 m or 0.1 rad, seeded
/// roll/pitch wobble of σ `tilt`), its first `n` poses at most, and their VLP-16 sweeps (seed 1).
fn bench_sweeps(
    w: &World3,
    wp: &[[f64; 2]],
    tilt: f64,
    n: usize,
) -> (Vec<Isometry3<f64>>, Vec<Vec<[f32; 3]>>) {
    let mut truth = waypoint_trajectory(wp, 0.8, 0.1, 0.1, tilt, 2);
    truth.truncate(n);
    let clouds = simulate(
        w,
        &truth,
        &Vlp16Config {
            seed: 1,
            ..Default::default()
        },
    )
    .expect("sim");
    (truth, clouds)
}

fn run_vlp16(name: &str, w: &World3, wp: &[[f64; 2]], tilt: f64, cfg: OdometryConfig) {
    let (truth, clouds) = bench_sweeps(w, wp, tilt, usize::MAX);
    let (guess, s2s_on) = (cfg.s2s_guess, cfg.scan_to_scan);
    let mut odo = Odometry::new(cfg);
    let mut times = Vec::new();
    let mut npts = Vec::new();
    let mut se = 0.0;
    let mut stages = [0.0f64; 6];
    let (mut s2s_it, mut s2m_it) = (0usize, 0usize);
    let mut cpu_ms = Vec::new();
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(1)
        .build()
        .expect("rayon pool");
    for (c, t) in clouds.iter().zip(&truth) {
        let (s, cpu) = pool.install(|| {
            let c0 = thread_cpu_seconds();
            let s = odo.process(c);
            (s, thread_cpu_seconds().zip(c0).map(|(b, a)| b - a))
        });
        let s = s.expect("odometry");
        if let Some(cpu) = cpu {
            cpu_ms.push(cpu * 1e3);
        }
        for (a, b) in stages.iter_mut().zip(s.stage_seconds) {
            *a += b * 1e3 / clouds.len() as f64;
        }
        s2s_it += s.s2s_iterations;
        s2m_it += s.s2m_iterations;
        times.push(s.seconds * 1e3);
        npts.push(s.filtered_points as f64);
        let e = truth[0] * s.world_from_sensor;
        se += (e.translation.vector - t.translation.vector).norm_squared();
    }
    let n = times.len();
    let mean = times.iter().sum::<f64>() / n as f64;
    println!(
        "BENCH {{\"name\":\"{name}\",\"s2s_guess\":\"{guess:?}\",\"scan_to_scan\":{s2s_on},\"scans\":{n},\"raw_points\":{},\"filtered_points_median\":{},\"ms_median\":{:.3},\"ms_mean\":{mean:.3},\"ms_p90\":{:.3},\"cpu_ms_median\":{:.3},\"cpu_ms_mean\":{:.3},\"keyframes\":{},\"ate_m\":{:.6},\"s2s_iterations_mean\":{:.2},\"s2m_iterations_mean\":{:.2},\"stage_ms_mean\":{:?}}}",
        clouds[0].len(),
        median(npts),
        median(times.clone()),
        {
            let mut t = times.clone();
            t.sort_by(f64::total_cmp);
            t[(n * 9) / 10]
        },
        if cpu_ms.is_empty() {
            f64::NAN
        } else {
            median(cpu_ms.clone())
        },
        cpu_ms.iter().sum::<f64>() / cpu_ms.len().max(1) as f64,
        odo.num_keyframes(),
        (se / n as f64).sqrt(),
        s2s_it as f64 / n as f64,
        s2m_it as f64 / n as f64,
        stages.map(|v| (v * 1000.0).round() / 1000.0)
    );
}

#[test]
#[ignore]
fn micro_knn() {
    use kiddo::SquaredEuclidean;
    use std::num::NonZeroUsize;
    let Some(dir) = data_dir("small_gicp") else {
        return;
    };
    let pts = voxel_grid(&read_cloud(&dir.join("source.ply")).expect("ply"), 0.25);
    let tb = Instant::now();
    let tree = slam::lidar3d::cov::build_tree(&pts).expect("tree");
    let t_build = tb.elapsed().as_secs_f64();
    let t0 = Instant::now();
    let mut s = 0usize;
    for p in &pts {
        s += tree
            .query(p)
            .nearest_n::<SquaredEuclidean<f32>>(NonZeroUsize::new(10).unwrap())
            .execute()
            .len();
    }
    let t1 = Instant::now();
    for p in &pts {
        s += tree
            .query(p)
            .nearest_one::<SquaredEuclidean<f32>>()
            .execute()
            .item as usize;
    }
    let t2 = Instant::now();
    let c = one_thread(|| slam::lidar3d::cov::covariances(&pts, &tree, 10));
    let t3 = Instant::now();
    // The voxel-hash path CovCloud uses, against the tree-only path: same neighbours. Best of
    // 5 on one thread each, alternating, since one shot on a shared box is noise.
    let cloud = CovCloud::new(pts.clone(), 10).expect("cloud");
    let (mut best_tree, mut best_grid) = (f64::INFINITY, f64::INFINITY);
    let mut cg = Vec::new();
    for _ in 0..5 {
        let (ct, tt) = one_thread(|| {
            let t = Instant::now();
            let c = slam::lidar3d::cov::covariances(&pts, &tree, 10);
            (c, t.elapsed().as_secs_f64())
        });
        let (g, tg) = one_thread(|| {
            let t = Instant::now();
            let c = slam::lidar3d::cov::covariances_with(&pts, &tree, cloud.grid.as_ref(), 10);
            (c, t.elapsed().as_secs_f64())
        });
        best_tree = best_tree.min(tt);
        best_grid = best_grid.min(tg);
        assert_eq!(ct.len(), g.len());
        cg = g;
    }
    let max_diff = c
        .iter()
        .zip(&cg)
        .map(|(a, b)| (a - b).abs().max())
        .fold(0.0, f64::max);
    println!(
        "covs best of 5: tree {:.3} us/pt, voxel hash {:.3} us/pt (max |Δ| {max_diff:.1e})",
        best_tree * 1e6 / pts.len() as f64,
        best_grid * 1e6 / pts.len() as f64
    );
    println!(
        "n={} tree build {:.3} us/pt, knn10 {:.3} us/q, nn1 {:.3} us/q, covs {:.3} us/pt {s} {}",
        pts.len(),
        t_build * 1e6 / pts.len() as f64,
        (t1 - t0).as_secs_f64() * 1e6 / pts.len() as f64,
        (t2 - t1).as_secs_f64() * 1e6 / pts.len() as f64,
        (t3 - t2).as_secs_f64() * 1e6 / pts.len() as f64,
        c.len()
    );
}
