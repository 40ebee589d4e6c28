//! The teleoperation core: limits, clutch, controllers, determinism, allocation-freedom.
#![allow(clippy::needless_range_loop)] // index-heavy joint checks read best with indices

mod common;

use common::*;
use nalgebra::{UnitQuaternion, Vector3};
use proptest::prelude::*;
use selfmotion_kinematics::Chain;
use selfmotion_server::{
    BarColor, Hand, LimitPolicy, MeasuredState, Mode, Side, StatusCode, Teleop, TeleopConfig,
};

fn assert_within_limits(teleop: &Teleop, previous: &[f64], out: &selfmotion_server::TeleopOutput) {
    for (i, j) in teleop.chain().joints().iter().enumerate() {
        let q = out.q_cmd[i];
        assert!(
            q.is_finite() && q >= j.limits.lower && q <= j.limits.upper,
            "joint {i} at {q}"
        );
        assert!(
            (q - previous[i]).abs() <= j.limits.velocity * DT * (1.0 + 1e-9),
            "joint {i} too fast"
        );
    }
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(24))]

    /// Random hand motions, triggers and groups: never outside position or velocity limits.
    #[test]
    fn commands_stay_inside_position_and_velocity_limits(
        steps in proptest::collection::vec((-1.0f64..1.0, -1.0f64..1.0, -1.0f64..1.0, 0.0f64..1.0, 0.0f64..1.0, 0usize..5, -3.0f64..3.0), 1..40),
        damped in any::<bool>(),
    ) {
        let config = TeleopConfig { limit_policy: if damped { LimitPolicy::Damped } else { LimitPolicy::Halt }, ..Default::default() };
        let mut teleop = Teleop::new(Chain::iiwa7(), config).unwrap();
        let mut measured = MeasuredState::at_rest(&Q0);
        let mut previous = Q0.to_vec();
        let mut seq = 0;
        for (dx, dy, dz, rt, lt, g, twist) in steps {
            // Each random target is held for 50 cycles: big jumps drive joints into their limits.
            for _ in 0..50 {
                seq += 1;
                let q = UnitQuaternion::from_axis_angle(&Vector3::x_axis(), twist);
                let right = right_hand([0.3 + dx, dy, 0.8 + dz], rt);
                let left = Hand::at([0.0, 0.3, 1.0], [q.i, q.j, q.k, q.w], lt);
                let out = teleop.step(Some(&input(seq, right, left, (g < 4).then_some(g))), &measured, DT);
                assert_within_limits(&teleop, &previous, &out);
                previous = out.q_cmd.as_slice()[..7].to_vec();
                measured = follow(&out);
            }
        }
    }

    /// Engaging never jumps: the command changes by at most one cycle's motion at the engaging cycle.
    #[test]
    fn engaging_never_jumps(x in -1.0f64..1.0, y in -1.0f64..1.0, z in 0.0f64..2.0, yaw in -3.0f64..3.0) {
        let mut teleop = teleop();
        let measured = MeasuredState::at_rest(&Q0);
        let q = UnitQuaternion::from_euler_angles(0.3, -0.2, yaw);
        let hand = Hand::at([x, y, z], [q.i, q.j, q.k, q.w], 0.0);
        let out = teleop.step(Some(&input(1, hand, Hand::ABSENT, None)), &measured, DT);
        prop_assert_eq!(out.mode, Mode::Hold);
        let pressed = Hand { trigger: 1.0, ..hand };
        let out = teleop.step(Some(&input(2, pressed, Hand::ABSENT, None)), &measured, DT);
        prop_assert_eq!(out.mode, Mode::EndEffector);
        for i in 0..7 {
            prop_assert!((out.q_cmd[i] - Q0[i]).abs() < 1e-9, "engaging moved joint {}", i);
        }
        // Left clutch with a group: null space engages without a jump either.
        let mut teleop = common::teleop();
        let left = Hand::at([x, y, z], [q.i, q.j, q.k, q.w], 1.0);
        let out = teleop.step(Some(&input(1, Hand::ABSENT, left, Some(0))), &measured, DT);
        prop_assert_eq!(out.mode, Mode::NullSpace);
        for i in 0..7 {
            prop_assert!((out.q_cmd[i] - Q0[i]).abs() < 1e-9);
        }
    }

    /// EE tracking converges on a reachable target.
    #[test]
    fn end_effector_converges_on_reachable_target(dx in -0.1f64..0.1, dy in -0.1f64..0.1, dz in -0.1f64..0.1) {
        let mut teleop = teleop();
        let mut measured = MeasuredState::at_rest(&Q0);
        let start = Chain::iiwa7().flange_pose(&Q0).unwrap();
        let hand0 = [0.2, 0.1, 1.0];
        let mut out = teleop.step(Some(&input(1, right_hand(hand0, 1.0), Hand::ABSENT, None)), &measured, DT);
        // The hand moves there over 0.2 s (a jump of more than 0.1 m in one input is refused).
        for seq in 2..1500u64 {
            let f = ((seq - 1) as f64 / 200.0).min(1.0);
            let hand = [hand0[0] + f * dx, hand0[1] + f * dy, hand0[2] + f * dz];
            out = teleop.step(Some(&input(seq, right_hand(hand, 1.0), Hand::ABSENT, None)), &measured, DT);
            measured = follow(&out);
        }
        let goal = start.translation.vector + Vector3::new(dx, dy, dz);
        prop_assert!((out.flange.translation.vector - goal).norm() < 1e-4);
        // Frobenius distance of the rotation matrices (acos-based angles lose precision near 0).
        let rotation_error = (out.flange.rotation.matrix() - start.rotation.matrix()).norm();
        prop_assert!(rotation_error < 1e-4);
    }
}

