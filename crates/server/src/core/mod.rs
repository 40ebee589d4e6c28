//! The teleoperation core: one deterministic, allocation-free [`Teleop::step`] per control cycle.
//!
//! Data path inside a step: [`input`] (validation) → [`switcher`] (Hold / EndEffector /
//! NullSpace, clutch hysteresis) → [`end_effector`] or [`null_space`] controller → [`limits`]
//! (velocity scaling, halt or damped policy) → [`monitor`] (bars, colours, haptics, hints). The
//! result is a [`TeleopOutput`] with a [`Status`](status::Status) saying why the command is what
//! it is. Nothing here does I/O, allocates or locks; `cargo check --no-default-features` builds
//! this module without any of the I/O crates.

pub mod clearance;
pub mod config;
pub mod end_effector;
pub mod input;
pub mod limits;
mod measured;
pub mod monitor;
pub mod null_space;
pub mod ownership;
pub mod shaping;
pub mod status;
pub mod switcher;

use nalgebra::IsometryMatrix3;
use selfmotion_kinematics::{Chain, Damping, JointGroups, JointVector, KinematicsState};

pub use measured::{MeasuredState, RobotReport};

use clearance::{ApproachPolicy, Clearance, ClearanceReport, hold_stop_distance, limit_approach};
use config::{ConfigError, ObstacleConfig, TeleopConfig};
use end_effector::{Anchor, Arm, Posture, Step};
use input::{Hand, OperatorInput};
use monitor::{ClearanceState, Feedback, Monitor};
use shaping::{Shaper, ShapingLimits};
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
    /// Whether the automatic null-space task (posture) moved the arm this cycle: the motion
    /// that is not the operator's own.
    pub posture_active: bool,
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
    /// The hands of the previous input received (tracked ones), for the jump check.
    last_hands: [Option<Hand>; 2],
    resync_request: Option<StatusCode>,
    /// The backend reported a fault; the next healthy state re-syncs.
    faulted: bool,
    shaper: Shaper,
    shaping: ShapingLimits,
    /// The automatic null-space task of end-effector mode, when enabled.
    posture: Option<Posture>,
    /// When end-effector mode last engaged (core time), for the task's fade-in.
    engaged_at: f64,
    dt: f64,
    time: f64,
    monitor: Monitor,
    /// The collision model and the distances at the command.
    clearance: Clearance,
    report: ClearanceReport,
    /// A contact was detected and the arm has not yet backed out of the stop distance.
    contact: bool,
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
        let groups = config.validate(chain.dof())?;
        config::validate_obstacles(obstacles)?;
        let clearance = Clearance::new(&chain, &config.clearance, obstacles)?;
        let kin = KinematicsState::new(&chain, groups);
        let sh = &config.shaping;
        let mut acceleration = JointVector::zeros();
        for i in 0..chain.dof() {
            acceleration[i] = sh
                .joint_acceleration
                .get(i)
                .copied()
                .unwrap_or(sh.acceleration);
        }
        let p = &config.posture;
        let posture = p.enabled.then(|| Posture {
            limit_gain: p.limit_gain,
            preferred: (!p.preferred_deg.is_empty()).then(|| {
                let rad: Vec<f64> = p.preferred_deg.iter().map(|d| d.to_radians()).collect();
                selfmotion_kinematics::joint_vector(&rad)
            }),
            preferred_gain: p.preferred_gain,
            extra: JointVector::zeros(),
        });
        let shaping = ShapingLimits {
            acceleration,
            cartesian_speed: sh.cartesian_speed,
            angular_speed: sh.angular_speed_deg.to_radians(),
        };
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
            last_hands: [None; 2],
            resync_request: None,
            faulted: false,
            shaper: Shaper::default(),
            shaping,
            posture,
            engaged_at: 0.0,
            dt: 0.0,
            time: 0.0,
            monitor: Monitor::default(),
            clearance,
            report: ClearanceReport::EMPTY,
            contact: false,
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

    /// The collision model (body names, pair count).
    pub fn clearance(&self) -> &Clearance {
        &self.clearance
    }

    /// The distances at the current command.
    pub fn clearance_report(&self) -> &ClearanceReport {
        &self.report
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
            posture_active: false,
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
        self.last_hands = [None; 2];
        self.resync_request = None;
        self.faulted = false;
        self.contact = false;
        self.shaper.reset();
    }

    /// Asks for a re-sync: the next step re-starts from the measured state, holds with `reason`
    /// and needs a fresh clutch (the loop stalled, the owner changed, the robot reconnected).
    pub fn request_resync(&mut self, reason: StatusCode) {
        self.resync_request = Some(reason);
    }

    /// Requires a fresh clutch (both triggers let go) before the arm moves again, e.g. when
    /// another client takes control; the command stays.
    pub fn require_reclutch(&mut self) {
        self.switcher.require_release();
        self.anchor = None;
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
        let n = self.chain.dof();
        if !(dt.is_finite() && dt > 0.0 && dt <= MAX_PERIOD) {
            return self.hold_output(Status::of(StatusCode::InvalidPeriod));
        }
        self.time += dt;
        self.dt = dt;
        if measured.q.iter().take(n).any(|v| !v.is_finite()) {
            return self.hold_output(Status::of(StatusCode::MeasuredStateInvalid));
        }
        if !self.initialized {
            self.sync_to(measured);
            self.initialized = true;
        }

        // Input: accept, ignore a repeat, or refuse.
        let refusal = input.and_then(|inp| self.admit(inp));

        // Re-sync to the robot: on request, after a fault, or when it deviates from the command.
        let resync = if let Some(reason) = self.resync_request.take() {
            Some(reason)
        } else if measured.backend_fault {
            self.faulted = true;
            None
        } else if std::mem::take(&mut self.faulted) {
            Some(StatusCode::Resynced)
        } else if (0..n)
            .any(|i| (measured.q[i] - self.q_cmd[i]).abs() > self.config.resync.tolerance)
        {
            Some(StatusCode::TrackingDeviation)
        } else {
            None
        };
        if let Some(reason) = resync {
            self.sync_to(measured);
            self.require_reclutch();
            return self.finish(
                Mode::Hold,
                Status::of(reason),
                JointVector::zeros(),
                None,
                0.0,
                0.0,
            );
        }

        // A contact (reported, or the shapes touch at the command): hold, and require a fresh
        // clutch; then only motion away from it, slowly, until the arm is out of the stop
        // distance.
        let touching = measured.collision || self.report.min_distance() <= 0.0;
        if touching && !self.contact {
            self.contact = true;
            self.require_reclutch();
            return self.hold_output(Status::with_pair(StatusCode::Collision, self.near_pair()));
        }
        if self.contact && !touching && !self.inside_stop_distance() {
            self.contact = false;
        }

        let status_before = if let Some(code) = refusal {
            Some(Status::of(code))
        } else if measured.backend_fault {
            Some(Status::of(StatusCode::BackendFault))
        } else if self.last_input.is_none() {
            Some(Status::of(StatusCode::NoInput))
        } else if self.time - self.last_input_time > self.config.input.timeout + 1e-9 {
            Some(Status::of(StatusCode::InputTimeout))
        } else {
            None
        };
        if let Some(status) = status_before {
            return self.hold_output(status);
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
        if mode == Mode::EndEffector && previous != Mode::EndEffector {
            self.engaged_at = self.time;
        }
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
                // The automatic task fades in over `posture.ramp` after engaging, so the arm
                // never jumps into the null-space motion.
                let ramp = self.config.posture.ramp;
                let fade = ((self.time - self.engaged_at) / ramp).clamp(0.0, 1.0);
                let mut posture = self.posture.map(|p| Posture {
                    limit_gain: p.limit_gain * fade,
                    preferred_gain: p.preferred_gain * fade,
                    ..p
                });
                let cl = &self.config.clearance;
                if cl.avoidance {
                    let away = clearance::avoidance_velocity(self.report.near(), cl) * fade;
                    if away.norm() > 0.0 {
                        posture.get_or_insert_with(Posture::default).extra = away;
                    }
                }
                let step = end_effector::step(
                    self.arm(),
                    &inp.right,
                    &anchor,
                    &self.config.end_effector,
                    self.config.limit_policy,
                    &self.damping,
                    posture.as_ref(),
                    dt,
                );
                let mut out = self.finish_step(Mode::EndEffector, step, 0.0, 0.0);
                out.posture_active = posture.is_some();
                out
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
                let waiting = self.switcher.awaiting_release()
                    && (inp.right.clutch_value() > self.config.clutch.release
                        || inp.left.clutch_value() > self.config.clutch.release);
                let status = if waiting && self.contact {
                    Status::with_pair(StatusCode::Collision, self.near_pair())
                } else if waiting {
                    Status::of(StatusCode::ReclutchRequired)
                } else if self.switcher.left_engaged() && inp.group.is_none() {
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
        let mut dq = if dq.iter().all(|v| v.is_finite()) {
            dq
        } else {
            JointVector::zeros()
        };
        let mut status = status;
        let cl = &self.config.clearance;
        let guard = cl.enabled || self.contact;
        let mut clearance_status = None;
        if guard && mode != Mode::Hold {
            if self.contact {
                clearance::cap_escape_speed(
                    &mut dq,
                    &self.chain,
                    self.kin.jacobian(),
                    self.dt,
                    cl.escape_speed,
                    self.config.shaping.cartesian_speed,
                );
            }
            let policy = if mode == Mode::EndEffector && cl.slide {
                ApproachPolicy::Project
            } else {
                ApproachPolicy::Scale
            };
            let limit = limit_approach(&mut dq, self.report.near(), cl, policy);
            if let Some(pair) = limit.limited {
                let code = if limit.stopped {
                    StatusCode::ClearanceStop
                } else {
                    StatusCode::ClearanceNear
                };
                clearance_status = Some(Status::with_pair(code, Some(pair)));
            }
        }
        if !(self.dt.is_finite() && self.dt > 0.0) {
            // No valid period yet (a refused period): hold exactly where the command is.
            dq = JointVector::zeros();
        } else if self.config.shaping.enabled {
            let shaped = self.shaper.shape(
                &self.chain,
                &self.shaping,
                &self.q_cmd,
                self.kin.jacobian(),
                &mut dq,
                self.dt,
            );
            if shaped.cartesian_limited && status.code == StatusCode::Ok {
                status = Status::of(StatusCode::CartesianSpeedLimited);
            }
        }
        // The shaper may carry on a motion while it brakes: never past a stop distance.
        if guard
            && hold_stop_distance(&mut dq, self.report.near(), cl)
            && clearance_status.is_none()
        {
            clearance_status = Some(Status::with_pair(
                StatusCode::ClearanceStop,
                self.near_pair(),
            ));
        }
        let overridable = matches!(
            status.code,
            StatusCode::Ok | StatusCode::CartesianSpeedLimited
        );
        if overridable && mode != Mode::Hold {
            if let Some(s) = clearance_status {
                status = s;
            } else if self.contact {
                status = Status::with_pair(StatusCode::ContactEscape, self.near_pair());
            }
        }
        if dq.norm() > 0.0 {
            let next = limits::clamp_step(&self.q_cmd, &dq, &self.chain);
            self.shaper.taken(&(next - self.q_cmd), self.dt);
            self.q_cmd = next;
            self.refresh_at_command();
        } else {
            self.shaper.reset();
        }
        let ee = &self.config.end_effector;
        let mut feedback = self.monitor.evaluate(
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
        let state = self.clearance_state();
        self.monitor.clearance(
            &mut feedback,
            &self.config.monitor,
            state,
            self.report.closest,
            mode,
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
            posture_active: false,
        }
    }

    /// Takes an input: `None` when accepted (or a repeat), else the refusal.
    fn admit(&mut self, inp: &OperatorInput) -> Option<StatusCode> {
        let jump = self.hand_jump(inp);
        self.last_hands = [
            inp.right.tracked.then_some(inp.right),
            inp.left.tracked.then_some(inp.left),
        ];
        match self.last_seq {
            Some(last) if inp.seq == last => None,
            Some(last) if inp.seq < last => Some(StatusCode::InputStaleSequence),
            _ => {
                let checked = inp
                    .validate(self.groups.len(), self.config.input.quaternion_tolerance)
                    .and_then(|()| inp.check_workspace(&self.config.input))
                    .and(if jump {
                        Err(StatusCode::InputHandJump)
                    } else {
                        Ok(())
                    });
                match checked {
                    Ok(()) => {
                        self.last_seq = Some(inp.seq);
                        self.last_input = Some(*inp);
                        self.last_input_time = self.time;
                        None
                    }
                    Err(code) => Some(code),
                }
            }
        }
    }

    /// Whether a tracked hand of `inp` moved or turned farther than allowed since the previous
    /// input (compared with the previous input received, refused or not, so that a hand that
    /// really moved is accepted again from its new place on).
    fn hand_jump(&self, inp: &OperatorInput) -> bool {
        let c = &self.config.input;
        [
            (&inp.right, &self.last_hands[0]),
            (&inp.left, &self.last_hands[1]),
        ]
        .into_iter()
        .any(|(now, before)| match before {
            Some(b) if now.tracked && now.is_finite() && b.is_finite() => {
                (now.position_vector() - b.position_vector()).norm() > c.max_hand_jump
                    || now.rotation().angle_to(&b.rotation()) > c.max_hand_jump_deg.to_radians()
            }
            _ => false,
        })
    }

    /// Re-starts the command from the measured joints (clamped into the limits), at rest.
    fn sync_to(&mut self, measured: &MeasuredState) {
        let n = self.chain.dof();
        for i in 0..n {
            self.q_cmd[i] = self.chain.joints()[i].limits.clamp(measured.q[i]);
        }
        self.refresh_at_command();
        self.shaper.reset();
    }

    /// Kinematics and clearance at the (new) command: computed once per command, together.
    fn refresh_at_command(&mut self) {
        let n = self.chain.dof();
        self.kin
            .update(&self.chain, &self.q_cmd.as_slice()[..n])
            .expect("finite, in range");
        self.report = self.clearance.update(&self.chain, self.kin.frames());
    }

    /// The closest pair, when it is inside its slow distance.
    fn near_pair(&self) -> Option<(clearance::Body, clearance::Body)> {
        self.report
            .closest
            .filter(|p| p.distance < self.config.clearance.thresholds(p.b).0)
            .map(|p| (p.a, p.b))
    }

    /// Whether a pair is at or inside its stop distance.
    fn inside_stop_distance(&self) -> bool {
        let cl = &self.config.clearance;
        self.report
            .near()
            .iter()
            .any(|p| p.distance <= cl.thresholds(p.b).1)
    }

    /// The worst pair's state, for the indicator.
    fn clearance_state(&self) -> ClearanceState {
        let cl = &self.config.clearance;
        if self.contact {
            return ClearanceState::Contact;
        }
        let mut state = ClearanceState::Clear;
        for p in self.report.near() {
            let (slow, stop) = cl.thresholds(p.b);
            // A pair stopped at its stop distance sits a fraction of a millimetre above it.
            if p.distance <= stop + clearance::STOP_BAND {
                return ClearanceState::Stopped;
            }
            if p.distance < slow {
                state = ClearanceState::Near;
            }
        }
        state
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
