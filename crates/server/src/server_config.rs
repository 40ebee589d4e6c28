//! The `selfmotion` server's TOML configuration, with every default built in.

use std::path::PathBuf;

use serde::Deserialize;

use selfmotion_kinematics::{Chain, DEFAULT_BASE, DEFAULT_TIP};

use crate::backend::{Backend, BackendError, KinematicBackend, RapierBackend, RapierConfig};
use crate::config::{ConfigError, TeleopConfig};
use crate::recorder::{Recorder, RecorderError};
use crate::scenario::Scenario;

/// Which robot the server drives.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize, Default, clap::ValueEnum)]
#[serde(rename_all = "snake_case")]
pub enum BackendKind {
    /// The rapier3d simulation.
    #[default]
    Rapier,
    /// Ideal kinematic joints.
    Kinematic,
    /// Another process, over the joint command / joint state services.
    External,
}

/// Robot model.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct RobotSettings {
    /// URDF file; `None` = the embedded iiwa 7.
    pub urdf: Option<PathBuf>,
    /// Base link.
    pub base_link: String,
    /// Tip link.
    pub tip_link: String,
    /// Start configuration, degrees; `None` = the thesis scenario's start (iiwa) or all zeros.
    pub q_start_deg: Option<Vec<f64>>,
}

impl Default for RobotSettings {
    fn default() -> Self {
        RobotSettings {
            urdf: None,
            base_link: DEFAULT_BASE.into(),
            tip_link: DEFAULT_TIP.into(),
            q_start_deg: None,
        }
    }
}

/// Simulation settings (see [`RapierConfig`]).
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SimulationSettings {
    /// Motor stiffness per joint, N·m/rad (empty = from the effort limits).
    pub stiffness: Vec<f64>,
    /// Motor damping per joint, N·m·s/rad (empty = 1 % of stiffness).
    pub damping: Vec<f64>,
    /// Physics substeps per control period.
    pub substeps: usize,
    /// Solver iterations per substep.
    pub solver_iterations: usize,
    /// Gravity, m/s².
    pub gravity: f64,
    /// Floor at z = 0.
    pub ground: bool,
}

impl Default for SimulationSettings {
    fn default() -> Self {
        let r = RapierConfig::default();
        SimulationSettings {
            stiffness: r.stiffness,
            damping: r.damping,
            substeps: r.substeps,
            solver_iterations: r.solver_iterations,
            gravity: r.gravity,
            ground: r.ground,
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
pub struct LoopSettings {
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
}

impl Default for LoopSettings {
    fn default() -> Self {
        LoopSettings {
            rate_hz: 1000.0,
            overrun_budget_us: 500.0,
            realtime_priority: 80,
            cpu: None,
            lock_memory: true,
            max_inputs_per_cycle: 64,
            external_timeout: 0.1,
        }
    }
}

/// Recording settings.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct RecordingSettings {
    /// Ring capacity, records.
    pub ring_capacity: usize,
    /// Write `/tf` for every n-th state.
    pub tf_every: u64,
    /// Key/value pairs written as the `selfmotion.session` metadata record (study, participant,
    /// condition, trial, …).
    pub metadata: std::collections::BTreeMap<String, String>,
}

impl Default for RecordingSettings {
    fn default() -> Self {
        RecordingSettings {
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
    pub robot: RobotSettings,
    /// Control core.
    pub teleop: TeleopConfig,
    /// Simulation.
    pub simulation: SimulationSettings,
    /// Loop.
    #[serde(rename = "loop")]
    pub loop_: LoopSettings,
    /// Services.
    pub services: ServiceNames,
    /// Recording.
    pub recording: RecordingSettings,
}

impl ServerConfig {
    /// Parses TOML; unknown keys and wrong types are errors that name the key.
    ///
    /// ```
    /// use selfmotion_server::server_config::ServerConfig;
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
        let s = &self.simulation;
        if s.substeps == 0 || s.solver_iterations == 0 || !s.gravity.is_finite() {
            return Err(ConfigError::InvalidValue {
                field: "simulation",
                reason: "substeps and solver_iterations ≥ 1, gravity finite".into(),
            });
        }
        if self.recording.ring_capacity < 2 || self.recording.tf_every == 0 {
            return Err(ConfigError::InvalidValue {
                field: "recording",
                reason: "ring_capacity ≥ 2 and tf_every ≥ 1".into(),
            });
        }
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

    /// The configured simulated backend at `q0` (`None` for `external`, which needs the server's
    /// iceoryx2 node).
    pub fn simulated_backend(
        &self,
        chain: &Chain,
        q0: &[f64],
    ) -> Result<Option<Box<dyn Backend>>, BackendError> {
        Ok(match self.backend {
            BackendKind::Rapier => Some(Box::new(RapierBackend::new(chain, q0, &self.rapier())?)),
            BackendKind::Kinematic => {
                Some(Box::new(KinematicBackend::new(chain, q0, self.period())))
            }
            BackendKind::External => None,
        })
    }

    /// A recorder to `path` with the configured ring and `/tf` rate, if a path is given.
    pub fn start_recorder(
        &self,
        path: Option<&std::path::Path>,
        chain: &Chain,
    ) -> Result<Option<Recorder>, RecorderError> {
        path.map(|p| {
            Recorder::start_with_metadata(
                p,
                chain,
                self.recording.ring_capacity,
                self.recording.tf_every,
                &self.recording.metadata,
            )
        })
        .transpose()
    }

    /// The simulation settings as a backend configuration.
    pub fn rapier(&self) -> RapierConfig {
        let s = &self.simulation;
        RapierConfig {
            dt: self.period(),
            substeps: s.substeps,
            solver_iterations: s.solver_iterations,
            stiffness: s.stiffness.clone(),
            damping: s.damping.clone(),
            gravity: s.gravity,
            ground: s.ground,
            ..RapierConfig::default()
        }
    }
}
