//! The teleoperation core: one deterministic, allocation-free [`Teleop::step`] per control cycle.
//!
//! A step is a fixed sequence of stages in `core/pipeline/`, one file each: admit (period, measured
//! state, input) → sync (re-sync, contact) → select (hold reasons, switcher, anchors) → control
//! ([`end_effector`] | [`null_space`], secondary tasks) → guard ([`clearance`]) → shape
//! ([`shaping`]) → clamp ([`limits`]) → monitor ([`monitor`]); the [`Status`](status::Status) is
//! decided in one place by the precedence the pipeline documents. Nothing here does I/O,
//! allocates or locks; `cargo check --no-default-features` builds this module without any of
//! the I/O crates.

pub mod clearance;
pub mod config;
pub mod end_effector;
pub mod input;
pub mod limits;
mod measured;
pub mod monitor;
pub mod null_space;
mod output;
pub mod ownership;
pub(crate) mod pipeline;
pub mod shaping;
pub mod status;
pub mod switcher;

use selfmotion_kinematics::{Chain, JointGroups, KinematicsState};

pub use measured::{MeasuredState, RobotReport};
pub use output::TeleopOutput;

use clearance::{Clearance, ClearanceReport};
use config::{ConfigError, ObstacleConfig, TeleopConfig};
use input::OperatorInput;
use monitor::Monitor;
use pipeline::admit::Admission;
use pipeline::select::Selection;
use pipeline::sync::SyncState;
use pipeline::{Commanded, Setup, StepContext};
use status::StatusCode;

/// The longest control period `step` accepts, seconds.
pub const MAX_PERIOD: f64 = 1.0;

/// The teleoperation core (switcher, end-effector and null-space controllers, monitor).
///
/// ```
/// use selfmotion_kinematics::Chain;
/// use selfmotion_server::{Hand, MeasuredState, Mode, OperatorInput, Teleop, TeleopConfig};
///
/// let mut teleop = Teleop::new(Chain::iiwa7(), TeleopConfig::default()).unwrap();
/// let q0 = [0.0, 0.6, 0.0, -1.2, 0.0, 0.9, 0.0];
/// let measured = MeasuredState::at_rest(&q0);
/// // A trigger held from the start does not engage: the clutch needs a press edge.
/// let hand = Hand::at([0.3, -0.2, 1.0], [0.0, 0.0, 0.0, 1.0], 1.0);
/// let input = OperatorInput { seq: 1, timestamp: 0.0, right: hand, left: Hand::ABSENT, group: None };
/// assert_eq!(teleop.step(Some(&input), &measured, 0.001).mode, Mode::Hold);
/// let released = OperatorInput { seq: 2, right: Hand { trigger: 0.0, ..hand }, ..input };
/// teleop.step(Some(&released), &measured, 0.001);
/// let pressed = OperatorInput { seq: 3, ..input };
/// assert_eq!(teleop.step(Some(&pressed), &measured, 0.001).mode, Mode::EndEffector);
/// ```
#[derive(Debug, Clone)]
pub struct Teleop {
    /// The model, the settings and what follows from them.
    setup: Setup,
    /// The command, what is computed at it, and the clock.
    command: Commanded,
    /// The input accepted so far (admit).
    admission: Admission,
    /// First sync, re-sync and contact (sync).
    sync: SyncState,
    /// The switcher and its anchors (select).
    selection: Selection,
    /// The hands' tremor filters (control).
    smoothing: pipeline::control::Smoothing,
    /// Edge-triggered feedback (monitor).
    monitor: Monitor,
}

impl Teleop {
    /// A core for `chain` with validated `config` and no obstacles but the floor (when
    /// `clearance.floor` is on).
    pub fn new(chain: Chain, config: TeleopConfig) -> Result<Self, ConfigError> {
        Self::with_obstacles(chain, config, &[])
    }

    /// A core for `chain` with validated `config` that keeps clear of `obstacles` (the
    /// `[[obstacles]]` of the server configuration).
    pub fn with_obstacles(
        chain: Chain,
        config: TeleopConfig,
        obstacles: &[ObstacleConfig],
    ) -> Result<Self, ConfigError> {
        let (setup, clearance) = Setup::new(chain, config, obstacles)?;
        let command = Commanded::new(&setup.chain, setup.groups, clearance);
        Ok(Teleop {
            setup,
            command,
            admission: Admission::default(),
            sync: SyncState::default(),
            selection: Selection::default(),
            smoothing: Default::default(),
            monitor: Monitor::default(),
        })
    }

