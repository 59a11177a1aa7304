//! Fuzzing that stays: every parser of the project is fed seeded mutations of real, bundled
//! inputs (docs/reliability.md). A case passes when the parser returns, with `Ok` or a clean
//! error; a panic, an abort or a case running past [`HANG_SECS`] fails the run with the target,
//! the case number and the seed to replay it.
//!
//! The CI-sized run is `cargo test --test fuzz` (`CASES` cases per target, a few seconds each);
//! `GANSLAM_FUZZ_CASES=N GANSLAM_FUZZ_SEED=S cargo test --release --test fuzz -- --nocapture`
//! runs longer and prints the figures reported in docs/benchmarks/reliability.md.
use std::panic::{AssertUnwindSafe, catch_unwind};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// Cases per target in the CI-sized run.
const CASES: u64 = 400;
/// A case running longer than this is a hang.
const HANG_SECS: u64 = 20;

fn repo() -> &'static Path {
    Path::new(env!("CARGO_MANIFEST_DIR"))
}

fn cases() -> u64 {
    std::env::var("GANSLAM_FUZZ_CASES")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(CASES)
}

fn base_seed() -> u64 {
    std::env::var("GANSLAM_FUZZ_SEED")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(29)
}

/// Numbers that break size and range checks when written into a text field.
const BOUNDARY: &[&str] = &[
    "0",
    "-1",
    "1e-300",
    "1e300",
    "1e20",
    "NaN",
    "inf",
    "-0",
    "4294967296",
    "18446744073709551615",
    "99999999999",
    "0.001",
    "1e5",
];

/// One seeded mutation of `seed`: 1 to 4 edits among bit flips, byte boundaries, truncation,
/// insertion, chunk duplication and (in text) replacing a number with a boundary number.
fn mutate(seed: &[u8], rng: &mut ChaCha8Rng) -> Vec<u8> {
    let mut b = seed.to_vec();
    for _ in 0..rng.random_range(1..=4) {
        let n = b.len();
        match rng.random_range(0..7) {
            0 if n > 0 => {
                let i = rng.random_range(0..n);
                b[i] ^= 1 << rng.random_range(0..8);
            }
            1 if n > 0 => {
                let i = rng.random_range(0..n);
                b[i] = [0u8, 0xff, 0x7f, 0x80, b'9', b'-', b'.', b'\n'][rng.random_range(0..8)];
            }
            2 => b.truncate(rng.random_range(0..=n)),
            3 => {
                let i = rng.random_range(0..=n);
                let k = rng.random_range(1..=8);
                let ins: Vec<u8> = (0..k).map(|_| rng.random()).collect();
                b.splice(i..i, ins);
            }
            4 if n > 0 => {
                let i = rng.random_range(0..n);
                let j = (i + rng.random_range(1..=64)).min(n);
                let chunk = b[i..j].to_vec();
                let at = rng.random_range(0..=b.len());
                b.splice(at..at, chunk);
            }
            _ => replace_number(&mut b, rng),
        }
    }
    b
}

/// Replace one run of digits (with its sign, point and exponent) by a boundary number.
fn replace_number(b: &mut Vec<u8>, rng: &mut ChaCha8Rng) {
    let starts: Vec<usize> = (0..b.len())
        .filter(|&i| b[i].is_ascii_digit() && (i == 0 || !b[i - 1].is_ascii_digit()))
        .collect();
    if starts.is_empty() {
        return;
    }
    let s = starts[rng.random_range(0..starts.len())];
    let mut e = s;
    while e < b.len() && (b[e].is_ascii_digit() || b".eE+-".contains(&b[e])) {
        e += 1;
    }
    let s = if s > 0 && b[s - 1] == b'-' { s - 1 } else { s };
    let with = BOUNDARY[rng.random_range(0..BOUNDARY.len())]
        .as_bytes()
        .to_vec();
    b.splice(s..e, with);
}

