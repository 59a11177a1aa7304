//! JSON-lines logs of long jobs (training losses, PPO updates): one record appended per line;
//! on a resume the lines past the resumed step are dropped first, so the log of a resumed run
//! reads as the log of one uninterrupted run.
use std::io::Write;
use std::path::Path;

use serde::Serialize;

/// Append `v` as one JSON line (the file is created if needed).
pub fn append_jsonl(path: &Path, v: &impl Serialize) -> std::io::Result<()> {
    let line = serde_json::to_string(v)?;
    let mut f = std::fs::OpenOptions::new()
        .create(true)
        .append(true)
        .open(path)?;
    writeln!(f, "{line}")
}

/// Keep only the lines whose integer field `key` is at most `last` (lines without it, or not
/// JSON, go too), rewritten atomically. A missing file is left missing.
pub fn truncate_jsonl(path: &Path, key: &str, last: u64) -> std::io::Result<()> {
    if !path.is_file() {
        return Ok(());
    }
    let text = std::fs::read_to_string(path)?;
    let kept: String = text
        .lines()
        .filter(|l| {
            serde_json::from_str::<serde_json::Value>(l)
                .ok()
                .and_then(|v| v.get(key).and_then(serde_json::Value::as_u64))
                .is_some_and(|i| i <= last)
        })
        .map(|l| format!("{l}\n"))
        .collect();
    super::write_atomic(path, kept.as_bytes())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_resumed_log_keeps_the_lines_up_to_the_step() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("losses.jsonl");
        for i in [10u64, 20, 30] {
            append_jsonl(&p, &serde_json::json!({"iter": i, "loss": 0.5})).unwrap();
        }
        std::fs::write(&p, std::fs::read_to_string(&p).unwrap() + "{\"iter\": 4\n").unwrap();
        truncate_jsonl(&p, "iter", 20).unwrap();
        let text = std::fs::read_to_string(&p).unwrap();
        assert_eq!(
            text, "{\"iter\":10,\"loss\":0.5}\n{\"iter\":20,\"loss\":0.5}\n",
            "a cut last line goes too"
        );
        truncate_jsonl(&dir.path().join("none.jsonl"), "iter", 5).unwrap();
        assert!(!dir.path().join("none.jsonl").exists());
    }
}
