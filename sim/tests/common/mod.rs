#![allow(dead_code)]
use std::collections::BTreeMap;
use std::path::PathBuf;

use houseexpo::{BBox, Plan};
use sim::SimConfig;

/// An axis-aligned room [0, w] × [0, h] (clockwise, as HouseExpo plans).
pub fn rect_plan(w: f64, h: f64) -> Plan {
    Plan {
        verts: vec![[0.0, 0.0], [0.0, h], [w, h], [w, 0.0]],
        id: format!("rect_{w}x{h}"),
        room_category: BTreeMap::new(),
        room_num: 1,
        bbox: BBox {
            min: [0.0, 0.0],
            max: [w, h],
        },
    }
}

pub fn repo() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("..")
}

pub fn preset(name: &str) -> SimConfig {
    let p = repo().join("configs/sim").join(format!("{name}.json"));
    SimConfig::load(&p).unwrap_or_else(|e| panic!("{e}"))
}

pub fn sample_plan(id: &str) -> Plan {
    let p = repo().join("houseexpo/samples").join(format!("{id}.json"));
    let p = if p.exists() {
        p
    } else {
        PathBuf::from("/work/shared/data/houseexpo/json").join(format!("{id}.json"))
    };
    Plan::load(&p).unwrap_or_else(|e| panic!("{e}"))
}

/// An exact-engine config with every error model off, a 360° laser and a fixed start.
pub fn exact_config(x: f64, y: f64, yaw_deg: f64) -> SimConfig {
    let mut c = preset("gan-slam").without_errors();
    c.furniture.count = 0;
    c.margin_m = 1.0;
    c.laser.fov_deg = 360.0;
    c.laser.resolution_deg = 1.0;
    c.laser.range_m = 12.0;
    c.start.random = false;
    c.start.x_m = x;
    c.start.y_m = y;
    c.start.yaw_deg = yaw_deg;
    c
}

/// Take `steps` uniformly random actions (seeded).
pub fn run_random(sim: &mut sim::Simulator, steps: usize, seed: u64) -> Vec<sim::StepResult> {
    use rand::{Rng, SeedableRng};
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
    (0..steps)
        .map(|_| sim.step(sim::Action::ALL[rng.random_range(0..3)]))
        .collect()
}
