//! Singular values and (damped) pseudo-inverses of a Jacobian.
//!
//! Everything works on the small square Gram matrix `J·Jᵀ = U·Σ²·Uᵀ` (6 × 6 or 3 × 3 whatever
//! the number of joints), so every size is fixed and nothing allocates. Singular values are the
//! square roots of its eigenvalues (tridiagonal QL), resolved to about `√ε·σ_max ≈ 1.5e-8·σ_max`,
//! far below any threshold a controller uses. Inverses are `Jᵀ·(J·Jᵀ + λ²I)⁻¹` by Cholesky when
//! the matrix is well conditioned, and `Jᵀ·U·Σ⁺²·Uᵀ = V·Σ⁺·Uᵀ` with truncated singular values
//! (Jacobi eigenvectors) when it is not.

use nalgebra::{SMatrix, SVector};

use crate::eigen::{cholesky_inverse, sym3_eigenvalues, symmetric_eigen, symmetric_eigenvalues};
use crate::jacobian::{JacobianMatrix, JointVector};
use crate::model::MAX_DOF;

/// Singular values of an `R × n` Jacobian, with its Gram matrix `J·Jᵀ` kept for inverses.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Decomposition<const R: usize> {
    sigma: SVector<f64, R>,
    gram: SMatrix<f64, R, R>,
    rank_dim: usize,
}

/// Damping schedule of a damped least-squares inverse (Nakamura–Hanafusa, as KDL's `wdls`):
/// no damping while `σ_min ≥ threshold`; below it `λ² = λ_max² · (1 − (σ_min / threshold)²)`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Damping {
    /// σ below which damping starts.
    pub threshold: f64,
    /// Damping factor reached at σ_min = 0.
    pub lambda_max: f64,
}

impl Default for Damping {
    fn default() -> Self {
        Damping {
            threshold: 0.05,
            lambda_max: 0.05,
        }
    }
}

impl Damping {
    /// The squared damping factor λ² for a smallest singular value `sigma_min`.
    ///
    /// ```
    /// use selfmotion_kinematics::Damping;
    /// let d = Damping { threshold: 0.1, lambda_max: 0.2 };
    /// assert_eq!(d.lambda_squared(0.5), 0.0);
    /// assert!((d.lambda_squared(0.0) - 0.04).abs() < 1e-15);
    /// ```
    pub fn lambda_squared(&self, sigma_min: f64) -> f64 {
        if sigma_min >= self.threshold || self.threshold <= 0.0 {
            0.0
        } else {
            let r = sigma_min / self.threshold;
            self.lambda_max * self.lambda_max * (1.0 - r * r)
        }
    }
}

/// An `n × R` (pseudo-)inverse in fixed `MAX_DOF × R` storage (rows past `n` are zero).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PseudoInverse<const R: usize> {
    m: SMatrix<f64, MAX_DOF, R>,
    dof: usize,
    lambda_squared: f64,
}

impl<const R: usize> PseudoInverse<R> {
    /// Number of rows (movable joints).
    pub fn dof(&self) -> usize {
        self.dof
    }

    /// The `n × R` matrix as a view.
    pub fn matrix(
        &self,
    ) -> nalgebra::MatrixView<
        '_,
        f64,
        nalgebra::Dyn,
        nalgebra::Const<R>,
        nalgebra::U1,
        nalgebra::Const<MAX_DOF>,
    > {
        self.m.rows(0, self.dof)
    }

    /// The fixed-size storage (rows past `dof` are zero).
    pub fn padded(&self) -> &SMatrix<f64, MAX_DOF, R> {
        &self.m
    }

    /// The damping λ² this inverse was built with (0 for the plain pseudo-inverse).
    pub fn lambda_squared(&self) -> f64 {
        self.lambda_squared
    }

    /// `J⁺ · Δx`.
    pub fn apply(&self, dx: &SVector<f64, R>) -> JointVector {
        self.m * dx
    }
}

impl<const R: usize> JacobianMatrix<R> {
    /// Singular values (descending) through the eigenvalues of `J·Jᵀ`.
    pub fn decompose(&self) -> Decomposition<R> {
        let gram = self.m * self.m.transpose();
        let lambda = if R == 3 {
            let l3 = sym3_eigenvalues(&gram.fixed_view::<3, 3>(0, 0).into_owned());
            SVector::<f64, R>::from_fn(|i, _| l3[i])
        } else {
            symmetric_eigenvalues(&gram, R)
        };
        let sigma = lambda.map(|l| l.max(0.0).sqrt());
        Decomposition {
            sigma,
            gram,
            rank_dim: R.min(self.dof),
        }
    }
}

