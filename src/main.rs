//! The `ganslam` command line: one subcommand per job. Each lives in `src/cmd/<name>.rs` with an
//! `Args` struct and a `run` function; this file only registers them.
use clap::{Parser, Subcommand};

mod cmd;
mod progress;

#[derive(Parser)]
#[command(
    name = "ganslam",
    version,
    about = "Noisy SLAM occupancy grids to clean floor plans: data engine, GAN trainer, evaluator, mapper"
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    // Subcommands are registered here, one line each.
    #[command(about = "The whole pipeline at small scale on the bundled data → DIR/report.md")]
    Demo(cmd::demo::Args),
    #[command(
        about = "Generate the paired erroneous/clean map dataset (trainA/trainB/testA/testB/pairedB)"
    )]
    Generate(cmd::generate::Args),
    #[command(
        about = "Rasterize HouseExpo plans (file, folder or json.tar.gz) into map_server maps"
    )]
    Render(cmd::render::Args),
    #[command(
        about = "Describe a map_server map (YAML, or a bare image with --resolution): size, geometry, cell counts"
    )]
    Info(cmd::info::Args),
    /// Map a 2-D laser log (CARMEN): raw and cleaned map, trajectory.
    Map(cmd::map::Args),
    /// SLAM accuracy: Kümmerle relations error and ATE.
    EvalSlam(cmd::eval_slam::Args),
    #[command(
        about = "Simulate one exploration episode on a plan: erroneous, error-free and clean maps, trajectories, preview"
    )]
    Simulate(cmd::simulate::Args),
    #[command(
        name = "simulate-3d",
        about = "Simulate a VLP-16 survey of a plan: a cloud folder for `map`, true poses, the plan's clean map"
    )]
    Simulate3d(cmd::simulate_3d::Args),
    #[command(about = "Benchmarks: --what houseexpo | sim | cleaning")]
    Bench(cmd::bench::Args),
    #[command(about = "Train the CUT/QS-Attn GAN on a dataset folder (trainA/, trainB/)")]
    Train(cmd::train::Args),
    #[command(about = "Clean a map with a trained generator (the paper's pipeline, or --tiled)")]
    Clean(cmd::clean::Args),
    #[command(
        about = "Score a generator (or --baseline inputs): FID/fd_random_inception and IoUs vs pairedB"
    )]
    Eval(cmd::eval::Args),
    #[command(
        name = "eval-real",
        about = "Score a real map (and its cleaned version) against a registered plan of the same building"
    )]
    EvalReal(cmd::eval_real::Args),
    #[command(about = "Train the learned exploration agent with PPO (HouseExpo's gym task)")]
    TrainAgent(cmd::train_agent::Args),
    #[command(
        about = "Mean coverage ± std of exploration policies (random, frontier, learned:PATH)"
    )]
    EvalAgent(cmd::eval_agent::Args),
    #[command(
        about = "Vector floor plan of a map: plan.geojson, plan.svg, plan.dxf (walls, rooms, doors); --score against a true polygon"
    )]
    Vectorize(cmd::vectorize::Args),
}

fn main() -> anyhow::Result<()> {
    let cli = Cli::parse();
    match cli.command {
        // One arm per subcommand: `Command::X(a) => cmd::x::run(a),`
        Command::Demo(a) => cmd::demo::run(a),
        Command::Generate(a) => cmd::generate::run(a),
        Command::Render(a) => cmd::render::run(a),
        Command::Info(a) => cmd::info::run(a),
        Command::Map(a) => cmd::map::run(a),
        Command::EvalSlam(a) => cmd::eval_slam::run(a),
        Command::Simulate(a) => cmd::simulate::run(a),
        Command::Simulate3d(a) => cmd::simulate_3d::run(a),
        Command::Bench(a) => cmd::bench::run(a),
        Command::Train(a) => cmd::train::run(a),
        Command::Clean(a) => cmd::clean::run(a),
        Command::Eval(a) => cmd::eval::run(a),
        Command::EvalReal(a) => cmd::eval_real::run(a),
        Command::TrainAgent(a) => cmd::train_agent::run(a),
        Command::EvalAgent(a) => cmd::eval_agent::run(a),
        Command::Vectorize(a) => cmd::vectorize::run(a),
    }
}
