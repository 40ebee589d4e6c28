//! An offline session: the full control core and a simulated backend stepped in-process,
//! deterministically, one control period per [`Session::step`] — for scripts, studies and tests.
//!
//! ```
//! use selfmotion_server::Hand;
//! use selfmotion_server::config::{BackendKind, ServerConfig};
//! use selfmotion_server::apps::session::SessionBuilder;
//!
//! let mut config = ServerConfig::default();
//! config.backend = BackendKind::Kinematic;
//! let mut session = SessionBuilder::new(config).build().unwrap();
//! // The clutch engages on a press edge: the hand comes in released, then presses.
//! let released = Hand::at([0.3, -0.2, 1.0], [0.0, 0.0, 0.0, 1.0], 0.0);
//! session.step(Some(released), None, None, 1).unwrap();
//! let hand = Hand::at([0.3, -0.2, 1.0], [0.0, 0.0, 0.0, 1.0], 1.0);
//! let first = session.step(Some(hand), None, None, 1).unwrap();
//! // The hand rises 5 cm in 0.1 s (a hand, not a glitch: those are refused), then holds.
//! for k in 1..=100 {
//!     let z = 1.0 + 0.05 * f64::from(k) / 100.0;
//!     session.step(Some(Hand::at([0.3, -0.2, z], [0.0, 0.0, 0.0, 1.0], 1.0)), None, None, 1).unwrap();
//! }
//! let moved = Hand::at([0.3, -0.2, 1.05], [0.0, 0.0, 0.0, 1.0], 1.0);
//! let last = session.step(Some(moved), None, None, 400).unwrap();
//! let dz = last.flange.translation.z - first.flange.translation.z;
//! assert!((dz - 0.05).abs() < 1e-3);
//! ```

use std::collections::BTreeMap;
use std::path::PathBuf;

use selfmotion_kinematics::Chain;
use thiserror::Error;

use super::build::{recording_setup, simulated_backend};
use crate::config::ServerConfig;
use crate::core::config::ConfigError;
use crate::core::input::{Hand, OperatorInput};
use crate::cycle::Cycle;
use crate::record::{Offline, Recorder, RecorderError, RecordingSummary};
use crate::robot::BackendError;
use crate::wire::{FeedbackMsg, State, StateError};

/// The most periods one [`Session::step`] call may advance.
pub const MAX_PERIODS_PER_STEP: usize = 1_000_000;

