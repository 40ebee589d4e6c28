//! Each input refusal holds the arm with its own status code.
#![allow(clippy::needless_range_loop)] // index-heavy joint checks read best with indices

mod common;

use common::*;
use selfmotion_kinematics::Chain;
use selfmotion_server::{
    Hand, MeasuredState, Mode, OperatorInput, StatusCode, Teleop, TeleopConfig,
};

/// Engages EE and moves a little (2 m/s), then feeds `bad`; the arm must hold with `expected`: it
/// decelerates within the acceleration limit (never faster than it moved) and comes to rest.
fn refused(bad: OperatorInput, expected: StatusCode) {
    let mut teleop = teleop();
    let mut m = MeasuredState::at_rest(&Q0);
    let mut last = None;
    for seq in 1..50u64 {
        let out = teleop.step(
            Some(&input(
                seq,
                right_hand([0.3 + 0.002 * seq as f64, 0.0, 1.0], 1.0),
                Hand::ABSENT,
                None,
            )),
            &m,
            DT,
        );
        m = follow(&out);
        last = Some(out);
    }
    let mut previous = last.unwrap().q_cmd;
    let mut speed = f64::INFINITY;
    for _ in 0..200 {
        let out = teleop.step(Some(&bad), &m, DT);
        assert_eq!(out.status.code, expected);
        assert_eq!(out.mode, Mode::Hold);
        let step = (out.q_cmd - previous).norm();
        assert!(
            step <= speed + 1e-15,
            "the arm must slow down, not speed up"
        );
        speed = step;
        previous = out.q_cmd;
        m = follow(&out);
    }
    assert_eq!(speed, 0.0, "the arm must come to rest");
}

fn good(seq: u64) -> OperatorInput {
    input(seq, right_hand([0.5, 0.0, 1.0], 1.0), Hand::ABSENT, None)
}

#[test]
fn nan_is_refused() {
    let mut bad = good(100);
    bad.right.position[1] = f64::NAN;
    refused(bad, StatusCode::InputNonFinite);
}

#[test]
fn infinity_is_refused() {
    let mut bad = good(100);
    bad.right.trigger = f64::INFINITY;
    refused(bad, StatusCode::InputNonFinite);
    let mut bad = good(100);
    bad.timestamp = f64::NEG_INFINITY;
    refused(bad, StatusCode::InputNonFinite);
}

#[test]
fn zero_quaternion_is_refused() {
    let mut bad = good(100);
    bad.right.orientation = [0.0; 4];
    refused(bad, StatusCode::InputBadQuaternion);
}

#[test]
fn non_unit_quaternion_is_refused() {
    let mut bad = good(100);
    bad.right.orientation = [0.0, 0.0, 0.0, 1.01];
    refused(bad, StatusCode::InputBadQuaternion);
}

#[test]
fn trigger_above_one_is_refused() {
    let mut bad = good(100);
    bad.right.trigger = 5.0;
    refused(bad, StatusCode::InputTriggerOutOfRange);
}

#[test]
fn unknown_group_is_refused() {
    let mut bad = good(100);
    bad.group = Some(4);
    refused(bad, StatusCode::InputUnknownGroup);
}

#[test]
fn sequence_going_backwards_is_refused() {
    refused(good(3), StatusCode::InputStaleSequence);
}

#[test]
fn silence_longer_than_timeout_holds() {
    let mut teleop = teleop();
    let m = MeasuredState::at_rest(&Q0);
    teleop.step(Some(&good(1)), &m, DT);
    let mut out = teleop.step(None, &m, DT);
    assert_eq!(out.status.code, StatusCode::Ok);
    for _ in 0..100 {
        out = teleop.step(None, &m, DT);
    }
    assert_eq!(out.status.code, StatusCode::InputTimeout);
    assert_eq!(out.mode, Mode::Hold);
    // The trigger held through the silence does not engage again: a press edge does
    // (re-anchored: no jump).
    let q = out.q_cmd;
    let out = teleop.step(Some(&good(2)), &m, DT);
    assert_eq!(out.mode, Mode::Hold);
    assert_eq!(out.status.code, StatusCode::ReclutchRequired);
    let released = Hand {
        trigger: 0.0,
        ..good(3).right
    };
    teleop.step(Some(&input(3, released, Hand::ABSENT, None)), &m, DT);
    let out = teleop.step(Some(&good(4)), &m, DT);
    assert_eq!(out.mode, Mode::EndEffector);
    assert!((out.q_cmd - q).norm() < 1e-9);
}

