//! Stage 2, sync: the command meets the robot.
//!
//! - The first cycle (and the first after [`Teleop::reset`](crate::core::Teleop::reset)) starts
//!   the command where the robot is: its own setpoint when it reports one
//!   ([`MeasuredState::setpoint`]), else its measured joints — nothing was sent yet, so this is
//!   no step for the robot.
//! - The first healthy state after a backend fault (the robot or its link came back) starts
//!   again the same way: the robot holds its own setpoint, and the command continues from it.
//! - A requested re-sync (the loop stalled, the owner changed) and a measurement that left the
//!   tolerance are **shaped transitions**: the command goes from the last command sent to the
//!   robot's setpoint (or measured joints) within the velocity and acceleration limits, holding
//!   for a fresh clutch — never a step.
//! - At most one re-sync per clutch: a measurement that still disagrees with the command after
//!   one is a **fault** (`tracking_deviation`, naming the joint), not a new target. The command
//!   stays where it is until the operator presses a clutch again (a press edge), so a biased or
//!   sagging reading can never walk the arm.
//! - A new contact holds for a fresh clutch, and is over once the arm is out of the stop
//!   distance again.
//!
//! The tolerance is `resync.tolerance`, or `resync.impedance_tolerance` while the robot reports
//! a compliant (impedance) control mode ([`MeasuredState::compliant`]).

use selfmotion_kinematics::JointVector;

use super::admit::Admission;
use super::{Commanded, Setup, StepContext, guard};
use crate::core::MeasuredState;
use crate::core::status::{Status, StatusCode};

/// What the sync stage remembers between cycles.
#[derive(Debug, Clone, Copy, Default)]
pub struct SyncState {
    /// The command has been synced to the robot once.
    pub initialized: bool,
    /// A re-sync asked for from outside the core (the loop stalled, the owner changed).
    pub resync_request: Option<StatusCode>,
    /// The backend reported a fault; the next healthy state re-syncs.
    pub faulted: bool,
    /// A contact was detected and the arm has not yet backed out of the stop distance.
    pub contact: bool,
    /// A shaped transition under way: where the command goes, and the re-sync's reason.
    pub toward: Option<(JointVector, StatusCode)>,
    /// A re-sync happened since the operator last pressed a clutch (at most one per clutch).
    pub resynced: bool,
    /// The latched `tracking_deviation` fault: the joint and how far it was off, rad.
    pub deviation: Option<(u8, f64)>,
    /// While the fault is latched: both clutches were seen released since.
    pub released: bool,
}

impl SyncState {
    /// Forgets everything: the next cycle syncs again from the robot.
    pub fn reset(&mut self) {
        *self = SyncState::default();
    }
}

/// Syncs the command on the first cycle, re-syncs it when needed (shaped), latches a tracking
/// fault, and detects contacts.
pub fn run(
    ctx: &mut StepContext<'_>,
    state: &mut SyncState,
    admission: &Admission,
    command: &mut Commanded,
    setup: &Setup,
) {
    detect(ctx, state, admission, command, setup);
    ctx.contact = state.contact;
}

fn detect(
    ctx: &mut StepContext<'_>,
    state: &mut SyncState,
    admission: &Admission,
    command: &mut Commanded,
    setup: &Setup,
) {
    if ctx.held() {
        return;
    }
    if !state.initialized {
        command.sync_to_robot(&setup.chain, ctx.measured);
        state.initialized = true;
    }
    if let Some((joint, size)) = state.deviation {
        if !pressed_again(state, admission, setup) {
            ctx.hold(
                Status::at_joint(StatusCode::TrackingDeviation, joint),
                false,
            );
            ctx.deviation = Some((joint, size));
            return;
        }
        // The operator clutched again: one more re-sync may follow.
        state.deviation = None;
        state.resynced = false;
    }
    if let Some((target, reason)) = state.toward {
        if converge(ctx, command, &target, setup) {
            state.toward = None;
        } else {
            ctx.hold(Status::of(reason), true);
            return;
        }
    }
    if let Some(reason) = resync_reason(state, ctx, command, setup) {
        match reason {
            Reason::Recovered => {
                // The robot (or its link) came back: it holds its own setpoint.
                state.toward = None;
                command.sync_to_robot(&setup.chain, ctx.measured);
                state.resynced = true;
                ctx.hold(Status::of(StatusCode::Resynced), true);
            }
            Reason::Deviation(joint, size) if state.resynced => {
                state.deviation = Some((joint, size));
                state.released = false;
                ctx.deviation = Some((joint, size));
                ctx.hold(Status::at_joint(StatusCode::TrackingDeviation, joint), true);
            }
            Reason::Deviation(..) | Reason::Requested(_) => {
                let code = match reason {
                    Reason::Requested(code) => code,
                    _ => StatusCode::TrackingDeviation,
                };
                state.resynced = true;
                let target = robot_target(ctx.measured, &setup.chain);
                if converge(ctx, command, &target, setup) {
                    state.toward = None;
                } else {
                    state.toward = Some((target, code));
                }
                ctx.hold(Status::of(code), true);
            }
        }
        return;
    }
    contact(ctx, state, command, setup);
}

