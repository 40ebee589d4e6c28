//! The teleoperation core: one deterministic, allocation-free `step` per control cycle.

use nalgebra::{IsometryMatrix3, SVector, UnitQuaternion, Vector3, Vector6};
use selfmotion_kinematics::{
    Chain, Damping, JacobianMatrix, JointGroups, JointVector, KinematicsState, joint_vector,
};

use crate::config::{ConfigError, LimitPolicy, TeleopConfig, TwistMode};
use crate::input::{HandInput, OperatorInput};
use crate::monitor::{Feedback, Monitor};
use crate::status::{Status, StatusCode};
use crate::switcher::{Mode, Switcher};

/// The longest control period `step` accepts, seconds.
pub const MAX_PERIOD: f64 = 1.0;

/// The robot's measured joint state, as a backend reports it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MeasuredState {
    /// Joint positions, radians (first `dof` entries).
    pub q: JointVector,
    /// Joint velocities, rad/s.
    pub qd: JointVector,
    /// Backend time, seconds.
    pub t: f64,
    /// Whether links touch the ground or each other.
    pub collision: bool,
    /// Whether the backend failed this period (an external robot went silent); the core holds.
    pub backend_fault: bool,
}

impl MeasuredState {
    /// A state at rest at joint positions `q` (at most [`MAX_DOF`](selfmotion_kinematics::MAX_DOF) values).
    pub fn at_rest(q: &[f64]) -> Self {
        MeasuredState {
            q: joint_vector(q),
            qd: JointVector::zeros(),
            t: 0.0,
            collision: false,
            backend_fault: false,
        }
    }
}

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

/// Poses latched when a mode engages (the clutch).
#[derive(Debug, Clone, Copy, PartialEq)]
struct Anchor {
    hand_position: Vector3<f64>,
    hand_rotation: UnitQuaternion<f64>,
    flange_position: Vector3<f64>,
    flange_rotation: UnitQuaternion<f64>,
}

impl Anchor {
    fn latch(hand: &HandInput, flange: &IsometryMatrix3<f64>) -> Self {
        Anchor {
            hand_position: hand.position_vector(),
            hand_rotation: hand.rotation(),
            flange_position: flange.translation.vector,
            flange_rotation: UnitQuaternion::from_rotation_matrix(&flange.rotation),
        }
    }
}

