//! Error types of the kinematics crate, one enum per operation.

use thiserror::Error;

/// Why a robot model could not be loaded from a URDF.
#[derive(Debug, Error, Clone, PartialEq)]
#[non_exhaustive]
pub enum ModelError {
    /// The URDF text could not be read or parsed.
    #[error("cannot read URDF: {0}")]
    Parse(String),
    /// The requested base or tip link is not in the URDF.
    #[error("unknown link `{link}`")]
    UnknownLink {
        /// The link name that was asked for.
        link: String,
    },
    /// There is no chain of joints leading from the base link to the tip link.
    #[error("no serial chain from `{base}` to `{tip}` (broken at link `{at}`)")]
    BrokenChain {
        /// Requested base link.
        base: String,
        /// Requested tip link.
        tip: String,
        /// The link at which walking from the tip towards the base stopped.
        at: String,
    },
    /// A revolute or continuous joint on the chain has no (or an incomplete) `<limit>` element.
    #[error("joint `{joint}` has no usable <limit> element: {reason}")]
    MissingLimits {
        /// Joint name.
        joint: String,
        /// What is missing.
        reason: &'static str,
    },
    /// A joint on the chain has limits that make no sense (lower ≥ upper, NaN, negative velocity).
    #[error("joint `{joint}` has invalid limits: {reason}")]
    InvalidLimits {
        /// Joint name.
        joint: String,
        /// What is wrong.
        reason: String,
    },
    /// A joint on the chain is of a type this crate does not handle (prismatic, floating, planar, …).
    #[error(
        "joint `{joint}` is of unsupported type {kind} (only revolute, continuous and fixed joints may be on the chain)"
    )]
    UnsupportedJoint {
        /// Joint name.
        joint: String,
        /// The URDF joint type.
        kind: String,
    },
    /// A movable joint's axis is zero or not finite.
    #[error("joint `{joint}` has an invalid axis {axis:?}")]
    InvalidAxis {
        /// Joint name.
        joint: String,
        /// The axis as written in the URDF.
        axis: [f64; 3],
    },
    /// A joint origin contains a non-finite number.
    #[error("joint `{joint}` has a non-finite origin")]
    InvalidOrigin {
        /// Joint name.
        joint: String,
    },
    /// A `<collision>` element of a link on the chain has a non-finite origin or a size that is
    /// not finite and positive.
    #[error("link `{link}`: invalid <collision> geometry (sizes must be finite and positive)")]
    InvalidCollision {
        /// The link.
        link: String,
    },
    /// The chain has no movable joint.
    #[error("the chain from `{base}` to `{tip}` has no movable joint")]
    NoJoints {
        /// Base link.
        base: String,
        /// Tip link.
        tip: String,
    },
    /// The chain has more movable joints than [`MAX_DOF`](crate::MAX_DOF).
    #[error("the chain has {dof} movable joints; at most {max} are supported")]
    TooManyJoints {
        /// Movable joints found.
        dof: usize,
        /// The supported maximum.
        max: usize,
    },
}

/// Why a kinematics query was refused.
#[derive(Debug, Error, Clone, Copy, PartialEq)]
#[non_exhaustive]
pub enum KinematicsError {
    /// The joint vector does not have one entry per movable joint.
    #[error("expected {expected} joint values, got {got}")]
    DofMismatch {
        /// The chain's number of movable joints.
        expected: usize,
        /// The length that was passed.
        got: usize,
    },
    /// A joint value is NaN or infinite.
    #[error("joint value {index} is not finite")]
    NonFinite {
        /// Index of the offending joint.
        index: usize,
    },
}

/// Why a joint group could not be defined.
#[derive(Debug, Error, Clone, PartialEq, Eq)]
#[non_exhaustive]
pub enum GroupError {
    /// A group without joints.
    #[error("group {group} has no joints")]
    Empty {
        /// Index of the group in its set.
        group: usize,
    },
    /// A joint index is not a joint of the chain.
    #[error("group {group} names joint index {index}, but the chain has {dof} joints")]
    JointOutOfRange {
        /// Index of the group in its set.
        group: usize,
        /// The offending 0-based joint index.
        index: usize,
        /// The chain's number of movable joints.
        dof: usize,
    },
    /// The same joint appears twice in one group.
    #[error("group {group} names joint index {index} twice")]
    Duplicate {
        /// Index of the group in its set.
        group: usize,
        /// The repeated joint index.
        index: usize,
    },
    /// More groups than [`MAX_GROUPS`](crate::MAX_GROUPS).
    #[error("{count} groups given; at most {max} are supported")]
    TooMany {
        /// Groups given.
        count: usize,
        /// The supported maximum.
        max: usize,
    },
    /// The chain has no null space for a 3-D position task (three joints or fewer).
    #[error("a chain with {dof} joints has no self-motion at a fixed flange position")]
    NoNullSpace {
        /// The chain's number of movable joints.
        dof: usize,
    },
}
