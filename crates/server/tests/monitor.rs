//! The monitor on its own: limit states, colours, the edge-triggered haptic pulse and the hints.

use selfmotion_kinematics::{Chain, JointGroups, KinematicsState};
use selfmotion_server::{
    BarColor, Feedback, JointStatus, Mode, Monitor, MonitorConfig, Side, Status, StatusCode,
};

const THRESHOLDS: (f64, f64) = (0.02, 0.01);

fn kinematics_at(q: &[f64]) -> (Chain, KinematicsState) {
    let chain = Chain::iiwa7();
    let mut kin = KinematicsState::new(&chain, JointGroups::iiwa_thesis());
    kin.update(&chain, q).unwrap();
    (chain, kin)
}

/// The feedback of a fresh monitor at `q` after a cycle in `mode` with `status`.
fn feedback_at(q: &[f64], mode: Mode, status: Status) -> Feedback {
    let (chain, kin) = kinematics_at(q);
    Monitor::default().evaluate(
        &chain,
        &kin,
        &MonitorConfig::default(),
        THRESHOLDS,
        mode,
        status,
    )
}

#[test]
fn joints_away_from_their_limits_are_ok_and_green() {
    let fb = feedback_at(
        &[0.0, 0.6, 0.0, -1.2, 0.0, 0.9, 0.0],
        Mode::EndEffector,
        Status::OK,
    );
    assert_eq!(fb.dof, 7);
    for j in &fb.joints[..7] {
        assert_eq!(j.state, JointStatus::Ok);
        assert_eq!(j.color, BarColor::Green);
        assert!((0.0..=1.0).contains(&j.normalized));
    }
    assert!(fb.haptic.is_none());
}

#[test]
fn a_joint_at_its_upper_limit_is_red_and_pulses_once() {
    let upper = Chain::iiwa7().joints()[0].limits.upper;
    let (chain, kin) = kinematics_at(&[upper, 0.6, 0.0, -1.2, 0.0, 0.9, 0.0]);
    let mut monitor = Monitor::default();
    let config = MonitorConfig::default();
    let first = monitor.evaluate(
        &chain,
        &kin,
        &config,
        THRESHOLDS,
        Mode::EndEffector,
        Status::OK,
    );
    assert_eq!(first.joints[0].state, JointStatus::AtUpper);
    assert_eq!(first.joints[0].color, BarColor::Red);
    let pulse = first.haptic.expect("a pulse when the limit is reached");
    assert_eq!(pulse.hand, Side::Right);
    assert_eq!(pulse.amplitude, config.haptic_amplitude);
    // Edge-triggered: no second pulse while the joint stays at the limit.
    let second = monitor.evaluate(
        &chain,
        &kin,
        &config,
        THRESHOLDS,
        Mode::EndEffector,
        Status::OK,
    );
    assert!(second.haptic.is_none());
    // In null-space mode the pulse goes to the left hand.
    let mut fresh = Monitor::default();
    let left = fresh.evaluate(
        &chain,
        &kin,
        &config,
        THRESHOLDS,
        Mode::NullSpace,
        Status::OK,
    );
    assert_eq!(left.haptic.map(|p| p.hand), Some(Side::Left));
}

#[test]
fn a_joint_within_the_near_band_is_near() {
    let chain = Chain::iiwa7();
    let near = chain.joints()[3].limits.lower + 5f64.to_radians();
    let fb = feedback_at(
        &[0.0, 0.6, 0.0, near, 0.0, 0.9, 0.0],
        Mode::Hold,
        Status::OK,
    );
    assert_eq!(fb.joints[3].state, JointStatus::Near);
    assert_eq!(fb.joints[3].color, BarColor::Green);
}

#[test]
fn the_halting_joint_is_red_even_before_it_reaches_the_limit() {
    let status = Status::at_joint(StatusCode::HaltJointLimit, 5);
    let fb = feedback_at(
        &[0.0, 0.6, 0.0, -1.2, 0.0, 0.9, 0.0],
        Mode::EndEffector,
        status,
    );
    assert_eq!(fb.joints[5].color, BarColor::Red);
    assert!(fb.haptic.is_some());
}

#[test]
fn a_singular_arm_turns_every_free_bar_magenta() {
    // A4 = 0 stretches the arm: the full Jacobian loses rank.
    let fb = feedback_at(
        &[0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0],
        Mode::EndEffector,
        Status::OK,
    );
    assert!(fb.singular);
    assert!(fb.joints[..7].iter().all(|j| j.color == BarColor::Magenta));
}

#[test]
fn hints_point_each_group_away_from_the_joint_nearest_its_limit() {
    // A6 near its upper limit: groups that move A6 hint the direction that lowers it.
    let chain = Chain::iiwa7();
    let a6 = chain.joints()[5].limits.upper - 0.05;
    let q = [0.0, 0.6, 0.0, -1.2, 0.0, a6, 0.0];
    let fb = feedback_at(&q, Mode::NullSpace, Status::OK);
    let (_, kin) = kinematics_at(&q);
    for (g, v) in kin.group_vectors().iter().enumerate() {
        let hint = fb.hints[g];
        if v.available && v.vector[5].abs() > 1e-6 {
            assert!(f64::from(hint) * v.vector[5] < 0.0, "group {g}");
        } else {
            assert_eq!(hint, 0, "group {g}");
        }
    }
}
