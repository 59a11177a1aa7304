//! The real-map look (`configs/sim/gan-slam-real-local.json`): clutter, open doors, people
//! and grey cells are seeded, placed where they belong, and show in the erroneous map only.
mod common;

use common::*;
use ogm::Cell;
use sim::{Param, Simulator, World};

fn walk(sim: &mut Simulator, steps: usize, seed: u64) {
    run_random(sim, steps, seed);
}

#[test]
fn clutter_is_seeded_on_free_floor_and_counted() {
    let plan = sample_plan("1f99717550c31ae321ca2313edceedcc");
    let cfg = preset("gan-slam-real-local");
    let a = World::from_plan(&plan, &cfg, 1).unwrap();
    let b = World::from_plan(&plan, &cfg, 1).unwrap();
    let c = World::from_plan(&plan, &cfg, 2).unwrap();
    assert_eq!(a.segments(), b.segments());
    assert_eq!(a.clutter(), b.clutter());
    assert_ne!(a.segments(), c.segments());
    let n = a.clutter();
    assert!(n.chairs >= 5 && n.tables >= 1 && n.shelves >= 2, "{n:?}");
    // Four legs of eight edges per chair and table, four edges per shelf, as non-walls.
    let mut plain = cfg.clone();
    plain.furniture.clutter = Default::default();
    let bare = World::from_plan(&plan, &plain, 1).unwrap();
    assert_eq!(
        a.segments().len() - bare.segments().len(),
        32 * (n.chairs + n.tables) + 4 * n.shelves
    );
    let extra = &a.segments()[bare.segments().len()..];
    assert!(
        extra
            .iter()
            .all(|s| !s.wall && a.in_plan(s.a) && a.in_plan(s.b))
    );
    // Clutter is not plan: the clean map is the same with and without it.
    assert_eq!(a.clean_map(), bare.clean_map());
}

#[test]
fn an_open_door_maps_the_outside_in_the_erroneous_map_only() {
    let mut cfg = exact_config(2.0, 1.5, 0.0);
    cfg.errors.glass.severity = 1.0;
    cfg.errors.glass.doors = Param::Fixed(2.0);
    let outside = |m: &ogm::TrinaryGrid, w: &World| {
        let plan = w.plan_free();
        m.data()
            .iter()
            .zip(plan)
            .filter(|(c, p)| **c == Cell::Free && !**p)
            .count()
    };
    let world = World::from_plan(&rect_plan(4.0, 3.0), &cfg, 0).unwrap();
    let mut sim = Simulator::new(world.clone(), &cfg, 7).unwrap();
    assert_eq!(sim.error_params().open_doors, 2);
    assert_eq!(sim.open_doors().len(), 2);
    walk(&mut sim, 30, 1);
    let leaked = outside(&sim.observed_map(), &world);
    assert!(leaked > 200, "{leaked} free cells outside the room");
    assert_eq!(outside(&sim.error_free_map(), &world), 0);
    // Seeded: the same doors again, and none without the model.
    let again = Simulator::new(world.clone(), &cfg, 7).unwrap();
    assert_eq!(again.open_doors(), sim.open_doors());
    cfg.errors.glass.doors = Param::Fixed(0.0);
    let mut shut = Simulator::new(world.clone(), &cfg, 7).unwrap();
    walk(&mut shut, 30, 1);
    assert_eq!(outside(&shut.observed_map(), &world), 0);
}

#[test]
fn walking_people_leave_trails_in_the_erroneous_map_only() {
    let mut cfg = exact_config(1.0, 2.0, 0.0);
    cfg.errors.people.severity = 1.0;
    cfg.errors.people.count = Param::Fixed(3.0);
    cfg.errors.people.speed_mps = Param::Fixed(1.0);
    let world = World::from_plan(&rect_plan(8.0, 4.0), &cfg, 0).unwrap();
    let mut sim = Simulator::new(world.clone(), &cfg, 3).unwrap();
    assert_eq!(sim.error_params().people, 3);
    let walkers = sim.walkers().to_vec();
    assert_eq!(walkers.len(), 3);
    assert!(
        walkers
            .iter()
            .all(|w| world.in_plan(w.a) && world.in_plan(w.b))
    );
    walk(&mut sim, 60, 2);
    // Occupied cells more than 0.3 m from every wall: only people put them there.
    let meta = *world.meta();
    let inner = |m: &ogm::TrinaryGrid| {
        (0..meta.height)
            .flat_map(|y| (0..meta.width).map(move |x| (x, y)))
            .filter(|&(x, y)| {
                let (wx, wy) = meta.cell_center(x, y);
                wx > 0.3 && wx < 7.7 && wy > 0.3 && wy < 3.7 && m.get(x, y) == Some(&Cell::Occupied)
            })
            .count()
    };
    let trail = inner(&sim.observed_map());
    assert!(trail >= 5, "{trail} trail cells");
    assert_eq!(inner(&sim.error_free_map()), 0);
    let again = Simulator::new(world.clone(), &cfg, 3).unwrap();
    assert_eq!(again.walkers(), &walkers[..]);
    // A huge severity is capped, never an allocation of its size.
    cfg.errors.people.severity = 1e30;
    let capped = Simulator::new(world, &cfg, 3).unwrap();
    assert_eq!(capped.error_params().people, 100);
}

#[test]
fn grey_cells_stay_unknown_where_hits_and_misses_mix() {
    // The preset's sensor model: one miss makes a cell free, one hit occupied, one of each grey.
    let m = preset("gan-slam-real-local").map;
    let l = |p: f64| (p / (1.0 - p)).ln();
    let (hit, miss) = (l(m.p_hit), l(m.p_miss));
    let (occ, free) = (l(m.occupied_threshold), l(m.free_threshold));
    assert!(miss < free && hit > occ);
    assert!(hit + miss < occ && hit + miss > free);
    assert!(2.0 * hit + miss > occ && hit + 3.0 * miss < free);
}
