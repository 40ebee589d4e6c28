//! Jerk-limited, smooth commands (issue 27 item 3): the command stream, judged by finite
//! differences over the 1 ms period as a robot controller judges it, keeps every joint within its
//! velocity, acceleration and jerk limits through abrupt hand starts and stops, reversals, a
//! null-space turn, a release at speed and a requested re-sync; configured with a Franka arm's
//! published limits the same stream is one a Franka would accept; the tremor low-pass takes a
//! hand's 10 Hz shake out of the flange's motion.
#![allow(clippy::needless_range_loop)] // index-heavy joint checks read best with indices

mod common;

use common::{DT, LEVEL, Q0, follow, input, ready};
use nalgebra::{UnitQuaternion, Vector3};
use selfmotion_kinematics::Chain;
use selfmotion_server::{Hand, MeasuredState, StatusCode, Teleop, TeleopConfig};

/// Franka's published joint limits (Franka Emika Panda, "Robot and interface specifications"
/// of the FCI documentation and `kMaxJoint*` in libfranka's `rate_limiting.h`): velocity rad/s,
/// acceleration rad/s², jerk rad/s³ per joint. libfranka refuses a commanded joint position
/// stream whose finite differences over 1 ms exceed them.
const FRANKA_VELOCITY: [f64; 7] = [2.175, 2.175, 2.175, 2.175, 2.61, 2.61, 2.61];
const FRANKA_ACCELERATION: [f64; 7] = [15.0, 7.5, 10.0, 12.5, 15.0, 20.0, 20.0];
const FRANKA_JERK: [f64; 7] = [7500.0, 3750.0, 5000.0, 6250.0, 7500.0, 10000.0, 10000.0];

/// The largest |velocity|, |acceleration| and |jerk| per joint of a 1 kHz command stream, by
/// finite differences (the first command is taken as reached from rest, as a robot that was at
/// the first command sees it).
fn derivatives(stream: &[[f64; 7]]) -> [[f64; 7]; 3] {
    let mut worst = [[0.0f64; 7]; 3];
    let mut padded = vec![stream[0]; 3];
    padded.extend_from_slice(stream);
    for k in 3..padded.len() {
        for i in 0..7 {
            let [q0, q1, q2, q3] = [
                padded[k - 3][i],
                padded[k - 2][i],
                padded[k - 1][i],
                padded[k][i],
            ];
            let v = (q3 - q2) / DT;
            let a = (q3 - 2.0 * q2 + q1) / (DT * DT);
            let j = (q3 - 3.0 * q2 + 3.0 * q1 - q0) / (DT * DT * DT);
            worst[0][i] = worst[0][i].max(v.abs());
            worst[1][i] = worst[1][i].max(a.abs());
            worst[2][i] = worst[2][i].max(j.abs());
        }
    }
    worst
}

/// A left hand rolled by `angle` rad about its x axis.
fn rolled(position: [f64; 3], angle: f64, trigger: f64) -> Hand {
    let q = UnitQuaternion::from_axis_angle(&Vector3::x_axis(), angle);
    let c = q.coords;
    Hand::at(position, [c[0], c[1], c[2], c[3]], trigger)
}

