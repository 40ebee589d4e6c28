//! Server → operator: the robot state and the operator feedback, one of each per cycle
//! (services `selfmotion/state` and `selfmotion/feedback`).

#[cfg(feature = "ipc")]
use iceoryx2::prelude::ZeroCopySend;
use nalgebra::UnitQuaternion;
use selfmotion_kinematics::{JointVector, MAX_GROUPS};
use serde::Serialize;

use super::MAX_JOINTS;
use crate::core::clearance::Body;
use crate::core::{MeasuredState, TeleopOutput};
use crate::cycle::CycleStats;

/// Robot state (service `selfmotion/state`), one per control cycle.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
#[cfg_attr(feature = "ipc", derive(ZeroCopySend))]
#[cfg_attr(feature = "record", derive(schemars::JsonSchema))]
#[repr(C)]
#[cfg_attr(feature = "ipc", type_name("selfmotion::RobotState"))]
pub struct RobotStateMsg {
    /// Control cycle counter.
    pub cycle: u64,
    /// Server time since start, s.
    pub t: f64,
    /// Sequence number of the last accepted input (0 = none yet).
    pub input_seq: u64,
    /// Valid joints.
    pub dof: u32,
    /// 0 hold, 1 end-effector, 2 null-space.
    pub mode: u32,
    /// `StatusCode` as a number.
    pub status: u32,
    /// Joint at fault for joint-limit statuses, −1 otherwise.
    pub status_joint: i32,
    /// Measured joint positions, rad.
    pub q: [f64; MAX_JOINTS],
    /// Measured joint velocities, rad/s.
    pub qd: [f64; MAX_JOINTS],
    /// Commanded joint positions, rad.
    pub q_cmd: [f64; MAX_JOINTS],
    /// Flange position at the command, m, base frame.
    pub flange_position: [f64; 3],
    /// Flange orientation `[x, y, z, w]`.
    pub flange_orientation: [f64; 4],
    /// Target position (see `has_target`).
    pub target_position: [f64; 3],
    /// Target orientation `[x, y, z, w]`.
    pub target_orientation: [f64; 4],
    /// 1 when a target exists (end-effector or null-space mode).
    pub has_target: u32,
    /// 1 when the backend reports contact (the simulator, or a robot's collision detection).
    pub collision: u32,
    /// σ_min(J).
    pub sigma_min: f64,
    /// σ_min(J_p).
    pub sigma_min_position: f64,
    /// Left-hand twist since engaging null space, rad.
    pub twist: f64,
    /// Null-space speed factor −1..1.
    pub direction: f64,
    /// Start-of-cycle lateness against the absolute deadline, s.
    pub period_error: f64,
    /// Compute time of the previous cycle, s.
    pub compute_time: f64,
    /// Cycles that overran their period so far.
    pub overruns: u64,
    /// Input samples received in this cycle.
    pub inputs_received: u32,
    /// Distinct clients seen since start.
    pub clients_seen: u32,
    /// The client owning control (valid when `has_owner` is 1).
    pub owner: u64,
    /// 1 when a client owns control.
    pub has_owner: u32,
    /// Inputs refused this cycle because another client owns control.
    pub refused_inputs: u32,
    /// Bit mask: [`RobotStateMsg::RECORDING_FAILED`], [`RobotStateMsg::POSTURE_ACTIVE`].
    pub flags: u32,
    /// The backend's fault this cycle (0 none; `BackendError::code`).
    pub fault: u32,
    /// Measured joint torques, N·m (zeros when not measured).
    pub torque: [f64; MAX_JOINTS],
    /// External joint torques, N·m (zeros when unknown).
    pub external_torque: [f64; MAX_JOINTS],
    /// 1 when the robot reports its session (KUKA FRI); the `robot_*` fields are valid then.
    pub has_robot_report: u32,
    /// FRI session state: 0 IDLE … 4 COMMANDING_ACTIVE.
    pub robot_session: u32,
    /// FRI connection quality: 0 POOR, 1 FAIR, 2 GOOD, 3 EXCELLENT.
    pub robot_quality: u32,
    /// Safety: 0 normal, 1–3 safety stop levels 0–2.
    pub robot_safety: u32,
    /// 1 when every drive is active.
    pub robot_drives_active: u32,
    /// 1 when `robot_redundancy` is valid.
    pub has_redundancy: u32,
    /// Tracking performance 0..1.
    pub robot_tracking: f64,
    /// The redundancy value (FRI 2.x: A3, rad).
    pub robot_redundancy: f64,
    /// The pair of a clearance status (`status` 25–27, 32): link and body as `Body` codes
    /// (links 0–99, obstacles 100–199, floor 200; `u32::MAX` = none).
    pub status_pair: [u32; 2],
    /// The clearance indicator: 0 clear, 1 near, 2 stopped, 3 contact.
    pub clearance_state: u32,
    /// 1 when `closest_*` are valid (there is something to be near).
    pub has_closest: u32,
    /// The pair with the smallest distance (`Body` codes).
    pub closest_pair: [u32; 2],
    /// Its signed distance at the command, m (negative: penetrating).
    pub closest_distance: f64,
    /// Its witness point on the link, m, base frame.
    pub closest_point_a: [f64; 3],
    /// Its witness point on the other body, m, base frame.
    pub closest_point_b: [f64; 3],
}

