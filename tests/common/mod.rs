//! Helpers shared by the command-line test binaries.
use std::process::{Command, Stdio};
use std::time::Duration;

/// Spawn `cmd`, `kill -9` it as soon as `ready()` holds (failing if it ends first), and reap it.
pub fn kill_when(cmd: &mut Command, ready: impl Fn() -> bool) {
    let mut child = cmd.stderr(Stdio::null()).spawn().unwrap();
    while !ready() {
        assert!(
            child.try_wait().unwrap().is_none(),
            "finished before the kill"
        );
        std::thread::sleep(Duration::from_millis(2));
    }
    let _ = child.kill();
    let _ = child.wait();
}
