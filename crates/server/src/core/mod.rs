//! The teleoperation core: one deterministic, allocation-free [`Teleop::step`] per control cycle.
//!
//! Data path inside a step: [`input`] (validation) → [`switcher`] (Hold / EndEffector /
//! NullSpace, clutch hysteresis) → [`end_effector`] or [`null_space`] controller → [`limits`]
//! (velocity scaling, halt or damped policy) → [`monitor`] (bars, colours, haptics, hints). The
//! result is a [`TeleopOutput`] with a [`Status`](status::Status) saying why the command is what
//! it is. Nothing here does I/O, allocates or locks; `cargo check --no-default-features` builds
//! this module without any of the I/O crates.

pub mod config;
pub mod end_effector;
pub mod input;
pub mod limits;
mod measured;
pub mod monitor;
pub mod null_space;
pub mod status;
pub mod switcher;

use nalgebra::IsometryMatrix3;
use selfmotion_kinematics::{Chain, Damping, JointGroups, JointVector, KinematicsState};

pub use measured::MeasuredState;

use config::{ConfigError, TeleopConfig};
use end_effector::{Anchor, Arm, Step};
use input::OperatorInput;
use monitor::{Feedback, Monitor};
use status::{Status, StatusCode};
use switcher::{Mode, Switcher};

/// The longest control period `step` accepts, seconds.
pub const MAX_PERIOD: f64 = 1.0;

/// What one control cycle produces.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TeleopOutput {
    /// Joint position command, radians (first `dof` entries); always inside the limits.
    pub q_cmd: JointVector,
    /// The mode the cycle ran in.
    pub mode: Mode,
    /// Why the command is what it is.
    pub status: Status,
    /// Flange pose at the commanded joints, base frame.
    pub flange: IsometryMatrix3<f64>,
    /// End-effector target pose (EndEffector) or latched flange position with the current
    /// orientation (NullSpace); `None` in Hold.
    pub target: Option<IsometryMatrix3<f64>>,
    /// Left-hand twist about its x axis since engaging NullSpace, radians.
    pub twist: f64,
    /// Null-space speed factor: −1..1 (thesis' k, or proportional).
    pub direction: f64,
    /// Operator feedback.
    pub feedback: Feedback,
    /// Core time, seconds since the first step.
    pub time: f64,
    /// Sequence number of the last accepted input.
    pub input_seq: Option<u64>,
}

/// The teleoperation core (switcher, end-effector and null-space controllers, monitor).
///
/// ```
/// use selfmotion_kinematics::Chain;
/// use selfmotion_server::{Hand, MeasuredState, Mode, OperatorInput, Teleop, TeleopConfig};
///
/// let mut teleop = Teleop::new(Chain::iiwa7(), TeleopConfig::default()).unwrap();
/// let q0 = [0.0, 0.6, 0.0, -1.2, 0.0, 0.9, 0.0];
/// let measured = MeasuredState::at_rest(&q0);
/// let hand = Hand::at([0.3, -0.2, 1.0], [0.0, 0.0, 0.0, 1.0], 1.0);
/// let input = OperatorInput { seq: 1, timestamp: 0.0, right: hand, left: Hand::ABSENT, group: None };
/// let out = teleop.step(Some(&input), &measured, 0.001);
/// assert_eq!(out.mode, Mode::EndEffector);
/// ```
#[derive(Debug, Clone)]
pub struct Teleop {
    chain: Chain,
    config: TeleopConfig,
    groups: JointGroups,
    damping: Damping,
    kin: KinematicsState,
    q_cmd: JointVector,
    initialized: bool,
    switcher: Switcher,
    anchor: Option<Anchor>,
    engaged_group: Option<usize>,
    last_seq: Option<u64>,
    last_input: Option<OperatorInput>,
    last_input_time: f64,
    /// Set by a refused input and kept until a valid new input arrives: the arm holds meanwhile.
    refusal: Option<StatusCode>,
    time: f64,
    monitor: Monitor,
}

