//! The cycle's status, decided in one place by the precedence documented in
//! [the pipeline](super).

use super::{Commanded, Setup, StepContext, guard};
use crate::core::clearance::Body;
use crate::core::status::{Status, StatusCode};
use crate::core::switcher::Mode;

/// The status of the cycle in `ctx`, before the step is taken from `command`.
pub fn decide(ctx: &StepContext<'_>, command: &Commanded, setup: &Setup) -> Status {
    by_precedence(ctx, || {
        guard::near_pair(&command.report, &setup.config.clearance)
    })
}

/// The precedence itself; `pair` gives the pair a contact escape names (asked only then).
pub fn by_precedence(ctx: &StepContext<'_>, pair: impl FnOnce() -> Option<(Body, Body)>) -> Status {
    let mut status = ctx.hold.map_or(ctx.status, |h| h.status);
    if ctx.cartesian_limited && status.code == StatusCode::Ok {
        status = Status::of(StatusCode::CartesianSpeedLimited);
    }
    let overridable = matches!(
        status.code,
        StatusCode::Ok | StatusCode::CartesianSpeedLimited
    );
    if overridable && ctx.mode != Mode::Hold {
        if let Some(s) = ctx.clearance {
            status = s;
        } else if ctx.contact {
            status = Status::with_pair(StatusCode::ContactEscape, pair());
        }
    }
    status
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::core::MeasuredState;

    const PAIR: Option<(Body, Body)> = Some((Body::Link(6), Body::Floor));

    fn decided(f: impl FnOnce(&mut StepContext<'_>), contact: bool) -> StatusCode {
        let measured = MeasuredState::at_rest(&[0.0; 7]);
        let mut ctx = StepContext::new(None, &measured, 0.001);
        f(&mut ctx);
        ctx.contact = contact;
        by_precedence(&ctx, || PAIR).code
    }

    #[test]
    fn a_hold_outranks_everything_after_it() {
        let code = decided(
            |c| {
                c.hold(Status::of(StatusCode::Resynced), true);
                c.cartesian_limited = true;
                c.clearance = Some(Status::with_pair(StatusCode::ClearanceStop, PAIR));
            },
            true,
        );
        assert_eq!(code, StatusCode::Resynced);
    }

    #[test]
    fn the_controllers_halt_outranks_clearance() {
        let code = decided(
            |c| {
                c.mode = Mode::EndEffector;
                c.status = Status::at_joint(StatusCode::HaltJointLimit, 5);
                c.clearance = Some(Status::with_pair(StatusCode::ClearanceNear, PAIR));
            },
            false,
        );
        assert_eq!(code, StatusCode::HaltJointLimit);
    }

    #[test]
    fn while_moving_clearance_outranks_the_speed_limit_and_contact_escape_follows() {
        let moving = |c: &mut StepContext<'_>| {
            c.mode = Mode::NullSpace;
            c.cartesian_limited = true;
        };
        assert_eq!(decided(moving, false), StatusCode::CartesianSpeedLimited);
        assert_eq!(decided(moving, true), StatusCode::ContactEscape);
        let near = |c: &mut StepContext<'_>| {
            moving(c);
            c.clearance = Some(Status::with_pair(StatusCode::ClearanceNear, PAIR));
        };
        assert_eq!(decided(near, true), StatusCode::ClearanceNear);
    }

    #[test]
    fn in_hold_clearance_is_not_reported_but_the_speed_limit_is() {
        let code = decided(
            |c| {
                c.cartesian_limited = true;
                c.clearance = Some(Status::with_pair(StatusCode::ClearanceStop, PAIR));
            },
            true,
        );
        assert_eq!(code, StatusCode::CartesianSpeedLimited);
    }
}
