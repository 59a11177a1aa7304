//! Regression tests of issue 29 (reliability), each on tiny inputs: outputs are never destroyed
//! (the `--out` claim, the lock, leftovers), sizes from files and configs are checked before use,
//! and errors name their file and key. Every command here must end with a clean error (exit 1
//! or clap's 2), never a panic (101) or an abort.
use std::path::{Path, PathBuf};
use std::process::{Command, Output};

fn repo() -> &'static Path {
    Path::new(env!("CARGO_MANIFEST_DIR"))
}

fn ganslam(args: &[&dyn AsRef<std::ffi::OsStr>]) -> Output {
    let mut c = Command::new(env!("CARGO_BIN_EXE_ganslam"));
    c.current_dir(repo());
    for a in args {
        c.arg(a);
    }
    c.output().unwrap()
}

fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

/// A clean refusal: exit 1 (or clap's 2), with every `needle` in the message.
#[track_caller]
fn refused(o: &Output, needles: &[&str]) -> String {
    let e = stderr(o);
    let code = o.status.code();
    assert!(
        matches!(code, Some(1) | Some(2)),
        "expected a clean error, got {code:?}: {e}"
    );
    for n in needles {
        assert!(e.contains(n), "{n:?} missing from: {e}");
    }
    e
}

#[track_caller]
fn ok(o: &Output) -> String {
    let e = stderr(o);
    assert!(o.status.success(), "{e}");
    e
}

fn plan() -> PathBuf {
    repo().join("houseexpo/samples/3a977bda0c177c31c8c64e8076562d5a.json")
}

fn dead_pid() -> u32 {
    let mut c = Command::new("true").spawn().unwrap();
    let pid = c.id();
    c.wait().unwrap();
    pid
}

fn survey(out: &Path, extra: &[&str]) -> Output {
    let mut args: Vec<&dyn AsRef<std::ffi::OsStr>> = vec![&"simulate-3d"];
    let p = plan();
    args.push(&p);
    args.extend([
        &"--steps" as &dyn AsRef<std::ffi::OsStr>,
        &"2",
        &"--out",
        &out,
    ]);
    for e in extra {
        args.push(e);
    }
    ganslam(&args)
}

#[test]
fn simulate_3d_never_destroys_what_out_holds() {
    let t = tempfile::tempdir().unwrap();
    // A folder of someone else's files: refused, then with --force written into, files kept.
    let dir = t.path().join("thesis");
    std::fs::create_dir(&dir).unwrap();
    std::fs::write(dir.join("chapter1.tex"), b"precious").unwrap();
    let e = refused(&survey(&dir, &[]), &["--force", "thesis"]);
    assert!(e.contains("did not make"), "{e}");
    assert_eq!(
        std::fs::read(dir.join("chapter1.tex")).unwrap(),
        b"precious"
    );
    ok(&survey(&dir, &["--force"]));
    assert_eq!(
        std::fs::read(dir.join("chapter1.tex")).unwrap(),
        b"precious"
    );
    assert!(dir.join("000000.bin").is_file() && dir.join("survey.json").is_file());
    // A file at the path: always refused, never moved to NAME.old.
    let file = t.path().join("notes.txt");
    std::fs::write(&file, b"keep me").unwrap();
    for extra in [&[][..], &["--force"][..]] {
        refused(&survey(&file, extra), &["not a folder", "notes.txt"]);
    }
    assert_eq!(std::fs::read(&file).unwrap(), b"keep me");
    assert!(!t.path().join("notes.txt.old").exists());
    // Our own output: replaced without --force, the marker and a user's extra file kept.
    let own = t.path().join("own");
    ok(&survey(&own, &[]));
    std::fs::write(own.join("README"), b"mine").unwrap();
    ok(&survey(&own, &[]));
    assert!(own.join(ogm::io::MARKER).is_file());
    assert_eq!(std::fs::read(own.join("README")).unwrap(), b"mine");
    assert!(!own.join(ogm::io::LOCK).exists(), "lock released");
    // Another kind's folder needs --force.
    refused(
        &ganslam(&[&"render", &plan(), &"--out", &own]),
        &["simulate-3d", "--force"],
    );
}

