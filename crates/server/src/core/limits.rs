//! Limit helpers of the controllers, pure and allocation-free: velocity scaling, the halt policy
//! (stop exactly on a joint limit) and the damped policy (damped least squares with joints locked
//! at their limits). Each is tested on its own in `tests/limits.rs`.

use nalgebra::Vector6;
use selfmotion_kinematics::{Chain, Damping, JacobianMatrix, JointVector, MAX_DOF};

use super::status::{Status, StatusCode};

/// Scales the whole step `dq` (taken over `dt` seconds) so that no joint exceeds its velocity
/// limit; the direction of the step is kept. Returns the scale applied (1 when none).
///
/// ```
/// use selfmotion_kinematics::{Chain, JointVector};
/// use selfmotion_server::core::limits::scale_to_velocity_limits;
/// let chain = Chain::iiwa7();
/// let mut dq = JointVector::zeros();
/// dq[0] = 1.0; // 1 rad in 1 ms: far beyond A1's 98 °/s
/// let s = scale_to_velocity_limits(&mut dq, &chain, 0.001);
/// assert!(s < 0.01 && (dq[0] - chain.joints()[0].limits.velocity * 0.001).abs() < 1e-15);
/// ```
pub fn scale_to_velocity_limits(dq: &mut JointVector, chain: &Chain, dt: f64) -> f64 {
    let mut scale = 1.0f64;
    for (i, joint) in chain.joints().iter().enumerate() {
        let max = joint.limits.velocity * dt;
        if dq[i].abs() > max {
            scale = scale.min(max / dq[i].abs());
        }
    }
    if scale < 1.0 {
        *dq *= scale;
    }
    scale
}

/// The halt policy: shortens the step `dq` from `q` so that the first joint to reach its limit
/// stops exactly on it; the status names that joint ([`StatusCode::HaltJointLimit`]), or is
/// [`Status::OK`] when the whole step fits.
pub fn halt_at_limits(dq: &mut JointVector, q: &JointVector, chain: &Chain) -> Status {
    let mut alpha = 1.0f64;
    let mut joint = None;
    for (i, j) in chain.joints().iter().enumerate() {
        let room = if dq[i] > 0.0 {
            j.limits.upper - q[i]
        } else if dq[i] < 0.0 {
            j.limits.lower - q[i]
        } else {
            continue;
        };
        let a = (room / dq[i]).max(0.0);
        if a < alpha {
            alpha = a;
            joint = Some(i as u8);
        }
    }
    match joint {
        Some(i) => {
            *dq *= alpha;
            Status::at_joint(StatusCode::HaltJointLimit, i)
        }
        None => Status::OK,
    }
}

/// `q + dq` with every joint clamped into its position limits (the last safety net).
pub fn clamp_step(q: &JointVector, dq: &JointVector, chain: &Chain) -> JointVector {
    let mut next = q + dq;
    for (i, j) in chain.joints().iter().enumerate() {
        next[i] = j.limits.clamp(next[i]);
    }
    next
}

/// The damped policy: damped least squares towards the task velocity `xdot` (over `dt`), with
/// every joint that would cross a limit locked at it and the rest re-solved. Status:
/// [`StatusCode::JointLimitActive`] naming the last locked joint, else
/// [`StatusCode::SingularityDamped`] when damping is active, else ok.
pub fn damped_step(
    chain: &Chain,
    q: &JointVector,
    j: &JacobianMatrix<6>,
    xdot: &Vector6<f64>,
    damping: &Damping,
    dt: f64,
) -> (JointVector, Status) {
    let n = chain.dof();
    let mut locked = [false; MAX_DOF];
    let mut fixed = JointVector::zeros();
    let mut status = Status::OK;
    let mut dq = JointVector::zeros();
    for _ in 0..=n {
        let mut m = *j.padded();
        for (i, _) in locked.iter().enumerate().filter(|(_, l)| **l) {
            m.column_mut(i).fill(0.0);
        }
        let jw = JacobianMatrix::from_padded(m, n);
        let residual = xdot * dt - j.apply(&fixed);
        let d = jw.decompose();
        if d.sigma_min() < damping.threshold && status.code == StatusCode::Ok {
            status = Status::of(StatusCode::SingularityDamped);
        }
        dq = fixed + d.damped_pseudo_inverse(&jw, damping).apply(&residual);
        scale_to_velocity_limits(&mut dq, chain, dt);
        let mut crossed = false;
        for i in 0..n {
            let limits = &chain.joints()[i].limits;
            let next = q[i] + dq[i];
            if !locked[i] && (next > limits.upper || next < limits.lower) {
                locked[i] = true;
                fixed[i] = limits.clamp(next) - q[i];
                crossed = true;
                status = Status::at_joint(StatusCode::JointLimitActive, i as u8);
            }
        }
        if !crossed {
            break;
        }
    }
    (dq, status)
}