/// After select: a clutch that moves the arm allows one re-sync again.
pub fn clutched(state: &mut SyncState, moving: bool) {
    if moving {
        state.resynced = false;
    }
}

/// Why the command must meet the robot again this cycle.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Reason {
    /// Asked for from outside the core (`loop_stalled`, an owner change).
    Requested(StatusCode),
    /// The first healthy state after a backend fault.
    Recovered,
    /// A joint farther than the tolerance from the command: the joint and how far, rad.
    Deviation(u8, f64),
}

/// Why the command must meet the robot this cycle, if it must: a request, else (a fault marks
/// the state) the first healthy state after a fault, else the joint farthest beyond the
/// tolerance from the command.
pub fn resync_reason(
    state: &mut SyncState,
    ctx: &StepContext<'_>,
    command: &Commanded,
    setup: &Setup,
) -> Option<Reason> {
    let measured = ctx.measured;
    if let Some(reason) = state.resync_request.take() {
        Some(Reason::Requested(reason))
    } else if measured.backend_fault {
        state.faulted = true;
        None
    } else if std::mem::take(&mut state.faulted) {
        Some(Reason::Recovered)
    } else {
        let tolerance = tolerance(measured, setup);
        let (joint, size) = farthest(&measured.q, &command.q, setup.chain.dof());
        (size > tolerance).then_some(Reason::Deviation(joint, size))
    }
}

/// The tolerance between the measurement and the command, rad: the impedance band while the
/// robot says it is compliant.
pub fn tolerance(measured: &MeasuredState, setup: &Setup) -> f64 {
    let r = &setup.config.resync;
    if measured.compliant {
        r.impedance_tolerance
    } else {
        r.tolerance
    }
}

/// The joint where `a` and `b` differ most, and by how much (0-based, rad).
pub fn farthest(a: &JointVector, b: &JointVector, dof: usize) -> (u8, f64) {
    let mut best = (0u8, 0.0f64);
    for i in 0..dof {
        let d = (a[i] - b[i]).abs();
        if d > best.1 {
            best = (i as u8, d);
        }
    }
    best
}

/// Where a re-sync takes the command: the robot's own setpoint when it reports one, else its
/// measured joints; inside the limits.
pub fn robot_target(measured: &MeasuredState, chain: &selfmotion_kinematics::Chain) -> JointVector {
    let from = measured.setpoint.unwrap_or(measured.q);
    let mut q = JointVector::zeros();
    for i in 0..chain.dof() {
        q[i] = chain.joints()[i].limits.clamp(from[i]);
    }
    q
}

/// Sets this cycle's step toward `target` (a shaped transition: guard, shape and clamp still
/// limit it); whether the command is already there (within 1 µrad, at rest).
fn converge(
    ctx: &mut StepContext<'_>,
    command: &Commanded,
    target: &JointVector,
    setup: &Setup,
) -> bool {
    let dt = if command.dt > 0.0 { command.dt } else { ctx.dt };
    let v = command.shaper.velocity();
    let mut there = true;
    for i in 0..setup.chain.dof() {
        let e = target[i] - command.q[i];
        if e.abs() > 1e-6 || v[i].abs() > 1e-3 {
            there = false;
        }
        ctx.dq[i] = transition_step(
            e,
            setup
                .config
                .resync
                .speed
                .min(setup.chain.velocity_limits()[i]),
            setup.shaping.acceleration[i],
            setup.shaping.jerk[i],
            dt,
        );
    }
    if there {
        ctx.dq = JointVector::zeros();
    }
    there
}

