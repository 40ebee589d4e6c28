//! Joint-group vectors (thesis eq. 11–12): purity, flange stillness, sign continuity.
#![allow(clippy::needless_range_loop)] // index-heavy numerical checks read best with indices

mod common;

use common::iiwa_config;
use proptest::prelude::*;
use selfmotion_kinematics::{
    Chain, GroupError, GroupVectors, JointGroups, JointVector, KinematicsState, NullSpace,
};

fn state_at(q: &[f64]) -> KinematicsState {
    let chain = Chain::iiwa7();
    let mut s = KinematicsState::new(&chain, JointGroups::iiwa_thesis());
    s.update(&chain, q).unwrap();
    s
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(200))]

    #[test]
    fn shoulder_group_moves_only_a1_to_a3_and_keeps_flange_still(q in iiwa_config()) {
        let chain = Chain::iiwa7();
        let s = state_at(&q);
        let g = s.group_vectors().get(0).unwrap();
        prop_assume!(s.position_svd().sigma_min() > 1e-3);
        prop_assert!(g.available);
        prop_assert!((g.vector.norm() - 1.0).abs() < 1e-12);
        prop_assert!(g.residual < 1e-9, "residual {}", g.residual);
        for k in 3..7 {
            prop_assert!(g.vector[k].abs() < 1e-9);
        }
        // First order: J_p·v = 0, so a step h moves the flange by O(h²).
        prop_assert!(s.position_jacobian().apply(&g.vector).norm() < 1e-12);
        let h = 1e-4;
        let p0 = chain.flange_pose(&q).unwrap().translation.vector;
        let mut qh = q;
        for k in 0..7 { qh[k] += h * g.vector[k]; }
        let moved = (chain.flange_pose(&qh).unwrap().translation.vector - p0).norm();
        prop_assert!(moved < 10.0 * h * h, "flange moved {moved} for a step of {h}");
    }

    #[test]
    fn wrist_roll_group_is_plus_or_minus_e7(q in iiwa_config()) {
        let g = *state_at(&q).group_vectors().get(3).unwrap();
        prop_assert!(g.available);
        prop_assert!((g.vector[6].abs() - 1.0).abs() < 1e-12);
        prop_assert!(g.residual < 1e-9);
    }

    #[test]
    fn every_group_vector_is_a_unit_null_motion(q in iiwa_config()) {
        let s = state_at(&q);
        for g in s.group_vectors().iter().filter(|g| g.available) {
            prop_assert!((g.vector.norm() - 1.0).abs() < 1e-12);
            prop_assert!(s.position_jacobian().apply(&g.vector).norm() < 1e-10);
            prop_assert!((0.0..=1.0).contains(&g.residual));
        }
    }

    #[test]
    fn group_vector_is_the_purest_null_motion(q in iiwa_config(), a in proptest::collection::vec(-1.0f64..1.0, 4)) {
        // No other unit null-space vector has a smaller out-of-group part.
        let s = state_at(&q);
        let groups = JointGroups::iiwa_thesis();
        let coeffs = nalgebra::Vector4::from_column_slice(&a);
        prop_assume!(coeffs.norm() > 1e-3);
        let other: JointVector = s.nullspace().padded_basis().fixed_columns::<4>(0) * coeffs.normalize();
        for (gi, group) in groups.iter().enumerate() {
            let out: f64 = (0..7).filter(|j| !group.contains(*j)).map(|j| other[j] * other[j]).sum::<f64>().sqrt();
            prop_assert!(s.group_vectors().get(gi).unwrap().residual <= out + 1e-9);
        }
    }
}

#[test]
fn elbow_group_is_impure_in_general_poses() {
    let s = state_at(&[0.3, 0.7, -0.2, -1.1, 0.4, 0.9, 0.1]);
    let g = s.group_vectors().get(1).unwrap();
    assert!(g.available && g.residual > 1e-3 && g.residual < 1.0);
}

#[test]
fn signs_stay_continuous_along_a_self_motion() {
    // Follow group 1 for 2 rad in small steps: consecutive vectors never flip.
    let chain = Chain::iiwa7();
    let groups = JointGroups::iiwa_thesis();
    let mut s = KinematicsState::new(&chain, groups);
    let mut q = [0.1, 0.6, 0.0, -1.3, 0.2, 0.8, 0.0];
    s.update(&chain, &q).unwrap();
    let mut previous = s
        .group_vectors()
        .iter()
        .map(|g| g.vector)
        .collect::<Vec<_>>();
    let step = 0.01;
    for _ in 0..200 {
        let v = s.group_vectors().get(0).unwrap().vector;
        for k in 0..7 {
            q[k] += step * v[k];
        }
        s.update(&chain, &q).unwrap();
        for (g, prev) in s.group_vectors().iter().zip(&previous) {
            if g.available {
                assert!(g.vector.dot(prev) > 0.5, "a group vector flipped sign");
            }
        }
        previous = s.group_vectors().iter().map(|g| g.vector).collect();
    }
}

#[test]
fn initial_sign_makes_the_largest_in_group_component_positive() {
    let chain = Chain::iiwa7();
    let q = [0.3, 0.7, -0.2, -1.1, 0.4, 0.9, 0.1];
    let jp = chain.jacobian(&q).unwrap().position();
    let groups = JointGroups::iiwa_thesis();
    let mut v = GroupVectors::new(&groups);
    v.update(&NullSpace::of(&jp), &groups);
    for (g, group) in v.iter().zip(groups.iter()) {
        let largest = group
            .joints()
            .map(|j| g.vector[j])
            .fold(0.0f64, |a, b| if b.abs() > a.abs() { b } else { a });
        assert!(largest > 0.0);
    }
    assert_eq!(v.get(3).unwrap().vector[6], 1.0);
}

#[test]
fn a_single_non_redundant_joint_cannot_move_alone() {
    // A4 alone changes the shoulder–wrist distance: no null-space motion uses only A4... but
    // as a group it still gets the null-space motion that moves A4 the most, unless that is zero.
    let chain = Chain::iiwa7();
    let groups = JointGroups::new(7, &[&[3]]).unwrap();
    let mut s = KinematicsState::new(&chain, groups);
    s.update(&chain, &[0.3, 0.7, -0.2, -1.1, 0.4, 0.9, 0.1])
        .unwrap();
    let g = s.group_vectors().get(0).unwrap();
    assert!(!g.available || g.residual > 0.5);
}

#[test]
fn invalid_groups_are_typed_errors() {
    assert_eq!(
        JointGroups::new(7, &[&[]]).unwrap_err(),
        GroupError::Empty { group: 0 }
    );
    assert_eq!(
        JointGroups::new(7, &[&[0, 1], &[2, 7]]).unwrap_err(),
        GroupError::JointOutOfRange {
            group: 1,
            index: 7,
            dof: 7
        }
    );
    assert_eq!(
        JointGroups::new(7, &[&[1, 1]]).unwrap_err(),
        GroupError::Duplicate { group: 0, index: 1 }
    );
    assert_eq!(
        JointGroups::new(3, &[&[0]]).unwrap_err(),
        GroupError::NoNullSpace { dof: 3 }
    );
    let nine: Vec<&[usize]> = vec![&[0]; 9];
    assert!(matches!(
        JointGroups::new(7, &nine).unwrap_err(),
        GroupError::TooMany { count: 9, .. }
    ));
}
