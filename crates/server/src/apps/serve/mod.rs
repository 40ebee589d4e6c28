//! `selfmotion serve`: the real-time control loop over iceoryx2.
//!
//! Per cycle, on absolute deadlines: take the operator inputs that arrived (at most
//! `loop.max_inputs_per_cycle`, the newest wins) and run one [`Cycle`] whose sinks are the
//! iceoryx2 publishers and the recorder; a sample goes to the [`reporter`] thread for the 1 Hz
//! status line. The cycle itself does no I/O beyond shared memory and never waits on disk.

mod realtime;
mod reporter;

use std::path::Path;
use std::time::{Duration, Instant};

use thiserror::Error;

use selfmotion_kinematics::Chain;

use super::build::{simulated_backend, start_recorder};
use crate::config::ServerConfig;
use crate::core::config::ConfigError;
use crate::core::{MeasuredState, Teleop};
use crate::cycle::{Cycle, CycleSink, CycleStats};
use crate::ipc::IpcError;
use crate::ipc::services::{RobotLinkPorts, ServerPorts, open_node};
use crate::record::{RecorderError, RecordingSummary};
use crate::robot::{Backend, BackendError, ExternalBackend};
use crate::wire::OperatorInputMsg;
use realtime::configure_realtime;
use reporter::{CycleSample, MAX_CLIENTS, start_reporter};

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
    let node = open_node()?;
    let mut ports = ServerPorts::open(&node, names, config.loop_.max_inputs_per_cycle)?;
    let backend: Box<dyn Backend> = match simulated_backend(config, &chain, &q0)? {
        Some(simulated) => simulated,
        None => Box::new(ExternalBackend::new(
            RobotLinkPorts::open(&node, names)?,
            chain.dof(),
            MeasuredState::at_rest(&q0),
            dt,
            config.loop_.external_timeout,
        )),
    };
    let mut recorder = start_recorder(config, record, &chain)?;
    let mut cycle = Cycle::new(Teleop::new(chain.clone(), config.teleop.clone())?, backend);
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

    let (mut samples, reporter) = start_reporter(status_line);
    let period = Duration::from_secs_f64(dt);
    let budget = config.loop_.overrun_budget_us * 1e-6;
    let start = Instant::now();
    let mut deadline = start;
    let mut stats = CycleStats::default();
    let mut summary = ServeSummary::default();
    let mut clients: Vec<u64> = Vec::with_capacity(MAX_CLIENTS);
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
        stats.t = (woke - start).as_secs_f64();
        stats.period_error = woke.saturating_duration_since(deadline).as_secs_f64();
        // Inputs: every one is recorded, the newest this cycle wins.
        let mut newest: Option<OperatorInputMsg> = None;
        let mut received = 0u32;
        while let Ok(Some(sample)) = ports.input.receive() {
            let msg = *sample.payload();
            received += 1;
            if let (Some(previous), Some(r)) = (newest.replace(msg), recorder.as_mut()) {
                r.input(stats.t, &previous);
            }
            if !clients.contains(&msg.client_id) && clients.len() < MAX_CLIENTS {
                clients.push(msg.client_id);
            }
            if received as usize >= config.loop_.max_inputs_per_cycle {
                break;
            }
        }
        stats.inputs_received = received;
        stats.clients_seen = clients.len() as u32;
        summary.inputs += u64::from(received);
        let report = cycle.run(newest.as_ref(), dt, stats, &mut (&mut ports, &mut recorder));
        let (mode, status) = (report.output.mode, report.output.status.code);
        let compute = woke.elapsed().as_secs_f64();
        stats.compute_time = compute;
        if compute > budget {
            stats.overruns += 1;
        }
        let _ = samples.push(CycleSample {
            t: stats.t,
            period_error: stats.period_error,
            compute,
            mode,
            status,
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
    summary.cycles = cycle.cycles();
    summary.overruns = stats.overruns;
    summary.clients = clients.len();
    if let Some(r) = recorder {
        summary.recording = Some(r.finish()?);
    }
    Ok(summary)
}
