//! Opening the iceoryx2 node and services — the only place a service is set up. Each side of
//! each seam gets one function: the server ([`ServerPorts`]), the server's side of the external
//! robot ([`RobotLinkPorts`]), the robot process ([`RobotPorts`]) and an operator client
//! ([`ClientPorts`]).

use std::time::{Duration, Instant};

use iceoryx2::node::NodeWaitFailure;
use iceoryx2::port::notifier::Notifier;
use iceoryx2::port::publisher::Publisher;
use iceoryx2::port::subscriber::Subscriber;
use iceoryx2::prelude::*;
use thiserror::Error;

use crate::config::ServiceNames;
use crate::cycle::{CycleReport, CycleSink};
use crate::wire::{
    FeedbackMsg, JointCommandMsg, MeasuredStateMsg, OperatorInputMsg, RobotStateMsg,
};

/// Largest subscriber buffer a client may ask for on the state and feedback services (one
/// second of states at 1 kHz), so a client polling slowly still sees every state.
pub const STATE_BUFFER: usize = 1024;

/// Why a node, service or port could not be opened.
#[derive(Debug, Error, Clone, PartialEq)]
#[non_exhaustive]
pub enum IpcError {
    /// iceoryx2 refused (node, service or port creation).
    #[error("iceoryx2: {what}: {reason}")]
    Ipc {
        /// What was being opened.
        what: &'static str,
        /// iceoryx2's error.
        reason: String,
    },
    /// Another server already publishes on these service names.
    #[error(
        "another selfmotion server is already running on service `{0}` (stop it, or set other [services] names)"
    )]
    AlreadyRunning(String),
    /// No server created the services within the timeout.
    #[error("no answer from a selfmotion server on `{service}` within {timeout:.3} s")]
    Timeout {
        /// The service waited on.
        service: String,
        /// The timeout, s.
        timeout: f64,
    },
}

fn ipc<E: std::fmt::Debug>(what: &'static str) -> impl FnOnce(E) -> IpcError {
    move |e| IpcError::Ipc {
        what,
        reason: format!("{e:?}"),
    }
}

fn name(s: &str) -> Result<ServiceName, IpcError> {
    s.try_into().map_err(ipc("service name"))
}

/// A node for this process (iceoryx2's log set to errors only), with iceoryx2's own signal
/// handling disabled: the processes that stop on SIGINT/SIGTERM install
/// [`handle_termination`](crate::signals::handle_termination) (read by [`wait_until`]), and a
/// client's process keeps its signals as they are.
pub fn open_node() -> Result<Node<ipc::Service>, IpcError> {
    set_log_level(LogLevel::Error);
    remove_dead_nodes();
    NodeBuilder::new()
        .signal_handling_mode(SignalHandlingMode::Disabled)
        .create::<ipc::Service>()
        .map_err(ipc("node"))
}

/// Removes the resources left by processes that died without closing their ports (a killed
/// server would otherwise keep its services "in use" and block a restart).
fn remove_dead_nodes() {
    let _ = Node::<ipc::Service>::list(Config::global_config(), |state| {
        if let NodeState::<ipc::Service>::Dead(view) = state {
            let _ = view.try_remove_stale_resources();
        }
        CallbackProgression::Continue
    });
}

/// Sleeps on `node` until `deadline`; returns `false` when SIGINT or SIGTERM asked the process
/// to stop ([`handle_termination`](crate::signals::handle_termination)). Any other signal that
/// interrupts the sleep is ignored and the sleep retried.
pub fn wait_until(node: &Node<ipc::Service>, deadline: Instant) -> bool {
    loop {
        if crate::signals::stop_requested() {
            return false;
        }
        let wait = deadline.saturating_duration_since(Instant::now());
        match node.wait(wait) {
            Ok(()) => return !crate::signals::stop_requested(),
            Err(NodeWaitFailure::TerminationRequest) => return false,
            // A signal interrupted the sleep: SIGINT/SIGTERM set the flag read above; anything
            // else (SIGCONT, SIGWINCH, …) is retried.
            Err(_) => {
                if Instant::now() >= deadline {
                    return !crate::signals::stop_requested();
                }
            }
        }
    }
}

