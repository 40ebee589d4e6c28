//! The automatic null-space task of end-effector control (`teleop.posture`): the arm does not
//! walk into its limits on a closed hand path, the flange tracks as without it, a still hand
//! keeps the flange still, and with the task off the core is the thesis' controller, bit for bit.
#![allow(clippy::needless_range_loop)] // index-heavy joint checks read best with indices

mod common;

use common::{DT, LEVEL, follow, input};
use nalgebra::Vector3;
use selfmotion_kinematics::Chain;
use selfmotion_server::config::ServerConfig;
use selfmotion_server::{Hand, MeasuredState, StatusCode, Teleop, TeleopConfig, TeleopOutput};

/// The configuration's default start (the thesis scenario's: A6 at 4°, near the wrist
/// singularity) and two other poses.
fn start_poses() -> Vec<Vec<f64>> {
    vec![
        ServerConfig::default().q_start(&Chain::iiwa7()).unwrap(),
        vec![0.0, 0.6, 0.0, -1.2, 0.0, 0.9, 0.0],
        vec![0.5, 0.3, -0.4, -1.5, 0.3, 1.2, -0.5],
    ]
}

fn core(posture: bool) -> Teleop {
    let mut config = TeleopConfig::default();
    config.posture.enabled = posture;
    Teleop::new(Chain::iiwa7(), config).unwrap()
}

/// What a circle run saw.
struct Circle {
    /// Joint positions at the end of every lap (2 s).
    laps: Vec<Vec<f64>>,
    halted: usize,
    /// Largest distance between the flange and its target during the first lap, m.
    first_lap_error: f64,
    outputs: Vec<TeleopOutput>,
}

/// The right hand on a 5 cm circle at 0.5 Hz, orientation fixed, clutched, for `seconds`.
fn circle(teleop: Teleop, q0: &[f64], seconds: f64) -> Circle {
    let mut teleop = common::ready(teleop, q0);
    let mut measured = MeasuredState::at_rest(q0);
    let centre = Vector3::new(0.3, -0.2, 1.0);
    let w = std::f64::consts::PI; // 0.5 Hz
    let steps = (seconds / DT).round() as u64;
    let mut run = Circle {
        laps: Vec::new(),
        halted: 0,
        first_lap_error: 0.0,
        outputs: Vec::new(),
    };
    for k in 1..=steps {
        let t = k as f64 * DT;
        let p = centre + 0.05 * Vector3::new((w * t).cos() - 1.0, (w * t).sin(), 0.0);
        let hand = Hand::at(p.into(), LEVEL, 1.0);
        let out = teleop.step(Some(&input(k, hand, Hand::ABSENT, None)), &measured, DT);
        measured = follow(&out);
        if out.status.code == StatusCode::HaltJointLimit {
            run.halted += 1;
        }
        if t <= 2.0 {
            if let Some(target) = out.target {
                let e = (out.flange.translation.vector - target.translation.vector).norm();
                run.first_lap_error = run.first_lap_error.max(e);
            }
        }
        if k % 2000 == 0 {
            run.laps.push(out.q_cmd.as_slice()[..7].to_vec());
        }
        run.outputs.push(out);
    }
    run
}

#[test]
fn with_the_posture_task_a_closed_hand_path_does_not_walk_the_arm_into_its_limits() {
    for q0 in start_poses() {
        let on = circle(core(true), &q0, 60.0);
        assert_eq!(on.halted, 0, "from {q0:?}: {} cycles halted", on.halted);
        // After the first lap, no joint drifts more than 2° in any 20 s (10 laps).
        for a in 0..on.laps.len() {
            for b in a + 1..on.laps.len().min(a + 11) {
                for i in 0..7 {
                    let drift = (on.laps[b][i] - on.laps[a][i]).abs().to_degrees();
                    assert!(
                        drift < 2.0,
                        "from {q0:?}: A{} drifted {drift:.2}° between laps {} and {}",
                        i + 1,
                        a + 1,
                        b + 1
                    );
                }
            }
        }
        // The flange tracks the hand as well as without the task (first lap, before the
        // task-off arm drifts into a limit).
        let off = circle(core(false), &q0, 2.0);
        assert!(
            (on.first_lap_error - off.first_lap_error).abs() < 5e-4,
            "from {q0:?}: tracking error {:.3} mm with the task, {:.3} mm without",
            on.first_lap_error * 1e3,
            off.first_lap_error * 1e3
        );
    }
}

