//! Generator throughput (pairs/s) on a slice of a plan archive, release build:
//! `cargo run -p agent --release --example bench_generate -- CONFIG PLANS LIMIT WORKERS OUT`
//! Prints wall time, process CPU time and the extrapolation to the whole archive.
use std::path::{Path, PathBuf};
use std::time::Instant;

use agent::generate::{GenerateConfig, RunOptions, generate, select_plans};

fn cpu_seconds() -> f64 {
    // utime + stime of this process from /proc (Linux), in clock ticks of 100 Hz.
    let stat = std::fs::read_to_string("/proc/self/stat").unwrap_or_default();
    let after = stat.rsplit(')').next().unwrap_or("");
    let f: Vec<&str> = after.split_whitespace().collect();
    let t = |i: usize| f.get(i).and_then(|v| v.parse::<f64>().ok()).unwrap_or(0.0);
    (t(11) + t(12)) / 100.0
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let a: Vec<String> = std::env::args().collect();
    let cfg = GenerateConfig::load(Path::new(&a[1]))?;
    let limit: usize = a[3].parse()?;
    let workers: usize = a[4].parse()?;
    let out = PathBuf::from(&a[5]);
    let t0 = Instant::now();
    let (jobs, failures) = select_plans(
        Path::new(&a[2]),
        houseexpo::Split::All,
        Some(limit),
        cfg.config.test_fraction,
    )?;
    let load_s = t0.elapsed().as_secs_f64();
    let c0 = cpu_seconds();
    let t1 = Instant::now();
    let s = generate(
        &cfg,
        &jobs,
        failures,
        &RunOptions {
            out,
            workers: Some(workers),
        },
        &|_| {},
    )?;
    let wall = t1.elapsed().as_secs_f64();
    let cpu = cpu_seconds() - c0;
    let per_pair_cpu = cpu / s.made.max(1) as f64;
    println!(
        "plans {} agents {} pairs made {} failures {} | wall {:.1} s ({:.2} pairs/s on {} workers) | cpu {:.1} s ({:.3} core·s/pair) | plan loading {:.2} s",
        jobs.len(),
        cfg.config.agents.len(),
        s.made,
        s.failures.len(),
        wall,
        s.made as f64 / wall,
        workers,
        cpu,
        per_pair_cpu,
        load_s
    );
    for (p, st) in &s.per_policy {
        println!(
            "  {p}: mean coverage {:.3}, mean steps {:.0}",
            st.mean_coverage, st.mean_steps
        );
    }
    println!(
        "extrapolation: 33,697 pairs at {:.3} core·s/pair = {:.2} h on 2 cores (ideal scaling)",
        per_pair_cpu,
        33697.0 * per_pair_cpu / 2.0 / 3600.0
    );
    Ok(())
}
