//! The client's side of an FRI session, pure: what a monitoring message says about the robot,
//! and what to answer (facts §4–5). The controller alone moves the session state; the client
//! answers every `receive_multiplier`-th message:
//!
//! | session state | reply |
//! |---|---|
//! | IDLE | nothing |
//! | MONITORING_WAIT / READY | the header only |
//! | COMMANDING_WAIT | the IPO joint setpoint, echoed |
//! | COMMANDING_ACTIVE | the shaped joint position command |
//!
//! Commanding needs connection quality GOOD or better, no safety stop and every drive active;
//! anything else is a [`FriFault`], which the backend reports so the cycle holds (and re-syncs
//! with a fresh clutch when commanding resumes).

use selfmotion_kinematics::JointVector;

use super::codec::{COMMAND_ID, joints};
use super::proto::{
    ControlMode, DriveState, FriCommandMessage, FriConnectionQuality, FriMonitoringMessage,
    FriSessionState, JointValues, MessageCommandData, MessageHeader, SafetyState,
};

/// Joints of an LBR.
pub const FRI_JOINTS: usize = 7;

/// Why the robot cannot be commanded now.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[non_exhaustive]
pub enum FriFault {
    /// The session is not in COMMANDING_ACTIVE (the robot app has not started, or ended, the
    /// overlay motion).
    NotCommanding(FriSessionState),
    /// Connection quality below GOOD.
    Quality(FriConnectionQuality),
    /// A safety stop (E-stop, protective stop) is active.
    SafetyStop(SafetyState),
    /// Not every drive is active (drives off, or switching).
    DrivesNotActive,
    /// The message lacks the measured joint positions, or has another number of joints.
    MissingJoints,
    /// An older (or repeated) monitoring message than the last one: not answered.
    Stale,
}

impl FriFault {
    /// The fault's number, added to 9 in the state message's `fault` field.
    pub fn code(self) -> u32 {
        match self {
            FriFault::NotCommanding(_) => 0,
            FriFault::Quality(_) => 1,
            FriFault::SafetyStop(_) => 2,
            FriFault::DrivesNotActive => 3,
            FriFault::MissingJoints => 4,
            FriFault::Stale => 5,
        }
    }

    /// A short name for status lines and logs.
    pub fn as_str(self) -> &'static str {
        match self {
            FriFault::NotCommanding(FriSessionState::Idle) => "session idle",
            FriFault::NotCommanding(FriSessionState::MonitoringWait) => {
                "monitoring (waiting for quality)"
            }
            FriFault::NotCommanding(FriSessionState::MonitoringReady) => {
                "monitoring (no overlay motion)"
            }
            FriFault::NotCommanding(_) => "waiting for commanding",
            FriFault::Quality(FriConnectionQuality::Poor) => "connection quality POOR",
            FriFault::Quality(_) => "connection quality FAIR",
            FriFault::SafetyStop(_) => "safety stop",
            FriFault::DrivesNotActive => "drives not active",
            FriFault::MissingJoints => "no measured joint positions",
            FriFault::Stale => "stale monitoring message",
        }
    }
}

impl std::fmt::Display for FriFault {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.as_str())
    }
}

/// What one monitoring message says about the robot.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Observation {
    /// The controller's sequence counter.
    pub sequence: u32,
    /// Session state.
    pub state: FriSessionState,
    /// Connection quality.
    pub quality: FriConnectionQuality,
    /// Safety state (NORMAL_OPERATION when absent).
    pub safety: SafetyState,
    /// Whether every drive is active (true when the message does not say).
    pub drives_active: bool,
    /// Measured joint positions, rad.
    pub q: JointVector,
    /// Measured joint torques, N·m (zeros when absent).
    pub torque: JointVector,
    /// External joint torques, N·m (zeros when absent).
    pub external_torque: JointVector,
    /// The interpolator's joint setpoint, rad, when the controller sends one.
    pub ipo: Option<JointVector>,
    /// The controller's sample time (send period), s, when it says.
    pub sample_time: Option<f64>,
    /// Tracking performance 0..1 (0 when absent).
    pub tracking: f64,
    /// Replies are due every this many messages (≥ 1).
    pub receive_multiplier: u32,
    /// The measured redundancy value (FRI 2.x: the A3 angle, rad), when sent.
    pub redundancy: Option<f64>,
    /// The controller runs a joint or Cartesian impedance mode (`robot_info.control_mode`):
    /// the measured joints lie off the setpoint by design.
    pub compliant: bool,
    /// The joints the controller reports as last commanded (1.x `commanded_joint_position`).
    pub commanded: Option<JointVector>,
}

impl Observation {
    /// Whether the robot may be commanded now, or why not.
    pub fn commandable(&self) -> Result<(), FriFault> {
        if self.state != FriSessionState::CommandingActive {
            return Err(FriFault::NotCommanding(self.state));
        }
        if (self.quality as i32) < FriConnectionQuality::Good as i32 {
            return Err(FriFault::Quality(self.quality));
        }
        if self.safety != SafetyState::NormalOperation {
            return Err(FriFault::SafetyStop(self.safety));
        }
        if !self.drives_active {
            return Err(FriFault::DrivesNotActive);
        }
        Ok(())
    }
}

