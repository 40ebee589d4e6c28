//! The limit and singularity monitor (thesis' `iiwa_state_master`) and the operator feedback it
//! produces: bars, colours, haptic pulses and per-group hints.

use selfmotion_kinematics::{Chain, KinematicsState, LimitSide, MAX_DOF, MAX_GROUPS};

use super::clearance::Proximity;
use super::config::MonitorConfig;
use super::status::{Status, StatusCode};
use super::switcher::Mode;

/// Where a joint is relative to its limits.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default)]
#[repr(u8)]
pub enum JointStatus {
    /// Away from both limits.
    #[default]
    Ok = 0,
    /// Within `near_limit_deg` of a limit.
    Near = 1,
    /// At the lower limit (within `at_limit_deg`).
    AtLower = 2,
    /// At the upper limit (within `at_limit_deg`).
    AtUpper = 3,
}

impl JointStatus {
    /// The state with wire number `code` (as in the feedback message), if there is one.
    pub fn from_code(code: u8) -> Option<JointStatus> {
        [
            JointStatus::Ok,
            JointStatus::Near,
            JointStatus::AtLower,
            JointStatus::AtUpper,
        ]
        .into_iter()
        .find(|s| *s as u8 == code)
    }

    /// `"ok"`, `"near"`, `"lower_limit"` or `"upper_limit"`.
    pub fn as_str(self) -> &'static str {
        match self {
            JointStatus::Ok => "ok",
            JointStatus::Near => "near",
            JointStatus::AtLower => "lower_limit",
            JointStatus::AtUpper => "upper_limit",
        }
    }
}

/// The thesis' interface colours for a joint bar.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default)]
#[repr(u8)]
pub enum BarColor {
    /// No problem.
    #[default]
    Green = 0,
    /// The joint is at a limit.
    Red = 1,
    /// The arm is at a singularity.
    Magenta = 2,
    /// The arm is close to an obstacle, the floor or itself (clearance indicator only).
    Amber = 3,
}

impl BarColor {
    /// `"green"`, `"red"` or `"magenta"`.
    pub fn as_str(self) -> &'static str {
        match self {
            BarColor::Green => "green",
            BarColor::Red => "red",
            BarColor::Magenta => "magenta",
            BarColor::Amber => "amber",
        }
    }

    /// The colour with wire number `code` (as in the feedback message), if there is one.
    pub fn from_code(code: u8) -> Option<BarColor> {
        [
            BarColor::Green,
            BarColor::Red,
            BarColor::Magenta,
            BarColor::Amber,
        ]
        .into_iter()
        .find(|c| *c as u8 == code)
    }
}

/// How close the arm is to touching something (the worst pair).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default)]
#[repr(u8)]
pub enum ClearanceState {
    /// Every pair is farther than its slow distance.
    #[default]
    Clear = 0,
    /// A pair is inside its slow distance: approaches are slowed.
    Near = 1,
    /// A pair is at its stop distance: approaches are stopped.
    Stopped = 2,
    /// A contact was detected: holding, or backing away slowly.
    Contact = 3,
}

impl ClearanceState {
    /// `"clear"`, `"near"`, `"stopped"` or `"contact"`.
    pub fn as_str(self) -> &'static str {
        match self {
            ClearanceState::Clear => "clear",
            ClearanceState::Near => "near",
            ClearanceState::Stopped => "stopped",
            ClearanceState::Contact => "contact",
        }
    }

    /// The state with wire number `code`, if there is one.
    pub fn from_code(code: u8) -> Option<ClearanceState> {
        [
            ClearanceState::Clear,
            ClearanceState::Near,
            ClearanceState::Stopped,
            ClearanceState::Contact,
        ]
        .into_iter()
        .find(|s| *s as u8 == code)
    }

    /// The indicator colour: green, amber when near, red when stopped or in contact.
    pub fn color(self) -> BarColor {
        match self {
            ClearanceState::Clear => BarColor::Green,
            ClearanceState::Near => BarColor::Amber,
            ClearanceState::Stopped | ClearanceState::Contact => BarColor::Red,
        }
    }
}

/// The clearance indicator of the feedback.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ClearanceFeedback {
    /// The worst pair's state.
    pub state: ClearanceState,
    /// The pair with the smallest distance (its witness points draw the console's line).
    pub closest: Option<Proximity>,
}

/// Which hand (controller) something is for: a haptic pulse.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
#[repr(u8)]
pub enum Side {
    /// The left controller.
    Left = 0,
    /// The right controller.
    Right = 1,
}

impl Side {
    /// `"left"` or `"right"`.
    pub fn as_str(self) -> &'static str {
        match self {
            Side::Left => "left",
            Side::Right => "right",
        }
    }
}

/// A vibration request.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct HapticPulse {
    /// The hand to vibrate.
    pub hand: Side,
    /// 0..1.
    pub amplitude: f64,
    /// Seconds.
    pub duration: f64,
}

/// Feedback for one joint bar.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct JointFeedback {
    /// Position between the limits, 0 (lower) .. 1 (upper).
    pub normalized: f64,
    /// Limit state.
    pub state: JointStatus,
    /// Bar colour.
    pub color: BarColor,
}

