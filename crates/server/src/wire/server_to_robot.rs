//! Server → robot: the joint command for an external robot (service `selfmotion/joint_command`).

#[cfg(feature = "ipc")]
use iceoryx2::prelude::ZeroCopySend;
use serde::Serialize;

use super::MAX_JOINTS;

/// Joint command for an external robot (service `selfmotion/joint_command`).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
#[cfg_attr(feature = "ipc", derive(ZeroCopySend))]
#[repr(C)]
#[cfg_attr(feature = "ipc", type_name("selfmotion::JointCommand"))]
pub struct JointCommandMsg {
    /// Increasing per command.
    pub seq: u64,
    /// Server time, s.
    pub t: f64,
    /// Valid joints.
    pub dof: u32,
    /// Reserved, 0.
    pub reserved: u32,
    /// Joint positions, rad.
    pub q: [f64; MAX_JOINTS],
}
