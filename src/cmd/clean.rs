//! `ganslam clean`: the paper's map-cleaning pipeline around a trained generator.
use std::path::{Path, PathBuf};

use anyhow::Context;
use gan::clean::{CleanOptions, Mode};
use ogm::io::{MapFile, MapMode, MapParams, SaveOptions, load_image_as_map, load_map, save_map};

#[derive(clap::Args)]
pub struct Args {
    /// Input map: a map_server YAML, or a bare PNG/PGM (then --resolution applies).
    map: PathBuf,
    /// Generator weights (burnpack) with its `<stem>.json` beside it.
    #[arg(long, default_value = "models/cpu-small/generator.bpk")]
    model: PathBuf,
    /// Output map_server YAML (the image is written beside it as `<stem>.pgm`).
    #[arg(long)]
    out: PathBuf,
    #[command(flatten)]
    clean: CleanFlags,
    /// The map's time channel (when each cell was first observed, as `ganslam map` writes
    /// it). Default: `<map stem>.time.png` beside the map, if it exists. Only a model trained
    /// with `time_channel` reads it; it cleans maps without one too.
    #[arg(long)]
    time: Option<PathBuf>,
    /// Metres per pixel of a bare image input.
    #[arg(long, default_value_t = 0.05)]
    resolution: f64,
    /// Also write the cleaned map's vector plan (plan.geojson, plan.svg, plan.dxf) into
    /// `<out stem>_vector/` beside the output.
    #[arg(long)]
    vector: bool,
}

/// How a generator meets a map: the options `clean` and `eval` share.
#[derive(clap::Args)]
pub struct CleanFlags {
    /// Run the generator over overlapping model-size tiles at native resolution instead of
    /// squeezing the whole map to the model size.
    #[arg(long, conflicts_with = "resize")]
    tiled: bool,
    /// Squeeze the whole map to the model size and back (the paper's pipeline). Without
    /// --tiled or --resize the generator's own mode is used (tiled for a model trained on
    /// native tiles).
    #[arg(long)]
    resize: bool,
    /// Tile overlap as a fraction of the tile side (with --tiled), 0 to 0.9.
    #[arg(long, default_value_t = 0.5, value_parser = overlap_fraction)]
    overlap: f64,
    /// Floating-cell removal before the generator: known cells with at most this many equal
    /// 4-neighbours become unknown (the paper: 2). Off by default: on 5 cm maps it erases
    /// 1-cell walls, and with 1 still every diagonal one.
    #[arg(long)]
    floating_max_equal: Option<usize>,
    /// Keep the generator's output only within N cells of a cell known in the input (farther
    /// cells stay unknown).
    #[arg(long, default_value_t = 3)]
    reach: usize,
    /// Keep the generator's output everywhere, also far from anything observed (the paper).
    #[arg(long)]
    no_reach: bool,
    /// After the generator, unknown pockets inside known space up to this many m² with a
    /// partly free rim become floor (furniture shadows); 0 turns it off.
    #[arg(long, default_value_t = gan::clean::DEFAULT_FILL_HOLES_M2, value_parser = fill_area)]
    fill_holes: f64,
    /// After the generator, free regions cut off by walls whose rim is walls for less than this
    /// share (the rest unknown) become unknown: rays through glass and open doors, outside
    /// the building. 0 turns it off.
    #[arg(long, default_value_t = gan::clean::DEFAULT_LEAK_CUT.min_wall_share, value_parser = wall_share)]
    cut_leaks: f64,
}

impl CleanFlags {
    /// The cleaning options for `cleaner` (its own mode unless --tiled or --resize).
    pub fn options(&self, cleaner: &gan::Cleaner) -> CleanOptions {
        let mode = if self.tiled {
            Mode::Tiled
        } else if self.resize {
            Mode::Resize
        } else {
            cleaner.default_mode()
        };
        CleanOptions {
            mode,
            floating_max_equal: self.floating_max_equal,
            reach: (!self.no_reach).then_some(self.reach),
            overlap: self.overlap,
            fill_holes_m2: (self.fill_holes > 0.0).then_some(self.fill_holes),
            cut_leaks: (self.cut_leaks > 0.0).then_some(gan::clean::LeakCut {
                min_wall_share: self.cut_leaks,
                ..gan::clean::DEFAULT_LEAK_CUT
            }),
            ..CleanOptions::default()
        }
    }
}

/// `--fill-holes`: an area in m², 0 to 10,000.
fn fill_area(s: &str) -> Result<f64, String> {
    number_within(s, 0.0..=10_000.0, " m²", "0 (off) to 10000")
}