/// What one target saw.
#[derive(Debug, Default)]
struct Figures {
    cases: u64,
    ok: u64,
    errors: u64,
    panics: Vec<String>,
    slowest_ms: f64,
}

/// Feed `cases()` mutations of `seeds` to `parse`; a watchdog ends the process on a hang.
fn fuzz(
    target: &str,
    seeds: &[Vec<u8>],
    n: u64,
    parse: impl Fn(&[u8]) -> Result<(), String>,
) -> Figures {
    assert!(!seeds.is_empty(), "{target}: no seeds");
    let mut fig = Figures::default();
    let started = Arc::new(AtomicU64::new(0));
    let done = Arc::new(AtomicU64::new(0));
    let epoch = Instant::now();
    let case_no = Arc::new(AtomicU64::new(0));
    let watchdog = {
        let (started, done, case_no) = (started.clone(), done.clone(), case_no.clone());
        let target = target.to_string();
        std::thread::spawn(move || {
            while done.load(Ordering::Relaxed) == 0 {
                std::thread::sleep(Duration::from_millis(200));
                let s = started.load(Ordering::Relaxed);
                let now = epoch.elapsed().as_millis() as u64;
                if s > 0 && now.saturating_sub(s) > HANG_SECS * 1000 {
                    eprintln!(
                        "HANG: target {target}, case {} (GANSLAM_FUZZ_SEED={}) ran over {HANG_SECS} s",
                        case_no.load(Ordering::Relaxed),
                        base_seed()
                    );
                    std::process::exit(3);
                }
            }
        })
    };
    let salt = target
        .bytes()
        .fold(0u64, |h, c| h.wrapping_mul(31).wrapping_add(c as u64));
    // Seeds themselves first (they must parse cleanly too), then mutations.
    let total = n.max(seeds.len() as u64);
    for case in 0..total {
        let mut rng = ChaCha8Rng::seed_from_u64(base_seed() ^ salt ^ case.wrapping_mul(0x9e37));
        let seed = &seeds[(case as usize) % seeds.len()];
        let input = if (case as usize) < seeds.len() {
            seed.clone()
        } else {
            mutate(seed, &mut rng)
        };
        case_no.store(case, Ordering::Relaxed);
        started.store(epoch.elapsed().as_millis().max(1) as u64, Ordering::Relaxed);
        let t = Instant::now();
        dump_case(target, "last", &input);
        let r = catch_unwind(AssertUnwindSafe(|| parse(&input)));
        fig.slowest_ms = fig.slowest_ms.max(t.elapsed().as_secs_f64() * 1e3);
        started.store(0, Ordering::Relaxed);
        fig.cases += 1;
        match r {
            Ok(Ok(())) => fig.ok += 1,
            Ok(Err(_)) => fig.errors += 1,
            Err(p) => {
                dump_case(target, case, &input);
                let msg = p
                    .downcast_ref::<String>()
                    .cloned()
                    .or_else(|| p.downcast_ref::<&str>().map(|s| s.to_string()))
                    .unwrap_or_default();
                fig.panics.push(format!("case {case}: {msg}"));
            }
        }
    }
    done.store(1, Ordering::Relaxed);
    let _ = watchdog.join();
    eprintln!(
        "fuzz {target}: {} cases, {} ok, {} clean errors, {} panics, slowest {:.1} ms",
        fig.cases,
        fig.ok,
        fig.errors,
        fig.panics.len(),
        fig.slowest_ms
    );
    fig
}

/// With `GANSLAM_FUZZ_DUMP=DIR`, every case's input is written to `DIR/TARGET-last.bin` before
/// it runs (an abort leaves it there) and a panicking one to `DIR/TARGET-CASE.bin`, so it can be
/// replayed through the command line with a backtrace.
fn dump_case(target: &str, case: impl std::fmt::Display, input: &[u8]) {
    if let Some(dir) = std::env::var_os("GANSLAM_FUZZ_DUMP") {
        let dir = PathBuf::from(dir);
        let _ = std::fs::create_dir_all(&dir);
        let _ = std::fs::write(dir.join(format!("{target}-{case}.bin")), input);
    }
}

