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
    /// No new input for longer than this (seconds) holds the arm (MoveIt Servo's default 0.1 s);
    /// also the length of an operator client's control lease.
    pub timeout: f64,
    /// Allowed deviation of a quaternion's norm from 1.
    pub quaternion_tolerance: f64,
    /// Lower corner of the operator workspace, m, in the hands' world frame (default a box of
    /// ±3 m around the base): a tracked hand outside it is refused.
    pub workspace_min: [f64; 3],
    /// Upper corner of the operator workspace, m.
    pub workspace_max: [f64; 3],
    /// Largest move of a tracked hand between two inputs, m (default 0.1: a tracking glitch,
    /// not a hand, moves farther in one input); beyond it the input is refused.
    pub max_hand_jump: f64,
    /// Largest turn of a tracked hand between two inputs, degrees (default 30).
    pub max_hand_jump_deg: f64,
    /// Fastest a tracked hand may move over the last 0.1 s of inputs, m/s (default 5: a human
    /// hand stays below about 5 m/s even in a fast throw; a tracker that glitches in steps just
    /// under `max_hand_jump` does not). Each comparison allows 2 cm for tracking noise and bunched
    /// arrivals. Faster is a glitch: refused (`input_hand_jump`), hold, fresh clutch.
    pub max_hand_speed: f64,
}

impl Default for InputConfig {
    fn default() -> Self {
        InputConfig {
            timeout: 0.1,
            quaternion_tolerance: 1e-3,
            workspace_min: [-3.0; 3],
            workspace_max: [3.0; 3],
            max_hand_jump: 0.1,
            max_hand_jump_deg: 30.0,
            max_hand_speed: 5.0,
        }
    }
}

/// Command shaping (after the controllers, before the robot; see
/// [`shaping`](crate::core::shaping)). Defaults and their sources are in `docs/safety.md`.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ShapingConfig {
    /// Whether commands are shaped (default true; switch it off only for offline kinematic
    /// studies — a real robot needs it).
    pub enabled: bool,
    /// Acceleration limit of every joint, rad/s² (default 10; Franka's documented joint limits
    /// are 7.5–20 rad/s², KUKA publishes none for the iiwa).
    pub acceleration: f64,
    /// Per-joint acceleration limits, rad/s², overriding `acceleration` (empty: all equal).
    pub joint_acceleration: Vec<f64>,
    /// Jerk limit of every joint, rad/s³ (default 5000: Franka's documented joint jerk limits
    /// are 500 × its acceleration limits, 3750–10000 rad/s³, and 500 × 10 rad/s² is the limit of
    /// its joint 3; KUKA publishes none for the iiwa). `inf` switches jerk limiting off.
    pub jerk: f64,
    /// Per-joint jerk limits, rad/s³, overriding `jerk` (empty: all equal).
    pub joint_jerk: Vec<f64>,
    /// Cut-off of a first-order low-pass on the clutched hands' poses against hand tremor, Hz
    /// (default 0: off; physiological tremor is 8–12 Hz, so 2–4 Hz takes it out at the cost of
    /// 40–80 ms of lag).
    pub smoothing_hz: f64,
    /// Flange linear speed limit, m/s (default 0.25: ISO 10218-1's reduced speed for
    /// hand-guided and teach operation).
    pub cartesian_speed: f64,
    /// Flange angular speed limit, degrees/s (default 90).
    pub angular_speed_deg: f64,
}

impl Default for ShapingConfig {
    fn default() -> Self {
        ShapingConfig {
            enabled: true,
            acceleration: 10.0,
            joint_acceleration: Vec::new(),
            jerk: 5000.0,
            joint_jerk: Vec::new(),
            smoothing_hz: 0.0,
            cartesian_speed: 0.25,
            angular_speed_deg: 90.0,
        }
    }
}

