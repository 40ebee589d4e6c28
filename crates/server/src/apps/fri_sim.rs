//! `selfmotion fri-sim`: a simulated KUKA controller — the robot side of FRI over UDP, for
//! rehearsing `serve --backend fri` before the robot, and for the tests.
//!
//! Every send period it sends a monitoring message to the client, from its own port (30200 by
//! default, as a cabinet does: an SDK client given the robot's host `connect()`s to that port),
//! and reads the client's replies. It runs the robot application's session state machine — the
//! session opens in MONITORING_WAIT, then MONITORING_READY → COMMANDING_WAIT →
//! COMMANDING_ACTIVE, and IDLE only when the app closes the session (`close_after`) — and judges connection quality from the replies with the
//! model of the facts file (§4: the share r of the last 100 expected replies that arrived before
//! the next send — EXCELLENT r ≥ 0.99 and mean round trip ≤ T/2, GOOD r ≥ 0.95, FAIR r ≥ 0.8,
//! else POOR; this model is ours, KUKA's thresholds are unknown). Below GOOD, READY falls back to
//! WAIT and an overlay motion aborts to READY. In COMMANDING_WAIT it waits for an exact echo of
//! its interpolator setpoint. The overlay runs on a `positionHold`: the interpolator setpoint
//! (IPO) stays at the hold pose while commanding, so a client may command IPO + offset (the
//! SDK's examples do). In COMMANDING_ACTIVE it applies the client's joint positions to a
//! kinematic or rapier arm — after its own checks against the previous applied command, as a
//! cabinet does: a step beyond the velocity limits, a target outside the limits or a non-finite
//! value aborts the motion (the command is not applied; the arm holds the last applied one,
//! which is the next overlay's hold pose). In FRI 1.x framing the monitoring message carries
//! the last commanded joints (`commanded_joint_position`), as a 1.x cabinet does. Packet loss, latency and jitter can be injected; an E-stop window can be
//! scheduled.

use std::net::{SocketAddr, UdpSocket};
use std::time::{Duration, Instant};

use selfmotion_kinematics::{Chain, JointVector, joint_vector};
use thiserror::Error;

use super::build::simulated_backend;
use crate::config::ServerConfig;
use crate::robot::BackendError;
use crate::robot::fri::proto::{
    ClientCommandMode, ConnectionInfo, ControlMode, DriveState, FriCommandMessage,
    FriConnectionQuality, FriMonitoringMessage, FriSessionState, JointValues, MessageHeader,
    MessageIpoData, MessageMonitorData, OperationMode, OverlayType, RobotInfo, SafetyState,
    TimeStamp,
};
use crate::robot::fri::{Framing, MONITORING_ID, decode_command, encode_monitoring, joints};

/// How the simulated controller behaves.
#[derive(Debug, Clone, PartialEq)]
pub struct FriSimOptions {
    /// The client's address (where `serve --backend fri` listens).
    pub client: SocketAddr,
    /// The controller's own address, which it sends from (the command line's default
    /// 127.0.0.1:30200).
    pub bind: SocketAddr,
    /// Send period, ms (1–10).
    pub period_ms: u32,
    /// Framing: bare (FRI 1.x, 2.5) or framed (2.7).
    pub framing: Framing,
    /// Probability that a datagram (either way) is lost, 0..1.
    pub loss: f64,
    /// Apply the loss only from `.0` s for `.1` s (default: all the time).
    pub loss_window: Option<(f64, f64)>,
    /// Added latency of the client's replies, ms.
    pub latency_ms: f64,
    /// Uniform jitter on top of the latency, ± ms.
    pub jitter_ms: f64,
    /// A reply later than this counts as late for the quality, ms (default: the send period;
    /// KUKA's own threshold is not published).
    pub late_after_ms: Option<f64>,
    /// An E-stop (safety stop 0) from this time on, s.
    pub estop_at: Option<f64>,
    /// How long the E-stop lasts, s.
    pub estop_for: f64,
    /// The robot app closes the FRI session (IDLE) this long after the start, s.
    pub close_after: Option<f64>,
    /// Stop after this long (default: until SIGINT/SIGTERM).
    pub duration: Option<Duration>,
    /// Random seed for loss and jitter.
    pub seed: u64,
}

