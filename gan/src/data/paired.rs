//! Supervised targets of the paired term: the truth near what was observed
//! ([`paired_target`]), or the erroneous map corrected only where the truth makes it
//! unambiguous ([`registered_target`]).
use ogm::Cell;

use super::dilate_mask;

/// The supervised target of one training sample ([`paired_target`]).
#[derive(Clone, Debug, PartialEq)]
pub struct PairedTarget {
    /// The target map (tensor values): the truth near observed cells ([`paired_target`]) or
    /// the corrected erroneous map ([`registered_target`]); unknown where nothing is asked.
    pub target: Vec<f32>,
    /// Per-cell L1 weights.
    pub weight: Vec<f32>,
    /// 1 on target walls, 0 elsewhere: with a tolerance, each of these asks for an output
    /// wall within `tolerance` cells (the recall term), weighted by `wall_weight`.
    pub walls: Vec<f32>,
}

/// The supervised target of an erroneous map `a` and its true map `truth` (square, side
/// `size`): the truth on the cells within `radius` (Chebyshev) of a cell the robot observed,
/// unknown elsewhere. Walls the robot never came near cannot be inferred from the map, so they
/// are not asked for.
///
/// Loss weights: with `tolerance == 0` a plain weighted L1, `wall_weight` on target walls and 1
/// elsewhere (walls are a few percent of the cells, and an unweighted L1 would learn to drop any
/// wall it is unsure of). With a wall tolerance of `tolerance` cells, as the boundary F1 scores
/// walls, the L1 weight of target walls is 1 and of the other cells within `tolerance` of a
/// target wall ¼ (for the map's user a wall one cell off is nearly as good as on the spot); the
/// walls themselves are asked for by the recall term on `walls`.
pub fn paired_target(
    a: &[f32],
    truth: &[f32],
    size: usize,
    radius: usize,
    wall_weight: f32,
    tolerance: usize,
) -> PairedTarget {
    let known: Vec<bool> = a
        .iter()
        .map(|&v| Cell::from_tensor(v) != Cell::Unknown)
        .collect();
    let near = dilate_mask(&known, size, size, radius);
    let target: Vec<f32> = truth
        .iter()
        .zip(&near)
        .map(|(&t, &n)| {
            if n {
                Cell::from_tensor(t).to_tensor()
            } else {
                0.0
            }
        })
        .collect();
    weighted(target, size, wall_weight, tolerance)
}

/// The parameters of [`registered_target`] (the `paired_*` keys of the training config).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Registered {
    /// Cells (Chebyshev) around the observed cells where holes and walls are asked for.
    pub radius: usize,
    /// How far an observed wall may lie from a true wall and still count as that wall.
    pub margin: usize,
    pub wall_weight: f32,
    pub tolerance: usize,
    pub change_weight: f32,
    /// How far drift may move a wall (cells); 0 = every wall beyond `margin` is removed.
    pub drift_reach: usize,
}