/// The automatic secondary task of end-effector control (off by default: the thesis' condition 1
/// is the pure resolved-rate controller). In the null space of the full 6 × n Jacobian, so the
/// flange follows the hand unchanged to first order, it pulls every joint away from its limits
/// and, optionally, towards a preferred posture. It never runs in null-space mode (the operator
/// drives the null space there) nor in Hold.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct PostureConfig {
    /// Whether the task runs (default false).
    pub enabled: bool,
    /// Joint-limit avoidance gain, 1/s (default 2): the speed towards the middle of a joint's
    /// range is `gain · (u + 2u³) · half-range` before the projection, u = the normalised offset
    /// from the middle (−1..1): a linear centring (as Drake's joint-centring term) that is three
    /// times stronger at a limit. Higher gains settle the arm faster on a repeated hand path and
    /// cost more tracking error while they do; 0 switches the pull off.
    pub limit_gain: f64,
    /// Preferred posture, degrees per joint (empty: none).
    pub preferred_deg: Vec<f64>,
    /// Gain towards the preferred posture, 1/s (default 0: off even if a posture is given).
    pub preferred_gain: f64,
    /// The task fades in over this long after end-effector control engages, s (default 1).
    pub ramp: f64,
}

impl Default for PostureConfig {
    fn default() -> Self {
        PostureConfig {
            enabled: false,
            limit_gain: 2.0,
            preferred_deg: Vec::new(),
            preferred_gain: 0.0,
            ramp: 1.0,
        }
    }
}

/// Clearance: distances to the floor, the obstacles and the arm itself, section
/// `[teleop.clearance]` (see [`clearance`](crate::core::clearance)).
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ClearanceConfig {
    /// Whether approaches are slowed and stopped (default true). Off, the distances are still
    /// computed and reported, and a contact still holds the arm.
    pub enabled: bool,
    /// Below this distance the approach speed is scaled down, m (default 0.05).
    pub slow_distance: f64,
    /// At this distance the approach stops, m (default 0.01; MoveIt Servo's scene threshold is
    /// 0.02 m, its self threshold 0.01 m).
    pub stop_distance: f64,
    /// Slow distance between two links of the arm, m (default 0.02: the iiwa's wrist links
    /// come within 3 cm of each other at A6's limits by design).
    pub self_slow_distance: f64,
    /// Stop distance between two links of the arm, m (default 0.005).
    pub self_stop_distance: f64,
    /// Whether there is a floor (default true): the plane the robot base stands on.
    pub floor: bool,
    /// Height of the floor in the base frame, m (default 0).
    pub floor_height: f64,
    /// Whether links two or more joints apart are checked against each other (default true).
    pub self_collision: bool,
    /// Link pairs never checked against each other (URDF link names), like an SRDF's disabled
    /// collisions.
    pub ignore_pairs: Vec<[String; 2]>,
    /// End-effector control slides along an obstacle instead of stopping (default false): only
    /// the approaching component of a step is taken out, so the flange moves sideways while the
    /// hand pushes on — the farther the hand, the faster (the controller chases its target).
    /// Null-space control always stops (sliding would move the flange).
    pub slide: bool,
    /// After a contact, backing away is limited to this share of the joint velocity limits and
    /// of `shaping.cartesian_speed` (default 0.25).
    pub escape_speed: f64,
    /// The automatic obstacle-avoidance task of end-effector control (default false): the null
    /// space of the 6 × n Jacobian pushes the links away from the obstacles within
    /// `avoidance_distance` while the flange follows the hand.
    pub avoidance: bool,
    /// Distance within which the avoidance task acts, m (default 0.15).
    pub avoidance_distance: f64,
    /// Avoidance speed at the stop distance, m/s of the closest point (default 0.1), falling
    /// linearly to 0 at `avoidance_distance`.
    pub avoidance_speed: f64,
}

impl Default for ClearanceConfig {
    fn default() -> Self {
        ClearanceConfig {
            enabled: true,
            slow_distance: 0.05,
            stop_distance: 0.01,
            self_slow_distance: 0.02,
            self_stop_distance: 0.005,
            floor: true,
            floor_height: 0.0,
            self_collision: true,
            ignore_pairs: Vec::new(),
            escape_speed: 0.25,
            slide: false,
            avoidance: false,
            avoidance_distance: 0.15,
            avoidance_speed: 0.1,
        }
    }
}

/// The shape of an obstacle.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize, serde::Serialize)]
#[serde(rename_all = "snake_case")]
#[non_exhaustive]
pub enum ObstacleShape {
    /// A box of `size` (full edge lengths along its x, y, z).
    Box,
    /// A sphere of `radius`.
    Sphere,
    /// A cylinder of `radius` and `length` along its z axis.
    Cylinder,
    /// A capsule of `radius` whose cylindrical part has `length` along its z axis.
    Capsule,
}

