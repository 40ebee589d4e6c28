//! `selfmotion serve`: the real-time control loop over iceoryx2.
//!
//! Per cycle, on absolute deadlines paced by a [`Pacer`] (a late cycle runs once, never a burst
//! of catch-up cycles; a stall re-syncs): take the operator inputs that arrived (at most
//! `loop.max_inputs_per_cycle`) and run one [`Cycle`] whose sinks are the iceoryx2 publishers,
//! the recorder and the Foxglove live view (both lock-free rings to threads of their own); a sample goes to the reporter thread for the 1 Hz status line and the
//! events. The cycle itself does no I/O beyond shared memory and never waits on disk. Only
//! SIGINT and SIGTERM stop the loop.

mod realtime;
mod reporter;

use std::path::Path;
use std::time::{Duration, Instant};

use thiserror::Error;

use selfmotion_kinematics::Chain;

#[cfg(feature = "live")]
use super::build::recording_scene;
use super::build::{simulated_backend, start_recorder};
use super::signals::handle_termination;
use crate::config::ServerConfig;
use crate::core::MeasuredState;
use crate::core::config::ConfigError;
use crate::cycle::{Cycle, CycleStats, Pacer};
use crate::ipc::IpcError;
use crate::ipc::services::{RobotLinkPorts, ServerPorts, open_node, wait_until};
use crate::record::{Recorder, RecorderError, RecordingSummary};
use crate::robot::{Backend, BackendError, ExternalBackend};
use crate::wire::OperatorInputMsg;
use realtime::configure_realtime;
use reporter::{CycleSample, MAX_CLIENTS, Outputs, start_reporter};

