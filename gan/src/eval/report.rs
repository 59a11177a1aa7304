//! `ganslam eval`: a generator (or, as a baseline, the inputs themselves) scored on a paired
//! test set — a distribution distance against clean maps as the paper reports (FID with
//! pytorch-fid's weights, `fd_random_inception` without), and pixel metrics against each
//! sample's true map (`pairedB/`), overall and per error type, severity and policy.
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use ogm::io::{MapParams, load_image_as_map, load_time_png, write_atomic};
use ogm::metrics::scorecard::scorecard;
use ogm::metrics::{MetricsOptions, compare, known_mask};
use ogm::{Cell, ProbGrid, TrinaryGrid};
use rand::SeedableRng;
use rand::seq::SliceRandom;
use rand_chacha::ChaCha8Rng;
use serde::Serialize;

use super::dataset::{Sample, list_samples, reference_images};
use super::{EvalError, FeatureStats, FidInception, GrayImage, frechet_distance};
use crate::clean::{CleanOptions, Cleaner};

mod markdown;
pub use markdown::{CARD_KEYS, grid_image, markdown, save_gray_png, save_png};

/// What is scored.
pub enum Subject<'a> {
    /// The inputs themselves (`--baseline`).
    Baseline,
    /// A generator, through the paper's cleaning pipeline.
    Model {
        cleaner: &'a Cleaner,
        options: CleanOptions,
        name: String,
        /// Feed the samples' time channels to a time-channel model (false: clean as if the
        /// maps had none, to measure what the channel buys).
        use_time: bool,
    },
}

impl Subject<'_> {
    fn apply(&self, input: &TrinaryGrid, time: Option<&ProbGrid>) -> TrinaryGrid {
        match self {
            Subject::Baseline => input.clone(),
            Subject::Model {
                cleaner, options, ..
            } => cleaner.clean_with_time(input, time, options),
        }
    }
    fn name(&self) -> String {
        match self {
            Subject::Baseline => "baseline (inputs scored as outputs)".into(),
            Subject::Model { name, .. } => name.clone(),
        }
    }
}

#[derive(Clone, Debug)]
pub struct EvalOptions {
    pub data: PathBuf,
    /// "test" or "train".
    pub split: String,
    /// At most this many samples (a seeded subset when the split has more).
    pub n: usize,
    pub seed: u64,
    pub boundary_tolerance_cells: f64,
    /// Samples per PNG grid (random and worst).
    pub grid_samples: usize,
    /// Images per Inception forward pass.
    pub batch: usize,
}

impl Default for EvalOptions {
    fn default() -> Self {
        EvalOptions {
            data: PathBuf::new(),
            split: "test".into(),
            n: 1000,
            seed: 0,
            boundary_tolerance_cells: 1.0,
            grid_samples: 8,
            batch: 8,
        }
    }
}

/// The metrics of one map against its truth: the pixel metrics over the cells the truth knows
/// (occupied/free IoU, wall boundary F1 at the eval's tolerance, accuracy), comparable with
/// earlier reports, and the floor-plan scorecard ([`ogm::metrics::scorecard`]).
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize)]
pub struct Scores {
    pub occupied_iou: f64,
    pub free_iou: f64,
    pub boundary_f1: f64,
    pub accuracy: f64,
    pub wall_f1_1: f64,
    pub wall_f1_2: f64,
    pub wall_precision_2: f64,
    pub wall_recall_2: f64,
    pub false_walls: f64,
    pub leak: f64,
    pub free_recall_hull: f64,
}

