//! Stage 3, select: whether the operator may move the arm this cycle, and in which mode. A hold
//! decided earlier releases the switcher (and asks for a fresh clutch when it says so); else the
//! hold reasons of the input — its refusal, a backend fault, no input yet, an input timeout —
//! come first; then the switcher turns the triggers into a mode, and a mode that engages (or a
//! new joint group) latches the hand and flange poses the controllers move from.

use super::{Commanded, Setup, StepContext};
use crate::core::end_effector::Anchor;
use crate::core::input::OperatorInput;
use crate::core::status::{Status, StatusCode};
use crate::core::switcher::{Mode, Switcher};

/// The switcher and what was latched when its mode engaged.
#[derive(Debug, Clone, Copy)]
pub struct Selection {
    /// Hold / EndEffector / NullSpace with both clutches.
    pub switcher: Switcher,
    /// The poses latched when the mode engaged (`None` in Hold).
    pub(crate) anchor: Option<Anchor>,
    /// The joint group the null-space mode engaged with.
    pub engaged_group: Option<usize>,
    /// When end-effector mode last engaged (core time), for the automatic task's fade-in.
    pub engaged_at: f64,
}

/// At the start nothing is engaged, and a trigger already held (a client that kept sending
/// through a restart) must be let go and pressed again: a press edge, for every client.
impl Default for Selection {
    fn default() -> Self {
        let mut switcher = Switcher::default();
        switcher.require_release();
        Selection {
            switcher,
            anchor: None,
            engaged_group: None,
            engaged_at: 0.0,
        }
    }
}

impl Selection {
    /// Back to Hold with no anchor, waiting for a press edge (a reset of the core).
    pub fn reset(&mut self) {
        *self = Selection::default();
    }

    /// Requires a fresh clutch (both triggers let go) before the arm moves again.
    pub fn require_reclutch(&mut self) {
        self.switcher.require_release();
        self.anchor = None;
    }

    /// Holds for this cycle; a trigger still held re-engages (and re-anchors) on the next valid
    /// input.
    pub fn hold(&mut self) {
        self.switcher.hold();
        self.anchor = None;
    }
}

/// Applies an earlier hold, or decides one from the input, or selects the mode; the accepted
/// input the controllers act on, when the arm may move.
pub fn run(
    ctx: &mut StepContext<'_>,
    selection: &mut Selection,
    admission: &super::admit::Admission,
    command: &Commanded,
    setup: &Setup,
) -> Option<OperatorInput> {
    if ctx.hold.is_none()
        && let Some(status) = hold_reason(ctx, admission, command.time, setup)
    {
        ctx.hold(status, needs_fresh_clutch(status.code));
    }
    if let Some(hold) = ctx.hold {
        if hold.reclutch {
            selection.require_reclutch();
        }
        selection.hold();
        return None;
    }
    let inp = admission.last_input?;
    ctx.mode = select_mode(selection, &inp, command, setup);
    if ctx.mode == Mode::Hold {
        ctx.status = hold_status(selection, &inp, setup, ctx.contact, command);
        return None;
    }
    Some(inp)
}

/// Whether a hold for `code` asks for a press edge before the arm moves again: every loss of
/// input (none yet, a timeout), a backend fault and a tracking glitch do; a refused message
/// (malformed, stale) does not, the previous valid one still stands.
pub fn needs_fresh_clutch(code: StatusCode) -> bool {
    matches!(
        code,
        StatusCode::NoInput
            | StatusCode::InputTimeout
            | StatusCode::BackendFault
            | StatusCode::InputHandJump
    )
}

/// Why the input cannot move the arm this cycle, if it cannot: its refusal, a backend fault, no
/// input yet, or none for longer than `input.timeout`.
pub fn hold_reason(
    ctx: &StepContext<'_>,
    admission: &super::admit::Admission,
    now: f64,
    setup: &Setup,
) -> Option<Status> {
    if let Some(code) = ctx.refusal {
        Some(Status::of(code))
    } else if ctx.measured.backend_fault {
        Some(Status::of(StatusCode::BackendFault))
    } else if admission.last_input.is_none() {
        Some(Status::of(StatusCode::NoInput))
    } else if now - admission.last_input_time > setup.config.input.timeout + 1e-9 {
        Some(Status::of(StatusCode::InputTimeout))
    } else {
        None
    }
}

