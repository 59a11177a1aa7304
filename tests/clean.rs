//! End-to-end `ganslam clean`: metadata kept, only trinary values written, tiled mode, errors.
use std::path::Path;
use std::process::Command;

use gan::train::save_generator;
use gan::{Device, Generator, InitType, ModelConfig};
use ogm::io::{SaveOptions, load_map, save_map};
use ogm::{Cell, Grid, GridMeta, Pose2};

fn write_model(dir: &Path) -> std::path::PathBuf {
    let m = ModelConfig {
        ngf: 4,
        n_blocks: 1,
        ndf: 4,
        size: 32,
        ..ModelConfig::default()
    };
    let d = Device::flex();
    d.seed(1);
    let g = Generator::new(&m, InitType::Normal, 0.5, &d);
    let p = dir.join("generator.bpk");
    save_generator(&g, &m, &p).unwrap();
    p
}

fn write_map(dir: &Path) -> std::path::PathBuf {
    let meta = GridMeta::new(50, 37, 0.05, Pose2::new(-1.25, 3.5, 0.0));
    let mut g = Grid::new(meta, Cell::Unknown);
    for y in 3..34 {
        for x in 3..47 {
            let wall = x == 3 || y == 3 || x == 46 || y == 33 || (x == 20 && y > 10);
            g.set(x, y, if wall { Cell::Occupied } else { Cell::Free });
        }
    }
    let p = dir.join("in.yaml");
    save_map(&p, &g, &SaveOptions::default()).unwrap();
    p
}

fn ganslam(args: &[&str]) -> std::process::Output {
    Command::new(env!("CARGO_BIN_EXE_ganslam"))
        .args(args)
        .output()
        .unwrap()
}

#[test]
fn clean_keeps_metadata_and_writes_only_trinary_values() {
    let dir = tempfile::tempdir().unwrap();
    let model = write_model(dir.path());
    let input = write_map(dir.path());
    for (name, extra) in [("out.yaml", None), ("tiled.yaml", Some("--tiled"))] {
        let out = dir.path().join(name);
        let mut args = vec![
            "clean",
            input.to_str().unwrap(),
            "--model",
            model.to_str().unwrap(),
            "--out",
            out.to_str().unwrap(),
        ];
        args.extend(extra);
        let r = ganslam(&args);
        assert!(r.status.success(), "{}", String::from_utf8_lossy(&r.stderr));
        let a = load_map(&input).unwrap();
        let b = load_map(&out).unwrap();
        assert_eq!(
            a.meta, b.meta,
            "{name}: resolution/origin/size must be kept"
        );
        // The image holds only the map_saver palette (occ = 1 − grey/255 of 254, 205 or 0).
        let palette = [1.0 / 255.0, 50.0 / 255.0, 1.0];
        assert!(
            b.image_occ
                .data()
                .iter()
                .all(|&o| palette.iter().any(|p| (o - p).abs() < 1e-4)),
            "{name}: non-trinary pixel"
        );
        assert_eq!((b.meta.width, b.meta.height), (50, 37));
    }
}

#[test]
fn clean_names_a_missing_model() {
    let dir = tempfile::tempdir().unwrap();
    let input = write_map(dir.path());
    let out = dir.path().join("o.yaml");
    let r = ganslam(&[
        "clean",
        input.to_str().unwrap(),
        "--model",
        dir.path().join("absent.bpk").to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(!r.status.success());
    let err = String::from_utf8_lossy(&r.stderr);
    assert!(err.contains("absent"), "{err}");
    assert!(!out.exists(), "no output on failure");
}

#[test]
fn shipped_cpu_small_model_cleans_a_map() {
    let model = Path::new(env!("CARGO_MANIFEST_DIR")).join("models/cpu-small/generator.bpk");
    if !model.is_file() {
        eprintln!("skipping: {} not present", model.display());
        return;
    }
    let dir = tempfile::tempdir().unwrap();
    let input = write_map(dir.path());
    let out = dir.path().join("o.yaml");
    let r = ganslam(&[
        "clean",
        input.to_str().unwrap(),
        "--model",
        model.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(r.status.success(), "{}", String::from_utf8_lossy(&r.stderr));
    let b = load_map(&out).unwrap();
    let (_, free, _) = b.counts();
    assert!(
        free > 0,
        "the shipped model should keep free space in a simple room"
    );
}
