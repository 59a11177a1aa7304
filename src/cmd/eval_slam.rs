//! `ganslam eval-slam --relations FILE --trajectory TRAJ [--reference TRAJ]`: Kümmerle et al.'s
//! relative error (Cartographer's table: mean ± std of |translation| and |rotation| errors) and,
//! with a reference, the absolute trajectory error after SE(2) alignment. Trajectories may be
//! TUM, CSV (`timestamp,x,y,yaw`) or a CARMEN log (its scan poses).
use std::path::PathBuf;

use slam::Trajectory;
use slam::metrics::{ate, read_relations, relations_error};

#[derive(clap::Args)]
pub struct Args {
    /// Relations file (`t1 t2 x y z roll pitch yaw`).
    #[arg(long)]
    relations: Option<PathBuf>,
    /// Estimated trajectory.
    #[arg(long)]
    trajectory: PathBuf,
    /// Reference trajectory for ATE.
    #[arg(long)]
    reference: Option<PathBuf>,
    /// Seconds added to trajectory stamps to reach the relations' clock
    /// (Intel gfs → relations: 976052857.337).
    #[arg(long, default_value_t = 0.0)]
    time_offset: f64,
    /// Timestamp matching tolerance (s).
    #[arg(long, default_value_t = 0.006)]
    tolerance: f64,
    /// Print JSON instead of a table.
    #[arg(long)]
    json: bool,
}

pub fn run(args: Args) -> anyhow::Result<()> {
    anyhow::ensure!(
        args.relations.is_some() || args.reference.is_some(),
        "give --relations FILE and/or --reference TRAJ"
    );
    let traj = Trajectory::read(&args.trajectory)?;
    anyhow::ensure!(
        !traj.is_empty(),
        "{}: no poses (expected TUM `t x y z qx qy qz qw` or CSV lines)",
        args.trajectory.display()
    );
    let mut out = serde_json::json!({ "trajectory": args.trajectory.display().to_string(), "poses": traj.len() });
    if let Some(rel) = &args.relations {
        let rels = read_relations(rel)?;
        let r = relations_error(&rels, &traj, args.time_offset, args.tolerance)?;
        if !args.json {
            println!("relations: {} of {} matched", r.matched, r.total);
            println!("  abs translational error   {:.4} m", r.abs_trans);
            println!("  sq  translational error   {:.4} m²", r.sq_trans);
            println!("  abs rotational error      {:.3} °", r.abs_rot_deg);
            println!("  sq  rotational error      {:.3} °²", r.sq_rot_deg);
        }
        out["relations"] = serde_json::json!({
            "matched": r.matched, "total": r.total,
            "abs_trans": [r.abs_trans.mean, r.abs_trans.std],
            "sq_trans": [r.sq_trans.mean, r.sq_trans.std],
            "abs_rot_deg": [r.abs_rot_deg.mean, r.abs_rot_deg.std],
            "sq_rot_deg": [r.sq_rot_deg.mean, r.sq_rot_deg.std],
        });
    }
    if let Some(reference) = &args.reference {
        let reference_path = reference;
        let reference = Trajectory::read(reference)?;
        anyhow::ensure!(
            !reference.is_empty(),
            "{}: no poses in the reference trajectory",
            reference_path.display()
        );
        let a = ate(&traj, &reference, args.tolerance)?;
        if !args.json {
            println!("ATE after SE(2) alignment over {} pairs:", a.pairs);
            println!(
                "  rmse {:.4} m  mean {:.4}  median {:.4}  std {:.4}  max {:.4}  heading rmse {:.3}°",
                a.rmse, a.mean, a.median, a.std, a.max, a.rot_rmse_deg
            );
        }
        out["ate"] = serde_json::json!({
            "pairs": a.pairs, "rmse": a.rmse, "mean": a.mean, "median": a.median,
            "std": a.std, "max": a.max, "rot_rmse_deg": a.rot_rmse_deg,
            "alignment": [a.alignment.x, a.alignment.y, a.alignment.yaw],
        });
    }
    if args.json {
        println!("{}", serde_json::to_string_pretty(&out)?);
    }
    Ok(())
}
