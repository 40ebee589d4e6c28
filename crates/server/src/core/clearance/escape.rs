//! After a contact: the escape motion's speed cap.

use selfmotion_kinematics::{Chain, JointVector};

/// After a contact: scales `dq` (a step over `dt`) so that no joint moves faster than `factor`
/// of its velocity limit and the flange no faster than `factor · cartesian_speed`.
pub fn cap_escape_speed(
    dq: &mut JointVector,
    chain: &Chain,
    jacobian: &selfmotion_kinematics::Jacobian,
    dt: f64,
    factor: f64,
    cartesian_speed: f64,
) {
    // The joint limits at `factor` of their speed are those of a period `factor · dt`.
    crate::core::limits::scale_to_velocity_limits(dq, chain, factor * dt);
    let linear = jacobian.apply(dq).fixed_rows::<3>(0).norm();
    let max = factor * cartesian_speed * dt;
    if linear > max {
        *dq *= max / linear;
    }
}