impl Teleop {
    /// A core for `chain` with validated `config`.
    pub fn new(chain: Chain, config: TeleopConfig) -> Result<Self, ConfigError> {
        let groups = config.validate(chain.dof())?;
        let kin = KinematicsState::new(&chain, groups);
        Ok(Teleop {
            damping: config.damping(),
            chain,
            config,
            groups,
            kin,
            q_cmd: JointVector::zeros(),
            initialized: false,
            switcher: Switcher::default(),
            anchor: None,
            engaged_group: None,
            last_seq: None,
            last_input: None,
            last_input_time: 0.0,
            refusal: None,
            time: 0.0,
            monitor: Monitor::default(),
        })
    }

    /// The robot model.
    pub fn chain(&self) -> &Chain {
        &self.chain
    }

    /// The settings.
    pub fn config(&self) -> &TeleopConfig {
        &self.config
    }

    /// The joint groups.
    pub fn groups(&self) -> &JointGroups {
        &self.groups
    }

    /// Kinematics at the last command.
    pub fn kinematics(&self) -> &KinematicsState {
        &self.kin
    }

    /// The output of a cycle that has not run yet: Hold at the current command, status
    /// `no_input`, empty feedback (what a sink sees before the first step).
    pub fn idle_output(&self) -> TeleopOutput {
        TeleopOutput {
            q_cmd: self.q_cmd,
            mode: Mode::Hold,
            status: Status::of(StatusCode::NoInput),
            flange: *self.kin.flange(),
            target: None,
            twist: 0.0,
            direction: 0.0,
            feedback: Feedback::empty(self.chain.dof(), self.groups.len()),
            time: self.time,
            input_seq: self.last_seq,
        }
    }

    /// Forgets the last sequence number (a new client took over); the command, mode and clutch
    /// stay, so nothing moves.
    pub fn forget_sequence(&mut self) {
        self.last_seq = None;
    }

    /// Forgets the command and the clutch; the next step starts again from the measured state.
    pub fn reset(&mut self) {
        self.initialized = false;
        self.switcher = Switcher::default();
        self.anchor = None;
        self.last_input = None;
        self.last_seq = None;
        self.refusal = None;
    }

