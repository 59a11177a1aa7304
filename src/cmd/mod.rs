//! One module per subcommand: each has `Args` (clap) and `run(args) -> anyhow::Result<()>`.
pub mod bench;
pub mod demo;
pub mod clean;
pub mod eval;
pub mod train;
pub mod render;
pub mod generate;
pub mod map;
pub mod eval_slam;
pub mod simulate;
pub mod info;
pub mod bench_sim;
