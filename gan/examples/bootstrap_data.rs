//! Build the bootstrap dataset (clean HouseExpo renders vs synthetically damaged copies).
//!
//! `cargo run --release -p gan --example bootstrap_data -- PNG_DIR OUT_DIR [SIZE] [VARIANTS] [N_TEST] [SEED]`
use std::path::PathBuf;

use gan::bootstrap::{BootstrapOptions, build_dataset};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let a: Vec<String> = std::env::args().skip(1).collect();
    if a.len() < 2 {
        return Err(
            "usage: bootstrap_data PNG_DIR OUT_DIR [SIZE=128] [VARIANTS=8] [N_TEST=6] [SEED=0]"
                .into(),
        );
    }
    let num = |i: usize, d: u64| -> Result<u64, Box<dyn std::error::Error>> {
        Ok(match a.get(i) {
            Some(s) => s
                .parse()
                .map_err(|e| format!("argument {}: {s:?}: {e}", i + 1))?,
            None => d,
        })
    };
    let o = BootstrapOptions {
        size: num(2, 128)? as usize,
        variants: num(3, 8)? as usize,
        n_test: num(4, 6)? as usize,
        seed: num(5, 0)?,
    };
    let (tr, te) = build_dataset(&PathBuf::from(&a[0]), &PathBuf::from(&a[1]), &o)?;
    println!("{}: {tr} train pairs, {te} test pairs at {}²", a[1], o.size);
    Ok(())
}
