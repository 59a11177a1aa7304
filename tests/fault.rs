//! Fault tests (issue 29): `kill -9` in the middle of `render`, `generate` and `train`, then the same
//! command again (`train` with `--resume`), gives exactly the output of an uninterrupted run,
//! with no temporary file left.
use std::collections::BTreeMap;
use std::path::Path;
use std::process::Command;
use std::time::Duration;

mod common;

fn repo() -> &'static Path {
    Path::new(env!("CARGO_MANIFEST_DIR"))
}

fn cmd(args: &[&str], out: &Path) -> Command {
    let mut c = Command::new(env!("CARGO_BIN_EXE_ganslam"));
    c.current_dir(repo()).args(args).arg("--out").arg(out);
    c
}

/// Every file below `dir` (relative path → bytes), without the lock and marker.
fn files(dir: &Path) -> BTreeMap<String, Vec<u8>> {
    let mut out = BTreeMap::new();
    let mut stack = vec![dir.to_path_buf()];
    while let Some(d) = stack.pop() {
        for e in std::fs::read_dir(&d).unwrap() {
            let p = e.unwrap().path();
            if p.is_dir() {
                stack.push(p);
            } else {
                let rel = p.strip_prefix(dir).unwrap().display().to_string();
                out.insert(rel, std::fs::read(&p).unwrap());
            }
        }
    }
    out.remove(ogm::io::LOCK);
    out
}

/// Run `args` killed with SIGKILL after `after`, then to the end, twice over (two kill points),
/// and compare with one uninterrupted run.
fn kill_then_resume(args: &[&str], after: &[u64], keep: impl Fn(&str) -> bool) {
    let t = tempfile::tempdir().unwrap();
    let straight = t.path().join("straight");
    let st = cmd(args, &straight).output().unwrap();
    assert!(
        st.status.success(),
        "{}",
        String::from_utf8_lossy(&st.stderr)
    );
    let want: BTreeMap<_, _> = files(&straight)
        .into_iter()
        .filter(|(k, _)| keep(k))
        .collect();
    assert!(want.len() > 3, "{:?}", want.keys());
    for (i, ms) in after.iter().enumerate() {
        let out = t.path().join(format!("killed{i}"));
        let mut child = cmd(args, &out)
            .stderr(std::process::Stdio::null())
            .spawn()
            .unwrap();
        std::thread::sleep(Duration::from_millis(*ms));
        let _ = child.kill();
        let _ = child.wait();
        let again = cmd(args, &out).output().unwrap();
        assert!(
            again.status.success(),
            "{}",
            String::from_utf8_lossy(&again.stderr)
        );
        let got: BTreeMap<_, _> = files(&out).into_iter().filter(|(k, _)| keep(k)).collect();
        assert_eq!(
            got.keys().collect::<Vec<_>>(),
            want.keys().collect::<Vec<_>>(),
            "kill after {ms} ms"
        );
        for (k, v) in &want {
            assert!(got[k] == *v, "{k} differs after a kill at {ms} ms");
        }
        assert!(
            !files(&out).keys().any(|k| k.contains(".tmp.")),
            "temporary files left"
        );
    }
}

#[test]
fn render_killed_and_resumed_matches_an_uninterrupted_run() {
    kill_then_resume(
        &[
            "render",
            "houseexpo/samples",
            "--resolution",
            "0.02",
            "--skip-existing",
        ],
        &[150, 400],
        |_| true,
    );
}

#[test]
fn generate_killed_and_resumed_matches_an_uninterrupted_run() {
    let t = tempfile::tempdir().unwrap();
    let sim = repo().join("configs/sim/gan-slam.json");
    let cfg = t.path().join("gen.json");
    std::fs::write(
        &cfg,
        format!(
            r#"{{"seed": 3, "sim": {:?}, "augment": {{"size": 64}},
                "agents": [{{"policy": "frontier", "steps": 30, "severity": 1}}]}}"#,
            sim.display().to_string()
        ),
    )
    .unwrap();
    let cfg = cfg.display().to_string();
    kill_then_resume(
        &[
            "generate",
            "--plans",
            "houseexpo/samples",
            "--limit",
            "6",
            "--workers",
            "1",
            "--config",
            &cfg,
        ],
        &[300, 900],
        // The manifest's lines follow completion order and summary.json holds timings: the
        // samples themselves must be identical.
        |k| k.ends_with(".png"),
    );
}

