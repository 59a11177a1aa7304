//! The learned agent: environment semantics, PPO learning on a one-room plan, checkpoints.
mod common;

use agent::learned::policy::LearnedPolicy;
use agent::learned::{EnvConfig, ExploreEnv, ObsConfig, PpoConfig, PpoTrainer, train_device};
use agent::{AgentSpec, FrontierParams, Observation, Policy, run_episode};
use burn::module::Module;
use houseexpo::Plan;

/// Trainers seed Burn's device generator, which is global: tests that build one run one at a
/// time, or a concurrent seeding would change another test's initial weights.
fn lock() -> std::sync::MutexGuard<'static, ()> {
    static LOCK: std::sync::Mutex<()> = std::sync::Mutex::new(());
    LOCK.lock().unwrap_or_else(|e| e.into_inner())
}

/// An L-shaped room, arms 2 m wide and 14 m long: a robot must drive to see it all.
fn l_room() -> Plan {
    let json = r#"{"verts": [[0,0],[14,0],[14,2],[2,2],[2,14],[0,14]], "id": "00000000000000000000000000000001",
        "room_category": {"Hallway": [[0,0,14,14]]}, "room_num": 1, "bbox": {"min": [0,0], "max": [14,14]}}"#;
    Plan::from_json_slice(json.as_bytes(), "l_room.json").unwrap()
}

/// The gan-slam preset without errors or furniture and with a 3 m laser.
fn short_laser() -> sim::SimConfig {
    let mut v = common::sim_json(true);
    v["laser"]["range_m"] = 3.0.into();
    serde_json::from_value(v).unwrap()
}

fn ppo(total_steps: u64) -> PpoConfig {
    let text = std::fs::read_to_string(common::repo().join("configs/agent/ppo.json")).unwrap();
    let mut c: PpoConfig = serde_json::from_str(&text).unwrap();
    c.n_envs = 4;
    c.rollout = 40;
    c.minibatch = 80;
    c.total_steps = total_steps;
    c.checkpoint_every = 1000;
    c.env.max_steps = 40;
    c.env.severity = [0.0, 0.0];
    c.lr = 1e-3;
    c
}

#[test]
fn rewards_add_up_to_the_coverage_gained_minus_crash_penalties() {
    let cfg = EnvConfig {
        max_steps: 60,
        ..EnvConfig::default()
    };
    let mut env = ExploreEnv::new(short_laser(), cfg, ObsConfig::default(), 3);
    let plans = [l_room()];
    env.reset(&plans).unwrap();
    let start = env.coverage();
    let mut sum = 0.0f64;
    let mut end = None;
    for k in 0..60 {
        // Mostly forward, so walls are hit.
        let a = if k % 5 == 4 {
            agent::Action::Left
        } else {
            agent::Action::Forward
        };
        let t = env.step(a);
        sum += t.reward as f64;
        if t.done || t.truncated {
            end = Some((k, t));
            break;
        }
    }
    let (k, t) = end.expect("the episode ends at the step limit");
    assert_eq!(k, 59, "truncated exactly at max_steps");
    assert!(t.truncated && !t.done);
    // Penalties are multiples of 0.05; what is left is 10 × the coverage gained.
    let gained = 10.0 * (t.coverage - start);
    let pen = gained - sum;
    let blocked = (pen / 0.05).round();
    assert!(
        blocked >= 1.0,
        "driving straight into walls is penalised: {pen}"
    );
    assert!((pen - 0.05 * blocked).abs() < 1e-3, "{pen}");
    assert!((t.episode_return - sum).abs() < 1e-3);
    assert!(t.coverage > start);
}

#[test]
fn ppo_learns_to_explore_a_one_room_plan_better_than_random() {
    let _guard = lock();
    let plans = vec![l_room()];
    let mut t = PpoTrainer::new(
        ppo(4 * 40 * 40),
        short_laser(),
        plans.clone(),
        train_device(),
    )
    .unwrap();
    let mut first = None;
    let mut last = None;
    while !t.done() {
        let l = t.update().unwrap();
        first.get_or_insert(l.mean_coverage);
        last = Some(l);
    }
    let last = last.unwrap();
    let dir = tempfile::tempdir().unwrap();
    t.save_checkpoint(dir.path()).unwrap();
    let policy = format!("learned:{}", dir.path().display());
    let world = sim::World::from_plan(&plans[0], &short_laser(), 1).unwrap();
    let mean = |p: &str| {
        (0..12)
            .map(|s| {
                let spec = AgentSpec {
                    policy: p.into(),
                    steps: 40,
                    severity: 0.0,
                };
                run_episode(&world, &short_laser(), &spec, &FrontierParams::default(), s)
                    .unwrap()
                    .coverage
            })
            .sum::<f64>()
            / 12.0
    };
    let (learned, random) = (mean(&policy), mean("random"));
    eprintln!(
        "training coverage {:.3} → {:.3}; eval learned {learned:.3} vs random {random:.3}",
        first.unwrap(),
        last.mean_coverage
    );
    assert!(
        learned > random + 0.02,
        "learned {learned:.3} vs random {random:.3}"
    );
}

