//! One module per subcommand: each has `Args` (clap) and `run(args) -> anyhow::Result<()>`.
pub mod bench;
pub mod bench_sim;
pub mod bench_slam;
pub mod clean;
pub mod demo;
pub mod eval;
pub mod eval_agent;
pub mod eval_slam;
pub mod generate;
pub mod info;
pub mod map;
pub mod render;
pub mod simulate;
pub mod simulate_3d;
pub mod train;
pub mod train_agent;
