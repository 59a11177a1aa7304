//! Classic frontier exploration (Yamauchi 1997, with a gain−cost utility as González-Baños &
//! Latombe): frontier cells are free cells 4-adjacent to unknown ones, grouped into 8-connected
//! clusters; each reachable cluster is scored `size_weight · length_m − path_m`; the robot follows
//! the shortest path on observed free space (obstacles inflated by the robot radius) with the
//! discrete actions, and re-plans as the map grows.
use std::cmp::Reverse;
use std::collections::BinaryHeap;

use ogm::{Cell, Pose2, TrinaryGrid, wrap_angle};
use serde::{Deserialize, Serialize};

use crate::Action;
use crate::policy::{Observation, Policy, RobotSpec};

/// Tuning of the frontier agent (config keys under `frontier`).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct FrontierParams {
    /// Clusters with fewer cells are ignored (noise specks of an erroneous map).
    pub min_cluster_cells: usize,
    /// Metres of path the agent accepts to travel per metre of frontier gained.
    pub size_weight: f64,
    /// Re-plan at least every this many steps (the map grows every step).
    pub replan_every: usize,
    /// Extra cost factor for cells within the robot radius of an obstacle near the robot (the
    /// only inflated cells that stay usable, so a robot next to a wall can still leave).
    pub inflation_penalty: f64,
    /// Radius around an unreachable goal that is excluded from later goals, metres.
    pub blacklist_radius: f64,
}

impl Default for FrontierParams {
    fn default() -> Self {
        FrontierParams {
            min_cluster_cells: 4,
            size_weight: 1.0,
            replan_every: 8,
            inflation_penalty: 8.0,
            blacklist_radius: 0.5,
        }
    }
}

/// Per-cell traversal class used by the planner.
const CLEAR: u8 = 0;
const INFLATED: u8 = 1;
const BLOCKED: u8 = 2;

/// Free cells with an unknown 4-neighbour.
pub fn frontier_mask(map: &TrinaryGrid) -> Vec<bool> {
    let (w, h) = (map.width(), map.height());
    let d = map.data();
    let mut out = vec![false; d.len()];
    for y in 0..h {
        for x in 0..w {
            let i = y * w + x;
            if d[i] != Cell::Free {
                continue;
            }
            let unknown = (x > 0 && d[i - 1] == Cell::Unknown)
                || (x + 1 < w && d[i + 1] == Cell::Unknown)
                || (y > 0 && d[i - w] == Cell::Unknown)
                || (y + 1 < h && d[i + w] == Cell::Unknown);
            out[i] = unknown;
        }
    }
    out
}

/// 8-connected clusters of frontier cells (cell indices, row-major, row 0 at the bottom), in
/// order of their lowest index.
pub fn frontier_clusters(map: &TrinaryGrid) -> Vec<Vec<usize>> {
    let (w, h) = (map.width() as i64, map.height() as i64);
    let mut mask = frontier_mask(map);
    let mut clusters = Vec::new();
    let mut stack = Vec::new();
    for start in 0..mask.len() {
        if !mask[start] {
            continue;
        }
        mask[start] = false;
        stack.push(start);
        let mut cluster = Vec::new();
        while let Some(i) = stack.pop() {
            cluster.push(i);
            let (x, y) = ((i as i64) % w, (i as i64) / w);
            for dy in -1..=1 {
                for dx in -1..=1 {
                    let (nx, ny) = (x + dx, y + dy);
                    if nx < 0 || ny < 0 || nx >= w || ny >= h {
                        continue;
                    }
                    let j = (ny * w + nx) as usize;
                    if mask[j] {
                        mask[j] = false;
                        stack.push(j);
                    }
                }
            }
        }
        cluster.sort_unstable();
        clusters.push(cluster);
    }
    clusters
}

