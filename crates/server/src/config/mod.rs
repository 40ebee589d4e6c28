//! Every setting, in one home: the `selfmotion` server's TOML configuration — plain data, one
//! type per concern, every default built in, deserialised directly. [`teleop`] holds the core's
//! own sections (`[teleop.*]`, `[[obstacles]]`; re-exported as `core::config`); this file the
//! server's (`[robot]`, `[simulation]`, `[loop]`, `[services]`, `[recording]`, `[fri]`).
//! Building things from it (the robot model, the backends, the recorder) is done in
//! [`apps`](crate::apps); the core itself from [`ServerConfig::teleop`] (in `core`, so these
//! settings import nothing of what they configure).

pub mod teleop;

use std::path::PathBuf;

use serde::Deserialize;

use selfmotion_kinematics::{Chain, DEFAULT_BASE, DEFAULT_TIP, JointVector};

use crate::study::scenario::Scenario;
use teleop::{ConfigError, ObstacleConfig, TeleopConfig, validate_obstacles};

/// Which robot the server drives.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize, Default)]
#[serde(rename_all = "snake_case")]
#[non_exhaustive]
pub enum BackendKind {
    /// The rapier3d simulation.
    #[default]
    Rapier,
    /// Ideal kinematic joints.
    Kinematic,
    /// Another process, over the joint command / joint state services.
    External,
    /// A KUKA LBR over FRI (UDP; section `[fri]`), or `selfmotion fri-sim`.
    Fri,
}

impl BackendKind {
    /// Every backend, in the order the command line lists them.
    pub const ALL: [BackendKind; 4] = [
        BackendKind::Rapier,
        BackendKind::Kinematic,
        BackendKind::External,
        BackendKind::Fri,
    ];

    /// `"rapier"`, `"kinematic"` or `"external"` (as in the TOML and on the command line).
    pub fn as_str(self) -> &'static str {
        match self {
            BackendKind::Rapier => "rapier",
            BackendKind::Kinematic => "kinematic",
            BackendKind::External => "external",
            BackendKind::Fri => "fri",
        }
    }
}

impl std::str::FromStr for BackendKind {
    type Err = ConfigError;

    /// Parses a backend name.
    ///
    /// ```
    /// use selfmotion_server::config::BackendKind;
    /// assert_eq!("kinematic".parse::<BackendKind>().unwrap(), BackendKind::Kinematic);
    /// assert!("ros".parse::<BackendKind>().is_err());
    /// ```
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        BackendKind::ALL
            .into_iter()
            .find(|b| b.as_str() == s)
            .ok_or_else(|| ConfigError::InvalidValue {
                field: "backend",
                reason: format!("unknown backend `{s}` (rapier, kinematic, external or fri)"),
            })
    }
}

impl std::fmt::Display for BackendKind {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.as_str())
    }
}

/// Robot model.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct RobotConfig {
    /// URDF file; `None` = the embedded iiwa 7.
    pub urdf: Option<PathBuf>,
    /// Base link.
    pub base_link: String,
    /// Tip link.
    pub tip_link: String,
    /// Start configuration, degrees; `None` = the thesis scenario's start (iiwa) or all zeros.
    pub q_start_deg: Option<Vec<f64>>,
}

impl Default for RobotConfig {
    fn default() -> Self {
        RobotConfig {
            urdf: None,
            base_link: DEFAULT_BASE.into(),
            tip_link: DEFAULT_TIP.into(),
            q_start_deg: None,
        }
    }
}

