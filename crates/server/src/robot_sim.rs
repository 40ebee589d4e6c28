//! `selfmotion robot-sim`: a simulated robot in its own process, on the other side of the
//! external-backend seam. It subscribes to the joint command service, steps a kinematic or rapier
//! arm once per period, and publishes the joint state — what a real-robot driver would do.

use std::time::{Duration, Instant};

use iceoryx2::prelude::*;

use crate::protocol::{JointCommandMsg, JointStateMsg, MAX_JOINTS};
use crate::serve::ServeError;
use crate::server_config::{BackendKind, ServerConfig};

/// Runs the simulated robot until SIGINT/SIGTERM or `max_duration`; returns the periods run.
/// `config.backend` picks the simulation (`external` is refused: this *is* the external robot).
pub fn robot_sim(config: &ServerConfig, max_duration: Option<Duration>) -> Result<u64, ServeError> {
    if config.backend == BackendKind::External {
        return Err(ServeError::Config(crate::ConfigError::InvalidValue {
            field: "backend",
            reason: "robot-sim simulates the robot: use rapier or kinematic".into(),
        }));
    }
    let chain = config.chain()?;
    let q0 = config.q_start(&chain)?;
    let mut robot = config
        .simulated_backend(&chain, &q0)?
        .expect("not external");
    set_log_level(LogLevel::Error);
    let node = NodeBuilder::new()
        .signal_handling_mode(SignalHandlingMode::HandleTerminationRequests)
        .create::<ipc::Service>()
        .map_err(|e| ServeError::Ipc(format!("node: {e:?}")))?;
    let name = |s: &str| -> Result<ServiceName, ServeError> {
        s.try_into().map_err(|e| ServeError::Ipc(format!("{e:?}")))
    };
    let commands = node
        .service_builder(&name(&config.services.joint_command)?)
        .publish_subscribe::<JointCommandMsg>()
        .open_or_create()
        .map_err(|e| ServeError::Ipc(format!("joint command service: {e:?}")))?
        .subscriber_builder()
        .create()
        .map_err(|e| ServeError::Ipc(format!("joint command subscriber: {e:?}")))?;
    let states = node
        .service_builder(&name(&config.services.joint_state)?)
        .publish_subscribe::<JointStateMsg>()
        .open_or_create()
        .map_err(|e| ServeError::Ipc(format!("joint state service: {e:?}")))?
        .publisher_builder()
        .create()
        .map_err(|e| ServeError::Ipc(format!("joint state publisher: {e:?}")))?;
    let period = Duration::from_secs_f64(config.period());
    let start = Instant::now();
    let mut deadline = start;
    let mut periods = 0;
    loop {
        deadline += period;
        let wait = deadline.saturating_duration_since(Instant::now());
        if node.wait(wait).is_err() || max_duration.is_some_and(|d| start.elapsed() >= d) {
            return Ok(periods);
        }
        let mut newest = None;
        while let Ok(Some(sample)) = commands.receive() {
            newest = Some(*sample.payload());
        }
        if let Some(cmd) = newest {
            let mut q = robot.state().q;
            let n = (cmd.dof as usize).min(robot.dof());
            q.as_mut_slice()[..n].copy_from_slice(&cmd.q[..n]);
            // A bad command is ignored (the robot keeps its last target), as a driver would.
            let _ = robot.command(&q);
        }
        let s = robot.advance()?;
        let mut msg = JointStateMsg {
            t: s.t,
            dof: robot.dof() as u32,
            collision: u32::from(s.collision),
            q: [0.0; MAX_JOINTS],
            qd: [0.0; MAX_JOINTS],
        };
        msg.q.copy_from_slice(s.q.as_slice());
        msg.qd.copy_from_slice(s.qd.as_slice());
        if let Ok(sample) = states.loan_uninit() {
            let _ = sample.write_payload(msg).send();
        }
        periods += 1;
    }
}
