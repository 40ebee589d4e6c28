//! Joint-limit helpers.
#![allow(clippy::needless_range_loop)] // index-heavy numerical checks read best with indices

use selfmotion_kinematics::{Chain, JointLimits, LimitSide};

#[test]
fn normalized_position_spans_zero_to_one() {
    let chain = Chain::iiwa7();
    let a4 = chain.joints()[3].limits;
    assert_eq!(a4.normalized(a4.lower), 0.0);
    assert_eq!(a4.normalized(a4.upper), 1.0);
    assert!((a4.normalized(0.0) - 0.5).abs() < 1e-15);
    assert_eq!(a4.normalized(10.0), 1.0);
}

#[test]
fn nearest_limit_and_margin() {
    let l = JointLimits {
        lower: -2.0,
        upper: 1.0,
        velocity: 1.0,
        effort: 0.0,
    };
    assert_eq!(
        l.nearest_limit(0.9),
        Some((LimitSide::Upper, 0.09999999999999998))
    );
    assert_eq!(l.nearest_limit(-1.0), Some((LimitSide::Lower, 1.0)));
    assert_eq!(l.margin(1.5), -0.5);
    assert_eq!(l.clamp(7.0), 1.0);
}

#[test]
fn unbounded_joint_has_no_nearest_limit() {
    let l = JointLimits {
        lower: f64::NEG_INFINITY,
        upper: f64::INFINITY,
        velocity: 1.0,
        effort: 0.0,
    };
    assert!(!l.is_bounded());
    assert_eq!(l.nearest_limit(3.0), None);
    assert_eq!(l.normalized(3.0), 0.5);
    assert_eq!(l.margin(3.0), f64::INFINITY);
}