/// Panics are caught and counted; the hook is silenced while fuzzing, then restored.
static HOOK: Mutex<()> = Mutex::new(());

/// A parser under test: Ok, or the error it gave.
type Probe = Box<dyn Fn(&[u8]) -> Result<(), String>>;

/// A fuzz target: name, seed inputs, parser.
type Target<'a> = (&'a str, Vec<Vec<u8>>, Probe);

fn run_targets(targets: Vec<Target>) {
    let _guard = HOOK.lock().unwrap_or_else(|e| e.into_inner());
    std::panic::set_hook(Box::new(|_| {}));
    let mut failed = Vec::new();
    let mut total = 0;
    for (name, seeds, parse) in &targets {
        let fig = fuzz(name, seeds, cases(), parse);
        total += fig.cases;
        for p in fig.panics.iter().take(3) {
            failed.push(format!("{name} {p}"));
        }
    }
    let _ = std::panic::take_hook();
    eprintln!("fuzz total: {total} cases, {} panics", failed.len());
    assert!(
        failed.is_empty(),
        "panics (GANSLAM_FUZZ_SEED={}):\n{}",
        base_seed(),
        failed.join("\n")
    );
}

fn read(p: impl AsRef<Path>) -> Vec<u8> {
    std::fs::read(repo().join(p)).unwrap()
}

/// The first `n` lines of a bundled text file.
fn head(p: &str, n: usize) -> Vec<u8> {
    let text = String::from_utf8(read(p)).unwrap();
    text.lines()
        .take(n)
        .map(|l| format!("{l}\n"))
        .collect::<String>()
        .into_bytes()
}

/// Parsers that read a path get the case written to one file of a scratch folder.
struct Scratch {
    dir: tempfile::TempDir,
}

impl Scratch {
    fn new() -> Self {
        Scratch {
            dir: tempfile::tempdir().unwrap(),
        }
    }

    fn put(&self, name: &str, bytes: &[u8]) -> PathBuf {
        let p = self.dir.path().join(name);
        std::fs::write(&p, bytes).unwrap();
        p
    }
}

fn err(e: impl std::fmt::Display) -> String {
    e.to_string()
}

fn sample_plans() -> Vec<Vec<u8>> {
    let mut v: Vec<PathBuf> = std::fs::read_dir(repo().join("houseexpo/samples"))
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|e| e == "json"))
        .collect();
    v.sort();
    v.iter()
        .take(3)
        .map(std::fs::read)
        .map(Result::unwrap)
        .collect()
}

fn cloud() -> Vec<[f32; 3]> {
    (0..40)
        .map(|i| {
            let a = i as f32 * 0.3;
            [3.0 * a.cos(), 3.0 * a.sin(), 0.1 * i as f32 - 1.0]
        })
        .collect()
}