/// The supervised target of an erroneous map `a` in its own frame: `a` with only the
/// corrections the truth makes unambiguous despite the drift, which moves whole walls by
/// cells and which no per-cell comparison with the truth can undo (a net trained towards the
/// raw truth learns to drop the walls it cannot place).
///
/// With `near_wall` = within `margin` cells (Chebyshev) of a true wall, `plan` = within
/// `margin` of a cell the truth knows, and `input_wall_near` = within `margin` of a wall of `a`:
/// * a wall of `a` stays a wall near a true wall; elsewhere it is furniture, a spurious return
///   or a ghost, and becomes free inside the plan (unknown outside it);
/// * a free cell of `a` stays free inside the plan, and is unknown outside it (rays that left
///   the building through glass or a doorway);
/// * with `drift_reach` > `margin`, a wall drift moved farther than `margin` stays a wall
///   when no registered copy of it (a wall of `a` on a true wall) lies within `drift_reach`:
///   the map cannot tell where it belongs, so asking for its removal teaches the net to drop
///   late walls; beside a registered copy it is a ghost and goes ([`lone_drifted_walls`]);
/// * a true wall with no wall of `a` within `margin` (nor a kept drifted wall within
///   `drift_reach`) is asked for where `a` is free or within `radius` of an observed cell (a
///   wall seen through, or missed by, the laser);
/// * an unknown cell of `a` within `radius` of an observed cell takes the truth if free (holes
///   and the ragged rim of the observed area); everything else stays unknown.
///
/// Weights as [`paired_target`], times `change_weight` on the other corrections of observed
/// cells (cut rays, walls seen through) and on added walls: they are a fraction of a percent
/// of a tile, and at weight 1 keeping the input everywhere is nearly as cheap as learning them.
/// A removed observed wall (furniture, ghost) weighs `wall_weight`, as a kept one does without
/// a tolerance: weighted up, the L1 optimum drops every wall whose fate is uncertain. Filled
/// free holes and rims keep weight 1: weighted up, they teach the net to paint free space over
/// everything near what was observed.
pub fn registered_target(a: &[f32], truth: &[f32], size: usize, p: &Registered) -> PairedTarget {
    let ca: Vec<Cell> = a.iter().map(|&v| Cell::from_tensor(v)).collect();
    let cb: Vec<Cell> = truth.iter().map(|&v| Cell::from_tensor(v)).collect();
    let mask = |c: &[Cell], f: &dyn Fn(Cell) -> bool| c.iter().map(|&v| f(v)).collect::<Vec<_>>();
    let dilate = |m: &[bool], r: usize| dilate_mask(m, size, size, r);
    let known = mask(&ca, &|c| c != Cell::Unknown);
    let near_obs = dilate(&known, p.radius);
    let true_walls = mask(&cb, &|c| c == Cell::Occupied);
    let near_wall = dilate(&true_walls, p.margin);
    let plan = dilate(&mask(&cb, &|c| c != Cell::Unknown), p.margin);
    let input_walls = mask(&ca, &|c| c == Cell::Occupied);
    let lone = lone_drifted_walls(&input_walls, &true_walls, &near_wall, size, p);
    let near_lone = dilate(&lone, p.drift_reach);
    let input_wall_near: Vec<bool> = dilate(&input_walls, p.margin)
        .iter()
        .zip(&near_lone)
        .map(|(&a, &l)| a || l)
        .collect();
    let target = (0..ca.len())
        .map(|i| {
            let cell = match (ca[i], cb[i]) {
                (Cell::Occupied, _) if near_wall[i] || lone[i] => Cell::Occupied,
                (Cell::Occupied, Cell::Free) if plan[i] => Cell::Free,
                (Cell::Occupied, _) => Cell::Unknown,
                (Cell::Free, Cell::Occupied) if !input_wall_near[i] => Cell::Occupied,
                (Cell::Free, _) if plan[i] => Cell::Free,
                (Cell::Free, _) => Cell::Unknown,
                // Not behind a kept drifted wall: its true place is the truth's, not the map's.
                (Cell::Unknown, Cell::Free) if near_obs[i] && !near_lone[i] => Cell::Free,
                (Cell::Unknown, Cell::Occupied) if near_obs[i] && !input_wall_near[i] => {
                    Cell::Occupied
                }
                (Cell::Unknown, _) => Cell::Unknown,
            };
            cell.to_tensor()
        })
        .collect();
    let mut out = weighted(target, size, p.wall_weight, p.tolerance);
    for ((w, &t), &c) in out.weight.iter_mut().zip(&out.target).zip(&ca) {
        let t = Cell::from_tensor(t);
        if c == Cell::Occupied && t != Cell::Occupied {
            // Removing an observed wall weighs as much as keeping one, so the L1 optimum keeps
            // a wall unless similar walls are mostly removed (weighted up, walls erode).
            *w = p.wall_weight;
        } else if t != c && (c != Cell::Unknown || t == Cell::Occupied) {
            *w *= p.change_weight;
        }
    }
    out
}

/// The walls of a map that drift moved off their true place with nothing in the map to tell:
/// walls of the map farther than `margin` from a true wall but within `drift_reach` of one,
/// with no wall of the map that sits on a true wall (its registered copy) within
/// `drift_reach`. Where a registered copy is near, the drifted wall is a ghost of it; where
/// none is, the map holds no evidence of where the wall belongs (none with `drift_reach` 0).
fn lone_drifted_walls(
    input_walls: &[bool],
    true_walls: &[bool],
    near_wall: &[bool],
    size: usize,
    p: &Registered,
) -> Vec<bool> {
    if p.drift_reach <= p.margin {
        return vec![false; input_walls.len()];
    }
    let dilate = |m: &[bool]| dilate_mask(m, size, size, p.drift_reach);
    let within_reach = dilate(true_walls);
    let registered: Vec<bool> = input_walls
        .iter()
        .zip(near_wall)
        .map(|(&a, &n)| a && n)
        .collect();
    let copy_near = dilate(&registered);
    (0..input_walls.len())
        .map(|i| input_walls[i] && !near_wall[i] && within_reach[i] && !copy_near[i])
        .collect()
}

/// Loss weights and wall indicators of a target ([`paired_target`]).
fn weighted(target: Vec<f32>, size: usize, wall_weight: f32, tolerance: usize) -> PairedTarget {
    let is_wall: Vec<bool> = target.iter().map(|&t| t < 0.0).collect();
    let walls = is_wall.iter().map(|&w| w as u8 as f32).collect();
    let weight = if tolerance == 0 {
        is_wall
            .iter()
            .map(|&w| if w { wall_weight } else { 1.0 })
            .collect()
    } else {
        let close = dilate_mask(&is_wall, size, size, tolerance);
        is_wall
            .iter()
            .zip(&close)
            .map(|(&w, &c)| if !w && c { 0.25 } else { 1.0 })
            .collect()
    };
    PairedTarget {
        target,
        weight,
        walls,
    }
}