#[test]
fn null_space_holds_flange_within_1mm_while_group_1_turns_2_rad() {
    let mut teleop = teleop();
    let mut measured = MeasuredState::at_rest(&Q0);
    let start = Chain::iiwa7().flange_pose(&Q0).unwrap().translation.vector;
    let twist = UnitQuaternion::from_axis_angle(&Vector3::x_axis(), 0.6);
    let mut turned = 0.0;
    let mut worst: f64 = 0.0;
    let mut seq = 0;
    let level = Hand::at([0.0, 0.3, 1.0], LEVEL, 1.0);
    seq += 1;
    measured = follow(&teleop.step(
        Some(&input(seq, Hand::ABSENT, level, Some(0))),
        &measured,
        DT,
    ));
    let turning = Hand {
        orientation: [twist.i, twist.j, twist.k, twist.w],
        ..level
    };
    // The hand turns to 0.6 rad over 20 inputs (a turn of more than 30° in one input is refused).
    for k in 1..=20 {
        seq += 1;
        let partial = UnitQuaternion::from_axis_angle(&Vector3::x_axis(), 0.03 * k as f64);
        let hand = Hand {
            orientation: [partial.i, partial.j, partial.k, partial.w],
            ..level
        };
        measured = follow(&teleop.step(
            Some(&input(seq, Hand::ABSENT, hand, Some(0))),
            &measured,
            DT,
        ));
    }
    let mut last = Q0;
    while turned < 2.0 && seq < 20_000 {
        seq += 1;
        let out = teleop.step(
            Some(&input(seq, Hand::ABSENT, turning, Some(0))),
            &measured,
            DT,
        );
        assert_eq!(out.mode, Mode::NullSpace);
        assert_eq!(out.direction, 1.0);
        let q: Vec<f64> = out.q_cmd.as_slice()[..7].to_vec();
        turned += (0..3).map(|i| (q[i] - last[i]).powi(2)).sum::<f64>().sqrt();
        // Group 1 is a pure A1–A3 motion; A4–A7 move only by the closed-loop position correction.
        for i in 3..7 {
            assert!((q[i] - Q0[i]).abs() < 1e-3, "group 1 moved A{}", i + 1);
        }
        last.copy_from_slice(&q);
        worst = worst.max((out.flange.translation.vector - start).norm());
        measured = follow(&out);
    }
    assert!(turned >= 2.0, "group 1 turned only {turned} rad");
    assert!(worst < 1e-3, "flange drifted {worst} m");
}

