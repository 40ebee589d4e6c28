//! The robot's measured state, as the core consumes it.

use selfmotion_kinematics::{JointVector, joint_vector};

/// The robot's measured joint state, as a backend reports it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MeasuredState {
    /// Joint positions, radians (first `dof` entries).
    pub q: JointVector,
    /// Joint velocities, rad/s.
    pub qd: JointVector,
    /// Backend time, seconds.
    pub t: f64,
    /// Whether links touch the ground or each other.
    pub collision: bool,
    /// Whether the backend failed this period (an external robot went silent); the core holds.
    pub backend_fault: bool,
    /// Measured joint torques, N·m (zeros when the backend measures none).
    pub torque: JointVector,
    /// External joint torques (measured minus the robot's own), N·m (zeros when unknown).
    pub external_torque: JointVector,
    /// The robot's own report of its session and safety, when it gives one (KUKA FRI).
    pub report: Option<RobotReport>,
    /// The joint positions the robot's own controller holds right now, rad — the last command
    /// it accepted (KUKA FRI: the interpolator's setpoint before commanding, the last command
    /// sent while commanding; libfranka calls it `q_d`), when it reports them. A compliant or
    /// sagging arm is measured off this; the core re-starts its command here, so the first
    /// command after a fault is no step for the robot.
    pub setpoint: Option<JointVector>,
    /// The robot runs a compliant (impedance) control mode (KUKA FRI's joint or Cartesian
    /// impedance, an external robot's `compliant` flag): the measured joints lie off the
    /// setpoint by design, and the core's tracking band is `resync.impedance_tolerance`.
    pub compliant: bool,
}

/// What a real robot's interface reports about itself each cycle (KUKA FRI's codes).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RobotReport {
    /// Session state: 0 IDLE, 1 MONITORING_WAIT, 2 MONITORING_READY, 3 COMMANDING_WAIT,
    /// 4 COMMANDING_ACTIVE.
    pub session: u8,
    /// Connection quality: 0 POOR, 1 FAIR, 2 GOOD, 3 EXCELLENT.
    pub quality: u8,
    /// Safety: 0 normal operation, 1–3 safety stop levels 0–2.
    pub safety: u8,
    /// Whether every drive is active.
    pub drives_active: bool,
    /// Tracking performance 0..1 (how fully the robot carries out the commands).
    pub tracking: f64,
    /// The redundancy value (FRI 2.x: the A3 angle, rad), when the robot sends one.
    pub redundancy: Option<f64>,
}

impl MeasuredState {
    /// A state at rest at joint positions `q` (at most [`MAX_DOF`](selfmotion_kinematics::MAX_DOF) values).
    pub fn at_rest(q: &[f64]) -> Self {
        MeasuredState {
            q: joint_vector(q),
            qd: JointVector::zeros(),
            t: 0.0,
            collision: false,
            backend_fault: false,
            torque: JointVector::zeros(),
            external_torque: JointVector::zeros(),
            report: None,
            setpoint: None,
            compliant: false,
        }
    }
}