/// Why a session could not be built or stepped.
#[derive(Debug, Error)]
#[non_exhaustive]
pub enum SessionError {
    /// The configuration is invalid.
    #[error(transparent)]
    Config(#[from] ConfigError),
    /// The backend could not be built or failed.
    #[error(transparent)]
    Backend(#[from] BackendError),
    /// The recording failed.
    #[error(transparent)]
    Recorder(#[from] RecorderError),
    /// A state could not be decoded (a bug if it happens here).
    #[error(transparent)]
    State(#[from] StateError),
    /// `backend = "external"` needs a running server; sessions simulate.
    #[error("a session simulates the robot: use backend \"kinematic\" or \"rapier\"")]
    ExternalBackend,
    /// A bad argument.
    #[error("invalid argument `{name}`: {reason}")]
    InvalidArgument {
        /// The argument.
        name: &'static str,
        /// What is wrong with it.
        reason: String,
    },
    /// The session was finished.
    #[error("the session is finished")]
    Finished,
}

/// Builds a [`Session`].
#[derive(Debug, Clone)]
pub struct SessionBuilder {
    config: ServerConfig,
    q0: Option<Vec<f64>>,
    record: Option<PathBuf>,
    record_every: u64,
    metadata: BTreeMap<String, String>,
}

impl SessionBuilder {
    /// A session with `config` (backend, robot, teleop, simulation and loop rate are used).
    pub fn new(config: ServerConfig) -> Self {
        SessionBuilder {
            config,
            q0: None,
            record: None,
            record_every: 1,
            metadata: BTreeMap::new(),
        }
    }

    /// Start joint positions, rad (default: the configuration's start).
    pub fn q0(mut self, q0: Vec<f64>) -> Self {
        self.q0 = Some(q0);
        self
    }

    /// Records every period to an MCAP file at `path`.
    pub fn record(mut self, path: impl Into<PathBuf>) -> Self {
        self.record = Some(path.into());
        self
    }

    /// Records only every `n`-th period (default 1: every period; 10 at 1 kHz gives the thesis'
    /// 100 Hz sampling). `/input`, `/state` and `/feedback` stay aligned.
    pub fn record_every(mut self, n: u64) -> Self {
        self.record_every = n;
        self
    }

    /// Adds a key/value pair to the recording's `selfmotion.session` metadata record (on top of
    /// the configuration's `[recording] metadata`).
    pub fn metadata(mut self, key: impl Into<String>, value: impl Into<String>) -> Self {
        self.metadata.insert(key.into(), value.into());
        self
    }

    /// Builds the robot model, the core and the backend, and opens the recording.
    pub fn build(self) -> Result<Session, SessionError> {
        if self.record_every == 0 {
            return Err(SessionError::InvalidArgument {
                name: "record_every",
                reason: "must be at least 1".into(),
            });
        }
        let chain = self.config.chain()?;
        let q0 = match self.q0 {
            Some(q) => {
                if q.len() != chain.dof() {
                    return Err(SessionError::InvalidArgument {
                        name: "q0",
                        reason: format!("needs {} values, got {}", chain.dof(), q.len()),
                    });
                }
                for (i, (v, j)) in q.iter().zip(chain.joints()).enumerate() {
                    if !v.is_finite() || *v < j.limits.lower || *v > j.limits.upper {
                        return Err(SessionError::InvalidArgument {
                            name: "q0",
                            reason: format!(
                                "joint {i} = {v} rad is not within its limits [{}, {}]",
                                j.limits.lower, j.limits.upper
                            ),
                        });
                    }
                }
                q
            }
            None => self.config.q_start(&chain)?,
        };
        let teleop = self.config.teleop(&chain, &self.config.teleop)?;
        let backend =
            simulated_backend(&self.config, &chain, &q0)?.ok_or(SessionError::ExternalBackend)?;
        let mut setup = recording_setup(&self.config, &chain, &[]);
        setup.metadata.extend(self.metadata);
        let recorder = match &self.record {
            Some(path) => Some(Recorder::start_with(path, &chain, &setup)?),
            None => None,
        };
        let dt = self.config.period();
        Ok(Session {
            chain,
            cycle: Cycle::new(teleop, backend),
            recorder,
            record_every: self.record_every,
            dt,
            seq: 0,
            last_feedback: None,
            finished: false,
        })
    }
}

/// The control core and a simulated robot, stepped in-process.
pub struct Session {
    chain: Chain,
    cycle: Cycle,
    recorder: Option<Recorder>,
    record_every: u64,
    dt: f64,
    seq: u64,
    last_feedback: Option<FeedbackMsg>,
    finished: bool,
}

impl std::fmt::Debug for Session {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Session")
            .field("dof", &self.chain.dof())
            .field("dt", &self.dt)
            .field("cycle", &self.cycle.cycles())
            .field("recording", &self.recorder.is_some())
            .finish()
    }
}

impl Session {
    /// The robot model.
    pub fn chain(&self) -> &Chain {
        &self.chain
    }

    /// The control period, s.
    pub fn period(&self) -> f64 {
        self.dt
    }

    /// Simulated time, s.
    pub fn time(&self) -> f64 {
        self.cycle.cycles() as f64 * self.dt
    }

    /// Runs `periods` control periods with the same operator input (a hand that is `None` is
    /// untracked; `group` is 0-based) and returns the state after the last one. Each period
    /// counts as a new input, as from a controller sampled at the loop rate. Invalid input is
    /// refused by the core (the arm holds, the status says why), as in the server.
    pub fn step(
        &mut self,
        right: Option<Hand>,
        left: Option<Hand>,
        group: Option<usize>,
        periods: usize,
    ) -> Result<State, SessionError> {
        if self.finished {
            return Err(SessionError::Finished);
        }
        if periods == 0 || periods > MAX_PERIODS_PER_STEP {
            return Err(SessionError::InvalidArgument {
                name: "periods",
                reason: format!("must lie in 1..={MAX_PERIODS_PER_STEP}, got {periods}"),
            });
        }
        let mut last = None;
        for _ in 0..periods {
            self.seq += 1;
            let t = (self.cycle.cycles() + 1) as f64 * self.dt;
            let input = OperatorInput {
                seq: self.seq,
                timestamp: t,
                right: right.unwrap_or(Hand::ABSENT),
                left: left.unwrap_or(Hand::ABSENT),
                group,
            };
            // Offline and faster than real time: a recording waits for the writer rather than drop.
            let mut recording = self
                .recorder
                .as_mut()
                .map(|r| Offline::new(r, self.record_every));
            let report = self.cycle.run_offline(&input, self.dt, &mut recording);
            if let Some(e) = &report.backend_error {
                return Err(e.clone().into());
            }
            self.last_feedback = Some(report.feedback);
            last = Some(report.state);
        }
        let state = last.expect("periods ≥ 1");
        Ok(State::from_messages(
            &state,
            self.last_feedback.as_ref(),
            &self.chain,
        )?)
    }

    /// The operator feedback of the last period (`None` before the first step).
    pub fn feedback(&self) -> Option<FeedbackMsg> {
        self.last_feedback
    }

    /// Ends the session and closes the recording, if any (a session that is dropped closes it too).
    pub fn finish(&mut self) -> Result<Option<RecordingSummary>, SessionError> {
        self.finished = true;
        match self.recorder.take() {
            Some(r) => Ok(Some(r.finish()?)),
            None => Ok(None),
        }
    }
}

impl Drop for Session {
    fn drop(&mut self) {
        if let Some(r) = self.recorder.take() {
            let _ = r.finish();
        }
    }
}