#[test]
fn fuzz_map_files_and_plans() {
    let s = Arc::new(Scratch::new());
    let meta = ogm::GridMeta::new(12, 9, 0.05, ogm::Pose2::new(-0.3, 0.2, 0.0));
    let mut grid = ogm::TrinaryGrid::new(meta, ogm::Cell::Free);
    for (i, c) in grid.data_mut().iter_mut().enumerate() {
        if i % 7 == 0 {
            *c = ogm::Cell::Occupied;
        } else if i % 5 == 0 {
            *c = ogm::Cell::Unknown;
        }
    }
    let yaml = s.dir.path().join("seed.yaml");
    ogm::io::save_map(&yaml, &grid, &ogm::io::SaveOptions::default()).unwrap();
    let pgm = std::fs::read(s.dir.path().join("seed.pgm")).unwrap();
    let png = {
        let p = s.dir.path().join("seed_preview.png");
        ogm::io::write_png_preview(&p, &grid, &[]).unwrap();
        std::fs::read(p).unwrap()
    };
    let yaml_text = std::fs::read(&yaml).unwrap();
    let (s1, s2, s3) = (s.clone(), s.clone(), s.clone());
    run_targets(vec![
        (
            "map_yaml",
            vec![yaml_text],
            Box::new(move |b| {
                let p = s1.put("case.yaml", b);
                // The case's image is the seed's PGM, named by the YAML.
                ogm::io::load_map(p).map(drop).map_err(err)
            }),
        ),
        (
            "map_image",
            vec![pgm, png, b"P2\n3 2\n255\n0 205 254\n254 0 205\n".to_vec()],
            Box::new(move |b| {
                let p = s2.put("case.img", b);
                ogm::io::load_image_as_map(p, &ogm::io::MapParams::new(0.05))
                    .map(drop)
                    .map_err(err)
            }),
        ),
        (
            "plan_json",
            sample_plans(),
            Box::new(|b| {
                houseexpo::Plan::from_json_slice(b, "case.json")
                    .map(drop)
                    .map_err(err)
            }),
        ),
        (
            "plan_tar_gz",
            vec![plans_tar_gz()],
            Box::new(move |b| {
                let p = s3.put("case.json.tar.gz", b);
                let src = houseexpo::PlanSource::open(&p).map_err(err)?;
                // A bad member is skipped with its error, as `render` does; the case counts as
                // a clean error when any was.
                let bad = src
                    .iter_raw()
                    .take(50)
                    .filter(|raw| {
                        raw.as_ref()
                            .map_err(err)
                            .and_then(|r| r.parse().map_err(err))
                            .is_err()
                    })
                    .count();
                if bad > 0 {
                    return Err(format!("{bad} members skipped"));
                }
                Ok(())
            }),
        ),
    ]);
}

/// The bundled plans as a HouseExpo `json.tar.gz` (folder `json/`, one file per plan).
fn plans_tar_gz() -> Vec<u8> {
    let gz = flate2::write::GzEncoder::new(Vec::new(), flate2::Compression::fast());
    let mut tar = tar::Builder::new(gz);
    for (i, p) in sample_plans().iter().enumerate() {
        let mut h = tar::Header::new_gnu();
        h.set_size(p.len() as u64);
        h.set_mode(0o644);
        h.set_cksum();
        tar.append_data(&mut h, format!("json/plan{i}.json"), &p[..])
            .unwrap();
    }
    tar.into_inner().unwrap().finish().unwrap()
}

