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
    /// The joint positions the robot's controller holds now (the last command it accepted),
    /// rad; valid when `has_setpoint` is 1. The server re-starts its command here after a
    /// fault, so the first command to a robot that came back is no step for it.
    pub setpoint: [f64; MAX_JOINTS],
    /// 1 when `setpoint` is valid, 0 when the robot does not report one.
    pub has_setpoint: u32,
    /// 1 when the robot runs a compliant (impedance) control mode: its joints lie off the
    /// setpoint by design, and the server's tracking band is `resync.impedance_tolerance`.
    pub compliant: u32,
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
        s.compliant = self.compliant != 0;
        // A non-finite setpoint makes the state invalid (the core holds), as a non-finite q does.
        if self.has_setpoint == 1 {
            let mut sp = selfmotion_kinematics::JointVector::zeros();
            sp.as_mut_slice()[..n].copy_from_slice(&self.setpoint[..n]);
            s.setpoint = Some(sp);
        }
        s
    }
}