/// The simulated arm (rapier3d), section `[simulation]`.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SimulationConfig {
    /// Physics substeps per control period (default 1).
    pub substeps: usize,
    /// Constraint-solver iterations per substep (default 2: the joints are reduced coordinates,
    /// so only the motors, limits and contacts are iterated; 2 keeps the tracking and limit tests
    /// passing at about 60 % of the cost of rapier's default 4, and 1 lets limits overshoot).
    pub solver_iterations: usize,
    /// Position-motor stiffness per joint, N·m/rad; empty = 600 × the joint's effort limit.
    pub stiffness: Vec<f64>,
    /// Position-motor damping per joint, N·m·s/rad; empty = 1 % of the stiffness.
    pub damping: Vec<f64>,
    /// Gravity along −z, m/s² (default 9.81).
    pub gravity: f64,
    /// Whether there is a floor at z = 0 (default true).
    pub ground: bool,
    /// Whether links get colliders from the URDF `<collision>` elements (default true; without
    /// them no contact is detected).
    pub colliders: bool,
    /// What the simulated robot reports is off its true joints by this much, rad per joint
    /// (default none): a biased encoder or a wrong calibration, to test the tracking fault
    /// (`robot-sim`, `fri-sim`).
    pub reading_offset: Vec<f64>,
    /// The simulated robot reports a compliant (joint impedance) control mode (`robot-sim`'s
    /// `compliant` flag, `fri-sim`'s `JOINT_IMPEDANCE_CONTROLMODE`; default false): pair it with a
    /// low `stiffness` for a robot that yields.
    pub compliant: bool,
    /// Deceleration the motor-target generator plans with when it approaches the command,
    /// rad/s² (default 100): the target brakes so the arm arrives without overshoot.
    pub braking: f64,
}

impl Default for SimulationConfig {
    fn default() -> Self {
        SimulationConfig {
            substeps: 1,
            solver_iterations: 2,
            stiffness: Vec::new(),
            damping: Vec::new(),
            gravity: 9.81,
            ground: true,
            colliders: true,
            reading_offset: Vec::new(),
            compliant: false,
            braking: 100.0,
        }
    }
}

impl SimulationConfig {
    /// `reading_offset` for a `dof`-joint arm (zeros past its entries); refused when it names
    /// more joints than the arm has or is not finite.
    pub fn reading_offset(&self, dof: usize) -> Result<JointVector, ConfigError> {
        if self.reading_offset.len() > dof {
            return Err(ConfigError::InvalidValue {
                field: "simulation.reading_offset",
                reason: format!("{} values for {dof} joints", self.reading_offset.len()),
            });
        }
        if self.reading_offset.iter().any(|v| !v.is_finite()) {
            return Err(ConfigError::InvalidValue {
                field: "simulation.reading_offset",
                reason: "must be finite".into(),
            });
        }
        Ok(selfmotion_kinematics::joint_vector(&self.reading_offset))
    }
}

/// Which FRI framing the cabinet's Sunrise.FRI version uses.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize, Default)]
#[serde(rename_all = "snake_case")]
#[non_exhaustive]
pub enum FriVersion {
    /// Taken from the first valid datagram (default).
    #[default]
    Auto,
    /// 1.x and 2.5: bare protobuf payloads.
    #[serde(rename = "1")]
    V1,
    /// 2.7: length prefix, payload, CRC-32.
    #[serde(rename = "2.7")]
    V2_7,
}

/// The KUKA FRI connection, section `[fri]`.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct FriConfig {
    /// Where the client listens: the port the robot app sends to (default 0.0.0.0:30200).
    pub bind: String,
    /// The robot controller's address (its KONI interface); only its datagrams are accepted.
    /// Empty accepts any sender (default 192.170.10.2, the address used in KUKA's examples and
    /// lbr-stack's setup guide).
    pub robot_address: String,
    /// The framing (default auto).
    pub version: FriVersion,
    /// The client command mode; only `joint_position` is implemented.
    pub command_mode: String,
    /// No monitoring message for this long holds the arm, s (default 0.05).
    pub receive_timeout: f64,
    /// The send period the robot app is set to, ms (default 1; the robot's own value, when it
    /// sends one, is used for dt).
    pub send_period_ms: f64,
}

impl Default for FriConfig {
    fn default() -> Self {
        FriConfig {
            bind: "0.0.0.0:30200".into(),
            robot_address: "192.170.10.2".into(),
            version: FriVersion::Auto,
            command_mode: "joint_position".into(),
            receive_timeout: 0.05,
            send_period_ms: 1.0,
        }
    }
}

