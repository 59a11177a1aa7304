//! The paired-dataset generator behind `ganslam generate`.
//!
//! Per plan, every agent of the config runs one episode; its erroneous map and the plan's clean
//! map are augmented identically and written in CUT's folder layout:
//!
//! ```text
//! DATASET/trainA/<plan>_aNN.png   erroneous map (domain X)
//! DATASET/trainB/<plan>_aNN.png   clean map of the same plan, independently augmented (domain Y)
//! DATASET/testA/, testB/          the same for test plans
//! DATASET/trainA_time/, testA_time/  time channel of each erroneous map (when each cell
//!                                 was first observed, `ogm::io::encode_time_png`)
//! DATASET/pairedB/<plan>_aNN.png  clean map in the frame of the erroneous sample (pixel metrics)
//! DATASET/pairedB_poly/<plan>_aNN.geojson  the plan's true polygon in that frame (vector scores)
//! DATASET/manifest.jsonl          one line per sample, sorted by name at the end of a run
//! DATASET/dataset.json            the resolved config (a resumed run must use the same one)
//! DATASET/summary.json            pairs, mean coverage per policy, failures
//! ```
//!
//! Every sample's bytes depend only on its seed, derived from (config seed, plan id, agent
//! index), so the dataset is the same for any worker count. Files are written atomically and a
//! sample's manifest line only after its files, so a killed run re-run with the same arguments
//! skips what is complete and redoes the rest, giving exactly the dataset of an uninterrupted run.
use std::collections::{BTreeMap, HashSet};
use std::fs::OpenOptions;
use std::io::Write;
use std::path::{Path, PathBuf};
use std::sync::Mutex;

use houseexpo::{Plan, PlanSource, Split, SplitLists};
use ogm::TrinaryGrid;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};
use sim::{ErrorParams, SimConfig, World};

use crate::augment::{self, AugmentDraw, AugmentParams};
use crate::episode::{AgentSpec, run_episode};
use crate::seed::{hash_str, mix64, sample_seed, sub_seed};
use crate::{AgentError, FrontierParams, PolicyKind};

mod config;
mod sample;
pub(crate) use config::read_text;
pub use config::{GenerateConfig, Resolved, SimRef};
pub use sample::{
    ManifestLine, MapInfo, SampleFiles, SampleRecord, encode_png, make_sample, read_manifest,
    sample_name, truth_path, world_seed,
};
use sample::{manifest_bytes, write};

/// Train or test.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord, Hash, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum DataSplit {
    Train,
    Test,
}

impl DataSplit {
    pub fn as_str(self) -> &'static str {
        match self {
            DataSplit::Train => "train",
            DataSplit::Test => "test",
        }
    }
}

/// A plan and the split it goes to.
#[derive(Clone, Debug)]
pub struct PlanJob {
    pub plan: Plan,
    pub split: DataSplit,
}

/// A plan or sample that could not be made, and why.
#[derive(Clone, Debug, PartialEq, Eq, PartialOrd, Ord, Serialize, Deserialize)]
pub struct Failure {
    pub plan: String,
    pub agent: Option<usize>,
    pub error: String,
}

/// Split of a plan without official lists: a stable hash of its id.
pub fn hash_split(id: &str, test_fraction: f64) -> DataSplit {
    let u = (hash_str(id) >> 11) as f64 / (1u64 << 53) as f64;
    if u < test_fraction {
        DataSplit::Test
    } else {
        DataSplit::Train
    }
}

/// Read the plans of `split` from a file, folder or `json.tar.gz`, assigning train/test by the
/// official split lists found next to the source (see [`SplitLists::find`]) or, without them,
/// by a hash of the id. Unreadable plans become failures; `limit` keeps the first K plans.
pub fn select_plans(
    path: &Path,
    split: Split,
    limit: Option<usize>,
    test_fraction: f64,
) -> Result<(Vec<PlanJob>, Vec<Failure>), AgentError> {
    let plan_err = |e: houseexpo::PlanError| AgentError::File {
        path: path.to_path_buf(),
        msg: e.to_string(),
    };
    let mut source = PlanSource::open(path).map_err(plan_err)?;
    let lists = SplitLists::find(path).ok();
    let (train, test): (HashSet<String>, HashSet<String>) = match &lists {
        Some(l) => (
            l.train.iter().cloned().collect(),
            l.test.iter().cloned().collect(),
        ),
        None => (HashSet::new(), HashSet::new()),
    };
    if let Some(l) = &lists
        && split != Split::All
    {
        source = source.with_ids(l.ids(split).into_iter().collect());
    }
    let assign = |id: &str| {
        if test.contains(id) {
            DataSplit::Test
        } else if train.contains(id) {
            DataSplit::Train
        } else {
            hash_split(id, test_fraction)
        }
    };
    let wanted = |s: DataSplit| match split {
        Split::All => true,
        Split::Train => s == DataSplit::Train,
        Split::Test => s == DataSplit::Test,
    };
    let mut jobs = Vec::new();
    let mut failures = Vec::new();
    for item in source.iter() {
        if limit.is_some_and(|k| jobs.len() >= k) {
            break;
        }
        match item {
            Ok((name, plan)) => {
                let s = assign(&name);
                if wanted(s) {
                    jobs.push(PlanJob { plan, split: s });
                }
            }
            Err(e) => failures.push(Failure {
                plan: String::new(),
                agent: None,
                error: e.to_string(),
            }),
        }
    }
    Ok((jobs, failures))
}

