//! Regression tests of issue 29 (reliability), each on tiny inputs: outputs are never destroyed
//! (the `--out` claim, the lock, leftovers). Every refusal must be a clean error (exit 1 or
//! clap's 2), never a panic (101) or an abort.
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
    args.extend([&"--steps" as &dyn AsRef<std::ffi::OsStr>, &"2", &"--out", &out]);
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
    assert_eq!(std::fs::read(dir.join("chapter1.tex")).unwrap(), b"precious");
    ok(&survey(&dir, &["--force"]));
    assert_eq!(std::fs::read(dir.join("chapter1.tex")).unwrap(), b"precious");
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
    refused(&o, &["already holds a training run", "another network config", "--resume"]);
    assert_eq!(
        std::fs::read_to_string(run.join("losses.jsonl")).unwrap(),
        "{\"iter\": 5}\n"
    );
}
