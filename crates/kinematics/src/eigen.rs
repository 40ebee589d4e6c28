//! A small cyclic-Jacobi eigen solver for symmetric matrices held in fixed-size storage.
//!
//! Jacobi is accurate for small symmetric matrices, needs no allocation and works on the active
//! `n × n` block of a larger fixed-size matrix, which is what every decomposition here needs.
// Dense linear algebra reads best with explicit indices.
#![allow(clippy::needless_range_loop)]

use nalgebra::{Matrix3, SMatrix, SVector, Vector3};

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

/// Eigenvalues (descending) of the symmetric active block `a[..n, ..n]`, without eigenvectors:
/// Householder tridiagonalisation followed by implicit QL with Wilkinson shifts (the classic
/// `tred2`/`tqli` pair), several times faster than Jacobi when only the values are wanted.
pub(crate) fn symmetric_eigenvalues<const M: usize>(
    a: &SMatrix<f64, M, M>,
    n: usize,
) -> SVector<f64, M> {
    // Plain arrays and `n ≤ M` let the compiler drop most bounds checks. The storage is
    // column-major, i.e. the transpose, which is the same matrix since it is symmetric.
    let mut a = a.data.0;
    let n = n.min(M);
    let mut d = [0.0f64; M];
    let mut e = [0.0f64; M];
    if n == 0 {
        return SVector::zeros();
    }
    // Householder reduction to tridiagonal form (values only).
    for i in (1..n).rev() {
        let l = i - 1;
        let mut h = 0.0;
        if l > 0 {
            let mut scale = 0.0;
            for k in 0..=l {
                scale += a[i][k].abs();
            }
            if scale == 0.0 {
                e[i] = a[i][l];
            } else {
                for k in 0..=l {
                    a[i][k] /= scale;
                    h += a[i][k] * a[i][k];
                }
                let f = a[i][l];
                let g = if f >= 0.0 { -h.sqrt() } else { h.sqrt() };
                e[i] = scale * g;
                h -= f * g;
                a[i][l] = f - g;
                let mut f = 0.0;
                for j in 0..=l {
                    let mut g = 0.0;
                    for k in 0..=j {
                        g += a[j][k] * a[i][k];
                    }
                    for k in j + 1..=l {
                        g += a[k][j] * a[i][k];
                    }
                    e[j] = g / h;
                    f += e[j] * a[i][j];
                }
                let hh = f / (h + h);
                for j in 0..=l {
                    let f = a[i][j];
                    let g = e[j] - hh * f;
                    e[j] = g;
                    for k in 0..=j {
                        a[j][k] -= f * e[k] + g * a[i][k];
                    }
                }
            }
        } else {
            e[i] = a[i][l];
        }
        let _ = h;
    }
    for i in 0..n {
        d[i] = a[i][i];
    }
    // Implicit QL on the tridiagonal (d, e).
    for i in 1..n {
        e[i - 1] = e[i];
    }
    e[n - 1] = 0.0;
    for l in 0..n {
        let mut iterations = 0;
        loop {
            let mut m = l;
            while m + 1 < n {
                let dd = d[m].abs() + d[m + 1].abs();
                if e[m].abs() <= f64::EPSILON * dd {
                    break;
                }
                m += 1;
            }
            if m == l || iterations == 60 {
                break;
            }
            iterations += 1;
            let mut g = (d[l + 1] - d[l]) / (2.0 * e[l]);
            let mut r = (g * g + 1.0).sqrt();
            g = d[m] - d[l] + e[l] / (g + r.copysign(g));
            let (mut s, mut c, mut p) = (1.0, 1.0, 0.0);
            let mut underflow = false;
            let mut i = m;
            while i > l {
                i -= 1;
                let f = s * e[i];
                let b = c * e[i];
                r = (f * f + g * g).sqrt();
                e[i + 1] = r;
                if r == 0.0 {
                    d[i + 1] -= p;
                    e[m] = 0.0;
                    underflow = true;
                    break;
                }
                let inv = 1.0 / r;
                s = f * inv;
                c = g * inv;
                g = d[i + 1] - p;
                r = (d[i] - g) * s + 2.0 * c * b;
                p = s * r;
                d[i + 1] = g + p;
                g = c * r - b;
            }
            if underflow {
                continue;
            }
            d[l] -= p;
            e[l] = g;
            e[m] = 0.0;
        }
    }
    // Insertion sort, descending.
    for i in 1..n {
        let v = d[i];
        let mut j = i;
        while j > 0 && d[j - 1] < v {
            d[j] = d[j - 1];
            j -= 1;
        }
        d[j] = v;
    }
    SVector::from(d)
}

/// Eigenvalues (descending) of a symmetric 3 × 3 matrix in closed form (the trigonometric
/// solution of the characteristic cubic, Smith 1961).
pub(crate) fn sym3_eigenvalues(a: &Matrix3<f64>) -> Vector3<f64> {
    let p1 = a[(0, 1)] * a[(0, 1)] + a[(0, 2)] * a[(0, 2)] + a[(1, 2)] * a[(1, 2)];
    let q = (a[(0, 0)] + a[(1, 1)] + a[(2, 2)]) / 3.0;
    let d0 = a[(0, 0)] - q;
    let d1 = a[(1, 1)] - q;
    let d2 = a[(2, 2)] - q;
    let p2 = d0 * d0 + d1 * d1 + d2 * d2 + 2.0 * p1;
    if p2 == 0.0 {
        return Vector3::new(q, q, q);
    }
    if p1 <= f64::EPSILON * f64::EPSILON * p2 {
        let mut v = [a[(0, 0)], a[(1, 1)], a[(2, 2)]];
        v.sort_by(|x, y| y.total_cmp(x));
        return Vector3::new(v[0], v[1], v[2]);
    }
    let p = (p2 / 6.0).sqrt();
    let b = (a - Matrix3::identity() * q) / p;
    let r = (b.determinant() / 2.0).clamp(-1.0, 1.0);
    let phi = r.acos() / 3.0;
    let l1 = q + 2.0 * p * phi.cos();
    let l3 = q + 2.0 * p * (phi + 2.0 * std::f64::consts::FRAC_PI_3).cos();
    let l2 = 3.0 * q - l1 - l3;
    Vector3::new(l1, l2.clamp(l3, l1), l3)
}

