//! The client's side of an FRI session, pure: what a monitoring message says about the robot,
//! and what to answer (facts §4–5, and what the SDK was seen to do, §8). The controller alone
//! moves the session state; the client answers every `receive_multiplier`-th non-IDLE message,
//! whatever it carries:
//!
//! | session state | reply |
//! |---|---|
//! | IDLE | nothing |
//! | MONITORING_WAIT / READY | the header only |
//! | COMMANDING_WAIT | the IPO joint setpoint, echoed |
//! | COMMANDING_ACTIVE | the shaped joint position command; while not commandable (a safety stop, quality below GOOD, drives off) the last joints sent, never a jump to IPO |
//!
//! Commanding needs connection quality GOOD or better, no safety stop, every drive active and
//! the measured joints; anything else is a [`FriFault`], which the backend reports so the cycle
//! holds (and re-syncs with a fresh clutch when commanding resumes).
//!
//! **Streams.** The controller's counter orders the messages of one *stream*: a duplicate, or a
//! message up to [`REORDER_WINDOW`] behind the newest, is [`FriFault::Stale`] and not answered.
//! Whether a cabinet restarts its counter with each FRI session is not documented, so a new
//! stream starts after a message in IDLE (the session closed), after a silence the backend
//! reports ([`Session::end_stream`]), or with a counter more than the window behind while the
//! controller is not commanding (a new session starts in IDLE or monitoring; an old datagram
//! claiming commanding is stale). The client's own counter starts at 0 and is never reset.

use selfmotion_kinematics::JointVector;

use super::codec::{COMMAND_ID, Framing, joints};
use super::proto::{
    ControlMode, DriveState, FriCommandMessage, FriConnectionQuality, FriMonitoringMessage,
    FriSessionState, JointValues, MessageCommandData, MessageHeader, SafetyState,
};

/// Joints of an LBR.
pub const FRI_JOINTS: usize = 7;

/// How far (in messages) behind the newest a monitoring message may arrive and still count as
/// reordered within the stream (stale) rather than as a restarted controller's new stream.
pub const REORDER_WINDOW: u32 = 64;

/// What was wrong with a datagram that did not decode.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[non_exhaustive]
pub enum Corruption {
    /// Shorter than 2.7's framing.
    Truncated,
    /// Longer than the SDK's buffers.
    TooLong,
    /// 2.7's length prefix does not match the datagram.
    Length,
    /// 2.7's CRC-32 does not match the payload.
    Crc,
    /// The payload is not a protobuf FRI message.
    Undecodable,
}

impl Corruption {
    fn as_str(self) -> &'static str {
        match self {
            Corruption::Truncated => "truncated datagram",
            Corruption::TooLong => "datagram longer than 1500 bytes",
            Corruption::Length => "length prefix does not match the datagram",
            Corruption::Crc => "CRC-32 mismatch",
            Corruption::Undecodable => "not an FRI message",
        }
    }
}

/// The framing's name as a Sunrise.FRI version.
fn version(f: Framing) -> &'static str {
    match f {
        Framing::Bare => "1.x",
        Framing::Framed => "2.7",
    }
}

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
    /// Only old (or repeated) monitoring messages arrived within the receive timeout: none was
    /// answered.
    Stale,
    /// No datagram at all from the controller within the receive timeout.
    Silent {
        /// The receive timeout, ms.
        ms: u32,
    },
    /// Only datagrams from another host than the configured robot address arrived.
    ForeignSender(std::net::IpAddr),
    /// Only datagrams in another framing than the configured version arrived.
    Framing {
        /// The framing the datagrams carry.
        received: Framing,
        /// The framing configured (`[fri] version`).
        configured: Framing,
    },
    /// Only datagrams that did not decode arrived.
    Corrupt(Corruption),
    /// Only messages with another identifier than a monitoring message's arrived.
    Identifier(u32),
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
            FriFault::Silent { .. } => 6,
            FriFault::ForeignSender(_) => 7,
            FriFault::Framing { .. } => 8,
            FriFault::Corrupt(_) => 9,
            FriFault::Identifier(_) => 10,
        }
    }

    /// Whether the controller is heard at all (a message arrived and was understood): the
    /// faults of the session, not of the link.
    pub fn heard(self) -> bool {
        self.code() <= 4
    }

    /// A short name for status lines and logs ([`Display`](std::fmt::Display) adds the details).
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
            FriFault::Stale => "stale monitoring messages only",
            FriFault::Silent { .. } => "no monitoring message from the KUKA controller",
            FriFault::ForeignSender(_) => "datagrams from another host than the robot",
            FriFault::Framing { .. } => "datagrams in another FRI framing",
            FriFault::Corrupt(c) => c.as_str(),
            FriFault::Identifier(_) => "not a monitoring message",
        }
    }
}

impl std::fmt::Display for FriFault {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match *self {
            FriFault::Silent { ms } => {
                write!(
                    f,
                    "no monitoring message from the KUKA controller in {ms} ms"
                )
            }
            FriFault::ForeignSender(ip) => {
                write!(
                    f,
                    "sender {ip} not the robot address (`[fri] robot_address`)"
                )
            }
            FriFault::Framing {
                received,
                configured,
            } => write!(
                f,
                "framing {} received, {} configured (`[fri] version`)",
                version(received),
                version(configured)
            ),
            FriFault::Corrupt(c) => write!(f, "unusable datagrams only: {}", c.as_str()),
            FriFault::Identifier(id) => write!(
                f,
                "message identifier {id:#x} received, a monitoring message is {:#x}",
                super::codec::MONITORING_ID
            ),
            FriFault::Stale => f.write_str(
                "stale monitoring messages only (a counter repeated or behind the newest)",
            ),
            other => f.write_str(other.as_str()),
        }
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
    /// Measured joint positions, rad (`None` when the message carries none, or not seven).
    pub q: Option<JointVector>,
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
    /// This message starts a new stream (the first one, or after a closed session, a silence or
    /// a restarted counter): the velocity estimate starts again.
    pub new_stream: bool,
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
        if self.q.is_none() {
            return Err(FriFault::MissingJoints);
        }
        Ok(())
    }
}