/// iceoryx2 service names.
#[derive(Debug, Clone, PartialEq, Eq, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ServiceNames {
    /// Operator input (in).
    pub input: String,
    /// Robot state (out).
    pub state: String,
    /// Operator feedback (out).
    pub feedback: String,
    /// Joint command (out, for the external backend).
    pub joint_command: String,
    /// Joint state (in, from an external robot).
    pub joint_state: String,
    /// Event service: notified after every published state.
    pub event: String,
}

impl Default for ServiceNames {
    fn default() -> Self {
        ServiceNames {
            input: "selfmotion/input".into(),
            state: "selfmotion/state".into(),
            feedback: "selfmotion/feedback".into(),
            joint_command: "selfmotion/joint_command".into(),
            joint_state: "selfmotion/joint_state".into(),
            event: "selfmotion/event".into(),
        }
    }
}

/// Loop timing and real-time settings.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct LoopConfig {
    /// Control rate, Hz.
    pub rate_hz: f64,
    /// A cycle whose compute time exceeds this many microseconds counts as an overrun.
    pub overrun_budget_us: f64,
    /// SCHED_FIFO priority to ask for (1–99); 0 disables real-time scheduling.
    pub realtime_priority: i32,
    /// CPU to pin the loop to, if any.
    pub cpu: Option<usize>,
    /// Lock the process memory (mlockall).
    pub lock_memory: bool,
    /// Most inputs taken from the input service per cycle (the rest are discarded, newest kept).
    pub max_inputs_per_cycle: usize,
    /// An external robot silent for longer than this (s) holds the loop.
    pub external_timeout: f64,
    /// More missed periods than this in one gap (the process was stopped or starved) hold the
    /// arm, drop the clutch and re-sync to the measured state (default 5). `stall_after_ms`,
    /// when given, sets the same threshold as a time.
    pub max_missed_periods: u64,
    /// A gap between two cycles longer than this, ms, is a stall (hold, fresh clutch, re-sync);
    /// default none: `max_missed_periods` periods late (5 ms at 1 kHz). A loaded host that
    /// stalls every few tenths of a second drops the clutch each time — set it to what the
    /// robot tolerates without commands (the status line reports the stalls and the longest).
    pub stall_after_ms: Option<f64>,
}

impl LoopConfig {
    /// Missed periods of `period` s allowed in one gap before it is a stall.
    pub fn allowed_missed_periods(&self, period: f64) -> u64 {
        match self.stall_after_ms {
            // A gap of `ms` is (ms / period − 1) missed periods.
            Some(ms) => ((ms * 1e-3 / period) - 1.0).floor().max(0.0) as u64,
            None => self.max_missed_periods,
        }
    }
}

impl Default for LoopConfig {
    fn default() -> Self {
        LoopConfig {
            rate_hz: 1000.0,
            overrun_budget_us: 500.0,
            realtime_priority: 80,
            cpu: None,
            lock_memory: true,
            max_inputs_per_cycle: 64,
            external_timeout: 0.1,
            max_missed_periods: 5,
            stall_after_ms: None,
        }
    }
}

/// Recording settings.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct RecordingConfig {
    /// Ring capacity, records.
    pub ring_capacity: usize,
    /// Write `/tf` for every n-th state.
    pub tf_every: u64,
    /// Key/value pairs written as the `selfmotion.session` metadata record (study, participant,
    /// condition, trial, …).
    pub metadata: std::collections::BTreeMap<String, String>,
}

impl Default for RecordingConfig {
    fn default() -> Self {
        RecordingConfig {
            ring_capacity: 1 << 16,
            tf_every: 10,
            metadata: std::collections::BTreeMap::new(),
        }
    }
}

