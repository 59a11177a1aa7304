//! PseudoSLAM-style random exploration: each step a uniformly random action from
//! {forward, left, right}, except that a forward step which the observed map shows would hit a
//! wall (or which just failed) is replaced by a turn, kept in the same direction until the way
//! ahead is clear so the robot does not dither in front of a wall.
use ogm::{Cell, TrinaryGrid};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

use crate::Action;
use crate::policy::{Observation, Policy, RobotSpec};

pub struct RandomPolicy {
    robot: RobotSpec,
    rng: ChaCha8Rng,
    /// Turn being held while avoiding a wall.
    avoiding: Option<Action>,
    last: Option<Action>,
}

impl RandomPolicy {
    pub fn new(robot: RobotSpec, seed: u64) -> Self {
        RandomPolicy {
            robot,
            rng: ChaCha8Rng::seed_from_u64(seed),
            avoiding: None,
            last: None,
        }
    }
}

/// True when the observed map has an occupied cell in the corridor swept by one forward step
/// (robot disc moved `step` ahead).
pub fn forward_blocked(map: &TrinaryGrid, obs: &Observation, robot: &RobotSpec) -> bool {
    let meta = map.meta();
    let res = meta.resolution;
    let (c, s) = (obs.pose.yaw.cos(), obs.pose.yaw.sin());
    let reach = robot.step_linear + robot.radius;
    let n_along = (reach / (0.5 * res)).ceil() as i64;
    let n_across = (robot.radius / (0.5 * res)).ceil() as i64;
    for i in 1..=n_along {
        let a = (i as f64 * 0.5 * res).min(reach);
        for j in -n_across..=n_across {
            let b = (j as f64 * 0.5 * res).clamp(-robot.radius, robot.radius);
            let (x, y) = (obs.pose.x + a * c - b * s, obs.pose.y + a * s + b * c);
            if let Some((ix, iy)) = meta.world_to_cell(x, y)
                && map.get(ix, iy) == Some(&Cell::Occupied)
            {
                return true;
            }
        }
    }
    false
}

impl Policy for RandomPolicy {
    fn act(&mut self, obs: &Observation) -> Action {
        let failed = self.last == Some(Action::Forward) && !obs.last_ok;
        let blocked = failed || forward_blocked(obs.map, obs, &self.robot);
        let a = if blocked {
            *self.avoiding.get_or_insert_with(|| {
                if self.rng.random_bool(0.5) {
                    Action::Left
                } else {
                    Action::Right
                }
            })
        } else {
            self.avoiding = None;
            match self.rng.random_range(0..3u8) {
                0 => Action::Forward,
                1 => Action::Left,
                _ => Action::Right,
            }
        };
        self.last = Some(a);
        a
    }

    fn name(&self) -> String {
        "random".into()
    }
}

/// HouseExpo's gym baseline (`action_space.sample()`): uniform actions, no wall avoidance.
pub struct UniformPolicy {
    rng: ChaCha8Rng,
}

impl UniformPolicy {
    pub fn new(seed: u64) -> Self {
        UniformPolicy {
            rng: ChaCha8Rng::seed_from_u64(seed),
        }
    }
}

impl Policy for UniformPolicy {
    fn act(&mut self, _obs: &Observation) -> Action {
        match self.rng.random_range(0..3u8) {
            0 => Action::Forward,
            1 => Action::Left,
            _ => Action::Right,
        }
    }

    fn name(&self) -> String {
        "uniform".into()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use ogm::{GridMeta, Pose2};

    fn room() -> TrinaryGrid {
        // 20 × 20 cells of 0.1 m: free inside, wall on the border.
        let meta = GridMeta::new(20, 20, 0.1, Pose2::default());
        let mut g = TrinaryGrid::new(meta, Cell::Free);
        for i in 0..20 {
            for (x, y) in [(i, 0), (i, 19), (0, i), (19, i)] {
                g.set(x, y, Cell::Occupied);
            }
        }
        g
    }

    #[test]
    fn random_policy_is_seeded_and_avoids_walls() {
        let g = room();
        let robot = RobotSpec {
            radius: 0.2,
            step_linear: 0.3,
            step_angular: 0.2,
        };
        let open = Observation {
            map: &g,
            pose: Pose2::new(1.0, 1.0, 0.0),
            last_ok: true,
        };
        let run = |seed| {
            let mut p = RandomPolicy::new(robot, seed);
            (0..50).map(|_| p.act(&open)).collect::<Vec<_>>()
        };
        assert_eq!(run(7), run(7));
        assert_ne!(run(7), run(8));
        let a = run(7);
        let forwards = a.iter().filter(|&&x| x == Action::Forward).count();
        assert!((5..45).contains(&forwards), "{forwards} forwards of 50");
        // Facing the east wall 0.35 m away: never forward, and always the same turn.
        let facing = Observation {
            pose: Pose2::new(1.55, 1.0, 0.0),
            ..open
        };
        assert!(forward_blocked(&g, &facing, &robot));
        assert!(!forward_blocked(&g, &open, &robot));
        let mut p = RandomPolicy::new(robot, 3);
        let turns: Vec<_> = (0..20).map(|_| p.act(&facing)).collect();
        assert!(turns.iter().all(|&t| t == turns[0] && t != Action::Forward));
        // The uniform baseline walks into the wall a third of the time.
        let mut u = UniformPolicy::new(3);
        let f = (0..300)
            .filter(|_| u.act(&facing) == Action::Forward)
            .count();
        assert!((70..130).contains(&f), "{f} forwards of 300");
    }
}