#[test]
fn no_input_yet_holds() {
    let mut teleop = Teleop::new(Chain::iiwa7(), TeleopConfig::default()).unwrap();
    let out = teleop.step(None, &MeasuredState::at_rest(&Q0), DT);
    assert_eq!(out.status.code, StatusCode::NoInput);
    assert_eq!(&out.q_cmd.as_slice()[..7], &Q0);
}

#[test]
fn bad_period_and_bad_measurement_hold() {
    let mut teleop = teleop();
    let m = MeasuredState::at_rest(&Q0);
    assert_eq!(
        teleop.step(Some(&good(1)), &m, f64::NAN).status.code,
        StatusCode::InvalidPeriod
    );
    assert_eq!(
        teleop.step(Some(&good(1)), &m, -0.001).status.code,
        StatusCode::InvalidPeriod
    );
    let mut bad = m;
    bad.q[2] = f64::NAN;
    assert_eq!(
        teleop.step(Some(&good(1)), &bad, DT).status.code,
        StatusCode::MeasuredStateInvalid
    );
    let mut touching = m;
    touching.collision = true;
    assert_eq!(
        teleop.step(Some(&good(2)), &touching, DT).status.code,
        StatusCode::Collision
    );
}

#[test]
fn measured_state_outside_limits_is_clamped_into_them() {
    let mut teleop = teleop();
    let mut q = Q0;
    q[3] = -3.0; // beyond A4's −120°
    let out = teleop.step(Some(&good(1)), &MeasuredState::at_rest(&q), DT);
    assert!(out.q_cmd[3] >= teleop.chain().lower()[3]);
}

#[test]
fn a_tracker_glitching_in_steps_just_under_the_jump_limit_is_refused_and_needs_a_fresh_clutch() {
    // Six steps of 0.099 m in 6 ms (each under the 0.1 m jump limit): 99 m/s, a glitch.
    let mut teleop = teleop();
    let mut m = MeasuredState::at_rest(&Q0);
    let mut seq = 0;
    let mut at = |teleop: &mut Teleop, m: &MeasuredState, x: f64, trigger: f64| {
        seq += 1;
        teleop.step(
            Some(&input(
                seq,
                right_hand([x, 0.0, 1.0], trigger),
                Hand::ABSENT,
                None,
            )),
            m,
            DT,
        )
    };
    let out = at(&mut teleop, &m, 0.5, 1.0);
    assert_eq!(out.mode, Mode::EndEffector);
    let start = out.flange.translation.vector;
    let mut statuses = Vec::new();
    for k in 1..=6 {
        let out = at(&mut teleop, &m, 0.5 + 0.099 * k as f64, 1.0);
        m = follow(&out);
        statuses.push(out.status.code);
    }
    assert_eq!(statuses[0], StatusCode::InputHandJump, "{statuses:?}");
    // The tracker stays at its new place: refused for the window, then it needs a fresh clutch.
    let mut last = None;
    for _ in 0..300 {
        let out = at(&mut teleop, &m, 0.5 + 0.099 * 6.0, 1.0);
        m = follow(&out);
        last = Some(out);
    }
    let out = last.unwrap();
    assert_eq!(out.mode, Mode::Hold);
    assert_eq!(out.status.code, StatusCode::ReclutchRequired);
    let moved = (out.flange.translation.vector - start).norm();
    assert!(moved < 0.005, "the glitch moved the flange {moved} m");
}

#[test]
fn a_slow_drift_as_far_as_the_glitch_is_a_hand_and_passes() {
    // The same 0.594 m at 0.3 m/s: every input accepted, the arm follows.
    let mut teleop = teleop();
    let mut m = MeasuredState::at_rest(&Q0);
    let steps = (0.594 / 0.3 / DT) as u64;
    for seq in 1..=steps {
        let x = 0.3 + 0.594 * seq as f64 / steps as f64;
        let out = teleop.step(
            Some(&input(
                seq,
                right_hand([x, 0.0, 1.0], 1.0),
                Hand::ABSENT,
                None,
            )),
            &m,
            DT,
        );
        m = follow(&out);
        assert!(
            !matches!(out.status.code, StatusCode::InputHandJump),
            "refused at {x} m"
        );
        assert_eq!(out.mode, Mode::EndEffector);
    }
}