/// Per-policy statistics of a dataset.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct PolicyStats {
    pub pairs: usize,
    pub mean_coverage: f64,
    pub mean_steps: f64,
}

/// What a run did and what the dataset holds.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Summary {
    /// Samples in the dataset (manifest lines).
    pub pairs: usize,
    pub train_pairs: usize,
    pub test_pairs: usize,
    /// Made by this run / found complete from an earlier run.
    pub made: usize,
    pub skipped: usize,
    pub per_policy: BTreeMap<String, PolicyStats>,
    pub failures: Vec<Failure>,
}

/// Load every learned policy once before any sample: a damaged or missing policy file fails
/// the run (naming the file and the agent) instead of failing every one of its samples.
fn check_learned_policies(resolved: &Resolved) -> Result<(), AgentError> {
    for (i, a) in resolved.config.agents.iter().enumerate() {
        if let crate::policy::PolicyKind::Learned(path) =
            crate::policy::PolicyKind::parse(&a.policy)?
        {
            crate::learned::LearnedPolicy::load(Path::new(&path), 0).map_err(|e| {
                AgentError::Config {
                    key: format!("agents[{i}].policy"),
                    msg: format!("{}: {e}", a.policy),
                }
            })?;
        }
    }
    Ok(())
}

/// Options of one generator run.
#[derive(Clone, Debug)]
pub struct RunOptions {
    pub out: PathBuf,
    /// Worker threads (a local pool); `None` = rayon's default.
    pub workers: Option<usize>,
}

/// Generate (or resume) a dataset. `progress(n)` is called after each finished or skipped
/// sample with the number of samples just accounted for.
pub fn generate(
    resolved: &Resolved,
    jobs: &[PlanJob],
    mut failures: Vec<Failure>,
    opts: &RunOptions,
    progress: &(dyn Fn(u64) + Sync),
) -> Result<Summary, AgentError> {
    resolved.validate()?;
    check_learned_policies(resolved)?;
    let out = &opts.out;
    std::fs::create_dir_all(out).map_err(|source| AgentError::Io {
        path: out.clone(),
        source,
    })?;
    // The dataset's identity: a resumed run must use the same config.
    let ident = serde_json::to_string_pretty(resolved).map_err(|e| AgentError::Config {
        key: "config".into(),
        msg: e.to_string(),
    })?;
    let ident_path = out.join("dataset.json");
    match std::fs::read_to_string(&ident_path) {
        Ok(old) if old != ident => {
            return Err(AgentError::File {
                path: ident_path,
                msg: "this dataset was generated with a different config (or seed); resume it with the same config or choose a new --out".into(),
            });
        }
        Ok(_) => {}
        Err(_) => write(out, "dataset.json", ident.as_bytes())?,
    }
    let mut done = read_manifest(out)?;
    // Drop torn or stale lines now so appends start on a clean line.
    write(out, "manifest.jsonl", &manifest_bytes(&done))?;
    let manifest_path = out.join("manifest.jsonl");
    let file = OpenOptions::new()
        .append(true)
        .open(&manifest_path)
        .map_err(|source| AgentError::Io {
            path: manifest_path.clone(),
            source,
        })?;
    let appender = Mutex::new(file);
    let n_agents = resolved.config.agents.len();
    let skipped = jobs
        .iter()
        .flat_map(|j| (0..n_agents).map(move |a| sample_name(&j.plan.id, a)))
        .filter(|n| done.contains_key(n))
        .count();
    let new_records: Mutex<Vec<ManifestLine>> = Mutex::new(Vec::new());
    let new_failures: Mutex<Vec<Failure>> = Mutex::new(Vec::new());
    let fail = |plan: &str, agent: Option<usize>, e: AgentError| {
        if let Ok(mut f) = new_failures.lock() {
            f.push(Failure {
                plan: plan.to_string(),
                agent,
                error: e.to_string(),
            });
        }
    };
    let run = || {
        jobs.par_iter().for_each(|job| {
            let id = &job.plan.id;
            let todo: Vec<usize> = (0..n_agents)
                .filter(|&a| !done.contains_key(&sample_name(id, a)))
                .collect();
            progress((n_agents - todo.len()) as u64);
            if todo.is_empty() {
                return;
            }
            let world = match World::from_plan(
                &job.plan,
                &resolved.sim,
                world_seed(resolved.config.seed, id),
            ) {
                Ok(w) => w,
                Err(e) => {
                    fail(
                        id,
                        None,
                        AgentError::Sim {
                            plan: id.clone(),
                            msg: e.to_string(),
                        },
                    );
                    progress(todo.len() as u64);
                    return;
                }
            };
            todo.par_iter().for_each(|&agent| {
                match make_sample(resolved, &world, job, agent, out) {
                    Ok(rec) => {
                        let line = match serde_json::to_string(&rec) {
                            Ok(l) => l,
                            Err(e) => {
                                fail(
                                    id,
                                    Some(agent),
                                    AgentError::Config {
                                        key: "manifest".into(),
                                        msg: e.to_string(),
                                    },
                                );
                                progress(1);
                                return;
                            }
                        };
                        let appended = appender
                            .lock()
                            .map_err(|_| std::io::Error::other("manifest lock poisoned"))
                            .and_then(|mut f| {
                                f.write_all(line.as_bytes())?;
                                f.write_all(b"\n")?;
                                f.flush()
                            });
                        match appended {
                            Ok(()) => {
                                if let Ok(mut v) = new_records.lock() {
                                    v.push(ManifestLine {
                                        record: rec,
                                        text: line,
                                    });
                                }
                            }
                            Err(source) => fail(
                                id,
                                Some(agent),
                                AgentError::Io {
                                    path: manifest_path.clone(),
                                    source,
                                },
                            ),
                        }
                    }
                    Err(e) => fail(id, Some(agent), e),
                }
                progress(1);
            });
        });
    };
    match opts.workers {
        Some(n) => rayon::ThreadPoolBuilder::new()
            .num_threads(n.max(1))
            .build()
            .map_err(|e| AgentError::Config {
                key: "--workers".into(),
                msg: e.to_string(),
            })?
            .install(run),
        None => run(),
    }
    let new_records = new_records.into_inner().unwrap_or_default();
    let made = new_records.len();
    for r in new_records {
        done.insert(r.record.name.clone(), r);
    }
    write(out, "manifest.jsonl", &manifest_bytes(&done))?;
    failures.extend(new_failures.into_inner().unwrap_or_default());
    failures.sort();
    let summary = summarize(&done, made, skipped, failures);
    let text = serde_json::to_string_pretty(&summary).unwrap_or_default();
    write(out, "summary.json", text.as_bytes())?;
    Ok(summary)
}