    /// Runs one control cycle of period `dt` seconds. `input` is the newest operator input
    /// received since the last cycle, if any. Never allocates, never panics on bad input, and
    /// never commands a joint outside its limits or faster than its velocity limit.
    pub fn step(
        &mut self,
        input: Option<&OperatorInput>,
        measured: &MeasuredState,
        dt: f64,
    ) -> TeleopOutput {
        let n = self.chain.dof();
        if !(dt.is_finite() && dt > 0.0 && dt <= MAX_PERIOD) {
            return self.hold_output(Status::of(StatusCode::InvalidPeriod));
        }
        self.time += dt;
        if measured.q.iter().take(n).any(|v| !v.is_finite()) {
            return self.hold_output(Status::of(StatusCode::MeasuredStateInvalid));
        }
        if !self.initialized {
            for i in 0..n {
                self.q_cmd[i] = self.chain.joints()[i].limits.clamp(measured.q[i]);
            }
            self.kin
                .update(&self.chain, &self.q_cmd.as_slice()[..n])
                .expect("finite, in range");
            self.initialized = true;
        }

        // Input: accept, ignore a repeat, or refuse.
        let mut refusal = None;
        if let Some(inp) = input {
            match self.last_seq {
                Some(last) if inp.seq == last => {}
                Some(last) if inp.seq < last => refusal = Some(StatusCode::InputStaleSequence),
                _ => {
                    match inp.validate(self.groups.len(), self.config.input.quaternion_tolerance) {
                        Ok(()) => {
                            self.last_seq = Some(inp.seq);
                            self.last_input = Some(*inp);
                            self.last_input_time = self.time;
                        }
                        Err(code) => refusal = Some(code),
                    }
                }
            }
        }
        let status_before = if let Some(code) = refusal {
            Some(Status::of(code))
        } else if measured.backend_fault {
            Some(Status::of(StatusCode::BackendFault))
        } else if measured.collision {
            Some(Status::of(StatusCode::Collision))
        } else if self.last_input.is_none() {
            Some(Status::of(StatusCode::NoInput))
        } else if self.time - self.last_input_time > self.config.input.timeout + 1e-9 {
            Some(Status::of(StatusCode::InputTimeout))
        } else {
            None
        };
        if let Some(status) = status_before {
            self.switcher.hold();
            self.anchor = None;
            return self.finish(Mode::Hold, status, JointVector::zeros(), None, 0.0, 0.0);
        }
        let inp = self.last_input.expect("checked above");

        let previous = self.switcher.mode();
        let mode = self.switcher.update(
            inp.right.clutch_value(),
            inp.left.clutch_value(),
            inp.group.is_some() && self.config.null_space.enabled,
            &self.config.clutch,
        );
        let regroup = mode == Mode::NullSpace && self.engaged_group != inp.group;
        if mode != previous || regroup || self.anchor.is_none() {
            self.anchor = match mode {
                Mode::EndEffector => Some(Anchor::latch(&inp.right, self.kin.flange())),
                Mode::NullSpace => Some(Anchor::latch(&inp.left, self.kin.flange())),
                Mode::Hold => None,
            };
            self.engaged_group = if mode == Mode::NullSpace {
                inp.group
            } else {
                None
            };
        }
        match (mode, self.anchor) {
            (Mode::EndEffector, Some(anchor)) => {
                let step = end_effector::step(
                    self.arm(),
                    &inp.right,
                    &anchor,
                    &self.config.end_effector,
                    self.config.limit_policy,
                    &self.damping,
                    dt,
                );
                self.finish_step(Mode::EndEffector, step, 0.0, 0.0)
            }
            (Mode::NullSpace, Some(anchor)) => {
                let (step, twist, direction) = null_space::step(
                    self.arm(),
                    &inp.left,
                    &anchor,
                    inp.group.unwrap_or(0),
                    &self.config.null_space,
                    dt,
                );
                self.finish_step(Mode::NullSpace, step, twist, direction)
            }
            _ => {
                let status = if self.switcher.left_engaged() && inp.group.is_none() {
                    Status::of(StatusCode::NoGroupSelected)
                } else {
                    Status::OK
                };
                self.finish(Mode::Hold, status, JointVector::zeros(), None, 0.0, 0.0)
            }
        }
    }

    /// Applies `dq` (clamped, as a last safety net), refreshes kinematics and the monitor.
    fn finish(
        &mut self,
        mode: Mode,
        status: Status,
        dq: JointVector,
        target: Option<IsometryMatrix3<f64>>,
        twist: f64,
        direction: f64,
    ) -> TeleopOutput {
        let n = self.chain.dof();
        if dq.iter().all(|v| v.is_finite()) && dq.norm() > 0.0 {
            self.q_cmd = limits::clamp_step(&self.q_cmd, &dq, &self.chain);
            self.kin
                .update(&self.chain, &self.q_cmd.as_slice()[..n])
                .expect("finite, in range");
        }
        let ee = &self.config.end_effector;
        let feedback = self.monitor.evaluate(
            &self.chain,
            &self.kin,
            &self.config.monitor,
            (
                ee.singular_threshold,
                self.config.null_space.singular_threshold,
            ),
            mode,
            status,
        );
        TeleopOutput {
            q_cmd: self.q_cmd,
            mode,
            status,
            flange: *self.kin.flange(),
            target,
            twist,
            direction,
            feedback,
            time: self.time,
            input_seq: self.last_seq,
        }
    }

    fn arm(&self) -> Arm<'_> {
        Arm {
            chain: &self.chain,
            kin: &self.kin,
            q: &self.q_cmd,
        }
    }

    fn finish_step(&mut self, mode: Mode, step: Step, twist: f64, direction: f64) -> TeleopOutput {
        self.finish(
            mode,
            step.status,
            step.dq,
            Some(step.target),
            twist,
            direction,
        )
    }

    fn hold_output(&mut self, status: Status) -> TeleopOutput {
        self.switcher.hold();
        self.anchor = None;
        self.finish(Mode::Hold, status, JointVector::zeros(), None, 0.0, 0.0)
    }
}
