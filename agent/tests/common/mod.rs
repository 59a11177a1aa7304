#![allow(dead_code)]
use std::path::{Path, PathBuf};

pub fn repo() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("..")
}

pub fn samples() -> PathBuf {
    repo().join("houseexpo/samples")
}

/// The gan-slam simulator preset as JSON, optionally without furniture and errors.
pub fn sim_json(clean_world: bool) -> serde_json::Value {
    let text = std::fs::read_to_string(repo().join("configs/sim/gan-slam.json")).unwrap();
    let mut v: serde_json::Value = serde_json::from_str(&text).unwrap();
    if clean_world {
        v["furniture"]["count"] = 0.into();
        for m in ["sensor_noise", "odometry", "heading", "glass", "pseudoslam"] {
            v["errors"][m]["severity"] = 0.into();
        }
    }
    v
}

pub fn sim_config(clean_world: bool) -> sim::SimConfig {
    serde_json::from_value(sim_json(clean_world)).unwrap()
}