#[test]
fn jerk_limiting_keeps_the_first_lap_tracking_error_within_a_millimetre_of_unlimited() {
    for q0 in start_poses() {
        let limited = circle(core(false), &q0, 2.0);
        let mut config = TeleopConfig::default();
        config.shaping.jerk = f64::INFINITY;
        let unlimited = circle(Teleop::new(Chain::iiwa7(), config).unwrap(), &q0, 2.0);
        assert!(
            (limited.first_lap_error - unlimited.first_lap_error).abs() < 1e-3,
            "from {q0:?}: {:.3} mm jerk-limited, {:.3} mm without",
            limited.first_lap_error * 1e3,
            unlimited.first_lap_error * 1e3
        );
    }
}

#[test]
fn without_the_posture_task_the_arm_drifts_into_a_limit_on_the_same_path() {
    // The finding the task answers: pseudo-inverse control is not repeatable.
    let q0 = ServerConfig::default().q_start(&Chain::iiwa7()).unwrap();
    let off = circle(core(false), &q0, 20.0);
    assert!(off.halted > 0, "the thesis controller halts at a limit");
}

#[test]
fn a_still_hand_keeps_the_flange_still_while_the_task_moves_the_joints() {
    // A3 close to its upper limit: the task swings the elbow (the one self-motion that keeps
    // the whole flange pose) to pull it away; the flange stays where it is.
    let q0 = [0.3, 0.5, 2.7, -1.2, 0.4, 1.0, 0.2];
    let mut teleop = common::ready(core(true), &q0);
    let mut measured = MeasuredState::at_rest(&q0);
    let start = Chain::iiwa7().flange_pose(&q0).unwrap().translation.vector;
    let hand = Hand::at([0.3, -0.2, 1.0], LEVEL, 1.0);
    let mut worst: f64 = 0.0;
    let mut last = None;
    for k in 1..=5000u64 {
        let out = teleop.step(Some(&input(k, hand, Hand::ABSENT, None)), &measured, DT);
        measured = follow(&out);
        assert!(out.posture_active);
        worst = worst.max((out.flange.translation.vector - start).norm());
        last = Some(out);
    }
    assert!(worst < 1e-3, "the flange moved {:.3} mm", worst * 1e3);
    let q = last.unwrap().q_cmd;
    assert!(
        q0[2] - q[2] > 1e-3,
        "A3 moved away from its limit: {} → {}",
        q0[2],
        q[2]
    );
    // The task lowered its cost: the joints are nearer the middles of their ranges overall.
    let chain = Chain::iiwa7();
    let cost = |q: &[f64]| -> f64 {
        chain
            .joints()
            .iter()
            .zip(q)
            .map(|(j, v)| {
                let u = (v - 0.5 * (j.limits.upper + j.limits.lower))
                    / (0.5 * (j.limits.upper - j.limits.lower));
                u * u + u.powi(4)
            })
            .sum()
    };
    assert!(cost(&q.as_slice()[..7]) < cost(&q0));
}

#[test]
fn with_the_task_off_the_core_is_bit_identical_whatever_its_gains() {
    let q0 = start_poses().remove(1);
    let reference = circle(core(false), &q0, 3.0);
    let mut config = TeleopConfig::default();
    config.posture.enabled = false;
    config.posture.limit_gain = 7.0;
    config.posture.preferred_deg = vec![10.0; 7];
    config.posture.preferred_gain = 3.0;
    let other = circle(Teleop::new(Chain::iiwa7(), config).unwrap(), &q0, 3.0);
    assert!(reference.outputs.iter().all(|o| !o.posture_active));
    for (a, b) in reference.outputs.iter().zip(&other.outputs) {
        assert_eq!(a.q_cmd, b.q_cmd);
        assert_eq!(a.status, b.status);
    }
}

#[test]
fn the_task_yields_to_null_space_control_and_never_runs_in_hold() {
    let q0 = start_poses().remove(1);
    let mut teleop = core(true);
    let measured = MeasuredState::at_rest(&q0);
    let left = Hand::at([0.0, 0.3, 1.0], LEVEL, 1.0);
    let out = teleop.step(Some(&input(1, Hand::ABSENT, left, Some(0))), &measured, DT);
    assert!(
        !out.posture_active,
        "null-space mode: the operator drives the null space"
    );
    let out = teleop.step(
        Some(&input(2, Hand::ABSENT, Hand::ABSENT, None)),
        &measured,
        DT,
    );
    assert!(!out.posture_active, "hold");
}

#[test]
fn bad_posture_settings_are_refused() {
    let mut config = TeleopConfig::default();
    config.posture.preferred_deg = vec![0.0; 3];
    assert!(Teleop::new(Chain::iiwa7(), config).is_err());
    let mut config = TeleopConfig::default();
    config.posture.limit_gain = f64::NAN;
    assert!(Teleop::new(Chain::iiwa7(), config).is_err());
}