#[test]
fn fuzz_laser_logs_clouds_and_trajectories() {
    let s = Arc::new(Scratch::new());
    let pts = cloud();
    use slam::lidar3d::io::{
        kitti_bin_bytes, parse_kitti_bin, parse_pcd, parse_ply, pcd_bytes, ply_bytes,
    };
    let (s1, s2) = (s.clone(), s.clone());
    let lzf_seed = {
        // A compressed body as the PCD writer makes it: the LZF stream after the 8 size bytes.
        let pcd = pcd_bytes(&pts, "binary_compressed");
        let at = pcd.windows(5).position(|w| w == b"DATA ").unwrap();
        let body = at + pcd[at..].iter().position(|&c| c == b'\n').unwrap() + 1;
        pcd[body + 8..].to_vec()
    };
    run_targets(vec![
        (
            "carmen",
            vec![head("slam/data/intel_head150.gfs.log", 40)],
            Box::new(|b| {
                let o = slam::ReadOptions::default();
                slam::carmen::parse_log(b, Path::new("case.log"), &o)
                    .map(drop)
                    .map_err(err)
            }),
        ),
        (
            "kitti_bin",
            vec![kitti_bin_bytes(&pts)],
            Box::new(|b| parse_kitti_bin(b, Path::new("case.bin")).map(drop).map_err(err)),
        ),
        (
            "ply",
            vec![
                ply_bytes(&pts, "ascii"),
                ply_bytes(&pts, "binary_little_endian"),
                ply_bytes(&pts, "binary_big_endian"),
            ],
            Box::new(|b| parse_ply(b, Path::new("case.ply")).map(drop).map_err(err)),
        ),
        (
            "pcd",
            vec![
                pcd_bytes(&pts, "ascii"),
                pcd_bytes(&pts, "binary"),
                pcd_bytes(&pts, "binary_compressed"),
            ],
            Box::new(|b| parse_pcd(b, Path::new("case.pcd")).map(drop).map_err(err)),
        ),
        (
            "lzf",
            vec![lzf_seed],
            Box::new(|b| {
                // The expected size as a reader would take it: bounded by the input, ×100.
                slam::lidar3d::lzf::decompress(b, b.len() * 4).map(drop)
            }),
        ),
        (
            "trajectory_tum_csv",
            vec![
                b"# t x y z qx qy qz qw\n1.0 0 0 0 0 0 0 1\n2.0 1.5 0.2 0 0 0 0.0998 0.995\n"
                    .to_vec(),
                b"t,x,y,yaw\n0.0,0.0,0.0,0.0\n0.5,0.3,0.1,0.2\n".to_vec(),
            ],
            Box::new(move |b| {
                let p = s1.put("case.tum", b);
                slam::Trajectory::read(&p).map(drop).map_err(err)
            }),
        ),
        (
            "relations",
            vec![b"# t1 t2 x y z roll pitch yaw\n1.0 2.0 0.5 0.1 0 0 0 0.05\n2.0 3.0 -0.2 0 0 0 0 -0.1\n".to_vec()],
            Box::new(move |b| {
                let p = s2.put("case.relations", b);
                slam::metrics::read_relations(&p).map(drop).map_err(err)
            }),
        ),
    ]);
}

/// The ROS readers (ROS 1 bag, MCAP, rosbag2 `.db3`) through `map`'s entry point, on the
/// bundled cuts of real recordings; the format is found from the content, as `map` does.
#[test]
fn fuzz_ros_recordings() {
    let s = Arc::new(Scratch::new());
    let ros = "slam/tests/data/ros";
    run_targets(vec![(
        "ros_recording",
        vec![
            read(format!("{ros}/neato_cut.bag")),
            read(format!("{ros}/turtlebot4_cut.mcap")),
            read(format!("{ros}/turtlebot4_cut/turtlebot4_cut.db3")),
        ],
        Box::new(move |b| {
            let p = s.put("case.recording", b);
            let opts = slam::RecordingOptions::default();
            slam::recording::read_mappable(&p, &opts, None)
                .map(drop)
                .map_err(err)
        }),
    )]);
}

