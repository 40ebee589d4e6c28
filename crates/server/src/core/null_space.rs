//! The null-space controller (thesis eq. 10–14): with the flange position latched, the clutched
//! left hand's twist about its x axis turns the selected joint group (a self-motion in the null
//! space of the 3 × n position Jacobian), J_p⁺K·e correcting the flange drift.

use nalgebra::{IsometryMatrix3, SVector, UnitQuaternion};
use selfmotion_kinematics::Damping;

use super::config::{NullSpaceConfig, TwistMode};
use super::end_effector::{Anchor, Arm, Step};
use super::input::Hand;
use super::limits::{halt_at_limits, scale_to_velocity_limits};

/// Null-space speed factor from the twist: 0 inside the deadband, ±1 (discrete, the thesis' k)
/// or a linear ramp to ±1 at `twist_full_deg` (proportional).
pub(crate) fn direction(twist: f64, config: &NullSpaceConfig) -> f64 {
    let deadband = config.twist_deadband_deg.to_radians();
    if twist.abs() <= deadband {
        return 0.0;
    }
    match config.twist_mode {
        TwistMode::Discrete => twist.signum(),
        TwistMode::Proportional => {
            let full = config.twist_full_deg.to_radians();
            twist.signum() * ((twist.abs() - deadband) / (full - deadband)).min(1.0)
        }
    }
}

/// One null-space step: returns the step, the twist (rad) and the speed factor.
pub(crate) fn step(
    arm: Arm<'_>,
    hand: &Hand,
    anchor: &Anchor,
    group: usize,
    config: &NullSpaceConfig,
    dt: f64,
) -> (Step, f64, f64) {
    let Arm { chain, kin, q } = arm;
    let flange = kin.flange();
    let error = anchor.flange_position - flange.translation.vector;
    let twist = twist_about_x(&(anchor.hand_rotation.inverse() * hand.rotation()));
    let direction = direction(twist, config);
    let jp = kin.position_jacobian();
    let svd = kin.position_svd();
    let pinv = if svd.sigma_min() < config.singular_threshold {
        svd.damped_pseudo_inverse(
            jp,
            &Damping {
                threshold: config.singular_threshold,
                lambda_max: config.singular_threshold,
            },
        )
    } else {
        svd.pseudo_inverse(jp)
    };
    let v = kin
        .group_vectors()
        .get(group)
        .filter(|g| g.available)
        .map(|g| g.vector)
        .unwrap_or_default();
    let correction: SVector<f64, 3> = error * config.position_gain;
    let mut dq = (pinv.apply(&correction) + v * (direction * config.speed)) * dt;
    scale_to_velocity_limits(&mut dq, chain, dt);
    let status = halt_at_limits(&mut dq, q, chain);
    let target = IsometryMatrix3::from_parts(anchor.flange_position.into(), flange.rotation);
    (Step { dq, status, target }, twist, direction)
}

/// Rotation angle about the body x axis of `q` (swing–twist decomposition), in (−π, π].
///
/// ```
/// use nalgebra::{UnitQuaternion, Vector3};
/// let q = UnitQuaternion::from_axis_angle(&Vector3::x_axis(), 0.7);
/// assert!((selfmotion_server::twist_about_x(&q) - 0.7).abs() < 1e-12);
/// ```
pub fn twist_about_x(q: &UnitQuaternion<f64>) -> f64 {
    let mut angle = 2.0 * q.i.atan2(q.w);
    if angle > std::f64::consts::PI {
        angle -= 2.0 * std::f64::consts::PI;
    } else if angle <= -std::f64::consts::PI {
        angle += 2.0 * std::f64::consts::PI;
    }
    angle
}