/// An operator who moves abruptly: the right hand starts at 0.3 m/s from rest, stops dead,
/// reverses, jumps 5 cm between two frames, lets go at speed; then the left hand turns group 1
/// with a sudden 30° roll and lets go; then a re-sync is requested mid-motion. The command
/// stream, on an ideal plant.
fn abrupt_operator(config: TeleopConfig) -> Vec<[f64; 7]> {
    let mut teleop = ready(Teleop::new(Chain::iiwa7(), config).unwrap(), &Q0);
    let mut measured = MeasuredState::at_rest(&Q0);
    let mut stream = Vec::new();
    let mut seq = 0;
    let mut step = |teleop: &mut Teleop, right: Hand, left: Hand, group: Option<usize>| {
        seq += 1;
        let out = teleop.step(Some(&input(seq, right, left, group)), &measured, DT);
        measured = follow(&out);
        let mut q = [0.0; 7];
        q.copy_from_slice(&out.q_cmd.as_slice()[..7]);
        stream.push(q);
        out
    };
    let home = Vector3::new(0.3, -0.2, 1.0);
    let released = Hand::at(home.into(), LEVEL, 0.0);
    step(&mut teleop, released, Hand::ABSENT, None);
    let mut hand = home;
    // Start at 0.3 m/s along +y from rest, for 0.3 s, stop dead for 0.3 s, reverse for 0.3 s.
    for (velocity, ms) in [(0.3, 300), (0.0, 300), (-0.3, 300), (0.0, 200)] {
        for _ in 0..ms {
            hand.y += velocity * DT;
            step(
                &mut teleop,
                Hand::at(hand.into(), LEVEL, 1.0),
                Hand::ABSENT,
                None,
            );
        }
    }
    // A 5 cm jump between two frames (below the glitch threshold), then let go while moving.
    hand.z += 0.05;
    for _ in 0..150 {
        step(
            &mut teleop,
            Hand::at(hand.into(), LEVEL, 1.0),
            Hand::ABSENT,
            None,
        );
    }
    for _ in 0..300 {
        hand.x += 0.2 * DT;
        step(
            &mut teleop,
            Hand::at(hand.into(), LEVEL, 1.0),
            Hand::ABSENT,
            None,
        );
    }
    for _ in 0..300 {
        step(
            &mut teleop,
            Hand::at(hand.into(), LEVEL, 0.0),
            Hand::ABSENT,
            None,
        );
    }
    // Null space: clutch the left hand, roll 30° at once, hold it there, let go.
    let left = [0.0, 0.2, 1.0];
    step(&mut teleop, Hand::ABSENT, rolled(left, 0.0, 0.0), Some(0));
    step(&mut teleop, Hand::ABSENT, rolled(left, 0.0, 1.0), Some(0));
    let mut turned = false;
    for _ in 0..500 {
        let out = step(&mut teleop, Hand::ABSENT, rolled(left, 0.5, 1.0), Some(0));
        turned |= out.mode == selfmotion_server::Mode::NullSpace;
    }
    assert!(turned, "the null-space clutch engaged");
    for _ in 0..300 {
        step(&mut teleop, Hand::ABSENT, rolled(left, 0.5, 0.0), Some(0));
    }
    // Clutch the right hand again, move, and have the loop request a re-sync mid-motion.
    let released = Hand::at(hand.into(), LEVEL, 0.0);
    step(&mut teleop, released, Hand::ABSENT, None);
    for k in 0..600 {
        hand.y += 0.2 * DT;
        if k == 200 {
            teleop.request_resync(StatusCode::LoopStalled);
        }
        step(
            &mut teleop,
            Hand::at(hand.into(), LEVEL, 1.0),
            Hand::ABSENT,
            None,
        );
    }
    stream
}

#[test]
fn abrupt_hand_starts_and_stops_keep_every_joint_within_its_jerk_limit() {
    let config = TeleopConfig::default();
    let (acceleration, jerk) = (config.shaping.acceleration, config.shaping.jerk);
    let stream = abrupt_operator(config);
    let chain = Chain::iiwa7();
    let [v, a, j] = derivatives(&stream);
    for i in 0..7 {
        let limits = &chain.joints()[i].limits;
        assert!(
            v[i] <= limits.velocity * (1.0 + 1e-9),
            "A{}: {} rad/s",
            i + 1,
            v[i]
        );
        assert!(
            a[i] <= acceleration * (1.0 + 1e-6),
            "A{}: {} rad/s²",
            i + 1,
            a[i]
        );
        assert!(j[i] <= jerk * (1.0 + 1e-6), "A{}: {} rad/s³", i + 1, j[i]);
        for q in &stream {
            assert!(q[i] >= limits.lower && q[i] <= limits.upper);
        }
    }
    // The operator did move the arm (the check is not of a still stream) and was limited.
    assert!(v.iter().cloned().fold(0.0, f64::max) > 0.3, "{v:?}");
    assert!(j.iter().cloned().fold(0.0, f64::max) > 0.5 * jerk, "{j:?}");
}

