//! An orthonormal basis of the null space of the position Jacobian (the thesis' **N_Jp**).

use nalgebra::{Const, Dyn, MatrixView, SMatrix, SVector, U1};

use crate::jacobian::{JointVector, PositionJacobian};
use crate::model::MAX_DOF;

/// Largest null-space dimension for a 3-D position task: `MAX_DOF − 3`.
pub const MAX_NULL: usize = MAX_DOF - 3;

/// Orthonormal basis `N` (`n × (n − 3)`) of the null space of `J_p`, and its projector `N·Nᵀ`.
///
/// Computed from a Householder QR of `J_pᵀ`: the last `n − 3` columns of `Q` are orthogonal to
/// the rows of `J_p` whatever its rank, so `J_p·N = 0` and `NᵀN = I` hold to rounding even at a
/// position singularity (where the true null space is larger than the basis). The basis is not
/// continuous in `q` (a Householder sign may flip); the projector, and the
/// [group vectors](crate::GroupVectors) built from it, are.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct NullSpace {
    basis: SMatrix<f64, MAX_DOF, MAX_NULL>,
    projector: SMatrix<f64, MAX_DOF, MAX_DOF>,
    dof: usize,
    dim: usize,
}

impl NullSpace {
    /// An empty null space for `dof` joints (before the first update).
    pub fn empty(dof: usize) -> Self {
        NullSpace {
            basis: SMatrix::zeros(),
            projector: SMatrix::zeros(),
            dof: dof.min(MAX_DOF),
            dim: dof.min(MAX_DOF).saturating_sub(3),
        }
    }

    /// Computes the basis for `jp`.
    pub fn of(jp: &PositionJacobian) -> Self {
        let n = jp.dof();
        let mut out = NullSpace::empty(n);
        let dim = out.dim;
        if dim == 0 {
            return out;
        }
        // Householder QR of A = J_pᵀ (n × 3).
        let mut a: SMatrix<f64, MAX_DOF, 3> = jp.padded().transpose();
        let mut reflectors = [SVector::<f64, MAX_DOF>::zeros(); 3];
        let mut used = [false; 3];
        for k in 0..3 {
            let mut norm2 = 0.0;
            for i in k..n {
                norm2 += a[(i, k)] * a[(i, k)];
            }
            let norm = norm2.sqrt();
            if norm == 0.0 {
                continue;
            }
            let alpha = if a[(k, k)] > 0.0 { -norm } else { norm };
            let mut v = SVector::<f64, MAX_DOF>::zeros();
            for i in k..n {
                v[i] = a[(i, k)];
            }
            v[k] -= alpha;
            let vnorm = v.norm();
            if vnorm == 0.0 {
                continue;
            }
            v /= vnorm;
            for c in k..3 {
                let mut d = 0.0;
                for i in k..n {
                    d += v[i] * a[(i, c)];
                }
                for i in k..n {
                    a[(i, c)] -= 2.0 * d * v[i];
                }
            }
            reflectors[k] = v;
            used[k] = true;
        }
        // N = Q · [e_3 … e_{n−1}], Q = H_0 H_1 H_2.
        for c in 0..dim {
            let mut x = JointVector::zeros();
            x[3 + c] = 1.0;
            for k in (0..3).rev() {
                if used[k] {
                    let v = &reflectors[k];
                    let d = v.dot(&x);
                    x -= 2.0 * d * v;
                }
            }
            out.basis.set_column(c, &x);
        }
        for r in 0..n {
            for c in 0..=r {
                let mut v = 0.0;
                for k in 0..dim {
                    v += out.basis[(r, k)] * out.basis[(c, k)];
                }
                out.projector[(r, c)] = v;
                out.projector[(c, r)] = v;
            }
        }
        out
    }

    /// Number of joints `n`.
    pub fn dof(&self) -> usize {
        self.dof
    }

    /// Null-space dimension `n − 3` (4 for the iiwa); 0 for three joints or fewer.
    pub fn dim(&self) -> usize {
        self.dim
    }

    /// The `n × (n − 3)` basis as a view.
    pub fn basis(&self) -> MatrixView<'_, f64, Dyn, Dyn, U1, Const<MAX_DOF>> {
        self.basis.view((0, 0), (self.dof, self.dim))
    }

    /// The fixed-size basis storage (entries outside `n × (n − 3)` are zero).
    pub fn padded_basis(&self) -> &SMatrix<f64, MAX_DOF, MAX_NULL> {
        &self.basis
    }

    /// The orthogonal projector `N·Nᵀ` onto the null space (fixed-size storage).
    pub fn projector(&self) -> &SMatrix<f64, MAX_DOF, MAX_DOF> {
        &self.projector
    }

    /// Projects a joint vector onto the null space: `N·Nᵀ·v`.
    pub fn project(&self, v: &JointVector) -> JointVector {
        self.projector * v
    }
}
