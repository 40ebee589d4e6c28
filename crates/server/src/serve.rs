//! `selfmotion serve`: the real-time control loop over iceoryx2.
//!
//! Per cycle, on absolute deadlines: take the operator inputs that arrived (at most
//! `loop.max_inputs_per_cycle`, the newest wins), step the core, command the backend, advance it,
//! publish state and feedback, notify the event service, hand records to the recorder. The cycle
//! itself does no I/O beyond shared memory and never waits on disk.

use std::path::Path;
use std::time::{Duration, Instant};

use iceoryx2::prelude::*;
use thiserror::Error;

use selfmotion_kinematics::Chain;

use crate::backend::{Backend, BackendError, ExternalBackend, ExternalLink, JointCommand};
use crate::config::ConfigError;
use crate::input::OperatorInput;
use crate::protocol::{
    CycleStats, FeedbackMsg, JointCommandMsg, JointStateMsg, OperatorInputMsg, RobotStateMsg,
};
use crate::recorder::{Record, RecorderError, RecordingSummary};
use crate::server_config::ServerConfig;
use crate::teleop::{MeasuredState, Teleop};

/// Why the server could not start or stopped with an error.
#[derive(Debug, Error)]
#[non_exhaustive]
pub enum ServeError {
    /// Bad configuration.
    #[error(transparent)]
    Config(#[from] ConfigError),
    /// iceoryx2 failed (node, service or port creation).
    #[error("iceoryx2: {0}")]
    Ipc(String),
    /// Another server already publishes on these service names.
    #[error(
        "another selfmotion server is already running on service `{0}` (stop it, or set other [services] names)"
    )]
    AlreadyRunning(String),
    /// The backend failed to start.
    #[error("backend: {0}")]
    Backend(#[from] BackendError),
    /// Recording failed.
    #[error(transparent)]
    Recorder(#[from] RecorderError),
}

fn ipc<E: std::fmt::Debug>(what: &str) -> impl FnOnce(E) -> ServeError + '_ {
    move |e| ServeError::Ipc(format!("{what}: {e:?}"))
}

/// What the server reports when it stops.
#[derive(Debug, Clone, Default)]
pub struct ServeSummary {
    /// Cycles run.
    pub cycles: u64,
    /// Cycles whose compute time exceeded the budget.
    pub overruns: u64,
    /// Inputs received.
    pub inputs: u64,
    /// Distinct clients seen.
    pub clients: usize,
    /// The recording, if any.
    pub recording: Option<RecordingSummary>,
}

/// The external robot over iceoryx2.
struct IpcLink {
    command: iceoryx2::port::publisher::Publisher<ipc::Service, JointCommandMsg, ()>,
    state: iceoryx2::port::subscriber::Subscriber<ipc::Service, JointStateMsg, ()>,
}

impl ExternalLink for IpcLink {
    fn publish(&mut self, command: &JointCommand) {
        let mut q = [0.0; crate::protocol::MAX_JOINTS];
        q.copy_from_slice(command.q.as_slice());
        let msg = JointCommandMsg {
            seq: command.seq,
            t: command.t,
            dof: command.dof as u32,
            reserved: 0,
            q,
        };
        if let Ok(sample) = self.command.loan_uninit() {
            let _ = sample.write_payload(msg).send();
        }
    }

    fn receive(&mut self) -> Option<MeasuredState> {
        match self.state.receive() {
            Ok(Some(sample)) => Some(sample.payload().to_measured()),
            _ => None,
        }
    }
}

