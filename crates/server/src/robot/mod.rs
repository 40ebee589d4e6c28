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
mod kinematic;
#[cfg(feature = "sim")]
mod rapier;

pub use external::{ExternalBackend, ExternalLink, JointCommand};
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
    /// An external state has the wrong number of joints or non-finite values.
    #[error("invalid joint state from the external robot: {0}")]
    InvalidState(&'static str),
    /// The robot model cannot be simulated (missing inertia, unsupported geometry, …).
    #[error("cannot build the simulation: {0}")]
    Model(String),
}

/// A robot the control loop drives.
pub trait Backend {
    /// Number of joints.
    fn dof(&self) -> usize;

    /// The period [`Backend::advance`] moves time by, seconds.
    fn period(&self) -> f64;

    /// The latest measured state.
    fn state(&self) -> MeasuredState;

    /// Sets the joint position command (radians; clamped into the limits by the backend).
    fn command(&mut self, q: &JointVector) -> Result<(), BackendError>;

    /// Advances one period and returns the new measured state.
    fn advance(&mut self) -> Result<MeasuredState, BackendError>;
}

/// Checks a command for non-finite values in its first `dof` entries.
pub(crate) fn check_command(q: &JointVector, dof: usize) -> Result<(), BackendError> {
    match q.iter().take(dof).position(|v| !v.is_finite()) {
        Some(joint) => Err(BackendError::NonFiniteCommand { joint }),
        None => Ok(()),
    }
}
