//! `ganslam simulate PLAN`: one simulated exploration episode on a HouseExpo plan, writing the
//! erroneous map, the error-free observed map, the clean map (PGM + YAML each), the true and
//! estimated trajectories (CSV), the drawn error parameters (errors.json) and a preview PNG.
use std::path::PathBuf;

use anyhow::{Context, bail};
use houseexpo::Plan;
use ogm::Pose2;
use sim::{Action, SimConfig, Simulator, World};

use crate::progress;

#[derive(clap::Args)]
pub struct Args {
    /// A HouseExpo plan (.json).
    plan: PathBuf,
    /// Simulator preset (configs/sim/gan-slam.json, pseudoslam-gym.json, pseudoslam-demo.json).
    #[arg(long, default_value = "configs/sim/gan-slam.json")]
    config: PathBuf,
    /// `random` (uniform forward/left/right), or a file: F/L/R letters (whitespace ignored), or
    /// one pose `x,y,yaw_rad` per line for a continuous trajectory.
    #[arg(long, default_value = "random")]
    actions: String,
    /// Number of actions (random), or the most to take from FILE.
    #[arg(long, default_value_t = 200)]
    steps: usize,
    /// Seed of everything random: furniture, start pose, error draws, noise, random actions.
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// Output folder (created if missing; an existing one must be a `simulate` output).
    #[arg(long)]
    out: PathBuf,
    /// Write into an existing --out that is not this command's own output (files already
    /// there are kept; never a file or a device).
    #[arg(long)]
    force: bool,
}

enum Script {
    Random,
    Actions(Vec<Action>),
    Poses(Vec<Pose2>),
}

fn read_script(spec: &str) -> anyhow::Result<Script> {
    if spec == "random" {
        return Ok(Script::Random);
    }
    let text =
        std::fs::read_to_string(spec).with_context(|| format!("reading --actions file {spec}"))?;
    if text.chars().any(|c| c.is_ascii_digit()) {
        let mut poses = Vec::new();
        for (n, line) in text.lines().enumerate() {
            let line = line.trim();
            if line.is_empty() || line.starts_with('#') || line.starts_with("x") {
                continue;
            }
            let v: Result<Vec<f64>, _> = line
                .split([',', ' ', '\t'])
                .filter(|s| !s.is_empty())
                .map(str::parse::<f64>)
                .collect();
            match v {
                Ok(v) if v.len() == 3 && v.iter().all(|x| x.is_finite()) => {
                    poses.push(Pose2::new(v[0], v[1], v[2]))
                }
                _ => bail!(
                    "{spec}: line {}: expected `x,y,yaw_rad` (three numbers), got {line:?}",
                    n + 1
                ),
            }
        }
        return Ok(Script::Poses(poses));
    }
    let mut actions = Vec::new();
    for (n, line) in text.lines().enumerate() {
        for c in line.chars().filter(|c| !c.is_whitespace() && *c != ',') {
            match Action::parse(&c.to_string()) {
                Some(a) => actions.push(a),
                None => bail!(
                    "{spec}: line {}: unknown action {c:?}; expected F, L or R",
                    n + 1
                ),
            }
        }
    }
    Ok(Script::Actions(actions))
}

pub fn run(args: Args) -> anyhow::Result<()> {
    let cfg = SimConfig::load(&args.config)?;
    let plan = Plan::load(&args.plan)?;
    let script = read_script(&args.actions)?;
    let world = World::from_plan(&plan, &cfg, args.seed)?;
    let mut sim = Simulator::new(world, &cfg, args.seed)?;
    let n = match &script {
        Script::Random => args.steps,
        Script::Actions(a) => a.len().min(args.steps),
        Script::Poses(p) => p.len().min(args.steps),
    };
    let pb = progress::bar(n as u64, "steps");
    let random = match &script {
        Script::Random => sim::random_actions(n, args.seed),
        _ => Vec::new(),
    };
    let mut blocked = 0;
    for i in 0..n {
        let r = match &script {
            Script::Random => sim.step(random[i]),
            Script::Actions(a) => sim.step(a[i]),
            Script::Poses(p) => sim.move_to(p[i]),
        };
        blocked += usize::from(r.blocked);
        pb.inc(1);
    }
    pb.finish_and_clear();
    let out = crate::cmd::claim_out(&args.out, "simulate", args.force)?;
    sim::output::write_episode(&sim, args.seed, out.path())?;
    let (t, e) = (sim.true_pose(), sim.estimated_pose());
    eprintln!(
        "{}: {} steps ({} blocked), coverage {:.1} %, final pose error {:.3} m / {:.2}°, {} error events → {}",
        plan.id,
        sim.steps(),
        blocked,
        100.0 * sim.coverage(),
        (t.x - e.x).hypot(t.y - e.y),
        ogm::wrap_angle(t.yaw - e.yaw).to_degrees(),
        sim.error_events().len(),
        args.out.display()
    );
    Ok(())
}
