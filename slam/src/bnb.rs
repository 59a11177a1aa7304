//! Branch-and-bound correlative matching for loop closure (Cartographer's fast correlative scan
//! matcher, §8.4 of slam_anchors.md): a stack of "max over 2^h × 2^h block" grids bounds the
//! score of every candidate below a coarse one, so most of a large window is never scored.
use ogm::{Pose2, wrap_angle};
use serde::{Deserialize, Serialize};

use crate::matcher::angular_step;
use crate::submap::ProbabilityView;

#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct BnbParams {
    /// ± metres searched around the guess.
    pub linear_search_window: f64,
    /// ± radians searched around the guess.
    pub angular_search_window: f64,
    pub branch_and_bound_depth: usize,
    /// Cap on the range that sets the angular step.
    pub max_step_range: f64,
}

impl Default for BnbParams {
    fn default() -> Self {
        BnbParams {
            linear_search_window: 7.0,
            angular_search_window: 30f64.to_radians(),
            branch_and_bound_depth: 7,
            max_step_range: 15.0,
        }
    }
}

/// Precomputed max grids of one finished submap. Level `h` holds, for each cell `c` (offset by
/// `2^h − 1` below the grid so that blocks hanging over the lower edge exist), the maximum
/// probability over the block `[c, c + 2^h)²`, quantised upwards to u8 so bounds stay valid.
#[derive(Clone, Debug)]
pub struct PrecomputedGrids {
    pub meta: ogm::GridMeta,
    levels: Vec<Level>,
}

#[derive(Clone, Debug)]
struct Level {
    pad: i64,
    width: i64,
    height: i64,
    data: Vec<u8>,
}

impl Level {
    #[inline]
    fn at(&self, ix: i64, iy: i64) -> u8 {
        let (x, y) = (ix + self.pad, iy + self.pad);
        if x < 0 || y < 0 || x >= self.width || y >= self.height {
            0
        } else {
            self.data[(y * self.width + x) as usize]
        }
    }
}

impl PrecomputedGrids {
    pub fn new(view: &ProbabilityView, depth: usize) -> PrecomputedGrids {
        let depth = depth.clamp(1, 12);
        let (w, h) = (view.meta.width as i64, view.meta.height as i64);
        let base = Level {
            pad: 0,
            width: w,
            height: h,
            data: view
                .prob
                .iter()
                .map(|&p| (p.clamp(0.0, 1.0) * 255.0).ceil() as u8)
                .collect(),
        };
        let mut levels = vec![base];
        for lvl in 1..depth {
            let prev = &levels[lvl - 1];
            let half = 1i64 << (lvl - 1);
            let pad = (1i64 << lvl) - 1;
            let (lw, lh) = (w + pad, h + pad);
            let mut data = vec![0u8; (lw * lh) as usize];
            for y in 0..lh {
                for x in 0..lw {
                    let (cx, cy) = (x - pad, y - pad);
                    let m = prev
                        .at(cx, cy)
                        .max(prev.at(cx + half, cy))
                        .max(prev.at(cx, cy + half))
                        .max(prev.at(cx + half, cy + half));
                    data[(y * lw + x) as usize] = m;
                }
            }
            levels.push(Level {
                pad,
                width: lw,
                height: lh,
                data,
            });
        }
        PrecomputedGrids {
            meta: view.meta,
            levels,
        }
    }

    pub fn depth(&self) -> usize {
        self.levels.len()
    }
}

#[derive(Clone, Copy, Debug)]
struct Candidate {
    rot: usize,
    dx: i64,
    dy: i64,
    score: f64,
}

