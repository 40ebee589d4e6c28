//! The command stream a real robot gets (issue: commands a real robot can take). Each test is a
//! finding that was seen and must not come back; the property test covers random input streams
//! with random clock jumps. All in-process through `Cycle` and the `Pacer` with a clock the
//! test moves; the real-binary cases (SIGSTOP, signals, disk full, probe) are in `serve.rs`.
#![allow(clippy::needless_range_loop)] // index-heavy joint checks read best with indices

mod common;

use common::{DT, LEVEL, Q0};
use proptest::prelude::*;
use selfmotion_kinematics::{Chain, JointVector};
use selfmotion_server::robot::{Backend, BackendError, KinematicBackend};
use selfmotion_server::wire::{HandMsg, OperatorInputMsg};
use selfmotion_server::{
    Cycle, CycleReport, CycleStats, Hand, MeasuredState, Mode, OperatorInput, Pacer, StatusCode,
    Teleop, TeleopConfig,
};

const ACCELERATION: f64 = 10.0; // the default shaping.acceleration

fn cycle() -> Cycle {
    let chain = Chain::iiwa7();
    Cycle::new(
        Teleop::new(chain.clone(), TeleopConfig::default()).unwrap(),
        Box::new(KinematicBackend::new(&chain, &Q0)),
    )
}

fn msg(client: u64, seq: u64, position: [f64; 3], trigger: f64) -> OperatorInputMsg {
    let input = OperatorInput {
        seq,
        timestamp: seq as f64 * DT,
        right: Hand::at(position, LEVEL, trigger),
        left: Hand::ABSENT,
        group: None,
    };
    OperatorInputMsg::from_input(&input, client)
}

/// Runs one cycle at `now` (the pacer turns it into dt) with `inputs`.
fn run(c: &mut Cycle, pacer: &mut Pacer, now: f64, inputs: &[OperatorInputMsg]) -> CycleReport {
    let tick = pacer.tick(now);
    c.run(inputs, tick, CycleStats::default(), &mut ()).clone()
}

/// Checks one command against the previous on the wall clock: inside the position limits; no
/// joint faster than its velocity limit, neither over the gap nor within one command (a robot
/// clocked at the period sees each command for a period); and between on-time commands no
/// joint's velocity changing faster than the acceleration limit. (A late command follows a gap
/// in which the robot got nothing new; the shaper keeps it to one period's motion.)
struct WallClock {
    chain: Chain,
    q: Option<JointVector>,
    v: JointVector,
    t: f64,
}

impl WallClock {
    fn new() -> Self {
        WallClock {
            chain: Chain::iiwa7(),
            q: None,
            v: JointVector::zeros(),
            t: 0.0,
        }
    }

    fn check(&mut self, t: f64, q: &JointVector, period: f64) -> Result<(), String> {
        for (i, j) in self.chain.joints().iter().enumerate() {
            if q[i] < j.limits.lower - 1e-12 || q[i] > j.limits.upper + 1e-12 {
                return Err(format!("joint {i} outside its limits: {}", q[i]));
            }
        }
        if let Some(prev) = self.q {
            let gap = t - self.t;
            // A robot clocked at the period sees each command for at least one period.
            let step = gap.min(period).max(1e-12);
            for (i, j) in self.chain.joints().iter().enumerate() {
                let dq = q[i] - prev[i];
                if dq.abs() > j.limits.velocity * gap.max(step) * (1.0 + 1e-9) + 1e-12 {
                    return Err(format!("joint {i} moved {dq} rad in {gap} s"));
                }
                if dq.abs() > j.limits.velocity * period * (1.0 + 1e-9) + 1e-12 {
                    return Err(format!("joint {i} stepped {dq} rad in one command"));
                }
                let v = dq / step;
                let accel = (v - self.v[i]) / step;
                let on_time = gap <= period * 1.5;
                if on_time && accel.abs() > ACCELERATION * (1.0 + 1e-6) + 1e-6 {
                    return Err(format!(
                        "joint {i} accelerated at {accel} rad/s² (gap {gap} s)"
                    ));
                }
                self.v[i] = v;
            }
        }
        self.q = Some(*q);
        self.t = t;
        Ok(())
    }
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(32))]

    /// Random hand motions and triggers, random clock jumps (late cycles, stalls of seconds):
    /// commands stay within position, velocity and acceleration limits on the wall clock.
    #[test]
    fn commands_respect_the_limits_on_the_wall_clock_whatever_the_clock_does(
        steps in proptest::collection::vec(
            (-0.3f64..0.3, -0.3f64..0.3, -0.3f64..0.3, 0.0f64..1.0, prop_oneof![
                8 => Just(0.001),
                2 => 0.0001f64..0.003,
                1 => 0.003f64..0.02,
                1 => 0.02f64..3.0,
            ]),
            1..40,
        ),
    ) {
        let mut c = cycle();
        let mut pacer = Pacer::new(DT, 5);
        let mut wall = WallClock::new();
        let mut now = 0.0;
        let mut seq = 0;
        for (dx, dy, dz, trigger, gap) in steps {
            // Each random target is held for 30 cycles; the first cycle comes after `gap`.
            for k in 0..30 {
                seq += 1;
                now += if k == 0 { gap } else { DT };
                let input = msg(1, seq, [0.3 + dx, dy, 1.0 + dz], trigger);
                let r = run(&mut c, &mut pacer, now, &[input]);
                prop_assert!(wall.check(now, &r.output.q_cmd, DT).is_ok(), "{:?}", wall.check(now, &r.output.q_cmd, DT));
            }
        }
    }
}