/// A tiny generator's training run: 32² whole maps, ngf 4, a checkpoint every 10 iterations.
const TINY_TRAIN: &str = r#"{
  "model": {"input_nc": 1, "output_nc": 1, "ngf": 4, "n_blocks": 1, "ndf": 4, "n_layers_d": 2,
            "size": 32, "netf_nc": 16},
  "nce_layers": [0, 4, 8, 12], "qs_layers": [3], "num_patches": 16,
  "lr": 0.002, "n_epochs": 100, "n_epochs_decay": 0, "max_iters": 120, "seed": 11,
  "log_every": 1, "sample_every": 0, "checkpoint_every": 10, "eval_every": 0
}"#;

/// The tensor payload of a sealed burnpack file: its data section, after the header
/// (magic, version, metadata size, metadata, padded to 256 bytes) and before the seal trailer.
/// The metadata holds per-process parameter ids; the payload holds the weights.
fn bpk_payload(path: &Path) -> Vec<u8> {
    let b = std::fs::read(path).unwrap();
    let meta = u32::from_le_bytes(b[6..10].try_into().unwrap()) as usize;
    let start = (10 + meta).div_ceil(256) * 256;
    b[start..b.len() - ogm::io::SEAL_LEN].to_vec()
}

fn lines(p: &Path) -> usize {
    std::fs::read_to_string(p).map_or(0, |t| t.lines().count())
}

/// `kill -9` during `train` once a checkpoint exists, then `train --resume`: the same loss log,
/// the same tensor payloads of the three networks, and a generator that translates a map to the
/// same floats as an uninterrupted run's.
#[test]
fn train_killed_and_resumed_matches_an_uninterrupted_run() {
    let t = tempfile::tempdir().unwrap();
    let data = t.path().join("data");
    let gen_cfg = t.path().join("gen.json");
    std::fs::write(
        &gen_cfg,
        format!(
            r#"{{"seed": 5, "sim": {:?}, "augment": {{"size": 32}},
                "agents": [{{"policy": "frontier", "steps": 30, "severity": 1}}]}}"#,
            repo()
                .join("configs/sim/gan-slam.json")
                .display()
                .to_string()
        ),
    )
    .unwrap();
    let gen_args = ["generate", "--plans", "houseexpo/samples", "--limit", "10"];
    let st = cmd(&gen_args, &data)
        .args(["--config", &gen_cfg.display().to_string()])
        .output()
        .unwrap();
    assert!(
        st.status.success(),
        "{}",
        String::from_utf8_lossy(&st.stderr)
    );
    let cfg = t.path().join("tiny.json");
    std::fs::write(&cfg, TINY_TRAIN).unwrap();
    let (data, cfg) = (data.display().to_string(), cfg.display().to_string());
    let train = |out: &Path, resume: bool| {
        let mut c = cmd(&["train", "--data", &data, "--config", &cfg], out);
        if resume {
            c.arg("--resume");
        }
        c
    };
    let straight = t.path().join("straight");
    let st = train(&straight, false).output().unwrap();
    assert!(
        st.status.success(),
        "{}",
        String::from_utf8_lossy(&st.stderr)
    );
    let want_log = std::fs::read(straight.join("losses.jsonl")).unwrap();
    assert_eq!(lines(&straight.join("losses.jsonl")), 120);
    let dev = gan::default_device();
    let probe: Vec<f32> = (0..32 * 32).map(|i| [1.0, -1.0, 0.0][i % 7 % 3]).collect();
    let translate = |run: &Path| {
        gan::Cleaner::load(&run.join("generator.bpk"), &dev)
            .unwrap()
            .translate(&probe)
    };
    let want = translate(&straight);
    // Killed after the first and after the fourth checkpoint.
    for (i, logged) in [12usize, 45].into_iter().enumerate() {
        let out = t.path().join(format!("killed{i}"));
        let saved = out.join("checkpoint").join("state.json");
        common::kill_when(&mut train(&out, false), || {
            lines(&out.join("losses.jsonl")) >= logged && saved.is_file()
        });
        let again = train(&out, true).output().unwrap();
        assert!(
            again.status.success(),
            "{}",
            String::from_utf8_lossy(&again.stderr)
        );
        assert!(
            std::fs::read(out.join("losses.jsonl")).unwrap() == want_log,
            "the loss log differs after a kill at {logged} lines"
        );
        assert_eq!(translate(&out), want, "kill at {logged} lines");
        // The optimizer files differ byte-wise between any two processes (their state is keyed
        // by per-process parameter ids): they are compared through the losses above.
        let nets = [
            "generator.bpk",
            "checkpoint/generator.bpk",
            "checkpoint/discriminator.bpk",
            "checkpoint/patch_f.bpk",
        ];
        for f in nets {
            assert!(
                bpk_payload(&out.join(f)) == bpk_payload(&straight.join(f)),
                "{f}: tensor payload differs after a kill at {logged} lines"
            );
        }
        assert!(
            !files(&out).keys().any(|k| k.contains(".tmp")),
            "temporary files left"
        );
    }
}

