//! Dataset generator: determinism across worker counts, resume, manifest consistency.
mod common;

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use agent::generate::{
    GenerateConfig, Resolved, RunOptions, SampleRecord, generate, read_manifest, select_plans,
};
use houseexpo::Split;

fn config() -> Resolved {
    let cfg = serde_json::json!({
        "seed": 42,
        "sim": common::sim_json(false),
        "augment": { "rotate": true, "crop_min": 0.7, "crop_max": 1.0, "size": 64 },
        "agents": [
            { "policy": "frontier", "steps": 15, "severity": 0.5 },
            { "policy": "frontier", "steps": 40, "severity": 1.5 },
            { "policy": "random", "steps": 25, "severity": 1.0 }
        ]
    });
    GenerateConfig::from_json(&cfg.to_string(), Path::new("test-config.json")).unwrap()
}

fn plans() -> Vec<agent::generate::PlanJob> {
    let (jobs, failures) = select_plans(&common::samples(), Split::All, Some(3), 0.3).unwrap();
    assert!(failures.is_empty());
    assert_eq!(jobs.len(), 3);
    jobs
}

fn run(out: &Path, workers: usize) -> agent::Summary {
    let opts = RunOptions {
        out: out.to_path_buf(),
        workers: Some(workers),
    };
    generate(&config(), &plans(), Vec::new(), &opts, &|_| {}).unwrap()
}

/// Every file under `dir` (relative path → bytes).
fn snapshot(dir: &Path) -> BTreeMap<PathBuf, Vec<u8>> {
    let mut out = BTreeMap::new();
    let mut stack = vec![dir.to_path_buf()];
    while let Some(d) = stack.pop() {
        for e in std::fs::read_dir(&d).unwrap() {
            let p = e.unwrap().path();
            if p.is_dir() {
                stack.push(p);
            } else {
                out.insert(
                    p.strip_prefix(dir).unwrap().to_path_buf(),
                    std::fs::read(&p).unwrap(),
                );
            }
        }
    }
    out
}

#[test]
fn same_bytes_for_any_worker_count_and_after_resume() {
    let tmp = tempfile::tempdir().unwrap();
    let one = tmp.path().join("w1");
    let two = tmp.path().join("w2");
    let s1 = run(&one, 1);
    let s2 = run(&two, 2);
    assert_eq!(s1.pairs, 9);
    assert_eq!(s1.made, 9);
    assert!(s1.failures.is_empty(), "{:?}", s1.failures);
    let (a, b) = (snapshot(&one), snapshot(&two));
    assert_eq!(a.keys().collect::<Vec<_>>(), b.keys().collect::<Vec<_>>());
    for (k, v) in &a {
        assert!(
            v == &b[k],
            "{} differs between 1 and 2 workers",
            k.display()
        );
    }
    assert_eq!(s1, s2);

    // Interrupt: drop the last two samples' files and leave a torn manifest line behind.
    let manifest = std::fs::read_to_string(one.join("manifest.jsonl")).unwrap();
    let lines: Vec<&str> = manifest.lines().collect();
    let last: SampleRecord = serde_json::from_str(lines[8]).unwrap();
    let prev: SampleRecord = serde_json::from_str(lines[7]).unwrap();
    std::fs::remove_file(one.join(&last.files.a)).unwrap();
    std::fs::remove_file(one.join(&prev.files.paired_b)).unwrap();
    std::fs::remove_file(one.join("summary.json")).unwrap();
    let torn = format!(
        "{}\n{}",
        lines[..8].join("\n"),
        &lines[8][..lines[8].len() / 2]
    );
    std::fs::write(one.join("manifest.jsonl"), torn).unwrap();
    assert_eq!(read_manifest(&one).unwrap().len(), 7);
    let s3 = run(&one, 2);
    assert_eq!((s3.made, s3.skipped, s3.pairs), (2, 7, 9));
    let c = snapshot(&one);
    assert_eq!(a.keys().collect::<Vec<_>>(), c.keys().collect::<Vec<_>>());
    for (k, v) in &a {
        if k.as_os_str() != "summary.json" {
            assert!(v == &c[k], "{} differs after resume", k.display());
        }
    }
    // A complete dataset re-run makes nothing.
    let s4 = run(&one, 1);
    assert_eq!((s4.made, s4.skipped), (0, 9));

    // A different config refuses to resume into the same folder.
    let mut other = config();
    other.config.seed = 43;
    let opts = RunOptions {
        out: one.clone(),
        workers: Some(1),
    };
    let err = generate(&other, &plans(), Vec::new(), &opts, &|_| {})
        .unwrap_err()
        .to_string();
    assert!(err.contains("different config"), "{err}");
}

