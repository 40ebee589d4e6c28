//! An operator client of a running `selfmotion serve`: publishes operator inputs and reads the
//! latest state and feedback over iceoryx2 (used by the Python package and the console gateway).

use std::time::{Duration, Instant};

use iceoryx2::port::publisher::Publisher;
use iceoryx2::port::subscriber::Subscriber;
use iceoryx2::prelude::*;
use selfmotion_kinematics::Chain;
use thiserror::Error;

use super::services::{ClientPorts, IpcError, open_node};
use crate::config::ServiceNames;
use crate::core::input::{Hand, OperatorInput};
use crate::wire::{FeedbackMsg, OperatorInputMsg, RobotStateMsg, State, StateError};

/// How many of the newest states and feedbacks a client keeps queued between two reads: a quarter
/// second at 1 kHz, so a reader descheduled on a busy machine still sees a one-cycle haptic pulse.
const CLIENT_BUFFER: usize = 256;

/// How often a waiting read polls, a compromise between latency and CPU.
const POLL: Duration = Duration::from_micros(200);

/// Why a client call failed.
#[derive(Debug, Error)]
#[non_exhaustive]
pub enum ClientError {
    /// No server answered within the timeout.
    #[error("no answer from a selfmotion server on `{service}` within {timeout:.3} s")]
    Timeout {
        /// The service waited on.
        service: String,
        /// The timeout, s.
        timeout: f64,
    },
    /// A bad argument.
    #[error("invalid argument `{name}`: {reason}")]
    InvalidArgument {
        /// The argument.
        name: &'static str,
        /// What is wrong with it.
        reason: String,
    },
    /// The server's state does not fit this client's robot model.
    #[error(transparent)]
    State(#[from] StateError),
    /// iceoryx2 failed.
    #[error("iceoryx2: {0}")]
    Ipc(String),
}

impl From<IpcError> for ClientError {
    fn from(e: IpcError) -> Self {
        match e {
            IpcError::Timeout { service, timeout } => ClientError::Timeout { service, timeout },
            other => ClientError::Ipc(other.to_string()),
        }
    }
}

fn ipc<E: std::fmt::Debug>(what: &'static str) -> impl Fn(E) -> ClientError {
    move |e| ClientError::Ipc(format!("{what}: {e:?}"))
}

/// A connected operator client.
pub struct Client {
    // Field order is drop order: ports before the node that owns them.
    input: Publisher<ipc::Service, OperatorInputMsg, ()>,
    state: Subscriber<ipc::Service, RobotStateMsg, ()>,
    feedback: Subscriber<ipc::Service, FeedbackMsg, ()>,
    _node: Node<ipc::Service>,
    services: ServiceNames,
    chain: Chain,
    timeout: Duration,
    client_id: u64,
    seq: u64,
    epoch: Instant,
    last_state: Option<RobotStateMsg>,
    last_feedback: Option<FeedbackMsg>,
    fresh_state: bool,
    fresh_feedback: bool,
    pending_haptic: Option<FeedbackMsg>,
}

impl std::fmt::Debug for Client {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Client")
            .field("client_id", &self.client_id)
            .field("seq", &self.seq)
            .field("input", &self.services.input)
            .finish()
    }
}

impl Client {
    /// Connects to the services `services`, waiting up to `timeout` for the server to create
    /// them. `chain` is the server's robot model (for the measured flange pose).
    pub fn connect(
        services: &ServiceNames,
        timeout: Duration,
        chain: Chain,
    ) -> Result<Client, ClientError> {
        if timeout.is_zero() {
            return Err(ClientError::InvalidArgument {
                name: "timeout",
                reason: "must be positive".into(),
            });
        }
        let node = open_node().map_err(ClientError::from)?;
        let ports = ClientPorts::open(&node, services, timeout, CLIENT_BUFFER)?;
        Ok(Client {
            input: ports.input,
            state: ports.state,
            feedback: ports.feedback,
            _node: node,
            services: services.clone(),
            chain,
            timeout,
            client_id: random_client_id(),
            seq: 0,
            epoch: Instant::now(),
            last_state: None,
            last_feedback: None,
            fresh_state: false,
            fresh_feedback: false,
            pending_haptic: None,
        })
    }

    /// This client's id on the wire.
    pub fn client_id(&self) -> u64 {
        self.client_id
    }

    /// The robot model states are decoded with.
    pub fn chain(&self) -> &Chain {
        &self.chain
    }

    /// Publishes one operator input (a `None` hand is untracked; `group` 0-based) and returns
    /// its sequence number. The server validates it; a refusal shows in the next state's status.
    pub fn send(
        &mut self,
        right: Option<Hand>,
        left: Option<Hand>,
        group: Option<usize>,
    ) -> Result<u64, ClientError> {
        self.seq += 1;
        let input = OperatorInput {
            seq: self.seq,
            timestamp: self.epoch.elapsed().as_secs_f64(),
            right: right.unwrap_or(Hand::ABSENT),
            left: left.unwrap_or(Hand::ABSENT),
            group,
        };
        self.send_message(OperatorInputMsg::from_input(&input, self.client_id))?;
        Ok(self.seq)
    }

