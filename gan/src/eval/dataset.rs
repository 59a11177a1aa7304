//! The paired test set: CUT's folder layout plus the generator's `manifest.jsonl`.
//!
//! `DATA/<split>A/<name>.png` is an erroneous map, `DATA/pairedB/<name>.png` its clean map in
//! the same frame, `DATA/<split>B/` the clean maps FID compares against. Each manifest line
//! (written by `ganslam generate`) gives the sample's policy, severity, coverage and drawn
//! error parameters; only the fields used here are read, so the file may grow new ones.
//! Without a manifest, every `<split>A` file with a `pairedB` partner is a sample.
use std::path::{Path, PathBuf};

use serde_json::Value;

use super::EvalError;

/// Coverage below this counts as the paper's "incomplete observations" error.
pub const INCOMPLETE_COVERAGE: f64 = 0.95;

/// One test sample.
#[derive(Clone, Debug, PartialEq)]
pub struct Sample {
    pub name: String,
    /// Erroneous map (domain A).
    pub input: PathBuf,
    /// Clean map in the input's frame.
    pub truth: PathBuf,
    /// The input's time channel (`<split>A_time/<name>`), where the dataset has one.
    pub time: Option<PathBuf>,
    pub policy: Option<String>,
    pub severity: Option<f64>,
    pub coverage: Option<f64>,
    /// The paper's error types present in the sample (see [`error_types`]), or `error_free`.
    pub error_types: Vec<&'static str>,
    pub resolution: f64,
}

/// `DIR_time/NAME` beside `DIR/NAME`, if that file exists.
fn time_sibling(input: &std::path::Path) -> Option<PathBuf> {
    ogm::io::time_in_dataset(input).filter(|p| p.is_file())
}

/// The paper's five SLAM error types (plus PseudoSLAM's own noise) present in one manifest
/// record: a type is present when any of its drawn parameters is non-zero.
pub fn error_types(errors: &Value, coverage: Option<f64>) -> Vec<&'static str> {
    let f = |k: &str| errors.get(k).and_then(Value::as_f64).unwrap_or(0.0);
    let mut t = Vec::new();
    if f("range_sigma_m") > 0.0 || f("spurious_prob") > 0.0 || f("dropout_prob") > 0.0 {
        t.push("sensor_noise");
    }
    if f("odom_scale_error") != 0.0 || f("odom_trans_sigma") > 0.0 {
        t.push("linear_offset");
    }
    if f("odom_rot_sigma_per_rad") > 0.0
        || f("odom_rot_sigma_per_m") > 0.0
        || f("heading_drift_per_m") != 0.0
        || f("jump_prob") > 0.0
    {
        t.push("angular_offset");
    }
    if coverage.is_some_and(|c| c < INCOMPLETE_COVERAGE) {
        t.push("incomplete_observation");
    }
    if f("glass_fraction") > 0.0 && f("glass_pass_prob") > 0.0 {
        t.push("accidental_observation");
    }
    if f("pseudo_beam_sigma_px") > 0.0
        || f("pseudo_reg_linear_px") > 0.0
        || f("pseudo_reg_angular") > 0.0
    {
        t.push("pseudoslam_noise");
    }
    if t.is_empty() {
        t.push("error_free");
    }
    t
}

/// [`error_types`] of a manifest line, plus `clutter` when furniture was placed in its world.
pub fn record_error_types(record: &Value, coverage: Option<f64>) -> Vec<&'static str> {
    let mut t = error_types(record.get("errors").unwrap_or(&Value::Null), coverage);
    if record.get("furniture").and_then(Value::as_u64).unwrap_or(0) > 0 {
        t.retain(|&k| k != "error_free");
        t.push("clutter");
    }
    t
}

fn split_dir(data: &Path, split: &str, domain: &str) -> PathBuf {
    data.join(format!("{split}{domain}"))
}