#[test]
fn manifest_agrees_with_the_files() {
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("ds");
    let summary = run(&out, 2);
    let text = std::fs::read_to_string(out.join("manifest.jsonl")).unwrap();
    let records: Vec<SampleRecord> = text
        .lines()
        .map(|l| serde_json::from_str(l).unwrap())
        .collect();
    assert_eq!(records.len(), summary.pairs);
    let names: Vec<&str> = records.iter().map(|r| r.name.as_str()).collect();
    let mut sorted = names.clone();
    sorted.sort();
    sorted.dedup();
    assert_eq!(names, sorted, "manifest sorted by name, no duplicates");
    let cfg = config();
    for r in &records {
        assert_eq!(r.name, format!("{}_a{:02}.png", r.plan, r.agent));
        assert_eq!(r.seed, agent::seed::sample_seed(42, &r.plan, r.agent));
        let spec = &cfg.config.agents[r.agent];
        assert_eq!(
            (r.policy.as_str(), r.steps_budget, r.severity),
            (spec.policy.as_str(), spec.steps, spec.severity)
        );
        assert!(r.steps <= r.steps_budget);
        assert!((0.0..=1.0).contains(&r.coverage) && r.coverage > 0.0);
        let s = r.split.as_str();
        assert_eq!(r.files.a, format!("{s}A/{}", r.name));
        assert_eq!(r.files.b, format!("{s}B/{}", r.name));
        assert_eq!(r.files.paired_b, format!("pairedB/{}", r.name));
        for f in [&r.files.a, &r.files.b, &r.files.paired_b] {
            let img = image::open(out.join(f)).unwrap();
            assert_eq!(img.color(), image::ColorType::L8, "{f}");
            let g = img.to_luma8();
            assert_eq!(g.dimensions(), (64, 64), "{f}");
            assert!(
                g.pixels().all(|p| [0u8, 205, 254].contains(&p.0[0])),
                "{f}: grey levels outside the map_saver palette"
            );
        }
        // The erroneous map and its paired clean map share the frame: most observed free
        // cells are free in the clean map too.
        let a = image::open(out.join(&r.files.a)).unwrap().to_luma8();
        let p = image::open(out.join(&r.files.paired_b)).unwrap().to_luma8();
        let free_a = a.pixels().filter(|q| q.0[0] == 254).count();
        let both = a
            .pixels()
            .zip(p.pixels())
            .filter(|(x, y)| x.0[0] == 254 && y.0[0] == 254)
            .count();
        assert!(
            free_a > 0 && both * 2 > free_a,
            "{}: only {both} of {free_a} free cells agree",
            r.name
        );
    }
    // Every image in the dataset has a manifest line.
    for dir in ["trainA", "trainB", "testA", "testB", "pairedB"] {
        let Ok(entries) = std::fs::read_dir(out.join(dir)) else {
            continue;
        };
        for e in entries {
            let name = e.unwrap().file_name().into_string().unwrap();
            assert!(
                records.iter().any(|r| r.name == name),
                "{dir}/{name} has no manifest line"
            );
        }
    }
    let summary_json: agent::Summary =
        serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap();
    assert_eq!(summary_json.pairs, records.len());
    assert_eq!(summary_json.per_policy["frontier"].pairs, 6);
    assert_eq!(summary_json.per_policy["random"].pairs, 3);
}