#[test]
fn a_late_cycle_runs_once_with_a_bounded_step_and_a_stall_resyncs_and_needs_a_fresh_clutch() {
    let mut c = cycle();
    let mut pacer = Pacer::new(DT, 5);
    let mut wall = WallClock::new();
    let mut now = 0.0;
    let mut seq = 0;
    // Move for 0.5 s at full clutch.
    for k in 0..500 {
        seq += 1;
        now += DT;
        let r = run(
            &mut c,
            &mut pacer,
            now,
            &[msg(1, seq, [0.3 + k as f64 * 2e-4, 0.0, 1.0], 1.0)],
        );
        wall.check(now, &r.output.q_cmd, DT).unwrap();
    }
    // The process is stopped for 2 s (SIGSTOP): one cycle, holding, re-synced; the hand moved
    // on meanwhile.
    now += 2.0;
    seq += 1;
    let r = run(
        &mut c,
        &mut pacer,
        now,
        &[msg(1, seq, [0.45, 0.0, 1.0], 1.0)],
    );
    assert_eq!(r.output.status.code, StatusCode::LoopStalled);
    assert_eq!(r.output.mode, Mode::Hold);
    wall.check(now, &r.output.q_cmd, DT).unwrap();
    assert!(
        (pacer.deadline() - (now + DT)).abs() < 1e-9,
        "no catch-up: the next cycle is a period later"
    );
    // The trigger is still held: no motion until it is let go and pressed again.
    for _ in 0..50 {
        seq += 1;
        now += DT;
        let r = run(
            &mut c,
            &mut pacer,
            now,
            &[msg(1, seq, [0.45, 0.0, 1.0], 1.0)],
        );
        assert_eq!(r.output.status.code, StatusCode::ReclutchRequired);
        assert_eq!(r.output.mode, Mode::Hold);
    }
    seq += 1;
    now += DT;
    run(
        &mut c,
        &mut pacer,
        now,
        &[msg(1, seq, [0.45, 0.0, 1.0], 0.0)],
    );
    seq += 1;
    now += DT;
    let r = run(
        &mut c,
        &mut pacer,
        now,
        &[msg(1, seq, [0.45, 0.0, 1.0], 1.0)],
    );
    assert_eq!(r.output.mode, Mode::EndEffector);
}

#[test]
fn rest_to_full_speed_takes_the_acceleration_limit_not_one_cycle() {
    let mut c = cycle();
    let mut pacer = Pacer::new(DT, 5);
    let mut now = 0.0;
    // Released, engage, then ask for a fast motion (a hand 9 cm away in 4 mm steps, 4 m/s).
    run(&mut c, &mut pacer, DT, &[msg(1, 0, [0.3, 0.0, 1.0], 0.0)]);
    now += DT;
    run(
        &mut c,
        &mut pacer,
        now + DT,
        &[msg(1, 1, [0.3, 0.0, 1.0], 1.0)],
    );
    let mut previous = c.last().output.q_cmd;
    let mut speeds = Vec::new();
    for k in 1..=200u64 {
        now += DT;
        let x = 0.3 + (0.004 * k as f64).min(0.09);
        let r = run(
            &mut c,
            &mut pacer,
            now + DT,
            &[msg(1, k + 1, [x, 0.0, 1.0], 1.0)],
        );
        let v = (r.output.q_cmd - previous) / DT;
        speeds.push(v.amax());
        previous = r.output.q_cmd;
    }
    // After 10 ms at 10 rad/s² no joint can be faster than 0.1 rad/s.
    assert!(speeds[9] <= 0.1 + 1e-9, "{:?}", &speeds[..12]);
    assert!(speeds.iter().any(|s| *s > 0.1), "it does speed up later");
}