/// The samples of `split` ("train" or "test"), sorted by name; those whose files are missing
/// are skipped (a killed generator run), as the generator's own reader does.
pub fn list_samples(data: &Path, split: &str) -> Result<Vec<Sample>, EvalError> {
    if split != "train" && split != "test" {
        return Err(EvalError::Dataset(format!(
            "split `{split}`: expected `train` or `test`"
        )));
    }
    let manifest = data.join("manifest.jsonl");
    let mut out = if manifest.exists() {
        from_manifest(data, &manifest, split)?
    } else {
        from_folders(data, split)?
    };
    out.sort_by(|a, b| a.name.cmp(&b.name));
    if out.is_empty() {
        return Err(EvalError::Dataset(format!(
            "{}: no {split} samples (expected {split}A/*.png with a pairedB/ partner)",
            data.display()
        )));
    }
    Ok(out)
}

fn from_manifest(data: &Path, manifest: &Path, split: &str) -> Result<Vec<Sample>, EvalError> {
    let text = std::fs::read_to_string(manifest).map_err(|e| EvalError::file(manifest, e))?;
    let mut out = Vec::new();
    for (i, line) in text.lines().enumerate() {
        if line.trim().is_empty() {
            continue;
        }
        let at = |msg: String| EvalError::file(manifest, format!("line {}: {msg}", i + 1));
        let v: Value = serde_json::from_str(line).map_err(|e| at(format!("not JSON: {e}")))?;
        let s = |k: &str| v.get(k).and_then(Value::as_str);
        let name = s("name").ok_or_else(|| at("missing string key `name`".into()))?;
        if s("split").ok_or_else(|| at("missing string key `split`".into()))? != split {
            continue;
        }
        let files = v.get("files");
        let file = |k: &str, default: String| {
            files
                .and_then(|f| f.get(k))
                .and_then(Value::as_str)
                .map(str::to_string)
                .unwrap_or(default)
        };
        let input = data.join(file("a", format!("{split}A/{name}")));
        let truth = data.join(file("paired_b", format!("pairedB/{name}")));
        if !input.exists() || !truth.exists() {
            continue;
        }
        let coverage = v.get("coverage").and_then(Value::as_f64);
        out.push(Sample {
            name: name.trim_end_matches(".png").to_string(),
            time: time_sibling(&input),
            input,
            truth,
            policy: s("policy").map(str::to_string),
            severity: v.get("severity").and_then(Value::as_f64),
            coverage,
            error_types: record_error_types(&v, coverage),
            resolution: v
                .pointer("/map/resolution_m")
                .and_then(Value::as_f64)
                .filter(|r| *r > 0.0)
                .unwrap_or(0.05),
        });
    }
    Ok(out)
}

fn pngs(dir: &Path) -> Result<Vec<PathBuf>, EvalError> {
    let rd = std::fs::read_dir(dir).map_err(|e| EvalError::file(dir, e))?;
    let mut v: Vec<PathBuf> = rd
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.extension().is_some_and(|x| x.eq_ignore_ascii_case("png")))
        .collect();
    v.sort();
    Ok(v)
}

fn from_folders(data: &Path, split: &str) -> Result<Vec<Sample>, EvalError> {
    let paired = data.join("pairedB");
    let mut out = Vec::new();
    for input in pngs(&split_dir(data, split, "A"))? {
        let Some(file) = input.file_name() else {
            continue;
        };
        let truth = paired.join(file);
        if !truth.exists() {
            continue;
        }
        out.push(Sample {
            name: file.to_string_lossy().trim_end_matches(".png").to_string(),
            time: time_sibling(&input),
            input,
            truth,
            policy: None,
            severity: None,
            coverage: None,
            error_types: Vec::new(),
            resolution: 0.05,
        });
    }
    Ok(out)
}

/// The clean maps of `split` that FID compares against (`<split>B/*.png`, sorted).
pub fn reference_images(data: &Path, split: &str) -> Result<Vec<PathBuf>, EvalError> {
    let dir = split_dir(data, split, "B");
    let v = pngs(&dir)?;
    if v.is_empty() {
        return Err(EvalError::file(
            &dir,
            "no PNG files (the clean maps FID compares against)",
        ));
    }
    Ok(v)
}
