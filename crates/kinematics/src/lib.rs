#![doc = include_str!("../README.md")]
#![warn(missing_docs)]

mod collision;
mod eigen;
mod error;
mod frames;
mod groups;
mod jacobian;
mod limits;
mod model;
mod nullspace;
mod state;
mod svd;

pub use collision::{CollisionGeometry, CollisionShape};
pub use error::{GroupError, KinematicsError, ModelError};
pub use frames::LinkFrames;
pub use groups::{GroupVector, GroupVectors, JointGroup, JointGroups, MAX_GROUPS, MIN_GROUP_SHARE};
pub use jacobian::{Jacobian, JacobianMatrix, JointVector, PositionJacobian, joint_vector};
pub use limits::{JointKind, JointLimits, LimitSide};
pub use model::{Chain, DEFAULT_BASE, DEFAULT_TIP, IIWA7_URDF, Joint, MAX_DOF};
pub use nalgebra;
pub use nullspace::{MAX_NULL, NullSpace};
pub use state::KinematicsState;
pub use svd::{Damping, Decomposition, PseudoInverse};
