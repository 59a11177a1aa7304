//! End-to-end `ganslam train-agent` (with --resume) and `ganslam eval-agent`, and their errors.
use std::path::Path;
use std::process::{Command, Output};

mod common;

const BIN: &str = env!("CARGO_BIN_EXE_ganslam");

fn run(args: &[&str]) -> Output {
    Command::new(BIN)
        .current_dir(env!("CARGO_MANIFEST_DIR"))
        .args(args)
        .output()
        .unwrap()
}

fn tiny_config(dir: &Path) -> String {
    let text = std::fs::read_to_string(
        Path::new(env!("CARGO_MANIFEST_DIR")).join("configs/agent/ppo.json"),
    )
    .unwrap();
    let mut v: serde_json::Value = serde_json::from_str(&text).unwrap();
    v["n_envs"] = 2.into();
    v["rollout"] = 30.into();
    v["minibatch"] = 30.into();
    v["epochs"] = 2.into();
    v["checkpoint_every"] = 1.into();
    v["env"]["max_steps"] = 30.into();
    let sim = Path::new(env!("CARGO_MANIFEST_DIR")).join("configs/sim/gan-slam.json");
    v["sim"] = sim.display().to_string().into();
    let p = dir.join("ppo.json");
    std::fs::write(&p, serde_json::to_vec(&v).unwrap()).unwrap();
    p.display().to_string()
}

