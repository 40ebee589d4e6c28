//! Stage 9, monitor: the operator's feedback at the new command (bars, colours, haptic pulses,
//! the clearance indicator) and the cycle's output.

use super::{Commanded, Setup, StepContext};
use crate::core::TeleopOutput;
use crate::core::clearance::{ClearanceReport, STOP_BAND};
use crate::core::config::ClearanceConfig;
use crate::core::monitor::{ClearanceState, Feedback, Monitor};
use crate::core::status::{Status, StatusCode};
use crate::core::switcher::Mode;

/// The feedback and the output of the cycle in `ctx`, which ended with `status`.
pub fn run(
    ctx: &StepContext<'_>,
    status: Status,
    monitor: &mut Monitor,
    command: &Commanded,
    setup: &Setup,
) -> TeleopOutput {
    let config = &setup.config;
    let mut feedback = monitor.evaluate(
        &setup.chain,
        &command.kin,
        &config.monitor,
        (
            config.end_effector.singular_threshold,
            config.null_space.singular_threshold,
        ),
        ctx.mode,
        status,
    );
    let state = clearance_state(&command.report, &config.clearance, ctx.contact);
    monitor.clearance(
        &mut feedback,
        &config.monitor,
        state,
        command.report.closest,
        ctx.mode,
    );
    TeleopOutput {
        q_cmd: command.q,
        mode: ctx.mode,
        status,
        flange: *command.kin.flange(),
        target: ctx.target,
        twist: ctx.twist,
        direction: ctx.direction,
        feedback,
        time: command.time,
        input_seq: ctx.input_seq,
        posture_active: ctx.posture_active,
        deviation: ctx.deviation.map(|(_, size)| size),
    }
}

/// The output before any cycle ran: Hold at the command, status `no_input`, empty feedback.
pub fn idle(command: &Commanded, setup: &Setup, input_seq: Option<u64>) -> TeleopOutput {
    TeleopOutput {
        q_cmd: command.q,
        mode: Mode::Hold,
        status: Status::of(StatusCode::NoInput),
        flange: *command.kin.flange(),
        target: None,
        twist: 0.0,
        direction: 0.0,
        feedback: Feedback::empty(setup.chain.dof(), setup.groups.len()),
        time: command.time,
        input_seq,
        posture_active: false,
        deviation: None,
    }
}

/// The worst pair's state, for the indicator.
pub fn clearance_state(
    report: &ClearanceReport,
    config: &ClearanceConfig,
    contact: bool,
) -> ClearanceState {
    if contact {
        return ClearanceState::Contact;
    }
    let mut state = ClearanceState::Clear;
    for p in report.near() {
        let (slow, stop) = config.thresholds(p.b);
        // A pair stopped at its stop distance sits a fraction of a millimetre above it.
        if p.distance <= stop + STOP_BAND {
            return ClearanceState::Stopped;
        }
        if p.distance < slow {
            state = ClearanceState::Near;
        }
    }
    state
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::core::clearance::{Body, Proximity};
    use selfmotion_kinematics::JointVector;

    fn report_at(distances: &[f64]) -> ClearanceReport {
        let mut report = ClearanceReport::EMPTY;
        for (k, d) in distances.iter().enumerate() {
            report.push_near(Proximity {
                a: Body::Link(k as u8),
                b: Body::Floor,
                distance: *d,
                point_a: nalgebra::Vector3::zeros(),
                point_b: nalgebra::Vector3::zeros(),
                normal: nalgebra::Vector3::z(),
                gradient: JointVector::zeros(),
            });
        }
        report
    }

    #[test]
    fn the_indicator_shows_the_worst_pair() {
        let c = ClearanceConfig::default();
        let (slow, stop) = (c.slow_distance, c.stop_distance);
        assert_eq!(
            clearance_state(&report_at(&[]), &c, false),
            ClearanceState::Clear
        );
        assert_eq!(
            clearance_state(&report_at(&[slow + 0.01, (slow + stop) / 2.0]), &c, false),
            ClearanceState::Near
        );
        assert_eq!(
            clearance_state(
                &report_at(&[slow - 0.001, stop + STOP_BAND / 2.0]),
                &c,
                false
            ),
            ClearanceState::Stopped
        );
        assert_eq!(
            clearance_state(&report_at(&[1.0]), &c, true),
            ClearanceState::Contact
        );
    }
}
