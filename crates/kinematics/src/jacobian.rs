//! The geometric Jacobian at the flange, in the base frame.

use nalgebra::{Const, Dyn, MatrixView, SMatrix, SVector, U1, Vector3};

use crate::error::KinematicsError;
use crate::frames::LinkFrames;
use crate::model::{Chain, MAX_DOF};

/// A joint-space vector in fixed storage of [`MAX_DOF`] entries; entries past the chain's
/// degrees of freedom are zero.
pub type JointVector = SVector<f64, MAX_DOF>;

/// A joint vector from up to [`MAX_DOF`] values; the remaining entries are zero (values past
/// `MAX_DOF` are ignored).
///
/// ```
/// let v = selfmotion_kinematics::joint_vector(&[0.1, 0.2]);
/// assert_eq!((v[1], v[2]), (0.2, 0.0));
/// ```
pub fn joint_vector(values: &[f64]) -> JointVector {
    let mut v = JointVector::zeros();
    for (d, s) in v.iter_mut().zip(values) {
        *d = *s;
    }
    v
}

/// An `R × n` Jacobian held in fixed `R × MAX_DOF` storage (columns past `n` are zero).
///
/// [`Jacobian`] (`R = 6`, linear rows first, then angular) and [`PositionJacobian`] (`R = 3`)
/// are the two used here.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct JacobianMatrix<const R: usize> {
    pub(crate) m: SMatrix<f64, R, MAX_DOF>,
    pub(crate) dof: usize,
}

/// The 6 × n geometric Jacobian at the flange, in the base frame: rows 0–2 map joint velocities
/// to the flange's linear velocity, rows 3–5 to its angular velocity (the thesis' **J**).
pub type Jacobian = JacobianMatrix<6>;

/// The 3 × n position Jacobian at the flange (the thesis' **J_p**): the linear rows of [`Jacobian`].
pub type PositionJacobian = JacobianMatrix<3>;

impl<const R: usize> JacobianMatrix<R> {
    /// An all-zero Jacobian for `dof` joints.
    pub fn zeros(dof: usize) -> Self {
        JacobianMatrix {
            m: SMatrix::zeros(),
            dof: dof.min(MAX_DOF),
        }
    }

    /// A Jacobian from fixed-size storage; columns past `dof` are zeroed.
    pub fn from_padded(mut m: SMatrix<f64, R, MAX_DOF>, dof: usize) -> Self {
        let dof = dof.min(MAX_DOF);
        for c in dof..MAX_DOF {
            m.column_mut(c).fill(0.0);
        }
        JacobianMatrix { m, dof }
    }

    /// Number of columns (movable joints).
    pub fn dof(&self) -> usize {
        self.dof
    }

    /// The `R × n` matrix as a view.
    pub fn matrix(&self) -> MatrixView<'_, f64, Const<R>, Dyn, U1, Const<R>> {
        self.m.columns(0, self.dof)
    }

    /// The fixed-size storage (columns past `dof` are zero).
    pub fn padded(&self) -> &SMatrix<f64, R, MAX_DOF> {
        &self.m
    }

    /// `J · q̇` for a joint vector in fixed storage.
    pub fn apply(&self, qdot: &JointVector) -> SVector<f64, R> {
        self.m * qdot
    }
}

impl Jacobian {
    /// The position (linear) rows.
    pub fn position(&self) -> PositionJacobian {
        JacobianMatrix {
            m: self.m.fixed_rows::<3>(0).into_owned(),
            dof: self.dof,
        }
    }
}

impl Jacobian {
    /// Column `k` of a revolute joint with world axis `z` through point `p`, for a flange at `p_ee`.
    #[inline]
    fn set_joint_column(
        &mut self,
        k: usize,
        z: &Vector3<f64>,
        p: &Vector3<f64>,
        p_ee: &Vector3<f64>,
    ) {
        let v = z.cross(&(p_ee - p));
        let mut col = self.m.column_mut(k);
        col.fixed_rows_mut::<3>(0).copy_from(&v);
        col.fixed_rows_mut::<3>(3).copy_from(z);
    }
}

impl Chain {
    /// The flange Jacobian from link frames already computed by [`Chain::link_frames`].
    pub fn jacobian_from_frames(&self, frames: &LinkFrames) -> Jacobian {
        let mut j = Jacobian::zeros(self.dof());
        let p_ee = frames.flange().translation.vector;
        for (seg, pose) in self.segments().iter().zip(frames.as_slice()) {
            if let Some(axis) = &seg.axis {
                let z = pose.rotation * axis.vector();
                j.set_joint_column(seg.joint_index, &z, &pose.translation.vector, &p_ee);
            }
        }
        j
    }

    /// The flange Jacobian at joint positions `q` (computes forward kinematics on the way).
    ///
    /// ```
    /// use selfmotion_kinematics::Chain;
    /// let chain = Chain::iiwa7();
    /// let j = chain.jacobian(&[0.0; 7]).unwrap();
    /// // At the candle pose A1 only spins the flange about z.
    /// assert!((j.matrix()[(5, 0)] - 1.0).abs() < 1e-12);
    /// ```
    pub fn jacobian(&self, q: &[f64]) -> Result<Jacobian, KinematicsError> {
        self.check_joints(q)?;
        // The Jacobian needs every joint frame: keep them on the stack (no allocation).
        let mut axes = [(Vector3::zeros(), Vector3::zeros()); MAX_DOF];
        let mut p_ee = Vector3::zeros();
        let segments = self.segments();
        self.walk(q, |i, pose| {
            let seg = &segments[i];
            if let Some(axis) = &seg.axis {
                axes[seg.joint_index] = (pose.rotation * axis.vector(), pose.translation.vector);
            }
            p_ee = pose.translation.vector;
        });
        let mut j = Jacobian::zeros(self.dof());
        for (k, (z, p)) in axes.iter().take(self.dof()).enumerate() {
            j.set_joint_column(k, z, p, &p_ee);
        }
        Ok(j)
    }
}
