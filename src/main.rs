//! The `ganslam` command line: one subcommand per job.
use clap::{Parser, Subcommand};

#[derive(Parser)]
#[command(name = "ganslam", version, about = "Noisy SLAM occupancy grids to clean floor plans")]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {}

fn main() -> anyhow::Result<()> {
    let cli = Cli::parse();
    match cli.command {}
}
