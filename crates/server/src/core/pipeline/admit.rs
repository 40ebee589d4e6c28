//! Stage 1, admit: the period, the measured state and the operator input, each checked before
//! anything uses it. A bad period or measured state holds the cycle; a refused input is kept in
//! the context for select (the cycle may still re-sync or see a contact first).

use super::{Commanded, Setup, StepContext};
use crate::core::MAX_PERIOD;
use crate::core::input::{Hand, OperatorInput};
use crate::core::status::{Status, StatusCode};

/// The input accepted so far.
#[derive(Debug, Clone, Copy, Default)]
pub struct Admission {
    /// Sequence number of the last accepted input.
    pub last_seq: Option<u64>,
    /// The last accepted input.
    pub last_input: Option<OperatorInput>,
    /// Core time it was accepted, s.
    pub last_input_time: f64,
    /// The tracked hands of the previous input received (accepted or not), for the jump check.
    pub last_hands: [Option<Hand>; 2],
    /// Where the hands of the accepted inputs were over the last [`SPEED_WINDOW`], for the
    /// hand-speed check.
    pub track: HandTrack,
}

/// How far back the hand-speed check looks, s.
pub const SPEED_WINDOW: f64 = 0.1;
/// What each hand-speed comparison allows beyond the speed, m: tracking noise, and inputs that
/// arrive bunched (a starved page or a jittery network delivers a few frames within one cycle,
/// so they look faster on the server's clock than the hand moved). A glitch still shows over
/// the longer spans of the window.
pub const SPEED_SLACK: f64 = 0.02;
/// Accepted inputs the hand-speed check remembers (the newest; at 1 kHz the window holds 100,
/// of which every fourth is kept).
const TRACK_LEN: usize = 32;
/// Least time between two remembered inputs, s.
const TRACK_SPACING: f64 = SPEED_WINDOW / TRACK_LEN as f64;

/// The hands of recent accepted inputs: core time and position per hand (`None` untracked).
#[derive(Debug, Clone, Copy)]
pub struct HandTrack {
    at: [f64; TRACK_LEN],
    hands: [[Option<[f64; 3]>; 2]; TRACK_LEN],
    len: usize,
    next: usize,
}

impl Default for HandTrack {
    fn default() -> Self {
        HandTrack {
            at: [0.0; TRACK_LEN],
            hands: [[None; 2]; TRACK_LEN],
            len: 0,
            next: 0,
        }
    }
}

impl HandTrack {
    /// Whether a tracked hand of `inp` at core time `now` would have moved faster than
    /// `max_speed` (m/s) from any remembered place within the window, beyond the slack.
    pub fn too_fast(&self, inp: &OperatorInput, now: f64, max_speed: f64) -> bool {
        let hands = [&inp.right, &inp.left];
        (0..self.len).any(|k| {
            let span = now - self.at[k];
            span > 0.0
                && span <= SPEED_WINDOW
                && (0..2).any(|h| match self.hands[k][h] {
                    Some(p) if hands[h].tracked && hands[h].is_finite() => {
                        // d − slack > v·span, compared squared (no square root per entry).
                        let q = hands[h].position;
                        let d2 =
                            (q[0] - p[0]).powi(2) + (q[1] - p[1]).powi(2) + (q[2] - p[2]).powi(2);
                        let reach = SPEED_SLACK + max_speed * span;
                        d2 > reach * reach
                    }
                    _ => false,
                })
        })
    }

    /// Remembers the hands of an accepted input at core time `now`: the newest entry is always
    /// the last accepted input, the ones before it at least `TRACK_SPACING` apart (the oldest
    /// overwritten).
    pub fn push(&mut self, inp: &OperatorInput, now: f64) {
        let newest = (self.next + TRACK_LEN - 1) % TRACK_LEN;
        let before = (self.next + TRACK_LEN - 2) % TRACK_LEN;
        let slot = if self.len >= 2 && now - self.at[before] < TRACK_SPACING {
            newest
        } else {
            let slot = self.next;
            self.next = (self.next + 1) % TRACK_LEN;
            self.len = (self.len + 1).min(TRACK_LEN);
            slot
        };
        self.at[slot] = now;
        self.hands[slot] = [
            inp.right.tracked.then_some(inp.right.position),
            inp.left.tracked.then_some(inp.left.position),
        ];
        // A hand that lost tracking comes back as a new start (as for the jump check).
        for (h, hand) in [&inp.right, &inp.left].into_iter().enumerate() {
            if !hand.tracked {
                for entry in &mut self.hands {
                    entry[h] = None;
                }
            }
        }
    }
}

