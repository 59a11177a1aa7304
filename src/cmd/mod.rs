//! One module per subcommand: each has `Args` (clap) and `run(args) -> anyhow::Result<()>`.
pub mod bench;
pub mod bench_cleaning;
pub mod bench_realism;
pub mod bench_sim;
pub mod bench_slam;
pub mod clean;
pub mod demo;
pub mod eval;
pub mod eval_agent;
pub mod eval_real;
pub mod eval_slam;
pub mod generate;
pub mod info;
pub mod map;
pub mod render;
pub mod simulate;
pub mod simulate_3d;
pub mod train;
pub mod train_agent;
pub mod vectorize;

/// Claim a command's `--out` folder (`ogm::io::claim_out_dir`: created, ours, or refused unless
/// `--force`; locked while the command runs) and report what the claim did.
pub fn claim_out(
    path: &std::path::Path,
    kind: &str,
    force: bool,
) -> anyhow::Result<ogm::io::OutDir> {
    let out = ogm::io::claim_out_dir(path, kind, force)?;
    for note in &out.notes {
        eprintln!("{note}");
    }
    Ok(out)
}
