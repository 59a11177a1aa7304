//! One module per subcommand: each has `Args` (clap) and `run(args) -> anyhow::Result<()>`.
pub mod bench;
pub mod render;
pub mod info;