/// Why the server could not start or stopped with an error.
#[derive(Debug, Error)]
#[non_exhaustive]
pub enum ServeError {
    /// Bad configuration.
    #[error(transparent)]
    Config(#[from] ConfigError),
    /// iceoryx2 failed (node, service or port creation), or another server runs on the names.
    #[error(transparent)]
    Ipc(#[from] IpcError),
    /// The backend failed to start.
    #[error("backend: {0}")]
    Backend(#[from] BackendError),
    /// Recording failed.
    #[error(transparent)]
    Recorder(#[from] RecorderError),
    /// The live view could not start.
    #[cfg(feature = "live")]
    #[error(transparent)]
    Live(#[from] crate::record::LiveError),
}

/// How to serve: the recording, the live view, a time limit.
#[derive(Debug, Clone, Default, PartialEq)]
#[non_exhaustive]
pub struct ServeOptions {
    /// Record to this MCAP file.
    pub record: Option<std::path::PathBuf>,
    /// Serve the Foxglove WebSocket live view on `HOST:PORT` (port 0: any free port).
    pub foxglove: Option<String>,
    /// Stop after this long (tests, benches); `None` runs until SIGINT/SIGTERM.
    pub max_duration: Option<Duration>,
}

impl ServeOptions {
    /// Recording to `record`, if given, for at most `max_duration`, without a live view.
    pub fn new(record: Option<&Path>, max_duration: Option<Duration>) -> Self {
        ServeOptions {
            record: record.map(Path::to_path_buf),
            foxglove: None,
            max_duration,
        }
    }

    /// With the Foxglove live view on `addr` (`HOST:PORT`).
    pub fn foxglove(mut self, addr: impl Into<String>) -> Self {
        self.foxglove = Some(addr.into());
        self
    }
}

/// What the server reports when it stops.
#[derive(Debug, Clone, Default)]
pub struct ServeSummary {
    /// Cycles run.
    pub cycles: u64,
    /// Cycles whose compute time exceeded the budget.
    pub overruns: u64,
    /// Cycles that started more than a period late (each ran once, none caught up).
    pub late_cycles: u64,
    /// Stalls: gaps longer than `loop.stall_after_ms` (or `loop.max_missed_periods` periods;
    /// each re-synced the core).
    pub stalls: u64,
    /// The longest stall, s (0 without one).
    pub longest_stall: f64,
    /// Inputs received.
    pub inputs: u64,
    /// Distinct clients seen.
    pub clients: usize,
    /// The recording, if one was written to the end.
    pub recording: Option<RecordingSummary>,
    /// Why the recording failed (file and cause), if it did; control went on without it.
    pub recording_error: Option<String>,
    /// What the live view published, when it ran.
    #[cfg(feature = "live")]
    pub live: Option<crate::record::LiveSummary>,
}

/// Runs the server until SIGINT/SIGTERM (or `max_duration`, for tests and benches).
pub fn serve(
    config: &ServerConfig,
    record: Option<&Path>,
    max_duration: Option<Duration>,
    status_line: impl FnMut(&str) + Send + 'static,
) -> Result<ServeSummary, ServeError> {
    serve_with(
        config,
        &ServeOptions::new(record, max_duration),
        status_line,
    )
}

/// Runs the server as `options` say until SIGINT/SIGTERM or `options.max_duration`.
pub fn serve_with(
    config: &ServerConfig,
    options: &ServeOptions,
    status_line: impl FnMut(&str) + Send + 'static,
) -> Result<ServeSummary, ServeError> {
    // Signal handling before anything else: only SIGINT and SIGTERM stop it.
    handle_termination();
    let mut status_line = status_line;
    let record = options.record.as_deref();
    let max_duration = options.max_duration;
    let chain: Chain = config.chain()?;
    let q0 = config.q_start(&chain)?;
    let names = &config.services;
    let node = open_node()?;
    let mut ports = ServerPorts::open(&node, names, config.loop_.max_inputs_per_cycle)?;
    let backend: Box<dyn Backend> = match (simulated_backend(config, &chain, &q0)?, config.backend)
    {
        (Some(simulated), _) => simulated,
        #[cfg(feature = "fri")]
        (None, crate::config::BackendKind::Fri) => {
            Box::new(super::build::fri_backend(config, &q0)?)
        }
        (None, _) => Box::new(ExternalBackend::new(
            RobotLinkPorts::open(&node, names)?,
            &chain,
            MeasuredState::at_rest(&q0),
            config.loop_.external_timeout,
        )),
    };
    // A robot that clocks the loop (FRI) sets the period; the server does not wait on its own.
    let clocked = backend.clocked();
    let dt = if clocked {
        config.fri.send_period_ms * 1e-3
    } else {
        config.period()
    };
    let mut recorder = start_recorder(config, record, &chain)?;
    #[cfg(feature = "live")]
    let mut live = match &options.foxglove {
        Some(addr) => {
            let setup = crate::record::LiveSetup::new(
                config.recording.ring_capacity,
                config.recording.tf_every,
                recording_scene(config, &chain, &[]),
            );
            let view = crate::record::LiveView::start(addr, &chain, &setup)?;
            status_line(&format!(
                "Foxglove live view on ws://{}:{} (Foxglove: Open connection → Foxglove WebSocket)",
                addr.rsplit_once(':').map_or(addr.as_str(), |(h, _)| h),
                view.port()
            ));
            Some(view)
        }
        None => None,
    };
    // Without the live view its sink is nothing.
    #[cfg(not(feature = "live"))]
    let mut live = ();
    let mut cycle = Cycle::new(config.teleop(&chain, &config.teleop)?, backend);
    for line in configure_realtime(
        config.loop_.realtime_priority,
        config.loop_.cpu,
        config.loop_.lock_memory,
    ) {
        status_line(&line);
    }
    status_line(&format!(
        "serving `{}` ({} joints) at {} Hz on the {} backend; input `{}`, state `{}`",
        chain.robot_name(),
        chain.dof(),
        config.loop_.rate_hz,
        config.backend,
        names.input,
        names.state
    ));

    let (mut samples, reporter) = start_reporter(Outputs {
        status_line,
        recording: recorder.as_ref().map(Recorder::failure_handle),
    });
    let budget = config.loop_.overrun_budget_us * 1e-6;
    // A robot-clocked loop does not stall on its own: a silent robot is a backend fault.
    let max_missed = if clocked {
        u64::MAX
    } else {
        config.loop_.allowed_missed_periods(dt)
    };
    let mut pacer = Pacer::new(dt, max_missed);
    let start = Instant::now();
    let mut stats = CycleStats::default();
    let mut summary = ServeSummary::default();
    let mut clients: Vec<u64> = Vec::with_capacity(MAX_CLIENTS);
    // Every input of a cycle, in arrival order (preallocated: the loop never allocates).
    let mut inputs: Vec<OperatorInputMsg> = Vec::with_capacity(config.loop_.max_inputs_per_cycle);
    loop {
        let wake = if clocked {
            // The backend's advance waits for the robot; only look for a termination request.
            Instant::now()
        } else {
            start + Duration::from_secs_f64(pacer.deadline())
        };
        if !wait_until(&node, wake) {
            break;
        }
        let woke = Instant::now();
        let now = (woke - start).as_secs_f64();
        stats.period_error = if clocked {
            0.0
        } else {
            (now - pacer.deadline()).max(0.0)
        };
        let tick = pacer.tick(now);
        summary.late_cycles += u64::from(tick.missed > 0);
        summary.stalls += u64::from(tick.stalled);
        if tick.stalled {
            summary.longest_stall = summary.longest_stall.max((tick.missed + 1) as f64 * dt);
        }
        inputs.clear();
        while inputs.len() < config.loop_.max_inputs_per_cycle {
            let Ok(Some(sample)) = ports.input.receive() else {
                break;
            };
            let msg = *sample.payload();
            if !clients.contains(&msg.client_id) && clients.len() < MAX_CLIENTS {
                clients.push(msg.client_id);
            }
            inputs.push(msg);
        }
        stats.inputs_received = inputs.len() as u32;
        stats.clients_seen = clients.len() as u32;
        stats.recording_failed = recorder.as_ref().is_some_and(Recorder::failed);
        summary.inputs += inputs.len() as u64;
        let report = cycle.run(
            &inputs,
            tick,
            stats,
            &mut (&mut ports, (&mut recorder, &mut live)),
        );
        let (mode, status) = (report.output.mode, report.output.status.code);
        let owner = cycle.owner();
        let fault = cycle.last().backend_error.clone();
        // A clocked robot's cycle runs from its message's arrival to the reply.
        let compute = if clocked {
            cycle.backend().reply_latency().unwrap_or(0.0)
        } else {
            woke.elapsed().as_secs_f64()
        };
        stats.compute_time = compute;
        if compute > budget {
            stats.overruns += 1;
        }
        let _ = samples.push(CycleSample {
            t: now,
            period_error: stats.period_error,
            compute,
            mode,
            status,
            overruns: stats.overruns,
            clients: clients.len() as u32,
            dropped: recorder.as_ref().map_or(0, |r| r.dropped()),
            owner,
            fault,
            recording_failed: stats.recording_failed,
            stalls: summary.stalls,
            longest_stall: summary.longest_stall,
        });
        if max_duration.is_some_and(|d| woke - start >= d) {
            break;
        }
    }
    drop(samples);
    let _ = reporter.join();
    summary.cycles = cycle.cycles();
    summary.overruns = stats.overruns;
    summary.clients = clients.len();
    #[cfg(feature = "live")]
    if let Some(view) = live {
        summary.live = view.finish().ok();
    }
    if let Some(r) = recorder {
        let failure = r.failure();
        match r.finish() {
            Ok(recording) => summary.recording = Some(recording),
            Err(e) => summary.recording_error = Some(failure.unwrap_or_else(|| e.to_string())),
        }
    }
    Ok(summary)
}