/// `map` is not resumable: the same command again maps the whole log, and a killed run leaves
/// nothing that changes the outputs of the next.
#[test]
fn map_killed_then_rerun_matches_an_uninterrupted_run() {
    kill_then_resume(
        &[
            "map",
            "slam/data/intel_head150.gfs.log",
            "--config",
            "configs/slam/carmen.json",
            "--add-odometry-noise",
            "--limit",
            "150",
        ],
        &[300, 1500],
        // report.json holds timings.
        |k| k != "report.json",
    );
}

/// A small tmpfs mounted for one test, unmounted when dropped.
struct SmallDisk {
    dir: tempfile::TempDir,
}

impl SmallDisk {
    /// `None` (after a SKIP line) where this process may not mount.
    fn mount(bytes: u64) -> Option<SmallDisk> {
        let dir = tempfile::tempdir().unwrap();
        let ok = Command::new("mount")
            .args(["-t", "tmpfs", "-o", &format!("size={bytes}"), "tmpfs"])
            .arg(dir.path())
            .stderr(std::process::Stdio::null())
            .status()
            .is_ok_and(|s| s.success());
        if !ok {
            eprintln!("SKIP full-disk test: cannot mount a tmpfs here (needs root)");
            return None;
        }
        Some(SmallDisk { dir })
    }
}

impl Drop for SmallDisk {
    fn drop(&mut self) {
        let _ = Command::new("umount").arg(self.dir.path()).status();
    }
}

/// A full disk: `render` stops with an error naming the file and the cause, and leaves only
/// whole files (each map it kept loads) and no temporary file.
#[test]
fn a_full_disk_gives_a_clear_error_and_no_partial_file() {
    let Some(disk) = SmallDisk::mount(256 * 1024) else {
        return;
    };
    let out = disk.dir.path().join("render");
    let o = cmd(
        &["render", "houseexpo/samples", "--resolution", "0.02"],
        &out,
    )
    .output()
    .unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(
        !o.status.success(),
        "a 256 KiB disk cannot hold the renders"
    );
    assert!(
        err.contains("No space left on device") && err.contains(&*out.to_string_lossy()),
        "{err}"
    );
    let kept = files(&out);
    assert!(
        !kept.keys().any(|k| k.contains(".tmp")),
        "{:?}",
        kept.keys()
    );
    for name in kept.keys().filter(|k| k.ends_with(".yaml")) {
        let pgm = name.replace(".yaml", ".pgm");
        if kept.contains_key(&pgm) {
            ogm::io::load_map(out.join(name)).unwrap_or_else(|e| panic!("{name}: {e}"));
        }
    }
}
