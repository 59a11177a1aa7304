use super::*;
use ogm::GridMeta;

/// `#` occupied, `.` free, `?` unknown; first text line is the top row.
fn grid(rows: &[&str], res: f64) -> TrinaryGrid {
    let h = rows.len();
    let w = rows[0].len();
    let mut data = Vec::with_capacity(w * h);
    for r in rows.iter().rev() {
        for ch in r.chars() {
            data.push(match ch {
                '#' => Cell::Occupied,
                '.' => Cell::Free,
                _ => Cell::Unknown,
            });
        }
    }
    TrinaryGrid::from_vec(GridMeta::new(w, h, res, Pose2::default()), data).unwrap()
}

#[test]
fn frontiers_are_free_cells_next_to_unknown_and_cluster_8_connected() {
    let g = grid(&["#####", "#..??", "#...?", "#####"], 1.0);
    let clusters = frontier_clusters(&g);
    // Frontier cells: (2,2) next to (3,2); (3,1) next to (4,1) and (3,2).
    assert_eq!(clusters, vec![vec![8, 12]]);
    let g2 = grid(&["?.#.?"], 1.0);
    assert_eq!(frontier_clusters(&g2), vec![vec![1], vec![3]]);
}

#[test]
fn dijkstra_costs_and_no_corner_cutting() {
    let g = grid(&["...", ".#.", "..."], 1.0);
    let cls = traversal_classes(&g, 0, &[]);
    let (d, _) = dijkstra(3, 3, &cls, 0, 0.0);
    // Around the centre pillar: the diagonal past the pillar's corner is not allowed.
    assert_eq!(d[8], 40);
    assert_eq!(d[2], 20);
    assert_eq!(d[4], u32::MAX);
    let g = grid(&[".....", "....."], 1.0);
    let (d, _) = dijkstra(5, 2, &traversal_classes(&g, 0, &[]), 0, 0.0);
    assert_eq!(d[9], 10 * 3 + 14);
}

#[test]
fn inflation_marks_cells_near_walls_and_penalises_them() {
    let g = grid(&["#....", "#....", "#...."], 1.0);
    let cls = traversal_classes(&g, 1, &[]);
    assert_eq!(&cls[0..5], &[BLOCKED, INFLATED, CLEAR, CLEAR, CLEAR]);
    let (d, _) = dijkstra(5, 3, &cls, 2, 9.0);
    assert_eq!(d[1], 100);
    assert_eq!(d[3], 10);
}

#[test]
fn plan_prefers_the_larger_frontier_when_distances_are_similar() {
    // Robot in the middle; a 1-cell gap to the left, a 5-cell opening to the right.
    let g = grid(
        &[
            "###########",
            "?.........?",
            "#.........?",
            "#.........?",
            "#.........?",
            "#.........?",
            "###########",
        ],
        1.0,
    );
    let robot = RobotSpec {
        radius: 0.0,
        step_linear: 1.0,
        step_angular: 0.5,
    };
    let params = FrontierParams {
        min_cluster_cells: 1,
        ..FrontierParams::default()
    };
    let pose = Pose2::new(5.5, 3.5, 0.0);
    let goal = plan(&g, pose, &robot, &params, &[], &[]).unwrap();
    let (gx, _) = (goal.cell % 11, goal.cell / 11);
    assert_eq!(gx, 9, "goal {goal:?}");
    assert_eq!(goal.size, 5);
    assert_eq!(goal.path.first(), Some(&(5.5, 3.5)));
    // Blacklisting the right opening sends the robot left.
    let bl = vec![(9.5, 3.5)];
    let p2 = FrontierParams {
        blacklist_radius: 3.0,
        ..params
    };
    let goal = plan(&g, pose, &robot, &p2, &[], &bl).unwrap();
    assert_eq!(goal.cell % 11, 1);
    // With everything known there is nothing left to explore.
    let done = grid(&["#####", "#...#", "#####"], 1.0);
    assert!(plan(&done, Pose2::new(2.5, 1.5, 0.0), &robot, &params, &[], &[]).is_none());
}

#[test]
fn policy_turns_toward_and_then_drives_to_the_goal() {
    let g = grid(&["#######", "#.....?", "#######"], 1.0);
    let robot = RobotSpec {
        radius: 0.0,
        step_linear: 1.0,
        step_angular: std::f64::consts::FRAC_PI_2,
    };
    let params = FrontierParams {
        min_cluster_cells: 1,
        ..FrontierParams::default()
    };
    let mut p = FrontierPolicy::new(robot, params.clone());
    // Facing down (−y): the goal is to the right (+x), so turn left (counter-clockwise).
    let obs = Observation {
        map: &g,
        pose: Pose2::new(1.5, 1.5, -std::f64::consts::FRAC_PI_2),
        last_ok: true,
    };
    assert_eq!(p.act(&obs), Action::Left);
    let obs = Observation {
        pose: Pose2::new(1.5, 1.5, 0.0),
        ..obs
    };
    assert_eq!(p.act(&obs), Action::Forward);
    assert!(!p.finished());
    // Facing +y the goal is to the right: turn right.
    let mut p = FrontierPolicy::new(robot, params);
    let obs = Observation {
        pose: Pose2::new(1.5, 1.5, std::f64::consts::FRAC_PI_2),
        ..obs
    };
    assert_eq!(p.act(&obs), Action::Right);
}