impl<const R: usize> Decomposition<R> {
    /// All `R` singular values, descending (those past `min(R, n)` are zero).
    pub fn singular_values(&self) -> &SVector<f64, R> {
        &self.sigma
    }

    /// Left singular vectors as columns, in the order of [`Decomposition::singular_values`]
    /// (computed on demand by Jacobi; not needed for the inverses of a well-conditioned matrix).
    pub fn left_vectors(&self) -> SMatrix<f64, R, R> {
        symmetric_eigen(&self.gram, R).1
    }

    /// The Gram matrix `J·Jᵀ`.
    pub fn gram(&self) -> &SMatrix<f64, R, R> {
        &self.gram
    }

    /// The largest singular value.
    pub fn sigma_max(&self) -> f64 {
        self.sigma[0]
    }

    /// The smallest of the `min(R, n)` singular values: zero at a singularity.
    pub fn sigma_min(&self) -> f64 {
        self.sigma[self.rank_dim - 1]
    }

    /// Yoshikawa's manipulability `√det(J·Jᵀ)`, the product of the singular values.
    pub fn manipulability(&self) -> f64 {
        if self.rank_dim < R {
            return 0.0;
        }
        self.sigma.iter().product()
    }

    /// `σ_max / σ_min` (+∞ at a singularity).
    pub fn condition_number(&self) -> f64 {
        let s = self.sigma_min();
        if s > 0.0 {
            self.sigma_max() / s
        } else {
            f64::INFINITY
        }
    }

    /// Rank tolerance as numpy's `pinv`: `max(R, n) · ε · σ_max`, floored at √ε·σ_max since the
    /// singular values come from `J·Jᵀ`.
    pub fn rank_tolerance(&self, dof: usize) -> f64 {
        let numpy = R.max(dof) as f64 * f64::EPSILON * self.sigma_max();
        numpy.max(f64::EPSILON.sqrt() * self.sigma_max())
    }

    /// The Moore–Penrose pseudo-inverse of `j` (the matrix this decomposes), truncating singular
    /// values below [`Decomposition::rank_tolerance`].
    pub fn pseudo_inverse(&self, j: &JacobianMatrix<R>) -> PseudoInverse<R> {
        let tol = self.rank_tolerance(j.dof);
        // Full rank and not too badly conditioned: the normal equations are accurate.
        if self.rank_dim == R && self.sigma_min() > 1e-4 * self.sigma_max() {
            if let Some(inv) = cholesky_inverse(&self.gram, R) {
                return PseudoInverse {
                    m: j.m.transpose() * inv,
                    dof: j.dof,
                    lambda_squared: 0.0,
                };
            }
        }
        self.inverse_with(j, 0.0, |s| if s > tol { 1.0 / (s * s) } else { 0.0 })
    }

    /// The damped least-squares inverse `Jᵀ(J·Jᵀ + λ²I)⁻¹` with λ from `damping` and this
    /// decomposition's σ_min.
    pub fn damped_pseudo_inverse(
        &self,
        j: &JacobianMatrix<R>,
        damping: &Damping,
    ) -> PseudoInverse<R> {
        let l2 = damping.lambda_squared(self.sigma_min());
        if l2 == 0.0 {
            return self.pseudo_inverse(j);
        }
        let mut damped = self.gram;
        for i in 0..R {
            damped[(i, i)] += l2;
        }
        match cholesky_inverse(&damped, R) {
            Some(inv) => PseudoInverse {
                m: j.m.transpose() * inv,
                dof: j.dof,
                lambda_squared: l2,
            },
            None => self.inverse_with(j, l2, |s| 1.0 / (s * s + l2)),
        }
    }

    fn inverse_with(
        &self,
        j: &JacobianMatrix<R>,
        l2: f64,
        weight: impl Fn(f64) -> f64,
    ) -> PseudoInverse<R> {
        // Eigenvectors of the Gram matrix, with σ taken from the same decomposition.
        let (lambda, u) = symmetric_eigen(&self.gram, R);
        let mut w = SVector::<f64, R>::zeros();
        for i in 0..R {
            w[i] = weight(lambda[i].max(0.0).sqrt());
        }
        let middle = u * SMatrix::<f64, R, R>::from_diagonal(&w) * u.transpose();
        PseudoInverse {
            m: j.m.transpose() * middle,
            dof: j.dof,
            lambda_squared: l2,
        }
    }
}