#[test]
fn a_hand_at_1e300_is_refused_as_outside_the_workspace_and_the_arm_holds() {
    let mut c = cycle();
    let mut pacer = Pacer::new(DT, 5);
    run(&mut c, &mut pacer, DT, &[msg(1, 1, [0.3, 0.0, 1.0], 1.0)]);
    let before = c.last().output.q_cmd;
    for k in 0..100u64 {
        let r = run(
            &mut c,
            &mut pacer,
            (k + 2) as f64 * DT,
            &[msg(1, k + 2, [1e300, 0.0, 1.0], 1.0)],
        );
        assert_eq!(r.output.status.code, StatusCode::InputOutOfWorkspace);
        assert_eq!(r.output.q_cmd, before);
    }
}

#[test]
fn a_10_cm_tracking_glitch_within_50_ms_moves_the_flange_no_faster_than_0_25_m_s() {
    let mut c = cycle();
    let mut pacer = Pacer::new(DT, 5);
    let chain = Chain::iiwa7();
    let mut seq = 1;
    // Released, then engaged at the start.
    run(&mut c, &mut pacer, DT, &[msg(1, 0, [0.3, 0.0, 1.0], 0.0)]);
    run(
        &mut c,
        &mut pacer,
        2.0 * DT,
        &[msg(1, seq, [0.3, 0.0, 1.0], 1.0)],
    );
    let mut flange = c.last().output.flange.translation.vector;
    let mut worst: f64 = 0.0;
    let mut limited = false;
    let mut furthest: f64 = 0.0;
    for k in 1..=2000u64 {
        seq += 1;
        // 10 cm in 50 ms, in 2 mm steps (each step alone is a plausible hand motion).
        let x = 0.3 + 0.1 * (k as f64 / 50.0).min(1.0);
        let r = run(
            &mut c,
            &mut pacer,
            (k + 2) as f64 * DT,
            &[msg(1, seq, [x, 0.0, 1.0], 1.0)],
        );
        limited |= r.output.status.code == StatusCode::CartesianSpeedLimited;
        let p = chain
            .flange_pose(&r.output.q_cmd.as_slice()[..7])
            .unwrap()
            .translation
            .vector;
        worst = worst.max((p - flange).norm() / DT);
        flange = p;
        furthest = furthest.max(p.x - Chain::iiwa7().flange_pose(&Q0).unwrap().translation.x);
    }
    assert!(limited, "the status says the speed was limited");
    // The limit holds to first order (J at the previous command); allow 2 % for the curvature.
    assert!(worst <= 0.25 * 1.02, "flange at {worst} m/s");
    let end = c.last().output.flange.translation.vector;
    let start = chain.flange_pose(&Q0).unwrap().translation.vector;
    assert!(
        ((end - start).x - 0.1).abs() < 1e-3,
        "it still gets there: {:?}",
        end - start
    );
    // Decelerating within the acceleration limit overshoots a little, never much.
    assert!(furthest < 0.1 + 0.01, "overshoot {} m", furthest - 0.1);
}