#[test]
fn checkpoints_round_trip_to_identical_actions_and_resume_exactly() {
    let _guard = lock();
    let plans = vec![l_room()];
    let dir = tempfile::tempdir().unwrap();
    let cfg = ppo(4 * 40 * 2);
    // Two updates straight through.
    let mut a = PpoTrainer::new(cfg.clone(), short_laser(), plans.clone(), train_device()).unwrap();
    a.update().unwrap();
    a.update().unwrap();
    a.save_checkpoint(&dir.path().join("a")).unwrap();
    // One update, checkpoint, resume, one more.
    let mut b = PpoTrainer::new(cfg, short_laser(), plans.clone(), train_device()).unwrap();
    b.update().unwrap();
    b.save_checkpoint(&dir.path().join("b")).unwrap();
    drop(b);
    let mut b =
        PpoTrainer::resume(&dir.path().join("b"), None, plans.clone(), train_device()).unwrap();
    assert_eq!((b.updates, b.steps), (1, 160));
    b.update().unwrap();
    b.save_checkpoint(&dir.path().join("b")).unwrap();
    // Outputs of both networks on the same observations must be bit-identical (the files
    // differ only in Burn's random parameter ids).
    let probe: Vec<f32> = (0..8 * a.cfg.obs.len())
        .map(|i| ((i * 7919) % 13) as f32 / 6.0 - 1.0)
        .collect();
    let inner = burn::tensor::Device::flex();
    let size = a.cfg.obs.size;
    let out_a = a.net.valid().infer(probe.clone(), 8, size, &inner);
    let out_b = b.net.valid().infer(probe.clone(), 8, size, &inner);
    assert_eq!(out_a, out_b, "resumed run continues exactly");
    // And training did move the weights.
    let fresh = PpoTrainer::new(ppo(160), short_laser(), plans.clone(), train_device()).unwrap();
    assert_ne!(fresh.net.valid().infer(probe, 8, size, &inner), out_a);

    // The saved policy acts as the trained network: same probabilities, same seeded actions.
    let world = sim::World::from_plan(&plans[0], &short_laser(), 1).unwrap();
    let sim = sim::Simulator::new(world, &short_laser(), 5).unwrap();
    let obs = Observation {
        map: sim.observed_grid(),
        pose: sim.estimated_pose(),
        last_ok: true,
    };
    let mut p1 = LearnedPolicy::load(&dir.path().join("a"), 9).unwrap();
    let mut p2 = LearnedPolicy::load(&dir.path().join("b/policy.bpk"), 9).unwrap();
    let (q1, q2) = (p1.probabilities(&obs), p2.probabilities(&obs));
    assert_eq!(q1, q2);
    assert!((q1.iter().sum::<f32>() - 1.0).abs() < 1e-5 && q1.len() == 3);
    let mut buf = vec![0.0; a.cfg.obs.len()];
    agent::learned::obs::observe(obs.map, &obs.pose, &a.cfg.obs, &mut buf);
    let (q, _) = a
        .net
        .valid()
        .infer(buf, 1, a.cfg.obs.size, &burn::tensor::Device::flex());
    for (x, y) in q.iter().zip(&q1) {
        assert!((x - y).abs() < 1e-6, "{q:?} vs {q1:?}");
    }
    let acts = |p: &mut LearnedPolicy| (0..20).map(|_| p.act(&obs)).collect::<Vec<_>>();
    let mut p3 = LearnedPolicy::load(&dir.path().join("a"), 9).unwrap();
    assert_eq!(acts(&mut p1), acts(&mut p3));
    // A missing file is a clear error naming it.
    let err = match LearnedPolicy::load(&dir.path().join("nope"), 1) {
        Err(e) => e.to_string(),
        Ok(_) => panic!("must fail"),
    };
    assert!(err.contains("nope") && err.contains("policy.json"), "{err}");
}
