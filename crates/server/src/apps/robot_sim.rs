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

/// What a `robot-sim` run saw.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct RobotSimSummary {
    /// Periods run.
    pub periods: u64,
    /// Commands refused as a robot controller would refuse them — a joint farther from the
    /// last accepted command than its velocity limit allows over the time between the two
    /// (the commands' own server time, at least one period; 10 % margin), outside its position
    /// limits, or not a number. The arm keeps its target.
    pub rejected: u64,
}

/// Runs the simulated robot until SIGINT/SIGTERM or `max_duration` (other signals are
/// ignored); what it saw. `ready` gets the start line once the signal handling is in
/// place and the ports are open (a signal sent after that line is handled as documented).
/// `config.backend` picks the simulation (`external` is refused: this *is* the external robot).
pub fn robot_sim(
    config: &ServerConfig,
    max_duration: Option<Duration>,
    ready: impl FnOnce(&str),
) -> Result<RobotSimSummary, ServeError> {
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
    let offset = config.simulation.reading_offset(chain.dof())?;
    // What the simulated controller holds: the start pose, then every command it accepted.
    let mut setpoint = robot.state().q;
    let node = open_node()?;
    let ports = RobotPorts::open(&node, &config.services)?;
    ready(&format!(
        "robot-sim: {} arm on `{}` → `{}`",
        config.backend, config.services.joint_command, config.services.joint_state
    ));
    let period = Duration::from_secs_f64(config.period());
    let start = Instant::now();
    let mut deadline = start;
    let mut summary = RobotSimSummary::default();
    let check = super::build::ControllerCheck::of(&chain);
    // The server time of the last accepted command (a later one may step that long's worth).
    let mut accepted_at: Option<f64> = None;
    loop {
        deadline += period;
        if deadline < Instant::now() {
            // Late (the process was stopped): carry on from now, do not catch up.
            deadline = Instant::now();
        }
        if !wait_until(&node, deadline) || max_duration.is_some_and(|d| start.elapsed() >= d) {
            return Ok(summary);
        }
        let mut newest = None;
        while let Ok(Some(sample)) = ports.command.receive() {
            newest = Some(*sample.payload());
        }
        if let Some(cmd) = newest {
            let mut q = robot.state().q;
            let n = (cmd.dof as usize).min(robot.dof());
            q.as_mut_slice()[..n].copy_from_slice(&cmd.q[..n]);
            // The controller's own check; a bad command is refused (the robot keeps its last
            // target), as a driver would.
            let gap = accepted_at.map_or(config.period(), |t| (cmd.t - t).max(config.period()));
            if check.refuses(&setpoint, &q, gap) {
                summary.rejected += 1;
            } else if robot.command(&q).is_ok() {
                setpoint = q;
                accepted_at = Some(cmd.t);
            }
        }
        let s = robot.advance(config.period())?;
        let mut msg = MeasuredStateMsg {
            t: s.t,
            dof: robot.dof() as u32,
            collision: u32::from(s.collision),
            q: [0.0; MAX_JOINTS],
            qd: [0.0; MAX_JOINTS],
            setpoint: [0.0; MAX_JOINTS],
            has_setpoint: 1,
            compliant: u32::from(config.simulation.compliant),
        };
        // The reading (with the configured offset: a biased encoder) and the setpoint.
        msg.q.copy_from_slice((s.q + offset).as_slice());
        msg.qd.copy_from_slice(s.qd.as_slice());
        msg.setpoint.copy_from_slice(setpoint.as_slice());
        if let Ok(sample) = ports.state.loan_uninit() {
            let _ = sample.write_payload(msg).send();
        }
        summary.periods += 1;
    }
}
