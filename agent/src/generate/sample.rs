//! One sample: its episode, its files, its manifest line.
use super::*;

/// The source map a sample was cut from.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct MapInfo {
    pub width: usize,
    pub height: usize,
    pub resolution_m: f64,
}

/// Paths of a sample's images, relative to the dataset folder.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct SampleFiles {
    pub a: String,
    pub b: String,
    pub paired_b: String,
    /// The time channel of `a` (`<split>A_time/<name>`, [`ogm::io::encode_time_png`]); absent
    /// in older manifests.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub time: Option<String>,
}

/// One line of `manifest.jsonl`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct SampleRecord {
    pub name: String,
    pub split: DataSplit,
    pub plan: String,
    pub agent: usize,
    pub seed: u64,
    pub policy: String,
    pub severity: f64,
    pub steps_budget: usize,
    pub steps: usize,
    /// The policy ran out of frontiers before the budget.
    pub finished: bool,
    pub crashed: bool,
    /// Observed fraction of the plan's free area at the end of the episode.
    pub coverage: f64,
    /// Every error parameter drawn for the episode.
    pub errors: ErrorParams,
    /// Furniture boxes placed in the plan's world (clutter); absent in older manifests.
    #[serde(default)]
    pub furniture: usize,
    /// Chairs, tables and shelves placed in the plan's world; absent when none.
    #[serde(default, skip_serializing_if = "sim::ClutterCounts::is_empty")]
    pub clutter: sim::ClutterCounts,
    /// Augmentation of the erroneous map (and of pairedB).
    pub augment_a: AugmentDraw,
    /// Independent augmentation of the unpaired clean map in `*B/`.
    pub augment_b: AugmentDraw,
    pub map: MapInfo,
    pub files: SampleFiles,
}

/// Name of a sample's images.
pub fn sample_name(plan: &str, agent: usize) -> String {
    format!("{plan}_a{agent:02}.png")
}

/// Encode a trinary grid as an 8-bit grey PNG in the map_saver palette, top row first.
pub fn encode_png(grid: &TrinaryGrid) -> Result<Vec<u8>, AgentError> {
    let px: Vec<u8> = grid
        .rows_top_down()
        .flat_map(|row| row.iter().map(|c| c.to_pgm()))
        .collect();
    let what = std::path::Path::new("<sample image>");
    ogm::io::encode_grey_png(what, grid.width(), grid.height(), &px).map_err(|e| {
        AgentError::Config {
            key: "augment.size".into(),
            msg: format!("PNG encoding failed: {e}"),
        }
    })
}

/// Where a sample's true free-space polygon goes: `pairedB_poly/<plan>_aNN.geojson`.
pub fn truth_path(name: &str) -> String {
    let stem = name.strip_suffix(".png").unwrap_or(name);
    format!("pairedB_poly/{stem}.geojson")
}

/// The plan's polygon in the frame of the sample's pairedB image (metres from its lower-left
/// corner at the image's own resolution), cut to the image: the truth for vector scores.
fn truth_geojson(plan: &Plan, paired: &TrinaryGrid) -> String {
    let m = paired.meta();
    let boxes: Vec<[f64; 4]> = plan.room_category.values().flatten().copied().collect();
    let truth = floorplan::truth::in_window(
        &plan.verts,
        &boxes,
        &m.origin,
        m.width as f64 * m.resolution,
        m.height as f64 * m.resolution,
    );
    floorplan::truth::to_geojson(&truth, &plan.id, m.resolution)
}

pub(super) fn write(dir: &Path, rel: &str, bytes: &[u8]) -> Result<(), AgentError> {
    let path = dir.join(rel);
    ogm::io::write_atomic(&path, bytes).map_err(|source| AgentError::Io { path, source })
}

/// Seed of a plan's world (furniture), shared by all its agents.
pub fn world_seed(config_seed: u64, plan_id: &str) -> u64 {
    mix64(mix64(config_seed ^ 0x0077_6f72_6c64) ^ hash_str(plan_id))
}