/// Real-time scheduling, memory locking and CPU pinning, each when permitted; returns what
/// happened, one line each.
pub fn configure_realtime(priority: i32, cpu: Option<usize>, lock_memory: bool) -> Vec<String> {
    let mut report = Vec::new();
    if lock_memory {
        // SAFETY: plain syscall with constant flags.
        let rc = unsafe { libc::mlockall(libc::MCL_CURRENT | libc::MCL_FUTURE) };
        report.push(if rc == 0 {
            "memory locked (mlockall)".into()
        } else {
            format!("memory not locked: {}", std::io::Error::last_os_error())
        });
    }
    if priority > 0 {
        let param = libc::sched_param {
            sched_priority: priority,
        };
        // SAFETY: `param` is a valid sched_param for this thread (pid 0).
        let rc = unsafe { libc::sched_setscheduler(0, libc::SCHED_FIFO, &param) };
        report.push(if rc == 0 {
            format!("SCHED_FIFO priority {priority}")
        } else {
            format!(
                "real-time scheduling not permitted ({}); running SCHED_OTHER",
                std::io::Error::last_os_error()
            )
        });
    }
    if let Some(cpu) = cpu {
        // SAFETY: cpu_set_t is plain data; CPU_SET writes inside it.
        let rc = unsafe {
            let mut set: libc::cpu_set_t = std::mem::zeroed();
            libc::CPU_SET(cpu, &mut set);
            libc::sched_setaffinity(0, std::mem::size_of::<libc::cpu_set_t>(), &set)
        };
        report.push(if rc == 0 {
            format!("pinned to CPU {cpu}")
        } else {
            format!(
                "not pinned to CPU {cpu}: {}",
                std::io::Error::last_os_error()
            )
        });
    }
    report
}

