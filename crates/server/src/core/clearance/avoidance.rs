//! The optional avoidance task: joint motion that moves links away from obstacles and the
//! floor, projected into the null space by the end-effector controller.

use selfmotion_kinematics::JointVector;

use super::{Body, Proximity};
use crate::core::config::ClearanceConfig;

/// The avoidance task's joint velocity (rad/s, before any projection): for every link near an
/// obstacle or the floor within `avoidance_distance`, the least joint motion that moves it away
/// at a speed growing linearly from 0 there to `avoidance_speed` at the stop distance.
pub fn avoidance_velocity(near: &[Proximity], config: &ClearanceConfig) -> JointVector {
    let mut v = JointVector::zeros();
    let reach = config.avoidance_distance;
    let stop = config.stop_distance;
    for p in near {
        if matches!(p.b, Body::Link(_)) || p.distance >= reach {
            continue;
        }
        let g2 = p.gradient.norm_squared();
        if g2 > 1e-12 {
            let speed = config.avoidance_speed * ((reach - p.distance) / (reach - stop)).min(1.0);
            v += p.gradient * (speed / g2);
        }
    }
    v
}