/// Why the simulated controller could not run.
#[derive(Debug, Error)]
#[non_exhaustive]
pub enum FriSimError {
    /// Bad configuration or options.
    #[error("{0}")]
    Invalid(String),
    /// The arm could not be built.
    #[error(transparent)]
    Backend(#[from] BackendError),
    /// The socket failed.
    #[error("UDP: {0}")]
    Io(#[from] std::io::Error),
}

/// What the simulated controller saw.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct FriSimSummary {
    /// Monitoring messages sent.
    pub sent: u64,
    /// Replies received in time.
    pub replies: u64,
    /// Commands refused by the controller's checks (each aborted the motion).
    pub rejected: u64,
    /// Times the session entered COMMANDING_ACTIVE.
    pub activations: u64,
    /// The counter of the first monitoring message the client answered (the counter starts at
    /// 0), if it answered any.
    pub first_answered: Option<u32>,
    /// The session state at the end.
    pub final_state: String,
}

impl std::fmt::Display for FriSimSummary {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "fri-sim: sent {} monitoring messages, {} replies in time, {} commands rejected, {} activations, first answered {}, final state {}",
            self.sent,
            self.replies,
            self.rejected,
            self.activations,
            self.first_answered
                .map_or_else(|| "none".to_owned(), |s| format!("#{s}")),
            self.final_state
        )
    }
}

fn quality_of(window: &[(bool, f64)], period: f64) -> FriConnectionQuality {
    if window.is_empty() {
        return FriConnectionQuality::Poor;
    }
    let on_time = window.iter().filter(|(ok, _)| *ok).count();
    let r = on_time as f64 / window.len() as f64;
    let mean_rtt = window
        .iter()
        .filter(|(ok, _)| *ok)
        .map(|(_, rtt)| rtt)
        .sum::<f64>()
        / on_time.max(1) as f64;
    if r >= 0.99 && mean_rtt <= period / 2.0 {
        FriConnectionQuality::Excellent
    } else if r >= 0.95 {
        FriConnectionQuality::Good
    } else if r >= 0.8 {
        FriConnectionQuality::Fair
    } else {
        FriConnectionQuality::Poor
    }
}