/// Runs the server until SIGINT/SIGTERM (or `max_duration`, for tests and benches).
pub fn serve(
    config: &ServerConfig,
    record: Option<&Path>,
    max_duration: Option<Duration>,
    status_line: impl FnMut(&str) + Send + 'static,
) -> Result<ServeSummary, ServeError> {
    let mut status_line = status_line;
    let chain: Chain = config.chain()?;
    let q0 = config.q_start(&chain)?;
    let dt = config.period();
    let names = &config.services;
    set_log_level(LogLevel::Error);
    let node = NodeBuilder::new()
        .signal_handling_mode(SignalHandlingMode::HandleTerminationRequests)
        .create::<ipc::Service>()
        .map_err(ipc("node"))?;
    let name =
        |s: &str| -> Result<ServiceName, ServeError> { s.try_into().map_err(ipc("service name")) };

    let state_service = node
        .service_builder(&name(&names.state)?)
        .publish_subscribe::<RobotStateMsg>()
        .max_publishers(1)
        .subscriber_max_buffer_size(STATE_BUFFER)
        .open_or_create()
        .map_err(ipc("state service"))?;
    let state_pub = state_service
        .publisher_builder()
        .create()
        .map_err(|_| ServeError::AlreadyRunning(names.state.clone()))?;
    let feedback_pub = node
        .service_builder(&name(&names.feedback)?)
        .publish_subscribe::<FeedbackMsg>()
        .max_publishers(1)
        .subscriber_max_buffer_size(STATE_BUFFER)
        .open_or_create()
        .map_err(ipc("feedback service"))?
        .publisher_builder()
        .create()
        .map_err(|_| ServeError::AlreadyRunning(names.feedback.clone()))?;
    let input_sub = node
        .service_builder(&name(&names.input)?)
        .publish_subscribe::<OperatorInputMsg>()
        .max_subscribers(1)
        .max_publishers(16)
        .subscriber_max_buffer_size(config.loop_.max_inputs_per_cycle)
        .enable_safe_overflow(true)
        .open_or_create()
        .map_err(ipc("input service"))?
        .subscriber_builder()
        .buffer_size(config.loop_.max_inputs_per_cycle)
        .create()
        .map_err(|_| ServeError::AlreadyRunning(names.input.clone()))?;
    let notifier = node
        .service_builder(&name(&names.event)?)
        .event()
        .open_or_create()
        .map_err(ipc("event service"))?
        .notifier_builder()
        .create()
        .map_err(ipc("event notifier"))?;

    let mut backend: Box<dyn Backend> = match config.simulated_backend(&chain, &q0)? {
        Some(simulated) => simulated,
        None => {
            let command = node
                .service_builder(&name(&names.joint_command)?)
                .publish_subscribe::<JointCommandMsg>()
                .open_or_create()
                .map_err(ipc("joint command service"))?
                .publisher_builder()
                .create()
                .map_err(ipc("joint command publisher"))?;
            let state = node
                .service_builder(&name(&names.joint_state)?)
                .publish_subscribe::<JointStateMsg>()
                .open_or_create()
                .map_err(ipc("joint state service"))?
                .subscriber_builder()
                .create()
                .map_err(ipc("joint state subscriber"))?;
            Box::new(ExternalBackend::new(
                IpcLink { command, state },
                chain.dof(),
                MeasuredState::at_rest(&q0),
                dt,
                config.loop_.external_timeout,
            ))
        }
    };
    let mut recorder = config.start_recorder(record, &chain)?;
    let mut teleop = Teleop::new(chain.clone(), config.teleop.clone())?;
    for line in configure_realtime(
        config.loop_.realtime_priority,
        config.loop_.cpu,
        config.loop_.lock_memory,
    ) {
        status_line(&line);
    }
    status_line(&format!(
        "serving `{}` ({} joints) at {} Hz on the {:?} backend; input `{}`, state `{}`",
        chain.robot_name(),
        chain.dof(),
        config.loop_.rate_hz,
        config.backend,
        names.input,
        names.state
    ));

    // The loop hands one sample per cycle to a reporter thread, which prints the 1 Hz status
    // line: no printing, formatting or sorting happens inside the cycle.
    let (mut samples, reporter) = start_reporter(status_line);
    let period = Duration::from_secs_f64(dt);
    let budget = config.loop_.overrun_budget_us * 1e-6;
    let start = Instant::now();
    let mut deadline = start;
    let mut stats = CycleStats::default();
    let mut summary = ServeSummary::default();
    let mut clients: Vec<u64> = Vec::with_capacity(MAX_CLIENTS);
    let mut current_client: Option<u64> = None;
    let mut measured = backend.state();
    loop {
        deadline += period;
        let now = Instant::now();
        let wait = if deadline > now {
            deadline - now
        } else {
            Duration::ZERO
        };
        if node.wait(wait).is_err() {
            break;
        }
        let woke = Instant::now();
        stats.cycle += 1;
        stats.t = (woke - start).as_secs_f64();
        stats.period_error = woke.saturating_duration_since(deadline).as_secs_f64();
        // Inputs: the newest one this cycle wins.
        let mut newest: Option<OperatorInputMsg> = None;
        let mut received = 0u32;
        while let Ok(Some(sample)) = input_sub.receive() {
            let msg = *sample.payload();
            received += 1;
            if let Some(r) = recorder.as_mut() {
                r.record(Record::Input { t: stats.t, msg });
            }
            if !clients.contains(&msg.client_id) && clients.len() < MAX_CLIENTS {
                clients.push(msg.client_id);
            }
            newest = Some(msg);
            if received as usize >= config.loop_.max_inputs_per_cycle {
                break;
            }
        }
        stats.inputs_received = received;
        stats.clients_seen = clients.len() as u32;
        summary.inputs += u64::from(received);
        let input: Option<OperatorInput> = newest.map(|m| {
            if current_client != Some(m.client_id) {
                current_client = Some(m.client_id);
                teleop.forget_sequence();
            }
            m.to_input()
        });
        let out = teleop.step(input.as_ref(), &measured, dt);
        let advanced = backend.command(&out.q_cmd).and_then(|_| backend.advance());
        measured = match advanced {
            Ok(s) => s,
            Err(_) => {
                // The backend failed this cycle (an external robot went silent): flag the state so
                // the core holds the arm until the robot answers again.
                let mut s = backend.state();
                s.backend_fault = true;
                s
            }
        };
        let state = RobotStateMsg::new(&out, &measured, chain.dof(), &stats);
        let feedback = FeedbackMsg::new(&out, &stats);
        if let Ok(sample) = state_pub.loan_uninit() {
            let _ = sample.write_payload(state).send();
        }
        if let Ok(sample) = feedback_pub.loan_uninit() {
            let _ = sample.write_payload(feedback).send();
        }
        let _ = notifier.notify();
        if let Some(r) = recorder.as_mut() {
            r.record(Record::State(state));
            r.record(Record::Feedback(feedback));
        }
        let compute = woke.elapsed().as_secs_f64();
        stats.compute_time = compute;
        if compute > budget {
            stats.overruns += 1;
        }
        let _ = samples.push(CycleSample {
            t: stats.t,
            period_error: stats.period_error,
            compute,
            mode: out.mode,
            status: out.status.code,
            overruns: stats.overruns,
            clients: clients.len() as u32,
            dropped: recorder.as_ref().map_or(0, |r| r.dropped()),
        });
        if max_duration.is_some_and(|d| woke - start >= d) {
            break;
        }
    }
    drop(samples);
    let _ = reporter.join();
    summary.cycles = stats.cycle;
    summary.overruns = stats.overruns;
    summary.clients = clients.len();
    if let Some(r) = recorder {
        summary.recording = Some(r.finish()?);
    }
    Ok(summary)
}