/// Everything `selfmotion serve` and `selfmotion demo` read from `--config`.
#[derive(Debug, Clone, PartialEq, Deserialize, Default)]
#[serde(deny_unknown_fields, default)]
pub struct ServerConfig {
    /// Backend.
    pub backend: BackendKind,
    /// Robot model.
    pub robot: RobotConfig,
    /// Control core.
    pub teleop: TeleopConfig,
    /// Simulation.
    pub simulation: SimulationConfig,
    /// Loop.
    #[serde(rename = "loop")]
    pub loop_: LoopConfig,
    /// Services.
    pub services: ServiceNames,
    /// Recording.
    pub recording: RecordingConfig,
    /// KUKA FRI (for `backend = "fri"`).
    pub fri: FriConfig,
    /// Static obstacles in the base frame (`[[obstacles]]`): the core keeps clear of them and the
    /// simulated arm collides with them.
    pub obstacles: Vec<ObstacleConfig>,
}

impl ServerConfig {
    /// Parses TOML; unknown keys and wrong types are errors that name the key.
    ///
    /// ```
    /// use selfmotion_server::config::ServerConfig;
    /// let c = ServerConfig::from_toml("backend = \"kinematic\"\n[loop]\nrate_hz = 500.0").unwrap();
    /// assert_eq!(c.loop_.rate_hz, 500.0);
    /// let err = ServerConfig::from_toml("[loop]\nrate = 5").unwrap_err().to_string();
    /// assert!(err.contains("rate"));
    /// ```
    pub fn from_toml(text: &str) -> Result<Self, ConfigError> {
        let c: ServerConfig =
            toml::from_str(text).map_err(|e| ConfigError::Parse(e.to_string()))?;
        c.check()?;
        Ok(c)
    }

    /// Reads a TOML file.
    pub fn from_file(path: &std::path::Path) -> Result<Self, ConfigError> {
        let text = std::fs::read_to_string(path)
            .map_err(|e| ConfigError::Parse(format!("{}: {e}", path.display())))?;
        Self::from_toml(&text)
    }

    fn check(&self) -> Result<(), ConfigError> {
        let l = &self.loop_;
        if !(l.rate_hz.is_finite() && (1.0..=10_000.0).contains(&l.rate_hz)) {
            return Err(ConfigError::InvalidValue {
                field: "loop.rate_hz",
                reason: format!("{} must lie in 1..10000", l.rate_hz),
            });
        }
        if !(l.overrun_budget_us.is_finite() && l.overrun_budget_us > 0.0) {
            return Err(ConfigError::InvalidValue {
                field: "loop.overrun_budget_us",
                reason: "must be positive".into(),
            });
        }
        if !(0..=99).contains(&l.realtime_priority) {
            return Err(ConfigError::InvalidValue {
                field: "loop.realtime_priority",
                reason: "must lie in 0..99".into(),
            });
        }
        if l.max_inputs_per_cycle == 0 {
            return Err(ConfigError::InvalidValue {
                field: "loop.max_inputs_per_cycle",
                reason: "must be at least 1".into(),
            });
        }
        if !(l.external_timeout.is_finite() && l.external_timeout > 0.0) {
            return Err(ConfigError::InvalidValue {
                field: "loop.external_timeout",
                reason: "must be positive".into(),
            });
        }
        if let Some(ms) = l.stall_after_ms
            && !(ms.is_finite() && ms * 1e-3 > 1.0 / l.rate_hz)
        {
            return Err(ConfigError::InvalidValue {
                field: "loop.stall_after_ms",
                reason: format!("must be longer than one period ({} ms)", 1e3 / l.rate_hz),
            });
        }
        let s = &self.simulation;
        if s.substeps == 0
            || s.solver_iterations == 0
            || !s.gravity.is_finite()
            || !(s.braking.is_finite() && s.braking > 0.0)
        {
            return Err(ConfigError::InvalidValue {
                field: "simulation",
                reason: "substeps and solver_iterations ≥ 1, gravity finite, braking positive"
                    .into(),
            });
        }
        if self.recording.ring_capacity < 2 || self.recording.tf_every == 0 {
            return Err(ConfigError::InvalidValue {
                field: "recording",
                reason: "ring_capacity ≥ 2 and tf_every ≥ 1".into(),
            });
        }
        let f = &self.fri;
        if f.bind.parse::<std::net::SocketAddr>().is_err() {
            return Err(ConfigError::InvalidValue {
                field: "fri.bind",
                reason: format!("`{}` is not an address:port", f.bind),
            });
        }
        if !f.robot_address.is_empty() && f.robot_address.parse::<std::net::IpAddr>().is_err() {
            return Err(ConfigError::InvalidValue {
                field: "fri.robot_address",
                reason: format!("`{}` is not an IP address", f.robot_address),
            });
        }
        if f.command_mode != "joint_position" {
            return Err(ConfigError::InvalidValue {
                field: "fri.command_mode",
                reason: format!("`{}`: only joint_position is implemented", f.command_mode),
            });
        }
        let timeout_ok = f.receive_timeout.is_finite() && f.receive_timeout > 0.0;
        let period_ok = f.send_period_ms.is_finite() && (1.0..=10.0).contains(&f.send_period_ms);
        if !(timeout_ok && period_ok) {
            return Err(ConfigError::InvalidValue {
                field: "fri",
                reason: "receive_timeout must be positive and send_period_ms in 1..10".into(),
            });
        }
        validate_obstacles(&self.obstacles)?;
        for name in [
            &self.services.input,
            &self.services.state,
            &self.services.feedback,
            &self.services.joint_command,
            &self.services.joint_state,
            &self.services.event,
        ] {
            if name.is_empty() {
                return Err(ConfigError::InvalidValue {
                    field: "services",
                    reason: "service names must not be empty".into(),
                });
            }
        }
        Ok(())
    }

