//! [`FriBackend`]: the robot behind a KUKA FRI session, over UDP. The robot clocks the loop:
//! [`Backend::advance`] answers the last monitoring message with the command and then waits for
//! the next valid one, so one control cycle runs per monitoring message.
//!
//! The receive timeout runs from the last *valid* message: datagrams that are filtered (another
//! sender), in another framing, corrupt, of another identifier or stale never count as the robot
//! being alive. When the timeout passes, `advance` fails with a [`FriFault`] that names what
//! arrived (or [`FriFault::Silent`]), the stream ends (the next message may start a new session's
//! counter), and from then on every call waits at most one loop period, so the cycle keeps
//! publishing its held state at the loop's rate while the robot is silent or unintelligible.

use std::net::{IpAddr, SocketAddr, UdpSocket};
use std::time::{Duration, Instant};

use selfmotion_kinematics::JointVector;

use super::codec::{CodecError, Framing, decode_monitoring, detect_framing, encode_command};
use super::proto::{FriCommandMessage, FriMonitoringMessage, FriSessionState};
use super::session::{Corruption, FRI_JOINTS, FriFault, Observation, Session};
use crate::core::MeasuredState;
use crate::robot::{Backend, BackendError, check_command};

/// Where the client listens and whom it accepts.
#[derive(Debug, Clone, PartialEq)]
pub struct FriLink {
    /// Local address to bind (the robot app's port, 30200 by default).
    pub bind: SocketAddr,
    /// Accept datagrams only from this address (`None`: any sender).
    pub robot: Option<IpAddr>,
    /// The framing, or `None` to take it from the first valid datagram.
    pub framing: Option<Framing>,
    /// No valid monitoring message for this long is a fault, s.
    pub receive_timeout: f64,
    /// Once the robot has timed out, a cycle runs (holding, with the fault) at least every this
    /// many seconds: the loop's period.
    pub silent_period: f64,
}

/// Sleeps until `socket` has a datagram or `timeout` passes (ppoll: nanosecond timeouts, where
/// socket timeouts tick in jiffies, 4 ms on many kernels).
pub(crate) fn wait_readable(socket: &UdpSocket, timeout: Duration) {
    use std::os::fd::AsRawFd;
    let mut fd = libc::pollfd {
        fd: socket.as_raw_fd(),
        events: libc::POLLIN,
        revents: 0,
    };
    let ts = libc::timespec {
        tv_sec: timeout.as_secs() as libc::time_t,
        tv_nsec: timeout.subsec_nanos() as libc::c_long,
    };
    // SAFETY: one valid pollfd, a valid timespec, no signal mask.
    unsafe {
        libc::ppoll(&mut fd, 1, &ts, std::ptr::null());
    }
}

/// The fault a datagram that did not decode as `framing` stands for.
fn corruption(e: &CodecError) -> FriFault {
    match *e {
        CodecError::TooShort(_) => FriFault::Corrupt(Corruption::Truncated),
        CodecError::TooLong(_) => FriFault::Corrupt(Corruption::TooLong),
        CodecError::LengthMismatch { .. } => FriFault::Corrupt(Corruption::Length),
        CodecError::CrcMismatch { .. } => FriFault::Corrupt(Corruption::Crc),
        CodecError::WrongIdentifier { got, .. } => FriFault::Identifier(got),
        _ => FriFault::Corrupt(Corruption::Undecodable),
    }
}

/// The FRI robot.
pub struct FriBackend {
    socket: UdpSocket,
    link: FriLink,
    framing: Option<Framing>,
    peer: Option<SocketAddr>,
    session: Session,
    rx: [u8; 2048],
    tx: [u8; 2048],
    monitor: FriMonitoringMessage,
    command_msg: FriCommandMessage,
    last: Option<Observation>,
    state: MeasuredState,
    command: JointVector,
    /// Whether a state of this stream has been read (the velocity estimate needs two).
    started: bool,
    /// When the last valid monitoring message arrived (the socket's binding before the first),
    /// and the latency of the last reply (arrival → sent), s.
    arrived: Instant,
    reply_latency: Option<f64>,
    /// The receive timeout has passed since the last valid message.
    timed_out: bool,
    /// The last unusable datagram since the last valid message: why, and when.
    rejected: Option<(FriFault, Instant)>,
}