/// Largest subscriber buffer a client may ask for on the state and feedback services (one
/// second of states at 1 kHz), so a client polling slowly still sees every state.
pub const STATE_BUFFER: usize = 1024;

/// Most distinct clients tracked (the list is preallocated, so the loop never grows it).
const MAX_CLIENTS: usize = 1024;

/// One cycle's figures for the reporter thread.
#[derive(Debug, Clone, Copy)]
struct CycleSample {
    t: f64,
    period_error: f64,
    compute: f64,
    mode: crate::switcher::Mode,
    status: crate::status::StatusCode,
    overruns: u64,
    clients: u32,
    dropped: u64,
}

/// Starts the thread that turns cycle samples into a status line every second.
fn start_reporter(
    mut status_line: impl FnMut(&str) + Send + 'static,
) -> (
    crate::ring::Producer<CycleSample>,
    std::thread::JoinHandle<()>,
) {
    let (tx, mut rx) = crate::ring::ring::<CycleSample>(8192);
    let handle = std::thread::spawn(move || {
        let mut errors: Vec<f64> = Vec::with_capacity(8192);
        let mut computes: Vec<f64> = Vec::with_capacity(8192);
        let mut window_start: Option<f64> = None;
        let mut last: Option<CycleSample> = None;
        loop {
            let mut got = false;
            while let Some(s) = rx.pop() {
                got = true;
                let t0 = *window_start.get_or_insert(s.t);
                errors.push(s.period_error);
                computes.push(s.compute);
                last = Some(s);
                if s.t - t0 >= 1.0 {
                    status_line(&status_text(&mut errors, &mut computes, s.t - t0, &s));
                    errors.clear();
                    computes.clear();
                    window_start = None;
                }
            }
            if !got {
                if rx.producer_gone() {
                    if let (Some(s), false) = (last, errors.is_empty()) {
                        let span = s.t - window_start.unwrap_or(s.t);
                        status_line(&status_text(&mut errors, &mut computes, span.max(1e-3), &s));
                    }
                    return;
                }
                std::thread::sleep(Duration::from_millis(20));
            }
        }
    });
    (tx, handle)
}

fn percentile(sorted: &[f64], p: f64) -> f64 {
    if sorted.is_empty() {
        return 0.0;
    }
    sorted[((sorted.len() - 1) as f64 * p).round() as usize]
}

fn status_text(errors: &mut [f64], computes: &mut [f64], span: f64, s: &CycleSample) -> String {
    errors.sort_by(|a, b| a.total_cmp(b));
    computes.sort_by(|a, b| a.total_cmp(b));
    format!(
        "t={:.0}s mode={} status={} rate={:.0}Hz period_error_p50={:.0}us p99={:.0}us compute_p99={:.0}us overruns={} clients={} dropped={}",
        s.t,
        s.mode.as_str(),
        s.status.as_str(),
        errors.len() as f64 / span,
        percentile(errors, 0.5) * 1e6,
        percentile(errors, 0.99) * 1e6,
        percentile(computes, 0.99) * 1e6,
        s.overruns,
        s.clients,
        s.dropped
    )
}
