//! Messages decoded for their readers — the same for an in-process
//! [`Session`](crate::apps::session::Session) and for a live [`Client`](crate::ipc::client::Client):
//! [`State`] (Python's `State`) from a [`RobotStateMsg`], and the feedback accessors of
//! [`FeedbackMsg`] (Python's `Feedback`).

use nalgebra::{IsometryMatrix3, Quaternion, Translation3, UnitQuaternion};
use selfmotion_kinematics::Chain;
use thiserror::Error;

use super::{FeedbackMsg, MAX_JOINTS, RobotStateMsg};
use crate::core::clearance::Body;
use crate::core::monitor::{BarColor, ClearanceState, HapticPulse, JointStatus, Side};
use crate::core::status::{Status, StatusCode};
use crate::core::switcher::Mode;

/// Why a state message could not be decoded.
#[derive(Debug, Error, Clone, PartialEq)]
#[non_exhaustive]
pub enum StateError {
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

impl FeedbackMsg {
    /// Valid joints (`dof`, clamped to the capacity).
    fn joints(&self) -> usize {
        (self.dof as usize).min(MAX_JOINTS)
    }

    /// Valid groups (`groups`, clamped to the capacity).
    fn group_count(&self) -> usize {
        (self.groups as usize).min(self.hints.len())
    }

    /// Per joint: position between the limits, 0 (lower) .. 1 (upper).
    pub fn normalized(&self) -> &[f64] {
        &self.normalized[..self.joints()]
    }

    /// Per joint: where it is relative to its limits (an unknown code reads as `ok`).
    pub fn joint_statuses(&self) -> impl Iterator<Item = JointStatus> + '_ {
        self.joint_state[..self.joints()]
            .iter()
            .map(|c| JointStatus::from_code(*c).unwrap_or_default())
    }

    /// Per joint: bar colour (an unknown code reads as green).
    pub fn colors(&self) -> impl Iterator<Item = BarColor> + '_ {
        self.color[..self.joints()]
            .iter()
            .map(|c| BarColor::from_code(*c).unwrap_or_default())
    }

    /// Per group: hint arrow −1, 0, +1.
    pub fn group_hints(&self) -> &[i8] {
        &self.hints[..self.group_count()]
    }

    /// Per group: how much joints outside the group move with it, 0..1.
    pub fn residuals(&self) -> &[f64] {
        &self.group_residuals[..self.group_count()]
    }

    /// Whether the arm is at a singularity.
    pub fn is_singular(&self) -> bool {
        self.singular != 0
    }

    /// The haptic pulse requested this cycle, if any.
    pub fn haptic_pulse(&self) -> Option<HapticPulse> {
        let hand = match self.haptic_hand {
            0 => Side::Left,
            1 => Side::Right,
            _ => return None,
        };
        Some(HapticPulse {
            hand,
            amplitude: self.haptic_amplitude,
            duration: self.haptic_duration,
        })
    }
}

/// The robot state of one cycle, decoded.
#[derive(Debug, Clone, PartialEq)]
pub struct State {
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
    pub joint_status: Vec<JointStatus>,
    /// Smallest singular value of the full Jacobian at the command.
    pub sigma_min: f64,
    /// Whether the backend reports a contact.
    pub collision: bool,
    /// The clearance indicator.
    pub clearance: ClearanceState,
    /// The pair with the smallest distance and that distance, m (`None`: nothing to be near).
    pub closest: Option<(Body, Body, f64)>,
}

impl State {
    /// Decodes a state message (and the same cycle's feedback, for the joint status) for `chain`.
    pub fn from_messages(
        state: &RobotStateMsg,
        feedback: Option<&FeedbackMsg>,
        chain: &Chain,
    ) -> Result<Self, StateError> {
        let n = chain.dof();
        if state.dof as usize != n {
            return Err(StateError::DofMismatch {
                expected: n,
                got: state.dof as usize,
            });
        }
        if let Some(i) = state.q[..n].iter().position(|v| !v.is_finite()) {
            return Err(StateError::NonFinite(i));
        }
        let mode = Mode::from_code(state.mode).ok_or(StateError::UnknownCode {
            what: "mode",
            code: state.mode,
        })?;
        let code = StatusCode::from_code(state.status).ok_or(StateError::UnknownCode {
            what: "status",
            code: state.status,
        })?;
        let flange = chain
            .flange_pose(&state.q[..n])
            .map_err(|_| StateError::NonFinite(0))?;
        let [x, y, z, w] = state.flange_orientation;
        let rotation = UnitQuaternion::from_quaternion(Quaternion::new(w, x, y, z));
        let flange_cmd = IsometryMatrix3::from_parts(
            Translation3::from(state.flange_position),
            rotation.to_rotation_matrix(),
        );
        let joint_status = match feedback {
            Some(f) if f.dof as usize == n => f.joint_statuses().collect(),
            _ => vec![JointStatus::Ok; n],
        };
        Ok(State {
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
                pair: Body::from_code(state.status_pair[0])
                    .zip(Body::from_code(state.status_pair[1])),
            },
            joint_status,
            sigma_min: state.sigma_min,
            collision: state.collision != 0,
            clearance: ClearanceState::from_code(state.clearance_state as u8).unwrap_or_default(),
            closest: (state.has_closest != 0)
                .then(|| {
                    Body::from_code(state.closest_pair[0])
                        .zip(Body::from_code(state.closest_pair[1]))
                        .map(|(a, b)| (a, b, state.closest_distance))
                })
                .flatten(),
        })
    }
}