/// The server's ports: operator input in, state and feedback out, the event notifier.
pub struct ServerPorts {
    /// Operator inputs.
    pub input: Subscriber<ipc::Service, OperatorInputMsg, ()>,
    state: Publisher<ipc::Service, RobotStateMsg, ()>,
    feedback: Publisher<ipc::Service, FeedbackMsg, ()>,
    notifier: Notifier<ipc::Service>,
}

impl std::fmt::Debug for ServerPorts {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("ServerPorts").finish_non_exhaustive()
    }
}

impl ServerPorts {
    /// Creates (or opens) the server's services; a second server on the same names is refused
    /// with [`IpcError::AlreadyRunning`]. At most `max_inputs` inputs are queued per cycle.
    pub fn open(
        node: &Node<ipc::Service>,
        names: &ServiceNames,
        max_inputs: usize,
    ) -> Result<Self, IpcError> {
        let state = node
            .service_builder(&name(&names.state)?)
            .publish_subscribe::<RobotStateMsg>()
            .max_publishers(1)
            .subscriber_max_buffer_size(STATE_BUFFER)
            .open_or_create()
            .map_err(ipc("state service"))?
            .publisher_builder()
            .create()
            .map_err(|_| IpcError::AlreadyRunning(names.state.clone()))?;
        let feedback = node
            .service_builder(&name(&names.feedback)?)
            .publish_subscribe::<FeedbackMsg>()
            .max_publishers(1)
            .subscriber_max_buffer_size(STATE_BUFFER)
            .open_or_create()
            .map_err(ipc("feedback service"))?
            .publisher_builder()
            .create()
            .map_err(|_| IpcError::AlreadyRunning(names.feedback.clone()))?;
        let input = node
            .service_builder(&name(&names.input)?)
            .publish_subscribe::<OperatorInputMsg>()
            .max_subscribers(1)
            .max_publishers(16)
            .subscriber_max_buffer_size(max_inputs)
            .enable_safe_overflow(true)
            .open_or_create()
            .map_err(ipc("input service"))?
            .subscriber_builder()
            .buffer_size(max_inputs)
            .create()
            .map_err(|_| IpcError::AlreadyRunning(names.input.clone()))?;
        let notifier = node
            .service_builder(&name(&names.event)?)
            .event()
            .open_or_create()
            .map_err(ipc("event service"))?
            .notifier_builder()
            .create()
            .map_err(ipc("event notifier"))?;
        Ok(ServerPorts {
            input,
            state,
            feedback,
            notifier,
        })
    }
}

/// Publishing is a sink of the cycle: state, feedback, then the event.
impl CycleSink for ServerPorts {
    fn cycle(&mut self, report: &CycleReport) {
        if let Ok(sample) = self.state.loan_uninit() {
            let _ = sample.write_payload(report.state).send();
        }
        if let Ok(sample) = self.feedback.loan_uninit() {
            let _ = sample.write_payload(report.feedback).send();
        }
        let _ = self.notifier.notify();
    }
}

type Factory<T> =
    iceoryx2::service::port_factory::publish_subscribe::PortFactory<ipc::Service, T, ()>;

/// The two services of the external-robot seam, opened (or created) from either side.
fn robot_services(
    node: &Node<ipc::Service>,
    names: &ServiceNames,
) -> Result<(Factory<JointCommandMsg>, Factory<MeasuredStateMsg>), IpcError> {
    let command = node
        .service_builder(&name(&names.joint_command)?)
        .publish_subscribe::<JointCommandMsg>()
        .open_or_create()
        .map_err(ipc("joint command service"))?;
    let state = node
        .service_builder(&name(&names.joint_state)?)
        .publish_subscribe::<MeasuredStateMsg>()
        .open_or_create()
        .map_err(ipc("joint state service"))?;
    Ok((command, state))
}

