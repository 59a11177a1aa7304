//! Exploration on real bundled plans.
mod common;

use agent::{AgentSpec, FrontierParams, run_episode};
use houseexpo::Plan;

fn episode(plan: &str, policy: &str, steps: usize, clean_world: bool, seed: u64) -> agent::Episode {
    let cfg = common::sim_config(clean_world);
    let plan = Plan::load(common::samples().join(format!("{plan}.json"))).unwrap();
    let world = sim::World::from_plan(&plan, &cfg, 1).unwrap();
    let spec = AgentSpec {
        policy: policy.into(),
        steps,
        severity: 1.0,
    };
    run_episode(&world, &cfg, &spec, &FrontierParams::default(), seed).unwrap()
}

#[test]
fn frontier_fully_explores_small_plans_within_budget() {
    // One room (3.8 × 2.8 m) and two rooms joined by a 1.2 m doorway (6.3 × 4.7 m).
    for (plan, budget) in [
        ("a24e5d6b82e244357f688ca1a57b5806", 150),
        ("1f99717550c31ae321ca2313edceedcc", 400),
    ] {
        for seed in [1, 2] {
            let ep = episode(plan, "frontier", budget, true, seed);
            assert!(
                ep.coverage >= 0.95,
                "{plan} seed {seed}: coverage {:.3} after {} steps",
                ep.coverage,
                ep.steps
            );
            // Error-free world: the observed map is the error-free map.
            assert_eq!(ep.observed, ep.error_free);
        }
    }
}

#[test]
fn frontier_far_exceeds_random_at_equal_budget() {
    // Seven rooms: random walks stay in the first few.
    let plan = "7e80c5f4c9905bc273560854d8abe916";
    let f = episode(plan, "frontier", 300, true, 3);
    let r = episode(plan, "random", 300, true, 3);
    assert!(
        f.coverage > r.coverage + 0.15,
        "frontier {:.3} vs random {:.3}",
        f.coverage,
        r.coverage
    );
}

#[test]
fn episodes_are_deterministic_and_record_errors() {
    let plan = "1f99717550c31ae321ca2313edceedcc";
    let a = episode(plan, "frontier", 60, false, 9);
    let b = episode(plan, "frontier", 60, false, 9);
    assert_eq!(a.observed, b.observed);
    assert_eq!(a.trajectory_estimated, b.trajectory_estimated);
    assert_eq!(a.errors, b.errors);
    // With errors on, the SLAM map and the estimated trajectory differ from the truth.
    assert!(a.errors.range_sigma_m > 0.0);
    assert_ne!(a.observed, a.error_free);
    assert_eq!(a.observed.meta(), a.clean.meta());
    let c = episode(plan, "frontier", 60, false, 10);
    assert_ne!(a.errors, c.errors);
}
