//! The motion filter: a scan becomes a node only once the robot has moved or turned enough, or
//! enough time has passed, since the last node.
use ogm::Pose2;
use serde::{Deserialize, Serialize};

#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct MotionFilter {
    pub max_time_seconds: f64,
    pub max_distance_meters: f64,
    pub max_angle_radians: f64,
}

impl Default for MotionFilter {
    fn default() -> Self {
        MotionFilter {
            max_time_seconds: 5.0,
            max_distance_meters: 0.2,
            max_angle_radians: 1f64.to_radians(),
        }
    }
}

impl MotionFilter {
    /// Whether a scan at `time` with odometry `odom` is kept after the last node's.
    pub fn passes(&self, last_time: f64, last_odom: &Pose2, time: f64, odom: &Pose2) -> bool {
        let d = last_odom.inverse().compose(odom);
        !(time - last_time <= self.max_time_seconds
            && d.x.hypot(d.y) <= self.max_distance_meters
            && d.yaw.abs() <= self.max_angle_radians)
    }
}