#[test]
fn without_jerk_limiting_the_same_operator_gives_acceleration_steps() {
    // What the limit is for: with `jerk = inf` the abrupt starts step the acceleration.
    let mut config = TeleopConfig::default();
    config.shaping.jerk = f64::INFINITY;
    let [_, _, j] = derivatives(&abrupt_operator(config));
    let worst = j.iter().cloned().fold(0.0, f64::max);
    assert!(worst > 5000.0, "{worst} rad/s³");
}

#[test]
fn would_a_franka_accept_it() {
    // Shaped with Franka's own acceleration and jerk table, the abrupt operator's stream stays
    // within every figure libfranka checks (velocity, acceleration and jerk per joint).
    let mut config = TeleopConfig::default();
    config.shaping.joint_acceleration = FRANKA_ACCELERATION.to_vec();
    config.shaping.joint_jerk = FRANKA_JERK.to_vec();
    let [v, a, j] = derivatives(&abrupt_operator(config));
    let table = [
        // (unit, measured, limit, rounding allowed relative to the limit)
        ("rad/s", v, FRANKA_VELOCITY, 0.0),
        ("rad/s²", a, FRANKA_ACCELERATION, 1e-6),
        ("rad/s³", j, FRANKA_JERK, 1e-6),
    ];
    for (unit, worst, limit, rounding) in table {
        for i in 0..7 {
            assert!(
                worst[i] <= limit[i] * (1.0 + rounding),
                "A{}: {} > {} {unit}",
                i + 1,
                worst[i],
                limit[i]
            );
        }
    }
}

/// The flange's largest excursion from its path (the same run without tremor) while the right
/// hand holds still with 2 mm of 10 Hz tremor, at `smoothing_hz`.
fn flange_shake(smoothing_hz: f64) -> f64 {
    let mut config = TeleopConfig::default();
    config.shaping.smoothing_hz = smoothing_hz;
    let mut teleop = ready(Teleop::new(Chain::iiwa7(), config).unwrap(), &Q0);
    let mut measured = MeasuredState::at_rest(&Q0);
    let home = Vector3::new(0.3, -0.2, 1.0);
    let first = teleop.step(
        Some(&input(
            1,
            Hand::at(home.into(), LEVEL, 0.0),
            Hand::ABSENT,
            None,
        )),
        &measured,
        DT,
    );
    let still = first.flange.translation.vector;
    let mut worst = 0.0f64;
    for k in 2..3000u64 {
        let t = k as f64 * DT;
        let shake = 0.002 * (std::f64::consts::TAU * 10.0 * t).sin();
        let hand = Hand::at([home.x, home.y + shake, home.z], LEVEL, 1.0);
        let out = teleop.step(Some(&input(k, hand, Hand::ABSENT, None)), &measured, DT);
        measured = follow(&out);
        if k > 1000 {
            worst = worst.max((out.flange.translation.vector - still).norm());
        }
    }
    worst
}

#[test]
fn the_tremor_filter_takes_a_ten_hertz_shake_out_of_the_flange() {
    let off = flange_shake(0.0);
    let on = flange_shake(3.0);
    // Measured: 0.86 mm without, 0.43 mm with (the 3 Hz first order alone passes 0.29 of a
    // 10 Hz shake; the acceleration limit already clips the unfiltered response).
    assert!(off > 0.0004, "{off}");
    assert!(on < 0.6 * off, "{on} with the filter, {off} without");
}