impl std::fmt::Debug for FriBackend {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("FriBackend")
            .field("bind", &self.link.bind)
            .field("peer", &self.peer)
            .field("framing", &self.framing)
            .finish_non_exhaustive()
    }
}

impl FriBackend {
    /// Binds the client's socket; `initial` is the state reported until the robot speaks.
    pub fn bind(link: FriLink, initial: MeasuredState) -> Result<Self, BackendError> {
        let positive = |t: f64| t.is_finite() && t > 0.0;
        if !positive(link.receive_timeout) || !positive(link.silent_period) {
            return Err(BackendError::Model(
                "the FRI receive timeout and silent period must be positive".into(),
            ));
        }
        let socket = UdpSocket::bind(link.bind)
            .map_err(|e| BackendError::Model(format!("cannot bind {}: {e}", link.bind)))?;
        // Non-blocking, waited on with ppoll until the cycle's deadline.
        socket
            .set_nonblocking(true)
            .map_err(|e| BackendError::Model(e.to_string()))?;
        Ok(FriBackend {
            socket,
            framing: link.framing,
            link,
            peer: None,
            session: Session::new(),
            rx: [0; 2048],
            tx: [0; 2048],
            monitor: FriMonitoringMessage::default(),
            command_msg: FriCommandMessage::default(),
            last: None,
            command: initial.q,
            state: initial,
            started: false,
            arrived: Instant::now(),
            reply_latency: None,
            timed_out: false,
            rejected: None,
        })
    }

    /// The local address the client listens on.
    pub fn local_addr(&self) -> Option<SocketAddr> {
        self.socket.local_addr().ok()
    }

    /// The last monitoring message's reading of the robot, if any.
    pub fn observation(&self) -> Option<&Observation> {
        self.last.as_ref()
    }

    /// Monitoring messages lost so far (counter gaps).
    pub fn lost(&self) -> u64 {
        self.session.lost()
    }

    /// Streams of monitoring messages so far (a restarted robot application starts another).
    pub fn streams(&self) -> u64 {
        self.session.streams()
    }

    /// Answers the last monitoring message: the command while commanding is allowed, the
    /// session's hold reply (IPO echo, the last joints sent, or the header) otherwise.
    fn answer(&mut self) {
        let (Some(obs), Some(peer), Some(framing)) = (self.last, self.peer, self.framing) else {
            return;
        };
        let command = obs.commandable().is_ok().then_some(&self.command);
        if !self.session.reply(&obs, command, &mut self.command_msg) {
            return;
        }
        if let Ok(n) = encode_command(&self.command_msg, framing, &mut self.tx) {
            if self.socket.send_to(&self.tx[..n], peer).is_ok() {
                self.reply_latency = Some(self.arrived.elapsed().as_secs_f64());
            }
        }
    }

    /// Decodes a datagram from an accepted sender: its framing, or why it is unusable.
    fn decode(&mut self, n: usize) -> Result<Framing, FriFault> {
        let datagram = &self.rx[..n];
        let Some(framing) = self.framing.or_else(|| detect_framing(datagram)) else {
            return Err(FriFault::Corrupt(Corruption::Undecodable));
        };
        match decode_monitoring(datagram, framing, &mut self.monitor) {
            Ok(()) => Ok(framing),
            Err(e) => {
                // Say so when the datagram is a good message in the other framing.
                let other = detect_framing(datagram).filter(|f| *f != framing);
                match other {
                    Some(received)
                        if decode_monitoring(datagram, received, &mut self.monitor).is_ok() =>
                    {
                        Err(FriFault::Framing {
                            received,
                            configured: framing,
                        })
                    }
                    _ => Err(corruption(&e)),
                }
            }
        }
    }

    /// The fault of a robot not heard within the receive timeout: what arrived lately, if
    /// anything did.
    fn silence(&self, now: Instant) -> FriFault {
        let timeout = Duration::from_secs_f64(self.link.receive_timeout);
        match self.rejected {
            Some((fault, at)) if now.duration_since(at) <= timeout => fault,
            _ => FriFault::Silent {
                ms: (self.link.receive_timeout * 1e3).round() as u32,
            },
        }
    }