impl ObstacleShape {
    /// `"box"`, `"sphere"`, `"cylinder"` or `"capsule"`.
    pub fn as_str(self) -> &'static str {
        match self {
            ObstacleShape::Box => "box",
            ObstacleShape::Sphere => "sphere",
            ObstacleShape::Cylinder => "cylinder",
            ObstacleShape::Capsule => "capsule",
        }
    }
}

/// A static obstacle, one `[[obstacles]]` entry: a shape centred on `position`, turned by
/// `rpy_deg`, in the robot's base frame.
///
/// ```
/// use selfmotion_server::core::config::ObstacleConfig;
/// let table: ObstacleConfig = toml::from_str(
///     "name = \"table\"\nshape = \"box\"\nsize = [0.8, 1.2, 0.04]\nposition = [0.7, 0.0, 0.2]",
/// ).unwrap();
/// assert!(table.validate().is_ok());
/// ```
#[derive(Debug, Clone, PartialEq, Deserialize, serde::Serialize)]
#[serde(deny_unknown_fields)]
pub struct ObstacleConfig {
    /// A name for the statuses, the console and the recording.
    pub name: String,
    /// The shape.
    pub shape: ObstacleShape,
    /// Box edge lengths, m (boxes only).
    #[serde(default)]
    pub size: [f64; 3],
    /// Radius, m (spheres, cylinders, capsules).
    #[serde(default)]
    pub radius: f64,
    /// Length along the shape's z axis, m (cylinders, capsules).
    #[serde(default)]
    pub length: f64,
    /// Centre, m, base frame.
    pub position: [f64; 3],
    /// Roll, pitch, yaw (URDF convention), degrees.
    #[serde(default)]
    pub rpy_deg: [f64; 3],
}

impl ObstacleConfig {
    /// A box of edge lengths `size` (m) centred on `position` (m, base frame), unturned.
    ///
    /// ```
    /// use selfmotion_server::core::config::ObstacleConfig;
    /// let table = ObstacleConfig::cuboid("table", [0.8, 1.2, 0.04], [0.7, 0.0, 0.2]);
    /// assert!(table.validate().is_ok());
    /// ```
    pub fn cuboid(name: &str, size: [f64; 3], position: [f64; 3]) -> Self {
        Self::unturned(name, ObstacleShape::Box, size, 0.0, 0.0, position)
    }

    /// A sphere of `radius` (m) centred on `position` (m, base frame).
    pub fn sphere(name: &str, radius: f64, position: [f64; 3]) -> Self {
        Self::unturned(name, ObstacleShape::Sphere, [0.0; 3], radius, 0.0, position)
    }

    /// A cylinder of `radius` and `length` (m) along z, centred on `position` (m, base frame).
    pub fn cylinder(name: &str, radius: f64, length: f64, position: [f64; 3]) -> Self {
        Self::unturned(
            name,
            ObstacleShape::Cylinder,
            [0.0; 3],
            radius,
            length,
            position,
        )
    }

    /// A capsule of `radius` whose cylindrical part has `length` (m) along z, centred on
    /// `position` (m, base frame).
    pub fn capsule(name: &str, radius: f64, length: f64, position: [f64; 3]) -> Self {
        Self::unturned(
            name,
            ObstacleShape::Capsule,
            [0.0; 3],
            radius,
            length,
            position,
        )
    }

    fn unturned(
        name: &str,
        shape: ObstacleShape,
        size: [f64; 3],
        radius: f64,
        length: f64,
        position: [f64; 3],
    ) -> Self {
        ObstacleConfig {
            name: name.to_owned(),
            shape,
            size,
            radius,
            length,
            position,
            rpy_deg: [0.0; 3],
        }
    }

    /// The obstacle's frame in the base frame.
    pub fn pose(&self) -> nalgebra::IsometryMatrix3<f64> {
        let [r, p, y] = self.rpy_deg.map(f64::to_radians);
        nalgebra::IsometryMatrix3::from_parts(
            nalgebra::Translation3::from(nalgebra::Vector3::from(self.position)),
            nalgebra::Rotation3::from_euler_angles(r, p, y),
        )
    }

