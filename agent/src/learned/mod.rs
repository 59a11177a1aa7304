//! The learned exploration agent: HouseExpo's gym environment, a small CNN policy and PPO.
//!
//! * [`obs`]: the heading-up observation crops.
//! * [`env`]: the environment (reward = newly observed share of the plan) and a parallel pool.
//! * [`net`]: the policy/value network.
//! * [`ppo`]: GAE, the clipped loss, the trainer with checkpoints and exact resume.
//! * [`policy`]: a trained policy behind the [`crate::Policy`] trait (`learned:PATH`).
pub mod env;
pub mod net;
pub mod obs;
pub mod policy;
pub mod ppo;

pub use env::{EnvConfig, EnvPool, ExploreEnv};
pub use net::{NetConfig, PolicyNet};
pub use obs::ObsConfig;
pub use policy::LearnedPolicy;
pub use ppo::{PolicyMeta, PpoConfig, PpoTrainer, UpdateLog, train_device};