/// Feeds the triggers to the switcher and (re-)latches the anchors when the mode or the group
/// changed; the mode, Hold when nothing is latched.
pub fn select_mode(
    selection: &mut Selection,
    inp: &OperatorInput,
    command: &Commanded,
    setup: &Setup,
) -> Mode {
    let config = &setup.config;
    let previous = selection.switcher.mode();
    let mode = selection.switcher.update(
        inp.right.clutch_value(),
        inp.left.clutch_value(),
        inp.group.is_some() && config.null_space.enabled,
        &config.clutch,
    );
    let regroup = mode == Mode::NullSpace && selection.engaged_group != inp.group;
    if mode == Mode::EndEffector && previous != Mode::EndEffector {
        selection.engaged_at = command.time;
    }
    if mode != previous || regroup || selection.anchor.is_none() {
        let flange = command.kin.flange();
        selection.anchor = match mode {
            Mode::EndEffector => Some(Anchor::latch(&inp.right, flange)),
            Mode::NullSpace => Some(Anchor::latch(&inp.left, flange)),
            Mode::Hold => None,
        };
        selection.engaged_group = if mode == Mode::NullSpace {
            inp.group
        } else {
            None
        };
    }
    if selection.anchor.is_some() {
        mode
    } else {
        Mode::Hold
    }
}

/// Hold's own status: a trigger still held after a re-sync or a contact waits for a fresh
/// clutch (`collision` while in contact, else `reclutch_required`); a left clutch without a
/// group asks for one; else `ok`.
fn hold_status(
    selection: &Selection,
    inp: &OperatorInput,
    setup: &Setup,
    contact: bool,
    command: &Commanded,
) -> Status {
    let release = setup.config.clutch.release;
    let waiting = selection.switcher.awaiting_release()
        && (inp.right.clutch_value() > release || inp.left.clutch_value() > release);
    if waiting && contact {
        let pair = super::guard::near_pair(&command.report, &setup.config.clearance);
        Status::with_pair(StatusCode::Collision, pair)
    } else if waiting {
        Status::of(StatusCode::ReclutchRequired)
    } else if selection.switcher.left_engaged() && inp.group.is_none() {
        Status::of(StatusCode::NoGroupSelected)
    } else {
        Status::OK
    }
}

#[cfg(test)]
mod tests {
    use super::super::admit::Admission;
    use super::*;
    use crate::core::MeasuredState;
    use crate::core::config::TeleopConfig;
    use crate::core::input::Hand;

    fn setup() -> (Setup, Commanded) {
        super::super::testing::at_pose(TeleopConfig::default())
    }

    fn input(right: f64, left: f64, group: Option<usize>) -> OperatorInput {
        OperatorInput {
            seq: 1,
            timestamp: 0.0,
            right: Hand::at([0.3, -0.2, 1.0], [0.0, 0.0, 0.0, 1.0], right),
            left: Hand::at([0.3, 0.2, 1.0], [0.0, 0.0, 0.0, 1.0], left),
            group,
        }
    }