#[test]
fn fuzz_configs() {
    let s = Arc::new(Scratch::new());
    let (s1, s2, s3, s4, s5) = (s.clone(), s.clone(), s.clone(), s.clone(), s.clone());
    let cfgs = |dir: &str| -> Vec<Vec<u8>> {
        let mut v: Vec<PathBuf> = std::fs::read_dir(repo().join(dir))
            .unwrap()
            .map(|e| e.unwrap().path())
            .collect();
        v.sort();
        v.iter().map(std::fs::read).map(Result::unwrap).collect()
    };
    // Relative `sim` paths of generator configs are made absolute (the case has no folder).
    let gen_seeds: Vec<Vec<u8>> = cfgs("configs/generate")
        .into_iter()
        .map(|b| {
            let t = String::from_utf8(b).unwrap();
            t.replace(
                "\"../sim/",
                &format!("\"{}/", repo().join("configs/sim").display()),
            )
            .into_bytes()
        })
        .collect();
    run_targets(vec![
        (
            "sim_config",
            cfgs("configs/sim"),
            Box::new(|b| {
                let t = std::str::from_utf8(b).map_err(err)?;
                sim::SimConfig::from_json(t, "case.json")
                    .map(drop)
                    .map_err(err)
            }),
        ),
        (
            "mapper_config",
            cfgs("configs/slam").into_iter().take(1).collect(),
            Box::new(move |b| {
                let p = s1.put("mapper.json", b);
                slam::MapperConfig::load(&p).map(drop).map_err(err)
            }),
        ),
        (
            "cloud_map_config",
            vec![read("configs/slam/vlp16.json")],
            Box::new(move |b| {
                let p = s2.put("vlp16.json", b);
                slam::lidar3d::pipeline::CloudMapConfig::load(&p)
                    .map(drop)
                    .map_err(err)
            }),
        ),
        (
            "gan_config",
            cfgs("configs/gan"),
            Box::new(move |b| {
                let p = s3.put("gan.json", b);
                gan::GanConfig::load(&p).map(drop).map_err(err)
            }),
        ),
        (
            "generate_config",
            gen_seeds,
            Box::new(|b| {
                let t = std::str::from_utf8(b).map_err(err)?;
                agent::GenerateConfig::from_json(t, Path::new("case.json"))
                    .map(drop)
                    .map_err(err)
            }),
        ),
        (
            "survey3d_config",
            vec![read("configs/sim3d/vlp16-survey.json")],
            Box::new(|b| {
                let t = std::str::from_utf8(b).map_err(err)?;
                agent::survey3d::Survey3dConfig::from_json(t, Path::new("case.json"))
                    .map(drop)
                    .map_err(err)
            }),
        ),
        (
            "ppo_config",
            vec![read("configs/agent/ppo.json")],
            Box::new(move |b| {
                let p = s4.put("ppo.json", b);
                agent::learned::PpoConfig::load(&p).map(drop).map_err(err)
            }),
        ),
        (
            "model_json",
            vec![
                read("models/cpu-small/generator.json"),
                read("models/ppo-small/policy.json"),
            ],
            Box::new(move |b| {
                let p = s5.put("meta.json", b);
                let _ = agent::learned::policy::load_meta(&p);
                let m: Result<gan::ModelConfig, _> = serde_json::from_slice(b);
                m.map_err(err)?.validate()
            }),
        ),
    ]);
}

#[test]
fn fuzz_weight_files_and_manifest() {
    let s = Arc::new(Scratch::new());
    std::fs::copy(
        repo().join("models/ppo-small/policy.json"),
        s.dir.path().join("policy.json"),
    )
    .unwrap();
    let manifest_dir = s.dir.path().join("ds");
    std::fs::create_dir_all(&manifest_dir).unwrap();
    let (s1, m1) = (s.clone(), manifest_dir.clone());
    let n = cases().min(150);
    // Loading the policy builds its network: fewer cases, same mutations.
    let policy = read("models/ppo-small/policy.bpk");
    let figs = {
        let _guard = HOOK.lock().unwrap_or_else(|e| e.into_inner());
        std::panic::set_hook(Box::new(|_| {}));
        let f = fuzz("policy_bpk", &[policy], n, |b| {
            let p = s1.put("policy.bpk", b);
            agent::learned::LearnedPolicy::load(&p, 0)
                .map(drop)
                .map_err(err)
        });
        let _ = std::panic::take_hook();
        f
    };
    assert!(figs.panics.is_empty(), "{:?}", figs.panics);
    assert!(figs.ok >= 1, "the shipped policy itself must load");
    run_targets(vec![(
        "manifest",
        vec![manifest_seed(&manifest_dir)],
        Box::new(move |b| {
            std::fs::write(m1.join("manifest.jsonl"), b).map_err(err)?;
            agent::generate::read_manifest(&m1).map(drop).map_err(err)
        }),
    )]);
}