impl Scores {
    fn fields(&self) -> [f64; 11] {
        [
            self.occupied_iou,
            self.free_iou,
            self.boundary_f1,
            self.accuracy,
            self.wall_f1_1,
            self.wall_f1_2,
            self.wall_precision_2,
            self.wall_recall_2,
            self.false_walls,
            self.leak,
            self.free_recall_hull,
        ]
    }
    fn from_fields(f: [f64; 11]) -> Scores {
        let [
            occupied_iou,
            free_iou,
            boundary_f1,
            accuracy,
            wall_f1_1,
            wall_f1_2,
            wall_precision_2,
            wall_recall_2,
            false_walls,
            leak,
            free_recall_hull,
        ] = f;
        Scores {
            occupied_iou,
            free_iou,
            boundary_f1,
            accuracy,
            wall_f1_1,
            wall_f1_2,
            wall_precision_2,
            wall_recall_2,
            false_walls,
            leak,
            free_recall_hull,
        }
    }
    fn zip(&self, o: &Scores, f: impl Fn(f64, f64) -> f64) -> Scores {
        let (a, b) = (self.fields(), o.fields());
        Scores::from_fields(std::array::from_fn(|i| f(a[i], b[i])))
    }
    /// A score by its report key (the scorecard's and the pixel metrics' names).
    pub fn get(&self, key: &str) -> Option<f64> {
        let keys = [
            "occupied_iou",
            "free_iou",
            "boundary_f1",
            "accuracy",
            "wall_f1_1",
            "wall_f1_2",
            "wall_precision_2",
            "wall_recall_2",
            "false_walls",
            "leak",
            "free_recall_hull",
        ];
        keys.iter()
            .position(|k| *k == key)
            .map(|i| self.fields()[i])
    }
}

/// Score `pred` against `truth`: the pixel metrics over the cells the truth knows, and the
/// scorecard, whose recall and hull are judged by what `input` observed.
pub fn score(
    pred: &TrinaryGrid,
    input: &TrinaryGrid,
    truth: &TrinaryGrid,
    tol: f64,
) -> Result<Scores, EvalError> {
    let mask = known_mask(truth);
    let opts = MetricsOptions {
        boundary_tolerance_cells: tol,
    };
    let bad = |e: ogm::metrics::MetricsError| EvalError::Dataset(e.to_string());
    let m = compare(pred, truth, Some(&mask), &opts).map_err(bad)?;
    let c = scorecard(pred, input, truth).map_err(bad)?;
    Ok(Scores {
        occupied_iou: m.occupied.iou,
        free_iou: m.free.iou,
        boundary_f1: m.boundary.f1,
        accuracy: m.accuracy,
        wall_f1_1: c.wall_f1_1.f1,
        wall_f1_2: c.wall_f1_2.f1,
        wall_precision_2: c.wall_f1_2.precision,
        wall_recall_2: c.wall_f1_2.recall,
        false_walls: c.false_walls,
        leak: c.leak,
        free_recall_hull: c.free_recall_hull,
    })
}

#[derive(Clone, Debug, Serialize)]
pub struct SampleResult {
    pub name: String,
    pub policy: Option<String>,
    pub severity: Option<f64>,
    pub coverage: Option<f64>,
    pub error_types: Vec<&'static str>,
    pub input: Scores,
    pub output: Scores,
}

/// Means over a group of samples; `delta` = output − input.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct GroupSummary {
    pub n: usize,
    pub input: Scores,
    pub output: Scores,
    pub delta: Scores,
}

/// Mean scores of `results` (None when empty).
pub fn summarize<'a>(results: impl IntoIterator<Item = &'a SampleResult>) -> Option<GroupSummary> {
    let (mut n, mut i, mut o) = (0usize, Scores::default(), Scores::default());
    for r in results {
        n += 1;
        i = i.zip(&r.input, |a, b| a + b);
        o = o.zip(&r.output, |a, b| a + b);
    }
    if n == 0 {
        return None;
    }
    let mean = |s: Scores| s.zip(&s, |a, _| a / n as f64);
    let (input, output) = (mean(i), mean(o));
    Some(GroupSummary {
        n,
        input,
        output,
        delta: output.zip(&input, |a, b| a - b),
    })
}

