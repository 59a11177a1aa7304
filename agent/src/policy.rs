//! The policy interface shared by every exploration agent, and choosing one by name.
use ogm::{Pose2, TrinaryGrid};

use crate::frontier::{FrontierParams, FrontierPolicy};
use crate::random::RandomPolicy;
use crate::{Action, AgentError};

/// What a policy sees each step.
///
/// Policies plan on the robot's *belief*: the observed (erroneous) map and the pose the robot
/// estimates for itself in that map's frame, as a real robot plans on its SLAM map and pose.
/// They never see the ground-truth world or the true pose.
#[derive(Clone, Copy, Debug)]
pub struct Observation<'a> {
    /// The observed trinary map built so far (map frame).
    pub map: &'a TrinaryGrid,
    /// The robot's estimated pose in the map frame.
    pub pose: Pose2,
    /// Whether the previous action was carried out (false after a forward step into a wall);
    /// true on the first step.
    pub last_ok: bool,
}

/// The robot's geometry and its discrete action sizes, as the simulator executes them.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RobotSpec {
    /// Robot disc radius, metres.
    pub radius: f64,
    /// Distance of one forward action, metres.
    pub step_linear: f64,
    /// Rotation of one left/right action, radians.
    pub step_angular: f64,
}

/// An exploration agent: one discrete action per observation.
pub trait Policy: Send {
    /// The next action.
    fn act(&mut self, obs: &Observation) -> Action;
    /// True once the policy has nothing left to do (e.g. no reachable frontier); the episode
    /// may stop early. Random policies never finish.
    fn finished(&self) -> bool {
        false
    }
    /// The policy's name as written in configs and manifests.
    fn name(&self) -> String;
}

/// A policy named in a config: `random`, `uniform`, `frontier` or `learned:PATH`.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum PolicyKind {
    /// Random actions with wall avoidance (the generator's random agent).
    Random,
    /// Uniform random actions, no avoidance (HouseExpo's gym baseline).
    Uniform,
    Frontier,
    Learned(String),
}

impl PolicyKind {
    /// Parse a policy name; the error lists the accepted forms.
    pub fn parse(name: &str) -> Result<PolicyKind, AgentError> {
        match name {
            "random" => Ok(PolicyKind::Random),
            "uniform" => Ok(PolicyKind::Uniform),
            "frontier" => Ok(PolicyKind::Frontier),
            _ => match name.strip_prefix("learned:") {
                Some(path) if !path.is_empty() => Ok(PolicyKind::Learned(path.to_string())),
                _ => Err(AgentError::UnknownPolicy(name.to_string())),
            },
        }
    }

    pub fn name(&self) -> String {
        match self {
            PolicyKind::Random => "random".into(),
            PolicyKind::Uniform => "uniform".into(),
            PolicyKind::Frontier => "frontier".into(),
            PolicyKind::Learned(p) => format!("learned:{p}"),
        }
    }

    /// Build the policy for one episode; `seed` drives every random choice it makes.
    pub fn build(
        &self,
        robot: RobotSpec,
        frontier: &FrontierParams,
        seed: u64,
    ) -> Result<Box<dyn Policy>, AgentError> {
        match self {
            PolicyKind::Random => Ok(Box::new(RandomPolicy::new(robot, seed))),
            PolicyKind::Uniform => Ok(Box::new(crate::random::UniformPolicy::new(seed))),
            PolicyKind::Frontier => Ok(Box::new(FrontierPolicy::new(robot, frontier.clone()))),
            PolicyKind::Learned(path) => Ok(Box::new(crate::learned::LearnedPolicy::load(
                std::path::Path::new(path),
                seed,
            )?)),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn policy_names_parse_and_learned_errors_clearly() {
        assert_eq!(PolicyKind::parse("random").unwrap(), PolicyKind::Random);
        assert_eq!(PolicyKind::parse("frontier").unwrap(), PolicyKind::Frontier);
        let l = PolicyKind::parse("learned:models/ppo.bin").unwrap();
        assert_eq!(l, PolicyKind::Learned("models/ppo.bin".into()));
        assert_eq!(l.name(), "learned:models/ppo.bin");
        assert!(PolicyKind::parse("learned:").is_err());
        let e = PolicyKind::parse("greedy").unwrap_err().to_string();
        assert!(e.contains("greedy") && e.contains("frontier"), "{e}");
        let spec = RobotSpec {
            radius: 0.2,
            step_linear: 0.3,
            step_angular: 0.17,
        };
        let err = match l.build(spec, &FrontierParams::default(), 1) {
            Err(e) => e.to_string(),
            Ok(_) => panic!("a missing policy file must not load"),
        };
        assert!(err.contains("models/ppo.json"), "{err}");
    }
}
