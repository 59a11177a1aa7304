//! A simulated map of a drawn plan lands on the real map's grid where the plan does.
use agent::realism::RegisteredPlan;
use agent::{AgentSpec, FrontierParams};
use ogm::align::Similarity;
use ogm::{Cell, GridMeta, Pose2, TrinaryGrid};
use std::path::Path;

/// An L-shaped floor (asymmetric, so a flip or turn shows) with 1-cell walls.
fn l_plan(res: f64) -> TrinaryGrid {
    let (w, h) = (120usize, 90usize);
    let meta = GridMeta::new(w, h, res, Pose2::default());
    let inside = |x: usize, y: usize| {
        (5..115).contains(&x) && (5..30).contains(&y)
            || (5..40).contains(&x) && (5..85).contains(&y)
    };
    let data = (0..w * h)
        .map(|i| {
            let (x, y) = (i % w, i / w);
            if inside(x, y) {
                Cell::Free
            } else if (x.saturating_sub(1)..=x + 1)
                .any(|a| (y.saturating_sub(1)..=y + 1).any(|b| inside(a, b)))
            {
                Cell::Occupied
            } else {
                Cell::Unknown
            }
        })
        .collect();
    TrinaryGrid::from_vec(meta, data).unwrap()
}

#[test]
fn error_free_surveys_land_on_the_map_for_both_engines() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("..");
    let plan = l_plan(0.05);
    // The "real map" is the plan itself turned a quarter and mirrored, drawn at the same scale.
    let t = Similarity {
        scale: 1.0,
        rotation: std::f64::consts::FRAC_PI_2,
        mirror: true,
        tx: 89.0,
        ty: 119.0,
    };
    let map = ogm::align::warp_plan(&plan, &GridMeta::new(90, 120, 0.05, Pose2::default()), &t);
    let reg = RegisteredPlan {
        id: "L",
        plan: &plan,
        map: &map,
        map_from_plan: &t,
    };
    for preset in ["gan-slam", "pseudoslam-demo"] {
        let cfg = sim::SimConfig::load(&root.join(format!("configs/sim/{preset}.json")))
            .unwrap()
            .without_errors();
        let spec = AgentSpec {
            policy: "frontier".into(),
            steps: 200,
            severity: 0.0,
        };
        let runs = reg
            .survey(&cfg, &spec, &FrontierParams::default(), 3, 1)
            .unwrap();
        let (run, drawn) = &runs[0];
        let (mut known, mut agree) = (0, 0);
        for (a, b) in drawn.data().iter().zip(map.data()) {
            if *a == Cell::Free {
                known += 1;
                agree += (*b == Cell::Free) as usize;
            }
        }
        assert!(
            known > 1000,
            "{preset}: {known} free cells drawn (coverage {})",
            run.coverage
        );
        assert!(
            agree as f64 > 0.95 * known as f64,
            "{preset}: {agree} of {known} free cells on the map's floor"
        );
        assert!(
            run.ssim > 0.5 && run.ssim <= 1.0,
            "{preset}: SSIM {}",
            run.ssim
        );
    }
}