/// `--cut-leaks`: a share from 0 (off) to 1.
fn wall_share(s: &str) -> Result<f64, String> {
    number_within(s, 0.0..=1.0, "", "a share of the rim from 0 (off) to 1")
}

/// `--overlap`: a fraction of the tile side in [0, 0.9] (1 would never advance a tile).
fn overlap_fraction(s: &str) -> Result<f64, String> {
    number_within(
        s,
        0.0..=0.9,
        "",
        "a fraction of the tile side from 0 to 0.9",
    )
}

/// A number in `range`, else "`v``unit`: expected `expected`" (NaN is outside every range).
fn number_within(
    s: &str,
    range: std::ops::RangeInclusive<f64>,
    unit: &str,
    expected: &str,
) -> Result<f64, String> {
    let v: f64 = s.parse().map_err(|e| format!("{s:?}: {e}"))?;
    if range.contains(&v) {
        Ok(v)
    } else {
        Err(format!("{v}{unit}: expected {expected}"))
    }
}

/// A map_server YAML, or a bare image read with `params` (by the file's extension).
pub fn load_any_map(path: &Path, params: &MapParams) -> anyhow::Result<MapFile> {
    let is_yaml = path
        .extension()
        .and_then(|e| e.to_str())
        .is_some_and(|e| matches!(e.to_ascii_lowercase().as_str(), "yaml" | "yml"));
    Ok(if is_yaml {
        load_map(path)?
    } else {
        load_image_as_map(path, params)?
    })
}

/// The time channel for `map_path`'s grid: `explicit`, else `<stem>.time.png` beside the map
/// if it exists. Read only for a model with `time_channel`; an explicit file of the wrong size
/// is an error naming it.
pub fn load_time_channel(
    explicit: Option<&Path>,
    map_path: &Path,
    grid: &ogm::TrinaryGrid,
    cleaner: &gan::Cleaner,
) -> anyhow::Result<Option<ogm::ProbGrid>> {
    if !cleaner.model().time_channel {
        return Ok(None);
    }
    let sibling = ogm::io::time_path_for(map_path);
    let path = match explicit {
        Some(p) => p.to_path_buf(),
        None if sibling.is_file() => sibling,
        None => return Ok(None),
    };
    let t = ogm::io::load_time_png(&path, grid.meta())?;
    eprintln!("time channel: {}", path.display());
    Ok(Some(t))
}

/// A generator from its weights (with its `<stem>.json` beside them), naming the file on error.
pub fn load_cleaner(path: &Path, dev: &gan::Device) -> anyhow::Result<gan::Cleaner> {
    gan::Cleaner::load(path, dev).with_context(|| format!("loading generator {}", path.display()))
}

pub fn run(args: Args) -> anyhow::Result<()> {
    let map = load_any_map(&args.map, &MapParams::new(args.resolution))?;
    let dev = gan::default_device();
    let cleaner = load_cleaner(&args.model, &dev)?;
    let opts = CleanOptions {
        thresholds: map.thresholds,
        ..args.clean.options(&cleaner)
    };
    let mode = opts.mode;
    // The confidence filter: probabilities (scale maps) against the thresholds; trinary maps
    // are already classified by map_server's rule on load.
    let grid = if map.mode == MapMode::Scale {
        map.image_occ.to_trinary(&opts.thresholds)
    } else {
        map.to_trinary()
    };
    let time = load_time_channel(args.time.as_deref(), &args.map, &grid, &cleaner)?;
    let t0 = std::time::Instant::now();
    let cleaned = cleaner.clean_with_time(&grid, time.as_ref(), &opts);
    let img = save_map(&args.out, &cleaned, &SaveOptions::default())?;
    let (u, f, o) = cleaned.counts();
    eprintln!(
        "{} ({}×{} at {} m, {} mode) cleaned in {:.2} s → {} + {} (free {f}, occupied {o}, unknown {u})",
        args.map.display(),
        cleaned.width(),
        cleaned.height(),
        cleaned.resolution(),
        if mode == Mode::Tiled {
            "tiled"
        } else {
            "resize"
        },
        t0.elapsed().as_secs_f64(),
        args.out.display(),
        img.display()
    );
    if args.vector {
        let stem = args.out.file_stem().unwrap_or_default().to_string_lossy();
        let dir = args.out.with_file_name(format!("{stem}_vector"));
        super::vectorize::vectorize_cleaned(&args.out, cleaned.resolution(), &dir)?;
    }
    Ok(())
}
