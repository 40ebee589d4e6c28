//! Fixed-size `#[repr(C)]` messages, one file per direction (documented in `docs/protocol.md`):
//!
//! - [`operator_to_server`]: the operator input;
//! - [`server_to_operator`]: the robot state and the operator feedback, once per cycle;
//! - [`server_to_robot`]: the joint command for an external robot;
//! - [`robot_to_server`]: the measured joint state of an external robot;
//! - [`decode`]: state and feedback messages decoded into [`State`] and
//!   [`Feedback`](crate::Feedback), the same for sessions and live clients;
//! - [`layout`]: field offsets, for the Python `ctypes` mirror.
//!
//! With the `ipc` feature every message is an iceoryx2 payload with an explicit `type_name`, so
//! other binaries and the Python package open the same services. Arrays hold up to
//! [`MAX_JOINTS`] joints; `dof` says how many are valid. Quaternions are `[x, y, z, w]`.

pub mod decode;
pub mod layout;
pub mod operator_to_server;
pub mod robot_to_server;
pub mod server_to_operator;
pub mod server_to_robot;

use selfmotion_kinematics::MAX_DOF;

pub use decode::{State, StateError};
pub use layout::{FieldLayout, MessageLayout, layouts};
pub use operator_to_server::{HandMsg, OperatorInputMsg};
pub use robot_to_server::MeasuredStateMsg;
pub use server_to_operator::{FeedbackMsg, RobotStateMsg};
pub use server_to_robot::JointCommandMsg;

/// Joint capacity of every message.
pub const MAX_JOINTS: usize = MAX_DOF;