/// Traversal classes: unknown and occupied cells are blocked; free cells within `radius_cells`
/// of an occupied cell (or of an extra blocked cell) are inflated.
pub fn traversal_classes(
    map: &TrinaryGrid,
    radius_cells: usize,
    extra_blocked: &[usize],
) -> Vec<u8> {
    let (w, h) = (map.width() as i64, map.height() as i64);
    let d = map.data();
    let mut cls: Vec<u8> = d
        .iter()
        .map(|c| if *c == Cell::Free { CLEAR } else { BLOCKED })
        .collect();
    for &i in extra_blocked {
        if i < cls.len() {
            cls[i] = BLOCKED;
        }
    }
    let r = radius_cells as i64;
    let offsets: Vec<(i64, i64)> = (-r..=r)
        .flat_map(|dy| (-r..=r).map(move |dx| (dx, dy)))
        .filter(|(dx, dy)| dx * dx + dy * dy <= r * r && (*dx, *dy) != (0, 0))
        .collect();
    let is_obstacle = |i: usize| d[i] == Cell::Occupied;
    let mut sources: Vec<usize> = (0..d.len()).filter(|&i| is_obstacle(i)).collect();
    sources.extend(extra_blocked.iter().copied().filter(|&i| i < d.len()));
    for i in sources {
        let (x, y) = ((i as i64) % w, (i as i64) / w);
        for &(dx, dy) in &offsets {
            let (nx, ny) = (x + dx, y + dy);
            if nx < 0 || ny < 0 || nx >= w || ny >= h {
                continue;
            }
            let j = (ny * w + nx) as usize;
            if cls[j] == CLEAR {
                cls[j] = INFLATED;
            }
        }
    }
    cls
}

/// Single-source shortest paths over non-blocked cells, 8-connected without cutting blocked
/// corners. Costs are integers (10 per straight cell, 14 per diagonal, times `1 + penalty` when
/// entering an inflated cell) so ties break identically on every machine. Returns the cost per
/// cell (`u32::MAX` = unreachable) and the parent cell index (`u32::MAX` for the source).
pub fn dijkstra(
    width: usize,
    height: usize,
    cls: &[u8],
    start: usize,
    penalty: f64,
) -> (Vec<u32>, Vec<u32>) {
    let n = width * height;
    let mut dist = vec![u32::MAX; n];
    let mut parent = vec![u32::MAX; n];
    if start >= n {
        return (dist, parent);
    }
    let pen = (1.0 + penalty.max(0.0)).round() as u32;
    let (w, h) = (width as i64, height as i64);
    let mut heap = BinaryHeap::new();
    dist[start] = 0;
    heap.push(Reverse((0u32, start as u32)));
    while let Some(Reverse((d, i))) = heap.pop() {
        let i = i as usize;
        if d > dist[i] {
            continue;
        }
        relax_neighbours(i, d, w, h, cls, pen, &mut dist, &mut parent, &mut heap);
    }
    (dist, parent)
}

/// The chosen exploration target.
#[derive(Clone, Debug, PartialEq)]
pub struct Goal {
    /// Goal cell index (the cluster's cell nearest by path).
    pub cell: usize,
    /// Cluster size in cells.
    pub size: usize,
    /// Path cost to the goal in metres (inflation penalties included).
    pub cost_m: f64,
    /// Path from the robot's cell to the goal, as world points (cell centres).
    pub path: Vec<(f64, f64)>,
}

/// Pick the best reachable frontier cluster and the path to it, or `None` when none is left.
///
/// Inflated cells (within the robot radius of an obstacle) are impassable, except close to the
/// robot (within one radius plus one step), where they cost `1 + inflation_penalty` so a robot
/// that ended up next to a wall can still leave; a free ray leaked through a wall gap is thus
/// never taken for a passage. Dijkstra stops as soon as no unseen cluster could beat the best
/// utility found (cost only grows in pop order), which keeps re-planning cheap on large maps.
/// When nothing is reachable that way (a noise speck or a drifted wall narrowing a doorway),
/// it plans again with every inflated cell usable at the penalty.
pub fn plan(
    map: &TrinaryGrid,
    pose: Pose2,
    robot: &RobotSpec,
    params: &FrontierParams,
    extra_blocked: &[usize],
    blacklist: &[(f64, f64)],
) -> Option<Goal> {
    plan_with(map, pose, robot, params, extra_blocked, blacklist, true)
        .or_else(|| plan_with(map, pose, robot, params, extra_blocked, blacklist, false))
}

