//! Stage 4, control: the mode's controller turns the hand into a joint step — the end-effector
//! controller (with the automatic posture task and the avoidance task in the null space of J,
//! both faded in after engaging) or the null-space controller turning the selected group.

use selfmotion_kinematics::JointVector;

use super::select::Selection;
use super::{Commanded, Setup, StepContext};
use crate::core::clearance::avoidance_velocity;
use crate::core::end_effector::Anchor;
use crate::core::end_effector::{self, Arm, Posture};
use crate::core::input::OperatorInput;
use crate::core::null_space;
use crate::core::shaping::HandFilter;
use crate::core::switcher::Mode;

/// The hands' tremor filters (`shaping.smoothing_hz`), restarted with every new anchor (a clutch).
#[derive(Debug, Clone, Copy, Default)]
pub struct Smoothing {
    right: HandFilter,
    left: HandFilter,
    anchor: Option<Anchor>,
}

impl Smoothing {
    /// The input with both hands low-passed at `hz` (unchanged when `hz` is 0), the filters
    /// restarted when `anchor` is not the one they ran with.
    fn apply(
        &mut self,
        mut input: OperatorInput,
        anchor: &Anchor,
        hz: f64,
        dt: f64,
    ) -> OperatorInput {
        if hz <= 0.0 {
            return input;
        }
        if self.anchor.as_ref() != Some(anchor) {
            self.right.reset();
            self.left.reset();
            self.anchor = Some(*anchor);
        }
        // An untracked hand's pose is not validated (nor used): it restarts its filter.
        for (filter, hand) in [
            (&mut self.right, &mut input.right),
            (&mut self.left, &mut input.left),
        ] {
            if hand.tracked {
                *hand = filter.filter(hand, hz, dt);
            } else {
                filter.reset();
            }
        }
        input
    }
}

/// Runs the controller of `ctx.mode` from the command, when select handed over an input.
pub fn run(
    ctx: &mut StepContext<'_>,
    input: Option<OperatorInput>,
    selection: &Selection,
    smoothing: &mut Smoothing,
    command: &Commanded,
    setup: &Setup,
) {
    let (Some(inp), Some(anchor)) = (input, selection.anchor) else {
        return;
    };
    let inp = smoothing.apply(inp, &anchor, setup.config.shaping.smoothing_hz, ctx.dt);
    let arm = Arm {
        chain: &setup.chain,
        kin: &command.kin,
        q: &command.q,
    };
    let config = &setup.config;
    let step = match ctx.mode {
        Mode::EndEffector => {
            let posture = secondary_tasks(setup, command, command.time - selection.engaged_at);
            ctx.posture_active = posture.is_some();
            end_effector::step(
                arm,
                &inp.right,
                &anchor,
                &config.end_effector,
                config.limit_policy,
                &setup.damping,
                posture.as_ref(),
                ctx.dt,
            )
        }
        Mode::NullSpace => {
            let (step, twist, direction) = null_space::step(
                arm,
                &inp.left,
                &anchor,
                inp.group.unwrap_or(0),
                &config.null_space,
                ctx.dt,
            );
            ctx.twist = twist;
            ctx.direction = direction;
            step
        }
        Mode::Hold => return,
    };
    ctx.status = step.status;
    ctx.target = Some(step.target);
    // A controller's step is finite by construction; should one not be, the arm holds.
    ctx.dq = if step.dq.iter().all(|v| v.is_finite()) {
        step.dq
    } else {
        JointVector::zeros()
    };
}

/// The automatic null-space tasks of end-effector mode `engaged` seconds after it engaged: the
/// posture task and the avoidance task, faded in over `posture.ramp` so the arm never jumps into
/// the null-space motion; `None` when neither is on (or avoidance has nothing to avoid).
pub fn secondary_tasks(setup: &Setup, command: &Commanded, engaged: f64) -> Option<Posture> {
    let fade = (engaged / setup.config.posture.ramp).clamp(0.0, 1.0);
    let mut posture = setup.posture.map(|p| Posture {
        limit_gain: p.limit_gain * fade,
        preferred_gain: p.preferred_gain * fade,
        ..p
    });
    let cl = &setup.config.clearance;
    if cl.avoidance {
        let away = avoidance_velocity(command.report.near(), cl) * fade;
        if away.norm() > 0.0 {
            posture.get_or_insert_with(Posture::default).extra = away;
        }
    }
    posture
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::core::MeasuredState;
    use crate::core::config::TeleopConfig;
    use crate::core::input::Hand;
    use crate::core::status::StatusCode;

    fn setup(config: TeleopConfig) -> (Setup, Commanded) {
        super::super::testing::at_pose(config)
    }

    #[test]
    fn the_posture_task_fades_in_over_its_ramp() {
        let mut config = TeleopConfig::default();
        config.posture.enabled = true;
        let (setup, command) = setup(config);
        let ramp = setup.config.posture.ramp;
        let gain = setup.posture.unwrap().limit_gain;
        let at = |t: f64| secondary_tasks(&setup, &command, t).unwrap().limit_gain;
        assert_eq!(at(0.0), 0.0);
        assert!((at(ramp / 2.0) - gain / 2.0).abs() < 1e-12);
        assert_eq!(at(2.0 * ramp), gain);
    }

    #[test]
    fn without_tasks_there_is_no_secondary_motion() {
        let (setup, command) = setup(TeleopConfig::default());
        assert!(secondary_tasks(&setup, &command, 10.0).is_none());
    }

    #[test]
    fn a_hand_moved_after_engaging_gives_a_step_towards_it() {
        let (setup, command) = setup(TeleopConfig::default());
        let measured = MeasuredState::at_rest(&[0.0; 7]);
        let hand = Hand::at([0.3, -0.2, 1.0], [0.0, 0.0, 0.0, 1.0], 1.0);
        let inp = OperatorInput {
            seq: 1,
            timestamp: 0.0,
            right: hand,
            left: Hand::ABSENT,
            group: None,
        };
        let mut selection = Selection::default();
        // A press edge engages: released first, then pressed.
        let released = OperatorInput {
            right: Hand::at([0.3, -0.2, 1.0], [0.0, 0.0, 0.0, 1.0], 0.0),
            ..inp
        };
        super::super::select::select_mode(&mut selection, &released, &command, &setup);
        super::super::select::select_mode(&mut selection, &inp, &command, &setup);
        let moved = OperatorInput {
            right: Hand::at([0.3, -0.2, 1.01], [0.0, 0.0, 0.0, 1.0], 1.0),
            ..inp
        };
        let mut ctx = StepContext::new(None, &measured, 0.001);
        ctx.mode = Mode::EndEffector;
        run(
            &mut ctx,
            Some(moved),
            &selection,
            &mut Smoothing::default(),
            &command,
            &setup,
        );
        assert_eq!(ctx.status.code, StatusCode::Ok);
        assert!(ctx.dq.norm() > 0.0);
        let target = ctx.target.unwrap().translation.vector;
        let flange = command.kin.flange().translation.vector;
        assert!((target.z - flange.z - 0.01).abs() < 1e-12);
    }
}
