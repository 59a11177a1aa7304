//! Vector scores over a generated dataset: for each sample with a true polygon
//! (`pairedB_poly/<name>.geojson`), vectorise the truth raster (`pairedB/`, the method's own
//! floor), the raw input (`testA/`) and, where given, the cleaner's output
//! (`ganslam eval`'s `outputs/<name>.png`), and score each against the polygon.
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use serde_json::{Value, json};

use crate::score::{F1, ScoreParams, Scores, score};
use crate::{VectorError, VectorOptions, load_grid, truth, vectorize};

/// Mean scores of one source over the samples.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct SourceSummary {
    pub n: usize,
    /// Samples that could not be vectorised (no free space): they score 0.
    pub failed: usize,
    pub iou: f64,
    pub wall_f1: f64,
    pub corner_f1: f64,
    /// Pooled over all samples (sums of matches and counts).
    pub walls: F1,
    pub corners: F1,
    /// Mean |predicted − true| rooms, over samples whose truth counts its rooms.
    pub room_abs_error: f64,
    room_n: usize,
}

impl SourceSummary {
    fn add(&mut self, s: Option<&Scores>) {
        self.n += 1;
        let Some(s) = s else {
            self.failed += 1;
            return;
        };
        self.iou += s.iou;
        self.wall_f1 += s.walls.f1();
        self.corner_f1 += s.corners.f1();
        for (sum, x) in [(&mut self.walls, s.walls), (&mut self.corners, s.corners)] {
            sum.predicted += x.predicted;
            sum.truth += x.truth;
            sum.matched += x.matched;
        }
        if let Some(e) = s.room_count_error() {
            self.room_abs_error += e.unsigned_abs() as f64;
            self.room_n += 1;
        }
    }

    fn finish(&mut self) {
        let n = self.n.max(1) as f64;
        self.iou /= n;
        self.wall_f1 /= n;
        self.corner_f1 /= n;
        self.room_abs_error /= self.room_n.max(1) as f64;
    }

    pub fn to_json(&self) -> Value {
        json!({"n": self.n, "failed": self.failed, "polygon_iou": self.iou,
               "wall_f1": self.wall_f1, "corner_f1": self.corner_f1,
               "wall_f1_pooled": self.walls.f1(), "wall_precision_pooled": self.walls.precision(),
               "wall_recall_pooled": self.walls.recall(), "corner_f1_pooled": self.corners.f1(),
               "room_count_abs_error": self.room_abs_error})
    }
}

/// One sample's name and images, from `manifest.jsonl`.
struct Sample {
    name: String,
    input: PathBuf,
    truth_raster: PathBuf,
}

fn samples(data: &Path, split: &str) -> Result<Vec<Sample>, VectorError> {
    let manifest = data.join("manifest.jsonl");
    let text = std::fs::read_to_string(&manifest).map_err(|source| VectorError::Io {
        path: manifest.clone(),
        source,
    })?;
    let mut out = Vec::new();
    for (i, line) in text
        .lines()
        .enumerate()
        .filter(|(_, l)| !l.trim().is_empty())
    {
        let bad = |msg: &str| VectorError::Truth {
            path: manifest.clone(),
            msg: format!("line {}: {msg}", i + 1),
        };
        let v: Value = serde_json::from_str(line).map_err(|e| bad(&format!("not JSON: {e}")))?;
        let get = |k: &str| v.pointer(k).and_then(Value::as_str);
        let name = get("/name").ok_or_else(|| bad("missing string key `name`"))?;
        if get("/split") != Some(split) {
            continue;
        }
        out.push(Sample {
            name: name.trim_end_matches(".png").to_string(),
            input: data.join(get("/files/a").unwrap_or_default()),
            truth_raster: data.join(get("/files/paired_b").unwrap_or_default()),
        });
    }
    Ok(out)
}

/// Scores of each source per sample and their means.
#[derive(Clone, Debug, Default)]
pub struct DatasetScores {
    pub per_source: BTreeMap<String, SourceSummary>,
    pub per_sample: Vec<Value>,
}

/// Score up to `n` samples of `split` that have a true polygon; `outputs` holds the cleaned
/// maps as `<name>.png` (then only samples with one are scored). `progress(done, total)` is called after each sample.
pub fn score_dataset(
    data: &Path,
    outputs: Option<&Path>,
    split: &str,
    n: usize,
    opts: &VectorOptions,
    progress: &mut dyn FnMut(usize, usize),
) -> Result<DatasetScores, VectorError> {
    let params = ScoreParams::default();
    let all: Vec<Sample> = samples(data, split)?
        .into_iter()
        .filter(|s| data.join(poly_path(&s.name)).is_file())
        // With outputs, the samples that were cleaned (an eval scores a subset).
        .filter(|s| outputs.is_none_or(|o| o.join(format!("{}.png", s.name)).is_file()))
        .take(n)
        .collect();
    if all.is_empty() {
        return Err(VectorError::Truth {
            path: data.to_path_buf(),
            msg: format!(
                "no {split} samples with a true polygon (expected pairedB_poly/<name>.geojson; \
                 datasets generated before vector scores existed have none: generate again)"
            ),
        });
    }
    let mut report = DatasetScores::default();
    for (k, s) in all.iter().enumerate() {
        let t = truth::read(&data.join(poly_path(&s.name)))?;
        let res = t.resolution.unwrap_or(0.05);
        let mut sources = vec![
            ("truth_raster", s.truth_raster.clone()),
            ("input", s.input.clone()),
        ];
        if let Some(o) = outputs {
            sources.push(("output", o.join(format!("{}.png", s.name))));
        }
        let mut row = serde_json::Map::new();
        row.insert("name".into(), json!(s.name));
        for (source, path) in sources {
            if !path.is_file() {
                continue;
            }
            let grid = load_grid(&path, res)?;
            let scores = vectorize(&grid, &path.display().to_string(), opts)
                .ok()
                .map(|plan| score(&plan, &t, &params));
            report
                .per_source
                .entry(source.into())
                .or_default()
                .add(scores.as_ref());
            row.insert(
                source.into(),
                scores.map_or(Value::Null, |s| {
                    json!({"iou": s.iou, "wall_f1": s.walls.f1(), "corner_f1": s.corners.f1(),
                           "rooms": s.rooms_predicted, "rooms_true": s.rooms_true})
                }),
            );
        }
        report.per_sample.push(Value::Object(row));
        progress(k + 1, all.len());
    }
    for s in report.per_source.values_mut() {
        s.finish();
    }
    Ok(report)
}

fn poly_path(name: &str) -> String {
    format!("pairedB_poly/{name}.geojson")
}

impl DatasetScores {
    pub fn to_json(&self) -> Value {
        let sources: serde_json::Map<String, Value> = self
            .per_source
            .iter()
            .map(|(k, v)| (k.clone(), v.to_json()))
            .collect();
        json!({"sources": sources, "samples": self.per_sample})
    }

    /// A Markdown table, one row per source.
    pub fn to_markdown(&self) -> String {
        let mut s = String::from(
            "| source | n | failed | polygon IoU | wall F1 (10 cm, 5°) | corner F1 (10 cm) | wall F1 pooled | room count abs. error |\n|---|---|---|---|---|---|---|---|\n",
        );
        for (k, v) in &self.per_source {
            s.push_str(&format!(
                "| {k} | {} | {} | {:.3} | {:.3} | {:.3} | {:.3} | {:.2} |\n",
                v.n,
                v.failed,
                v.iou,
                v.wall_f1,
                v.corner_f1,
                v.walls.f1(),
                v.room_abs_error
            ));
        }
        s
    }
}