fn plan_with(
    map: &TrinaryGrid,
    pose: Pose2,
    robot: &RobotSpec,
    params: &FrontierParams,
    extra_blocked: &[usize],
    blacklist: &[(f64, f64)],
    strict: bool,
) -> Option<Goal> {
    let meta = *map.meta();
    let (w, h) = (meta.width, meta.height);
    let res = meta.resolution;
    let (sx, sy) = meta.world_to_cell_unbounded(pose.x, pose.y);
    let (sx, sy) = (sx.clamp(0, w as i64 - 1), sy.clamp(0, h as i64 - 1));
    let start = meta.index(sx as usize, sy as usize);
    // One cell of margin: an obstacle cell reaches half a cell beyond its centre.
    let radius_cells = if robot.radius > 0.0 {
        (robot.radius / res).ceil() as usize + 1
    } else {
        0
    };
    let mut cls = traversal_classes(map, radius_cells, extra_blocked);
    if strict {
        let escape = ((robot.radius + robot.step_linear) / res).ceil() as i64;
        for y in 0..h as i64 {
            for x in 0..w as i64 {
                let i = (y * w as i64 + x) as usize;
                if cls[i] == INFLATED && (x - sx).pow(2) + (y - sy).pow(2) > escape * escape {
                    cls[i] = BLOCKED;
                }
            }
        }
    }
    // Clusters first: their sizes bound the utility of clusters not reached yet.
    let bl2 = params.blacklist_radius * params.blacklist_radius;
    let mut cluster_of = vec![u32::MAX; w * h];
    let mut sizes = Vec::new();
    for cluster in frontier_clusters(map) {
        if cluster.len() < params.min_cluster_cells.max(1) {
            continue;
        }
        let k = sizes.len() as u32;
        for &i in &cluster {
            let (gx, gy) = meta.cell_center(i % w, i / w);
            if !blacklist
                .iter()
                .any(|(bx, by)| (bx - gx).powi(2) + (by - gy).powi(2) <= bl2)
            {
                cluster_of[i] = k;
            }
        }
        sizes.push(cluster.len());
    }
    if sizes.is_empty() {
        return None;
    }
    let mut seen = vec![false; sizes.len()];
    // Largest size among clusters not reached yet (sizes sorted descending, lazily advanced).
    let mut order: Vec<usize> = (0..sizes.len()).collect();
    order.sort_by_key(|&k| (std::cmp::Reverse(sizes[k]), k));
    let mut next_unseen = 0usize;
    let gain = |size: usize| params.size_weight * size as f64 * res;
    let mut best: Option<(f64, usize, usize, u32)> = None;

    let pen = (1.0 + params.inflation_penalty.max(0.0)).round() as u32;
    let mut dist = vec![u32::MAX; w * h];
    let mut parent = vec![u32::MAX; w * h];
    let mut heap = BinaryHeap::new();
    dist[start] = 0;
    heap.push(Reverse((0u32, start as u32)));
    let (wi, hi) = (w as i64, h as i64);
    while let Some(Reverse((d, i))) = heap.pop() {
        let i = i as usize;
        if d > dist[i] {
            continue;
        }
        let cost_m = d as f64 / 10.0 * res;
        let k = cluster_of[i];
        if k != u32::MAX && !seen[k as usize] {
            seen[k as usize] = true;
            let u = gain(sizes[k as usize]) - cost_m;
            if best.is_none_or(|(bu, ..)| u > bu) {
                best = Some((u, i, sizes[k as usize], d));
            }
        }
        while next_unseen < order.len() && seen[order[next_unseen]] {
            next_unseen += 1;
        }
        match (best, order.get(next_unseen)) {
            (Some(_), None) => break,
            (Some((bu, ..)), Some(&k)) if gain(sizes[k]) - cost_m <= bu => break,
            _ => {}
        }
        relax_neighbours(i, d, wi, hi, &cls, pen, &mut dist, &mut parent, &mut heap);
    }
    let (_, cell, size, d) = best?;
    let mut cells = vec![cell];
    let mut cur = cell;
    while parent[cur] != u32::MAX {
        cur = parent[cur] as usize;
        cells.push(cur);
    }
    cells.reverse();
    let path = cells
        .iter()
        .map(|&i| meta.cell_center(i % w, i / w))
        .collect();
    Some(Goal {
        cell,
        size,
        cost_m: d as f64 / 10.0 * res,
        path,
    })
}

