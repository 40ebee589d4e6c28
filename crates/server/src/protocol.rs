//! Fixed-size `#[repr(C)]` messages of the iceoryx2 services (documented in `docs/protocol.md`).
//!
//! Every message carries an explicit `type_name` so that other binaries and the Python package
//! (which mirrors these layouts with `ctypes`) open the same services. Arrays hold up to
//! [`MAX_JOINTS`] joints; `dof` says how many are valid. Quaternions are `[x, y, z, w]`.

use iceoryx2::prelude::ZeroCopySend;
use nalgebra::UnitQuaternion;
use selfmotion_kinematics::{JointVector, MAX_DOF, MAX_GROUPS};
use serde::Serialize;

use crate::input::{HandInput, OperatorInput};
use crate::teleop::{MeasuredState, TeleopOutput};

/// Joint capacity of every message.
pub const MAX_JOINTS: usize = MAX_DOF;

/// One hand controller.
#[derive(Debug, Clone, Copy, PartialEq, ZeroCopySend, Serialize)]
#[repr(C)]
#[type_name("selfmotion::Hand")]
pub struct HandMsg {
    /// Position, m, world frame.
    pub position: [f64; 3],
    /// Orientation `[x, y, z, w]`, world frame.
    pub orientation: [f64; 4],
    /// Trigger 0..1.
    pub trigger: f64,
    /// Grip 0..1.
    pub grip: f64,
    /// Button bit mask.
    pub buttons: u32,
    /// 1 when tracked, 0 when absent.
    pub tracked: u32,
}

/// Operator input (service `selfmotion/input`).
#[derive(Debug, Clone, Copy, PartialEq, ZeroCopySend, Serialize)]
#[repr(C)]
#[type_name("selfmotion::OperatorInput")]
pub struct OperatorInputMsg {
    /// Strictly increasing per client.
    pub seq: u64,
    /// Sender clock, s.
    pub timestamp: f64,
    /// Sender id (any number unique per client; 0 is fine for a single client).
    pub client_id: u64,
    /// Right hand.
    pub right: HandMsg,
    /// Left hand.
    pub left: HandMsg,
    /// Selected group 0..n_groups−1, or −1 for none.
    pub group: i32,
    /// Reserved, 0.
    pub reserved: u32,
}

/// Robot state (service `selfmotion/state`), one per control cycle.
#[derive(Debug, Clone, Copy, PartialEq, ZeroCopySend, Serialize)]
#[repr(C)]
#[type_name("selfmotion::RobotState")]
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
    /// 1 when the backend reports contact.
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
}

/// Operator feedback (service `selfmotion/feedback`), one per control cycle.
#[derive(Debug, Clone, Copy, PartialEq, ZeroCopySend, Serialize)]
#[repr(C)]
#[type_name("selfmotion::Feedback")]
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
}

/// Joint command for an external robot (service `selfmotion/joint_command`).
#[derive(Debug, Clone, Copy, PartialEq, ZeroCopySend, Serialize)]
#[repr(C)]
#[type_name("selfmotion::JointCommand")]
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

/// Joint state from an external robot (service `selfmotion/joint_state`).
#[derive(Debug, Clone, Copy, PartialEq, ZeroCopySend, Serialize)]
#[repr(C)]
#[type_name("selfmotion::JointState")]
pub struct JointStateMsg {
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

fn quat(r: &nalgebra::Rotation3<f64>) -> [f64; 4] {
    let q = UnitQuaternion::from_rotation_matrix(r);
    [q.i, q.j, q.k, q.w]
}

fn array(v: &JointVector) -> [f64; MAX_JOINTS] {
    let mut a = [0.0; MAX_JOINTS];
    a.copy_from_slice(v.as_slice());
    a
}

impl HandMsg {
    /// An absent hand.
    pub const ABSENT: HandMsg = HandMsg {
        position: [0.0; 3],
        orientation: [0.0, 0.0, 0.0, 1.0],
        trigger: 0.0,
        grip: 0.0,
        buttons: 0,
        tracked: 0,
    };

    fn to_input(self) -> HandInput {
        HandInput {
            tracked: self.tracked != 0,
            position: self.position,
            orientation: self.orientation,
            trigger: self.trigger,
            grip: self.grip,
            buttons: self.buttons,
        }
    }

