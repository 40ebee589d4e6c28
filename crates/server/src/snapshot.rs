//! A decoded view of one control cycle — the same for an in-process [`Session`](crate::session::Session)
//! and for a [`Client`](crate::client::Client) of a running server.

use nalgebra::{IsometryMatrix3, Quaternion, Translation3, UnitQuaternion};
use selfmotion_kinematics::Chain;
use thiserror::Error;

use crate::monitor::{BarColor, JointState};
use crate::protocol::{FeedbackMsg, MAX_JOINTS, RobotStateMsg};
use crate::status::{Status, StatusCode};
use crate::switcher::Mode;

/// Why a state message could not be decoded.
#[derive(Debug, Error, Clone, PartialEq)]
#[non_exhaustive]
pub enum SnapshotError {
    /// The message's joint count does not match the robot model.
    #[error("the state has {got} joints, the robot model {expected}")]
    DofMismatch {
        /// Joints of the model.
        expected: usize,
        /// Joints in the message.
        got: usize,
    },
    /// A code in the message is unknown to this version.
    #[error("unknown {what} code {code}")]
    UnknownCode {
        /// `"mode"` or `"status"`.
        what: &'static str,
        /// The number received.
        code: u32,
    },
    /// A joint value is not finite.
    #[error("the state's joint {0} is not finite")]
    NonFinite(usize),
}

/// Operator feedback of one cycle, decoded.
#[derive(Debug, Clone, PartialEq)]
pub struct FeedbackView {
    /// Server time, s.
    pub t: f64,
    /// Per joint: position between the limits, 0 (lower) .. 1 (upper).
    pub normalized: Vec<f64>,
    /// Per joint: where it is relative to its limits.
    pub joint_status: Vec<JointState>,
    /// Per joint: bar colour.
    pub colors: Vec<BarColor>,
    /// Per group: hint arrow −1, 0, +1.
    pub hints: Vec<i8>,
    /// Whether the arm is at a singularity.
    pub singular: bool,
    /// A haptic pulse requested this cycle: (`"left"`/`"right"`, amplitude 0..1, duration s).
    pub haptic: Option<(&'static str, f64, f64)>,
    /// Per group: how much joints outside the group move with it, 0..1.
    pub group_residuals: Vec<f64>,
}

impl FeedbackView {
    /// Decodes a feedback message (unknown codes read as `ok`/green, counts are clamped).
    pub fn from_message(msg: &FeedbackMsg) -> Self {
        let n = (msg.dof as usize).min(MAX_JOINTS);
        let g = (msg.groups as usize).min(msg.hints.len());
        FeedbackView {
            t: msg.t,
            normalized: msg.normalized[..n].to_vec(),
            joint_status: msg.joint_state[..n]
                .iter()
                .map(|c| JointState::from_code(*c).unwrap_or_default())
                .collect(),
            colors: msg.color[..n]
                .iter()
                .map(|c| BarColor::from_code(*c).unwrap_or_default())
                .collect(),
            hints: msg.hints[..g].to_vec(),
            singular: msg.singular != 0,
            haptic: match msg.haptic_hand {
                0 => Some(("left", msg.haptic_amplitude, msg.haptic_duration)),
                1 => Some(("right", msg.haptic_amplitude, msg.haptic_duration)),
                _ => None,
            },
            group_residuals: msg.group_residuals[..g].to_vec(),
        }
    }
}

/// The robot state of one cycle, decoded.
#[derive(Debug, Clone, PartialEq)]
pub struct Snapshot {
    /// Server time, s.
    pub t: f64,
    /// Cycle counter.
    pub cycle: u64,
    /// Sequence number of the last accepted input (0 if none).
    pub input_seq: u64,
    /// Measured joint positions, rad.
    pub q: Vec<f64>,
    /// Measured joint velocities, rad/s.
    pub qd: Vec<f64>,
    /// Commanded joint positions, rad.
    pub q_cmd: Vec<f64>,
    /// Flange pose at the measured joints, base frame.
    pub flange: IsometryMatrix3<f64>,
    /// Flange pose at the commanded joints, base frame.
    pub flange_cmd: IsometryMatrix3<f64>,
    /// The cycle's mode.
    pub mode: Mode,
    /// Why the command is what it is.
    pub status: Status,
    /// Per joint, from the monitor (all `ok` when no feedback is known yet).
    pub joint_status: Vec<JointState>,
    /// Smallest singular value of the full Jacobian at the command.
    pub sigma_min: f64,
    /// Whether links touch the floor or each other.
    pub collision: bool,
}

impl Snapshot {
    /// Decodes a state message (and the same cycle's feedback, for the joint status) for `chain`.
    pub fn from_messages(
        state: &RobotStateMsg,
        feedback: Option<&FeedbackMsg>,
        chain: &Chain,
    ) -> Result<Self, SnapshotError> {
        let n = chain.dof();
        if state.dof as usize != n {
            return Err(SnapshotError::DofMismatch {
                expected: n,
                got: state.dof as usize,
            });
        }
        if let Some(i) = state.q[..n].iter().position(|v| !v.is_finite()) {
            return Err(SnapshotError::NonFinite(i));
        }
        let mode = Mode::from_code(state.mode).ok_or(SnapshotError::UnknownCode {
            what: "mode",
            code: state.mode,
        })?;
        let code = StatusCode::from_code(state.status).ok_or(SnapshotError::UnknownCode {
            what: "status",
            code: state.status,
        })?;
        let flange = chain
            .flange_pose(&state.q[..n])
            .map_err(|_| SnapshotError::NonFinite(0))?;
        let [x, y, z, w] = state.flange_orientation;
        let rotation = UnitQuaternion::from_quaternion(Quaternion::new(w, x, y, z));
        let flange_cmd = IsometryMatrix3::from_parts(
            Translation3::from(state.flange_position),
            rotation.to_rotation_matrix(),
        );
        let joint_status = match feedback {
            Some(f) if f.dof as usize == n => f.joint_state[..n]
                .iter()
                .map(|c| JointState::from_code(*c).unwrap_or_default())
                .collect(),
            _ => vec![JointState::Ok; n],
        };
        Ok(Snapshot {
            t: state.t,
            cycle: state.cycle,
            input_seq: state.input_seq,
            q: state.q[..n].to_vec(),
            qd: state.qd[..n].to_vec(),
            q_cmd: state.q_cmd[..n].to_vec(),
            flange,
            flange_cmd,
            mode,
            status: Status {
                code,
                joint: u8::try_from(state.status_joint).ok(),
            },
            joint_status,
            sigma_min: state.sigma_min,
            collision: state.collision != 0,
        })
    }
}