fn vector(values: Option<&[f64]>) -> Option<JointVector> {
    values
        .filter(|v| v.len() == FRI_JOINTS)
        .map(selfmotion_kinematics::joint_vector)
}

/// The client's session: its own sequence counter, the stream of monitoring messages it reads,
/// the reply cadence and the joints last sent.
#[derive(Debug, Clone, Default)]
pub struct Session {
    /// The counter the next reply carries (replies sent so far, modulo 2³²).
    sequence: u32,
    /// The newest monitoring counter of the current stream (`None`: the next message starts one).
    last_received: Option<u32>,
    since_reply: u32,
    lost: u64,
    streams: u64,
    /// The joints last sent while commanding (COMMANDING_WAIT's echo, then the commands).
    sent: Option<JointVector>,
}

fn commanding(state: FriSessionState) -> bool {
    matches!(
        state,
        FriSessionState::CommandingWait | FriSessionState::CommandingActive
    )
}

impl Session {
    /// A session that has sent nothing.
    pub fn new() -> Self {
        Session::default()
    }

    /// Monitoring messages missing between the ones received (counter gaps within a stream), so
    /// far.
    pub fn lost(&self) -> u64 {
        self.lost
    }

    /// Streams of monitoring messages started so far (1 after the first message; one more for
    /// every closed session, silence or restarted counter).
    pub fn streams(&self) -> u64 {
        self.streams
    }

    /// The sequence counter the next reply carries: 0 for the first (the SDK's post-increment),
    /// then +1 per reply sent, wrapping at 2³², never reset.
    pub fn sequence(&self) -> u32 {
        self.sequence
    }

    /// The joints last sent while commanding (the echo in COMMANDING_WAIT, the commands in
    /// COMMANDING_ACTIVE): the controller's setpoint since; `None` outside commanding.
    pub fn last_sent(&self) -> Option<JointVector> {
        self.sent
    }

    /// The controller went silent for longer than the receive timeout: the next monitoring
    /// message starts a new stream, whatever its counter.
    pub fn end_stream(&mut self) {
        self.last_received = None;
        self.since_reply = 0;
        self.sent = None;
    }

    /// Reads a monitoring message. A duplicate, or one up to [`REORDER_WINDOW`] behind the
    /// newest of the stream, is [`FriFault::Stale`] and must not be answered; a message
    /// without measured joints is read (and answered) all the same, with `q` `None`.
    pub fn observe(&mut self, m: &FriMonitoringMessage) -> Result<Observation, FriFault> {
        let seq = m.header.sequence_counter;
        let info = m.connection_info.unwrap_or_default();
        let state = FriSessionState::try_from(info.session_state).unwrap_or(FriSessionState::Idle);
        let mut new_stream = self.last_received.is_none();
        if let Some(last) = self.last_received {
            // Serial-number arithmetic: counters wrap at 2³².
            let ahead = seq.wrapping_sub(last);
            if ahead == 0 {
                return Err(FriFault::Stale);
            }
            if ahead > u32::MAX / 2 {
                let behind = last.wrapping_sub(seq);
                if behind <= REORDER_WINDOW || commanding(state) {
                    return Err(FriFault::Stale);
                }
                // A restarted controller: its counter began again.
                new_stream = true;
            } else {
                self.lost += u64::from(ahead - 1);
            }
        }
        if new_stream {
            self.streams += 1;
            self.since_reply = 0;
            self.sent = None;
        }
        // A closed session ends the stream: the next session may count from anywhere.
        self.last_received = (state != FriSessionState::Idle).then_some(seq);
        let robot = m.robot_info.as_ref();
        let monitor = m.monitor_data.as_ref();
        let zeros = JointVector::zeros();
        Ok(Observation {
            sequence: seq,
            state,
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
            q: vector(monitor.and_then(|d| joints(&d.measured_joint_position))),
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
            new_stream,
        })
    }

    /// Fills `out` with the reply to `obs` and returns whether to send it: nothing in IDLE or
    /// between multiplier counts; the header while monitoring; the IPO echo in
    /// COMMANDING_WAIT; in COMMANDING_ACTIVE `command` when the robot is commandable, else the
    /// joints last sent (the hold), never a jump to IPO mid-motion. A state with no joints to
    /// send gets the header.
    pub fn reply(
        &mut self,
        obs: &Observation,
        command: Option<&JointVector>,
        out: &mut FriCommandMessage,
    ) -> bool {
        if obs.state == FriSessionState::Idle {
            self.since_reply = 0;
            self.sent = None;
            return false;
        }
        self.since_reply += 1;
        if self.since_reply < obs.receive_multiplier {
            return false;
        }
        self.since_reply = 0;
        out.header = MessageHeader {
            message_identifier: COMMAND_ID,
            sequence_counter: self.sequence,
            reflected_sequence_counter: obs.sequence,
        };
        self.sequence = self.sequence.wrapping_add(1);
        let target = match obs.state {
            FriSessionState::CommandingWait => obs.ipo.or(self.sent).or(obs.q),
            FriSessionState::CommandingActive => command
                .filter(|_| obs.commandable().is_ok())
                .copied()
                .or(self.sent)
                .or(obs.ipo)
                .or(obs.q),
            _ => None,
        };
        self.sent = target;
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
