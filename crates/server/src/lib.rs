//! selfmotion-server: the teleoperation core of selfmotion.
//!
//! [`Teleop::step`] runs one control cycle: it validates the operator input, switches between
//! Hold, end-effector and null-space control, computes a joint step, applies the limit policy and
//! produces the operator feedback. It is deterministic and allocation-free.
#![warn(missing_docs)]

pub mod backend;
pub mod client;
mod config;
pub mod console;
pub mod demo;
mod input;
pub mod log;
pub mod metrics;
mod monitor;
pub mod probe;
pub mod protocol;
pub mod recorder;
pub mod ring;
pub mod robot_sim;
mod scenario;
mod scripted;
pub mod serve;
pub mod server_config;
pub mod session;
pub mod snapshot;
mod status;
mod switcher;
mod teleop;

pub use config::{
    ClutchConfig, ConfigError, EndEffectorConfig, InputConfig, LimitPolicy, MonitorConfig,
    NullSpaceConfig, TeleopConfig, TwistMode,
};
pub use input::{HandInput, OperatorInput};
pub use monitor::{BarColor, Feedback, Hand, HapticPulse, JointFeedback, JointState, Monitor};
pub use scenario::{Scenario, ScenarioError, THESIS_SCENARIO};
pub use scripted::{OperatorScript, Strategy, TrialResult, run_trial};
pub use status::{Status, StatusCode};
pub use switcher::{Clutch, Mode, Switcher};
pub use teleop::{MAX_PERIOD, MeasuredState, Teleop, TeleopOutput, twist_about_x};