    /// The message of a hand.
    pub fn from_input(h: &HandInput) -> Self {
        HandMsg {
            position: h.position,
            orientation: h.orientation,
            trigger: h.trigger,
            grip: h.grip,
            buttons: h.buttons,
            tracked: u32::from(h.tracked),
        }
    }
}

impl OperatorInputMsg {
    /// The core's input. A negative group means none; a group too large stays too large, so
    /// validation refuses it with `input_unknown_group`.
    pub fn to_input(&self) -> OperatorInput {
        OperatorInput {
            seq: self.seq,
            timestamp: self.timestamp,
            right: self.right.to_input(),
            left: self.left.to_input(),
            group: usize::try_from(self.group).ok(),
        }
    }

    /// The message of an input.
    pub fn from_input(input: &OperatorInput, client_id: u64) -> Self {
        OperatorInputMsg {
            seq: input.seq,
            timestamp: input.timestamp,
            client_id,
            right: HandMsg::from_input(&input.right),
            left: HandMsg::from_input(&input.left),
            group: input.group.map_or(-1, |g| g.min(i32::MAX as usize) as i32),
            reserved: 0,
        }
    }
}

/// Loop statistics that go into every state message.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct CycleStats {
    /// Cycle counter.
    pub cycle: u64,
    /// Server time, s.
    pub t: f64,
    /// Lateness of this cycle's start, s.
    pub period_error: f64,
    /// Compute time of the previous cycle, s.
    pub compute_time: f64,
    /// Overruns so far.
    pub overruns: u64,
    /// Inputs received this cycle.
    pub inputs_received: u32,
    /// Distinct clients seen.
    pub clients_seen: u32,
}

impl RobotStateMsg {
    /// The state message of one cycle.
    pub fn new(
        out: &TeleopOutput,
        measured: &MeasuredState,
        dof: usize,
        stats: &CycleStats,
    ) -> Self {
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

impl JointStateMsg {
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

/// One field of a message layout.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct FieldLayout {
    /// Field name, as in Rust and in the Python mirror.
    pub name: &'static str,
    /// Byte offset from the start of the message.
    pub offset: usize,
    /// Size in bytes.
    pub size: usize,
}

/// The in-memory layout of one message type, for checking mirrors in other languages.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct MessageLayout {
    /// Rust type name.
    pub name: &'static str,
    /// The iceoryx2 type name the services use.
    pub type_name: &'static str,
    /// `size_of`.
    pub size: usize,
    /// `align_of`.
    pub align: usize,
    /// Fields in declaration order.
    pub fields: Vec<FieldLayout>,
}

macro_rules! layout {
    ($t:ty, $type_name:literal, [$($f:ident),* $(,)?]) => {{
        fn size_of_field<T, F>(_: fn(&T) -> &F) -> usize {
            std::mem::size_of::<F>()
        }
        MessageLayout {
            name: stringify!($t),
            type_name: $type_name,
            size: std::mem::size_of::<$t>(),
            align: std::mem::align_of::<$t>(),
            fields: vec![$(FieldLayout {
                name: stringify!($f),
                offset: std::mem::offset_of!($t, $f),
                size: size_of_field::<$t, _>(|m| &m.$f),
            }),*],
        }
    }};
}

/// Layouts of every message type (the Python package checks its `ctypes` mirror against these).
pub fn layouts() -> Vec<MessageLayout> {
    vec![
        layout!(
            HandMsg,
            "selfmotion::Hand",
            [position, orientation, trigger, grip, buttons, tracked]
        ),
        layout!(
            OperatorInputMsg,
            "selfmotion::OperatorInput",
            [seq, timestamp, client_id, right, left, group, reserved]
        ),
        layout!(
            RobotStateMsg,
            "selfmotion::RobotState",
            [
                cycle,
                t,
                input_seq,
                dof,
                mode,
                status,
                status_joint,
                q,
                qd,
                q_cmd,
                flange_position,
                flange_orientation,
                target_position,
                target_orientation,
                has_target,
                collision,
                sigma_min,
                sigma_min_position,
                twist,
                direction,
                period_error,
                compute_time,
                overruns,
                inputs_received,
                clients_seen
            ]
        ),
        layout!(
            FeedbackMsg,
            "selfmotion::Feedback",
            [
                cycle,
                t,
                dof,
                groups,
                normalized,
                joint_state,
                color,
                hints,
                singular,
                haptic_hand,
                haptic_amplitude,
                haptic_duration,
                group_residuals
            ]
        ),
        layout!(
            JointCommandMsg,
            "selfmotion::JointCommand",
            [seq, t, dof, reserved, q]
        ),
        layout!(
            JointStateMsg,
            "selfmotion::JointState",
            [t, dof, collision, q, qd]
        ),
    ]
}
