//! The null-space basis of J_p: J_p·N = 0 and NᵀN = I.
#![allow(clippy::needless_range_loop)] // index-heavy numerical checks read best with indices

mod common;

use common::iiwa_config;
use nalgebra::DMatrix;
use proptest::prelude::*;
use selfmotion_kinematics::{Chain, NullSpace};

fn check(q: &[f64]) -> Result<(), TestCaseError> {
    let jp = Chain::iiwa7().jacobian(q).unwrap().position();
    let null = NullSpace::of(&jp);
    prop_assert_eq!(null.dim(), 4);
    let n = null.basis().clone_owned();
    prop_assert_eq!(n.shape(), (7, 4));
    prop_assert!((jp.matrix().clone_owned() * &n).norm() < 1e-12);
    prop_assert!((n.transpose() * &n - DMatrix::identity(4, 4)).norm() < 1e-12);
    let p = null.projector().view((0, 0), (7, 7)).clone_owned();
    prop_assert!((&p * &p - &p).norm() < 1e-12);
    Ok(())
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(300))]
    #[test]
    fn basis_is_orthonormal_and_in_the_null_space(q in iiwa_config()) {
        check(&q)?;
    }
}

#[test]
fn basis_stays_valid_at_a_position_singularity() {
    // At the candle J_p has rank 1; the basis still lies in the (larger) null space.
    check(&[0.0; 7]).unwrap();
}

#[test]
fn null_space_spans_everything_orthogonal_to_jp_rows() {
    let jp = Chain::iiwa7()
        .jacobian(&[0.3, 0.7, -0.2, -1.1, 0.4, 0.9, 0.1])
        .unwrap()
        .position();
    let null = NullSpace::of(&jp);
    // Rank check: [J_pᵀ N] is a full 7 × 7 basis.
    let mut full = DMatrix::zeros(7, 7);
    full.view_mut((0, 0), (7, 3))
        .copy_from(&jp.matrix().transpose());
    full.view_mut((0, 3), (7, 4)).copy_from(&null.basis());
    assert!(full.determinant().abs() > 1e-6);
}