#[test]
fn positive_twist_moves_along_plus_group_vector() {
    let mut teleop = teleop();
    let measured = MeasuredState::at_rest(&Q0);
    let level = Hand::at([0.0, 0.3, 1.0], LEVEL, 1.0);
    teleop.step(Some(&input(1, Hand::ABSENT, level, Some(0))), &measured, DT);
    let v = *teleop.kinematics().group_vectors().get(0).unwrap();
    let twist = UnitQuaternion::from_axis_angle(&Vector3::x_axis(), 0.5);
    let turning = Hand {
        orientation: [twist.i, twist.j, twist.k, twist.w],
        ..level
    };
    let out = teleop.step(
        Some(&input(2, Hand::ABSENT, turning, Some(0))),
        &measured,
        DT,
    );
    let dq = out.q_cmd.as_slice()[..7]
        .iter()
        .zip(&Q0)
        .map(|(a, b)| a - b)
        .collect::<Vec<_>>();
    let along: f64 = dq.iter().zip(v.vector.iter()).map(|(a, b)| a * b).sum();
    assert!(along > 0.0);
    // Inside the deadband nothing turns.
    let small = UnitQuaternion::from_axis_angle(&Vector3::x_axis(), 0.1);
    let out = teleop.step(
        Some(&input(
            3,
            Hand::ABSENT,
            Hand {
                orientation: [small.i, small.j, small.k, small.w],
                ..level
            },
            Some(0),
        )),
        &measured,
        DT,
    );
    assert_eq!(out.direction, 0.0);
}

#[test]
fn both_clutches_keep_the_mode_engaged_first() {
    let mut teleop = teleop();
    let m = MeasuredState::at_rest(&Q0);
    let l = |t| Hand::at([0.0, 0.3, 1.0], LEVEL, t);
    assert_eq!(
        teleop
            .step(
                Some(&input(1, right_hand([0.0; 3], 1.0), l(0.0), Some(0))),
                &m,
                DT
            )
            .mode,
        Mode::EndEffector
    );
    assert_eq!(
        teleop
            .step(
                Some(&input(2, right_hand([0.0; 3], 1.0), l(1.0), Some(0))),
                &m,
                DT
            )
            .mode,
        Mode::EndEffector
    );
    assert_eq!(
        teleop
            .step(
                Some(&input(3, right_hand([0.0; 3], 0.0), l(1.0), Some(0))),
                &m,
                DT
            )
            .mode,
        Mode::NullSpace
    );
    assert_eq!(
        teleop
            .step(
                Some(&input(4, right_hand([0.0; 3], 1.0), l(1.0), Some(0))),
                &m,
                DT
            )
            .mode,
        Mode::NullSpace
    );
    assert_eq!(
        teleop
            .step(
                Some(&input(5, right_hand([0.0; 3], 0.0), l(0.0), Some(0))),
                &m,
                DT
            )
            .mode,
        Mode::Hold
    );
    // Both in the same cycle from Hold: end-effector wins.
    assert_eq!(
        teleop
            .step(
                Some(&input(6, right_hand([0.0; 3], 1.0), l(1.0), Some(0))),
                &m,
                DT
            )
            .mode,
        Mode::EndEffector
    );
}

#[test]
fn clutch_has_hysteresis() {
    let mut teleop = teleop();
    let m = MeasuredState::at_rest(&Q0);
    let step = |t: &mut Teleop, seq, trig| {
        t.step(
            Some(&input(seq, right_hand([0.0; 3], trig), Hand::ABSENT, None)),
            &m,
            DT,
        )
        .mode
    };
    assert_eq!(step(&mut teleop, 1, 0.55), Mode::Hold);
    assert_eq!(step(&mut teleop, 2, 0.65), Mode::EndEffector);
    assert_eq!(step(&mut teleop, 3, 0.45), Mode::EndEffector);
    assert_eq!(step(&mut teleop, 4, 0.35), Mode::Hold);
}

#[test]
fn left_clutch_without_group_holds_and_says_so() {
    let mut teleop = teleop();
    let m = MeasuredState::at_rest(&Q0);
    let out = teleop.step(
        Some(&input(
            1,
            Hand::ABSENT,
            Hand::at([0.0; 3], LEVEL, 1.0),
            None,
        )),
        &m,
        DT,
    );
    assert_eq!(out.mode, Mode::Hold);
    assert_eq!(out.status.code, StatusCode::NoGroupSelected);
}