    /// Waits for the next valid monitoring message and reads it: until the receive timeout
    /// after the last valid one, or — once that has passed — for one loop period.
    fn receive(&mut self) -> Result<Observation, FriFault> {
        let now = Instant::now();
        let deadline = if self.timed_out {
            now + Duration::from_secs_f64(self.link.silent_period)
        } else {
            self.arrived + Duration::from_secs_f64(self.link.receive_timeout)
        };
        loop {
            let (n, from) = match self.socket.recv_from(&mut self.rx) {
                Ok(r) => r,
                Err(e) if e.kind() == std::io::ErrorKind::Interrupted => continue,
                // Nothing (yet), or a socket error (consumed by the call): wait for more.
                Err(_) => {
                    let now = Instant::now();
                    if now >= deadline {
                        self.timed_out = true;
                        let fault = self.silence(now);
                        // A silence ends the stream (a restarted robot app may count from
                        // anywhere); a robot repeating old counters is still the same stream.
                        if fault != FriFault::Stale {
                            self.session.end_stream();
                        }
                        return Err(fault);
                    }
                    wait_readable(&self.socket, deadline - now);
                    continue;
                }
            };
            let verdict = match self.link.robot {
                Some(ip) if ip != from.ip() => Err(FriFault::ForeignSender(from.ip())),
                _ => self
                    .decode(n)
                    .and_then(|framing| self.session.observe(&self.monitor).map(|o| (o, framing))),
            };
            match verdict {
                Ok((obs, framing)) => {
                    self.framing = Some(framing);
                    self.peer = Some(from);
                    self.arrived = Instant::now();
                    self.timed_out = false;
                    self.rejected = None;
                    return Ok(obs);
                }
                // Dropped without an answer; remembered to name the fault if nothing better comes.
                Err(fault) => self.rejected = Some((fault, Instant::now())),
            }
        }
    }
}

impl Backend for FriBackend {
    fn dof(&self) -> usize {
        FRI_JOINTS
    }

    fn state(&self) -> MeasuredState {
        self.state
    }

    fn command(&mut self, q: &JointVector) -> Result<(), BackendError> {
        check_command(q, FRI_JOINTS)?;
        self.command = *q;
        Ok(())
    }

    fn advance(&mut self, _dt: f64) -> Result<MeasuredState, BackendError> {
        self.answer();
        let obs = match self.receive() {
            Ok(obs) => obs,
            Err(fault) => {
                // Nothing to answer until the robot speaks again.
                self.last = None;
                return Err(BackendError::Fri(fault));
            }
        };
        self.last = Some(obs);
        if obs.new_stream {
            self.started = false;
        }
        let dt = obs.sample_time.unwrap_or(0.001);
        if let Some(q) = obs.q {
            for i in 0..FRI_JOINTS {
                self.state.qd[i] = if self.started {
                    (q[i] - self.state.q[i]) / dt
                } else {
                    0.0
                };
            }
            self.state.q = q;
            self.started = true;
        }
        self.state.torque = obs.torque;
        self.state.external_torque = obs.external_torque;
        // What the controller holds: the last joints sent while commanding, else its
        // interpolator's setpoint (2.x, commanding states) or the commanded joints (1.x).
        let commanding = matches!(
            obs.state,
            FriSessionState::CommandingWait | FriSessionState::CommandingActive
        );
        self.state.setpoint = self
            .session
            .last_sent()
            .filter(|_| commanding)
            .or(obs.ipo)
            .or(obs.commanded);
        self.state.report = Some(crate::core::RobotReport {
            session: obs.state as u8,
            quality: obs.quality as u8,
            safety: obs.safety as u8,
            drives_active: obs.drives_active,
            tracking: obs.tracking,
            redundancy: obs.redundancy,
        });
        self.state.compliant = obs.compliant;
        self.state.t += dt;
        obs.commandable().map_err(BackendError::Fri)?;
        Ok(self.state)
    }

    fn clocked(&self) -> bool {
        true
    }

    fn reply_latency(&self) -> Option<f64> {
        self.reply_latency
    }
}