/// Runs the simulated controller with the arm `config` describes (`backend` kinematic or
/// rapier, start pose) until SIGINT/SIGTERM or `options.duration`.
pub fn fri_sim(
    config: &ServerConfig,
    options: &FriSimOptions,
) -> Result<FriSimSummary, FriSimError> {
    if !(1..=10).contains(&options.period_ms) {
        return Err(FriSimError::Invalid(
            "the send period must be 1..10 ms".into(),
        ));
    }
    if !(options.loss.is_finite() && (0.0..=1.0).contains(&options.loss)) {
        return Err(FriSimError::Invalid("loss must lie in 0..1".into()));
    }
    if options
        .late_after_ms
        .is_some_and(|ms| !(ms.is_finite() && ms > 0.0))
    {
        return Err(FriSimError::Invalid(
            "late-after must be a positive time".into(),
        ));
    }
    if options
        .close_after
        .is_some_and(|t| !(t.is_finite() && t >= 0.0))
    {
        return Err(FriSimError::Invalid(
            "close-after must be a non-negative time".into(),
        ));
    }
    if !(options.latency_ms >= 0.0 && options.jitter_ms >= 0.0) {
        return Err(FriSimError::Invalid(
            "latency and jitter must be non-negative".into(),
        ));
    }
    let chain: Chain = config
        .chain()
        .map_err(|e| FriSimError::Invalid(e.to_string()))?;
    if chain.dof() != 7 {
        return Err(FriSimError::Invalid("FRI drives a 7-joint LBR".into()));
    }
    let q0 = config
        .q_start(&chain)
        .map_err(|e| FriSimError::Invalid(e.to_string()))?;
    let period = f64::from(options.period_ms) * 1e-3;
    let late_after = options.late_after_ms.map_or(period, |ms| ms * 1e-3);
    // An unanswered message counts as missed once no reply to it could still be on time.
    let expire_after = (2.0 * period).max(late_after);
    let mut sim_config = config.clone();
    sim_config.loop_.rate_hz = 1.0 / period;
    let mut arm = simulated_backend(&sim_config, &chain, &q0)?.ok_or_else(|| {
        FriSimError::Invalid("fri-sim simulates the arm: rapier or kinematic".into())
    })?;
    // A biased reading: what the controller reports is off the arm's true joints.
    let offset = config
        .simulation
        .reading_offset(7)
        .map_err(|e| FriSimError::Invalid(e.to_string()))?;
    let socket = UdpSocket::bind(options.bind).map_err(|e| {
        FriSimError::Invalid(format!(
            "cannot bind {} (the controller's own port; another process may use it — pick one with --port): {e}",
            options.bind
        ))
    })?;
    // Non-blocking, waited on with ppoll: socket timeouts tick in jiffies (4 ms on many
    // kernels), far coarser than a period.
    socket.set_nonblocking(true)?;
    // The signal handling is installed by the command line, before anything else.
    let mut rng = fastrand::Rng::with_seed(options.seed);
    let check = super::build::ControllerCheck::of(&chain);

    let mut summary = FriSimSummary::default();
    // A robot app's session is open (MONITORING_WAIT) before the client's first reply matters.
    let mut state = FriSessionState::MonitoringWait;
    let mut since_state = 0.0f64;
    // The counter of the message being sent: the first is 0.
    let mut seq = u32::MAX;
    let mut last_client_seq = 0u32;
    // Sent messages waiting for their reply: (sequence, sent at).
    let mut outstanding: Vec<(u32, Instant)> = Vec::with_capacity(16);
    let mut window: Vec<(bool, f64)> = Vec::with_capacity(100);
    // The interpolator setpoint: the hold pose of the overlay's positionHold (it stays there
    // while commanding), and the joints the arm is commanded to (the client's, while commanding).
    let mut ipo: JointVector = arm.state().q;
    let mut setpoint: JointVector = ipo;
    let mut rx = [0u8; 2048];
    let mut tx = [0u8; 2048];
    let mut command = FriCommandMessage::default();
    let mut latest_command: Option<JointVector> = None;
    // Periods since a command was last applied: a late or lost reply lets the next one step
    // that many periods' worth (the controller interpolates across a missed cycle).
    let mut since_applied = 1u32;
    let start = Instant::now();
    let mut next = start;
    let lossy = |t: f64| {
        options
            .loss_window
            .is_none_or(|(at, length)| t >= at && t < at + length)
    };
    loop {
        let t = start.elapsed().as_secs_f64();
        let loss = if lossy(t) { options.loss } else { 0.0 };
        if super::signals::stop_requested()
            || options.duration.is_some_and(|d| start.elapsed() >= d)
        {
            break;
        }
        let now = Instant::now();
        // Messages never answered count as missed.
        outstanding.retain(|(s, sent_at)| {
            let expired = now.duration_since(*sent_at).as_secs_f64() > expire_after && *s != seq;
            if expired {
                if window.len() == 100 {
                    window.remove(0);
                }
                window.push((false, 2.0 * period));
            }
            !expired
        });
        let quality = quality_of(&window, period);
        let estop = options
            .estop_at
            .is_some_and(|at| t >= at && t < at + options.estop_for);
        let good = quality as i32 >= FriConnectionQuality::Good as i32 && window.len() >= 20;

        // The controller's session state machine.
        since_state += period;
        let before = state;
        let closed = options.close_after.is_some_and(|at| t >= at);
        state = match state {
            _ if closed => FriSessionState::Idle,
            FriSessionState::MonitoringWait if good => FriSessionState::MonitoringReady,
            FriSessionState::MonitoringReady if !good => FriSessionState::MonitoringWait,
            FriSessionState::MonitoringReady if since_state >= 0.1 && !estop => {
                FriSessionState::CommandingWait
            }
            FriSessionState::CommandingWait | FriSessionState::CommandingActive
                if !good || estop =>
            {
                FriSessionState::MonitoringReady
            }
            FriSessionState::CommandingWait
                if latest_command.is_some_and(|c| (c - ipo).amax() < 1e-9) =>
            {
                summary.activations += 1;
                FriSessionState::CommandingActive
            }
            s => s,
        };
        if state != before {
            since_state = 0.0;
        }
        // In ACTIVE: the client's command, after the controller's own checks.
        if state == FriSessionState::CommandingActive {
            if let Some(c) = latest_command.take() {
                if check.refuses(&setpoint, &c, period * f64::from(since_applied)) {
                    summary.rejected += 1;
                    eprintln!(
                        "fri-sim: t={t:.3}s command rejected (a step beyond the velocity limits, a joint outside its limits or not a number): motion aborted"
                    );
                    state = FriSessionState::MonitoringReady;
                    since_state = 0.0;
                } else {
                    setpoint = c;
                    since_applied = 0;
                }
            }
            since_applied = since_applied.saturating_add(1);
        } else if estop {
            // Stopped by the safety controller: the setpoint is wherever the arm came to rest.
            setpoint = arm.state().q;
        }
        if state != FriSessionState::CommandingActive {
            // The overlay ended (or never ran): the robot holds where it was commanded, which
            // is the next overlay's hold pose.
            ipo = setpoint;
            since_applied = 1;
        }
        // Outside commanding the controller holds its setpoint (a compliant arm yields around
        // it; the setpoint does not follow the sag).
        if !estop {
            arm.command(&setpoint)?;
        }
        let measured = arm.advance(period)?;

        // The monitoring message, through the network.
        seq = seq.wrapping_add(1);
        let stamp = std::time::SystemTime::now()
            .duration_since(std::time::UNIX_EPOCH)
            .unwrap_or_default();
        let commanding = matches!(
            state,
            FriSessionState::CommandingWait | FriSessionState::CommandingActive
        );
        let message = FriMonitoringMessage {
            header: MessageHeader {
                message_identifier: MONITORING_ID,
                sequence_counter: seq,
                reflected_sequence_counter: last_client_seq,
            },
            robot_info: Some(RobotInfo {
                number_of_joints: Some(7),
                safety_state: Some(if estop {
                    SafetyState::SafetyStopLevel0 as i32
                } else {
                    SafetyState::NormalOperation as i32
                }),
                drive_state: vec![DriveState::Active as i32; 7],
                operation_mode: Some(OperationMode::AutomaticMode as i32),
                control_mode: Some(if config.simulation.compliant {
                    ControlMode::JointImpedanceControlmode as i32
                } else {
                    ControlMode::PositionControlmode as i32
                }),
            }),
            monitor_data: Some(MessageMonitorData {
                measured_joint_position: Some(JointValues {
                    value: (measured.q + offset).as_slice()[..7].to_vec(),
                }),
                measured_torque: Some(JointValues {
                    value: vec![0.0; 7],
                }),
                external_torque: Some(JointValues {
                    value: vec![0.0; 7],
                }),
                // 1.x cabinets report the last commanded joints (2.x dropped the field).
                commanded_joint_position: (options.framing == Framing::Bare).then(|| JointValues {
                    value: setpoint.as_slice()[..7].to_vec(),
                }),
                timestamp: Some(TimeStamp {
                    sec: stamp.as_secs() as u32,
                    nanosec: stamp.subsec_nanos(),
                }),
                ..Default::default()
            }),
            connection_info: Some(ConnectionInfo {
                session_state: state as i32,
                quality: quality as i32,
                send_period: Some(options.period_ms),
                receive_multiplier: Some(1),
            }),
            ipo_data: Some(MessageIpoData {
                joint_position: commanding.then(|| JointValues {
                    value: ipo.as_slice()[..7].to_vec(),
                }),
                client_command_mode: Some(ClientCommandMode::JointPosition as i32),
                overlay_type: Some(if commanding {
                    OverlayType::Joint as i32
                } else {
                    OverlayType::NoOverlay as i32
                }),
                tracking_performance: Some(if state == FriSessionState::CommandingActive {
                    1.0
                } else {
                    0.0
                }),
                ..Default::default()
            }),
            ..Default::default()
        };
        let n = encode_monitoring(&message, options.framing, &mut tx)
            .map_err(|e| FriSimError::Invalid(e.to_string()))?;
        if rng.f64() >= loss {
            let _ = socket.send_to(&tx[..n], options.client);
        }
        summary.sent += 1;
        if state != FriSessionState::Idle {
            outstanding.push((seq, Instant::now()));
        }
        next += Duration::from_secs_f64(period);
        if next < Instant::now() {
            next = Instant::now();
        }
        // Until the next send: the client's replies, through the network (loss, latency), each
        // judged on time (the reply to this message, within the period) or late.
        loop {
            let now = Instant::now();
            if now >= next {
                break;
            }
            let n = match socket.recv_from(&mut rx) {
                Ok((n, _)) => n,
                Err(e)
                    if matches!(
                        e.kind(),
                        std::io::ErrorKind::WouldBlock
                            | std::io::ErrorKind::TimedOut
                            | std::io::ErrorKind::Interrupted
                    ) =>
                {
                    crate::robot::fri::backend::wait_readable(&socket, next - now);
                    continue;
                }
                Err(e) => return Err(e.into()),
            };
            if rng.f64() < loss {
                continue;
            }
            if decode_command(&rx[..n], options.framing, &mut command).is_err() {
                continue;
            }
            let delay = (options.latency_ms + options.jitter_ms * (2.0 * rng.f64() - 1.0)).max(0.0);
            let arrived = Instant::now() + Duration::from_secs_f64(delay * 1e-3);
            last_client_seq = command.header.sequence_counter;
            let answered = command.header.reflected_sequence_counter;
            let Some(i) = outstanding.iter().position(|(s, _)| *s == answered) else {
                continue;
            };
            let (_, sent_at) = outstanding.swap_remove(i);
            summary.first_answered.get_or_insert(answered);
            let rtt = arrived.saturating_duration_since(sent_at).as_secs_f64();
            // By default (late-after = the period) only the reply to the latest message can be
            // on time; a longer late-after also accepts one that arrives after the next send.
            let on_time = rtt <= late_after;
            if window.len() == 100 {
                window.remove(0);
            }
            window.push((on_time, rtt));
            if on_time {
                summary.replies += 1;
                latest_command = command
                    .command_data
                    .as_ref()
                    .and_then(|d| joints(&d.joint_position))
                    .filter(|q| q.len() == 7)
                    .map(joint_vector);
            }
        }
    }
    summary.final_state = format!("{state:?}");
    Ok(summary)
}