impl Admission {
    /// Forgets every input (a reset of the core); the last acceptance time stays.
    pub fn reset(&mut self) {
        self.last_input = None;
        self.last_seq = None;
        self.last_hands = [None; 2];
        self.track = HandTrack::default();
    }
}

/// Checks the period and the measured state, then takes the cycle's input. A valid period
/// advances the core's clock.
pub fn run(
    ctx: &mut StepContext<'_>,
    admission: &mut Admission,
    command: &mut Commanded,
    setup: &Setup,
) {
    checks(ctx, admission, command, setup);
    ctx.input_seq = admission.last_seq;
}

fn checks(
    ctx: &mut StepContext<'_>,
    admission: &mut Admission,
    command: &mut Commanded,
    setup: &Setup,
) {
    let dt = ctx.dt;
    if !(dt.is_finite() && dt > 0.0 && dt <= MAX_PERIOD) {
        ctx.hold(Status::of(StatusCode::InvalidPeriod), false);
        return;
    }
    command.time += dt;
    command.dt = dt;
    let n = setup.chain.dof();
    let setpoint_bad = ctx
        .measured
        .setpoint
        .is_some_and(|sp| sp.iter().take(n).any(|v| !v.is_finite()));
    if setpoint_bad || ctx.measured.q.iter().take(n).any(|v| !v.is_finite()) {
        ctx.hold(Status::of(StatusCode::MeasuredStateInvalid), false);
        return;
    }
    if let Some(input) = ctx.input {
        ctx.refusal = admit_input(admission, input, setup, command.time);
    }
}

/// Takes an input at core time `now`: `None` when accepted (or a repeat), else the refusal.
pub fn admit_input(
    admission: &mut Admission,
    inp: &OperatorInput,
    setup: &Setup,
    now: f64,
) -> Option<StatusCode> {
    let config = &setup.config.input;
    let jump = hand_jump(&admission.last_hands, inp, config);
    admission.last_hands = [
        inp.right.tracked.then_some(inp.right),
        inp.left.tracked.then_some(inp.left),
    ];
    match admission.last_seq {
        Some(last) if inp.seq == last => None,
        Some(last) if inp.seq < last => Some(StatusCode::InputStaleSequence),
        _ => {
            let checked = inp
                .validate(setup.groups.len(), config.quaternion_tolerance)
                .and_then(|()| inp.check_workspace(config))
                .and(
                    if jump || admission.track.too_fast(inp, now, config.max_hand_speed) {
                        Err(StatusCode::InputHandJump)
                    } else {
                        Ok(())
                    },
                );
            match checked {
                Ok(()) => {
                    admission.track.push(inp, now);
                    admission.last_seq = Some(inp.seq);
                    admission.last_input = Some(*inp);
                    admission.last_input_time = now;
                    None
                }
                Err(code) => Some(code),
            }
        }
    }
}