/// Build one sample: episode, augmentation, the three images (written), and its record.
pub fn make_sample(
    resolved: &Resolved,
    world: &World,
    job: &PlanJob,
    agent: usize,
    out: &Path,
) -> Result<SampleRecord, AgentError> {
    let c = &resolved.config;
    let spec = c.agents.get(agent).ok_or_else(|| AgentError::Config {
        key: "agents".into(),
        msg: format!("no agent {agent}"),
    })?;
    let id = &job.plan.id;
    let seed = sample_seed(c.seed, id, agent);
    let ep = run_episode(world, &resolved.sim, spec, &c.frontier, seed)?;
    let size = c.augment.size;
    let draw_a = AugmentDraw::sample(
        &c.augment,
        &mut ChaCha8Rng::seed_from_u64(sub_seed(seed, 2)),
    );
    let draw_b = AugmentDraw::sample(
        &c.augment,
        &mut ChaCha8Rng::seed_from_u64(sub_seed(seed, 3)),
    );
    let (a, paired) =
        augment::apply_pair(&ep.observed, &ep.clean, &draw_a, size, c.augment.native)?;
    let time = augment::apply_values(&ep.first_seen, &draw_a, size, c.augment.native);
    let b = augment::apply(&ep.clean, &draw_b, size, c.augment.native);
    let name = sample_name(id, agent);
    let s = job.split.as_str();
    let time_rel = format!("{s}A{}/{name}", ogm::io::TIME_DIR_SUFFIX);
    let files = SampleFiles {
        a: format!("{s}A/{name}"),
        b: format!("{s}B/{name}"),
        paired_b: format!("pairedB/{name}"),
        time: Some(time_rel.clone()),
    };
    let time_png =
        ogm::io::encode_time_png(&out.join(&time_rel), &time).map_err(|e| AgentError::Config {
            key: "augment.size".into(),
            msg: e.to_string(),
        })?;
    write(out, &time_rel, &time_png)?;
    write(out, &files.a, &encode_png(&a)?)?;
    write(out, &files.b, &encode_png(&b)?)?;
    write(out, &files.paired_b, &encode_png(&paired)?)?;
    write(
        out,
        &truth_path(&name),
        truth_geojson(&job.plan, &paired).as_bytes(),
    )?;
    Ok(SampleRecord {
        name,
        split: job.split,
        plan: id.clone(),
        agent,
        seed,
        policy: ep.policy,
        severity: spec.severity,
        steps_budget: spec.steps,
        steps: ep.steps,
        finished: ep.finished,
        crashed: ep.crashed,
        coverage: ep.coverage,
        errors: ep.errors,
        furniture: world.furniture().len(),
        clutter: world.clutter(),
        augment_a: draw_a,
        augment_b: draw_b,
        map: MapInfo {
            width: ep.observed.width(),
            height: ep.observed.height(),
            resolution_m: ep.observed.resolution(),
        },
        files,
    })
}

/// A manifest line: the record and its exact text (re-serialising parsed floats could change
/// their last digit, and a resumed manifest must keep its bytes).
#[derive(Clone, Debug, PartialEq)]
pub struct ManifestLine {
    pub record: SampleRecord,
    pub text: String,
}

/// Read the manifest, keeping the lines that parse and whose three files exist (a killed run
/// may leave a torn last line or a line whose files were removed).
pub fn read_manifest(out: &Path) -> Result<BTreeMap<String, ManifestLine>, AgentError> {
    let path = out.join("manifest.jsonl");
    let mut done = BTreeMap::new();
    let text = match std::fs::read_to_string(&path) {
        Ok(t) => t,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(done),
        Err(source) => return Err(AgentError::Io { path, source }),
    };
    for line in text.lines() {
        let Ok(r) = serde_json::from_str::<SampleRecord>(line) else {
            continue;
        };
        let f = &r.files;
        if [&f.a, &f.b, &f.paired_b]
            .iter()
            .all(|p| out.join(p).is_file())
        {
            done.insert(
                r.name.clone(),
                ManifestLine {
                    record: r,
                    text: line.to_string(),
                },
            );
        }
    }
    Ok(done)
}

pub(super) fn manifest_bytes(records: &BTreeMap<String, ManifestLine>) -> Vec<u8> {
    let mut out = Vec::new();
    for r in records.values() {
        out.extend_from_slice(r.text.as_bytes());
        out.push(b'\n');
    }
    out
}
