//! Status codes a control cycle reports: why input was refused or why the arm stopped.
//!
//! One status per cycle, decided in one place by this precedence (highest first):
//! 1. a hold, the first stage's that found one: `invalid_period`, `measured_state_invalid`; a
//!    re-sync (`loop_stalled` or another requested reason, `resynced` after a fault,
//!    `tracking_deviation`); `collision` on a new contact; the input's refusal (`input_*`),
//!    `backend_fault`, `no_input`, `input_timeout`;
//! 2. the mode's own: in Hold `collision` (waiting for a fresh clutch in contact),
//!    `reclutch_required`, `no_group_selected` or `ok`; while moving the controller's
//!    `halt_joint_limit`, `halt_singularity`, `joint_limit_active`, `singularity_damped` or `ok`;
//! 3. while moving, over `ok` and `cartesian_speed_limited` only: `clearance_stop` /
//!    `clearance_near`, else `contact_escape` while backing out of a contact;
//! 4. `cartesian_speed_limited` over `ok`.

use super::clearance::Body;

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
    /// A tracked hand is outside the operator workspace (`input.workspace_min/max`): refused,
    /// holding; the next valid input re-anchors the clutch.
    InputOutOfWorkspace = 9,
    /// A tracked hand moved or turned farther than `input.max_hand_jump(_deg)` since the
    /// previous input, or faster than `input.max_hand_speed` over the last 0.1 s (a tracking
    /// glitch): refused, holding; a fresh clutch re-anchors.
    InputHandJump = 10,
    /// Another operator client owns control: this client's input is refused (it may watch).
    NotOwner = 11,
    /// Holding until the clutch is released and pressed again (after a re-sync or a change of
    /// owner, a clutch still held from before does not move the arm).
    ReclutchRequired = 12,
    /// The step would have moved a joint past its limit: the arm stopped at the limit.
    HaltJointLimit = 20,
    /// The step would have entered a singularity (σ_min below the threshold): not executed.
    HaltSingularity = 21,
    /// Damped policy: a joint is held at its limit while the others carry on with the task.
    JointLimitActive = 22,
    /// Damped policy: damping is active near a singularity (motion continues, less accurately).
    SingularityDamped = 23,
    /// The flange speed was limited to `shaping.cartesian_speed` / `angular_speed_deg` (the
    /// hand moves faster than the arm may follow); motion continues.
    CartesianSpeedLimited = 24,
    /// Slowing down: a link is closer than `clearance.slow_distance` to an obstacle, the floor or
    /// another link (the pair is in the status); motion away from it is not slowed.
    ClearanceNear = 25,
    /// Stopped before contact: a link is at `clearance.stop_distance` (the pair is in the
    /// status); only motion that increases the distance is executed.
    ClearanceStop = 26,
    /// After a contact: backing away at `clearance.escape_speed`; motion that reduces the
    /// clearance further is not executed.
    ContactEscape = 27,
    /// The measured joint state has the wrong size or a non-finite value: holding.
    MeasuredStateInvalid = 30,
    /// The cycle period is not finite and positive (or longer than 1 s): holding.
    InvalidPeriod = 31,
    /// A contact (the backend reports one, or the clearance model finds the shapes touching):
    /// holding until the clutch is released and pressed again; then only motion away from the
    /// contact is allowed, slowly (`contact_escape`).
    Collision = 32,
    /// The backend failed (an external robot sent no state within its timeout, or an invalid
    /// one): holding.
    BackendFault = 33,
    /// The robot came back after a fault (or connected): the core re-started from the measured
    /// state; clutch again.
    Resynced = 34,
    /// A measured joint is farther than `resync.tolerance` from the command (the arm was pushed,
    /// blocked, sags or is read wrongly): the first time the command re-syncs to the robot by a
    /// shaped transition; still off after that, a fault — the command holds, naming the joint,
    /// until a clutch is pressed again.
    TrackingDeviation = 35,
    /// The loop missed more than `loop.max_missed_periods` periods (the process was stopped or
    /// starved): holding, re-synced to the measured state; clutch again.
    LoopStalled = 36,
}

