//! The robot's measured state, as the core consumes it.

use selfmotion_kinematics::{JointVector, joint_vector};

/// The robot's measured joint state, as a backend reports it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MeasuredState {
    /// Joint positions, radians (first `dof` entries).
    pub q: JointVector,
    /// Joint velocities, rad/s.
    pub qd: JointVector,
    /// Backend time, seconds.
    pub t: f64,
    /// Whether links touch the ground or each other.
    pub collision: bool,
    /// Whether the backend failed this period (an external robot went silent); the core holds.
    pub backend_fault: bool,
}

impl MeasuredState {
    /// A state at rest at joint positions `q` (at most [`MAX_DOF`](selfmotion_kinematics::MAX_DOF) values).
    pub fn at_rest(q: &[f64]) -> Self {
        MeasuredState {
            q: joint_vector(q),
            qd: JointVector::zeros(),
            t: 0.0,
            collision: false,
            backend_fault: false,
        }
    }
}
