//! Singular values and pseudo-inverses against nalgebra's dynamic SVD.
#![allow(clippy::needless_range_loop)] // index-heavy numerical checks read best with indices

mod common;

use common::iiwa_config;
use nalgebra::{DMatrix, Dim, Matrix, RawStorage, Vector6};
use proptest::prelude::*;
use selfmotion_kinematics::{Chain, Damping};

/// Any matrix or view as a dynamic matrix.
fn dm<R: Dim, C: Dim, S: RawStorage<f64, R, C>>(m: &Matrix<f64, R, C, S>) -> DMatrix<f64> {
    DMatrix::from_fn(m.nrows(), m.ncols(), |r, c| m[(r, c)])
}

fn reference_singular_values(m: DMatrix<f64>) -> Vec<f64> {
    let mut s: Vec<f64> = m
        .svd(false, false)
        .singular_values
        .iter()
        .copied()
        .collect();
    s.sort_by(|a, b| b.partial_cmp(a).unwrap());
    s
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(200))]

    #[test]
    fn singular_values_match_reference(q in iiwa_config()) {
        let j = Chain::iiwa7().jacobian(&q).unwrap();
        let d = j.decompose();
        let reference = reference_singular_values(dm(&j.matrix()));
        for (i, s) in reference.iter().enumerate() {
            prop_assert!((d.singular_values()[i] - s).abs() < 1e-7, "σ{i}: {} vs {s}", d.singular_values()[i]);
        }
        let jp = j.position();
        let dp = jp.decompose();
        let reference = reference_singular_values(dm(&jp.matrix()));
        for (i, s) in reference.iter().enumerate() {
            prop_assert!((dp.singular_values()[i] - s).abs() < 1e-7);
        }
        prop_assert!((d.manipulability() - reference_singular_values(dm(&j.matrix())).iter().product::<f64>()).abs() < 1e-7);
    }

    #[test]
    fn pseudo_inverse_satisfies_penrose_conditions(q in iiwa_config()) {
        // J·Jᵀ squares the condition number, so the identities hold to ~ε·κ²: check them where
        // the arm is away from a singularity (below σ_min = 0.01 controllers damp or halt).
        let j = Chain::iiwa7().jacobian(&q).unwrap();
        let d = j.decompose();
        prop_assume!(d.sigma_min() > 1e-2);
        let pinv = d.pseudo_inverse(&j);
        let a = dm(&j.matrix());
        let x = dm(&pinv.matrix());
        prop_assert!((&a * &x * &a - &a).norm() < 1e-8);
        prop_assert!((&x * &a * &x - &x).norm() < 1e-6 * x.norm().max(1.0));
        let ax = &a * &x;
        prop_assert!((&ax - ax.transpose()).norm() < 1e-8);
    }

    #[test]
    fn damped_inverse_matches_closed_form(q in iiwa_config(), threshold in 0.01f64..2.0, lambda_max in 0.01f64..0.5) {
        let j = Chain::iiwa7().jacobian(&q).unwrap();
        let d = j.decompose();
        let damping = Damping { threshold, lambda_max };
        let dls = d.damped_pseudo_inverse(&j, &damping);
        let l2 = damping.lambda_squared(d.sigma_min());
        prop_assert_eq!(dls.lambda_squared(), l2);
        let a = dm(&j.matrix());
        let expected = if l2 > 0.0 {
            a.transpose() * (&a * a.transpose() + DMatrix::identity(6, 6) * l2).try_inverse().unwrap()
        } else {
            a.clone().pseudo_inverse(1e-12).unwrap()
        };
        prop_assert!((dm(&dls.matrix()) - expected).norm() < 1e-6);
    }
}

#[test]
fn stretched_out_arm_is_singular() {
    let chain = Chain::iiwa7();
    // The candle (everything straight up) and a stretched arm leaning sideways.
    for q in [[0.0; 7], [0.7, 0.9, -0.4, 0.0, 0.3, 0.0, 1.0]] {
        let j = chain.jacobian(&q).unwrap();
        let d = j.decompose();
        assert!(d.sigma_min() < 1e-6, "σ_min = {} at {q:?}", d.sigma_min());
        assert!(j.position().decompose().sigma_min() < 1e-6);
        assert!(d.condition_number() > 1e5);
    }
    let bent = chain
        .jacobian(&[0.0, 0.5, 0.0, -1.2, 0.0, 0.7, 0.0])
        .unwrap()
        .decompose();
    assert!(bent.sigma_min() > 1e-2);
}

#[test]
fn sigma_min_falls_continuously_towards_stretch() {
    let chain = Chain::iiwa7();
    let mut last = f64::INFINITY;
    for k in (1..=10).rev() {
        let a4 = -0.1 * k as f64;
        let s = chain.position_svd_at(&[0.0, 0.4, 0.0, a4, 0.0, 0.3, 0.0]);
        assert!(s < last, "σ_min should fall as the elbow straightens");
        last = s;
    }
}

trait PositionSigma {
    fn position_svd_at(&self, q: &[f64]) -> f64;
}
impl PositionSigma for Chain {
    fn position_svd_at(&self, q: &[f64]) -> f64 {
        self.jacobian(q).unwrap().position().decompose().sigma_min()
    }
}

#[test]
fn damping_ramps_in_below_threshold() {
    let chain = Chain::iiwa7();
    let q = [0.0, 0.3, 0.0, -0.05, 0.0, 0.2, 0.0]; // almost stretched
    let j = chain.jacobian(&q).unwrap();
    let d = j.decompose();
    let damping = Damping {
        threshold: 0.2,
        lambda_max: 0.1,
    };
    assert!(d.sigma_min() < damping.threshold);
    let dls = d.damped_pseudo_inverse(&j, &damping);
    let plain = d.pseudo_inverse(&j);
    assert!(dls.lambda_squared() > 0.0);
    let dx = Vector6::new(0.0, 0.0, 0.01, 0.0, 0.0, 0.0);
    // Damping bounds the joint step that a plain inverse blows up near a singularity.
    assert!(dls.apply(&dx).norm() < plain.apply(&dx).norm());
}