/// Operator feedback (service `selfmotion/feedback`), one per control cycle.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
#[cfg_attr(feature = "ipc", derive(ZeroCopySend))]
#[cfg_attr(feature = "record", derive(schemars::JsonSchema))]
#[repr(C)]
#[cfg_attr(feature = "ipc", type_name("selfmotion::Feedback"))]
pub struct FeedbackMsg {
    /// Control cycle counter.
    pub cycle: u64,
    /// Server time, s.
    pub t: f64,
    /// Valid joints.
    pub dof: u32,
    /// Valid groups.
    pub groups: u32,
    /// Joint position between its limits, 0..1.
    pub normalized: [f64; MAX_JOINTS],
    /// Per joint: 0 ok, 1 near, 2 at lower limit, 3 at upper limit.
    pub joint_state: [u8; MAX_JOINTS],
    /// Per joint: 0 green, 1 red, 2 magenta.
    pub color: [u8; MAX_JOINTS],
    /// Per group: hint −1 / 0 / +1.
    pub hints: [i8; MAX_GROUPS],
    /// 1 when singular.
    pub singular: u32,
    /// Haptic pulse: −1 none, 0 left, 1 right.
    pub haptic_hand: i32,
    /// Pulse amplitude 0..1.
    pub haptic_amplitude: f64,
    /// Pulse duration, s.
    pub haptic_duration: f64,
    /// Per group: share of the motion outside the group (0 = pure).
    pub group_residuals: [f64; MAX_GROUPS],
    /// Clearance indicator: 0 clear, 1 near, 2 stopped, 3 contact.
    pub clearance_state: u32,
    /// Its colour: 0 green, 1 red, 3 amber.
    pub clearance_color: u32,
}

fn quat(r: &nalgebra::Rotation3<f64>) -> [f64; 4] {
    let q = UnitQuaternion::from_rotation_matrix(r);
    [q.i, q.j, q.k, q.w]
}

fn array(v: &JointVector) -> [f64; MAX_JOINTS] {
    let mut a = [0.0; MAX_JOINTS];
    a.copy_from_slice(v.as_slice());
    a
}

impl RobotStateMsg {
    /// `flags` bit: writing the recording failed (the loop goes on without it).
    pub const RECORDING_FAILED: u32 = 1;
    /// `flags` bit: the automatic null-space task (`teleop.posture`) moved the arm this cycle.
    pub const POSTURE_ACTIVE: u32 = 2;