#[test]
fn render_resume_removes_dead_temp_files_and_the_lock_guards_a_live_writer() {
    let t = tempfile::tempdir().unwrap();
    let out = t.path().join("maps");
    let render = || ganslam(&[&"render", &plan(), &"--out", &out]);
    ok(&render());
    let leftover = out.join(format!(
        ".3a977bda0c177c31c8c64e8076562d5a.pgm.tmp.{}.0",
        dead_pid()
    ));
    std::fs::write(&leftover, b"half").unwrap();
    let e = ok(&render());
    assert!(!leftover.exists(), "{e}");
    assert!(e.contains("removed 1 temporary file"), "{e}");
    // A live writer's lock (this test process) refuses a second writer.
    let lock = out.join(ogm::io::LOCK);
    std::fs::write(&lock, std::process::id().to_string()).unwrap();
    refused(&render(), &["being written by process", "maps"]);
    // A dead writer's lock is taken over with a message.
    let dead = dead_pid();
    std::fs::write(&lock, dead.to_string()).unwrap();
    let e = ok(&render());
    assert!(e.contains(&format!("lock of process {dead}")), "{e}");
    assert!(!lock.exists());
}

fn carmen_log(dir: &Path, pose: f64) -> PathBuf {
    let mut text = String::new();
    for (k, x) in [0.0, pose, 0.1].iter().enumerate() {
        let ranges: Vec<String> = (0..180)
            .map(|i| format!("{}", 2.0 + (i % 7) as f64 * 0.1))
            .collect();
        text += &format!(
            "FLASER 180 {} {x} 0.0 0.0 {x} 0.0 0.0 {t} host {t}\n",
            ranges.join(" "),
            t = k as f64 * 0.1
        );
    }
    let p = dir.join(format!("pose_{pose:e}.log"));
    std::fs::write(&p, text).unwrap();
    p
}

#[test]
fn carmen_poses_far_out_are_refused_naming_the_line() {
    let t = tempfile::tempdir().unwrap();
    for pose in [1e20, 1e9, 1e5, 1e4] {
        let log = carmen_log(t.path(), pose);
        let o = ganslam(&[&"map", &log, &"--out", &t.path().join(format!("m{pose:e}"))]);
        let e = refused(&o, &[log.file_name().unwrap().to_str().unwrap(), ":2:"]);
        assert!(e.contains("limit"), "{e}");
    }
}

