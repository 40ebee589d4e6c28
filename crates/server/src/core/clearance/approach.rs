//! Approach scaling: a step slows between a pair's slow and stop distances and stops at the
//! stop distance, while motion away passes; the guard after shaping keeps the braking shaper
//! from carrying a pair past its stop distance.

use selfmotion_kinematics::JointVector;

use super::{Body, MAX_NEAR, Proximity, STOP_BAND};
use crate::core::config::ClearanceConfig;

impl ClearanceConfig {
    /// The slow and stop distances for a pair whose second body is `other` (a link of the arm
    /// uses the self distances).
    pub fn thresholds(&self, other: Body) -> (f64, f64) {
        match other {
            Body::Link(_) => (self.self_slow_distance, self.self_stop_distance),
            _ => (self.slow_distance, self.stop_distance),
        }
    }
}

/// What [`limit_approach`] did to a step.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct ApproachLimit {
    /// The pair whose approach was limited most (relative to the request), if any was.
    pub limited: Option<(Body, Body)>,
    /// Whether a pair at (or inside) the stop distance blocked an approach.
    pub stopped: bool,
}

/// How [`limit_approach`] takes out an approach.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ApproachPolicy {
    /// Remove only the approaching component along each pair's gradient (end-effector control
    /// with `clearance.slide`: the flange may slide along an obstacle).
    Project,
    /// Scale the whole step (the default; in null-space control it keeps the motion a
    /// self-motion, so the flange stays where it is).
    Scale,
}

/// Limits the joint step `dq` so that no pair in `near` approaches faster than its distance
/// allows: the approach rate a pair asks for is scaled by `(d − stop) / (slow − stop)` (0 at and
/// inside the stop distance, 1 at the slow distance; the distances of
/// [`ClearanceConfig::thresholds`]) and never brings it past the stop distance to first order. A
/// step that increases (or keeps) every distance passes unchanged.
///
/// ```
/// use selfmotion_kinematics::JointVector;
/// use selfmotion_server::core::clearance::{limit_approach, ApproachPolicy};
/// use selfmotion_server::core::config::ClearanceConfig;
/// let mut dq = JointVector::zeros();
/// dq[0] = 0.01;
/// // No pair near: nothing changes.
/// let limit = limit_approach(&mut dq, &[], &ClearanceConfig::default(), ApproachPolicy::Project);
/// assert_eq!(dq[0], 0.01);
/// assert!(limit.limited.is_none());
/// ```
pub fn limit_approach(
    dq: &mut JointVector,
    near: &[Proximity],
    config: &ClearanceConfig,
    policy: ApproachPolicy,
) -> ApproachLimit {
    let mut result = ApproachLimit::default();
    if near.is_empty() {
        return result;
    }
    // The approach each pair may make this step (≥ 0), from the request.
    let mut allowed = [0.0; MAX_NEAR];
    let mut worst = f64::INFINITY;
    for (k, p) in near.iter().enumerate() {
        let (slow, stop) = config.thresholds(p.b);
        let rate = p.gradient.dot(dq);
        let scale = ((p.distance - stop) / (slow - stop)).clamp(0.0, 1.0);
        allowed[k] = (scale * (-rate).max(0.0)).min((p.distance - stop).max(0.0));
        if rate < 0.0 {
            let ratio = allowed[k] / -rate;
            if ratio < 1.0 - 1e-12 && ratio < worst {
                worst = ratio;
                result.limited = Some((p.a, p.b));
                result.stopped = p.distance <= stop + STOP_BAND;
            }
        }
    }
    if result.limited.is_none() {
        return result;
    }
    if policy == ApproachPolicy::Project {
        // Take out the excess approach along each gradient; a few sweeps settle pairs that
        // share joints.
        for _ in 0..3 {
            for (k, p) in near.iter().enumerate() {
                let g2 = p.gradient.norm_squared();
                let rate = p.gradient.dot(dq);
                if g2 > 1e-18 && rate < -allowed[k] {
                    *dq += p.gradient * ((-allowed[k] - rate) / g2);
                }
            }
        }
    }
    // Whatever is left (or the whole step, for `Scale`): one factor for all joints.
    let mut factor: f64 = 1.0;
    for (k, p) in near.iter().enumerate() {
        let rate = p.gradient.dot(dq);
        if rate < -allowed[k] - 1e-15 {
            factor = factor.min(allowed[k] / -rate);
        }
    }
    if factor < 1.0 {
        *dq *= factor.max(0.0);
    }
    result
}

/// The last guard after command shaping: limits `dq` so that, to first order, no pair in `near`
/// ends closer than its stop distance, unless it moves away — by taking out only the approaching
/// component along each pair's gradient (`Project`, then scaling whatever is left) or by scaling
/// the whole step (`Scale`). Returns whether it changed the step.
pub fn hold_stop_distance(
    dq: &mut JointVector,
    near: &[Proximity],
    config: &ClearanceConfig,
    policy: ApproachPolicy,
) -> bool {
    let room = |p: &Proximity| (p.distance - config.thresholds(p.b).1).max(0.0);
    let mut changed = false;
    if policy == ApproachPolicy::Project {
        for _ in 0..3 {
            for p in near {
                let g2 = p.gradient.norm_squared();
                let rate = p.gradient.dot(dq);
                if g2 > 1e-18 && rate < -room(p) {
                    *dq += p.gradient * ((-room(p) - rate) / g2);
                    changed = true;
                }
            }
        }
    }
    let mut factor: f64 = 1.0;
    for p in near {
        let rate = p.gradient.dot(dq);
        if rate < 0.0 && -rate > room(p) {
            factor = factor.min(room(p) / -rate);
        }
    }
    if factor < 1.0 {
        *dq *= factor;
        changed = true;
    }
    changed
}
