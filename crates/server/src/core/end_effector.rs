//! The end-effector controller (thesis eq. 6–8): the clutched right hand's motion, relative to
//! where it was when the clutch engaged, moves the flange 1:1 by resolved-motion-rate control
//! (Δθ = J⁺ẋ·dt), under the halt or damped limit policy.

use nalgebra::{IsometryMatrix3, UnitQuaternion, Vector3, Vector6};
use selfmotion_kinematics::{Chain, Damping, JointVector, KinematicsState};

use super::config::{EndEffectorConfig, LimitPolicy};
use super::input::Hand;
use super::limits::{clamp_step, damped_step, halt_at_limits, scale_to_velocity_limits};
use super::status::{Status, StatusCode};

/// Poses latched when a mode engages (the clutch).
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct Anchor {
    pub hand_position: Vector3<f64>,
    pub hand_rotation: UnitQuaternion<f64>,
    pub flange_position: Vector3<f64>,
    pub flange_rotation: UnitQuaternion<f64>,
}

impl Anchor {
    pub fn latch(hand: &Hand, flange: &IsometryMatrix3<f64>) -> Self {
        Anchor {
            hand_position: hand.position_vector(),
            hand_rotation: hand.rotation(),
            flange_position: flange.translation.vector,
            flange_rotation: UnitQuaternion::from_rotation_matrix(&flange.rotation),
        }
    }
}

/// The arm a controller steps from: the model, the commanded joints and the kinematics there.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Arm<'a> {
    pub chain: &'a Chain,
    pub kin: &'a KinematicsState,
    pub q: &'a JointVector,
}

/// A controller's proposal for one cycle.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct Step {
    pub dq: JointVector,
    pub status: Status,
    pub target: IsometryMatrix3<f64>,
}

/// The flange target the hand asks for: the anchor's flange moved by the hand's displacement and
/// rotated by the hand's rotation since the clutch engaged.
pub(crate) fn target(hand: &Hand, anchor: &Anchor) -> (Vector3<f64>, UnitQuaternion<f64>) {
    let position = anchor.flange_position + (hand.position_vector() - anchor.hand_position);
    let rotation = hand.rotation() * anchor.hand_rotation.inverse() * anchor.flange_rotation;
    (position, rotation)
}

/// The task velocity towards the target pose from `flange`: gains × (position error, log-map
/// orientation error).
pub(crate) fn task_velocity(
    (position, rotation): (Vector3<f64>, UnitQuaternion<f64>),
    flange: &IsometryMatrix3<f64>,
    config: &EndEffectorConfig,
) -> Vector6<f64> {
    let current = UnitQuaternion::from_rotation_matrix(&flange.rotation);
    let position_error = position - flange.translation.vector;
    let orientation_error = (rotation * current.inverse()).scaled_axis();
    let mut xdot = Vector6::zeros();
    xdot.fixed_rows_mut::<3>(0)
        .copy_from(&(position_error * config.position_gain));
    xdot.fixed_rows_mut::<3>(3)
        .copy_from(&(orientation_error * config.orientation_gain));
    xdot
}

/// One end-effector step from the commanded joints of `arm`.
pub(crate) fn step(
    arm: Arm<'_>,
    hand: &Hand,
    anchor: &Anchor,
    config: &EndEffectorConfig,
    policy: LimitPolicy,
    damping: &Damping,
    dt: f64,
) -> Step {
    let wanted = target(hand, anchor);
    let xdot = task_velocity(wanted, arm.kin.flange(), config);
    let target = IsometryMatrix3::from_parts(wanted.0.into(), wanted.1.to_rotation_matrix());
    let Arm { chain, kin, q } = arm;
    let j = kin.jacobian();
    let svd = kin.svd();
    let (dq, status) = match policy {
        LimitPolicy::Halt => {
            let mut dq = svd.pseudo_inverse(j).apply(&xdot) * dt;
            scale_to_velocity_limits(&mut dq, chain, dt);
            let mut status = halt_at_limits(&mut dq, q, chain);
            let threshold = config.singular_threshold;
            // A single step changes σ_min by far less than the threshold, so the exact look-ahead
            // is only needed near the singular zone (a position-controlled arm moves ≤ a few mrad a cycle).
            if svd.sigma_min() < 2.0 * threshold && dq.norm() > 0.0 {
                let next = clamp_step(q, &dq, chain);
                let n = chain.dof();
                let sigma_next = chain
                    .jacobian(&next.as_slice()[..n])
                    .map(|jn| jn.decompose().sigma_min())
                    .unwrap_or(0.0);
                if sigma_next < threshold && sigma_next <= svd.sigma_min() {
                    dq = JointVector::zeros();
                    status = Status::of(StatusCode::HaltSingularity);
                }
            }
            (dq, status)
        }
        LimitPolicy::Damped => damped_step(chain, q, j, &xdot, damping, dt),
    };
    Step { dq, status, target }
}
