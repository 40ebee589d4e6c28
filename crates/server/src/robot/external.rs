//! A robot in another process: the command goes out, the measured state comes back — and is
//! checked before the core sees it.

use selfmotion_kinematics::{Chain, JointVector, joint_vector};

use super::{Backend, BackendError, check_command};
use crate::core::MeasuredState;
use crate::wire::{MAX_JOINTS, MeasuredStateMsg};

/// How far outside its position limits a measured joint may read before the state counts as
/// implausible, rad (encoder noise and the robot's own overshoot stay well inside).
pub const STATE_LIMIT_MARGIN: f64 = 0.05;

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
    /// The next state message received since the last call, if any; must not block.
    fn receive(&mut self) -> Option<MeasuredStateMsg>;
}

/// A backend whose robot lives behind an [`ExternalLink`]. `advance` publishes the pending
/// command and takes the newest state, which must be plausible: the model's number of joints,
/// finite positions within the limits (± [`STATE_LIMIT_MARGIN`]), finite velocities, and a robot
/// clock `t` that advances. Until the first such state arrives the robot counts as not
/// connected; an implausible state, or none that advances for longer than `timeout`, is a
/// [`BackendError`] (the cycle then holds the arm with `backend_fault`).
#[derive(Debug)]
pub struct ExternalBackend<L: ExternalLink> {
    link: L,
    dof: usize,
    lower: JointVector,
    upper: JointVector,
    timeout: f64,
    since_state: f64,
    connected: bool,
    state: MeasuredState,
    command: JointCommand,
}

impl<L: ExternalLink> ExternalBackend<L> {
    /// A backend for the robot `chain` describes, last known state `initial` (used until the
    /// robot connects), state timeout `timeout` (s).
    pub fn new(link: L, chain: &Chain, initial: MeasuredState, timeout: f64) -> Self {
        let dof = chain.dof();
        ExternalBackend {
            link,
            dof,
            lower: joint_vector(chain.lower()),
            upper: joint_vector(chain.upper()),
            timeout,
            since_state: 0.0,
            connected: false,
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

    /// Whether a plausible state has arrived since the robot last went silent.
    pub fn connected(&self) -> bool {
        self.connected
    }

    /// Checks one state message against the model.
    fn check(&self, msg: &MeasuredStateMsg) -> Result<MeasuredState, BackendError> {
        let got = msg.dof as usize;
        if got != self.dof || got > MAX_JOINTS {
            return Err(BackendError::DofMismatch {
                expected: self.dof,
                got,
            });
        }
        if !msg.t.is_finite() {
            return Err(BackendError::InvalidState("non-finite robot time"));
        }
        for i in 0..self.dof {
            let q = msg.q[i];
            if !q.is_finite() {
                return Err(BackendError::InvalidState("non-finite joint position"));
            }
            if !msg.qd[i].is_finite() {
                return Err(BackendError::InvalidState("non-finite joint velocity"));
            }
            if q < self.lower[i] - STATE_LIMIT_MARGIN || q > self.upper[i] + STATE_LIMIT_MARGIN {
                return Err(BackendError::OutOfLimits { joint: i, value: q });
            }
        }
        Ok(msg.to_measured())
    }
}

impl<L: ExternalLink> Backend for ExternalBackend<L> {
    fn dof(&self) -> usize {
        self.dof
    }

    fn state(&self) -> MeasuredState {
        self.state
    }

    fn command(&mut self, q: &JointVector) -> Result<(), BackendError> {
        check_command(q, self.dof)?;
        self.command.q = *q;
        Ok(())
    }

    fn advance(&mut self, dt: f64) -> Result<MeasuredState, BackendError> {
        self.command.seq += 1;
        self.command.t += dt;
        if self.connected {
            self.link.publish(&self.command);
        }
        self.since_state += dt;
        let mut fresh = None;
        let mut repeated = false;
        while let Some(msg) = self.link.receive() {
            let state = self.check(&msg)?;
            if self.connected && state.t <= self.state.t && fresh.is_none() {
                // The same state again (or an older one): the robot is not advancing.
                repeated = true;
                continue;
            }
            fresh = Some(state);
        }
        if let Some(s) = fresh {
            self.state = s;
            self.since_state = 0.0;
            self.connected = true;
        }
        if !self.connected {
            return Err(BackendError::NotConnected);
        }
        if self.since_state > self.timeout {
            // Silent for too long: the robot must connect again (and the core re-syncs).
            self.connected = false;
            return Err(if repeated {
                BackendError::StateNotAdvancing {
                    elapsed: self.since_state,
                }
            } else {
                BackendError::StateTimeout {
                    elapsed: self.since_state,
                }
            });
        }
        Ok(self.state)
    }
}