/// The frontier agent: plans with [`plan`], follows the path with turn/forward actions.
pub struct FrontierPolicy {
    robot: RobotSpec,
    params: FrontierParams,
    goal: Option<Goal>,
    path_idx: usize,
    steps_on_goal: usize,
    steps_since_plan: usize,
    /// World points where a forward step failed; planned around from then on.
    bumps: Vec<(f64, f64)>,
    blacklist: Vec<(f64, f64)>,
    last_action: Option<Action>,
    finished: bool,
}

impl FrontierPolicy {
    pub fn new(robot: RobotSpec, params: FrontierParams) -> Self {
        FrontierPolicy {
            robot,
            params,
            goal: None,
            path_idx: 0,
            steps_on_goal: 0,
            steps_since_plan: 0,
            bumps: Vec::new(),
            blacklist: Vec::new(),
            last_action: None,
            finished: false,
        }
    }

    /// The goal being followed, if any (for visualisation and tests).
    pub fn goal(&self) -> Option<&Goal> {
        self.goal.as_ref()
    }

    fn replan(&mut self, obs: &Observation) {
        let meta = obs.map.meta();
        let extra: Vec<usize> = self
            .bumps
            .iter()
            .filter_map(|&(x, y)| meta.world_to_cell(x, y).map(|(ix, iy)| meta.index(ix, iy)))
            .collect();
        self.goal = plan(
            obs.map,
            obs.pose,
            &self.robot,
            &self.params,
            &extra,
            &self.blacklist,
        );
        self.path_idx = 0;
        self.steps_on_goal = 0;
        self.steps_since_plan = 0;
        self.finished = self.goal.is_none();
    }

    /// Steps a goal may take before it is given up as unreachable.
    fn patience(&self, goal: &Goal) -> usize {
        let forward = goal.cost_m / self.robot.step_linear.max(1e-3);
        let turns = std::f64::consts::PI / self.robot.step_angular.max(1e-3);
        (2.0 * forward + 2.0 * turns) as usize + 10
    }

    fn give_up_goal(&mut self) {
        if let Some(g) = &self.goal
            && let Some(&p) = g.path.last()
        {
            self.blacklist.push(p);
        }
        self.goal = None;
    }

    /// Turn toward `(tx, ty)` or step forward when already facing it.
    fn steer(&self, pose: Pose2, tx: f64, ty: f64) -> Action {
        let err = wrap_angle((ty - pose.y).atan2(tx - pose.x) - pose.yaw);
        if err.abs() <= 0.5 * self.robot.step_angular + 1e-9 {
            Action::Forward
        } else if err > 0.0 {
            Action::Left
        } else {
            Action::Right
        }
    }

    fn path_blocked(&self, map: &TrinaryGrid, goal: &Goal) -> bool {
        let meta = map.meta();
        let look = ((3.0 * self.robot.step_linear / meta.resolution).ceil() as usize).max(3);
        goal.path
            .iter()
            .skip(self.path_idx)
            .take(look)
            .any(|&(x, y)| {
                meta.world_to_cell(x, y)
                    .and_then(|(ix, iy)| map.get(ix, iy))
                    == Some(&Cell::Occupied)
            })
    }