    #[test]
    fn the_hold_reasons_come_in_their_order() {
        let (setup, _) = setup();
        let mut measured = MeasuredState::at_rest(&[0.0; 7]);
        measured.backend_fault = true;
        let mut ctx = StepContext::new(None, &measured, 0.001);
        ctx.refusal = Some(StatusCode::InputNonFinite);
        let mut admission = Admission::default();
        let reason = |ctx: &StepContext<'_>, a: &Admission, now| {
            hold_reason(ctx, a, now, &setup).map(|s| s.code)
        };
        assert_eq!(
            reason(&ctx, &admission, 0.0),
            Some(StatusCode::InputNonFinite)
        );
        ctx.refusal = None;
        assert_eq!(
            reason(&ctx, &admission, 0.0),
            Some(StatusCode::BackendFault)
        );
        measured.backend_fault = false;
        let ctx = StepContext::new(None, &measured, 0.001);
        assert_eq!(reason(&ctx, &admission, 0.0), Some(StatusCode::NoInput));
        admission.last_input = Some(input(0.0, 0.0, None));
        assert_eq!(reason(&ctx, &admission, 0.0), None);
        let late = setup.config.input.timeout + 0.01;
        assert_eq!(
            reason(&ctx, &admission, late),
            Some(StatusCode::InputTimeout)
        );
    }

    #[test]
    fn a_hold_that_asks_for_a_fresh_clutch_blocks_a_held_trigger() {
        let (setup, command) = setup();
        let measured = MeasuredState::at_rest(&[0.0; 7]);
        let mut selection = Selection::default();
        let mut admission = Admission {
            last_input: Some(input(1.0, 0.0, None)),
            ..Admission::default()
        };
        let mut ctx = StepContext::new(None, &measured, 0.001);
        ctx.hold(Status::of(StatusCode::Resynced), true);
        assert!(run(&mut ctx, &mut selection, &admission, &command, &setup,).is_none());
        let mut ctx = StepContext::new(None, &measured, 0.001);
        assert!(run(&mut ctx, &mut selection, &admission, &command, &setup,).is_none());
        assert_eq!(ctx.mode, Mode::Hold);
        assert_eq!(ctx.status.code, StatusCode::ReclutchRequired);
        // Let go, then press: end-effector mode, anchored.
        admission.last_input = Some(input(0.0, 0.0, None));
        let mut ctx = StepContext::new(None, &measured, 0.001);
        run(&mut ctx, &mut selection, &admission, &command, &setup);
        assert_eq!(ctx.status, Status::OK);
        admission.last_input = Some(input(1.0, 0.0, None));
        let mut ctx = StepContext::new(None, &measured, 0.001);
        assert!(run(&mut ctx, &mut selection, &admission, &command, &setup,).is_some());
        assert_eq!(ctx.mode, Mode::EndEffector);
        assert!(selection.anchor.is_some());
    }

    #[test]
    fn every_loss_of_input_and_a_fault_ask_for_a_press_edge_a_refused_message_does_not() {
        for code in [
            StatusCode::NoInput,
            StatusCode::InputTimeout,
            StatusCode::BackendFault,
            StatusCode::InputHandJump,
        ] {
            assert!(needs_fresh_clutch(code), "{code:?}");
        }
        for code in [StatusCode::InputStaleSequence, StatusCode::InputNonFinite] {
            assert!(!needs_fresh_clutch(code), "{code:?}");
        }
    }

    #[test]
    fn a_trigger_held_through_a_timeout_does_not_engage_again() {
        let (setup, command) = setup();
        let measured = MeasuredState::at_rest(&[0.0; 7]);
        let mut selection = Selection::default();
        let mut admission = Admission::default();
        let step = |admission: &Admission, now_late: bool, selection: &mut Selection| {
            let mut c = command.clone();
            if now_late {
                c.time = setup.config.input.timeout + 1.0;
            }
            let mut ctx = StepContext::new(None, &measured, 0.001);
            run(&mut ctx, selection, admission, &c, &setup);
            (
                ctx.mode,
                ctx.hold.map_or(ctx.status.code, |h| h.status.code),
            )
        };
        admission.last_input = Some(input(0.0, 0.0, None));
        step(&admission, false, &mut selection);
        admission.last_input = Some(input(1.0, 0.0, None));
        assert_eq!(step(&admission, false, &mut selection).0, Mode::EndEffector);
        // The input stops (the trigger was held): timeout, then the same held input again.
        assert_eq!(
            step(&admission, true, &mut selection).1,
            StatusCode::InputTimeout
        );
        assert_eq!(
            step(&admission, false, &mut selection),
            (Mode::Hold, StatusCode::ReclutchRequired)
        );
    }

    #[test]
    fn a_left_clutch_without_a_group_asks_for_one_and_a_new_group_re_anchors() {
        let (setup, command) = setup();
        let measured = MeasuredState::at_rest(&[0.0; 7]);
        let mut selection = Selection::default();
        // At the start a held trigger waits for a press edge.
        let mut admission = Admission {
            last_input: Some(input(0.0, 1.0, None)),
            ..Admission::default()
        };
        let mut ctx = StepContext::new(None, &measured, 0.001);
        run(&mut ctx, &mut selection, &admission, &command, &setup);
        assert_eq!(ctx.status.code, StatusCode::ReclutchRequired);
        admission.last_input = Some(input(0.0, 0.0, None));
        let mut ctx = StepContext::new(None, &measured, 0.001);
        run(&mut ctx, &mut selection, &admission, &command, &setup);
        admission.last_input = Some(input(0.0, 1.0, None));
        let mut ctx = StepContext::new(None, &measured, 0.001);
        run(&mut ctx, &mut selection, &admission, &command, &setup);
        assert_eq!(ctx.status.code, StatusCode::NoGroupSelected);
        admission.last_input = Some(input(0.0, 1.0, Some(0)));
        let mut ctx = StepContext::new(None, &measured, 0.001);
        run(&mut ctx, &mut selection, &admission, &command, &setup);
        assert_eq!(ctx.mode, Mode::NullSpace);
        assert_eq!(selection.engaged_group, Some(0));
        admission.last_input = Some(input(0.0, 1.0, Some(1)));
        let mut ctx = StepContext::new(None, &measured, 0.001);
        run(&mut ctx, &mut selection, &admission, &command, &setup);
        assert_eq!(selection.engaged_group, Some(1));
    }
}
