//! The end-effector controller (thesis eq. 6–8): the clutched right hand's motion, relative to
//! where it was when the clutch engaged, moves the flange 1:1 by resolved-motion-rate control
//! (Δθ = J⁺ẋ·dt), under the halt or damped limit policy.

use nalgebra::{IsometryMatrix3, UnitQuaternion, Vector3, Vector6};
use selfmotion_kinematics::{
    Chain, Damping, JacobianMatrix, JointVector, KinematicsState, PseudoInverse,
};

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

/// The automatic task's joint velocity before projection: away from the limits (a cubic pull,
/// negligible mid-range) plus, optionally, towards a preferred posture (rad/s).
pub(crate) fn posture_velocity(chain: &Chain, q: &JointVector, posture: &Posture) -> JointVector {
    let mut v = JointVector::zeros();
    for (i, joint) in chain.joints().iter().enumerate() {
        let l = &joint.limits;
        if l.lower.is_finite() && l.upper.is_finite() {
            let mid = 0.5 * (l.upper + l.lower);
            let half = 0.5 * (l.upper - l.lower);
            let u = ((q[i] - mid) / half).clamp(-1.0, 1.0);
            // Linear centring (Drake's joint-centring term), three times stronger at a limit.
            v[i] -= posture.limit_gain * (u + 2.0 * u * u * u) * half;
        }
        if let Some(p) = &posture.preferred {
            v[i] += posture.preferred_gain * (p[i] - q[i]);
        }
    }
    v
}

/// The automatic task's step over `dt`: (I − J⁺J)·q̇₀, the part that does not move the flange,
/// scaled to the velocity the operator's step `primary` leaves free (the operator has priority).
fn posture_step(
    chain: &Chain,
    q: &JointVector,
    j: &JacobianMatrix<6>,
    pinv: &PseudoInverse<6>,
    posture: &Posture,
    primary: &JointVector,
    dt: f64,
) -> JointVector {
    let v0 = posture_velocity(chain, q, posture) + posture.extra;
    let null = (v0 - pinv.apply(&j.apply(&v0))) * dt;
    null * null_share(primary, &null, chain, dt)
}

/// The largest share s ∈ [0, 1] of the secondary step `null` that fits, with the primary step
/// `primary`, inside every joint's velocity limit.
fn null_share(primary: &JointVector, null: &JointVector, chain: &Chain, dt: f64) -> f64 {
    let mut s = 1.0f64;
    for (i, joint) in chain.joints().iter().enumerate() {
        let max = joint.limits.velocity * dt;
        let room = if null[i] > 0.0 {
            max - primary[i]
        } else if null[i] < 0.0 {
            -max - primary[i]
        } else {
            continue;
        };
        s = s.min((room / null[i]).max(0.0));
    }
    s
}

/// The automatic secondary task, in SI units (see [`PostureConfig`](super::config::PostureConfig));
/// the default is no task (all gains zero).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub(crate) struct Posture {
    pub limit_gain: f64,
    pub preferred: Option<JointVector>,
    pub preferred_gain: f64,
    /// Another secondary joint velocity, rad/s (the obstacle-avoidance task).
    pub extra: JointVector,
}

/// One end-effector step from the commanded joints of `arm`; with `posture`, the automatic
/// task is added in the null space of J (the flange motion is unchanged to first order).
#[allow(clippy::too_many_arguments)]
pub(crate) fn step(
    arm: Arm<'_>,
    hand: &Hand,
    anchor: &Anchor,
    config: &EndEffectorConfig,
    policy: LimitPolicy,
    damping: &Damping,
    posture: Option<&Posture>,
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
            let pinv = svd.pseudo_inverse(j);
            let mut dq = pinv.apply(&xdot) * dt;
            scale_to_velocity_limits(&mut dq, chain, dt);
            if let Some(p) = posture {
                dq += posture_step(chain, q, j, &pinv, p, &dq, dt);
            }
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
        LimitPolicy::Damped => {
            let (mut dq, status) = damped_step(chain, q, j, &xdot, damping, dt);
            if let Some(p) = posture {
                let combined = dq + posture_step(chain, q, j, &svd.pseudo_inverse(j), p, &dq, dt);
                // The task never pushes a joint past its limit: without room, it is left out.
                let mut probe = combined;
                if halt_at_limits(&mut probe, q, chain).code == StatusCode::Ok {
                    dq = combined;
                }
            }
            (dq, status)
        }
    };
    Step { dq, status, target }
}
