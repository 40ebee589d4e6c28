//! Stage 8, clamp: the last safety net. The shaped step is clamped into the position limits and
//! taken; kinematics and clearance are computed at the new command (once per command). A cycle
//! that does not move forgets the shaper's velocity.

use super::{Commanded, Setup, StepContext};
use crate::core::limits::clamp_step;

/// Takes `ctx.dq` from the command, inside the limits.
pub fn run(ctx: &StepContext<'_>, command: &mut Commanded, setup: &Setup) {
    if ctx.dq.norm() > 0.0 {
        let next = clamp_step(&command.q, &ctx.dq, &setup.chain);
        command.shaper.taken(&(next - command.q), command.dt);
        command.q = next;
        command.refresh(&setup.chain);
    } else {
        command.shaper.reset();
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::core::MeasuredState;
    use crate::core::config::TeleopConfig;
    use selfmotion_kinematics::JointVector;

    #[test]
    fn a_step_past_a_limit_stops_at_it_and_the_kinematics_follow() {
        let (setup, mut command) = super::super::testing::at_pose(TeleopConfig::default());
        let chain = setup.chain.clone();
        command.dt = 0.001;
        let measured = MeasuredState::at_rest(&[0.0; 7]);
        let mut ctx = StepContext::new(None, &measured, 0.001);
        ctx.dq[0] = 10.0;
        run(&ctx, &mut command, &setup);
        let upper = chain.joints()[0].limits.upper;
        assert_eq!(command.q[0], upper);
        assert_eq!(command.shaper.velocity()[0], upper / 0.001);
        let fk = chain.flange_pose(&command.q.as_slice()[..7]).unwrap();
        assert_eq!(*command.kin.flange(), fk);
        // No motion: the shaper forgets its velocity.
        ctx.dq = JointVector::zeros();
        run(&ctx, &mut command, &setup);
        assert_eq!(*command.shaper.velocity(), JointVector::zeros());
    }
}
