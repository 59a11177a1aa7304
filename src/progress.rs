//! One progress-bar style for every long job (hidden when stderr is not a terminal).
use indicatif::{ProgressBar, ProgressStyle};

/// A bar over `len` items with rate and ETA; `unit` names the items ("plans", "scans", "it").
pub fn bar(len: u64, unit: &str) -> ProgressBar {
    let pb = ProgressBar::new(len);
    let template = format!(
        "{{spinner}} {{msg}} [{{elapsed_precise}}] {{wide_bar}} {{pos}}/{{len}} {unit} ({{per_sec}}, ETA {{eta}})"
    );
    if let Ok(style) = ProgressStyle::with_template(&template) {
        pb.set_style(style.progress_chars("=> "));
    }
    pb
}
