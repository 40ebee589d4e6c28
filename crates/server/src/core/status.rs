//! Status codes a control cycle reports: why input was refused or why the arm stopped.

/// Why the last control cycle did (or did not) move the arm. `Ok` is the only code under which
/// the operator's command was executed unchanged.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
#[repr(u16)]
#[non_exhaustive]
pub enum StatusCode {
    /// Input accepted, command executed.
    Ok = 0,
    /// No operator input has been received yet: holding.
    NoInput = 1,
    /// No new input for longer than the timeout: holding.
    InputTimeout = 2,
    /// A number in the input is NaN or infinite: refused, holding.
    InputNonFinite = 3,
    /// A hand orientation is not a unit quaternion (beyond the tolerance): refused, holding.
    InputBadQuaternion = 4,
    /// A trigger or grip value is outside 0..1: refused, holding.
    InputTriggerOutOfRange = 5,
    /// The selected joint group does not exist: refused, holding.
    InputUnknownGroup = 6,
    /// The sequence number went backwards: refused, holding.
    InputStaleSequence = 7,
    /// The left clutch is pressed but no joint group is selected: holding.
    NoGroupSelected = 8,
    /// The step would have moved a joint past its limit: the arm stopped at the limit.
    HaltJointLimit = 20,
    /// The step would have entered a singularity (σ_min below the threshold): not executed.
    HaltSingularity = 21,
    /// Damped policy: a joint is held at its limit while the others carry on with the task.
    JointLimitActive = 22,
    /// Damped policy: damping is active near a singularity (motion continues, less accurately).
    SingularityDamped = 23,
    /// The measured joint state has the wrong size or a non-finite value: holding.
    MeasuredStateInvalid = 30,
    /// The cycle period is not finite and positive (or longer than 1 s): holding.
    InvalidPeriod = 31,
    /// The backend reports a collision: holding.
    Collision = 32,
    /// The backend failed (an external robot sent no state within its timeout): holding.
    BackendFault = 33,
}

impl StatusCode {
    /// Every code, in numeric order.
    pub const ALL: [StatusCode; 17] = [
        StatusCode::Ok,
        StatusCode::NoInput,
        StatusCode::InputTimeout,
        StatusCode::InputNonFinite,
        StatusCode::InputBadQuaternion,
        StatusCode::InputTriggerOutOfRange,
        StatusCode::InputUnknownGroup,
        StatusCode::InputStaleSequence,
        StatusCode::NoGroupSelected,
        StatusCode::HaltJointLimit,
        StatusCode::HaltSingularity,
        StatusCode::JointLimitActive,
        StatusCode::SingularityDamped,
        StatusCode::MeasuredStateInvalid,
        StatusCode::InvalidPeriod,
        StatusCode::Collision,
        StatusCode::BackendFault,
    ];

    /// The code with wire number `code` (as in the state message), if there is one.
    pub fn from_code(code: u32) -> Option<StatusCode> {
        StatusCode::ALL.into_iter().find(|c| *c as u32 == code)
    }

    /// The snake-case name used on the wire, in logs and in Python (`"ok"`, `"input_timeout"`, …).
    pub fn as_str(self) -> &'static str {
        match self {
            StatusCode::Ok => "ok",
            StatusCode::NoInput => "no_input",
            StatusCode::InputTimeout => "input_timeout",
            StatusCode::InputNonFinite => "input_non_finite",
            StatusCode::InputBadQuaternion => "input_bad_quaternion",
            StatusCode::InputTriggerOutOfRange => "input_trigger_out_of_range",
            StatusCode::InputUnknownGroup => "input_unknown_group",
            StatusCode::InputStaleSequence => "input_stale_sequence",
            StatusCode::NoGroupSelected => "no_group_selected",
            StatusCode::HaltJointLimit => "halt_joint_limit",
            StatusCode::HaltSingularity => "halt_singularity",
            StatusCode::JointLimitActive => "joint_limit_active",
            StatusCode::SingularityDamped => "singularity_damped",
            StatusCode::MeasuredStateInvalid => "measured_state_invalid",
            StatusCode::InvalidPeriod => "invalid_period",
            StatusCode::Collision => "collision",
            StatusCode::BackendFault => "backend_fault",
        }
    }

    /// A short sentence for the operator (the console shows it; the gateway sends this table to
    /// the page in its `welcome` message, so the page keeps no copy).
    pub fn describe(self) -> &'static str {
        match self {
            StatusCode::Ok => "ok",
            StatusCode::NoInput => "waiting for input",
            StatusCode::InputTimeout => "input timed out — holding",
            StatusCode::InputNonFinite => "input refused: not a number — holding",
            StatusCode::InputBadQuaternion => "input refused: bad controller orientation — holding",
            StatusCode::InputTriggerOutOfRange => "input refused: trigger out of range — holding",
            StatusCode::InputUnknownGroup => "input refused: unknown joint group — holding",
            StatusCode::InputStaleSequence => "input refused: out of order — holding",
            StatusCode::NoGroupSelected => "select a joint group first",
            StatusCode::HaltJointLimit => "stopped: joint at its limit",
            StatusCode::HaltSingularity => "stopped: singularity",
            StatusCode::JointLimitActive => "joint held at its limit",
            StatusCode::SingularityDamped => "near a singularity (damped)",
            StatusCode::MeasuredStateInvalid => "robot state invalid — holding",
            StatusCode::InvalidPeriod => "bad control period — holding",
            StatusCode::Collision => "stopped: collision",
            StatusCode::BackendFault => "robot not answering — holding",
        }
    }

    /// Whether the code means the operator's input was refused.
    pub fn is_refusal(self) -> bool {
        matches!(
            self,
            StatusCode::InputNonFinite
                | StatusCode::InputBadQuaternion
                | StatusCode::InputTriggerOutOfRange
                | StatusCode::InputUnknownGroup
                | StatusCode::InputStaleSequence
        )
    }
}

/// A status code plus, for joint-limit halts, the joint that stopped the arm.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub struct Status {
    /// What happened.
    pub code: StatusCode,
    /// 0-based index of the joint at fault, for [`StatusCode::HaltJointLimit`].
    pub joint: Option<u8>,
}

impl Status {
    /// All good.
    pub const OK: Status = Status {
        code: StatusCode::Ok,
        joint: None,
    };

    /// A status without a joint.
    pub const fn of(code: StatusCode) -> Status {
        Status { code, joint: None }
    }
}
