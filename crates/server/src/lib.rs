#![doc = include_str!("../README.md")]
#![warn(missing_docs)]

pub mod config;
pub mod core;
pub mod cycle;
pub mod robot;
pub mod study;
pub mod wire;

#[cfg(all(feature = "sim", feature = "ipc", feature = "record"))]
pub mod apps;
#[cfg(feature = "cli")]
pub mod cli;
#[cfg(all(
    feature = "console",
    feature = "sim",
    feature = "ipc",
    feature = "record"
))]
pub mod console;
#[cfg(feature = "ipc")]
pub mod ipc;
#[cfg(feature = "record")]
pub mod record;
#[cfg(feature = "ipc")]
pub mod signals;

pub use crate::core::config::{
    ClutchConfig, ConfigError, EndEffectorConfig, InputConfig, LimitPolicy, MonitorConfig,
    NullSpaceConfig, TeleopConfig, TwistMode,
};
pub use crate::core::input::{Hand, OperatorInput};
pub use crate::core::monitor::{
    BarColor, Feedback, HapticPulse, JointFeedback, JointStatus, Monitor, Side,
};
pub use crate::core::null_space::twist_about_x;
pub use crate::core::status::{Status, StatusCode};
pub use crate::core::switcher::{Clutch, Mode, Switcher};
pub use crate::core::{MAX_PERIOD, MeasuredState, RobotReport, Teleop, TeleopOutput};
pub use crate::cycle::{Cycle, CycleReport, CycleSink, CycleStats, Pacer, Tick};
pub use crate::study::scenario::{Scenario, ScenarioError, THESIS_SCENARIO};
pub use crate::study::scripted::{OperatorScript, Strategy, TrialResult, run_trial};