#[test]
fn mapper_config_sizes_and_searches_are_bounded() {
    let t = tempfile::tempdir().unwrap();
    let log = repo().join("slam/data/intel_head150.gfs.log");
    for (json, key) in [
        (r#"{"resolution": 0.001}"#, "resolution"),
        (r#"{"resolution": 1e-300}"#, "resolution"),
        (r#"{"resolution": 1e-5}"#, "resolution"),
        (r#"{"max_free_ray": 4294967296}"#, "max_free_ray"),
        (
            r#"{"correlative": {"linear_search_window": 1e5}}"#,
            "correlative.linear_search_window",
        ),
        (
            r#"{"correlative": {"angular_search_window": 1e5}}"#,
            "correlative.angular_search_window",
        ),
        (
            r#"{"correlative": {"linear_search_window": 50}}"#,
            "candidate poses",
        ),
    ] {
        let cfg = t.path().join("c.json");
        std::fs::write(&cfg, json).unwrap();
        let o = ganslam(&[
            &"map",
            &log,
            &"--config",
            &cfg,
            &"--out",
            &t.path().join("m"),
        ]);
        refused(&o, &["c.json", key]);
    }
}

#[test]
fn a_yaml_alias_bomb_is_refused_at_once() {
    let t = tempfile::tempdir().unwrap();
    let mut y = String::from("a0: &a0 [x]\n");
    for i in 1..10 {
        let prev = format!("*a{}", i - 1);
        y += &format!("a{i}: &a{i} [{}]\n", vec![prev; 9].join(", "));
    }
    y += "image: m.pgm\nresolution: 0.05\norigin: [0, 0, 0]\n";
    let p = t.path().join("bomb.yaml");
    std::fs::write(&p, y).unwrap();
    refused(&ganslam(&[&"info", &p]), &["bomb.yaml", "alias"]);
}

#[test]
fn a_map_yaml_naming_a_device_says_so() {
    let t = tempfile::tempdir().unwrap();
    let p = t.path().join("dev.yaml");
    std::fs::write(
        &p,
        "image: /dev/zero\nresolution: 0.05\norigin: [0, 0, 0]\nnegate: 0\noccupied_thresh: 0.65\nfree_thresh: 0.196\n",
    )
    .unwrap();
    refused(
        &ganslam(&[&"info", &p]),
        &["dev.yaml", "not a regular file"],
    );
}

#[test]
fn a_huge_generator_size_is_refused_before_allocating() {
    let t = tempfile::tempdir().unwrap();
    let shipped = repo().join("models/cpu-small/generator.json");
    let mut v: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(shipped).unwrap()).unwrap();
    v["size"] = serde_json::json!(1_000_000);
    std::fs::write(t.path().join("g.json"), v.to_string()).unwrap();
    std::fs::copy(
        repo().join("models/cpu-small/generator.bpk"),
        t.path().join("g.bpk"),
    )
    .unwrap();
    let map = t.path().join("in.yaml");
    let meta = ogm::GridMeta::new(32, 32, 0.05, ogm::Pose2::default());
    let grid = ogm::TrinaryGrid::new(meta, ogm::Cell::Free);
    ogm::io::save_map(&map, &grid, &ogm::io::SaveOptions::default()).unwrap();
    let o = ganslam(&[
        &"clean",
        &map,
        &"--model",
        &t.path().join("g.bpk"),
        &"--out",
        &t.path().join("c.yaml"),
    ]);
    refused(&o, &["g.json", "model.size", "limit"]);
}

#[test]
fn overlap_outside_0_to_0_9_is_refused() {
    for v in ["1", "-1", "NaN"] {
        let o = ganslam(&[
            &"clean",
            &"x.yaml",
            &"--model",
            &"m.bpk",
            &"--out",
            &"y.yaml",
            &format!("--overlap={v}"),
        ]);
        refused(&o, &["overlap"]);
    }
}

#[test]
fn simulator_config_errors_name_the_file_and_key() {
    let t = tempfile::tempdir().unwrap();
    let base: serde_json::Value = serde_json::from_str(
        &std::fs::read_to_string(repo().join("configs/sim/gan-slam.json")).unwrap(),
    )
    .unwrap();
    for (path, value, key) in [
        (&["robot", "substep_m"][..], 1e-300, "robot.substep_m"),
        (&["robot", "substep_deg"][..], 1e-300, "robot.substep_deg"),
        (&["resolution_m"][..], 1e-300, "resolution_m"),
    ] {
        let mut v = base.clone();
        let mut slot = &mut v;
        for k in path {
            slot = &mut slot[*k];
        }
        *slot = serde_json::json!(value);
        let cfg = t.path().join("sim.json");
        std::fs::write(&cfg, v.to_string()).unwrap();
        let o = ganslam(&[
            &"simulate",
            &plan(),
            &"--config",
            &cfg,
            &"--steps",
            &"2",
            &"--out",
            &t.path().join("s"),
        ]);
        refused(&o, &["sim.json", key]);
    }
}

#[test]
fn sim3d_azimuth_step_tiny_is_refused() {
    let t = tempfile::tempdir().unwrap();
    let mut v: serde_json::Value = serde_json::from_str(
        &std::fs::read_to_string(repo().join("configs/sim3d/vlp16-survey.json")).unwrap(),
    )
    .unwrap();
    v["sensor"]["azimuth_step_deg"] = serde_json::json!(1e-300);
    // The survey's simulator path is relative to its config: point it at the repo's.
    v["sim"] = serde_json::json!(repo().join("configs/sim/gan-slam.json"));
    let cfg = t.path().join("s3.json");
    std::fs::write(&cfg, v.to_string()).unwrap();
    let o = survey(&t.path().join("o"), &["--config", cfg.to_str().unwrap()]);
    refused(&o, &["azimuth_step_deg"]);
}

#[test]
fn eval_slam_with_an_empty_trajectory_names_it() {
    let t = tempfile::tempdir().unwrap();
    let p = t.path().join("empty.tum");
    std::fs::write(&p, "# nothing\n").unwrap();
    let o = ganslam(&[&"eval-slam", &"--trajectory", &p, &"--reference", &p]);
    refused(&o, &["empty.tum"]);
}

#[test]
fn generate_with_a_bad_plan_file_shows_its_parse_error() {
    let t = tempfile::tempdir().unwrap();
    let p = t.path().join("bad.json");
    std::fs::write(&p, "{\"id\": \"x\", \"verts\": [").unwrap();
    let o = ganslam(&[&"generate", &"--plans", &p, &"--out", &t.path().join("d")]);
    let e = refused(&o, &["bad.json"]);
    assert!(e.contains("unreadable"), "{e}");
}

#[test]
fn generate_with_a_truncated_learned_policy_fails() {
    let t = tempfile::tempdir().unwrap();
    let bpk = std::fs::read(repo().join("models/ppo-small/policy.bpk")).unwrap();
    std::fs::write(t.path().join("policy.bpk"), &bpk[..bpk.len() / 2]).unwrap();
    std::fs::copy(
        repo().join("models/ppo-small/policy.json"),
        t.path().join("policy.json"),
    )
    .unwrap();
    let sim = repo().join("configs/sim/gan-slam.json");
    let cfg = format!(
        r#"{{"seed": 5, "sim": {:?}, "augment": {{"size": 64}},
            "agents": [{{"policy": "learned:{}", "steps": 5, "severity": 1}}]}}"#,
        sim.display().to_string(),
        t.path().join("policy.bpk").display()
    );
    let cfg_path = t.path().join("gen.json");
    std::fs::write(&cfg_path, cfg).unwrap();
    let o = ganslam(&[
        &"generate",
        &"--plans",
        &plan(),
        &"--config",
        &cfg_path,
        &"--out",
        &t.path().join("d"),
    ]);
    refused(&o, &["policy.bpk", "agents[0].policy"]);
}

#[test]
fn train_refuses_an_existing_run_without_resume() {
    let t = tempfile::tempdir().unwrap();
    let run = t.path().join("run");
    std::fs::create_dir_all(run.join("checkpoint")).unwrap();
    std::fs::write(run.join(ogm::io::MARKER), "{\"kind\":\"train\"}\n").unwrap();
    std::fs::copy(
        repo().join("configs/gan/paper-256.json"),
        run.join("checkpoint/config.json"),
    )
    .unwrap();
    std::fs::write(run.join("losses.jsonl"), "{\"iter\": 5}\n").unwrap();
    let o = ganslam(&[
        &"train",
        &"--data",
        &t.path().join("nodata"),
        &"--config",
        &"configs/gan/cpu-small.json",
        &"--out",
        &run,
    ]);
    refused(
        &o,
        &[
            "already holds a training run",
            "another network config",
            "--resume",
        ],
    );
    assert_eq!(
        std::fs::read_to_string(run.join("losses.jsonl")).unwrap(),
        "{\"iter\": 5}\n"
    );
}