#[test]
fn same_inputs_give_bit_identical_outputs() {
    let run = || {
        let mut teleop = teleop();
        let mut m = MeasuredState::at_rest(&Q0);
        let mut outs = Vec::new();
        for seq in 1..800u64 {
            let s = seq as f64 * 1e-3;
            let right = right_hand(
                [0.2 + 0.1 * s, -0.05 * s, 1.0 + 0.2 * s],
                if seq < 500 { 1.0 } else { 0.0 },
            );
            let left = Hand::at(
                [0.0, 0.3, 1.0],
                [0.2, 0.0, 0.0, 0.9797958971132712],
                if seq >= 500 { 1.0 } else { 0.0 },
            );
            let out = teleop.step(Some(&input(seq, right, left, Some(0))), &m, DT);
            m = follow(&out);
            outs.push(out);
        }
        outs
    };
    let (a, b) = (run(), run());
    for (x, y) in a.iter().zip(&b) {
        for i in 0..7 {
            assert_eq!(x.q_cmd[i].to_bits(), y.q_cmd[i].to_bits());
        }
        assert_eq!(x.status, y.status);
    }
}

#[test]
fn halt_stops_exactly_at_the_limit_and_reports_it_red_with_one_pulse() {
    // Start near A4's lower limit and push the flange so that A4 must bend further.
    let q0 = [0.0, 0.9, 0.0, -2.05, 0.0, 0.6, 0.0];
    let mut teleop = common::teleop_at(&q0);
    let mut m = MeasuredState::at_rest(&q0);
    let mut pulses = 0;
    let mut halted = None;
    for seq in 1..3000u64 {
        // Pull the flange towards the shoulder: the elbow must fold.
        let s = seq as f64 * 1e-3;
        let target = [0.0 - 0.1 * s, 0.0, 1.0 - 0.1 * s];
        let out = teleop.step(
            Some(&input(seq, right_hand(target, 1.0), Hand::ABSENT, None)),
            &m,
            DT,
        );
        if let Some(pulse) = out.feedback.haptic {
            pulses += 1;
            assert_eq!(pulse.hand, Side::Right);
        }
        if out.status.code == StatusCode::HaltJointLimit {
            halted = Some(out);
        }
        m = follow(&out);
    }
    let out = halted.expect("the elbow reached its limit");
    let j = usize::from(out.status.joint.unwrap());
    let limits = Chain::iiwa7().joints()[j].limits;
    assert!(
        (out.q_cmd[j] - limits.lower).abs() < 1e-9 || (out.q_cmd[j] - limits.upper).abs() < 1e-9
    );
    assert_eq!(out.feedback.joints[j].color, BarColor::Red);
    assert_eq!(pulses, 1, "the pulse is edge-triggered");
}

#[test]
fn damped_policy_keeps_moving_where_halt_stops() {
    let q0 = [0.0, 0.9, 0.0, -2.05, 0.0, 0.6, 0.0];
    let run = |policy| {
        let mut teleop = common::ready(
            Teleop::new(
                Chain::iiwa7(),
                TeleopConfig {
                    limit_policy: policy,
                    ..Default::default()
                },
            )
            .unwrap(),
            &q0,
        );
        let mut m = MeasuredState::at_rest(&q0);
        let mut out = None;
        for seq in 1..3000u64 {
            let s = seq as f64 * 1e-3;
            let o = teleop.step(
                Some(&input(
                    seq,
                    right_hand([-0.1 * s, 0.05 * s, 1.0 - 0.1 * s], 1.0),
                    Hand::ABSENT,
                    None,
                )),
                &m,
                DT,
            );
            m = follow(&o);
            out = Some(o);
        }
        out.unwrap()
    };
    let halt = run(LimitPolicy::Halt);
    let damped = run(LimitPolicy::Damped);
    let start = Chain::iiwa7().flange_pose(&q0).unwrap().translation.vector;
    let moved = |o: &selfmotion_server::TeleopOutput| (o.flange.translation.vector - start).norm();
    assert!(
        moved(&damped) > moved(&halt) + 0.01,
        "damped {} vs halt {}",
        moved(&damped),
        moved(&halt)
    );
}
