//! Speed benchmark (not a test): CUT training iterations/s for presets and generator inference.
//!
//! `cargo run --release -p gan --example bench -- [--iters N] [--warmup W] [--train-only | --infer-only] CONFIG.json...`
//! Inference is timed twice in one run, alternating: with the inference fast paths (Winograd
//! and direct convs, one-pass upsampling and norms) and with Burn's ops alone
//! (`gan::kernels::set_inference_fast_paths`); the largest output difference is printed.
//! Inputs are uniform random maps in [-1, 1], as `scripts/torch_cut_bench.py` and
//! torch_cpu_bench.md use, so no data loading is timed. Prints one JSON line per measurement.
use std::path::PathBuf;
use std::time::Instant;

use burn::module::Module;
use burn::tensor::{Device, Distribution, Tensor};
use gan::data::{Dataset, MapImage};
use gan::{GanConfig, Generator, InitType, Trainer};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
mod common;
use common::process_cpu_s;

/// Wall and CPU seconds of `f`.
fn timed(f: impl FnOnce()) -> (f64, f64) {
    let (c0, t0) = (process_cpu_s(), Instant::now());
    f();
    (t0.elapsed().as_secs_f64(), process_cpu_s() - c0)
}

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

fn random_data(size: usize, n: usize, seed: u64) -> Dataset {
    let mut r = ChaCha8Rng::seed_from_u64(seed);
    let mut img = |i: usize| MapImage {
        name: format!("{i}.png"),
        size,
        data: (0..size * size)
            .map(|_| r.random_range(-1.0..1.0))
            .collect(),
        time: None,
    };
    Dataset {
        root: PathBuf::new(),
        train_a: (0..n).map(&mut img).collect(),
        train_b: (0..n).map(&mut img).collect(),
        test_a: Vec::new(),
        test_pairs: Vec::new(),
        train_pairs: vec![None; n],
        size,
    }
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let mut iters = 10usize;
    let mut warmup = 3usize;
    let mut train_only = false;
    let mut infer_only = false;
    let mut configs = Vec::new();
    let mut args = std::env::args().skip(1);
    while let Some(a) = args.next() {
        match a.as_str() {
            "--iters" => iters = args.next().ok_or("--iters N")?.parse()?,
            "--warmup" => warmup = args.next().ok_or("--warmup N")?.parse()?,
            // For profiles of the iteration alone.
            "--train-only" => train_only = true,
            "--infer-only" => infer_only = true,
            _ => configs.push(PathBuf::from(a)),
        }
    }
    let threads = rayon::current_num_threads();
    for path in &configs {
        let mut cfg = GanConfig::load(path)?;
        // Times CUT's iteration, as the PyTorch script does: the paired term (one weighted L1
        // on the output) needs true maps the random data has not, and is not in CUT; so is
        // the supervised warm-up, which runs no CUT loss.
        cfg.lambda_paired = 0.0;
        cfg.supervised_iters = 0;
        cfg.min_known = 0.0;
        let s = cfg.model.size;
        if !infer_only {
            let dev = Device::flex().autodiff();
            let mut t = Trainer::new(cfg.clone(), random_data(s, 8, 1), dev)?;
            for _ in 0..warmup {
                t.step();
            }
            let (times, cpus): (Vec<f64>, Vec<f64>) = (0..iters)
                .map(|_| {
                    timed(|| {
                        t.step();
                    })
                })
                .unzip();
            let m = median(times.clone());
            println!(
                "{{\"bench\":\"train_iter\",\"config\":\"{}\",\"size\":{s},\"ngf\":{},\"n_blocks\":{},\"ndf\":{},\"threads\":{threads},\"median_s\":{m:.4},\"min_s\":{:.4},\"max_s\":{:.4},\"cpu_median_s\":{:.4},\"it_per_s\":{:.3},\"g_params\":{},\"d_params\":{}}}",
                path.display(),
                cfg.model.ngf,
                cfg.model.n_blocks,
                cfg.model.ndf,
                times.iter().cloned().fold(f64::INFINITY, f64::min),
                times.iter().cloned().fold(0.0, f64::max),
                median(cpus),
                1.0 / m,
                t.g.num_params(),
                t.d.num_params()
            );
        }
        if train_only {
            continue;
        }
        // Generator inference at 256² (the target) and at the model size.
        let d = Device::flex();
        let g = Generator::new(&cfg.model, InitType::Xavier, 0.02, &d);
        for side in [256usize, s] {
            let x = Tensor::<4>::random(
                [1, cfg.model.input_nc, side, side],
                Distribution::Uniform(-1.0, 1.0),
                &d,
            );
            let run = |fast: bool| {
                gan::kernels::set_inference_fast_paths(fast);
                let mut out = Vec::new();
                let t = timed(|| {
                    out = g
                        .forward(x.clone())
                        .into_data()
                        .try_to_vec::<f32>()
                        .expect("f32 output")
                });
                (t, out)
            };
            // Warm-up, and the largest output difference between the two paths.
            let (_, fast) = run(true);
            let (_, plain) = run(false);
            let diff = fast
                .iter()
                .zip(&plain)
                .fold(0f32, |m, (a, b)| m.max((a - b).abs()));
            // Alternating rounds, so load changes hit both paths alike.
            let mut t = [(Vec::new(), Vec::new()), (Vec::new(), Vec::new())];
            for _ in 0..5 {
                for (i, on) in [true, false].into_iter().enumerate() {
                    let ((wall, cpu), _) = run(on);
                    t[i].0.push(wall);
                    t[i].1.push(cpu);
                }
            }
            gan::kernels::set_inference_fast_paths(true);
            let [(w_on, c_on), (w_off, c_off)] = t;
            let (w_on, c_on, w_off, c_off) =
                (median(w_on), median(c_on), median(w_off), median(c_off));
            println!(
                "{{\"bench\":\"g_inference\",\"config\":\"{}\",\"side\":{side},\"threads\":{threads},\"median_s\":{w_on:.4},\"cpu_median_s\":{c_on:.4},\"burn_ops_median_s\":{w_off:.4},\"burn_ops_cpu_median_s\":{c_off:.4},\"cpu_ratio\":{:.3},\"max_abs_diff\":{diff:.2e}}}",
                path.display(),
                c_off / c_on
            );
            if side == s {
                break;
            }
        }
    }
    Ok(())
}
