//! The PseudoSLAM rewrite: world, robot, laser, SLAM error models and observed-map building.

pub mod vlp16;
