//! The robot-backend seam: read the measured joint state, send a joint position command, advance
//! one period. A real-robot driver implements [`Backend`] the same way.
//!
//! - [`KinematicBackend`]: ideal position-controlled joints following the command within the
//!   URDF velocity limits; deterministic, for fast tests.
//! - `RapierBackend` (feature `sim`): a rapier3d multibody built from the URDF (masses, inertias, position
//!   motors, limits, gravity, colliders and a floor), the default for `serve` and `demo`.
//! - [`ExternalBackend`]: publishes the command to, and reads the state from, another process
//!   through an [`ExternalLink`] (iceoryx2 in the server).

mod external;
#[cfg(feature = "fri")]
pub mod fri;
mod kinematic;
#[cfg(feature = "sim")]
mod rapier;

pub use external::{ExternalBackend, ExternalLink, JointCommand, STATE_LIMIT_MARGIN};
pub use kinematic::KinematicBackend;
#[cfg(feature = "sim")]
pub use rapier::{LIMIT_MARGIN, RapierBackend};

use selfmotion_kinematics::JointVector;
use thiserror::Error;

use crate::core::MeasuredState;

/// Why a backend refused a command or could not advance.
#[derive(Debug, Error, Clone, PartialEq)]
#[non_exhaustive]
pub enum BackendError {
    /// A commanded joint value is NaN or infinite.
    #[error("command for joint {joint} is not finite")]
    NonFiniteCommand {
        /// 0-based joint index.
        joint: usize,
    },
    /// An external robot sent no state for longer than its timeout.
    #[error("no joint state from the external robot for {elapsed:.3} s")]
    StateTimeout {
        /// Seconds since the last state.
        elapsed: f64,
    },
    /// An external robot keeps sending the same state (its clock does not advance).
    #[error("the external robot's state has not advanced for {elapsed:.3} s")]
    StateNotAdvancing {
        /// Seconds since the last state that advanced.
        elapsed: f64,
    },
    /// No state from the external robot yet (or none since it went silent).
    #[error("the external robot is not connected")]
    NotConnected,
    /// An external state has non-finite values.
    #[error("invalid joint state from the external robot: {0}")]
    InvalidState(&'static str),
    /// An external state has another number of joints than the model.
    #[error("the external robot reports {got} joints, the model has {expected}")]
    DofMismatch {
        /// Joints of the model.
        expected: usize,
        /// Joints in the state.
        got: usize,
    },
    /// An external state has a joint outside its limits (beyond the margin).
    #[error("the external robot reports joint {joint} at {value:.4} rad, outside its limits")]
    OutOfLimits {
        /// 0-based joint.
        joint: usize,
        /// The position, rad.
        value: f64,
    },
    /// A KUKA FRI robot cannot be commanded now (session state, quality, safety, drives).
    #[cfg(feature = "fri")]
    #[error("FRI: {0}")]
    Fri(fri::FriFault),
    /// The robot model cannot be simulated (missing inertia, unsupported geometry, …).
    #[error("cannot build the simulation: {0}")]
    Model(String),
}

impl BackendError {
    /// The fault's number in the state message's `fault` field (0 is no fault).
    pub fn code(&self) -> u32 {
        match self {
            BackendError::NonFiniteCommand { .. } => 1,
            BackendError::StateTimeout { .. } => 2,
            BackendError::StateNotAdvancing { .. } => 3,
            BackendError::NotConnected => 4,
            BackendError::InvalidState(_) => 5,
            BackendError::DofMismatch { .. } => 6,
            BackendError::OutOfLimits { .. } => 7,
            BackendError::Model(_) => 8,
            #[cfg(feature = "fri")]
            BackendError::Fri(f) => 9 + f.code(),
        }
    }
}

/// A robot the control loop drives.
pub trait Backend {
    /// Number of joints.
    fn dof(&self) -> usize;

    /// The latest measured state.
    fn state(&self) -> MeasuredState;

    /// Sets the joint position command (radians; clamped into the limits by the backend).
    fn command(&mut self, q: &JointVector) -> Result<(), BackendError>;

    /// Advances `dt` seconds (one control cycle) and returns the new measured state.
    fn advance(&mut self, dt: f64) -> Result<MeasuredState, BackendError>;

    /// Whether the robot clocks the loop: `advance` waits for the robot's next message, so the
    /// server must not wait for its own deadline too (KUKA FRI).
    fn clocked(&self) -> bool {
        false
    }

    /// For a clocked robot: the time from its last message's arrival to the reply being sent, s
    /// (the cycle's compute time as the robot sees it).
    fn reply_latency(&self) -> Option<f64> {
        None
    }
}

/// Checks a command for non-finite values in its first `dof` entries.
pub(crate) fn check_command(q: &JointVector, dof: usize) -> Result<(), BackendError> {
    match q.iter().take(dof).position(|v| !v.is_finite()) {
        Some(joint) => Err(BackendError::NonFiniteCommand { joint }),
        None => Ok(()),
    }
}
