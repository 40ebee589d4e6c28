//! One full control cycle of the teleoperation core (kinematics, controller, monitor).
//!
//! `cargo bench -p selfmotion-server --bench teleop`; figures go to `benches/README.md`. The
//! baselines in the same run are the bare kinematics update the step contains, and the same
//! steps with command shaping switched off (the cost of shaping) and with jerk limiting switched
//! off (`jerk = inf`: the cost of the jerk stage, and of the tremor filter); the end-effector step with
//! shaping is the baseline of the automatic posture task. Group `clearance`: the distance check of
//! one cycle (8 links, the floor, 3 obstacles, the self pairs) alone and inside the step, against
//! the same step without it (no floor, no self pairs, no obstacles: no pair to check).

use std::hint::black_box;

use criterion::{Criterion, criterion_group, criterion_main};
use nalgebra::{UnitQuaternion, Vector3};
use selfmotion_kinematics::{Chain, JointGroups, KinematicsState, LinkFrames};
use selfmotion_server::core::clearance::Clearance;
use selfmotion_server::core::config::{ClearanceConfig, ObstacleConfig};
use selfmotion_server::{Hand, MeasuredState, OperatorInput, Teleop, TeleopConfig, TeleopOutput};

const Q0: [f64; 7] = [0.0, 0.6, 0.0, -1.2, 0.0, 0.9, 0.0];

fn step(c: &mut Criterion) {
    let chain = Chain::iiwa7();
    let mut state = KinematicsState::new(&chain, JointGroups::iiwa_thesis());
    let mut g = c.benchmark_group("teleop_step");
    g.bench_function("baseline_kinematics_update", |b| {
        b.iter(|| state.update(&chain, black_box(&Q0)).unwrap())
    });

    // (name, right trigger, left trigger, shaping, jerk, tremor filter Hz, posture task)
    let inf = f64::INFINITY;
    for (name, right_trigger, left_trigger, shaping, jerk, smoothing, posture) in [
        ("end_effector", 1.0, 0.0, true, 5000.0, 0.0, false),
        ("null_space", 0.0, 1.0, true, 5000.0, 0.0, false),
        (
            "baseline_end_effector_without_jerk",
            1.0,
            0.0,
            true,
            inf,
            0.0,
            false,
        ),
        (
            "baseline_null_space_without_jerk",
            0.0,
            1.0,
            true,
            inf,
            0.0,
            false,
        ),
        (
            "baseline_end_effector_without_shaping",
            1.0,
            0.0,
            false,
            5000.0,
            0.0,
            false,
        ),
        (
            "baseline_null_space_without_shaping",
            0.0,
            1.0,
            false,
            5000.0,
            0.0,
            false,
        ),
        (
            "end_effector_with_tremor_filter",
            1.0,
            0.0,
            true,
            5000.0,
            3.0,
            false,
        ),
        (
            "end_effector_with_posture_task",
            1.0,
            0.0,
            true,
            5000.0,
            0.0,
            true,
        ),
    ] {
        let mut config = TeleopConfig::default();
        config.shaping.enabled = shaping;
        config.shaping.jerk = jerk;
        config.shaping.smoothing_hz = smoothing;
        config.posture.enabled = posture;
        let mut cycle = cycling(
            Teleop::new(Chain::iiwa7(), config).unwrap(),
            right_trigger,
            left_trigger,
        );
        g.bench_function(name, |b| b.iter(&mut cycle));
    }
    g.finish();
}

/// One cycle of `teleop` per call, on an ideal plant (the robot follows the command, so no cycle
/// re-syncs): the right hand moving slowly so every cycle does real work, the left hand twisted
/// (group 1 selected), each clutched by its trigger value (after two released cycles: the clutch
/// needs a press edge); reset every 2 s, well inside the limits.
fn cycling(
    mut teleop: Teleop,
    right_trigger: f64,
    left_trigger: f64,
) -> impl FnMut() -> TeleopOutput {
    let level = [0.0, 0.0, 0.0, 1.0];
    let twist = UnitQuaternion::from_axis_angle(&Vector3::x_axis(), 0.5);
    let mut measured = MeasuredState::at_rest(&Q0);
    let mut seq = 0u64;
    move || {
        seq += 1;
        if seq % 2000 == 0 {
            teleop.reset();
            measured = MeasuredState::at_rest(&Q0);
        }
        let s = (seq % 2000) as f64 * 1e-4;
        // Released for the first cycles after a reset: the clutch engages on a press edge.
        let pressed = seq % 2000 >= 3;
        let (right_trigger, left_trigger) = if pressed {
            (right_trigger, left_trigger)
        } else {
            (0.0, 0.0)
        };
        let input = OperatorInput {
            seq,
            timestamp: 0.0,
            right: Hand::at([0.3 + s, -0.1, 1.0], level, right_trigger),
            left: Hand::at(
                [0.0, 0.3, 1.0],
                if seq % 2000 < 5 {
                    level
                } else {
                    [twist.i, twist.j, twist.k, twist.w]
                },
                left_trigger,
            ),
            group: Some(0),
        };
        let out = teleop.step(Some(black_box(&input)), &measured, 0.001);
        measured.q = out.q_cmd;
        out
    }
}

/// A table under the flange's reach, a shelf beside the elbow and a lamp above: the first two
/// inside the slow distance of the bench pose's links, so their exact distances are computed.
fn scene() -> Vec<ObstacleConfig> {
    vec![
        ObstacleConfig::cuboid("table", [0.8, 0.8, 0.04], [0.7, 0.0, 0.38]),
        ObstacleConfig::cuboid("shelf", [0.3, 0.05, 0.5], [0.3, 0.12, 0.6]),
        ObstacleConfig::capsule("lamp", 0.03, 0.3, [0.5, -0.4, 1.0]),
    ]
}

fn clearance(c: &mut Criterion) {
    let chain = Chain::iiwa7();
    let obstacles = scene();
    let mut g = c.benchmark_group("clearance");
    let mut model = Clearance::new(&chain, &ClearanceConfig::default(), &obstacles).unwrap();
    let mut frames = LinkFrames::new(&chain);
    chain.link_frames(&Q0, &mut frames).unwrap();
    g.bench_function("update_8_links_floor_3_obstacles_self", |b| {
        b.iter(|| model.update(&chain, black_box(&frames)))
    });
    for (name, on) in [
        ("baseline_step_without_clearance", false),
        ("step_with_clearance", true),
    ] {
        let mut config = TeleopConfig::default();
        config.clearance.floor = on;
        config.clearance.self_collision = on;
        let scene = if on { obstacles.clone() } else { Vec::new() };
        let teleop = Teleop::with_obstacles(Chain::iiwa7(), config, &scene).unwrap();
        let mut cycle = cycling(teleop, 1.0, 0.0);
        g.bench_function(name, |b| b.iter(&mut cycle));
    }
    g.finish();
}

criterion_group!(benches, step, clearance);
criterion_main!(benches);