#[test]
fn train_agent_resumes_and_eval_agent_scores_every_policy() {
    let dir = tempfile::tempdir().unwrap();
    let cfg = tiny_config(dir.path());
    let out = dir.path().join("agent");
    let out_s = out.display().to_string();
    let o = run(&[
        "train-agent",
        "--plans",
        "houseexpo/samples",
        "--config",
        &cfg,
        "--out",
        &out_s,
        "--total-steps",
        "120",
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let log = std::fs::read_to_string(out.join("train.jsonl")).unwrap();
    assert_eq!(log.lines().count(), 2, "two updates of 60 steps");
    assert!(out.join("policy.bpk").is_file() && out.join("policy.json").is_file());

    let o = run(&[
        "train-agent",
        "--plans",
        "houseexpo/samples",
        "--out",
        &out_s,
        "--resume",
        "--total-steps",
        "180",
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let log = std::fs::read_to_string(out.join("train.jsonl")).unwrap();
    let updates: Vec<u64> = log
        .lines()
        .map(|l| {
            serde_json::from_str::<serde_json::Value>(l).unwrap()["update"]
                .as_u64()
                .unwrap()
        })
        .collect();
    assert_eq!(
        updates,
        vec![1, 2, 3],
        "the resumed run appends update 3 only"
    );
    let meta: serde_json::Value =
        serde_json::from_slice(&std::fs::read(out.join("policy.json")).unwrap()).unwrap();
    assert_eq!(meta["trained_steps"], 180);

    let report = dir.path().join("coverage.json");
    let policies = format!("random,frontier,learned:{out_s}");
    let o = run(&[
        "eval-agent",
        "--plans",
        "houseexpo/samples",
        "--split",
        "all",
        "--limit",
        "3",
        "--policies",
        &policies,
        "--steps",
        "30",
        "--out",
        &report.display().to_string(),
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let stdout = String::from_utf8_lossy(&o.stdout);
    for p in [
        "| random | 3 |",
        "| frontier | 3 |",
        &format!("| learned:{out_s} | 3 |"),
    ] {
        assert!(stdout.contains(p), "{p} in\n{stdout}");
    }
    let scores: serde_json::Value =
        serde_json::from_slice(&std::fs::read(&report).unwrap()).unwrap();
    for s in scores.as_array().unwrap() {
        let c: Vec<f64> = s["coverage"]
            .as_array()
            .unwrap()
            .iter()
            .map(|x| x.as_f64().unwrap())
            .collect();
        assert_eq!(c.len(), 3);
        assert!(c.iter().all(|&x| x > 0.0 && x <= 1.0), "{s}");
        let mean = c.iter().sum::<f64>() / 3.0;
        assert!((mean - s["mean"].as_f64().unwrap()).abs() < 1e-12);
    }

    // `generate` drives its agents with the learned policy.
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let text = std::fs::read_to_string(root.join("configs/generate/gan-slam.json")).unwrap();
    let mut g: serde_json::Value = serde_json::from_str(&text).unwrap();
    g["sim"] = root
        .join("configs/sim/gan-slam.json")
        .display()
        .to_string()
        .into();
    g["augment"]["size"] = 64.into();
    g["agents"] =
        serde_json::json!([{ "policy": format!("learned:{out_s}"), "steps": 25, "severity": 0.5 }]);
    let gcfg = dir.path().join("gen.json");
    std::fs::write(&gcfg, serde_json::to_vec(&g).unwrap()).unwrap();
    let data = dir.path().join("data");
    let o = run(&[
        "generate",
        "--plans",
        "houseexpo/samples",
        "--limit",
        "2",
        "--config",
        &gcfg.display().to_string(),
        "--out",
        &data.display().to_string(),
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let manifest = std::fs::read_to_string(data.join("manifest.jsonl")).unwrap();
    let lines: Vec<serde_json::Value> = manifest
        .lines()
        .map(|l| serde_json::from_str(l).unwrap())
        .collect();
    assert_eq!(lines.len(), 2);
    for l in &lines {
        assert_eq!(l["policy"], format!("learned:{out_s}"));
        assert_eq!(l["steps"], 25);
    }
}

#[test]
fn bad_agent_inputs_get_clear_errors() {
    let dir = tempfile::tempdir().unwrap();
    let missing = dir.path().join("none");
    let o = run(&[
        "eval-agent",
        "--plans",
        "houseexpo/samples",
        "--split",
        "all",
        "--limit",
        "1",
        "--policies",
        &format!("learned:{}", missing.display()),
    ]);
    assert!(!o.status.success());
    let e = String::from_utf8_lossy(&o.stderr);
    assert!(e.contains("policy.json") && e.contains("none"), "{e}");

    let o = run(&[
        "eval-agent",
        "--plans",
        "houseexpo/samples",
        "--policies",
        "greedy",
    ]);
    assert!(!o.status.success());
    assert!(String::from_utf8_lossy(&o.stderr).contains("greedy"));

    let bad = dir.path().join("bad.json");
    std::fs::write(&bad, r#"{"sim": "configs/sim/gan-slam.json", "seed": 1}"#).unwrap();
    let o = run(&[
        "train-agent",
        "--plans",
        "houseexpo/samples",
        "--config",
        &bad.display().to_string(),
        "--out",
        &dir.path().join("x").display().to_string(),
    ]);
    assert!(!o.status.success());
    let e = String::from_utf8_lossy(&o.stderr);
    assert!(e.contains("bad.json") && e.contains("missing field"), "{e}");

    let o = run(&[
        "train-agent",
        "--plans",
        "houseexpo/samples",
        "--out",
        &dir.path().join("y").display().to_string(),
        "--resume",
    ]);
    assert!(!o.status.success());
    assert!(String::from_utf8_lossy(&o.stderr).contains("checkpoint"));
}

/// The update log without its timings (`steps_per_s`, `rollout_s`, `learn_s`).
fn updates_without_timings(dir: &Path) -> Vec<serde_json::Value> {
    let log = std::fs::read_to_string(dir.join("train.jsonl")).unwrap_or_default();
    log.lines()
        .filter_map(|l| serde_json::from_str::<serde_json::Value>(l).ok())
        .map(|mut v| {
            for k in ["steps_per_s", "rollout_s", "learn_s"] {
                v.as_object_mut().unwrap().remove(k);
            }
            v
        })
        .collect()
}

/// Issue 29: `kill -9` during `train-agent` once an update is checkpointed, then `--resume`:
/// the same updates (losses, returns, coverage) and a policy that explores as the
/// uninterrupted run's does.
#[test]
fn train_agent_killed_and_resumed_matches_an_uninterrupted_run() {
    let dir = tempfile::tempdir().unwrap();
    let cfg = tiny_config(dir.path());
    let train = |out: &Path, resume: bool| {
        let mut c = Command::new(BIN);
        c.current_dir(env!("CARGO_MANIFEST_DIR")).args([
            "train-agent",
            "--plans",
            "houseexpo/samples",
            "--config",
            &cfg,
            "--total-steps",
            "360",
            "--out",
        ]);
        c.arg(out);
        if resume {
            c.arg("--resume");
        }
        c
    };
    let coverage = |out: &Path| {
        let policies = format!("learned:{}", out.display());
        let o = run(&[
            "eval-agent",
            "--plans",
            "houseexpo/samples",
            "--split",
            "all",
            "--limit",
            "2",
            "--policies",
            &policies,
            "--steps",
            "30",
        ]);
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        String::from_utf8_lossy(&o.stdout).replace(&policies, "learned")
    };
    let straight = dir.path().join("straight");
    let o = train(&straight, false).output().unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let want = updates_without_timings(&straight);
    assert_eq!(want.len(), 6, "six updates of 60 steps");
    let want_cov = coverage(&straight);
    for (i, logged) in [1usize, 4].into_iter().enumerate() {
        let out = dir.path().join(format!("killed{i}"));
        // Killed once the update is checkpointed (before that, the rerun is without --resume).
        let saved = out.join("checkpoint").join("state.json");
        common::kill_when(&mut train(&out, false), || {
            updates_without_timings(&out).len() >= logged && saved.is_file()
        });
        let o = train(&out, true).output().unwrap();
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        assert_eq!(
            updates_without_timings(&out),
            want,
            "kill after {logged} updates"
        );
        assert_eq!(coverage(&out), want_cov, "kill after {logged} updates");
    }
}
