//! Parity with the original PseudoSLAM: replays the episodes recorded by the timing harness
//! (`../shared/data/pseudoslam_replay/`, see pseudoslam_bench.md §6) and compares worlds, end
//! poses, crash flags, map counts and the saved explored maps pixel by pixel. Skips with a
//! message when the data is missing.

mod common;

use std::path::{Path, PathBuf};

use common::*;
use ogm::Cell;
use sim::{Action, Simulator, World};

fn replay_dir() -> Option<PathBuf> {
    let d = PathBuf::from("/work/shared/data/pseudoslam_replay");
    let d = if d.exists() {
        d
    } else {
        repo().join("../shared/data/pseudoslam_replay")
    };
    d.join("episodes.json").exists().then_some(d)
}

fn plan_path(id: &str) -> Option<PathBuf> {
    [
        repo().join("houseexpo/samples").join(format!("{id}.json")),
        PathBuf::from("/work/shared/data/houseexpo/json").join(format!("{id}.json")),
    ]
    .into_iter()
    .find(|p| p.exists())
}

fn load_png(p: &Path) -> Option<image::GrayImage> {
    image::open(p).ok().map(|i| i.to_luma8())
}

struct Outcome {
    episodes: usize,
    pose_ok: usize,
    crash_ok: usize,
    counts_exact: usize,
    world_free_diff: usize,
    world_agree: Vec<f64>,
    map_agree: Vec<f64>,
}

fn replay(config: &str, preset_name: &str, dir: &Path, episodes: &serde_json::Value) -> Outcome {
    let cfg = preset(preset_name);
    let mut out = Outcome {
        episodes: 0,
        pose_ok: 0,
        crash_ok: 0,
        counts_exact: 0,
        world_free_diff: 0,
        world_agree: Vec::new(),
        map_agree: Vec::new(),
    };
    for ep in episodes.as_array().into_iter().flatten() {
        let id = ep["plan"].as_str().unwrap_or_default();
        let Some(path) = plan_path(id) else {
            eprintln!("skip {id}: plan not found");
            continue;
        };
        let plan = houseexpo::Plan::load(&path).unwrap();
        let world = World::from_plan(&plan, &cfg, 0).unwrap();
        let shape = [
            ep["world_shape"][0].as_u64().unwrap() as usize,
            ep["world_shape"][1].as_u64().unwrap() as usize,
        ];
        assert_eq!(
            [world.meta().height, world.meta().width],
            shape,
            "{config} {id}: world shape"
        );
        let world_free = ep["world_free"].as_u64().unwrap() as usize;
        let n_free = world.n_free();
        // The rasterizer reproduces OpenCV's fill up to a few pixels on slanted walls.
        assert!(
            n_free.abs_diff(world_free) * 1000 <= world_free,
            "{config} {id}: {n_free} free vs {world_free}"
        );
        out.world_free_diff += n_free.abs_diff(world_free);
        if let Some(png) = load_png(&dir.join(format!("{config}_{id}_world.png"))) {
            // PNG rows are the original's array rows = our row index (JSON y is not flipped).
            let mut agree = 0;
            for (x, y, p) in png.enumerate_pixels() {
                let ours = world.is_occupied_cell(x as i64, y as i64);
                agree += usize::from(ours == (p.0[0] < 128));
            }
            out.world_agree
                .push(agree as f64 / (png.width() * png.height()) as f64);
        }
        let mut sim = Simulator::new(world, &cfg, 0).unwrap();
        let sp = &ep["start_pose"];
        let start = sim.pixel_pose(
            sp[0].as_f64().unwrap(),
            sp[1].as_f64().unwrap(),
            sp[2].as_f64().unwrap(),
        );
        sim.reset_to(start).unwrap();
        for ch in ep["actions"].as_str().unwrap_or_default().chars() {
            // The original's "left" turns counter-clockwise in its y-down image: our Right.
            let a = match ch {
                'F' => Action::Forward,
                'L' => Action::Right,
                _ => Action::Left,
            };
            sim.step(a);
        }
        out.episodes += 1;
        let ep_end = &ep["end_pose"];
        let end = sim.pixel_pose(
            ep_end[0].as_f64().unwrap(),
            ep_end[1].as_f64().unwrap(),
            ep_end[2].as_f64().unwrap(),
        );
        let t = sim.true_pose();
        let res = sim.world().meta().resolution;
        if (t.x - end.x).abs() < 1e-6 * res
            && (t.y - end.y).abs() < 1e-6 * res
            && ogm::wrap_angle(t.yaw - end.yaw).abs() < 1e-6
        {
            out.pose_ok += 1;
        } else {
            eprintln!("{config} {id}: end pose {t:?} vs {end:?}");
        }
        out.crash_ok += usize::from(sim.crashed() == ep["crashed_flag"].as_bool().unwrap_or(false));
        let map = sim.observed_map();
        let (u, f, o) = map.counts();
        let want = (
            ep["n_unknown"].as_u64().unwrap() as usize,
            ep["n_free"].as_u64().unwrap() as usize,
            ep["n_obstacle"].as_u64().unwrap() as usize,
        );
        if (u, f, o) == want {
            out.counts_exact += 1;
        } else {
            eprintln!(
                "{config} {id}: unknown/free/occupied {:?} vs original {:?}",
                (u, f, o),
                want
            );
        }
        if let Some(png) = load_png(&dir.join(format!("{config}_{id}_explored.png"))) {
            let mut agree = 0;
            for (x, y, p) in png.enumerate_pixels() {
                let theirs = match p.0[0] {
                    0 => Cell::Occupied,
                    255 => Cell::Free,
                    _ => Cell::Unknown,
                };
                agree += usize::from(map.get(x as usize, y as usize) == Some(&theirs));
            }
            out.map_agree
                .push(agree as f64 / (png.width() * png.height()) as f64);
        }
    }
    out
}

#[test]
fn replayed_pseudoslam_episodes_match_the_original() {
    let Some(dir) = replay_dir() else {
        eprintln!("SKIP: ../shared/data/pseudoslam_replay not found");
        return;
    };
    let text = std::fs::read_to_string(dir.join("episodes.json")).unwrap();
    let v: serde_json::Value = serde_json::from_str(&text).unwrap();
    for (config, preset_name) in [
        ("gym_m2p16", "pseudoslam-gym"),
        ("demo_m2p25", "pseudoslam-demo"),
    ] {
        let o = replay(config, preset_name, &dir, &v["configs"][config]["episodes"]);
        let mean = |v: &[f64]| v.iter().sum::<f64>() / v.len().max(1) as f64;
        let min = |v: &[f64]| v.iter().cloned().fold(1.0, f64::min);
        println!(
            "{config}: {} episodes, end pose equal {}, crash flag equal {}, map counts exact {}, world free-cell count differences {}, world pixel agreement mean {:.6} min {:.6}, explored-map pixel agreement mean {:.6} min {:.6}",
            o.episodes,
            o.pose_ok,
            o.crash_ok,
            o.counts_exact,
            o.world_free_diff,
            mean(&o.world_agree),
            min(&o.world_agree),
            mean(&o.map_agree),
            min(&o.map_agree)
        );
        if o.episodes == 0 {
            continue;
        }
        assert!(
            min(&o.world_agree) > 0.9999,
            "{config}: world raster differs"
        );
        assert!(
            o.pose_ok * 10 >= o.episodes * 8,
            "{config}: only {} of {} end poses match",
            o.pose_ok,
            o.episodes
        );
        assert!(min(&o.map_agree) > 0.98, "{config}: explored maps differ");
    }
}
