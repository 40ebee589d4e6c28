//! Everything one control cycle needs from kinematics, computed in one allocation-free update.

use crate::error::KinematicsError;
use crate::frames::LinkFrames;
use crate::groups::{GroupVectors, JointGroups};
use crate::jacobian::{Jacobian, JointVector, PositionJacobian, joint_vector};
use crate::model::Chain;
use crate::nullspace::NullSpace;
use crate::svd::Decomposition;

/// Forward kinematics, Jacobians, their singular values, the null space of `J_p` and the
/// group vectors at one joint configuration.
///
/// Create it once per chain; [`KinematicsState::update`] then refreshes it in place without
/// allocating. Group-vector signs stay continuous across updates (see [`GroupVectors`]).
///
/// ```
/// use selfmotion_kinematics::{Chain, JointGroups, KinematicsState};
/// let chain = Chain::iiwa7();
/// let groups = JointGroups::iiwa_thesis();
/// let mut state = KinematicsState::new(&chain, groups);
/// state.update(&chain, &[0.3, 0.5, 0.0, -1.2, 0.0, 0.6, 0.0]).unwrap();
/// assert_eq!(state.nullspace().dim(), 4);
/// assert!(state.group_vectors().get(0).unwrap().residual < 1e-9);
/// ```
#[derive(Debug, Clone)]
pub struct KinematicsState {
    q: JointVector,
    frames: LinkFrames,
    jacobian: Jacobian,
    position_jacobian: PositionJacobian,
    svd: Decomposition<6>,
    position_svd: Decomposition<3>,
    nullspace: NullSpace,
    groups: JointGroups,
    group_vectors: GroupVectors,
}

impl KinematicsState {
    /// A state for `chain` with the given groups, at the zero configuration.
    pub fn new(chain: &Chain, groups: JointGroups) -> Self {
        let jacobian = Jacobian::zeros(chain.dof());
        let position_jacobian = jacobian.position();
        let mut state = KinematicsState {
            q: JointVector::zeros(),
            frames: LinkFrames::new(chain),
            svd: jacobian.decompose(),
            position_svd: position_jacobian.decompose(),
            jacobian,
            position_jacobian,
            nullspace: NullSpace::empty(chain.dof()),
            group_vectors: GroupVectors::new(&groups),
            groups,
        };
        state
            .update(chain, &vec![0.0; chain.dof()])
            .expect("zero configuration is valid");
        state.group_vectors.reset();
        state
    }

    /// Recomputes everything at joint positions `q`.
    pub fn update(&mut self, chain: &Chain, q: &[f64]) -> Result<(), KinematicsError> {
        chain.link_frames(q, &mut self.frames)?;
        self.q = joint_vector(q);
        self.jacobian = chain.jacobian_from_frames(&self.frames);
        self.position_jacobian = self.jacobian.position();
        self.svd = self.jacobian.decompose();
        self.position_svd = self.position_jacobian.decompose();
        self.nullspace = NullSpace::of(&self.position_jacobian);
        if self.groups.dof() == chain.dof() {
            self.group_vectors.update(&self.nullspace, &self.groups);
        }
        Ok(())
    }

    /// Forgets the group vectors' previous signs (call when a new motion starts).
    pub fn reset_group_signs(&mut self) {
        self.group_vectors.reset();
    }

    /// The joint positions of the last update (fixed storage).
    pub fn q(&self) -> &JointVector {
        &self.q
    }

    /// Every link frame.
    pub fn frames(&self) -> &LinkFrames {
        &self.frames
    }

    /// The flange pose.
    pub fn flange(&self) -> &nalgebra::IsometryMatrix3<f64> {
        self.frames.flange()
    }

    /// The 6 × n Jacobian.
    pub fn jacobian(&self) -> &Jacobian {
        &self.jacobian
    }

    /// The 3 × n position Jacobian.
    pub fn position_jacobian(&self) -> &PositionJacobian {
        &self.position_jacobian
    }

    /// Singular values and left vectors of `J`.
    pub fn svd(&self) -> &Decomposition<6> {
        &self.svd
    }

    /// Singular values and left vectors of `J_p`.
    pub fn position_svd(&self) -> &Decomposition<3> {
        &self.position_svd
    }

    /// The null space of `J_p`.
    pub fn nullspace(&self) -> &NullSpace {
        &self.nullspace
    }

    /// The groups this state tracks.
    pub fn groups(&self) -> &JointGroups {
        &self.groups
    }

    /// The group vectors (empty when the groups were made for another number of joints).
    pub fn group_vectors(&self) -> &GroupVectors {
        &self.group_vectors
    }
}
