//! Recording: the loop's records go through a lock-free [`ring`] to the MCAP [`writer`] thread;
//! [`reader`] reads a recording back into tables.
//!
//! A [`Recorder`] is a [`CycleSink`](crate::cycle::CycleSink) that never blocks (a full ring
//! drops, and counts, the record); [`Offline`] wraps one for runs faster than real time (the
//! demo, sessions), which wait for room instead and may keep only every n-th cycle.

pub mod encode;
#[cfg(feature = "live")]
pub mod live;
pub mod messages;
pub mod reader;
pub(crate) mod ring;
pub mod writer;

pub use encode::{CHANNELS, Channel, Record, Scene, ScenePath};
#[cfg(feature = "live")]
pub use live::{LiveError, LiveSetup, LiveSummary, LiveView};
pub use reader::{ChannelTable, Log, LogError, read_log};
pub use writer::{
    FLUSH_INTERVAL, Failure, LIBRARY, RECORDING_METADATA, Recorder, RecorderError, RecordingSetup,
    RecordingSummary, SESSION_METADATA, channel_schemas,
};

use crate::cycle::{CycleReport, CycleSink};
use crate::wire::OperatorInputMsg;

/// The real-time loop's recording: every input, state and feedback, never blocking.
impl CycleSink for Recorder {
    fn input(&mut self, t: f64, input: &OperatorInputMsg) {
        self.record(Record::Input { t, msg: *input });
    }

    fn cycle(&mut self, report: &CycleReport) {
        self.record(Record::State(report.state));
        self.record(Record::Feedback(report.feedback));
    }
}

/// An offline recording: every `every`-th cycle (its input, state and feedback), waiting for
/// the writer instead of dropping. Never use it on the real-time path.
#[derive(Debug)]
pub struct Offline<'a> {
    recorder: &'a mut Recorder,
    every: u64,
    input: Option<OperatorInputMsg>,
}

impl<'a> Offline<'a> {
    /// Records every `every`-th cycle (at least 1) to `recorder`.
    pub fn new(recorder: &'a mut Recorder, every: u64) -> Self {
        Offline {
            recorder,
            every: every.max(1),
            input: None,
        }
    }
}

impl CycleSink for Offline<'_> {
    fn input(&mut self, _t: f64, input: &OperatorInputMsg) {
        self.input = Some(*input);
    }

    fn cycle(&mut self, report: &CycleReport) {
        let input = self.input.take();
        if report.state.cycle % self.every != 0 {
            return;
        }
        if let Some(msg) = input {
            self.recorder.record_waiting(Record::Input {
                t: report.state.t,
                msg,
            });
        }
        self.recorder.record_waiting(Record::State(report.state));
        self.recorder
            .record_waiting(Record::Feedback(report.feedback));
    }
}