/// Everything the operator interface shows, computed every cycle.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Feedback {
    /// Per-joint bars (first `dof` entries).
    pub joints: [JointFeedback; MAX_DOF],
    /// Number of joints.
    pub dof: usize,
    /// σ_min of the 6 × n Jacobian.
    pub sigma_min: f64,
    /// σ_min of the 3 × n position Jacobian.
    pub sigma_min_position: f64,
    /// Whether the arm is singular for the task of the current mode.
    pub singular: bool,
    /// A pulse to play now (edge-triggered: only in the cycle an invalid configuration is reached).
    pub haptic: Option<HapticPulse>,
    /// Per group: the turn direction (−1 / +1) that increases the margin of the joint nearest
    /// its limit, 0 when the group does not move that joint (first `groups` entries).
    pub hints: [i8; MAX_GROUPS],
    /// Per group: how much joints outside the group move (0 = pure).
    pub group_residuals: [f64; MAX_GROUPS],
    /// Number of groups.
    pub groups: usize,
    /// Distances to obstacles, the floor and the arm itself.
    pub clearance: ClearanceFeedback,
}

impl Feedback {
    /// Feedback with all bars green.
    pub fn empty(dof: usize, groups: usize) -> Self {
        Feedback {
            joints: [JointFeedback::default(); MAX_DOF],
            dof,
            sigma_min: 0.0,
            sigma_min_position: 0.0,
            singular: false,
            haptic: None,
            hints: [0; MAX_GROUPS],
            group_residuals: [1.0; MAX_GROUPS],
            groups,
            clearance: ClearanceFeedback {
                state: ClearanceState::Clear,
                closest: None,
            },
        }
    }
}

/// The monitor: stateless but for the edge detector of haptic pulses.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Monitor {
    was_invalid: bool,
    was_stopped: bool,
}

impl Monitor {
    /// Computes the feedback for the configuration in `kin` after a cycle that ended with
    /// `status` in `mode`.
    pub fn evaluate(
        &mut self,
        chain: &Chain,
        kin: &KinematicsState,
        config: &MonitorConfig,
        singular_thresholds: (f64, f64),
        mode: Mode,
        status: Status,
    ) -> Feedback {
        let n = chain.dof();
        let mut fb = Feedback::empty(n, kin.groups().len());
        fb.sigma_min = kin.svd().sigma_min();
        fb.sigma_min_position = kin.position_svd().sigma_min();
        fb.singular = match mode {
            Mode::NullSpace => fb.sigma_min_position < singular_thresholds.1,
            _ => fb.sigma_min < singular_thresholds.0,
        } || status.code == StatusCode::HaltSingularity;
        let near = config.near_limit_deg.to_radians();
        let at = config.at_limit_deg.to_radians();
        let q = kin.q();
        let mut any_at_limit = false;
        // The joint nearest its limit, relative to its range, for the hints.
        let mut critical: Option<(usize, LimitSide, f64)> = None;
        for (i, joint) in chain.joints().iter().enumerate() {
            let limits = &joint.limits;
            let f = &mut fb.joints[i];
            f.normalized = limits.normalized(q[i]);
            if let Some((side, margin)) = limits.nearest_limit(q[i]) {
                f.state = if margin <= at {
                    any_at_limit = true;
                    if side == LimitSide::Lower {
                        JointStatus::AtLower
                    } else {
                        JointStatus::AtUpper
                    }
                } else if margin <= near {
                    JointStatus::Near
                } else {
                    JointStatus::Ok
                };
                let relative = margin / (limits.upper - limits.lower);
                if critical.is_none_or(|(_, _, r)| relative < r) {
                    critical = Some((i, side, relative));
                }
            }
            let halting =
                status.code == StatusCode::HaltJointLimit && status.joint == Some(i as u8);
            f.color = if matches!(f.state, JointStatus::AtLower | JointStatus::AtUpper) || halting {
                BarColor::Red
            } else if fb.singular {
                BarColor::Magenta
            } else {
                BarColor::Green
            };
        }
        for (g, v) in kin.group_vectors().iter().enumerate() {
            fb.group_residuals[g] = v.residual;
            fb.hints[g] = match critical {
                Some((j, side, _)) if v.available && v.vector[j].abs() > 1e-6 => {
                    // Moving along +v raises q_j when v_j > 0; that helps if the limit is the lower one.
                    if (v.vector[j] > 0.0) == (side == LimitSide::Lower) {
                        1
                    } else {
                        -1
                    }
                }
                _ => 0,
            };
        }
        let invalid = any_at_limit
            || fb.singular
            || matches!(
                status.code,
                StatusCode::HaltJointLimit | StatusCode::HaltSingularity
            );
        if invalid && !self.was_invalid {
            fb.haptic = Some(HapticPulse {
                hand: if mode == Mode::EndEffector {
                    Side::Right
                } else {
                    Side::Left
                },
                amplitude: config.haptic_amplitude,
                duration: config.haptic_duration_ms / 1000.0,
            });
        }
        self.was_invalid = invalid;
        fb
    }

    /// Sets the clearance indicator of `fb`: `state` and the closest pair; plays a pulse on the
    /// hand of `mode` in the cycle the arm reaches a stop distance or a contact (unless a limit
    /// pulse plays already).
    pub fn clearance(
        &mut self,
        fb: &mut Feedback,
        config: &MonitorConfig,
        state: ClearanceState,
        closest: Option<Proximity>,
        mode: Mode,
    ) {
        fb.clearance = ClearanceFeedback { state, closest };
        let stopped = matches!(state, ClearanceState::Stopped | ClearanceState::Contact);
        if stopped && !self.was_stopped && fb.haptic.is_none() {
            fb.haptic = Some(HapticPulse {
                hand: if mode == Mode::NullSpace {
                    Side::Left
                } else {
                    Side::Right
                },
                amplitude: config.haptic_amplitude,
                duration: config.haptic_duration_ms / 1000.0,
            });
        }
        self.was_stopped = stopped;
    }
}