    /// Runs one control cycle of period `dt` seconds. `input` is the newest operator input
    /// received since the last cycle, if any. Never allocates, never panics on bad input, and
    /// never commands a joint outside its limits or faster than its velocity and acceleration
    /// limits.
    pub fn step(
        &mut self,
        input: Option<&OperatorInput>,
        measured: &MeasuredState,
        dt: f64,
    ) -> TeleopOutput {
        use pipeline::{admit, clamp, control, guard, monitor, select, shape, status, sync};
        let (setup, command) = (&self.setup, &mut self.command);
        let mut ctx = StepContext::new(input, measured, dt);
        admit::run(&mut ctx, &mut self.admission, command, setup);
        sync::run(&mut ctx, &mut self.sync, &self.admission, command, setup);
        let accepted = select::run(
            &mut ctx,
            &mut self.selection,
            &self.admission,
            command,
            setup,
        );
        sync::clutched(&mut self.sync, accepted.is_some());
        control::run(
            &mut ctx,
            accepted,
            &self.selection,
            &mut self.smoothing,
            command,
            setup,
        );
        guard::approach(&mut ctx, command, setup);
        shape::run(&mut ctx, command, setup);
        guard::braking(&mut ctx, command, setup);
        let status = status::decide(&ctx, command, setup);
        clamp::run(&ctx, command, setup);
        monitor::run(&ctx, status, &mut self.monitor, command, setup)
    }

    /// The robot model.
    pub fn chain(&self) -> &Chain {
        &self.setup.chain
    }

    /// The settings.
    pub fn config(&self) -> &TeleopConfig {
        &self.setup.config
    }

    /// The joint groups.
    pub fn groups(&self) -> &JointGroups {
        &self.setup.groups
    }

    /// Kinematics at the last command.
    pub fn kinematics(&self) -> &KinematicsState {
        &self.command.kin
    }

    /// The collision model (body names, pair count).
    pub fn clearance(&self) -> &Clearance {
        &self.command.clearance
    }

    /// The distances at the current command.
    pub fn clearance_report(&self) -> &ClearanceReport {
        &self.command.report
    }

    /// The output of a cycle that has not run yet: Hold at the current command, status
    /// `no_input`, empty feedback (what a sink sees before the first step).
    pub fn idle_output(&self) -> TeleopOutput {
        pipeline::monitor::idle(&self.command, &self.setup, self.admission.last_seq)
    }

    /// Forgets the last sequence number (a new client took over); the command, mode and clutch
    /// stay, so nothing moves.
    pub fn forget_sequence(&mut self) {
        self.admission.last_seq = None;
    }

    /// Forgets the command and the clutch; the next step starts again from the measured state.
    pub fn reset(&mut self) {
        self.sync.reset();
        self.selection.reset();
        self.admission.reset();
        self.command.shaper.reset();
    }

    /// Asks for a re-sync: the next step re-starts from the measured state, holds with `reason`
    /// and needs a fresh clutch (the loop stalled, the owner changed, the robot reconnected).
    pub fn request_resync(&mut self, reason: StatusCode) {
        self.sync.resync_request = Some(reason);
        // The hands moved on while the loop did not look (a stall): their history is stale.
        self.admission.track = pipeline::admit::HandTrack::default();
    }

    /// Requires a fresh clutch (both triggers let go) before the arm moves again, e.g. when
    /// another client takes control; the command stays.
    pub fn require_reclutch(&mut self) {
        self.selection.require_reclutch();
    }
}

impl crate::config::ServerConfig {
    /// The teleoperation core for `chain` with `teleop` settings (this configuration's, or a
    /// variant of them) and this configuration's obstacles.
    pub fn teleop(&self, chain: &Chain, teleop: &TeleopConfig) -> Result<Teleop, ConfigError> {
        Teleop::with_obstacles(chain.clone(), teleop.clone(), &self.obstacles)
    }
}