#[test]
fn a_second_client_can_neither_move_nor_freeze_the_arm_and_a_change_of_owner_drops_the_clutch() {
    let mut c = cycle();
    let mut pacer = Pacer::new(DT, 5);
    let mut now = 0.0;
    let mut step = |c: &mut Cycle, inputs: &[OperatorInputMsg]| {
        now += DT;
        run(c, &mut pacer, now, inputs)
    };
    // A owns control and moves (released first: the clutch engages on a press edge).
    for k in 1..=100u64 {
        let trigger = if k == 1 { 0.0 } else { 1.0 };
        let r = step(
            &mut c,
            &[msg(1, k, [0.3 + k as f64 * 1e-4, 0.0, 1.0], trigger)],
        );
        assert_eq!(r.state.owner, 1);
    }
    let before = c.last().output.flange.translation.vector;
    // B sends released hands and a far hand pressed while A keeps moving: refused, A moves on.
    for k in 101..=200u64 {
        let a = msg(1, k, [0.31 + (k - 100) as f64 * 1e-4, 0.0, 1.0], 1.0);
        let b = msg(2, k, [0.8, 0.5, 1.5], if k % 2 == 0 { 1.0 } else { 0.0 });
        let r = step(&mut c, &[b, a]);
        assert_eq!(r.state.owner, 1);
        assert_eq!(r.state.refused_inputs, 1);
        assert_eq!(r.output.mode, Mode::EndEffector);
    }
    let moved = (c.last().output.flange.translation.vector - before).norm();
    assert!(moved > 5e-3, "A kept moving ({moved} m)");
    // A goes silent: its lease ends after the input timeout; B takes control but must clutch anew.
    for k in 0..150u64 {
        step(&mut c, &[msg(2, 1000 + k, [0.8, 0.5, 1.5], 1.0)]);
    }
    let r = step(&mut c, &[msg(2, 2000, [0.8, 0.5, 1.5], 1.0)]);
    assert_eq!(r.state.owner, 2);
    assert_eq!(r.output.status.code, StatusCode::ReclutchRequired);
    let held = c.last().output.q_cmd;
    let r = step(&mut c, &[msg(2, 2001, [0.8, 0.5, 1.5], 0.0)]);
    assert_eq!(r.output.mode, Mode::Hold);
    let r = step(&mut c, &[msg(2, 2002, [0.8, 0.5, 1.5], 1.0)]);
    assert_eq!(r.output.mode, Mode::EndEffector);
    // Decelerating from A's motion is the only change so far.
    assert!((r.output.q_cmd - held).amax() < 0.01);
}

#[test]
fn a_client_that_sent_seq_u64_max_is_locked_out_only_until_its_lease_ends() {
    let mut c = cycle();
    let mut pacer = Pacer::new(DT, 5);
    let mut now = DT;
    run(
        &mut c,
        &mut pacer,
        now,
        &[msg(1, u64::MAX, [0.3, 0.0, 1.0], 0.0)],
    );
    assert_eq!(c.last().state.input_seq, u64::MAX);
    // Lower numbers are stale while the lease runs (and do not renew it).
    for k in 1..=150u64 {
        now += DT;
        let r = run(&mut c, &mut pacer, now, &[msg(1, k, [0.3, 0.0, 1.0], 0.0)]);
        if k < 100 {
            assert_eq!(r.output.status.code, StatusCode::InputStaleSequence);
        }
    }
    now += DT;
    let r = run(
        &mut c,
        &mut pacer,
        now,
        &[msg(1, 151, [0.3, 0.0, 1.0], 0.0)],
    );
    assert_eq!(
        r.state.input_seq, 151,
        "accepted again after the lease ended"
    );
}

#[test]
fn an_explicit_release_ends_the_lease_at_once() {
    let mut c = cycle();
    let mut pacer = Pacer::new(DT, 5);
    run(&mut c, &mut pacer, DT, &[msg(1, 1, [0.3, 0.0, 1.0], 0.0)]);
    assert_eq!(c.owner(), Some(1));
    let mut release = msg(1, 2, [0.3, 0.0, 1.0], 0.0);
    release.flags = OperatorInputMsg::RELEASE;
    run(&mut c, &mut pacer, 2.0 * DT, &[release]);
    assert_eq!(c.owner(), None);
    run(
        &mut c,
        &mut pacer,
        3.0 * DT,
        &[msg(2, 1, [0.3, 0.0, 1.0], 0.0)],
    );
    assert_eq!(c.owner(), Some(2));
}

/// A robot whose driver restarts at another pose: the measured joints jump.
struct Restarting {
    inner: KinematicBackend,
    jump_at: u64,
    cycles: u64,
}