/// Group means by a key (a sample may fall in several groups).
pub fn group_by(
    results: &[SampleResult],
    keys: impl Fn(&SampleResult) -> Vec<String>,
) -> BTreeMap<String, GroupSummary> {
    let mut groups: BTreeMap<String, Vec<&SampleResult>> = BTreeMap::new();
    for r in results {
        for k in keys(r) {
            groups.entry(k).or_default().push(r);
        }
    }
    groups
        .into_iter()
        .filter_map(|(k, v)| summarize(v).map(|s| (k, s)))
        .collect()
}

/// The distribution distance of inputs and outputs to the clean reference maps.
#[derive(Clone, Debug, Serialize)]
pub struct Distribution {
    /// `fid` with pytorch-fid's Inception weights, `fd_random_inception` without.
    pub metric: String,
    pub inception: String,
    pub reference: String,
    pub n_reference: usize,
    pub input: f64,
    pub output: f64,
}

#[derive(Clone, Debug, Serialize)]
pub struct EvalReport {
    pub model: String,
    pub baseline: bool,
    pub data: String,
    pub split: String,
    /// Samples in the split with all files present, and how many were scored.
    pub n_available: usize,
    pub n: usize,
    pub seed: u64,
    pub boundary_tolerance_cells: f64,
    pub scored_cells: String,
    pub distribution: Option<Distribution>,
    pub overall: GroupSummary,
    pub by_error_type: BTreeMap<String, GroupSummary>,
    pub by_severity: BTreeMap<String, GroupSummary>,
    pub by_policy: BTreeMap<String, GroupSummary>,
    /// Grid PNG → sample names, top to bottom (columns: input, output, truth).
    pub grids: BTreeMap<String, Vec<String>>,
    pub samples: Vec<SampleResult>,
}

/// A sample's time channel, when it has one and the subject reads it (`--no-time` hides it).
fn load_time(
    s: &Sample,
    input: &TrinaryGrid,
    subject: &Subject,
) -> Result<Option<ProbGrid>, EvalError> {
    let reads = matches!(subject, Subject::Model { cleaner, use_time: true, .. } if cleaner.model().time_channel);
    match &s.time {
        Some(p) if reads => load_time_png(p, input.meta())
            .map(Some)
            .map_err(|e| EvalError::Dataset(e.to_string())),
        _ => Ok(None),
    }
}

fn load_grid(s: &Sample, p: &Path) -> Result<TrinaryGrid, EvalError> {
    load_image_as_map(p, &MapParams::new(s.resolution))
        .map(|m| m.to_trinary())
        .map_err(|e| EvalError::Dataset(e.to_string()))
}

/// Grey bytes of an image file, as pytorch-fid would read a grey PNG.
fn load_gray(p: &Path) -> Result<(usize, usize, Vec<u8>), EvalError> {
    let img = image::open(p)
        .map_err(|e| EvalError::file(p, e))?
        .to_luma8();
    Ok((img.width() as usize, img.height() as usize, img.into_raw()))
}

/// A grid in the map_saver palette, top row first.
pub fn grid_to_gray(g: &TrinaryGrid) -> Vec<u8> {
    g.rows_top_down()
        .flat_map(|r| r.iter().map(|c| c.to_pgm()))
        .collect()
}

fn encode_png(w: usize, h: usize, px: Vec<u8>, what: &Path) -> Result<Vec<u8>, EvalError> {
    ogm::io::encode_grey_png(what, w, h, &px).map_err(|e| EvalError::file(what, e))
}

fn write(path: &Path, bytes: &[u8]) -> Result<(), EvalError> {
    write_atomic(path, bytes).map_err(|e| EvalError::file(path, e))
}

/// Batches grey images through the Inception network.
struct FeatureSink<'a> {
    net: &'a FidInception,
    batch: usize,
    pending: Vec<(usize, usize, Vec<u8>)>,
    rows: Vec<Vec<f32>>,
}