    /// Checks the name, the sizes the shape needs (finite, positive), that it has no size it
    /// does not use, and the pose.
    pub fn validate(&self) -> Result<(), ConfigError> {
        let bad = |reason: String| ConfigError::InvalidValue {
            field: "obstacles",
            reason: format!("obstacle `{}`: {reason}", self.name),
        };
        if self.name.trim().is_empty() {
            return Err(ConfigError::InvalidValue {
                field: "obstacles.name",
                reason: "every obstacle needs a name".into(),
            });
        }
        if self
            .position
            .iter()
            .chain(&self.rpy_deg)
            .any(|v| !v.is_finite())
        {
            return Err(bad("position and rpy_deg must be finite".into()));
        }
        let ok = |v: f64| v.is_finite() && v > 0.0;
        let unused = |v: f64| v == 0.0;
        let (needs, extra) = match self.shape {
            ObstacleShape::Box => (
                self.size.iter().all(|v| ok(*v)),
                !(unused(self.radius) && unused(self.length)),
            ),
            ObstacleShape::Sphere => (
                ok(self.radius),
                !(self.size == [0.0; 3] && unused(self.length)),
            ),
            ObstacleShape::Cylinder | ObstacleShape::Capsule => {
                (ok(self.radius) && ok(self.length), self.size != [0.0; 3])
            }
        };
        let what = match self.shape {
            ObstacleShape::Box => "a box needs `size` (three positive edge lengths, m) only",
            ObstacleShape::Sphere => "a sphere needs a positive `radius` only",
            _ => "a cylinder or capsule needs a positive `radius` and `length` only",
        };
        if !needs || extra {
            return Err(bad(what.into()));
        }
        Ok(())
    }
}

/// Checks every obstacle and that their names are unique.
pub fn validate_obstacles(obstacles: &[ObstacleConfig]) -> Result<(), ConfigError> {
    for (i, o) in obstacles.iter().enumerate() {
        o.validate()?;
        if obstacles[..i].iter().any(|p| p.name == o.name) {
            return Err(ConfigError::InvalidValue {
                field: "obstacles.name",
                reason: format!("two obstacles are called `{}`", o.name),
            });
        }
    }
    if obstacles.len() > crate::core::clearance::MAX_OBSTACLES {
        return Err(ConfigError::InvalidValue {
            field: "obstacles",
            reason: format!(
                "{} obstacles; at most {} are supported",
                obstacles.len(),
                crate::core::clearance::MAX_OBSTACLES
            ),
        });
    }
    Ok(())
}

/// When the core re-starts from the measured robot state.
#[derive(Debug, Clone, Copy, PartialEq, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ResyncConfig {
    /// A measured joint farther than this from the command, rad (default 0.05), re-syncs the
    /// command once (a shaped transition to the robot) and requires a fresh clutch; still that
    /// far after the re-sync, it is a `tracking_deviation` fault.
    pub tolerance: f64,
    /// The same band while the robot reports a compliant (impedance) control mode, rad
    /// (default 0.2): such a robot is off its setpoint by design, by τ_ext / k — 0.2 rad is
    /// 100 N·m on a 500 N·m/rad joint.
    pub impedance_tolerance: f64,
    /// The fastest a re-sync's transition moves a joint, rad/s (default 0.25; never above the
    /// joint's own velocity limit).
    pub speed: f64,
}