/// One period's step of a transition that closes the gap `e` (rad) at no more than `speed`
/// (rad/s), braking at 0.8 × `acceleration` (rad/s²) within `jerk` (rad/s³, as the shaper limits
/// them) so it stops at the target instead of past it, the last part exponentially
/// ([`LANDING_GAIN`](crate::core::shaping::LANDING_GAIN)); never longer than the gap. Pure.
pub fn transition_step(e: f64, speed: f64, acceleration: f64, jerk: f64, dt: f64) -> f64 {
    if dt.is_nan() || dt <= 0.0 || e == 0.0 {
        return 0.0;
    }
    // The margin of 0.2 × the acceleration covers the shaper's lag behind the request.
    let braking = crate::core::shaping::braking_speed(e.abs(), 0.8 * acceleration, jerk, dt);
    let v = speed
        .min(braking)
        .min(crate::core::shaping::LANDING_GAIN * e.abs())
        .min(e.abs() / dt);
    v.copysign(e) * dt
}

/// While a tracking fault is latched: whether the operator released both clutches and then
/// pressed one (a press edge) since the fault.
fn pressed_again(state: &mut SyncState, admission: &Admission, setup: &Setup) -> bool {
    let Some(inp) = admission.last_input else {
        return false;
    };
    let c = &setup.config.clutch;
    let (r, l) = (inp.right.clutch_value(), inp.left.clutch_value());
    if r <= c.release && l <= c.release {
        state.released = true;
        return false;
    }
    state.released && (r >= c.engage || l >= c.engage)
}