#[test]
fn split_all_follows_the_official_lists_and_bad_configs_name_the_key() {
    let (jobs, _) = select_plans(&common::samples(), Split::All, None, 0.3).unwrap();
    let lists = houseexpo::SplitLists::find(&common::samples()).unwrap();
    for j in &jobs {
        let want = if lists.test.contains(&j.plan.id) {
            "test"
        } else {
            "train"
        };
        assert_eq!(j.split.as_str(), want, "{}", j.plan.id);
    }
    let (test, _) = select_plans(&common::samples(), Split::Test, None, 0.3).unwrap();
    assert!(!test.is_empty() && test.iter().all(|j| j.split.as_str() == "test"));
    assert_eq!(
        test.len(),
        jobs.iter().filter(|j| j.split.as_str() == "test").count()
    );

    let bad = serde_json::json!({ "seed": 1, "sim": common::sim_json(false), "agents": [{ "policy": "greedy", "steps": 5, "severity": 1 }] });
    let e = GenerateConfig::from_json(&bad.to_string(), Path::new("c.json"))
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("agents[0].policy") && e.contains("greedy"),
        "{e}"
    );
    let bad =
        serde_json::json!({ "seed": 1, "sim": common::sim_json(false), "agents": [], "colour": 1 });
    let e = GenerateConfig::from_json(&bad.to_string(), Path::new("c.json"))
        .unwrap_err()
        .to_string();
    assert!(e.contains("c.json") && e.contains("colour"), "{e}");
    let e = GenerateConfig::load(Path::new("/nonexistent/gen.json"))
        .unwrap_err()
        .to_string();
    assert!(e.contains("/nonexistent/gen.json"), "{e}");
    // The shipped preset loads and validates.
    let preset =
        GenerateConfig::load(&common::repo().join("configs/generate/gan-slam.json")).unwrap();
    assert_eq!(preset.config.agents.len(), 12);
    assert!(
        preset
            .config
            .agents
            .windows(2)
            .all(|w| w[0].steps < w[1].steps)
    );
    // Every preset in the folder loads and validates (the tiled and mild variants included).
    let mut n = 0;
    for entry in std::fs::read_dir(common::repo().join("configs/generate")).unwrap() {
        let path = entry.unwrap().path();
        if path.extension().is_some_and(|e| e == "json") {
            let c = GenerateConfig::load(&path).unwrap_or_else(|e| panic!("{e}"));
            assert_eq!(c.config.agents.len(), 12, "{}", path.display());
            n += 1;
        }
    }
    assert!(n >= 5, "{n} presets");
}

#[test]
fn real_look_models_are_seeded_and_recorded_in_the_manifest() {
    let text = std::fs::read_to_string(common::repo().join("configs/sim/gan-slam-real-local.json"))
        .unwrap();
    let sim: serde_json::Value = serde_json::from_str(&text).unwrap();
    let cfg = serde_json::json!({
        "seed": 7,
        "sim": sim,
        "augment": { "rotate": false, "crop_min": 1.0, "crop_max": 1.0, "size": 64 },
        "agents": [
            { "policy": "frontier", "steps": 30, "severity": 1.0 },
            { "policy": "frontier", "steps": 30, "severity": 1.0 },
            { "policy": "frontier", "steps": 30, "severity": 1.0 },
            { "policy": "frontier", "steps": 30, "severity": 1.0 }
        ]
    });
    let cfg = GenerateConfig::from_json(&cfg.to_string(), Path::new("real.json")).unwrap();
    let tmp = tempfile::tempdir().unwrap();
    let manifest = |name: &str| {
        let opts = RunOptions {
            out: tmp.path().join(name),
            workers: Some(2),
        };
        generate(&cfg, &plans(), Vec::new(), &opts, &|_| {}).unwrap();
        std::fs::read_to_string(tmp.path().join(name).join("manifest.jsonl")).unwrap()
    };
    let text = manifest("a");
    assert_eq!(text, manifest("b"), "same seed, same manifest");
    let records: Vec<SampleRecord> = text
        .lines()
        .map(|l| serde_json::from_str(l).unwrap())
        .collect();
    assert_eq!(records.len(), 12);
    for r in &records {
        let c = r.clutter;
        assert!(
            c.chairs + c.tables + c.shelves > 0,
            "{}: no clutter recorded",
            r.name
        );
        assert!(
            r.errors.open_doors <= 3 && r.errors.people <= 3,
            "{}",
            r.name
        );
    }
    // The counts are drawn per episode and written only when drawn.
    assert!(records.iter().any(|r| r.errors.people > 0));
    assert!(records.iter().any(|r| r.errors.open_doors > 0));
    for (line, r) in text.lines().zip(&records) {
        assert_eq!(line.contains("\"people\":"), r.errors.people > 0);
        assert_eq!(line.contains("\"open_doors\":"), r.errors.open_doors > 0);
        assert!(line.contains("\"clutter\":{\"chairs\":"), "{line}");
    }
}