/// Whether a tracked hand of `inp` moved or turned farther than allowed since `before` (the
/// previous input received, refused or not, so that a hand that really moved is accepted again
/// from its new place on).
pub fn hand_jump(
    before: &[Option<Hand>; 2],
    inp: &OperatorInput,
    config: &crate::core::config::InputConfig,
) -> bool {
    [(&inp.right, &before[0]), (&inp.left, &before[1])]
        .into_iter()
        .any(|(now, before)| match before {
            Some(b) if now.tracked && now.is_finite() && b.is_finite() => {
                (now.position_vector() - b.position_vector()).norm() > config.max_hand_jump
                    || now.rotation().angle_to(&b.rotation())
                        > config.max_hand_jump_deg.to_radians()
            }
            _ => false,
        })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::core::MeasuredState;
    use crate::core::config::{InputConfig, TeleopConfig};

    fn setup() -> (Setup, Commanded) {
        super::super::testing::fresh(TeleopConfig::default())
    }

    fn input(seq: u64, position: [f64; 3]) -> OperatorInput {
        OperatorInput {
            seq,
            timestamp: 0.0,
            right: Hand::at(position, [0.0, 0.0, 0.0, 1.0], 1.0),
            left: Hand::ABSENT,
            group: None,
        }
    }

    #[test]
    fn a_bad_period_holds_without_advancing_the_clock() {
        let (setup, mut command) = setup();
        let measured = MeasuredState::at_rest(&[0.0; 7]);
        for dt in [0.0, -0.001, f64::NAN, f64::INFINITY, 1.5] {
            let mut ctx = StepContext::new(None, &measured, dt);
            run(&mut ctx, &mut Admission::default(), &mut command, &setup);
            assert_eq!(ctx.hold.unwrap().status.code, StatusCode::InvalidPeriod);
            assert_eq!(command.time, 0.0);
        }
    }

    #[test]
    fn a_non_finite_measured_joint_holds_and_leaves_the_input_unread() {
        let (setup, mut command) = setup();
        let mut measured = MeasuredState::at_rest(&[0.0; 7]);
        measured.q[3] = f64::NAN;
        let mut admission = Admission::default();
        let inp = input(1, [0.3, -0.2, 1.0]);
        let mut ctx = StepContext::new(Some(&inp), &measured, 0.001);
        run(&mut ctx, &mut admission, &mut command, &setup);
        assert_eq!(
            ctx.hold.unwrap().status.code,
            StatusCode::MeasuredStateInvalid
        );
        assert_eq!(command.time, 0.001);
        assert!(admission.last_input.is_none());
    }

    #[test]
    fn a_repeat_is_ignored_and_an_older_sequence_refused() {
        let (setup, _) = setup();
        let mut admission = Admission::default();
        assert_eq!(
            admit_input(&mut admission, &input(5, [0.3, -0.2, 1.0]), &setup, 1.0),
            None
        );
        assert_eq!(admission.last_input_time, 1.0);
        assert_eq!(
            admit_input(&mut admission, &input(5, [0.3, -0.2, 1.0]), &setup, 2.0),
            None
        );
        assert_eq!(admission.last_input_time, 1.0, "a repeat renews nothing");
        assert_eq!(
            admit_input(&mut admission, &input(4, [0.3, -0.2, 1.0]), &setup, 3.0),
            Some(StatusCode::InputStaleSequence)
        );
    }

    #[test]
    fn a_jump_is_refused_and_the_hand_accepted_from_its_new_place_once_the_window_passed() {
        let (setup, _) = setup();
        let mut admission = Admission::default();
        admit_input(&mut admission, &input(1, [0.3, -0.2, 1.0]), &setup, 0.0);
        let far = [0.3, -0.2, 1.0 + 2.0 * InputConfig::default().max_hand_jump];
        assert_eq!(
            admit_input(&mut admission, &input(2, far), &setup, 0.001),
            Some(StatusCode::InputHandJump)
        );
        // Not a jump from the previous input any more, but 0.2 m in 2 ms is no hand.
        assert_eq!(
            admit_input(&mut admission, &input(3, far), &setup, 0.002),
            Some(StatusCode::InputHandJump)
        );
        assert_eq!(
            admit_input(&mut admission, &input(4, far), &setup, 0.2),
            None
        );
    }

    #[test]
    fn the_speed_check_keeps_the_last_input_and_spaced_ones_before_it() {
        let mut track = HandTrack::default();
        let at = |x: f64| input(1, [x, -0.2, 1.0]);
        for k in 0..1000 {
            track.push(&at(0.3 + 1e-3 * k as f64), k as f64 * 1e-3);
        }
        assert_eq!(track.len, TRACK_LEN);
        let newest = (track.next + TRACK_LEN - 1) % TRACK_LEN;
        assert_eq!(track.at[newest], 0.999, "the newest is the last input");
        // 1 m/s for a second: a hand; 3 cm off the last place within 1 ms: a glitch.
        assert!(!track.too_fast(&at(0.3 + 1.0), 1.0, 5.0));
        assert!(track.too_fast(&at(0.3 + 0.999 + 0.03), 1.0, 5.0));
    }
}
