//! People walking through the survey (`errors.people`): accidental observations that move.
//! Each walks back and forth on a straight free line; the laser sees a disc where the person
//! is at the scan's time, so a mapper without dynamic-object filtering paints a trail.

use rand::Rng;

use crate::world::World;

/// One walker: between `a` and `b` (metres) at `speed` m/s, starting `phase` of the way along.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Walker {
    pub a: [f64; 2],
    pub b: [f64; 2],
    pub speed: f64,
    pub phase: f64,
}

/// Seconds per robot action: the robot's 0.3 m step at a typical 0.3 m/s.
pub const ACTION_S: f64 = 1.0;

impl Walker {
    /// Where the walker is `t` seconds into the episode.
    pub fn at(&self, t: f64) -> [f64; 2] {
        let len = (self.b[0] - self.a[0]).hypot(self.b[1] - self.a[1]);
        if len <= 0.0 {
            return self.a;
        }
        let s = (self.phase * len + self.speed * t).rem_euclid(2.0 * len);
        let f = if s <= len { s / len } else { 2.0 - s / len };
        [
            self.a[0] + f * (self.b[0] - self.a[0]),
            self.a[1] + f * (self.b[1] - self.a[1]),
        ]
    }
}

/// Draw `n` walkers of `radius` on straight free lines of the world (up to 200 tries each;
/// fewer where the plan has no room).
pub fn draw_walkers(
    world: &World,
    n: usize,
    speed: f64,
    radius: f64,
    rng: &mut impl Rng,
) -> Vec<Walker> {
    let meta = world.meta();
    let res = meta.resolution;
    let size = [meta.width as f64 * res, meta.height as f64 * res];
    let mut out = Vec::with_capacity(n);
    for _ in 0..n {
        for _try in 0..200 {
            let a = [
                meta.origin.x + rng.random_range(0.0..size[0]),
                meta.origin.y + rng.random_range(0.0..size[1]),
            ];
            let theta = rng.random_range(0.0..std::f64::consts::TAU);
            let want = rng.random_range(2.0..=8.0);
            if !world.in_plan(a) || world.collides(a, radius) {
                continue;
            }
            let d = [theta.cos(), theta.sin()];
            let free = world
                .index()
                .cast(a, d, 0.0, want + radius, |_| false)
                .map_or(want, |h| h.t - radius - 0.05)
                .min(want);
            if free < 1.5 {
                continue;
            }
            out.push(Walker {
                a,
                b: [a[0] + free * d[0], a[1] + free * d[1]],
                speed,
                phase: rng.random_range(0.0..1.0),
            });
            break;
        }
    }
    out
}

/// Distance along the ray `o + t·d` (`d` a unit vector) to the first walker disc at time `t_s`,
/// if one is nearer than `max`.
pub fn first_walker_hit(
    walkers: &[Walker],
    radius: f64,
    t_s: f64,
    o: [f64; 2],
    d: [f64; 2],
    max: f64,
) -> Option<f64> {
    let mut best: Option<f64> = None;
    for w in walkers {
        let c = w.at(t_s);
        let (px, py) = (c[0] - o[0], c[1] - o[1]);
        let along = px * d[0] + py * d[1];
        let perp2 = px * px + py * py - along * along;
        let r2 = radius * radius;
        if along <= 0.0 || perp2 > r2 {
            continue;
        }
        let t = along - (r2 - perp2).sqrt();
        if t > 0.0 && t < max && best.is_none_or(|b| t < b) {
            best = Some(t);
        }
    }
    best
}
