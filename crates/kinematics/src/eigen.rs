//! A small cyclic-Jacobi eigen solver for symmetric matrices held in fixed-size storage.
//!
//! Jacobi is accurate for small symmetric matrices, needs no allocation and works on the active
//! `n × n` block of a larger fixed-size matrix, which is what every decomposition here needs.

use nalgebra::{SMatrix, SVector};

/// Eigen-decomposition of the symmetric active block `a[..n, ..n]`.
///
/// Returns eigenvalues in descending order and the matching unit eigenvectors as columns; entries
/// outside the active block are zero. Deterministic: the same input gives the same bits.
pub(crate) fn symmetric_eigen<const M: usize>(
    a: &SMatrix<f64, M, M>,
    n: usize,
) -> (SVector<f64, M>, SMatrix<f64, M, M>) {
    let mut a = *a;
    let mut v = SMatrix::<f64, M, M>::zeros();
    for i in 0..n {
        v[(i, i)] = 1.0;
    }
    let mut scale = 0.0;
    for i in 0..n {
        for j in 0..n {
            scale += a[(i, j)] * a[(i, j)];
        }
    }
    let tiny = f64::EPSILON * f64::EPSILON * scale;
    for _sweep in 0..32 {
        let mut off = 0.0;
        for p in 0..n {
            for q in p + 1..n {
                off += a[(p, q)] * a[(p, q)];
            }
        }
        if off <= tiny || off == 0.0 {
            break;
        }
        for p in 0..n {
            for q in p + 1..n {
                let apq = a[(p, q)];
                if apq == 0.0 {
                    continue;
                }
                let theta = (a[(q, q)] - a[(p, p)]) / (2.0 * apq);
                let t = theta.signum() / (theta.abs() + (theta * theta + 1.0).sqrt());
                let c = 1.0 / (t * t + 1.0).sqrt();
                let s = t * c;
                a[(p, p)] -= t * apq;
                a[(q, q)] += t * apq;
                a[(p, q)] = 0.0;
                a[(q, p)] = 0.0;
                for r in 0..n {
                    if r != p && r != q {
                        let arp = a[(r, p)];
                        let arq = a[(r, q)];
                        let np = c * arp - s * arq;
                        let nq = s * arp + c * arq;
                        a[(r, p)] = np;
                        a[(p, r)] = np;
                        a[(r, q)] = nq;
                        a[(q, r)] = nq;
                    }
                    let vrp = v[(r, p)];
                    let vrq = v[(r, q)];
                    v[(r, p)] = c * vrp - s * vrq;
                    v[(r, q)] = s * vrp + c * vrq;
                }
            }
        }
    }
    let mut values = SVector::<f64, M>::zeros();
    for i in 0..n {
        values[i] = a[(i, i)];
    }
    // Selection sort, descending, permuting eigenvector columns alongside.
    for i in 0..n {
        let mut best = i;
        for j in i + 1..n {
            if values[j] > values[best] {
                best = j;
            }
        }
        if best != i {
            values.swap_rows(i, best);
            v.swap_columns(i, best);
        }
    }
    (values, v)
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::Matrix4;

    #[test]
    fn reconstructs_a_symmetric_matrix() {
        let b = Matrix4::new(
            4.0, 1.0, -2.0, 0.5, 1.0, 3.0, 0.0, 1.5, -2.0, 0.0, 5.0, -1.0, 0.5, 1.5, -1.0, 2.0,
        );
        let (w, v) = symmetric_eigen(&b, 4);
        let rebuilt = v * Matrix4::from_diagonal(&w) * v.transpose();
        assert!((rebuilt - b).norm() < 1e-12);
        assert!((v.transpose() * v - Matrix4::identity()).norm() < 1e-12);
        assert!(w[0] >= w[1] && w[1] >= w[2] && w[2] >= w[3]);
    }

    #[test]
    fn leaves_the_inactive_block_zero() {
        let mut b = Matrix4::zeros();
        b[(0, 0)] = 2.0;
        b[(0, 1)] = 1.0;
        b[(1, 0)] = 1.0;
        b[(1, 1)] = 2.0;
        b[(3, 3)] = 9.0; // outside the active 2×2 block: ignored
        let (w, v) = symmetric_eigen(&b, 2);
        assert!((w[0] - 3.0).abs() < 1e-14 && (w[1] - 1.0).abs() < 1e-14);
        assert_eq!(w[3], 0.0);
        assert_eq!(v[(3, 3)], 0.0);
    }
}
