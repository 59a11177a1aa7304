//! Output digest of the simulator, to check that a speed change left every result bit for bit
//! unchanged: `cargo run --release -p sim --example digest_sim [PLAN_DIR] [N_PLANS]`.
//! For each preset and plan: two episodes of 200 random actions (step results, both trajectories,
//! the erroneous and error-free maps, the log-odds probabilities), laser scans and `scan_from`
//! maps at random poses. Prints one FNV-1a hash per preset and plan, then one per preset; run it
//! on the old and the new build and diff the output.
use houseexpo::{Plan, PlanSource};
use sim::{SimConfig, Simulator, World};

struct Fnv(u64);

impl Fnv {
    fn bytes(&mut self, b: &[u8]) {
        for &x in b {
            self.0 ^= x as u64;
            self.0 = self.0.wrapping_mul(0x100_0000_01b3);
        }
    }
    fn f64(&mut self, x: f64) {
        self.bytes(&x.to_bits().to_le_bytes());
    }
    fn usize(&mut self, x: usize) {
        self.bytes(&(x as u64).to_le_bytes());
    }
    fn grid(&mut self, g: &ogm::TrinaryGrid) {
        let b: Vec<u8> = g.data().iter().map(|c| *c as u8).collect();
        self.bytes(&b);
    }
}

fn digest_plan(plan: &Plan, cfg: &SimConfig, seed: u64) -> Result<u64, Box<dyn std::error::Error>> {
    let mut h = Fnv(0xcbf2_9ce4_8422_2325);
    let world = World::from_plan(plan, cfg, seed)?;
    let mut sim = Simulator::new(world, cfg, seed)?;
    for episode in 0..2 {
        if episode > 0 {
            sim.reset()?;
        }
        for a in sim::random_actions(200, 1000 + seed + episode) {
            let r = sim.step(a);
            h.bytes(&[r.moved as u8, r.blocked as u8]);
            h.usize(r.scans);
            h.usize(r.newly_observed_cells);
            h.usize(r.newly_observed_plan_cells);
            h.f64(r.coverage);
            // The view policies read every step must be current.
            if r.scans > 0 && sim.steps() % 50 == 0 {
                h.grid(sim.observed_grid());
            }
        }
        for p in sim
            .trajectory_true()
            .iter()
            .chain(sim.trajectory_estimated())
        {
            h.usize(p.step);
            h.f64(p.x);
            h.f64(p.y);
            h.f64(p.yaw);
        }
        h.grid(&sim.observed_map());
        h.grid(&sim.error_free_map());
        h.grid(sim.observed_grid());
        for p in sim.observed_builder().probabilities().data() {
            h.bytes(&p.to_bits().to_le_bytes());
        }
        h.usize(sim.error_free_builder().n_observed());
        h.usize(sim.error_free_builder().n_observed_plan());
        h.usize(sim.error_events().len());
        h.bytes(&[sim.crashed() as u8]);
    }
    let poses = sim
        .world()
        .sample_free_poses(30, cfg.robot.radius_m, 7 + seed)?;
    for p in &poses {
        let s = sim.laser_scan(p);
        for k in 0..s.ranges.len() {
            h.f64(s.angles[k]);
            h.f64(s.ranges[k]);
            h.bytes(&[s.hits[k] as u8]);
        }
        sim.scan_from(*p);
    }
    h.grid(&sim.observed_map());
    h.grid(&sim.error_free_map());
    // A pose outside the grid: scans must be safe and equal there too.
    let m = *sim.world().meta();
    let far = ogm::Pose2::new(m.origin.x - 3.0, m.origin.y - 1.0, 0.7);
    let s = sim.laser_scan(&far);
    for k in 0..s.ranges.len() {
        h.f64(s.ranges[k]);
        h.bytes(&[s.hits[k] as u8]);
    }
    sim.scan_from(far);
    h.grid(&sim.observed_map());
    Ok(h.0)
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let dir = std::env::args()
        .nth(1)
        .unwrap_or_else(|| "../shared/data/houseexpo/json".into());
    let n: usize = std::env::args()
        .nth(2)
        .map(|s| s.parse())
        .transpose()?
        .unwrap_or(45);
    let plans: Vec<Plan> = PlanSource::open(&dir)?
        .iter()
        .map(|r| r.map(|p| p.1))
        .take(n)
        .collect::<Result<_, _>>()?;
    let presets = ["pseudoslam-gym", "pseudoslam-demo", "gan-slam"];
    for preset in presets {
        let mut cfg = SimConfig::load(std::path::Path::new(&format!("configs/sim/{preset}.json")))?;
        let mut variants = vec![(preset.to_string(), cfg.clone())];
        if preset == "pseudoslam-demo" {
            // The erroneous-map path of the pixel engine: per-scan registration error and a
            // per-beam offset that fires, plus log-odds fusion.
            cfg.errors.pseudoslam.registration_linear_px = sim::Param::Fixed(2.0);
            cfg.errors.pseudoslam.registration_angular_deg = sim::Param::Fixed(3.0);
            cfg.errors.pseudoslam.noise_sigma_px = sim::Param::Fixed(0.6);
            variants.push(("demo+errors".into(), cfg.clone()));
            cfg.map.update = sim::MapUpdate::LogOdds;
            cfg.map.p_hit = 0.7;
            cfg.map.p_miss = 0.4;
            variants.push(("demo+errors+logodds".into(), cfg.clone()));
        }
        for (name, cfg) in variants {
            let mut all = Fnv(0xcbf2_9ce4_8422_2325);
            for (i, p) in plans.iter().enumerate() {
                let d = digest_plan(p, &cfg, i as u64)?;
                println!("{name} {} {d:016x}", p.id);
                all.bytes(&d.to_le_bytes());
            }
            println!("{name} ALL {:016x}", all.0);
        }
    }
    Ok(())
}
