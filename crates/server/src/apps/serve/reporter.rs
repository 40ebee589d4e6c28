//! The reporter thread: turns one sample per cycle into the 1 Hz status line (stdout), and
//! prints events as they happen — a backend fault with its reason, a stall, a re-sync, a
//! recording failure with its file and cause (stderr) — so that no printing, formatting or
//! sorting happens inside the cycle.

use std::sync::Arc;
use std::time::Duration;

use crate::core::status::StatusCode;
use crate::core::switcher::Mode;
use crate::record::Failure;
use crate::record::ring::{Producer, ring};
use crate::robot::BackendError;

/// Most distinct clients tracked (the list is preallocated, so the loop never grows it).
pub(super) const MAX_CLIENTS: usize = 1024;

/// One cycle's figures for the reporter thread.
#[derive(Debug, Clone)]
pub(super) struct CycleSample {
    pub t: f64,
    pub period_error: f64,
    pub compute: f64,
    pub mode: Mode,
    pub status: StatusCode,
    pub overruns: u64,
    pub clients: u32,
    pub dropped: u64,
    pub owner: Option<u64>,
    pub fault: Option<BackendError>,
    pub recording_failed: bool,
    /// Stalls so far, and the longest, s.
    pub stalls: u64,
    pub longest_stall: f64,
}

/// What the reporter writes to: the status line and events (stdout), errors (stderr).
pub(super) struct Outputs<L> {
    pub status_line: L,
    pub recording: Option<Arc<Failure>>,
}

/// Starts the thread that turns cycle samples into a status line every second.
pub(super) fn start_reporter<L: FnMut(&str) + Send + 'static>(
    outputs: Outputs<L>,
) -> (Producer<CycleSample>, std::thread::JoinHandle<()>) {
    let (tx, mut rx) = ring::<CycleSample>(8192);
    let Outputs {
        mut status_line,
        recording,
    } = outputs;
    let handle = std::thread::spawn(move || {
        let mut errors: Vec<f64> = Vec::with_capacity(8192);
        let mut computes: Vec<f64> = Vec::with_capacity(8192);
        let mut window_start: Option<f64> = None;
        let mut last: Option<CycleSample> = None;
        let mut reported_recording = false;
        loop {
            let mut got = false;
            while let Some(s) = rx.pop() {
                got = true;
                events(&mut status_line, last.as_ref(), &s);
                if s.recording_failed && !reported_recording {
                    reported_recording = true;
                    let why = recording.as_ref().and_then(|f| f.message());
                    eprintln!(
                        "selfmotion: {} — control goes on without recording",
                        why.as_deref().unwrap_or("recording failed")
                    );
                }
                let t0 = *window_start.get_or_insert(s.t);
                errors.push(s.period_error);
                computes.push(s.compute);
                if s.t - t0 >= 1.0 {
                    status_line(&status_text(&mut errors, &mut computes, s.t - t0, &s));
                    errors.clear();
                    computes.clear();
                    window_start = None;
                }
                last = Some(s);
            }
            if !got {
                if rx.producer_gone() {
                    if let (Some(s), false) = (&last, errors.is_empty()) {
                        let span = s.t - window_start.unwrap_or(s.t);
                        status_line(&status_text(&mut errors, &mut computes, span.max(1e-3), s));
                    }
                    return;
                }
                std::thread::sleep(Duration::from_millis(20));
            }
        }
    });
    (tx, handle)
}

/// Event lines, edge-triggered: a fault starting or changing, a stall, a re-sync.
fn events(out: &mut impl FnMut(&str), before: Option<&CycleSample>, now: &CycleSample) {
    let was = before.and_then(|b| b.fault.as_ref());
    match (&now.fault, was) {
        (Some(f), w) if w.map(BackendError::code) != Some(f.code()) => {
            out(&format!("t={:.3}s backend_fault: {f} — holding", now.t));
        }
        (None, Some(_)) => out(&format!("t={:.3}s backend recovered", now.t)),
        _ => {}
    }
    let changed = before.is_none_or(|b| b.status != now.status);
    if changed
        && matches!(
            now.status,
            StatusCode::LoopStalled | StatusCode::Resynced | StatusCode::TrackingDeviation
        )
    {
        out(&format!(
            "t={:.3}s {}: {}",
            now.t,
            now.status.as_str(),
            now.status.describe()
        ));
    }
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
        "t={:.0}s mode={} status={} rate={:.0}Hz period_error_p50={:.0}us p99={:.0}us compute_p99={:.0}us overruns={} stalls={} longest_stall={:.0}ms clients={} owner={} dropped={} recording={}",
        s.t,
        s.mode.as_str(),
        s.status.as_str(),
        errors.len() as f64 / span,
        percentile(errors, 0.5) * 1e6,
        percentile(errors, 0.99) * 1e6,
        percentile(computes, 0.99) * 1e6,
        s.overruns,
        s.stalls,
        s.longest_stall * 1e3,
        s.clients,
        s.owner.map_or("none".to_owned(), |o| o.to_string()),
        s.dropped,
        if s.recording_failed { "FAILED" } else { "ok" }
    )
}