/// The teleoperation core (switcher, end-effector and null-space controllers, monitor).
///
/// ```
/// use selfmotion_kinematics::Chain;
/// use selfmotion_server::{HandInput, MeasuredState, Mode, OperatorInput, Teleop, TeleopConfig};
///
/// let mut teleop = Teleop::new(Chain::iiwa7(), TeleopConfig::default()).unwrap();
/// let q0 = [0.0, 0.6, 0.0, -1.2, 0.0, 0.9, 0.0];
/// let measured = MeasuredState::at_rest(&q0);
/// let hand = HandInput::at([0.3, -0.2, 1.0], [0.0, 0.0, 0.0, 1.0], 1.0);
/// let input = OperatorInput { seq: 1, timestamp: 0.0, right: hand, left: HandInput::ABSENT, group: None };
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
            (Mode::EndEffector, Some(anchor)) => self.end_effector_step(&inp.right, &anchor, dt),
            (Mode::NullSpace, Some(anchor)) => {
                self.null_space_step(&inp.left, &anchor, inp.group.unwrap_or(0), dt)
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

    fn end_effector_step(&mut self, hand: &HandInput, anchor: &Anchor, dt: f64) -> TeleopOutput {
        let flange = *self.kin.flange();
        let target_position =
            anchor.flange_position + (hand.position_vector() - anchor.hand_position);
        let target_rotation =
            hand.rotation() * anchor.hand_rotation.inverse() * anchor.flange_rotation;
        let current = UnitQuaternion::from_rotation_matrix(&flange.rotation);
        let position_error = target_position - flange.translation.vector;
        let orientation_error = (target_rotation * current.inverse()).scaled_axis();
        let ee = &self.config.end_effector;
        let mut xdot = Vector6::zeros();
        xdot.fixed_rows_mut::<3>(0)
            .copy_from(&(position_error * ee.position_gain));
        xdot.fixed_rows_mut::<3>(3)
            .copy_from(&(orientation_error * ee.orientation_gain));
        let target = IsometryMatrix3::from_parts(
            target_position.into(),
            target_rotation.to_rotation_matrix(),
        );

        let j = *self.kin.jacobian();
        let svd = *self.kin.svd();
        let (dq, status) = match self.config.limit_policy {
            LimitPolicy::Halt => {
                let mut dq = svd.pseudo_inverse(&j).apply(&xdot) * dt;
                self.scale_to_velocity_limits(&mut dq, dt);
                let mut status = self.halt_at_limits(&mut dq);
                let threshold = ee.singular_threshold;
                // A single step changes σ_min by far less than the threshold, so the exact look-ahead
                // is only needed near the singular zone (a position-controlled arm moves ≤ a few mrad a cycle).
                if svd.sigma_min() < 2.0 * threshold && dq.norm() > 0.0 {
                    let next = self.candidate(&dq);
                    let n = self.chain.dof();
                    let sigma_next = self
                        .chain
                        .jacobian(&next.as_slice()[..n])
                        .map(|jn| jn.decompose().sigma_min())
                        .unwrap_or(0.0);
                    if sigma_next < threshold && sigma_next <= svd.sigma_min() {
                        dq = JointVector::zeros();
                        status = Status::of(StatusCode::HaltSingularity);
                    }
                }
                (dq, status)
            }
            LimitPolicy::Damped => self.damped_step(&j, &xdot, dt),
        };
        self.finish(Mode::EndEffector, status, dq, Some(target), 0.0, 0.0)
    }

    /// Damped least squares; joints that reach a limit are locked at it and the rest re-solved.
    fn damped_step(
        &self,
        j: &JacobianMatrix<6>,
        xdot: &Vector6<f64>,
        dt: f64,
    ) -> (JointVector, Status) {
        let n = self.chain.dof();
        let mut locked = [false; selfmotion_kinematics::MAX_DOF];
        let mut fixed = JointVector::zeros();
        let mut status = Status::OK;
        let mut dq = JointVector::zeros();
        for _ in 0..=n {
            let mut m = *j.padded();
            for (i, _) in locked.iter().enumerate().filter(|(_, l)| **l) {
                m.column_mut(i).fill(0.0);
            }
            let jw = JacobianMatrix::from_padded(m, n);
            let residual = xdot * dt - j.apply(&fixed);
            let d = jw.decompose();
            if d.sigma_min() < self.damping.threshold && status.code == StatusCode::Ok {
                status = Status::of(StatusCode::SingularityDamped);
            }
            dq = fixed + d.damped_pseudo_inverse(&jw, &self.damping).apply(&residual);
            self.scale_to_velocity_limits(&mut dq, dt);
            let mut crossed = false;
            for i in 0..n {
                let limits = &self.chain.joints()[i].limits;
                let next = self.q_cmd[i] + dq[i];
                if !locked[i] && (next > limits.upper || next < limits.lower) {
                    locked[i] = true;
                    fixed[i] = limits.clamp(next) - self.q_cmd[i];
                    crossed = true;
                    status = Status {
                        code: StatusCode::JointLimitActive,
                        joint: Some(i as u8),
                    };
                }
            }
            if !crossed {
                break;
            }
        }
        (dq, status)
    }

    fn null_space_step(
        &mut self,
        hand: &HandInput,
        anchor: &Anchor,
        group: usize,
        dt: f64,
    ) -> TeleopOutput {
        let ns = &self.config.null_space;
        let flange = *self.kin.flange();
        let error = anchor.flange_position - flange.translation.vector;
        let twist = twist_about_x(&(anchor.hand_rotation.inverse() * hand.rotation()));
        let deadband = ns.twist_deadband_deg.to_radians();
        let direction = if twist.abs() <= deadband {
            0.0
        } else {
            match ns.twist_mode {
                TwistMode::Discrete => twist.signum(),
                TwistMode::Proportional => {
                    let full = ns.twist_full_deg.to_radians();
                    twist.signum() * ((twist.abs() - deadband) / (full - deadband)).min(1.0)
                }
            }
        };
        let jp = *self.kin.position_jacobian();
        let svd = *self.kin.position_svd();
        let pinv = if svd.sigma_min() < ns.singular_threshold {
            svd.damped_pseudo_inverse(
                &jp,
                &Damping {
                    threshold: ns.singular_threshold,
                    lambda_max: ns.singular_threshold,
                },
            )
        } else {
            svd.pseudo_inverse(&jp)
        };
        let v = self
            .kin
            .group_vectors()
            .get(group)
            .filter(|g| g.available)
            .map(|g| g.vector)
            .unwrap_or_default();
        let correction: SVector<f64, 3> = error * ns.position_gain;
        let mut dq = (pinv.apply(&correction) + v * (direction * ns.speed)) * dt;
        self.scale_to_velocity_limits(&mut dq, dt);
        let status = self.halt_at_limits(&mut dq);
        let target = IsometryMatrix3::from_parts(anchor.flange_position.into(), flange.rotation);
        self.finish(Mode::NullSpace, status, dq, Some(target), twist, direction)
    }

    /// Scales the whole step so no joint exceeds its velocity limit.
    fn scale_to_velocity_limits(&self, dq: &mut JointVector, dt: f64) {
        let mut scale = 1.0f64;
        for (i, joint) in self.chain.joints().iter().enumerate() {
            let max = joint.limits.velocity * dt;
            if dq[i].abs() > max {
                scale = scale.min(max / dq[i].abs());
            }
        }
        if scale < 1.0 {
            *dq *= scale;
        }
    }

    /// The halt policy: shortens the step so the first joint to reach its limit stops on it.
    fn halt_at_limits(&self, dq: &mut JointVector) -> Status {
        let mut alpha = 1.0f64;
        let mut joint = None;
        for (i, j) in self.chain.joints().iter().enumerate() {
            let q = self.q_cmd[i];
            let room = if dq[i] > 0.0 {
                j.limits.upper - q
            } else if dq[i] < 0.0 {
                j.limits.lower - q
            } else {
                continue;
            };
            let a = (room / dq[i]).max(0.0);
            if a < alpha {
                alpha = a;
                joint = Some(i as u8);
            }
        }
        match joint {
            Some(i) => {
                *dq *= alpha;
                Status {
                    code: StatusCode::HaltJointLimit,
                    joint: Some(i),
                }
            }
            None => Status::OK,
        }
    }

    fn candidate(&self, dq: &JointVector) -> JointVector {
        let mut next = self.q_cmd + dq;
        for (i, j) in self.chain.joints().iter().enumerate() {
            next[i] = j.limits.clamp(next[i]);
        }
        next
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
            self.q_cmd = self.candidate(&dq);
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

    fn hold_output(&mut self, status: Status) -> TeleopOutput {
        self.switcher.hold();
        self.anchor = None;
        self.finish(Mode::Hold, status, JointVector::zeros(), None, 0.0, 0.0)
    }
}

/// Rotation angle about the body x axis of `q` (swing–twist decomposition), in (−π, π].
///
/// ```
/// use nalgebra::{UnitQuaternion, Vector3};
/// let q = UnitQuaternion::from_axis_angle(&Vector3::x_axis(), 0.7);
/// assert!((selfmotion_server::twist_about_x(&q) - 0.7).abs() < 1e-12);
/// ```
pub fn twist_about_x(q: &UnitQuaternion<f64>) -> f64 {
    let mut angle = 2.0 * q.i.atan2(q.w);
    if angle > std::f64::consts::PI {
        angle -= 2.0 * std::f64::consts::PI;
    } else if angle <= -std::f64::consts::PI {
        angle += 2.0 * std::f64::consts::PI;
    }
    angle
}
