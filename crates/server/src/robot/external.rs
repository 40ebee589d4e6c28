//! A robot in another process: the command goes out, the measured state comes back.

use selfmotion_kinematics::JointVector;

use super::{Backend, BackendError, check_command};
use crate::core::MeasuredState;

/// The joint command sent to an external robot.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct JointCommand {
    /// Joint positions, radians.
    pub q: JointVector,
    /// Number of valid entries.
    pub dof: usize,
    /// Sender time, seconds.
    pub t: f64,
    /// Strictly increasing per command.
    pub seq: u64,
}

/// The transport to the external robot process (iceoryx2 publish–subscribe in the server).
pub trait ExternalLink {
    /// Publishes a command; must not block.
    fn publish(&mut self, command: &JointCommand);
    /// The newest state received since the last call, if any; must not block.
    fn receive(&mut self) -> Option<MeasuredState>;
}

/// A backend whose robot lives behind an [`ExternalLink`]. `advance` publishes the pending
/// command, picks up the newest state and reports [`BackendError::StateTimeout`] once no state
/// has arrived for longer than `timeout` (the control loop then holds).
#[derive(Debug)]
pub struct ExternalBackend<L: ExternalLink> {
    link: L,
    dof: usize,
    dt: f64,
    timeout: f64,
    since_state: f64,
    state: MeasuredState,
    command: JointCommand,
}

impl<L: ExternalLink> ExternalBackend<L> {
    /// A backend for `dof` joints, last known state `initial`, period `dt`, state timeout `timeout` (s).
    pub fn new(link: L, dof: usize, initial: MeasuredState, dt: f64, timeout: f64) -> Self {
        ExternalBackend {
            link,
            dof,
            dt,
            timeout,
            since_state: 0.0,
            command: JointCommand {
                q: initial.q,
                dof,
                t: 0.0,
                seq: 0,
            },
            state: initial,
        }
    }

    /// The transport.
    pub fn link(&self) -> &L {
        &self.link
    }

    /// The transport, mutably.
    pub fn link_mut(&mut self) -> &mut L {
        &mut self.link
    }
}

impl<L: ExternalLink> Backend for ExternalBackend<L> {
    fn dof(&self) -> usize {
        self.dof
    }

    fn period(&self) -> f64 {
        self.dt
    }

    fn state(&self) -> MeasuredState {
        self.state
    }

    fn command(&mut self, q: &JointVector) -> Result<(), BackendError> {
        check_command(q, self.dof)?;
        self.command.q = *q;
        Ok(())
    }

    fn advance(&mut self) -> Result<MeasuredState, BackendError> {
        self.command.seq += 1;
        self.command.t += self.dt;
        self.link.publish(&self.command);
        self.since_state += self.dt;
        let mut newest = None;
        while let Some(s) = self.link.receive() {
            newest = Some(s);
        }
        if let Some(s) = newest {
            if s.q.iter().take(self.dof).any(|v| !v.is_finite()) {
                return Err(BackendError::InvalidState("non-finite joint position"));
            }
            self.state = s;
            self.since_state = 0.0;
        }
        if self.since_state > self.timeout {
            return Err(BackendError::StateTimeout {
                elapsed: self.since_state,
            });
        }
        Ok(self.state)
    }
}
