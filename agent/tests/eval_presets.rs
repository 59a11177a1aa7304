//! The scorecard's single-error presets: each draws only its own error (the other error
//! parameters are zero in `manifest.jsonl`), on the headline set's plans, agents and seeds.
use std::path::{Path, PathBuf};

use agent::generate::read_manifest;
use agent::{GenerateConfig, RunOptions, generate, select_plans};
use houseexpo::Split;

fn configs() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../configs/generate")
}

/// The manifest's error parameters of a tiny run: one bundled plan, the first two agents.
fn drawn(preset: &str) -> Vec<(serde_json::Value, usize)> {
    let mut r = GenerateConfig::load(&configs().join(preset)).unwrap();
    r.config.agents.truncate(2);
    let plan = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../houseexpo/samples/0e91907cda3c5a42ee44d2672ba2cad8.json");
    let (jobs, failures) = select_plans(&plan, Split::All, None, 0.3).unwrap();
    let dir = tempfile::tempdir().unwrap();
    let opts = RunOptions {
        out: dir.path().to_path_buf(),
        workers: Some(1),
    };
    generate(&r, &jobs, failures, &opts, &|_| {}).unwrap();
    read_manifest(dir.path())
        .unwrap()
        .values()
        .map(|l| {
            let v = serde_json::to_value(&l.record).unwrap();
            (v["errors"].clone(), l.record.furniture)
        })
        .collect()
}

/// Non-zero drawn parameters, by name (the fixed glass geometry and jump sizes aside, which
/// do nothing while their model's probabilities are zero).
fn nonzero(errors: &serde_json::Value) -> Vec<String> {
    let passive = [
        "glass_cos_incidence",
        "glass_min_length_m",
        "jump_min",
        "jump_max",
    ];
    let mut v: Vec<String> = errors
        .as_object()
        .unwrap()
        .iter()
        .filter(|(k, x)| !passive.contains(&k.as_str()) && x.as_f64().unwrap() != 0.0)
        .map(|(k, _)| k.clone())
        .collect();
    v.sort();
    v
}

#[test]
fn each_single_error_preset_draws_only_its_error() {
    let allowed: [(&str, &[&str], bool); 6] = [
        (
            "eval-noise.json",
            &["dropout_prob", "range_sigma_m", "spurious_prob"],
            false,
        ),
        (
            "eval-linear.json",
            &["odom_scale_error", "odom_trans_sigma"],
            false,
        ),
        (
            "eval-angular.json",
            &[
                "heading_drift_per_m",
                "jump_prob",
                "odom_rot_sigma_per_m",
                "odom_rot_sigma_per_rad",
            ],
            false,
        ),
        ("eval-incomplete.json", &[], false),
        (
            "eval-accidental.json",
            &["glass_fraction", "glass_pass_prob"],
            false,
        ),
        ("eval-clutter.json", &[], true),
    ];
    for (preset, own, furniture) in allowed {
        let samples = drawn(preset);
        assert_eq!(samples.len(), 2, "{preset}");
        let mut seen = false;
        for (errors, boxes) in &samples {
            let on = nonzero(errors);
            for k in &on {
                assert!(
                    own.contains(&k.as_str()),
                    "{preset}: {k} drawn non-zero: {errors}"
                );
            }
            seen |= !on.is_empty();
            assert_eq!(*boxes > 0, furniture, "{preset}: {boxes} furniture boxes");
        }
        assert!(
            seen || own.is_empty(),
            "{preset}: its own error was never drawn"
        );
    }
}

#[test]
fn single_error_presets_share_the_headline_sets_plans_agents_and_seeds() {
    let base = GenerateConfig::load(&configs().join("gan-slam-native256.json")).unwrap();
    for e in [
        "noise",
        "linear",
        "angular",
        "incomplete",
        "accidental",
        "clutter",
    ] {
        let r = GenerateConfig::load(&configs().join(format!("eval-{e}.json"))).unwrap();
        assert_eq!(r.config.seed, base.config.seed, "{e}");
        assert_eq!(r.config.agents, base.config.agents, "{e}");
        assert_eq!(r.config.augment, base.config.augment, "{e}");
        assert_eq!(r.config.test_fraction, base.config.test_fraction, "{e}");
        assert_eq!(r.sim.laser, base.sim.laser, "{e}");
    }
}
