//! `selfmotion robot-sim`: a simulated robot in its own process, on the other side of the
//! external-backend seam. It subscribes to the joint command service, steps a kinematic or rapier
//! arm once per period, and publishes the joint state — what a real-robot driver would do.

use std::time::{Duration, Instant};

use super::build::simulated_backend;
use super::serve::ServeError;
use super::signals::handle_termination;
use crate::config::ServerConfig;
use crate::core::config::ConfigError;
use crate::ipc::services::{RobotPorts, open_node, wait_until};
use crate::wire::{MAX_JOINTS, MeasuredStateMsg};

/// Runs the simulated robot until SIGINT/SIGTERM or `max_duration` (other signals are
/// ignored); returns the periods run. `ready` gets the start line once the signal handling is in
/// place and the ports are open (a signal sent after that line is handled as documented).
/// `config.backend` picks the simulation (`external` is refused: this *is* the external robot).
pub fn robot_sim(
    config: &ServerConfig,
    max_duration: Option<Duration>,
    ready: impl FnOnce(&str),
) -> Result<u64, ServeError> {
    // Signal handling before anything else: only SIGINT and SIGTERM stop it.
    handle_termination();
    let chain = config.chain()?;
    let q0 = config.q_start(&chain)?;
    let mut robot = simulated_backend(config, &chain, &q0)?.ok_or_else(|| {
        ServeError::Config(ConfigError::InvalidValue {
            field: "backend",
            reason: "robot-sim simulates the robot: use rapier or kinematic".into(),
        })
    })?;
    let node = open_node()?;
    let ports = RobotPorts::open(&node, &config.services)?;
    ready(&format!(
        "robot-sim: {} arm on `{}` → `{}`",
        config.backend, config.services.joint_command, config.services.joint_state
    ));
    let period = Duration::from_secs_f64(config.period());
    let start = Instant::now();
    let mut deadline = start;
    let mut periods = 0;
    loop {
        deadline += period;
        if deadline < Instant::now() {
            // Late (the process was stopped): carry on from now, do not catch up.
            deadline = Instant::now();
        }
        if !wait_until(&node, deadline) || max_duration.is_some_and(|d| start.elapsed() >= d) {
            return Ok(periods);
        }
        let mut newest = None;
        while let Ok(Some(sample)) = ports.command.receive() {
            newest = Some(*sample.payload());
        }
        if let Some(cmd) = newest {
            let mut q = robot.state().q;
            let n = (cmd.dof as usize).min(robot.dof());
            q.as_mut_slice()[..n].copy_from_slice(&cmd.q[..n]);
            // A bad command is ignored (the robot keeps its last target), as a driver would.
            let _ = robot.command(&q);
        }
        let s = robot.advance(config.period())?;
        let mut msg = MeasuredStateMsg {
            t: s.t,
            dof: robot.dof() as u32,
            collision: u32::from(s.collision),
            q: [0.0; MAX_JOINTS],
            qd: [0.0; MAX_JOINTS],
        };
        msg.q.copy_from_slice(s.q.as_slice());
        msg.qd.copy_from_slice(s.qd.as_slice());
        if let Ok(sample) = ports.state.loan_uninit() {
            let _ = sample.write_payload(msg).send();
        }
        periods += 1;
    }
}
