//! `ganslam simulate-3d PLAN --out CLOUDS_DIR`: a synthetic VLP-16 survey of a HouseExpo plan
//! (`agent::survey3d`), written as a cloud folder that `ganslam map` reads, with the true poses
//! and the plan's clean map to score the result against.
use std::path::PathBuf;

use agent::survey3d::{Survey3dConfig, run_survey, write_survey};
use houseexpo::Plan;

use crate::progress;

#[derive(clap::Args)]
pub struct Args {
    /// A HouseExpo plan (.json).
    plan: PathBuf,
    /// Survey config (drive, extrusion, boxes, sensor).
    #[arg(long, default_value = "configs/sim3d/vlp16-survey.json")]
    config: PathBuf,
    /// Seed of the start pose, the drive, the boxes, the wobble and the range noise.
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// Actions of the drive (overrides the config's `steps`).
    #[arg(long)]
    steps: Option<usize>,
    /// Output folder: NNNNNN.bin (KITTI), times.txt, poses_true.tum, truth.pgm/.yaml, survey.json.
    #[arg(long)]
    out: PathBuf,
    /// Write into an existing --out that is not this command's own output (files already
    /// there are kept; never a file or a device).
    #[arg(long)]
    force: bool,
}

pub fn run(args: Args) -> anyhow::Result<()> {
    let mut cfg = Survey3dConfig::load(&args.config)?;
    if let Some(n) = args.steps {
        cfg.config.steps = n;
        cfg.validate()?;
    }
    let plan = Plan::load(&args.plan)?;
    let out = crate::cmd::claim_out(&args.out, "simulate-3d", args.force)?;
    let pb = progress::bar(0, "sweeps");
    let survey = run_survey(&plan, &cfg, args.seed, &|i, n| {
        pb.set_length(n as u64);
        pb.set_position(i as u64);
    })?;
    pb.finish_and_clear();
    let kept = write_survey(&survey, &cfg, args.seed, &out)?;
    if kept > 0 {
        eprintln!(
            "warning: {}: {kept} cloud file(s) numbered beyond this survey were already there and kept (--force)",
            args.out.display()
        );
    }
    let points: usize = survey.clouds.iter().map(Vec::len).sum();
    eprintln!(
        "{}: {} sweeps along a {}-step {} drive ({:.0} points each on average, {} boxes), 2-D coverage {:.1} % → {}",
        plan.id,
        survey.clouds.len(),
        survey.steps,
        cfg.config.policy,
        points as f64 / survey.clouds.len().max(1) as f64,
        survey.boxes.len(),
        100.0 * survey.coverage,
        args.out.display()
    );
    Ok(())
}
