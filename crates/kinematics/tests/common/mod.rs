//! Helpers shared by the kinematics integration tests.
#![allow(dead_code)]

use proptest::prelude::*;
use selfmotion_kinematics::Chain;
use std::path::PathBuf;

/// A broken or unusual URDF from the repository's `tests/urdf/` folder.
pub fn fixture(name: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("../../tests/urdf")
        .join(name)
}

/// Random iiwa configurations strictly inside the joint limits.
pub fn iiwa_config() -> impl Strategy<Value = [f64; 7]> {
    let chain = Chain::iiwa7();
    let ranges: Vec<_> = chain
        .lower()
        .iter()
        .zip(chain.upper())
        .map(|(&l, &u)| (l * 0.98)..(u * 0.98))
        .collect();
    ranges.prop_map(|v| {
        let mut q = [0.0; 7];
        q.copy_from_slice(&v);
        q
    })
}

/// Flange position from the iiwa's standard DH parameters (shared/robot/iiwa7.md), an
/// implementation independent of the URDF walk. The DH z axes already carry the URDF axis signs.
pub fn dh_flange_position(q: &[f64; 7]) -> nalgebra::Vector3<f64> {
    use std::f64::consts::FRAC_PI_2;
    let d = [0.34, 0.0, 0.40, 0.0, 0.40, 0.0, 0.126];
    let alpha = [
        -FRAC_PI_2, FRAC_PI_2, FRAC_PI_2, -FRAC_PI_2, -FRAC_PI_2, FRAC_PI_2, 0.0,
    ];
    let sign = [1.0; 7];
    let mut t = nalgebra::Matrix4::<f64>::identity();
    for i in 0..7 {
        let (st, ct) = (sign[i] * q[i]).sin_cos();
        let (sa, ca) = alpha[i].sin_cos();
        #[rustfmt::skip]
        let a = nalgebra::Matrix4::new(
            ct, -st * ca, st * sa, 0.0,
            st, ct * ca, -ct * sa, 0.0,
            0.0, sa, ca, d[i],
            0.0, 0.0, 0.0, 1.0,
        );
        t *= a;
    }
    nalgebra::Vector3::new(t[(0, 3)], t[(1, 3)], t[(2, 3)])
}