impl Backend for Restarting {
    fn dof(&self) -> usize {
        7
    }
    fn state(&self) -> MeasuredState {
        self.inner.state()
    }
    fn command(&mut self, q: &JointVector) -> Result<(), BackendError> {
        self.inner.command(q)
    }
    fn advance(&mut self, dt: f64) -> Result<MeasuredState, BackendError> {
        self.cycles += 1;
        if self.cycles == self.jump_at {
            // Moved by hand while the driver was down: comes back 0.3 rad away on A1.
            let mut q = Q0;
            q[0] += 0.3;
            self.inner = KinematicBackend::new(&Chain::iiwa7(), &q);
            return Err(BackendError::StateTimeout { elapsed: 0.2 });
        }
        self.inner.advance(dt)
    }
}

#[test]
fn a_robot_back_at_another_pose_is_resynced_not_driven_back() {
    let chain = Chain::iiwa7();
    let backend = Restarting {
        inner: KinematicBackend::new(&chain, &Q0),
        jump_at: 200,
        cycles: 0,
    };
    let mut c = Cycle::new(
        Teleop::new(chain, TeleopConfig::default()).unwrap(),
        Box::new(backend),
    );
    let mut pacer = Pacer::new(DT, 5);
    let mut statuses = Vec::new();
    for k in 1..=400u64 {
        let r = run(
            &mut c,
            &mut pacer,
            k as f64 * DT,
            &[msg(1, k, [0.3, 0.0, 1.0], 1.0)],
        );
        statuses.push(r.output.status.code);
    }
    assert!(statuses.contains(&StatusCode::BackendFault));
    assert!(statuses.contains(&StatusCode::Resynced));
    assert_eq!(*statuses.last().unwrap(), StatusCode::ReclutchRequired);
    // The command restarted from where the robot came back (within the one hold cycle the
    // fake robot still followed), and nothing drives it back to the old pose.
    let q = c.last().output.q_cmd;
    assert!(
        (q[0] - (Q0[0] + 0.3)).abs() < 0.005,
        "the command follows the robot: {}",
        q[0]
    );
}

#[test]
fn a_robot_pushed_away_from_its_command_is_resynced() {
    /// A robot that stops following (blocked) after a while.
    struct Blocked(KinematicBackend, u64);
    impl Backend for Blocked {
        fn dof(&self) -> usize {
            7
        }
        fn state(&self) -> MeasuredState {
            self.0.state()
        }
        fn command(&mut self, q: &JointVector) -> Result<(), BackendError> {
            self.1 += 1;
            if self.1 < 100 {
                self.0.command(q)
            } else {
                Ok(())
            }
        }
        fn advance(&mut self, dt: f64) -> Result<MeasuredState, BackendError> {
            self.0.advance(dt)
        }
    }
    let chain = Chain::iiwa7();
    let mut c = Cycle::new(
        Teleop::new(chain.clone(), TeleopConfig::default()).unwrap(),
        Box::new(Blocked(KinematicBackend::new(&chain, &Q0), 0)),
    );
    let mut pacer = Pacer::new(DT, 5);
    let mut seen = false;
    for k in 1..=2000u64 {
        let x = 0.3 + (k as f64 * 1e-4).min(0.1);
        let trigger = if k == 1 { 0.0 } else { 1.0 };
        let r = run(
            &mut c,
            &mut pacer,
            k as f64 * DT,
            &[msg(1, k, [x, 0.0, 1.0], trigger)],
        );
        seen |= r.output.status.code == StatusCode::TrackingDeviation;
        let gap = (r.measured.q - r.output.q_cmd).amax();
        assert!(
            gap <= 0.05 + 0.01,
            "the command ran {gap} rad away from the robot"
        );
    }
    assert!(seen);
}

#[test]
fn absent_hand_messages_do_not_count_as_jumps() {
    // A hand that loses tracking and comes back elsewhere is a new start, not a jump.
    let mut c = cycle();
    let mut pacer = Pacer::new(DT, 5);
    run(&mut c, &mut pacer, DT, &[msg(1, 1, [0.3, 0.0, 1.0], 0.0)]);
    let mut lost = msg(1, 2, [0.3, 0.0, 1.0], 0.0);
    lost.right = HandMsg::ABSENT;
    run(&mut c, &mut pacer, 2.0 * DT, &[lost]);
    let r = run(
        &mut c,
        &mut pacer,
        3.0 * DT,
        &[msg(1, 3, [0.9, 0.0, 1.0], 0.0)],
    );
    assert_eq!(r.output.status.code, StatusCode::Ok);
}