impl FeatureSink<'_> {
    fn push(&mut self, img: (usize, usize, Vec<u8>)) -> Result<(), EvalError> {
        self.pending.push(img);
        if self.pending.len() >= self.batch {
            self.flush()?;
        }
        Ok(())
    }
    fn flush(&mut self) -> Result<(), EvalError> {
        if self.pending.is_empty() {
            return Ok(());
        }
        let views: Vec<GrayImage> = self
            .pending
            .iter()
            .map(|(w, h, p)| GrayImage {
                width: *w,
                height: *h,
                pixels: p,
            })
            .collect();
        let f = self.net.features_gray(&views)?;
        self.rows.extend(f);
        self.pending.clear();
        Ok(())
    }
    fn finish(mut self) -> Result<Vec<Vec<f32>>, EvalError> {
        self.flush()?;
        Ok(self.rows)
    }
}

/// Pick at most `n` of `len` indices, seeded, in ascending order.
fn pick(len: usize, n: usize, seed: u64) -> Vec<usize> {
    let mut idx: Vec<usize> = (0..len).collect();
    if n < len {
        idx.shuffle(&mut ChaCha8Rng::seed_from_u64(seed));
        idx.truncate(n);
        idx.sort_unstable();
    }
    idx
}

/// Run the evaluation and write `report.json`, `report.md`, `grid_random.png`,
/// `grid_worst.png` (and, for a model, `outputs/<name>.png`) into `out`.
/// `progress(stage, done, total)` is called as work proceeds.
pub fn run_eval(
    opts: &EvalOptions,
    subject: &Subject,
    inception: Option<&FidInception>,
    out: &Path,
    progress: &mut dyn FnMut(&str, usize, usize),
) -> Result<EvalReport, EvalError> {
    if opts.n == 0 {
        return Err(EvalError::Dataset("--n must be at least 1".into()));
    }
    let all = list_samples(&opts.data, &opts.split)?;
    let samples: Vec<Sample> = pick(all.len(), opts.n, opts.seed)
        .into_iter()
        .map(|i| all[i].clone())
        .collect();
    let baseline = matches!(subject, Subject::Baseline);
    let batch = opts.batch.max(1);
    let sink = |net| FeatureSink {
        net,
        batch,
        pending: Vec::new(),
        rows: Vec::new(),
    };
    let mut in_feats = inception.map(sink);
    let mut out_feats = if baseline { None } else { inception.map(sink) };
    let mut results = Vec::with_capacity(samples.len());
    let tol = opts.boundary_tolerance_cells;
    for (k, s) in samples.iter().enumerate() {
        progress("samples", k, samples.len());
        let input = load_grid(s, &s.input)?;
        let truth = load_grid(s, &s.truth)?;
        if (input.width(), input.height()) != (truth.width(), truth.height()) {
            return Err(EvalError::file(
                &s.truth,
                format!(
                    "{}×{} but the input {} is {}×{}; expected the same size",
                    truth.width(),
                    truth.height(),
                    s.input.display(),
                    input.width(),
                    input.height()
                ),
            ));
        }
        let time = load_time(s, &input, subject)?;
        let output = subject.apply(&input, time.as_ref());
        let in_scores =
            score(&input, &input, &truth, tol).map_err(|e| EvalError::file(&s.input, e))?;
        let out_scores = if baseline {
            in_scores
        } else {
            score(&output, &input, &truth, tol).map_err(|e| EvalError::file(&s.input, e))?
        };
        if let Some(f) = in_feats.as_mut() {
            f.push(load_gray(&s.input)?)?;
        }
        if !baseline {
            let px = grid_to_gray(&output);
            let p = out.join("outputs").join(format!("{}.png", s.name));
            write(
                &p,
                &encode_png(output.width(), output.height(), px.clone(), &p)?,
            )?;
            if let Some(f) = out_feats.as_mut() {
                f.push((output.width(), output.height(), px))?;
            }
        }
        results.push(SampleResult {
            name: s.name.clone(),
            policy: s.policy.clone(),
            severity: s.severity,
            coverage: s.coverage,
            error_types: s.error_types.clone(),
            input: in_scores,
            output: out_scores,
        });
    }
    progress("samples", samples.len(), samples.len());

    let distribution = match inception {
        None => None,
        Some(net) => {
            let refs = reference_images(&opts.data, &opts.split)?;
            let chosen = pick(refs.len(), samples.len(), opts.seed ^ 0x5EED);
            let mut rf = sink(net);
            for (k, i) in chosen.iter().enumerate() {
                progress("reference", k, chosen.len());
                rf.push(load_gray(&refs[*i])?)?;
            }
            progress("reference", chosen.len(), chosen.len());
            let ref_stats = FeatureStats::from_rows(&rf.finish()?)?;
            let in_stats = FeatureStats::from_rows(
                &in_feats
                    .take()
                    .map(FeatureSink::finish)
                    .transpose()?
                    .unwrap_or_default(),
            )?;
            let input = frechet_distance(&in_stats, &ref_stats)?;
            let output = match out_feats.take() {
                Some(f) => frechet_distance(&FeatureStats::from_rows(&f.finish()?)?, &ref_stats)?,
                None => input,
            };
            let metric = if net.source().starts_with("pytorch-fid") {
                "fid"
            } else {
                "fd_random_inception"
            };
            Some(Distribution {
                metric: metric.into(),
                inception: net.source().to_string(),
                reference: format!("{}B/", opts.split),
                n_reference: chosen.len(),
                input,
                output,
            })
        }
    };

    let overall =
        summarize(&results).ok_or_else(|| EvalError::Dataset("no samples were scored".into()))?;
    let by_error_type = group_by(&results, |r| {
        r.error_types.iter().map(|t| t.to_string()).collect()
    });
    let by_severity = group_by(&results, |r| {
        vec![r.severity.map_or("unknown".into(), |s| format!("{s:.2}"))]
    });
    let by_policy = group_by(&results, |r| {
        vec![r.policy.clone().unwrap_or_else(|| "unknown".into())]
    });

    // Grids: a seeded random choice, and the lowest output occupied IoU.
    let k = opts.grid_samples.min(results.len());
    let random = pick(results.len(), k, opts.seed ^ 0x6121D);
    let mut order: Vec<usize> = (0..results.len()).collect();
    order.sort_by(|&a, &b| {
        results[a]
            .output
            .occupied_iou
            .total_cmp(&results[b].output.occupied_iou)
            .then(a.cmp(&b))
    });
    order.truncate(k);
    let mut grids = BTreeMap::new();
    for (file, idx) in [("grid_random.png", random), ("grid_worst.png", order)] {
        if idx.is_empty() {
            continue;
        }
        let mut rows = Vec::new();
        for &i in &idx {
            let s = &samples[i];
            let input = load_grid(s, &s.input)?;
            let truth = load_grid(s, &s.truth)?;
            let time = load_time(s, &input, subject)?;
            let output = subject.apply(&input, time.as_ref());
            rows.push([input, output, truth]);
        }
        let (w, h, px) = grid_image(&rows, 160);
        let p = out.join(file);
        write(&p, &encode_png(w, h, px, &p)?)?;
        grids.insert(
            file.to_string(),
            idx.iter().map(|&i| samples[i].name.clone()).collect(),
        );
    }

    let report = EvalReport {
        model: subject.name(),
        baseline,
        data: opts.data.display().to_string(),
        split: opts.split.clone(),
        n_available: all.len(),
        n: results.len(),
        seed: opts.seed,
        boundary_tolerance_cells: tol,
        scored_cells: "cells known (free or occupied) in pairedB".into(),
        distribution,
        overall,
        by_error_type,
        by_severity,
        by_policy,
        grids,
        samples: results,
    };
    let json = serde_json::to_vec_pretty(&report)
        .map_err(|e| EvalError::Dataset(format!("serialising the report: {e}")))?;
    write(&out.join("report.json"), &json)?;
    write(&out.join("report.md"), markdown(&report).as_bytes())?;
    Ok(report)
}
