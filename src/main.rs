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
    #[command(about = "Rasterize HouseExpo plans (file, folder or json.tar.gz) into map_server maps")]
    Render(cmd::render::Args),
    #[command(about = "Describe a map_server map (YAML, or a bare image with --resolution): size, geometry, cell counts")]
    Info(cmd::info::Args),
    #[command(about = "Speed benchmarks: --what houseexpo")]
    Bench(cmd::bench::Args),
}

fn main() -> anyhow::Result<()> {
    let cli = Cli::parse();
    match cli.command {
        // One arm per subcommand: `Command::X(a) => cmd::x::run(a),`
        Command::Render(a) => cmd::render::run(a),
        Command::Info(a) => cmd::info::run(a),
        Command::Bench(a) => cmd::bench::run(a),
    }
}