fn summarize(
    done: &BTreeMap<String, ManifestLine>,
    made: usize,
    skipped: usize,
    failures: Vec<Failure>,
) -> Summary {
    let mut per_policy: BTreeMap<String, PolicyStats> = BTreeMap::new();
    for r in done.values().map(|l| &l.record) {
        let s = per_policy.entry(r.policy.clone()).or_default();
        s.pairs += 1;
        s.mean_coverage += r.coverage;
        s.mean_steps += r.steps as f64;
    }
    for s in per_policy.values_mut() {
        s.mean_coverage /= s.pairs.max(1) as f64;
        s.mean_steps /= s.pairs.max(1) as f64;
    }
    Summary {
        pairs: done.len(),
        train_pairs: done
            .values()
            .filter(|r| r.record.split == DataSplit::Train)
            .count(),
        test_pairs: done
            .values()
            .filter(|r| r.record.split == DataSplit::Test)
            .count(),
        made,
        skipped,
        per_policy,
        failures,
    }
}

/// A picture of sample pairs for documentation: rows of (erroneous | paired clean) images,
/// grey map_saver palette.
pub fn pairs_sheet(
    out: &Path,
    records: &[&SampleRecord],
    size: usize,
) -> Result<Vec<u8>, AgentError> {
    let gap = 4usize;
    let w = 2 * size + 3 * gap;
    let h = records.len() * (size + gap) + gap;
    let mut px = vec![255u8; w * h];
    for (row, r) in records.iter().enumerate() {
        for (col, rel) in [&r.files.a, &r.files.paired_b].iter().enumerate() {
            let path = out.join(rel);
            let img = image::open(&path)
                .map_err(|e| AgentError::File {
                    path: path.clone(),
                    msg: format!("cannot read sample image: {e}"),
                })?
                .to_luma8();
            let (x0, y0) = (gap + col * (size + gap), gap + row * (size + gap));
            for (x, y, p) in img.enumerate_pixels() {
                let (x, y) = (x as usize, y as usize);
                if x < size && y < size {
                    px[(y0 + y) * w + x0 + x] = p.0[0];
                }
            }
        }
    }
    let meta = ogm::GridMeta::new(w, h, 1.0, ogm::Pose2::default());
    // Encode via a grey buffer (the palette is already applied).
    use image::ImageEncoder;
    let mut bytes = Vec::new();
    image::codecs::png::PngEncoder::new(&mut bytes)
        .write_image(
            &px,
            meta.width as u32,
            meta.height as u32,
            image::ExtendedColorType::L8,
        )
        .map_err(|e| AgentError::Config {
            key: "sheet".into(),
            msg: e.to_string(),
        })?;
    Ok(bytes)
}