/// A contact (reported by the backend, or the shapes touch at the command) holds and needs a
/// fresh clutch; it ends once nothing touches and every pair is out of its stop distance.
pub fn contact(
    ctx: &mut StepContext<'_>,
    state: &mut SyncState,
    command: &Commanded,
    setup: &Setup,
) {
    let cl = &setup.config.clearance;
    let touching = ctx.measured.collision || command.report.min_distance() <= 0.0;
    if touching && !state.contact {
        state.contact = true;
        let pair = guard::near_pair(&command.report, cl);
        ctx.hold(Status::with_pair(StatusCode::Collision, pair), true);
        return;
    }
    if state.contact && !touching && !guard::inside_stop_distance(&command.report, cl) {
        state.contact = false;
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::core::config::TeleopConfig;
    use crate::core::input::{Hand, OperatorInput};

    const Q: [f64; 7] = [0.0, 0.6, 0.0, -1.2, 0.0, 0.9, 0.0];

    fn setup() -> (Setup, Commanded) {
        super::super::testing::fresh(TeleopConfig::default())
    }

    fn synced() -> (Setup, Commanded, SyncState) {
        let (setup, mut command) = setup();
        command.sync_to_robot(&setup.chain, &MeasuredState::at_rest(&Q));
        command.dt = 0.001;
        let state = SyncState {
            initialized: true,
            ..SyncState::default()
        };
        (setup, command, state)
    }

    fn hands(trigger: f64) -> Admission {
        Admission {
            last_input: Some(OperatorInput {
                seq: 1,
                timestamp: 0.0,
                right: Hand::at([0.3, -0.2, 1.0], [0.0, 0.0, 0.0, 1.0], trigger),
                left: Hand::ABSENT,
                group: None,
            }),
            ..Admission::default()
        }
    }

    /// One cycle as the core runs it for a hold: sync, then shape and clamp (no operator).
    fn cycle(
        state: &mut SyncState,
        admission: &Admission,
        command: &mut Commanded,
        setup: &Setup,
        measured: &MeasuredState,
    ) -> Option<super::super::Hold> {
        let mut ctx = StepContext::new(None, measured, 0.001);
        run(&mut ctx, state, admission, command, setup);
        super::super::shape::run(&mut ctx, command, setup);
        super::super::clamp::run(&ctx, command, setup);
        ctx.hold
    }

    #[test]
    fn the_first_cycle_starts_from_the_measured_joints_without_holding() {
        let (setup, mut command) = setup();
        let measured = MeasuredState::at_rest(&Q);
        let mut state = SyncState::default();
        let mut ctx = StepContext::new(None, &measured, 0.001);
        run(
            &mut ctx,
            &mut state,
            &Admission::default(),
            &mut command,
            &setup,
        );
        assert!(!ctx.held());
        assert_eq!(command.q[3], -1.2);
    }

    #[test]
    fn the_first_cycle_starts_from_the_robots_own_setpoint_when_it_reports_one() {
        let (setup, mut command) = setup();
        let mut measured = MeasuredState::at_rest(&Q);
        let mut setpoint = measured.q;
        setpoint[1] += 0.03; // a compliant arm sags below its setpoint
        measured.setpoint = Some(setpoint);
        let mut state = SyncState::default();
        let mut ctx = StepContext::new(None, &measured, 0.001);
        run(
            &mut ctx,
            &mut state,
            &Admission::default(),
            &mut command,
            &setup,
        );
        assert_eq!(command.q[1], Q[1] + 0.03);
    }

    #[test]
    fn a_request_comes_first_then_a_fault_then_the_deviation() {
        let (setup, command, mut state) = synced();
        let mut measured = MeasuredState::at_rest(&Q);
        let ctx = StepContext::new(None, &measured, 0.001);
        assert_eq!(resync_reason(&mut state, &ctx, &command, &setup), None);
        state.resync_request = Some(StatusCode::LoopStalled);
        measured.backend_fault = true;
        let ctx = StepContext::new(None, &measured, 0.001);
        assert_eq!(
            resync_reason(&mut state, &ctx, &command, &setup),
            Some(Reason::Requested(StatusCode::LoopStalled))
        );
        assert!(!state.faulted, "the request took the cycle");
        assert_eq!(resync_reason(&mut state, &ctx, &command, &setup), None);
        assert!(state.faulted);
        measured.backend_fault = false;
        measured.q[1] += 1.0;
        let ctx = StepContext::new(None, &measured, 0.001);
        assert_eq!(
            resync_reason(&mut state, &ctx, &command, &setup),
            Some(Reason::Recovered),
            "the fault's re-sync before the deviation"
        );
        assert_eq!(
            resync_reason(&mut state, &ctx, &command, &setup),
            Some(Reason::Deviation(1, 1.0))
        );
    }

    #[test]
    fn a_requested_re_sync_is_a_shaped_transition_never_a_step() {
        let (setup, mut command, mut state) = synced();
        let mut measured = MeasuredState::at_rest(&Q);
        measured.q[1] -= 0.04; // inside the tolerance: a request takes the command there
        state.resync_request = Some(StatusCode::LoopStalled);
        let speed = setup.config.resync.speed;
        let (mut before, mut cycles) = (command.q, 0);
        loop {
            let hold = cycle(&mut state, &hands(0.0), &mut command, &setup, &measured);
            let step = (command.q - before).amax();
            assert!(step <= speed * 0.001 + 1e-12, "a step of {step} rad");
            before = command.q;
            cycles += 1;
            if hold.is_none() {
                break;
            }
            assert_eq!(hold.unwrap().status.code, StatusCode::LoopStalled);
            assert!(hold.unwrap().reclutch);
            assert!(cycles < 5000, "never arrived");
        }
        assert!(
            (command.q[1] - measured.q[1]).abs() < 1e-6,
            "{}",
            command.q[1]
        );
        assert!(
            cycles > 100,
            "0.04 rad at ≤ 0.25 rad/s takes > 0.16 s: {cycles} cycles"
        );
    }

    #[test]
    fn a_biased_reading_re_syncs_once_then_faults_and_never_walks_the_arm() {
        // The robot follows the command; its reading is 0.06 rad low on A2 (above the 0.05 rad
        // tolerance) and it reports no setpoint: before, every re-sync chased the reading.
        let (setup, mut command, mut state) = synced();
        let start = command.q;
        let mut fault = None;
        for _ in 0..20_000 {
            let mut measured = MeasuredState::at_rest(&[]);
            measured.q = command.q;
            measured.q[1] -= 0.06;
            if let Some(hold) = cycle(&mut state, &hands(0.0), &mut command, &setup, &measured)
                && hold.status.code == StatusCode::TrackingDeviation
                && state.deviation.is_some()
            {
                fault = state.deviation;
            }
        }
        let (joint, size) = fault.expect("a tracking fault");
        assert_eq!(joint, 1);
        assert!((size - 0.06).abs() < 1e-6, "{size}");
        // One re-sync moved the command by the bias once; nothing after.
        let walked = (command.q - start).amax();
        assert!(
            (walked - 0.06).abs() < 1e-6,
            "the command walked {walked} rad"
        );
    }

    #[test]
    fn with_the_robots_setpoint_a_biased_reading_faults_without_moving_at_all() {
        let (setup, mut command, mut state) = synced();
        let start = command.q;
        let mut measured = MeasuredState::at_rest(&Q);
        measured.setpoint = Some(command.q);
        measured.q[1] -= 0.06;
        for _ in 0..2000 {
            cycle(&mut state, &hands(0.0), &mut command, &setup, &measured);
        }
        assert_eq!(command.q, start);
        assert_eq!(state.deviation.map(|d| d.0), Some(1));
    }

    #[test]
    fn a_press_edge_clears_the_fault_for_one_more_re_sync() {
        let (setup, mut command, mut state) = synced();
        let mut measured = MeasuredState::at_rest(&Q);
        measured.setpoint = Some(command.q);
        measured.q[1] -= 0.06;
        state.resynced = true; // the one re-sync of this clutch is spent
        let held = cycle(&mut state, &hands(1.0), &mut command, &setup, &measured).unwrap();
        assert_eq!(
            held.status,
            Status::at_joint(StatusCode::TrackingDeviation, 1)
        );
        assert!(held.reclutch, "the fault drops the clutch");
        // Still held, then held again: no edge.
        for _ in 0..10 {
            cycle(&mut state, &hands(1.0), &mut command, &setup, &measured);
            assert!(state.deviation.is_some());
        }
        cycle(&mut state, &hands(0.0), &mut command, &setup, &measured);
        assert!(state.deviation.is_some() && state.released);
        // The press: the fault clears and the one re-sync follows at once (a no-op here, the
        // setpoint is the command), and it is still off: latched again.
        let again = cycle(&mut state, &hands(1.0), &mut command, &setup, &measured).unwrap();
        assert_eq!(again.status.code, StatusCode::TrackingDeviation);
        assert!(state.resynced);
    }

    #[test]
    fn a_compliant_robot_is_judged_by_the_impedance_band() {
        let (setup, command, mut state) = synced();
        let mut measured = MeasuredState::at_rest(&Q);
        measured.q[1] -= 0.1; // 0.05 < 0.1 < 0.2
        let ctx = StepContext::new(None, &measured, 0.001);
        assert!(matches!(
            resync_reason(&mut state, &ctx, &command, &setup),
            Some(Reason::Deviation(1, _))
        ));
        measured.compliant = true;
        let ctx = StepContext::new(None, &measured, 0.001);
        assert_eq!(resync_reason(&mut state, &ctx, &command, &setup), None);
    }

    #[test]
    fn a_transition_step_never_overshoots_and_never_exceeds_its_speed() {
        // Integrated as the shaper takes it: the acceleration limited on the way in, while the
        // step's own braking keeps the way out inside that limit, so it stops at the gap.
        for &(gap, speed, accel) in &[(0.06, 0.25, 10.0), (-1.0, 0.25, 10.0), (1e-7, 0.25, 1.0)] {
            let (mut x, mut v, dt) = (0.0f64, 0.0f64, 0.001);
            for _ in 0..20_000 {
                let step = transition_step(gap - x, speed, accel, f64::INFINITY, dt);
                assert!(step.abs() <= speed * dt + 1e-15);
                assert!(step.abs() <= (gap - x).abs() + 1e-15, "longer than the gap");
                let wanted = step / dt;
                let taken = wanted.clamp(v - accel * dt, v + accel * dt);
                let overshoot = (x + taken * dt - gap) * gap.signum();
                assert!(overshoot <= 1e-12, "past the target by {overshoot}");
                v = taken;
                x += taken * dt;
            }
            assert!((x - gap).abs() < 1e-9, "{x} vs {gap}");
        }
        assert_eq!(transition_step(0.1, 0.25, 10.0, 5000.0, 0.0), 0.0);
    }

    #[test]
    fn a_reported_contact_holds_once_for_a_fresh_clutch() {
        let (setup, mut command, mut state) = synced();
        let mut measured = MeasuredState::at_rest(&Q);
        measured.collision = true;
        let none = Admission::default();
        let mut ctx = StepContext::new(None, &measured, 0.001);
        run(&mut ctx, &mut state, &none, &mut command, &setup);
        let hold = ctx.hold.unwrap();
        assert_eq!(hold.status.code, StatusCode::Collision);
        assert!(hold.reclutch);
        // Still touching: no second hold, the contact stays.
        let mut ctx = StepContext::new(None, &measured, 0.001);
        run(&mut ctx, &mut state, &none, &mut command, &setup);
        assert!(!ctx.held());
        assert!(state.contact);
        // Clear of everything: the contact is over.
        measured.collision = false;
        let mut ctx = StepContext::new(None, &measured, 0.001);
        run(&mut ctx, &mut state, &none, &mut command, &setup);
        assert!(!state.contact);
    }
}
