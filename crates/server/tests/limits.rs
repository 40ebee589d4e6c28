//! The limit helpers on their own (as moveit_servo tests its `utils/common` helpers): velocity
//! scaling, the halt policy, the clamp, the damped policy; plus property tests.

use nalgebra::Vector6;
use proptest::prelude::*;
use selfmotion_kinematics::{Chain, Damping, JointVector};
use selfmotion_server::StatusCode;
use selfmotion_server::core::limits::{
    clamp_step, damped_step, halt_at_limits, scale_to_velocity_limits,
};

fn vector(v: [f64; 7]) -> JointVector {
    selfmotion_kinematics::joint_vector(&v)
}

#[test]
fn velocity_scaling_keeps_a_slow_step_unchanged() {
    let chain = Chain::iiwa7();
    let mut dq = vector([1e-4; 7]);
    let before = dq;
    assert_eq!(scale_to_velocity_limits(&mut dq, &chain, 0.001), 1.0);
    assert_eq!(dq, before);
}

#[test]
fn velocity_scaling_shrinks_the_whole_step_by_the_worst_joint() {
    let chain = Chain::iiwa7();
    let mut dq = vector([0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0]);
    dq[2] = 0.01; // 10 rad/s on A3
    dq[4] = 0.001;
    let scale = scale_to_velocity_limits(&mut dq, &chain, 0.001);
    let limit = chain.joints()[2].limits.velocity * 0.001;
    assert!((dq[2] - limit).abs() < 1e-15);
    assert!((dq[4] - 0.001 * scale).abs() < 1e-15, "direction kept");
}

#[test]
fn halt_stops_exactly_on_the_first_limit_and_names_the_joint() {
    let chain = Chain::iiwa7();
    let mut q = vector([0.0; 7]);
    let upper = chain.joints()[1].limits.upper;
    q[1] = upper - 0.001;
    let mut dq = vector([0.0; 7]);
    dq[1] = 0.004;
    dq[0] = 0.002;
    let status = halt_at_limits(&mut dq, &q, &chain);
    assert_eq!(status.code, StatusCode::HaltJointLimit);
    assert_eq!(status.joint, Some(1));
    assert!((q[1] + dq[1] - upper).abs() < 1e-15);
    assert!(
        (dq[0] - 0.0005).abs() < 1e-15,
        "the whole step is shortened"
    );
}

#[test]
fn halt_at_a_limit_refuses_to_go_further_but_lets_the_arm_leave() {
    let chain = Chain::iiwa7();
    let mut q = vector([0.0; 7]);
    q[3] = chain.joints()[3].limits.lower;
    let mut into = vector([0.0; 7]);
    into[3] = -0.001;
    assert_eq!(
        halt_at_limits(&mut into, &q, &chain).code,
        StatusCode::HaltJointLimit
    );
    assert_eq!(into[3], 0.0);
    let mut away = vector([0.0; 7]);
    away[3] = 0.001;
    assert!(halt_at_limits(&mut away, &q, &chain).code == StatusCode::Ok);
    assert_eq!(away[3], 0.001);
}

#[test]
fn clamp_keeps_every_joint_inside_its_limits() {
    let chain = Chain::iiwa7();
    let next = clamp_step(&vector([0.0; 7]), &vector([10.0; 7]), &chain);
    for (i, j) in chain.joints().iter().enumerate() {
        assert_eq!(next[i], j.limits.upper);
    }
}

#[test]
fn damped_step_locks_a_joint_that_would_cross_its_limit() {
    let chain = Chain::iiwa7();
    let mut q = vector([0.0, 0.6, 0.0, -1.2, 0.0, 0.9, 0.0]);
    q[5] = chain.joints()[5].limits.upper - 1e-5;
    let j = chain.jacobian(&q.as_slice()[..7]).unwrap();
    // Ask for the flange motion that A6 alone would give, at full speed.
    let mut a6 = vector([0.0; 7]);
    a6[5] = 1.0;
    let xdot: Vector6<f64> = j.apply(&a6);
    let damping = Damping {
        threshold: 0.08,
        lambda_max: 0.06,
    };
    let (dq, status) = damped_step(&chain, &q, &j, &xdot, &damping, 0.001);
    assert_eq!(status.code, StatusCode::JointLimitActive);
    assert_eq!(status.joint, Some(5));
    assert!(q[5] + dq[5] <= chain.joints()[5].limits.upper + 1e-15);
}

proptest! {
    #[test]
    fn scaled_and_halted_steps_respect_velocity_and_position_limits(
        q in prop::array::uniform7(-2.0f64..2.0),
        dq in prop::array::uniform7(-0.05f64..0.05),
        dt in 1e-4f64..0.01,
    ) {
        let chain = Chain::iiwa7();
        let mut q = vector(q);
        for (i, j) in chain.joints().iter().enumerate() {
            q[i] = j.limits.clamp(q[i]);
        }
        let mut dq = vector(dq);
        scale_to_velocity_limits(&mut dq, &chain, dt);
        halt_at_limits(&mut dq, &q, &chain);
        for (i, j) in chain.joints().iter().enumerate() {
            prop_assert!(dq[i].abs() <= j.limits.velocity * dt * (1.0 + 1e-12));
            prop_assert!(q[i] + dq[i] <= j.limits.upper + 1e-12);
            prop_assert!(q[i] + dq[i] >= j.limits.lower - 1e-12);
        }
    }
}