    fn choose(&mut self, obs: &Observation) -> Action {
        let pose = obs.pose;
        // A couple of attempts: a goal found unusable is blacklisted and the plan redone.
        for _ in 0..4 {
            let needs_plan = match &self.goal {
                None => true,
                Some(g) => {
                    self.steps_since_plan >= self.params.replan_every
                        || self.steps_on_goal > self.patience(g)
                        || self.path_blocked(obs.map, g)
                }
            };
            if needs_plan {
                if let Some(g) = &self.goal
                    && self.steps_on_goal > self.patience(g)
                {
                    self.give_up_goal();
                }
                self.replan(obs);
            }
            let Some(goal) = &self.goal else {
                return Action::Left;
            };
            let Some(&(gx, gy)) = goal.path.last() else {
                self.give_up_goal();
                continue;
            };
            let reach = (0.75 * self.robot.step_linear).max(2.0 * obs.map.resolution());
            let to_goal = (gx - pose.x).hypot(gy - pose.y);
            if to_goal <= reach {
                // Close enough: look at the frontier; if already looking, it cannot be seen from
                // here (e.g. a sliver behind a wall corner), so drop it.
                let a = self.steer(pose, gx, gy);
                if a != Action::Forward {
                    return a;
                }
                self.give_up_goal();
                continue;
            }
            // Track progress along the path and aim at the first point beyond one step.
            let path = &goal.path;
            let window = (self.path_idx..path.len().min(self.path_idx + 64)).min_by(|&a, &b| {
                let da = (path[a].0 - pose.x).hypot(path[a].1 - pose.y);
                let db = (path[b].0 - pose.x).hypot(path[b].1 - pose.y);
                da.total_cmp(&db)
            });
            let mut idx = window.unwrap_or(self.path_idx);
            let look = self.robot.step_linear.max(2.0 * obs.map.resolution());
            while idx + 1 < path.len() && (path[idx].0 - pose.x).hypot(path[idx].1 - pose.y) < look
            {
                idx += 1;
            }
            self.path_idx = idx;
            let (tx, ty) = path[idx];
            return self.steer(pose, tx, ty);
        }
        self.goal = None;
        Action::Left
    }
}

impl Policy for FrontierPolicy {
    fn act(&mut self, obs: &Observation) -> Action {
        if self.last_action == Some(Action::Forward) && !obs.last_ok {
            // The step ahead is blocked in reality although the map did not show it.
            let d = self.robot.radius + 0.5 * self.robot.step_linear;
            self.bumps.push((
                obs.pose.x + d * obs.pose.yaw.cos(),
                obs.pose.y + d * obs.pose.yaw.sin(),
            ));
            self.goal = None;
        }
        self.steps_on_goal += 1;
        self.steps_since_plan += 1;
        let a = self.choose(obs);
        self.last_action = Some(a);
        a
    }

    fn finished(&self) -> bool {
        self.finished
    }

    fn name(&self) -> String {
        "frontier".into()
    }
}

/// One Dijkstra expansion of cell `i` (at distance `d`) to its 8 neighbours: blocked cells and
/// diagonal moves that cut a blocked corner are skipped; a step costs 10 (straight) or 14
/// (diagonal), times `pen` into an inflated cell.
#[allow(clippy::too_many_arguments)]
fn relax_neighbours(
    i: usize,
    d: u32,
    w: i64,
    h: i64,
    cls: &[u8],
    pen: u32,
    dist: &mut [u32],
    parent: &mut [u32],
    heap: &mut BinaryHeap<Reverse<(u32, u32)>>,
) {
    let (x, y) = ((i as i64) % w, (i as i64) / w);
    for (dx, dy) in [
        (1, 0),
        (-1, 0),
        (0, 1),
        (0, -1),
        (1, 1),
        (1, -1),
        (-1, 1),
        (-1, -1),
    ] {
        let (nx, ny) = (x + dx, y + dy);
        if nx < 0 || ny < 0 || nx >= w || ny >= h {
            continue;
        }
        let j = (ny * w + nx) as usize;
        if cls[j] == BLOCKED {
            continue;
        }
        let diagonal = dx != 0 && dy != 0;
        if diagonal
            && (cls[(y * w + nx) as usize] == BLOCKED || cls[(ny * w + x) as usize] == BLOCKED)
        {
            continue;
        }
        let mut step = if diagonal { 14 } else { 10 };
        if cls[j] == INFLATED {
            step *= pen;
        }
        let nd = d.saturating_add(step);
        if nd < dist[j] {
            dist[j] = nd;
            parent[j] = i as u32;
            heap.push(Reverse((nd, j as u32)));
        }
    }
}

#[cfg(test)]
mod tests;