impl Default for ResyncConfig {
    fn default() -> Self {
        ResyncConfig {
            tolerance: 0.05,
            impedance_tolerance: 0.2,
            speed: 0.25,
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
    /// Command shaping.
    pub shaping: ShapingConfig,
    /// Re-sync to the measured state.
    pub resync: ResyncConfig,
    /// The automatic null-space task of end-effector control.
    pub posture: PostureConfig,
    /// Distances, speed scaling before contact, escape after it.
    pub clearance: ClearanceConfig,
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
            shaping: ShapingConfig::default(),
            resync: ResyncConfig::default(),
            posture: PostureConfig::default(),
            clearance: ClearanceConfig::default(),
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
    /// The collision model could not be built (a mesh, too many obstacles, an unknown link).
    #[error("clearance: {0}")]
    Clearance(#[from] crate::core::clearance::ClearanceError),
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
        fn above(field: &'static str, v: f64, bound: (&str, f64)) -> Result<(), ConfigError> {
            if v.is_finite() && v > bound.1 {
                Ok(())
            } else {
                Err(ConfigError::InvalidValue {
                    field,
                    reason: format!("{v} must be finite and above {} ({})", bound.0, bound.1),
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
        let i = &self.input;
        if (0..3).any(|k| {
            !(i.workspace_min[k].is_finite()
                && i.workspace_max[k].is_finite()
                && i.workspace_min[k] < i.workspace_max[k])
        }) {
            return Err(ConfigError::InvalidValue {
                field: "input.workspace_min",
                reason: "workspace corners must be finite with min < max on every axis".into(),
            });
        }
        positive("input.max_hand_jump", i.max_hand_jump)?;
        positive("input.max_hand_jump_deg", i.max_hand_jump_deg)?;
        positive("input.max_hand_speed", i.max_hand_speed)?;
        let sh = &self.shaping;
        positive("shaping.acceleration", sh.acceleration)?;
        positive("shaping.cartesian_speed", sh.cartesian_speed)?;
        positive("shaping.angular_speed_deg", sh.angular_speed_deg)?;
        // A per-joint list is empty (the single value applies) or has one value per joint.
        fn per_joint(
            field: &'static str,
            values: &[f64],
            dof: usize,
            check: impl Fn(&'static str, f64) -> Result<(), ConfigError>,
        ) -> Result<(), ConfigError> {
            if !values.is_empty() && values.len() != dof {
                return Err(ConfigError::InvalidValue {
                    field,
                    reason: format!("needs {dof} values, got {}", values.len()),
                });
            }
            values.iter().try_for_each(|v| check(field, *v))
        }
        per_joint(
            "shaping.joint_acceleration",
            &sh.joint_acceleration,
            dof,
            positive,
        )?;
        // A jerk limit may be `inf` (off), never zero, negative or NaN.
        let jerk = |field: &'static str, v: f64| {
            if v > 0.0 {
                Ok(())
            } else {
                Err(ConfigError::InvalidValue {
                    field,
                    reason: format!("{v} must be positive (inf: not limited)"),
                })
            }
        };
        jerk("shaping.jerk", sh.jerk)?;
        per_joint("shaping.joint_jerk", &sh.joint_jerk, dof, jerk)?;
        if !(sh.smoothing_hz.is_finite() && sh.smoothing_hz >= 0.0) {
            return Err(ConfigError::InvalidValue {
                field: "shaping.smoothing_hz",
                reason: format!("{} must be finite and ≥ 0 (0: off)", sh.smoothing_hz),
            });
        }
        positive("resync.tolerance", self.resync.tolerance)?;
        positive(
            "resync.impedance_tolerance",
            self.resync.impedance_tolerance,
        )?;
        positive("resync.speed", self.resync.speed)?;
        let p = &self.posture;
        non_negative("posture.limit_gain", p.limit_gain)?;
        non_negative("posture.preferred_gain", p.preferred_gain)?;
        positive("posture.ramp", p.ramp)?;
        if !p.preferred_deg.is_empty()
            && (p.preferred_deg.len() != dof || p.preferred_deg.iter().any(|v| !v.is_finite()))
        {
            return Err(ConfigError::InvalidValue {
                field: "posture.preferred_deg",
                reason: format!("needs {dof} finite values, got {}", p.preferred_deg.len()),
            });
        }
        let cl = &self.clearance;
        non_negative("clearance.stop_distance", cl.stop_distance)?;
        let stop = ("stop_distance", cl.stop_distance);
        above("clearance.slow_distance", cl.slow_distance, stop)?;
        non_negative("clearance.self_stop_distance", cl.self_stop_distance)?;
        above(
            "clearance.self_slow_distance",
            cl.self_slow_distance,
            ("self_stop_distance", cl.self_stop_distance),
        )?;
        if !cl.floor_height.is_finite() {
            return Err(ConfigError::InvalidValue {
                field: "clearance.floor_height",
                reason: format!("{} must be finite", cl.floor_height),
            });
        }
        if !(cl.escape_speed.is_finite() && cl.escape_speed > 0.0 && cl.escape_speed <= 1.0) {
            return Err(ConfigError::InvalidValue {
                field: "clearance.escape_speed",
                reason: format!("{} must lie in (0, 1]", cl.escape_speed),
            });
        }
        above("clearance.avoidance_distance", cl.avoidance_distance, stop)?;
        non_negative("clearance.avoidance_speed", cl.avoidance_speed)?;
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
