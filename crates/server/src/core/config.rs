//! Settings of the teleoperation core, with every default built in.
//!
//! Angles in a configuration file are in degrees (it is a user interface); everything is
//! converted to radians once, when the configuration is validated.

use serde::Deserialize;
use thiserror::Error;

use selfmotion_kinematics::{Damping, GroupError, JointGroups};

/// What the controllers do at a joint limit or a singularity.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum LimitPolicy {
    /// The thesis baseline: a step that would cross a joint limit stops the arm at the limit, a
    /// step into a singularity is not executed.
    #[default]
    Halt,
    /// Damped least squares near singularities; a joint that reaches its limit is taken out of
    /// the solution so the other joints carry on with the task.
    Damped,
}

/// How the left hand's twist turns into the null-space speed.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum TwistMode {
    /// `k ∈ {−1, 0, +1}` (thesis eq. 13) at the full group speed.
    #[default]
    Discrete,
    /// Speed grows linearly from the deadband to `twist_full_deg`.
    Proportional,
}

/// Clutch thresholds of the analog triggers (0..1), with hysteresis.
#[derive(Debug, Clone, Copy, PartialEq, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ClutchConfig {
    /// A trigger at or above this engages.
    pub engage: f64,
    /// An engaged trigger at or below this releases.
    pub release: f64,
}

impl Default for ClutchConfig {
    fn default() -> Self {
        ClutchConfig {
            engage: 0.6,
            release: 0.4,
        }
    }
}

/// End-effector controller settings.
#[derive(Debug, Clone, Copy, PartialEq, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct EndEffectorConfig {
    /// Position error gain, 1/s.
    pub position_gain: f64,
    /// Orientation error gain, 1/s.
    pub orientation_gain: f64,
    /// σ_min(J) below which the arm counts as singular.
    pub singular_threshold: f64,
    /// σ below which damping ramps in (damped policy).
    pub damping_threshold: f64,
    /// Damping at σ_min = 0 (damped policy).
    pub damping_max: f64,
}

impl Default for EndEffectorConfig {
    fn default() -> Self {
        EndEffectorConfig {
            position_gain: 20.0,
            orientation_gain: 20.0,
            singular_threshold: 0.02,
            damping_threshold: 0.08,
            damping_max: 0.06,
        }
    }
}

/// Null-space controller settings.
#[derive(Debug, Clone, Copy, PartialEq, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct NullSpaceConfig {
    /// Whether the left hand may engage null-space control at all (`false`: end-effector control
    /// only, the thesis' condition 1).
    pub enabled: bool,
    /// Gain holding the flange at its latched position, 1/s.
    pub position_gain: f64,
    /// Joint-space speed ω along the unit group vector, rad/s.
    pub speed: f64,
    /// Twist (degrees) below which k = 0.
    pub twist_deadband_deg: f64,
    /// Twist (degrees) at which proportional mode reaches full speed.
    pub twist_full_deg: f64,
    /// Discrete or proportional speed.
    pub twist_mode: TwistMode,
    /// σ_min(J_p) below which the position task counts as singular.
    pub singular_threshold: f64,
}

impl Default for NullSpaceConfig {
    fn default() -> Self {
        NullSpaceConfig {
            enabled: true,
            position_gain: 20.0,
            speed: 0.5,
            twist_deadband_deg: 15.0,
            twist_full_deg: 60.0,
            twist_mode: TwistMode::Discrete,
            singular_threshold: 0.01,
        }
    }
}

/// Limit and singularity monitor settings.
#[derive(Debug, Clone, Copy, PartialEq, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct MonitorConfig {
    /// A joint closer than this to a limit (degrees) is "near".
    pub near_limit_deg: f64,
    /// A joint closer than this to a limit (degrees) is "at" it.
    pub at_limit_deg: f64,
    /// Haptic pulse amplitude, 0..1.
    pub haptic_amplitude: f64,
    /// Haptic pulse duration, milliseconds.
    pub haptic_duration_ms: f64,
}

impl Default for MonitorConfig {
    fn default() -> Self {
        MonitorConfig {
            near_limit_deg: 10.0,
            at_limit_deg: 0.05,
            haptic_amplitude: 0.6,
            haptic_duration_ms: 60.0,
        }
    }
}

/// Input validation settings.
#[derive(Debug, Clone, Copy, PartialEq, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct InputConfig {
    /// No new input for longer than this (seconds) holds the arm (MoveIt Servo's default 0.1 s).
    pub timeout: f64,
    /// Allowed deviation of a quaternion's norm from 1.
    pub quaternion_tolerance: f64,
}

impl Default for InputConfig {
    fn default() -> Self {
        InputConfig {
            timeout: 0.1,
            quaternion_tolerance: 1e-3,
        }
    }
}

/// All settings of the teleoperation core.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct TeleopConfig {
    /// Halt (thesis) or damped.
    pub limit_policy: LimitPolicy,
    /// Trigger thresholds.
    pub clutch: ClutchConfig,
    /// End-effector controller.
    pub end_effector: EndEffectorConfig,
    /// Null-space controller.
    pub null_space: NullSpaceConfig,
    /// Monitor.
    pub monitor: MonitorConfig,
    /// Input validation.
    pub input: InputConfig,
    /// Joint groups as lists of 0-based joint indices (default: the thesis' four iiwa groups).
    pub groups: Vec<Vec<usize>>,
}

