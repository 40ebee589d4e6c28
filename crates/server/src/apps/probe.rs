//! `selfmotion probe`: a small operator client for smoke-testing a running server.

use std::time::{Duration, Instant};

use selfmotion_kinematics::Chain;
use thiserror::Error;

use crate::config::ServiceNames;
use crate::ipc::client::{Client, ClientError};
use crate::wire::{HandMsg, OperatorInputMsg};

/// How long the probe waits for the server's services to appear.
const CONNECT_TIMEOUT: Duration = Duration::from_millis(500);

/// Why the probe failed.
#[derive(Debug, Error)]
#[non_exhaustive]
pub enum ProbeError {
    /// No server answers on these services.
    #[error(
        "no selfmotion server on `{0}` (is `selfmotion serve` running with the same [services]?)"
    )]
    NoServer(String),
    /// Bad arguments.
    #[error("invalid argument: {0}")]
    InvalidArgument(&'static str),
    /// iceoryx2 failed.
    #[error("iceoryx2: {0}")]
    Ipc(String),
    /// The server refused the probe's inputs (another client owns control, or the inputs were
    /// invalid); the report says what was seen.
    #[error("the server refused the probe's inputs: status `{status}` ({report})")]
    Refused {
        /// The status the server reported last (`not_owner`, `input_stale_sequence`, …).
        status: &'static str,
        /// What the probe saw.
        report: Box<ProbeReport>,
    },
}

/// What the probe saw.
#[derive(Debug, Clone, PartialEq)]
pub struct ProbeReport {
    /// Inputs published.
    pub sent: u64,
    /// Highest input sequence number the server acknowledged.
    pub acknowledged: u64,
    /// Input → state latency p50 and p99, s.
    pub latency: (f64, f64),
    /// Last state's mode and status codes.
    pub last_mode: u32,
    /// Last state's status code.
    pub last_status: u32,
    /// Server overruns at the end.
    pub overruns: u64,
    /// Whether the probe owned control at the end.
    pub owned: bool,
}

impl std::fmt::Display for ProbeReport {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "sent {} inputs, server acknowledged up to #{}; input → state latency p50 {:.0} µs, p99 {:.0} µs; last mode {}, status {}; server overruns {}",
            self.sent,
            self.acknowledged,
            self.latency.0 * 1e6,
            self.latency.1 * 1e6,
            self.last_mode,
            self.last_status,
            self.overruns
        )
    }
}

/// Publishes inputs for `seconds` at `rate` Hz and measures the acknowledgements.
pub fn probe(
    services: &ServiceNames,
    seconds: f64,
    rate: f64,
    client_id: u64,
) -> Result<ProbeReport, ProbeError> {
    if !(seconds.is_finite() && seconds > 0.0) {
        return Err(ProbeError::InvalidArgument("seconds must be positive"));
    }
    if !(rate.is_finite() && (1.0..=10_000.0).contains(&rate)) {
        return Err(ProbeError::InvalidArgument("rate must lie in 1..10000 Hz"));
    }
    // The probe reads raw messages only; the model is needed by the client, not used here.
    let mut client =
        Client::connect(services, CONNECT_TIMEOUT, Chain::iiwa7()).map_err(|e| match e {
            ClientError::Timeout { .. } => ProbeError::NoServer(services.input.clone()),
            other => ProbeError::Ipc(other.to_string()),
        })?;
    let period = Duration::from_secs_f64(1.0 / rate);
    let start = Instant::now();
    let mut sent_at: Vec<(u64, Instant)> = Vec::new();
    let mut latencies = Vec::new();
    let mut report = ProbeReport {
        sent: 0,
        acknowledged: 0,
        latency: (0.0, 0.0),
        last_mode: 0,
        last_status: 0,
        overruns: 0,
        owned: false,
    };
    let mut next = start;
    while start.elapsed().as_secs_f64() < seconds {
        report.sent += 1;
        let phase = report.sent as f64 / rate;
        // A fresh clutch: the trigger is let go for the first 50 ms, then pressed.
        let pressed = start.elapsed() >= Duration::from_millis(50);
        let right = HandMsg {
            position: [0.3 + 0.02 * phase.cos(), 0.02 * phase.sin(), 1.0],
            orientation: [0.0, 0.0, 0.0, 1.0],
            trigger: if pressed { 1.0 } else { 0.0 },
            grip: 0.0,
            buttons: 0,
            tracked: 1,
        };
        let msg = OperatorInputMsg {
            seq: report.sent,
            timestamp: phase,
            client_id,
            right,
            left: HandMsg::ABSENT,
            group: -1,
            flags: 0,
        };
        client
            .send_message(msg)
            .map_err(|e| ProbeError::Ipc(e.to_string()))?;
        sent_at.push((report.sent, Instant::now()));
        client.poll().map_err(|e| ProbeError::Ipc(e.to_string()))?;
        if let Some(s) = client.latest_state().copied() {
            report.last_mode = s.mode;
            report.last_status = s.status;
            report.overruns = s.overruns;
            // Only a state of a cycle this client owns acknowledges its inputs.
            report.owned = s.has_owner != 0 && s.owner == client_id;
            if report.owned && s.input_seq > report.acknowledged && s.input_seq <= report.sent {
                let now = Instant::now();
                for (_, t) in sent_at
                    .iter()
                    .filter(|(q, _)| *q > report.acknowledged && *q <= s.input_seq)
                {
                    latencies.push((now - *t).as_secs_f64());
                }
                sent_at.retain(|(q, _)| *q > s.input_seq);
                report.acknowledged = s.input_seq;
            }
        }
        next += period;
        if let Some(wait) = next.checked_duration_since(Instant::now()) {
            std::thread::sleep(wait);
        }
    }
    latencies.sort_by(|a, b| a.total_cmp(b));
    let pick = |p: f64| {
        latencies
            .get(((latencies.len().max(1) - 1) as f64 * p) as usize)
            .copied()
            .unwrap_or(0.0)
    };
    report.latency = (pick(0.5), pick(0.99));
    let status = crate::core::status::StatusCode::from_code(report.last_status);
    let refused = !report.owned
        || report.acknowledged == 0
        || status.is_none_or(crate::core::status::StatusCode::is_refusal);
    if refused {
        let status = match status {
            _ if !report.owned => "not_owner",
            Some(code) => code.as_str(),
            None => "unknown",
        };
        return Err(ProbeError::Refused {
            status,
            report: Box::new(report),
        });
    }
    Ok(report)
}
