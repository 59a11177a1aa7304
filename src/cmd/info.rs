//! `ganslam info MAP.yaml`: what a map_server map holds (geometry, interpretation, cell counts).
use std::path::PathBuf;

use anyhow::{Context, bail};
use ogm::io::{MapFile, MapMode, MapParams, load_image_as_map, load_map};
use ogm::{Pose2, Thresholds};

#[derive(clap::Args)]
pub struct Args {
    /// A map_server YAML, or a bare PGM/PNG image together with --resolution.
    pub map: PathBuf,
    /// Metres per pixel, for an image without a YAML (e.g. willow-full.pgm: 0.1).
    #[arg(long)]
    pub resolution: Option<f64>,
    /// Origin "x,y,yaw" of a bare image (metres, radians). Default 0,0,0.
    #[arg(
        long,
        value_name = "X,Y,YAW",
        value_delimiter = ',',
        allow_hyphen_values = true
    )]
    pub origin: Option<Vec<f64>>,
    /// occupied_thresh of a bare image (default 0.65).
    #[arg(long)]
    pub occupied_thresh: Option<f64>,
    /// free_thresh of a bare image (default 0.196).
    #[arg(long)]
    pub free_thresh: Option<f64>,
    /// Read a bare image with negate 1.
    #[arg(long)]
    pub negate: bool,
    /// Mode of a bare image: trinary (default), scale or raw.
    #[arg(long)]
    pub mode: Option<String>,
    /// Print one JSON object instead of text.
    #[arg(long)]
    pub json: bool,
}

fn is_yaml(p: &std::path::Path) -> bool {
    matches!(
        p.extension()
            .and_then(|e| e.to_str())
            .map(str::to_ascii_lowercase)
            .as_deref(),
        Some("yaml" | "yml")
    )
}

fn load(args: &Args) -> anyhow::Result<MapFile> {
    let bare = args.resolution.is_some()
        || args.origin.is_some()
        || args.occupied_thresh.is_some()
        || args.free_thresh.is_some()
        || args.negate
        || args.mode.is_some();
    if is_yaml(&args.map) {
        if bare {
            bail!(
                "{}: --resolution/--origin/--*-thresh/--negate/--mode describe a bare image; a YAML carries its own",
                args.map.display()
            );
        }
        return Ok(load_map(&args.map)?);
    }
    let Some(resolution) = args.resolution else {
        bail!(
            "{}: not a .yaml file; to read a bare image give --resolution (metres per pixel), e.g. --resolution 0.1",
            args.map.display()
        );
    };
    let defaults = Thresholds::default();
    let origin = match args.origin.as_deref() {
        None => Pose2::default(),
        Some([x, y, yaw]) => Pose2::new(*x, *y, *yaw),
        Some(o) => bail!("--origin: expected 3 numbers x,y,yaw, got {}", o.len()),
    };
    let mode = match &args.mode {
        None => MapMode::Trinary,
        Some(m) => m
            .parse::<MapMode>()
            .map_err(anyhow::Error::msg)
            .context("--mode")?,
    };
    let params = MapParams {
        resolution,
        origin,
        negate: args.negate,
        thresholds: Thresholds {
            occupied: args.occupied_thresh.unwrap_or(defaults.occupied),
            free: args.free_thresh.unwrap_or(defaults.free),
        },
        mode,
    };
    Ok(load_image_as_map(&args.map, &params)?)
}

fn pct(n: usize, total: usize) -> f64 {
    if total == 0 {
        0.0
    } else {
        100.0 * n as f64 / total as f64
    }
}

pub fn run(args: Args) -> anyhow::Result<()> {
    let map = load(&args)?;
    let m = map.meta;
    let (unknown, free, occupied) = map.counts();
    let total = m.len();
    let (ex, ey) = (
        m.width as f64 * m.resolution,
        m.height as f64 * m.resolution,
    );
    // World bounding box of the raster (corners through the origin pose, which may be rotated).
    let corners =
        [(0.0, 0.0), (ex, 0.0), (0.0, ey), (ex, ey)].map(|(x, y)| m.origin.transform(x, y));
    let (mut x0, mut x1, mut y0, mut y1) = (f64::MAX, f64::MIN, f64::MAX, f64::MIN);
    for (x, y) in corners {
        (x0, x1, y0, y1) = (x0.min(x), x1.max(x), y0.min(y), y1.max(y));
    }
    if args.json {
        let v = serde_json::json!({
            "yaml": map.yaml_path,
            "image": map.image_path,
            "width": m.width,
            "height": m.height,
            "resolution": m.resolution,
            "origin": [m.origin.x, m.origin.y, m.origin.yaw],
            "extent_m": [ex, ey],
            "bounds_m": {"x": [x0, x1], "y": [y0, y1]},
            "mode": map.mode.to_string(),
            "negate": map.negate,
            "occupied_thresh": map.thresholds.occupied,
            "free_thresh": map.thresholds.free,
            "cells": {"total": total, "unknown": unknown, "free": free, "occupied": occupied},
        });
        println!("{}", serde_json::to_string_pretty(&v)?);
        return Ok(());
    }
    if let Some(y) = &map.yaml_path {
        println!("map         {}", y.display());
    }
    println!("image       {}", map.image_path.display());
    println!("size        {} × {} cells", m.width, m.height);
    println!("resolution  {} m/cell", m.resolution);
    println!(
        "origin      x {} m, y {} m, yaw {} rad",
        m.origin.x, m.origin.y, m.origin.yaw
    );
    println!("extent      {ex:.3} m × {ey:.3} m (x {x0:.3} … {x1:.3}, y {y0:.3} … {y1:.3})");
    println!(
        "mode        {} (negate {})",
        map.mode,
        i32::from(map.negate)
    );
    println!(
        "thresholds  occupied > {}, free < {}",
        map.thresholds.occupied, map.thresholds.free
    );
    println!("cells       {total}");
    for (name, n) in [("unknown", unknown), ("free", free), ("occupied", occupied)] {
        println!("  {name:<9} {n:>10}  {:6.2} %", pct(n, total));
    }
    if map.mode != MapMode::Trinary {
        let between = map
            .occupancy
            .data()
            .iter()
            .filter(|&&v| v > 0 && v < 100)
            .count();
        println!(
            "  ({between} cells hold values strictly between 0 and 100; counted as unknown above)"
        );
    }
    Ok(())
}
