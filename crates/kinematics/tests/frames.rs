//! Forward kinematics against known poses and an independent DH implementation.
#![allow(clippy::needless_range_loop)] // index-heavy numerical checks read best with indices

mod common;

use common::{dh_flange_position, iiwa_config};
use nalgebra::Vector3;
use proptest::prelude::*;
use selfmotion_kinematics::{Chain, KinematicsError, LinkFrames};

#[test]
fn flange_at_1266_mm_at_zero_pose() {
    let flange = Chain::iiwa7().flange_pose(&[0.0; 7]).unwrap();
    assert!((flange.translation.vector - Vector3::new(0.0, 0.0, 1.266)).norm() < 1e-12);
    assert!((flange.rotation.matrix() - nalgebra::Matrix3::identity()).norm() < 1e-12);
}

#[test]
fn shoulder_elbow_wrist_heights_at_zero_pose() {
    let chain = Chain::iiwa7();
    let mut frames = LinkFrames::new(&chain);
    chain.link_frames(&[0.0; 7], &mut frames).unwrap();
    let z: Vec<f64> = frames.as_slice().iter().map(|f| f.translation.z).collect();
    // link_2 at the shoulder (A2), link_4 at the elbow (A4), link_6 at the wrist (A6).
    assert!((z[1] - 0.34).abs() < 1e-12);
    assert!((z[3] - 0.74).abs() < 1e-12);
    assert!((z[5] - 1.14).abs() < 1e-12);
    assert_eq!(frames.flange(), frames.as_slice().last().unwrap());
}

#[test]
fn elbow_bend_moves_flange_the_right_way() {
    // A4 turns about −y: a positive A4 tips the forearm towards −x.
    let flange = Chain::iiwa7()
        .flange_pose(&[0.0, 0.0, 0.0, std::f64::consts::FRAC_PI_2, 0.0, 0.0, 0.0])
        .unwrap();
    assert!((flange.translation.vector - Vector3::new(-0.526, 0.0, 0.74)).norm() < 1e-12);
}

#[test]
fn wrong_length_and_nan_are_refused() {
    let chain = Chain::iiwa7();
    assert_eq!(
        chain.flange_pose(&[0.0; 6]).unwrap_err(),
        KinematicsError::DofMismatch {
            expected: 7,
            got: 6
        }
    );
    let mut q = [0.0; 7];
    q[4] = f64::NAN;
    assert_eq!(
        chain.flange_pose(&q).unwrap_err(),
        KinematicsError::NonFinite { index: 4 }
    );
    q[4] = f64::INFINITY;
    assert_eq!(
        chain.jacobian(&q).unwrap_err(),
        KinematicsError::NonFinite { index: 4 }
    );
}

proptest! {
    #[test]
    fn flange_position_matches_dh(q in iiwa_config()) {
        let p = Chain::iiwa7().flange_pose(&q).unwrap().translation.vector;
        prop_assert!((p - dh_flange_position(&q)).norm() < 1e-12);
    }

    #[test]
    fn link_frames_end_at_flange_pose(q in iiwa_config()) {
        let chain = Chain::iiwa7();
        let mut frames = LinkFrames::new(&chain);
        chain.link_frames(&q, &mut frames).unwrap();
        prop_assert_eq!(*frames.flange(), chain.flange_pose(&q).unwrap());
    }
}