/// Unit eigenvector of a symmetric 3 × 3 matrix for its simple eigenvalue `lambda`: the largest
/// cross product of two rows of `a − λI`. `None` when `lambda` is (numerically) repeated.
pub(crate) fn sym3_eigenvector(a: &Matrix3<f64>, lambda: f64) -> Option<Vector3<f64>> {
    let m = a - Matrix3::identity() * lambda;
    let (r0, r1, r2) = (
        m.row(0).transpose(),
        m.row(1).transpose(),
        m.row(2).transpose(),
    );
    let candidates = [r0.cross(&r1), r0.cross(&r2), r1.cross(&r2)];
    let mut best = candidates[0];
    for c in &candidates[1..] {
        if c.norm_squared() > best.norm_squared() {
            best = *c;
        }
    }
    let scale = a.norm_squared().max(f64::MIN_POSITIVE);
    if best.norm_squared() <= 1e-20 * scale * scale {
        return None;
    }
    Some(best.normalize())
}

/// Inverse of the symmetric positive-definite active block `a[..n, ..n]` by Cholesky, or `None`
/// when the block is not numerically positive definite.
pub(crate) fn cholesky_inverse<const M: usize>(
    a: &SMatrix<f64, M, M>,
    n: usize,
) -> Option<SMatrix<f64, M, M>> {
    // a = L·Lᵀ, L lower triangular.
    let mut l = SMatrix::<f64, M, M>::zeros();
    for j in 0..n {
        let mut diag = a[(j, j)];
        for k in 0..j {
            diag -= l[(j, k)] * l[(j, k)];
        }
        if diag.is_nan() || diag <= 0.0 {
            return None;
        }
        let ljj = diag.sqrt();
        l[(j, j)] = ljj;
        for i in j + 1..n {
            let mut v = a[(i, j)];
            for k in 0..j {
                v -= l[(i, k)] * l[(j, k)];
            }
            l[(i, j)] = v / ljj;
        }
    }
    // L⁻¹ by forward substitution, then a⁻¹ = L⁻ᵀ·L⁻¹.
    let mut li = SMatrix::<f64, M, M>::zeros();
    for c in 0..n {
        for i in c..n {
            let mut v = if i == c { 1.0 } else { 0.0 };
            for k in c..i {
                v -= l[(i, k)] * li[(k, c)];
            }
            li[(i, c)] = v / l[(i, i)];
        }
    }
    let mut inv = SMatrix::<f64, M, M>::zeros();
    for i in 0..n {
        for j in 0..=i {
            let mut v = 0.0;
            for k in i..n {
                v += li[(k, i)] * li[(k, j)];
            }
            inv[(i, j)] = v;
            inv[(j, i)] = v;
        }
    }
    Some(inv)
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
    fn eigenvalues_only_agree_with_jacobi() {
        let b = Matrix4::new(
            4.0, 1.0, -2.0, 0.5, 1.0, 3.0, 0.0, 1.5, -2.0, 0.0, 5.0, -1.0, 0.5, 1.5, -1.0, 2.0,
        );
        let (w, _) = symmetric_eigen(&b, 4);
        let values = symmetric_eigenvalues(&b, 4);
        assert!((w - values).norm() < 1e-12, "{w} vs {values}");
        let diag = Matrix4::from_diagonal(&nalgebra::Vector4::new(1.0, 3.0, 2.0, 0.0));
        assert_eq!(
            symmetric_eigenvalues(&diag, 4),
            nalgebra::Vector4::new(3.0, 2.0, 1.0, 0.0)
        );
    }

    #[test]
    fn cholesky_inverse_inverts_and_refuses_indefinite() {
        let b = Matrix4::new(
            4.0, 1.0, -2.0, 0.5, 1.0, 3.0, 0.0, 1.5, -2.0, 0.0, 5.0, -1.0, 0.5, 1.5, -1.0, 2.0,
        );
        let inv = cholesky_inverse(&b, 4).unwrap();
        assert!((inv * b - Matrix4::identity()).norm() < 1e-12);
        assert!(
            cholesky_inverse(
                &Matrix4::from_diagonal(&nalgebra::Vector4::new(1.0, -1.0, 1.0, 1.0)),
                4
            )
            .is_none()
        );
    }

    #[test]
    fn closed_form_3x3_agrees_with_jacobi() {
        let b = nalgebra::Matrix3::new(2.0, 0.3, -0.7, 0.3, 1.0, 0.2, -0.7, 0.2, 0.5);
        let (w, v) = symmetric_eigen(&b, 3);
        assert!((sym3_eigenvalues(&b) - w).norm() < 1e-12);
        let top = sym3_eigenvector(&b, w[0]).unwrap();
        assert!((top.dot(&v.column(0)).abs() - 1.0).abs() < 1e-12);
        assert!(sym3_eigenvector(&nalgebra::Matrix3::identity(), 1.0).is_none());
        let diag = nalgebra::Matrix3::from_diagonal(&nalgebra::Vector3::new(1.0, 5.0, 3.0));
        assert_eq!(
            sym3_eigenvalues(&diag),
            nalgebra::Vector3::new(5.0, 3.0, 1.0)
        );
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
