//! The geometric Jacobian against finite differences of forward kinematics.
#![allow(clippy::needless_range_loop)] // index-heavy numerical checks read best with indices

mod common;

use common::{fixture, iiwa_config};
use nalgebra::{IsometryMatrix3, Vector3};
use proptest::prelude::*;
use selfmotion_kinematics::Chain;

/// Central-difference Jacobian column `k`: linear velocity, and angular velocity from
/// `[ω]× = (dR/dq)·Rᵀ` with `dR/dq` by central differences.
fn finite_difference_column(chain: &Chain, q: &[f64], k: usize, h: f64) -> [f64; 6] {
    let mut plus = q.to_vec();
    let mut minus = q.to_vec();
    plus[k] += h;
    minus[k] -= h;
    let a: IsometryMatrix3<f64> = chain.flange_pose(&plus).unwrap();
    let b: IsometryMatrix3<f64> = chain.flange_pose(&minus).unwrap();
    let v = (a.translation.vector - b.translation.vector) / (2.0 * h);
    let r0 = chain.flange_pose(q).unwrap().rotation;
    let s = (a.rotation.matrix() - b.rotation.matrix()) * r0.matrix().transpose() / (2.0 * h);
    let w = Vector3::new(
        s[(2, 1)] - s[(1, 2)],
        s[(0, 2)] - s[(2, 0)],
        s[(1, 0)] - s[(0, 1)],
    ) / 2.0;
    [v.x, v.y, v.z, w.x, w.y, w.z]
}

fn assert_matches_finite_differences(chain: &Chain, q: &[f64]) -> Result<(), TestCaseError> {
    let j = chain.jacobian(q).unwrap();
    for k in 0..chain.dof() {
        let fd = finite_difference_column(chain, q, k, 1e-5);
        for r in 0..6 {
            let analytic = j.matrix()[(r, k)];
            prop_assert!(
                (analytic - fd[r]).abs() < 1e-7,
                "J[{r},{k}] = {analytic}, fd = {}",
                fd[r]
            );
        }
    }
    Ok(())
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(200))]

    #[test]
    fn iiwa_jacobian_matches_finite_differences(q in iiwa_config()) {
        assert_matches_finite_differences(&Chain::iiwa7(), &q)?;
    }

    #[test]
    fn general_axes_and_rotated_origins_match_finite_differences(a in -3.0f64..3.0, b in -1.9f64..1.9) {
        let chain = Chain::from_urdf_file(fixture("branched_continuous.urdf"), "base", "tool").unwrap();
        assert_matches_finite_differences(&chain, &[a, b])?;
    }

    #[test]
    fn position_jacobian_is_the_linear_rows(q in iiwa_config()) {
        let j = Chain::iiwa7().jacobian(&q).unwrap();
        let jp = j.position();
        prop_assert_eq!(jp.matrix().clone_owned(), j.matrix().rows(0, 3).clone_owned());
    }

    #[test]
    fn jacobian_from_frames_equals_direct(q in iiwa_config()) {
        let chain = Chain::iiwa7();
        let mut frames = selfmotion_kinematics::LinkFrames::new(&chain);
        chain.link_frames(&q, &mut frames).unwrap();
        prop_assert_eq!(chain.jacobian_from_frames(&frames), chain.jacobian(&q).unwrap());
    }
}
