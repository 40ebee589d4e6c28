//! Stage 6, shape: the step becomes one the robot can take — Cartesian speed, acceleration,
//! braking before the position limits and velocity ([`Shaper`](crate::core::shaping::Shaper)),
//! in every mode, so a hold decelerates instead of stepping to rest.

use super::{Commanded, Setup, StepContext};
use selfmotion_kinematics::JointVector;

/// Shapes `ctx.dq` from the command over the last valid period.
pub fn run(ctx: &mut StepContext<'_>, command: &mut Commanded, setup: &Setup) {
    let dt = command.dt;
    if !(dt.is_finite() && dt > 0.0) {
        // No valid period yet (a refused first period): hold exactly where the command is.
        ctx.dq = JointVector::zeros();
    } else if setup.config.shaping.enabled {
        let shaped = command.shaper.shape(
            &setup.chain,
            &setup.shaping,
            &command.q,
            command.kin.jacobian(),
            &mut ctx.dq,
            dt,
        );
        ctx.cartesian_limited = shaped.cartesian_limited;
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::core::MeasuredState;
    use crate::core::config::TeleopConfig;

    fn setup() -> (Setup, Commanded) {
        super::super::testing::at_pose(TeleopConfig::default())
    }

    #[test]
    fn before_any_valid_period_nothing_moves() {
        let (setup, mut command) = setup();
        let measured = MeasuredState::at_rest(&[0.0; 7]);
        let mut ctx = StepContext::new(None, &measured, f64::NAN);
        ctx.dq[0] = 1e-3;
        run(&mut ctx, &mut command, &setup);
        assert_eq!(ctx.dq, JointVector::zeros());
    }

    #[test]
    fn a_step_from_rest_is_limited_by_the_acceleration() {
        let (setup, mut command) = setup();
        command.dt = 0.001;
        let measured = MeasuredState::at_rest(&[0.0; 7]);
        let mut ctx = StepContext::new(None, &measured, 0.001);
        ctx.dq[0] = 1e-3;
        run(&mut ctx, &mut command, &setup);
        let a = setup.shaping.acceleration[0];
        assert!(
            ctx.dq[0] <= a * 1e-6 + 1e-15,
            "{} > {}",
            ctx.dq[0],
            a * 1e-6
        );
        assert!(ctx.dq[0] > 0.0);
    }

    #[test]
    fn a_fast_flange_is_reported_as_cartesian_limited() {
        let (setup, mut command) = setup();
        command.dt = 0.001;
        // Moving already at the joint's speed, so only the Cartesian limit bites.
        let measured = MeasuredState::at_rest(&[0.0; 7]);
        let mut ctx = StepContext::new(None, &measured, 0.001);
        ctx.dq[0] = 1.0 * 0.001;
        for _ in 0..2000 {
            let mut step = StepContext::new(None, &measured, 0.001);
            step.dq = ctx.dq;
            run(&mut step, &mut command, &setup);
            if step.cartesian_limited {
                return;
            }
        }
        panic!("a 1 rad/s turn of A1 never reached the flange speed limit");
    }
}