    /// The control period, s.
    pub fn period(&self) -> f64 {
        1.0 / self.loop_.rate_hz
    }

    /// The robot model.
    pub fn chain(&self) -> Result<Chain, ConfigError> {
        let r = &self.robot;
        let chain = match &r.urdf {
            Some(path) => Chain::from_urdf_file(path, &r.base_link, &r.tip_link),
            None => {
                Chain::from_urdf_str(selfmotion_kinematics::IIWA7_URDF, &r.base_link, &r.tip_link)
            }
        };
        let chain = chain.map_err(|e| ConfigError::InvalidValue {
            field: "robot",
            reason: e.to_string(),
        })?;
        self.teleop.validate(chain.dof())?;
        Ok(chain)
    }

    /// The start configuration, radians.
    pub fn q_start(&self, chain: &Chain) -> Result<Vec<f64>, ConfigError> {
        let q = match &self.robot.q_start_deg {
            Some(deg) => deg.iter().map(|d| d.to_radians()).collect(),
            None if self.robot.urdf.is_none() && chain.dof() == 7 => Scenario::thesis().q_start(),
            None => vec![0.0; chain.dof()],
        };
        if q.len() != chain.dof() || q.iter().any(|v| !v.is_finite()) {
            return Err(ConfigError::InvalidValue {
                field: "robot.q_start_deg",
                reason: format!("needs {} finite values", chain.dof()),
            });
        }
        Ok(q)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_stall_threshold_is_a_time_when_given_and_a_gap_longer_than_it_stalls() {
        let mut l = LoopConfig::default();
        assert_eq!(l.allowed_missed_periods(0.001), 5);
        l.stall_after_ms = Some(20.0);
        let allowed = l.allowed_missed_periods(0.001);
        let mut pacer = crate::Pacer::new(0.001, allowed);
        pacer.tick(0.0);
        assert!(
            !pacer.tick(0.020).stalled,
            "a 20 ms gap is not longer than 20 ms"
        );
        assert!(pacer.tick(0.0415).stalled, "21.5 ms is");
        for bad in ["0.5", "1.0", "-3.0", "nan"] {
            let text = format!("[loop]\nstall_after_ms = {bad}\n");
            assert!(ServerConfig::from_toml(&text).is_err(), "{bad}");
        }
        assert!(ServerConfig::from_toml("[loop]\nstall_after_ms = 20.0\n").is_ok());
    }
}
