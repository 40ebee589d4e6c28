//! What one control cycle produces.

use nalgebra::IsometryMatrix3;
use selfmotion_kinematics::JointVector;

use super::monitor::Feedback;
use super::status::Status;
use super::switcher::Mode;

/// What one control cycle produces.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TeleopOutput {
    /// Joint position command, radians (first `dof` entries); always inside the limits.
    pub q_cmd: JointVector,
    /// The mode the cycle ran in.
    pub mode: Mode,
    /// Why the command is what it is.
    pub status: Status,
    /// Flange pose at the commanded joints, base frame.
    pub flange: IsometryMatrix3<f64>,
    /// End-effector target pose (EndEffector) or latched flange position with the current
    /// orientation (NullSpace); `None` in Hold.
    pub target: Option<IsometryMatrix3<f64>>,
    /// Left-hand twist about its x axis since engaging NullSpace, radians.
    pub twist: f64,
    /// Null-space speed factor: −1..1 (thesis' k, or proportional).
    pub direction: f64,
    /// Operator feedback.
    pub feedback: Feedback,
    /// Core time, seconds since the first step.
    pub time: f64,
    /// Sequence number of the last accepted input.
    pub input_seq: Option<u64>,
    /// Whether the automatic null-space task (posture) moved the arm this cycle: the motion
    /// that is not the operator's own.
    pub posture_active: bool,
    /// While the status is `tracking_deviation`: how far the joint it names is off its
    /// command, rad.
    pub deviation: Option<f64>,
}