/// The server's side of the external robot: joint command out, measured state in.
pub struct RobotLinkPorts {
    /// Joint commands.
    pub command: Publisher<ipc::Service, JointCommandMsg, ()>,
    /// Measured states.
    pub state: Subscriber<ipc::Service, MeasuredStateMsg, ()>,
}

impl RobotLinkPorts {
    /// Opens (or creates) the joint command and joint state services.
    pub fn open(node: &Node<ipc::Service>, names: &ServiceNames) -> Result<Self, IpcError> {
        let (command, state) = robot_services(node, names)?;
        Ok(RobotLinkPorts {
            command: command
                .publisher_builder()
                .create()
                .map_err(ipc("joint command publisher"))?,
            state: state
                .subscriber_builder()
                .create()
                .map_err(ipc("joint state subscriber"))?,
        })
    }
}

/// The robot process's ports: joint command in, measured state out.
pub struct RobotPorts {
    /// Joint commands.
    pub command: Subscriber<ipc::Service, JointCommandMsg, ()>,
    /// Measured states.
    pub state: Publisher<ipc::Service, MeasuredStateMsg, ()>,
}

impl RobotPorts {
    /// Opens (or creates) the joint command and joint state services.
    pub fn open(node: &Node<ipc::Service>, names: &ServiceNames) -> Result<Self, IpcError> {
        let (command, state) = robot_services(node, names)?;
        Ok(RobotPorts {
            command: command
                .subscriber_builder()
                .create()
                .map_err(ipc("joint command subscriber"))?,
            state: state
                .publisher_builder()
                .create()
                .map_err(ipc("joint state publisher"))?,
        })
    }
}

/// An operator client's ports: input out, state and feedback in.
pub struct ClientPorts {
    /// Operator inputs.
    pub input: Publisher<ipc::Service, OperatorInputMsg, ()>,
    /// States.
    pub state: Subscriber<ipc::Service, RobotStateMsg, ()>,
    /// Feedback.
    pub feedback: Subscriber<ipc::Service, FeedbackMsg, ()>,
}

impl ClientPorts {
    /// Waits up to `timeout` for a server to create its services, then opens them, keeping the
    /// newest `buffer` states and feedbacks queued.
    pub fn open(
        node: &Node<ipc::Service>,
        names: &ServiceNames,
        timeout: Duration,
        buffer: usize,
    ) -> Result<Self, IpcError> {
        let start = Instant::now();
        let input_name = name(&names.input)?;
        let state_name = name(&names.state)?;
        let feedback_name = name(&names.feedback)?;
        let (input, state, feedback) = loop {
            let opened = (
                node.service_builder(&input_name)
                    .publish_subscribe::<OperatorInputMsg>()
                    .open(),
                node.service_builder(&state_name)
                    .publish_subscribe::<RobotStateMsg>()
                    .open(),
                node.service_builder(&feedback_name)
                    .publish_subscribe::<FeedbackMsg>()
                    .open(),
            );
            if let (Ok(i), Ok(s), Ok(f)) = opened {
                break (i, s, f);
            }
            if start.elapsed() >= timeout {
                return Err(IpcError::Timeout {
                    service: names.input.clone(),
                    timeout: timeout.as_secs_f64(),
                });
            }
            std::thread::sleep(Duration::from_millis(10));
        };
        Ok(ClientPorts {
            input: input
                .publisher_builder()
                .create()
                .map_err(ipc("input publisher (too many clients?)"))?,
            state: state
                .subscriber_builder()
                .buffer_size(buffer)
                .create()
                .map_err(ipc("state subscriber"))?,
            feedback: feedback
                .subscriber_builder()
                .buffer_size(buffer)
                .create()
                .map_err(ipc("feedback subscriber"))?,
        })
    }
}
