//! Fault tests (issue 29): `kill -9` in the middle of `render` and `generate`, then the same
//! command again, gives exactly the files of an uninterrupted run, with no temporary file left.
use std::collections::BTreeMap;
use std::path::Path;
use std::process::Command;
use std::time::Duration;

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