fn vector(values: Option<&[f64]>) -> Option<JointVector> {
    values
        .filter(|v| v.len() == FRI_JOINTS)
        .map(selfmotion_kinematics::joint_vector)
}

/// The client's session: its own sequence counter, the last message answered, the reply cadence.
#[derive(Debug, Clone, Default)]
pub struct Session {
    sequence: u32,
    last_received: Option<u32>,
    since_reply: u32,
    lost: u64,
}

impl Session {
    /// A session that has sent nothing.
    pub fn new() -> Self {
        Session::default()
    }

    /// Monitoring messages missing between the ones received (counter gaps), so far.
    pub fn lost(&self) -> u64 {
        self.lost
    }

    /// The client's sequence counter (of the last reply sent).
    pub fn sequence(&self) -> u32 {
        self.sequence
    }

    /// Reads a monitoring message. A message older than (or the same as) the last one is
    /// [`FriFault::Stale`] and must not be answered.
    pub fn observe(&mut self, m: &FriMonitoringMessage) -> Result<Observation, FriFault> {
        let seq = m.header.sequence_counter;
        if let Some(last) = self.last_received {
            // Serial-number arithmetic: counters wrap at 2³².
            let ahead = seq.wrapping_sub(last);
            if ahead == 0 || ahead > u32::MAX / 2 {
                return Err(FriFault::Stale);
            }
            self.lost += u64::from(ahead - 1);
        }
        self.last_received = Some(seq);
        let info = m.connection_info.unwrap_or_default();
        let robot = m.robot_info.as_ref();
        let monitor = m.monitor_data.as_ref();
        let q = vector(monitor.and_then(|d| joints(&d.measured_joint_position)))
            .ok_or(FriFault::MissingJoints)?;
        let zeros = JointVector::zeros();
        Ok(Observation {
            sequence: seq,
            state: FriSessionState::try_from(info.session_state).unwrap_or(FriSessionState::Idle),
            quality: FriConnectionQuality::try_from(info.quality)
                .unwrap_or(FriConnectionQuality::Poor),
            safety: robot
                .and_then(|r| r.safety_state)
                .map_or(SafetyState::NormalOperation, |s| {
                    SafetyState::try_from(s).unwrap_or(SafetyState::SafetyStopLevel0)
                }),
            drives_active: robot.is_none_or(|r| {
                r.drive_state
                    .iter()
                    .all(|d| *d == DriveState::Active as i32)
            }),
            q,
            torque: vector(monitor.and_then(|d| joints(&d.measured_torque))).unwrap_or(zeros),
            external_torque: vector(monitor.and_then(|d| joints(&d.external_torque)))
                .unwrap_or(zeros),
            ipo: vector(m.ipo_data.as_ref().and_then(|i| joints(&i.joint_position))),
            sample_time: info
                .send_period
                .filter(|p| *p > 0)
                .map(|p| f64::from(p) * 1e-3),
            tracking: m
                .ipo_data
                .as_ref()
                .and_then(|i| i.tracking_performance)
                .unwrap_or(0.0),
            receive_multiplier: info.receive_multiplier.unwrap_or(1).max(1),
            redundancy: monitor
                .and_then(|d| d.measured_redundancy_information)
                .map(|r| r.value)
                .filter(|v| v.is_finite()),
            compliant: robot.and_then(|r| r.control_mode).is_some_and(|m| {
                m == ControlMode::JointImpedanceControlmode as i32
                    || m == ControlMode::CartesianImpedanceControlmode as i32
            }),
            commanded: vector(monitor.and_then(|d| joints(&d.commanded_joint_position))),
        })
    }

    /// Fills `out` with the reply to `obs` — nothing in IDLE or between multiplier counts, the
    /// header while monitoring, the IPO echo while waiting for commanding, `command` while
    /// commanding (the IPO echo if there is none) — and returns whether to send it.
    pub fn reply(
        &mut self,
        obs: &Observation,
        command: Option<&JointVector>,
        out: &mut FriCommandMessage,
    ) -> bool {
        if obs.state == FriSessionState::Idle {
            self.since_reply = 0;
            return false;
        }
        self.since_reply += 1;
        if self.since_reply < obs.receive_multiplier {
            return false;
        }
        self.since_reply = 0;
        self.sequence = self.sequence.wrapping_add(1);
        out.header = MessageHeader {
            message_identifier: COMMAND_ID,
            sequence_counter: self.sequence,
            reflected_sequence_counter: obs.sequence,
        };
        let target = match obs.state {
            FriSessionState::CommandingWait => obs.ipo.or(Some(obs.q)),
            FriSessionState::CommandingActive => command.copied().or(obs.ipo).or(Some(obs.q)),
            _ => None,
        };
        match target {
            Some(q) => {
                let data = out
                    .command_data
                    .get_or_insert_with(MessageCommandData::default);
                let values = data.joint_position.get_or_insert_with(JointValues::default);
                values.value.clear();
                values.value.extend_from_slice(&q.as_slice()[..FRI_JOINTS]);
            }
            // Header only (allocates again only when commanding starts, not per cycle).
            None => out.command_data = None,
        }
        true
    }
}