    /// The state message of one cycle.
    pub fn new(
        out: &TeleopOutput,
        measured: &MeasuredState,
        dof: usize,
        stats: &CycleStats,
    ) -> Self {
        let report = measured.report.as_ref();
        let closest = out.feedback.clearance.closest;
        let (target_position, target_orientation, has_target) = match &out.target {
            Some(t) => (t.translation.vector.into(), quat(&t.rotation), 1),
            None => ([0.0; 3], [0.0, 0.0, 0.0, 1.0], 0),
        };
        RobotStateMsg {
            cycle: stats.cycle,
            t: stats.t,
            input_seq: out.input_seq.unwrap_or(0),
            dof: dof as u32,
            mode: out.mode as u32,
            status: out.status.code as u32,
            status_joint: out.status.joint.map_or(-1, i32::from),
            q: array(&measured.q),
            qd: array(&measured.qd),
            q_cmd: array(&out.q_cmd),
            flange_position: out.flange.translation.vector.into(),
            flange_orientation: quat(&out.flange.rotation),
            target_position,
            target_orientation,
            has_target,
            collision: u32::from(measured.collision),
            sigma_min: out.feedback.sigma_min,
            sigma_min_position: out.feedback.sigma_min_position,
            twist: out.twist,
            direction: out.direction,
            period_error: stats.period_error,
            compute_time: stats.compute_time,
            overruns: stats.overruns,
            inputs_received: stats.inputs_received,
            clients_seen: stats.clients_seen,
            owner: stats.owner.unwrap_or(0),
            has_owner: u32::from(stats.owner.is_some()),
            refused_inputs: stats.refused_inputs,
            flags: if stats.recording_failed {
                Self::RECORDING_FAILED
            } else {
                0
            } | if out.posture_active {
                Self::POSTURE_ACTIVE
            } else {
                0
            },
            fault: stats.fault,
            torque: array(&measured.torque),
            external_torque: array(&measured.external_torque),
            has_robot_report: u32::from(measured.report.is_some()),
            robot_session: report.map_or(0, |r| u32::from(r.session)),
            robot_quality: report.map_or(0, |r| u32::from(r.quality)),
            robot_safety: report.map_or(0, |r| u32::from(r.safety)),
            robot_drives_active: report.map_or(0, |r| u32::from(r.drives_active)),
            has_redundancy: u32::from(report.and_then(|r| r.redundancy).is_some()),
            robot_tracking: report.map_or(0.0, |r| r.tracking),
            robot_redundancy: report.and_then(|r| r.redundancy).unwrap_or(0.0),
            status_pair: out
                .status
                .pair
                .map_or([Body::NONE_CODE; 2], |(a, b)| [a.code(), b.code()]),
            clearance_state: out.feedback.clearance.state as u32,
            has_closest: u32::from(closest.is_some()),
            closest_pair: closest.map_or([Body::NONE_CODE; 2], |p| [p.a.code(), p.b.code()]),
            closest_distance: closest.map_or(0.0, |p| p.distance),
            closest_point_a: closest.map_or([0.0; 3], |p| p.point_a.into()),
            closest_point_b: closest.map_or([0.0; 3], |p| p.point_b.into()),
        }
    }
}

impl FeedbackMsg {
    /// The feedback message of one cycle.
    pub fn new(out: &TeleopOutput, stats: &CycleStats) -> Self {
        let f = &out.feedback;
        let mut msg = FeedbackMsg {
            cycle: stats.cycle,
            t: stats.t,
            dof: f.dof as u32,
            groups: f.groups as u32,
            normalized: [0.0; MAX_JOINTS],
            joint_state: [0; MAX_JOINTS],
            color: [0; MAX_JOINTS],
            hints: f.hints,
            singular: u32::from(f.singular),
            haptic_hand: -1,
            haptic_amplitude: 0.0,
            haptic_duration: 0.0,
            group_residuals: f.group_residuals,
            clearance_state: f.clearance.state as u32,
            clearance_color: f.clearance.state.color() as u32,
        };
        for (i, j) in f.joints.iter().enumerate().take(f.dof) {
            msg.normalized[i] = j.normalized;
            msg.joint_state[i] = j.state as u8;
            msg.color[i] = j.color as u8;
        }
        if let Some(p) = f.haptic {
            msg.haptic_hand = p.hand as i32;
            msg.haptic_amplitude = p.amplitude;
            msg.haptic_duration = p.duration;
        }
        msg
    }
}