impl StatusCode {
    /// Every code, in numeric order.
    pub const ALL: [StatusCode; 28] = [
        StatusCode::Ok,
        StatusCode::NoInput,
        StatusCode::InputTimeout,
        StatusCode::InputNonFinite,
        StatusCode::InputBadQuaternion,
        StatusCode::InputTriggerOutOfRange,
        StatusCode::InputUnknownGroup,
        StatusCode::InputStaleSequence,
        StatusCode::NoGroupSelected,
        StatusCode::InputOutOfWorkspace,
        StatusCode::InputHandJump,
        StatusCode::NotOwner,
        StatusCode::ReclutchRequired,
        StatusCode::HaltJointLimit,
        StatusCode::HaltSingularity,
        StatusCode::JointLimitActive,
        StatusCode::SingularityDamped,
        StatusCode::CartesianSpeedLimited,
        StatusCode::ClearanceNear,
        StatusCode::ClearanceStop,
        StatusCode::ContactEscape,
        StatusCode::MeasuredStateInvalid,
        StatusCode::InvalidPeriod,
        StatusCode::Collision,
        StatusCode::BackendFault,
        StatusCode::Resynced,
        StatusCode::TrackingDeviation,
        StatusCode::LoopStalled,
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
            StatusCode::InputOutOfWorkspace => "input_out_of_workspace",
            StatusCode::InputHandJump => "input_hand_jump",
            StatusCode::NotOwner => "not_owner",
            StatusCode::ReclutchRequired => "reclutch_required",
            StatusCode::HaltJointLimit => "halt_joint_limit",
            StatusCode::HaltSingularity => "halt_singularity",
            StatusCode::JointLimitActive => "joint_limit_active",
            StatusCode::SingularityDamped => "singularity_damped",
            StatusCode::CartesianSpeedLimited => "cartesian_speed_limited",
            StatusCode::ClearanceNear => "clearance_near",
            StatusCode::ClearanceStop => "clearance_stop",
            StatusCode::ContactEscape => "contact_escape",
            StatusCode::MeasuredStateInvalid => "measured_state_invalid",
            StatusCode::InvalidPeriod => "invalid_period",
            StatusCode::Collision => "collision",
            StatusCode::BackendFault => "backend_fault",
            StatusCode::Resynced => "resynced",
            StatusCode::TrackingDeviation => "tracking_deviation",
            StatusCode::LoopStalled => "loop_stalled",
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
            StatusCode::InputOutOfWorkspace => {
                "input refused: hand outside the workspace — holding"
            }
            StatusCode::InputHandJump => "input refused: hand jumped (tracking glitch) — holding",
            StatusCode::NotOwner => "another operator has control — watching",
            StatusCode::ReclutchRequired => "release the trigger and clutch again",
            StatusCode::HaltJointLimit => "stopped: joint at its limit",
            StatusCode::HaltSingularity => "stopped: singularity",
            StatusCode::JointLimitActive => "joint held at its limit",
            StatusCode::SingularityDamped => "near a singularity (damped)",
            StatusCode::CartesianSpeedLimited => "moving at the speed limit",
            StatusCode::ClearanceNear => "slowing down: close to an obstacle",
            StatusCode::ClearanceStop => "stopped before contact — move away",
            StatusCode::ContactEscape => "after a contact: backing away slowly",
            StatusCode::MeasuredStateInvalid => "robot state invalid — holding",
            StatusCode::InvalidPeriod => "bad control period — holding",
            StatusCode::Collision => "contact — release, clutch again and move away",
            StatusCode::BackendFault => "robot not ready or not answering — holding",
            StatusCode::Resynced => "robot back — re-synced; clutch again",
            StatusCode::TrackingDeviation => {
                "arm off its command — holding; press a clutch again to re-sync once"
            }
            StatusCode::LoopStalled => "server stalled — re-synced; clutch again",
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
                | StatusCode::InputOutOfWorkspace
                | StatusCode::InputHandJump
                | StatusCode::NotOwner
        )
    }
}

/// A status code plus, for joint-limit halts, the joint that stopped the arm, and for clearance
/// statuses, the pair of bodies.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub struct Status {
    /// What happened.
    pub code: StatusCode,
    /// 0-based index of the joint at fault, for [`StatusCode::HaltJointLimit`].
    pub joint: Option<u8>,
    /// The link and the body it is near or touches, for [`StatusCode::ClearanceNear`],
    /// [`StatusCode::ClearanceStop`], [`StatusCode::ContactEscape`] and
    /// [`StatusCode::Collision`] (`None` when a backend reports a contact the model does not see).
    pub pair: Option<(Body, Body)>,
}

impl Status {
    /// All good.
    pub const OK: Status = Status {
        code: StatusCode::Ok,
        joint: None,
        pair: None,
    };

    /// A status without a joint.
    pub const fn of(code: StatusCode) -> Status {
        Status {
            code,
            joint: None,
            pair: None,
        }
    }

    /// A status naming the joint at fault.
    pub const fn at_joint(code: StatusCode, joint: u8) -> Status {
        Status {
            code,
            joint: Some(joint),
            pair: None,
        }
    }

    /// A clearance status naming its pair.
    pub const fn with_pair(code: StatusCode, pair: Option<(Body, Body)>) -> Status {
        Status {
            code,
            joint: None,
            pair,
        }
    }
}
