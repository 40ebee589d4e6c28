//! Loading chains from URDF: the embedded iiwa and every malformed-file error.
#![allow(clippy::needless_range_loop)] // index-heavy numerical checks read best with indices

mod common;

use common::fixture;
use selfmotion_kinematics::{Chain, JointKind, ModelError};

#[test]
fn embedded_iiwa7_has_seven_limited_joints() {
    let chain = Chain::iiwa7();
    assert_eq!(chain.dof(), 7);
    let names: Vec<_> = chain.joints().iter().map(|j| j.name.as_str()).collect();
    assert_eq!(names, ["A1", "A2", "A3", "A4", "A5", "A6", "A7"]);
    let deg = |d: f64| d.to_radians();
    let upper = [170.0, 120.0, 170.0, 120.0, 170.0, 120.0, 175.0].map(deg);
    let velocity = [98.0, 98.0, 100.0, 130.0, 140.0, 180.0, 180.0].map(deg);
    for i in 0..7 {
        assert!((chain.upper()[i] - upper[i]).abs() < 1e-9);
        assert!((chain.lower()[i] + upper[i]).abs() < 1e-9);
        assert!((chain.velocity_limits()[i] - velocity[i]).abs() < 1e-9);
        assert_eq!(chain.joints()[i].kind, JointKind::Revolute);
    }
    assert_eq!(
        chain.effort_limits(),
        &[176.0, 176.0, 110.0, 110.0, 110.0, 40.0, 40.0]
    );
    assert_eq!(
        chain.joints()[3].axis,
        nalgebra::Vector3::new(0.0, -1.0, 0.0)
    );
    assert_eq!(chain.segment_count(), 8);
    assert_eq!(chain.link_names().last(), Some("link_ee"));
}

#[test]
fn urdf_file_on_disk_is_the_embedded_one() {
    let path = concat!(env!("CARGO_MANIFEST_DIR"), "/../../urdf/iiwa7.urdf");
    let from_file = Chain::from_urdf_file(path, "link_0", "link_ee").unwrap();
    assert_eq!(from_file, Chain::iiwa7());
}

#[test]
fn sub_chain_between_inner_links_loads() {
    let chain =
        Chain::from_urdf_str(selfmotion_kinematics::IIWA7_URDF, "link_2", "link_5").unwrap();
    let names: Vec<_> = chain.joints().iter().map(|j| j.name.as_str()).collect();
    assert_eq!(names, ["A3", "A4", "A5"]);
}

#[test]
fn unknown_link_is_named() {
    let err =
        Chain::from_urdf_str(selfmotion_kinematics::IIWA7_URDF, "link_0", "gripper").unwrap_err();
    assert_eq!(
        err,
        ModelError::UnknownLink {
            link: "gripper".into()
        }
    );
}

#[test]
fn tip_below_base_is_a_broken_chain() {
    let err =
        Chain::from_urdf_str(selfmotion_kinematics::IIWA7_URDF, "link_ee", "link_0").unwrap_err();
    assert!(matches!(err, ModelError::BrokenChain { .. }), "{err}");
}

#[test]
fn disconnected_links_are_a_broken_chain() {
    let err = Chain::from_urdf_file(fixture("broken_chain.urdf"), "base", "tool").unwrap_err();
    assert_eq!(
        err,
        ModelError::BrokenChain {
            base: "base".into(),
            tip: "tool".into(),
            at: "l2".into()
        }
    );
}

#[test]
fn revolute_without_limit_names_the_joint() {
    let err = Chain::from_urdf_file(fixture("missing_limit.urdf"), "base", "tool").unwrap_err();
    assert!(
        matches!(&err, ModelError::MissingLimits { joint, .. } if joint == "j2"),
        "{err}"
    );
}

#[test]
fn inverted_limits_name_the_joint() {
    let err = Chain::from_urdf_file(fixture("inverted_limits.urdf"), "base", "tool").unwrap_err();
    assert!(
        matches!(&err, ModelError::InvalidLimits { joint, .. } if joint == "elbow"),
        "{err}"
    );
}

#[test]
fn prismatic_joint_on_chain_is_refused() {
    let err = Chain::from_urdf_file(fixture("prismatic.urdf"), "base", "tool").unwrap_err();
    assert_eq!(
        err,
        ModelError::UnsupportedJoint {
            joint: "slide".into(),
            kind: "prismatic".into()
        }
    );
}

#[test]
fn floating_joint_on_chain_is_refused() {
    let err = Chain::from_urdf_file(fixture("floating.urdf"), "base", "tool").unwrap_err();
    assert_eq!(
        err,
        ModelError::UnsupportedJoint {
            joint: "free".into(),
            kind: "floating".into()
        }
    );
}

#[test]
fn zero_axis_is_refused() {
    let err = Chain::from_urdf_file(fixture("zero_axis.urdf"), "base", "tool").unwrap_err();
    assert!(
        matches!(&err, ModelError::InvalidAxis { joint, .. } if joint == "j1"),
        "{err}"
    );
}

#[test]
fn malformed_xml_is_a_parse_error() {
    let err = Chain::from_urdf_file(fixture("not_xml.urdf"), "a", "a").unwrap_err();
    assert!(matches!(err, ModelError::Parse(_)), "{err}");
    let err = Chain::from_urdf_file(fixture("does_not_exist.urdf"), "a", "b").unwrap_err();
    assert!(matches!(err, ModelError::Parse(_)), "{err}");
}

#[test]
fn no_movable_joint_is_refused() {
    let err =
        Chain::from_urdf_str(selfmotion_kinematics::IIWA7_URDF, "link_7", "link_ee").unwrap_err();
    assert!(matches!(err, ModelError::NoJoints { .. }), "{err}");
}

#[test]
fn branches_off_the_chain_and_continuous_joints_are_fine() {
    // The prismatic finger hangs off the tool, outside the chain; j1 is continuous; origins rotate.
    let chain = Chain::from_urdf_file(fixture("branched_continuous.urdf"), "base", "tool").unwrap();
    assert_eq!(chain.dof(), 2);
    assert_eq!(chain.joints()[0].kind, JointKind::Continuous);
    assert_eq!(chain.lower()[0], f64::NEG_INFINITY);
    assert_eq!(chain.upper()[0], f64::INFINITY);
    assert!((chain.joints()[1].axis.norm() - 1.0).abs() < 1e-12);
}