/// A real manifest line: one sample made by the generator (its images written into `out`, so
/// the line is kept by `read_manifest`).
fn manifest_seed(out: &Path) -> Vec<u8> {
    let sim = repo().join("configs/sim/gan-slam.json");
    let cfg = format!(
        r#"{{"seed": 5, "sim": {:?}, "augment": {{"size": 32}},
            "agents": [{{"policy": "random", "steps": 5, "severity": 1}}]}}"#,
        sim.display().to_string()
    );
    let resolved = agent::GenerateConfig::from_json(&cfg, Path::new("seed.json")).unwrap();
    let (jobs, _) = agent::select_plans(
        &repo().join("houseexpo/samples"),
        houseexpo::Split::All,
        Some(1),
        0.1,
    )
    .unwrap();
    let job = &jobs[0];
    let world = sim::World::from_plan(
        &job.plan,
        &resolved.sim,
        agent::generate::world_seed(resolved.config.seed, &job.plan.id),
    )
    .unwrap();
    let rec = agent::generate::make_sample(&resolved, &world, job, 0, out).unwrap();
    let mut line = serde_json::to_vec(&rec).unwrap();
    line.push(b'\n');
    line
}

#[test]
fn mutations_are_deterministic_and_change_the_input() {
    let seed = b"FLASER 3 1.0 2.0 3.0 0 0 0 0 0 0 1.5 host 1.5\n";
    let mut a = ChaCha8Rng::seed_from_u64(7);
    let mut b = ChaCha8Rng::seed_from_u64(7);
    let (x, y) = (mutate(seed, &mut a), mutate(seed, &mut b));
    assert_eq!(x, y);
    let changed = (0..50)
        .filter(|&i| mutate(seed, &mut ChaCha8Rng::seed_from_u64(i)) != seed.to_vec())
        .count();
    assert!(changed >= 45, "{changed} of 50 mutations changed the input");
}

/// Every numeric leaf of `json` set to each boundary value, and every key removed: the config
/// prober of issue 29. `NaN` is written as the bare token (not JSON: a clean parse error).
fn config_variants(json: &[u8]) -> Vec<Vec<u8>> {
    let root: serde_json::Value = serde_json::from_slice(json).unwrap();
    let mut paths = Vec::new();
    leaf_paths(&root, &mut Vec::new(), &mut paths);
    let mut out = Vec::new();
    for (path, numeric) in &paths {
        if *numeric {
            for v in ["0", "-1", "1e-300", "1e30", "NaN"] {
                let mut r = root.clone();
                *pointer(&mut r, path) = serde_json::Value::String(format!("@@{v}@@"));
                let text = serde_json::to_string(&r)
                    .unwrap()
                    .replace(&format!("\"@@{v}@@\""), v);
                out.push(text.into_bytes());
            }
        }
        let mut r = root.clone();
        if let Some((last, parent)) = path.split_last()
            && let Some(m) = pointer(&mut r, parent).as_object_mut()
        {
            m.remove(last);
            out.push(serde_json::to_vec(&r).unwrap());
        }
    }
    out
}

fn leaf_paths(v: &serde_json::Value, at: &mut Vec<String>, out: &mut Vec<(Vec<String>, bool)>) {
    match v {
        serde_json::Value::Object(m) => {
            for (k, x) in m {
                at.push(k.clone());
                out.push((at.clone(), x.is_number()));
                leaf_paths(x, at, out);
                at.pop();
            }
        }
        serde_json::Value::Array(a) => {
            for (i, x) in a.iter().enumerate() {
                at.push(format!("#{i}"));
                if x.is_number() {
                    out.push((at.clone(), true));
                }
                leaf_paths(x, at, out);
                at.pop();
            }
        }
        _ => {}
    }
}

fn pointer<'a>(v: &'a mut serde_json::Value, path: &[String]) -> &'a mut serde_json::Value {
    path.iter().fold(v, |v, k| match k.strip_prefix('#') {
        Some(i) => &mut v[i.parse::<usize>().unwrap()],
        None => &mut v[k.as_str()],
    })
}

/// A simulator config probe: load it, build the plan's world, take three steps.
fn sim_probe(plan: houseexpo::Plan) -> Probe {
    Box::new(move |b| {
        let t = std::str::from_utf8(b).map_err(err)?;
        let cfg = sim::SimConfig::from_json(t, "probe.json").map_err(err)?;
        let world = sim::World::from_plan(&plan, &cfg, 1).map_err(err)?;
        let mut sim = sim::Simulator::new(world, &cfg, 1).map_err(err)?;
        for a in sim::random_actions(3, 1) {
            sim.step(a);
        }
        Ok(())
    })
}