impl Default for TeleopConfig {
    fn default() -> Self {
        TeleopConfig {
            limit_policy: LimitPolicy::Halt,
            clutch: ClutchConfig::default(),
            end_effector: EndEffectorConfig::default(),
            null_space: NullSpaceConfig::default(),
            monitor: MonitorConfig::default(),
            input: InputConfig::default(),
            groups: vec![vec![0, 1, 2], vec![1, 3, 5], vec![0, 3, 4], vec![6]],
        }
    }
}

/// Why a configuration was refused.
#[derive(Debug, Error, Clone, PartialEq)]
#[non_exhaustive]
pub enum ConfigError {
    /// The TOML could not be parsed, or has an unknown key or a value of the wrong type.
    #[error("invalid configuration: {0}")]
    Parse(String),
    /// A value is out of its range.
    #[error("invalid value for `{field}`: {reason}")]
    InvalidValue {
        /// Dotted name of the setting.
        field: &'static str,
        /// What is wrong.
        reason: String,
    },
    /// The joint groups do not fit the robot.
    #[error("invalid `groups`: {0}")]
    Groups(#[from] GroupError),
}

impl TeleopConfig {
    /// Parses TOML; missing keys take their defaults, unknown keys are errors.
    ///
    /// ```
    /// use selfmotion_server::TeleopConfig;
    /// let c = TeleopConfig::from_toml("limit_policy = \"damped\"\n[input]\ntimeout = 0.2").unwrap();
    /// assert_eq!(c.input.timeout, 0.2);
    /// assert!(TeleopConfig::from_toml("[input]\ntimeuot = 0.2").is_err());
    /// ```
    pub fn from_toml(text: &str) -> Result<Self, ConfigError> {
        toml::from_str(text).map_err(|e| ConfigError::Parse(e.to_string()))
    }

    /// Checks every value and builds the joint groups for a chain with `dof` joints.
    pub fn validate(&self, dof: usize) -> Result<JointGroups, ConfigError> {
        fn positive(field: &'static str, v: f64) -> Result<(), ConfigError> {
            if v.is_finite() && v > 0.0 {
                Ok(())
            } else {
                Err(ConfigError::InvalidValue {
                    field,
                    reason: format!("{v} must be finite and positive"),
                })
            }
        }
        fn non_negative(field: &'static str, v: f64) -> Result<(), ConfigError> {
            if v.is_finite() && v >= 0.0 {
                Ok(())
            } else {
                Err(ConfigError::InvalidValue {
                    field,
                    reason: format!("{v} must be finite and non-negative"),
                })
            }
        }
        let c = &self.clutch;
        if !(c.release.is_finite()
            && c.engage.is_finite()
            && 0.0 < c.release
            && c.release < c.engage
            && c.engage <= 1.0)
        {
            return Err(ConfigError::InvalidValue {
                field: "clutch",
                reason: format!(
                    "need 0 < release ({}) < engage ({}) ≤ 1",
                    c.release, c.engage
                ),
            });
        }
        let e = &self.end_effector;
        positive("end_effector.position_gain", e.position_gain)?;
        positive("end_effector.orientation_gain", e.orientation_gain)?;
        non_negative("end_effector.singular_threshold", e.singular_threshold)?;
        non_negative("end_effector.damping_threshold", e.damping_threshold)?;
        non_negative("end_effector.damping_max", e.damping_max)?;
        let n = &self.null_space;
        positive("null_space.position_gain", n.position_gain)?;
        positive("null_space.speed", n.speed)?;
        non_negative("null_space.twist_deadband_deg", n.twist_deadband_deg)?;
        non_negative("null_space.singular_threshold", n.singular_threshold)?;
        if !(n.twist_full_deg.is_finite()
            && n.twist_full_deg > n.twist_deadband_deg
            && n.twist_full_deg <= 180.0)
        {
            return Err(ConfigError::InvalidValue {
                field: "null_space.twist_full_deg",
                reason: format!(
                    "{} must lie above the deadband and at most 180",
                    n.twist_full_deg
                ),
            });
        }
        let m = &self.monitor;
        non_negative("monitor.at_limit_deg", m.at_limit_deg)?;
        if !(m.near_limit_deg.is_finite() && m.near_limit_deg >= m.at_limit_deg) {
            return Err(ConfigError::InvalidValue {
                field: "monitor.near_limit_deg",
                reason: format!(
                    "{} must be finite and at least at_limit_deg",
                    m.near_limit_deg
                ),
            });
        }
        if !(m.haptic_amplitude.is_finite() && (0.0..=1.0).contains(&m.haptic_amplitude)) {
            return Err(ConfigError::InvalidValue {
                field: "monitor.haptic_amplitude",
                reason: format!("{} must lie in 0..1", m.haptic_amplitude),
            });
        }
        non_negative("monitor.haptic_duration_ms", m.haptic_duration_ms)?;
        positive("input.timeout", self.input.timeout)?;
        positive(
            "input.quaternion_tolerance",
            self.input.quaternion_tolerance,
        )?;
        let lists: Vec<&[usize]> = self.groups.iter().map(|g| g.as_slice()).collect();
        Ok(JointGroups::new(dof, &lists)?)
    }

    /// The damping schedule of the damped policy.
    pub fn damping(&self) -> Damping {
        Damping {
            threshold: self.end_effector.damping_threshold,
            lambda_max: self.end_effector.damping_max,
        }
    }
}
