//! Stage 5 (and 7), guard: clearance. Before shaping, while a mode moves the arm: after a contact
//! the step is capped at the escape speed, and any approach is scaled between the slow and stop
//! distances (projected out along the obstacle in end-effector mode with `clearance.slide`).
//! After shaping, in every mode: the braking shaper may carry a motion on, never past a stop
//! distance.

use super::{Commanded, Setup, StepContext};
use crate::core::clearance::{
    self, ApproachPolicy, Body, ClearanceReport, hold_stop_distance, limit_approach,
};
use crate::core::config::ClearanceConfig;
use crate::core::status::{Status, StatusCode};
use crate::core::switcher::Mode;

/// Whether clearance guards this cycle: when it is enabled, and always while in contact.
fn guarding(setup: &Setup, contact: bool) -> bool {
    setup.config.clearance.enabled || contact
}

/// Before shaping: the escape cap after a contact and the approach scaling, while moving.
pub fn approach(ctx: &mut StepContext<'_>, command: &Commanded, setup: &Setup) {
    let contact = ctx.contact;
    if !guarding(setup, contact) || ctx.mode == Mode::Hold {
        return;
    }
    let cl = &setup.config.clearance;
    if contact {
        clearance::cap_escape_speed(
            &mut ctx.dq,
            &setup.chain,
            command.kin.jacobian(),
            command.dt,
            cl.escape_speed,
            setup.config.shaping.cartesian_speed,
        );
    }
    let policy = policy(ctx, setup);
    let limit = limit_approach(&mut ctx.dq, command.report.near(), cl, policy);
    if let Some(pair) = limit.limited {
        let code = if limit.stopped {
            StatusCode::ClearanceStop
        } else {
            StatusCode::ClearanceNear
        };
        ctx.clearance = Some(Status::with_pair(code, Some(pair)));
    }
}

/// How an approach is taken out: in end-effector control along the obstacle (`Project`) with
/// `clearance.slide`, and always while in contact — inside an obstacle every way that does not go
/// deeper is a way out (up, and sideways towards its faces), not only the shortest; in
/// null-space control and in Hold the whole step scales (the flange must not move).
fn policy(ctx: &StepContext<'_>, setup: &Setup) -> ApproachPolicy {
    if ctx.mode == Mode::EndEffector && (setup.config.clearance.slide || ctx.contact) {
        ApproachPolicy::Project
    } else {
        ApproachPolicy::Scale
    }
}

/// After shaping: never past a stop distance, in any mode.
pub fn braking(ctx: &mut StepContext<'_>, command: &Commanded, setup: &Setup) {
    let cl = &setup.config.clearance;
    let policy = policy(ctx, setup);
    if guarding(setup, ctx.contact)
        && hold_stop_distance(&mut ctx.dq, command.report.near(), cl, policy)
        && ctx.clearance.is_none()
    {
        let pair = near_pair(&command.report, cl);
        ctx.clearance = Some(Status::with_pair(StatusCode::ClearanceStop, pair));
    }
}

/// The closest pair, when it is inside its slow distance.
pub fn near_pair(report: &ClearanceReport, config: &ClearanceConfig) -> Option<(Body, Body)> {
    report
        .closest
        .filter(|p| p.distance < config.thresholds(p.b).0)
        .map(|p| (p.a, p.b))
}

/// Whether a pair is at or inside its stop distance.
pub fn inside_stop_distance(report: &ClearanceReport, config: &ClearanceConfig) -> bool {
    report
        .near()
        .iter()
        .any(|p| p.distance <= config.thresholds(p.b).1)
}

#[cfg(test)]
mod tests {
    use super::super::testing;
    use super::*;
    use crate::core::MeasuredState;
    use crate::core::config::{ObstacleConfig, TeleopConfig};
    use selfmotion_kinematics::{Chain, JointVector};

    /// A core's setup and command at a pose, with a wall beside the flange whose closest
    /// distance to the arm is `gap` m (placed by a few secant steps along x).
    fn near_a_box(gap: f64) -> (Setup, Commanded) {
        let chain = Chain::iiwa7();
        let flange = chain
            .flange_pose(&testing::POSE)
            .unwrap()
            .translation
            .vector;
        let build = |x: f64| {
            let wall = ObstacleConfig::cuboid("wall", [0.1, 1.0, 1.0], [x, flange.y, flange.z]);
            let (setup, mut command) = testing::at_pose_among(TeleopConfig::default(), &[wall]);
            command.dt = 0.001;
            (setup, command)
        };
        let mut x = flange.x + 0.3 + gap;
        for _ in 0..8 {
            let (_, command) = build(x);
            let d = command.report.min_distance();
            if (d - gap).abs() < 1e-6 {
                break;
            }
            x += if d.is_finite() { gap - d } else { -0.2 };
        }
        build(x)
    }

    /// The joint step that moves the closest link straight towards its obstacle by `d` m.
    fn towards(command: &Commanded, d: f64) -> JointVector {
        let p = command.report.closest.unwrap();
        -p.gradient * (d / p.gradient.norm_squared())
    }

    #[test]
    fn far_from_everything_nothing_is_guarded() {
        let (setup, command) = near_a_box(1.0);
        let measured = MeasuredState::at_rest(&[0.0; 7]);
        let mut ctx = StepContext::new(None, &measured, 0.001);
        ctx.mode = Mode::EndEffector;
        ctx.dq[0] = 1e-4;
        approach(&mut ctx, &command, &setup);
        braking(&mut ctx, &command, &setup);
        assert_eq!(ctx.dq[0], 1e-4);
        assert!(ctx.clearance.is_none());
    }

    #[test]
    fn an_approach_inside_the_slow_distance_is_slowed_and_named() {
        let (setup, command) = near_a_box(0.03);
        let measured = MeasuredState::at_rest(&[0.0; 7]);
        let mut ctx = StepContext::new(None, &measured, 0.001);
        ctx.mode = Mode::NullSpace;
        ctx.dq = towards(&command, 1e-4);
        let before = ctx.dq.norm();
        approach(&mut ctx, &command, &setup);
        assert!(ctx.dq.norm() < before);
        let status = ctx.clearance.unwrap();
        assert_eq!(status.code, StatusCode::ClearanceNear);
        assert!(matches!(
            status.pair,
            Some((Body::Link(_), Body::Obstacle(0)))
        ));
    }

    #[test]
    fn in_hold_only_the_braking_guard_acts() {
        let (setup, command) = near_a_box(0.0105);
        let measured = MeasuredState::at_rest(&[0.0; 7]);
        let mut ctx = StepContext::new(None, &measured, 0.001);
        // A braking step that would cross the stop distance.
        ctx.dq = towards(&command, 0.002);
        approach(&mut ctx, &command, &setup);
        assert!(ctx.clearance.is_none(), "no approach scaling in Hold");
        braking(&mut ctx, &command, &setup);
        assert_eq!(ctx.clearance.unwrap().code, StatusCode::ClearanceStop);
        let p = command.report.closest.unwrap();
        let stop = setup.config.clearance.thresholds(p.b).1;
        assert!(p.distance + p.gradient.dot(&ctx.dq) >= stop - 1e-12);
    }

    #[test]
    fn the_pair_is_named_only_inside_its_slow_distance() {
        let (setup, command) = near_a_box(1.0);
        assert!(near_pair(&command.report, &setup.config.clearance).is_none());
        let (setup, command) = near_a_box(0.02);
        assert!(near_pair(&command.report, &setup.config.clearance).is_some());
        assert!(!inside_stop_distance(
            &command.report,
            &setup.config.clearance
        ));
    }
}
