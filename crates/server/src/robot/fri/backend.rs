//! [`FriBackend`]: the robot behind a KUKA FRI session, over UDP. The robot clocks the loop:
//! [`Backend::advance`] answers the last monitoring message with the command and then waits for
//! the next one (up to the receive timeout), so one control cycle runs per datagram.

use std::net::{IpAddr, SocketAddr, UdpSocket};
use std::time::Duration;

use selfmotion_kinematics::JointVector;

use super::codec::{Framing, decode_monitoring, detect_framing, encode_command, joints};
use super::proto::{FriCommandMessage, FriMonitoringMessage, FriSessionState};
use super::session::{FRI_JOINTS, FriFault, Observation, Session};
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
    /// No monitoring message for this long is a fault, s.
    pub receive_timeout: f64,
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
    /// Whether a state has been read (the velocity estimate needs two).
    started: bool,
    /// When the last monitoring message arrived, and the latency of the last reply (arrival →
    /// sent), s.
    arrived: Option<std::time::Instant>,
    reply_latency: Option<f64>,
    /// The joint positions last sent while commanding (the controller's setpoint since), reset
    /// when the session leaves COMMANDING_ACTIVE.
    sent: Option<JointVector>,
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
        let socket = UdpSocket::bind(link.bind)
            .map_err(|e| BackendError::Model(format!("cannot bind {}: {e}", link.bind)))?;
        socket
            .set_read_timeout(Some(Duration::from_secs_f64(
                link.receive_timeout.max(1e-3),
            )))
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
            arrived: None,
            reply_latency: None,
            sent: None,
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

    /// Answers the last monitoring message: the command while commanding is allowed, the
    /// session's hold reply (IPO echo or header) otherwise.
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
                self.reply_latency = self.arrived.map(|t| t.elapsed().as_secs_f64());
                if obs.state == FriSessionState::CommandingActive {
                    self.sent = self
                        .command_msg
                        .command_data
                        .as_ref()
                        .and_then(|d| joints(&d.joint_position))
                        .map(selfmotion_kinematics::joint_vector);
                }
            }
        }
    }

    /// Waits for the next valid monitoring message and reads it.
    fn receive(&mut self) -> Result<Observation, BackendError> {
        loop {
            let (n, from) = match self.socket.recv_from(&mut self.rx) {
                Ok(r) => r,
                Err(e)
                    if matches!(
                        e.kind(),
                        std::io::ErrorKind::WouldBlock | std::io::ErrorKind::TimedOut
                    ) =>
                {
                    return Err(BackendError::StateTimeout {
                        elapsed: self.link.receive_timeout,
                    });
                }
                Err(e) if e.kind() == std::io::ErrorKind::Interrupted => continue,
                Err(_) => return Err(BackendError::NotConnected),
            };
            if self.link.robot.is_some_and(|ip| ip != from.ip()) {
                continue;
            }
            let datagram = &self.rx[..n];
            let framing = match self.framing.or_else(|| detect_framing(datagram)) {
                Some(f) => f,
                None => continue,
            };
            if decode_monitoring(datagram, framing, &mut self.monitor).is_err() {
                // A corrupt or foreign datagram is dropped without an answer.
                continue;
            }
            match self.session.observe(&self.monitor) {
                Ok(obs) => {
                    self.framing = Some(framing);
                    self.peer = Some(from);
                    self.arrived = Some(std::time::Instant::now());
                    return Ok(obs);
                }
                Err(FriFault::Stale) => continue,
                Err(fault) => return Err(BackendError::Fri(fault)),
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
            Err(e) => {
                // Nothing to answer until the robot speaks again.
                self.last = None;
                return Err(e);
            }
        };
        let dt = obs.sample_time.unwrap_or(0.001);
        for i in 0..FRI_JOINTS {
            self.state.qd[i] = if self.started {
                (obs.q[i] - self.state.q[i]) / dt
            } else {
                0.0
            };
        }
        self.state.q = obs.q;
        self.state.torque = obs.torque;
        self.state.external_torque = obs.external_torque;
        if obs.state != FriSessionState::CommandingActive {
            self.sent = None;
        }
        // What the controller holds: the last command sent while commanding, else its
        // interpolator's setpoint (2.x, commanding states) or the commanded joints (1.x).
        self.state.setpoint = self.sent.or(obs.ipo).or(obs.commanded);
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
        self.started = true;
        self.last = Some(obs);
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