    /// Gives control back at once (an input with the `RELEASE` flag), so another client may take
    /// it without waiting for this client's lease to end.
    pub fn release(&mut self) -> Result<(), ClientError> {
        self.seq += 1;
        let input = OperatorInput {
            seq: self.seq,
            timestamp: self.epoch.elapsed().as_secs_f64(),
            right: Hand::ABSENT,
            left: Hand::ABSENT,
            group: None,
        };
        let mut msg = OperatorInputMsg::from_input(&input, self.client_id);
        msg.flags = OperatorInputMsg::RELEASE;
        self.send_message(msg)
    }

    /// Publishes a prepared input message as it is (the console gateway relays through this).
    pub fn send_message(&mut self, msg: OperatorInputMsg) -> Result<(), ClientError> {
        let sample = self.input.loan_uninit().map_err(ipc("loan"))?;
        sample.write_payload(msg).send().map_err(ipc("send"))?;
        Ok(())
    }

    /// Takes every queued state and feedback, keeping the newest of each.
    pub fn poll(&mut self) -> Result<(), ClientError> {
        while let Some(s) = self.state.receive().map_err(ipc("receive state"))? {
            self.last_state = Some(*s.payload());
            self.fresh_state = true;
        }
        while let Some(f) = self.feedback.receive().map_err(ipc("receive feedback"))? {
            let msg = *f.payload();
            if msg.haptic_hand >= 0 {
                // Pulses are edge-triggered per cycle: keep one until it is taken.
                self.pending_haptic = Some(msg);
            }
            self.last_feedback = Some(msg);
            self.fresh_feedback = true;
        }
        Ok(())
    }

    /// The newest state received so far without waiting (after [`Client::poll`]).
    pub fn latest_state(&self) -> Option<&RobotStateMsg> {
        self.last_state.as_ref()
    }

    /// The newest feedback received so far without waiting.
    pub fn latest_feedback(&self) -> Option<&FeedbackMsg> {
        self.last_feedback.as_ref()
    }

    /// The last feedback message that requested a haptic pulse since the previous call (pulses
    /// last one cycle on the wire, so a slow reader would miss them in [`Client::feedback`]).
    pub fn take_haptic(&mut self) -> Option<FeedbackMsg> {
        self.pending_haptic.take()
    }

    /// Polls until `take` yields something or the timeout passes (then a timeout on `service`).
    fn wait_for<T>(
        &mut self,
        service: fn(&ServiceNames) -> &String,
        mut take: impl FnMut(&mut Self) -> Option<T>,
    ) -> Result<T, ClientError> {
        let start = Instant::now();
        loop {
            self.poll()?;
            if let Some(v) = take(self) {
                return Ok(v);
            }
            if start.elapsed() >= self.timeout {
                return Err(ClientError::Timeout {
                    service: service(&self.services).clone(),
                    timeout: self.timeout.as_secs_f64(),
                });
            }
            std::thread::sleep(POLL);
        }
    }

    /// Waits up to the timeout for a state newer than the last one returned.
    pub fn wait_state(&mut self) -> Result<RobotStateMsg, ClientError> {
        self.wait_for(
            |s| &s.state,
            |c| {
                std::mem::take(&mut c.fresh_state)
                    .then_some(c.last_state)
                    .flatten()
            },
        )
    }

    /// The newest state, decoded (waits up to the timeout for one newer than the last).
    pub fn state(&mut self) -> Result<State, ClientError> {
        let state = self.wait_state()?;
        Ok(State::from_messages(
            &state,
            self.last_feedback.as_ref(),
            &self.chain,
        )?)
    }

    /// Waits up to the timeout for a feedback message newer than the last one returned.
    pub fn feedback(&mut self) -> Result<FeedbackMsg, ClientError> {
        self.wait_for(
            |s| &s.feedback,
            |c| {
                std::mem::take(&mut c.fresh_feedback)
                    .then_some(c.last_feedback)
                    .flatten()
            },
        )
    }
}

/// 64 random bits, drawn afresh for every client: std's hasher keys come from the operating
/// system's random source, so another local process cannot guess an id from the process id and
/// the clock (it could still copy one it reads: the local IPC is not authenticated — see
/// `docs/safety.md`, "Who may send input").
fn random_client_id() -> u64 {
    use std::hash::{BuildHasher, Hasher};
    let mut h = std::collections::hash_map::RandomState::new().build_hasher();
    h.write_u128(
        std::time::SystemTime::now()
            .duration_since(std::time::UNIX_EPOCH)
            .map_or(0, |d| d.as_nanos()),
    );
    h.finish()
}

#[cfg(test)]
mod tests {
    #[test]
    fn client_ids_are_drawn_at_random_not_from_the_process_and_the_clock() {
        let ids: std::collections::BTreeSet<u64> =
            (0..1000).map(|_| super::random_client_id()).collect();
        assert_eq!(ids.len(), 1000, "no two alike");
        // The old scheme put the process id in the high half: none of these share it.
        let pid = u64::from(std::process::id());
        assert!(ids.iter().filter(|id| *id >> 32 == pid).count() <= 1);
        // Roughly half the bits set on average: random, not counters.
        let ones: u32 = ids.iter().map(|id| id.count_ones()).sum();
        let mean = f64::from(ones) / 1000.0;
        assert!((28.0..36.0).contains(&mean), "{mean}");
    }
}