/// Search `points` (sensor frame) around `guess` (in the submap grid's frame); returns the best
/// pose and its score (mean probability, exact at full resolution) if it beats `min_score`.
pub fn match_bnb(
    grids: &PrecomputedGrids,
    points: &[(f64, f64)],
    guess: &Pose2,
    params: &BnbParams,
    min_score: f64,
) -> Option<(Pose2, f64)> {
    if points.is_empty() {
        return None;
    }
    let r = grids.meta.resolution;
    let dtheta = angular_step(points, r, params.max_step_range);
    let n_th = (params.angular_search_window / dtheta).ceil() as i64;
    let n_xy = (params.linear_search_window / r).ceil() as i64;
    let inv = 1.0 / r;
    // Discretised rotated scans, relative to the guess translation.
    let rotations: Vec<(f64, Vec<(i64, i64)>)> = (-n_th..=n_th)
        .map(|a| {
            let yaw = guess.yaw + a as f64 * dtheta;
            let (s, c) = yaw.sin_cos();
            let cells = points
                .iter()
                .map(|&(px, py)| {
                    let wx = guess.x + c * px - s * py;
                    let wy = guess.y + s * px + c * py;
                    (
                        ((wx - grids.meta.origin.x) * inv).floor() as i64,
                        ((wy - grids.meta.origin.y) * inv).floor() as i64,
                    )
                })
                .collect();
            (yaw, cells)
        })
        .collect();
    let norm = 1.0 / (255.0 * points.len() as f64);
    let score_at = |lvl: usize, rot: usize, dx: i64, dy: i64| -> f64 {
        let level = &grids.levels[lvl];
        let sum: u64 = rotations[rot]
            .1
            .iter()
            .map(|&(ix, iy)| level.at(ix + dx, iy + dy) as u64)
            .sum();
        sum as f64 * norm
    };
    let top = grids.depth() - 1;
    let step = 1i64 << top;
    let mut cands = Vec::new();
    for rot in 0..rotations.len() {
        let mut dx = -n_xy;
        while dx <= n_xy {
            let mut dy = -n_xy;
            while dy <= n_xy {
                cands.push(Candidate {
                    rot,
                    dx,
                    dy,
                    score: score_at(top, rot, dx, dy),
                });
                dy += step;
            }
            dx += step;
        }
    }
    cands.sort_by(|a, b| b.score.total_cmp(&a.score));
    let mut best = Candidate {
        rot: 0,
        dx: 0,
        dy: 0,
        score: min_score,
    };
    let mut found = false;
    descend(&cands, top, n_xy, &score_at, &mut best, &mut found);
    found.then(|| {
        let (yaw, _) = rotations[best.rot];
        (
            Pose2::new(
                guess.x + best.dx as f64 * r,
                guess.y + best.dy as f64 * r,
                wrap_angle(yaw),
            ),
            best.score,
        )
    })
}

fn descend(
    cands: &[Candidate],
    level: usize,
    n_xy: i64,
    score_at: &dyn Fn(usize, usize, i64, i64) -> f64,
    best: &mut Candidate,
    found: &mut bool,
) {
    for c in cands {
        if c.score <= best.score {
            break; // sorted: nothing later can beat the best either
        }
        if level == 0 {
            *best = *c;
            *found = true;
            continue;
        }
        let half = 1i64 << (level - 1);
        let mut kids = Vec::with_capacity(4);
        for (ox, oy) in [(0, 0), (half, 0), (0, half), (half, half)] {
            let (dx, dy) = (c.dx + ox, c.dy + oy);
            if dx > n_xy || dy > n_xy {
                continue;
            }
            kids.push(Candidate {
                rot: c.rot,
                dx,
                dy,
                score: score_at(level - 1, c.rot, dx, dy),
            });
        }
        kids.sort_by(|a, b| b.score.total_cmp(&a.score));
        descend(&kids, level - 1, n_xy, score_at, best, found);
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::matcher::tests::{cast, room};
    use crate::submap::Submap;
    use ogm::LogOddsParams;

    #[test]
    fn bounds_dominate_finer_levels() {
        let meta = ogm::GridMeta::new(9, 7, 0.1, Pose2::default());
        let prob = (0..63).map(|i| ((i * 37) % 11) as f32 / 10.0).collect();
        let v = ProbabilityView { meta, prob };
        let g = PrecomputedGrids::new(&v, 4);
        for lvl in 1..4 {
            for y in -8..8 {
                for x in -8..10 {
                    let b = g.levels[lvl].at(x, y);
                    let w = 1i64 << lvl;
                    let mut m = 0;
                    for yy in y..y + w {
                        for xx in x..x + w {
                            m = m.max(g.levels[0].at(xx, yy));
                        }
                    }
                    assert_eq!(b, m, "level {lvl} at ({x},{y})");
                }
            }
        }
    }

    #[test]
    fn branch_and_bound_finds_a_far_offset() {
        let walls = room();
        let mut sub = Submap::new(Pose2::default(), 0.05, LogOddsParams::default(), 2.0, 0.1);
        for p in [Pose2::default(), Pose2::new(1.0, -1.0, 0.5)] {
            for _ in 0..5 {
                sub.insert(p, cast(&walls, &p, 360));
            }
        }
        let truth = Pose2::new(-1.2, 2.3, -0.4);
        let scan = cast(&walls, &truth, 360);
        let guess = Pose2::new(0.3, 1.1, -0.4 + 12f64.to_radians());
        let grids = PrecomputedGrids::new(sub.view(), 7);
        let params = BnbParams {
            linear_search_window: 2.0,
            angular_search_window: 20f64.to_radians(),
            ..Default::default()
        };
        let (p, s) = match_bnb(&grids, &scan.hits, &guess, &params, 0.3).unwrap();
        assert!(
            (p.x - truth.x).hypot(p.y - truth.y) < 0.08,
            "{p:?} score {s}"
        );
        assert!(wrap_angle(p.yaw - truth.yaw).abs() < 1f64.to_radians());
        // The same search with an unreachable threshold reports nothing.
        assert!(match_bnb(&grids, &scan.hits, &guess, &params, 0.99).is_none());
    }
}
