//! Robot → server: the measured joint state of an external robot (service
//! `selfmotion/joint_state`).

#[cfg(feature = "ipc")]
use iceoryx2::prelude::ZeroCopySend;
use serde::Serialize;

use super::MAX_JOINTS;
use crate::core::MeasuredState;

/// Joint state from an external robot (service `selfmotion/joint_state`).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
#[cfg_attr(feature = "ipc", derive(ZeroCopySend))]
#[repr(C)]
#[cfg_attr(feature = "ipc", type_name("selfmotion::MeasuredState"))]
pub struct MeasuredStateMsg {
    /// Robot clock, s.
    pub t: f64,
    /// Valid joints.
    pub dof: u32,
    /// 1 when links touch.
    pub collision: u32,
    /// Joint positions, rad.
    pub q: [f64; MAX_JOINTS],
    /// Joint velocities, rad/s.
    pub qd: [f64; MAX_JOINTS],
}

impl MeasuredStateMsg {
    /// The measured state it carries (entries past `dof` are ignored).
    pub fn to_measured(&self) -> MeasuredState {
        let mut s = MeasuredState::at_rest(&[]);
        let n = (self.dof as usize).min(MAX_JOINTS);
        s.q.as_mut_slice()[..n].copy_from_slice(&self.q[..n]);
        s.qd.as_mut_slice()[..n].copy_from_slice(&self.qd[..n]);
        s.t = self.t;
        s.collision = self.collision != 0;
        s
    }
}