#[test]
fn config_prober_runs_every_variant_without_panic_or_hang() {
    let plan = houseexpo::Plan::load(
        repo().join("houseexpo/samples/3a977bda0c177c31c8c64e8076562d5a.json"),
    )
    .unwrap();
    let log = slam::carmen::parse_log(
        &head("slam/data/intel_head150.gfs.log", 60)[..],
        Path::new("intel"),
        &slam::ReadOptions::default(),
    )
    .unwrap();
    let scans: Vec<_> = log.scans.into_iter().take(6).collect();
    let s = Arc::new(Scratch::new());
    let s1 = s.clone();
    let plan2 = plan.clone();
    let plan3 = plan.clone();
    let sim_seed = read("configs/sim/gan-slam.json");
    let all = |seeds: Vec<u8>| config_variants(&seeds);
    let targets: Vec<Target> = vec![
        ("probe_sim", all(sim_seed), sim_probe(plan.clone())),
        (
            // The real-map look's keys: clutter, people, open doors.
            "probe_sim_real",
            all(read("configs/sim/gan-slam-real-local.json")),
            sim_probe(plan3),
        ),
        (
            "probe_mapper",
            all(read("configs/slam/carmen.json")),
            Box::new(move |b| {
                let p = s1.put("probe_mapper.json", b);
                let cfg = slam::MapperConfig::load(&p).map_err(err)?;
                slam::carmen::check_extent(&scans, cfg.resolution, cfg.max_range + 1.0, &p)
                    .map_err(err)?;
                let mut m = slam::Mapper2d::new(cfg);
                for sc in &scans {
                    m.insert(sc, sc.odom);
                }
                m.finish();
                let _ = m.render();
                Ok(())
            }),
        ),
        (
            "probe_survey3d",
            all(read("configs/sim3d/vlp16-survey.json")),
            Box::new(move |b| {
                let t = std::str::from_utf8(b).map_err(err)?;
                let mut cfg =
                    agent::survey3d::Survey3dConfig::from_json(t, Path::new("probe.json"))
                        .map_err(err)?;
                cfg.config.steps = cfg.config.steps.min(2);
                agent::survey3d::run_survey(&plan2, &cfg, 1, &|_, _| {})
                    .map(drop)
                    .map_err(err)
            }),
        ),
        (
            "probe_gan",
            all(read("configs/gan/cpu-small.json")),
            Box::new(|b| {
                let p =
                    std::env::temp_dir().join(format!("ganslam-probe-{}.json", std::process::id()));
                std::fs::write(&p, b).map_err(err)?;
                let r = gan::GanConfig::load(&p).map(drop).map_err(err);
                let _ = std::fs::remove_file(&p);
                r
            }),
        ),
        (
            "probe_generate",
            all(read("configs/generate/gan-slam.json")),
            Box::new(|b| {
                let t = std::str::from_utf8(b).map_err(err)?;
                agent::GenerateConfig::from_json(t, &repo().join("configs/generate/probe.json"))
                    .map(drop)
                    .map_err(err)
            }),
        ),
    ];
    let _guard = HOOK.lock().unwrap_or_else(|e| e.into_inner());
    std::panic::set_hook(Box::new(|_| {}));
    let mut failed = Vec::new();
    let mut total = 0;
    for (name, seeds, parse) in &targets {
        // Every variant exactly once, no mutation.
        let fig = fuzz(name, seeds, seeds.len() as u64, parse);
        total += fig.cases;
        failed.extend(fig.panics.iter().take(3).map(|p| format!("{name} {p}")));
    }
    let _ = std::panic::take_hook();
    eprintln!("config prober: {total} variants, {} panics", failed.len());
    assert!(failed.is_empty(), "{}", failed.join("\n"));
}
