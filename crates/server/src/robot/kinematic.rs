//! Ideal position-controlled joints.

use selfmotion_kinematics::{Chain, JointVector, joint_vector};

use super::{Backend, BackendError, check_command};
use crate::core::MeasuredState;

/// Joints that move towards the command at up to their URDF velocity limit each period, and
/// never past their position limits. Deterministic.
#[derive(Debug, Clone)]
pub struct KinematicBackend {
    lower: JointVector,
    upper: JointVector,
    velocity: JointVector,
    dof: usize,
    state: MeasuredState,
    target: JointVector,
}

impl KinematicBackend {
    /// Joints of `chain` at `q0` (clamped into the limits).
    pub fn new(chain: &Chain, q0: &[f64]) -> Self {
        let dof = chain.dof();
        let (lower, upper) = (joint_vector(chain.lower()), joint_vector(chain.upper()));
        let mut state = MeasuredState::at_rest(q0);
        for i in 0..dof {
            state.q[i] = state.q[i].clamp(lower[i], upper[i]);
        }
        KinematicBackend {
            lower,
            upper,
            velocity: joint_vector(chain.velocity_limits()),
            dof,
            target: state.q,
            state,
        }
    }
}

impl Backend for KinematicBackend {
    fn dof(&self) -> usize {
        self.dof
    }

    fn state(&self) -> MeasuredState {
        self.state
    }

    fn command(&mut self, q: &JointVector) -> Result<(), BackendError> {
        check_command(q, self.dof)?;
        for i in 0..self.dof {
            self.target[i] = q[i].clamp(self.lower[i], self.upper[i]);
        }
        Ok(())
    }

    fn advance(&mut self, dt: f64) -> Result<MeasuredState, BackendError> {
        if !(dt.is_finite() && dt > 0.0) {
            return Ok(self.state);
        }
        for i in 0..self.dof {
            let max = self.velocity[i] * dt;
            let step = (self.target[i] - self.state.q[i]).clamp(-max, max);
            self.state.q[i] += step;
            self.state.qd[i] = step / dt;
        }
        self.state.t += dt;
        Ok(self.state)
    }
}
