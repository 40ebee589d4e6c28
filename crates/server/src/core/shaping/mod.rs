//! Command shaping, after the controllers and before the robot, in every mode: the step the
//! controller asks for becomes one a real robot can take.
//!
//! Per cycle of `dt` seconds (never longer than the nominal period, so the bounds hold per
//! command as a robot clocked at that period receives them):
//! 1. **Cartesian speed**: the flange's linear speed ‖J_v·q̇‖ ≤ `cartesian_speed` (default
//!    0.25 m/s, ISO 10218-1's reduced speed) and angular speed ‖J_ω·q̇‖ ≤ `angular_speed_deg`;
//!    the whole velocity is scaled, so its direction is kept.
//! 2. **Acceleration**: the change of the reference velocity is scaled as a whole so that no
//!    joint changes faster than its acceleration limit; a stop (the controllers asking for zero)
//!    therefore decelerates instead of stepping to zero.
//! 3. **Braking before position limits**: a joint moving towards a limit never goes faster than
//!    it can still stop at that limit ([`braking_speed`]: v·dt + v²/2a + v·a/2j ≤ distance).
//! 4. **Velocity**: each joint stays within its velocity limit.
//! 5. **Jerk** ([`jerk`]): each joint's command follows that reference velocity with an
//!    acceleration that changes by at most `jerk · dt` per cycle, lands on the reference without
//!    overshoot, and brakes at the jerk limit whenever it could otherwise not stop before a
//!    position limit ([`stop_distance`]).
//!
//! The shaper keeps the reference velocity and the command's velocity and acceleration;
//! [`Shaper::reset`] forgets them (after a re-sync the robot is taken to be at rest).

mod jerk;
mod tremor;

pub use jerk::{
    JointBounds, LANDING_GAIN, braking_speed, next_acceleration, period_margin, stop_distance,
};
pub use tremor::HandFilter;

use nalgebra::Vector3;
use selfmotion_kinematics::{Chain, JacobianMatrix, JointVector};

/// Limits the shaper applies, in SI units.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ShapingLimits {
    /// Per joint acceleration limit, rad/s² (first `dof` entries).
    pub acceleration: JointVector,
    /// Per joint jerk limit, rad/s³ (first `dof` entries; `∞`: not limited).
    pub jerk: JointVector,
    /// Flange linear speed limit, m/s.
    pub cartesian_speed: f64,
    /// Flange angular speed limit, rad/s.
    pub angular_speed: f64,
}

/// What shaping changed in a cycle.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Shaped {
    /// The Cartesian speed limit scaled the controller's velocity down.
    pub cartesian_limited: bool,
    /// The acceleration limit (or braking before a limit) changed the velocity.
    pub acceleration_limited: bool,
}

/// The command shaper: the reference velocity (stages 1–4) and the command's velocity and
/// acceleration (stage 5).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Shaper {
    reference: JointVector,
    velocity: JointVector,
    acceleration: JointVector,
}

impl Shaper {
    /// The velocity of the last shaped command, rad/s.
    pub fn velocity(&self) -> &JointVector {
        &self.velocity
    }

    /// The acceleration of the last shaped command, rad/s².
    pub fn acceleration(&self) -> &JointVector {
        &self.acceleration
    }

    /// Forgets the motion: the next command starts from rest.
    pub fn reset(&mut self) {
        *self = Shaper::default();
    }

    /// Shapes the step `dq` from the commanded joints `q` (Jacobian `j` there) over `dt`
    /// seconds, in place, and remembers the resulting velocity. The caller clamps `q + dq`
    /// into the position limits and reports the step actually taken with [`Shaper::taken`].
    pub fn shape(
        &mut self,
        chain: &Chain,
        limits: &ShapingLimits,
        q: &JointVector,
        j: &JacobianMatrix<6>,
        dq: &mut JointVector,
        dt: f64,
    ) -> Shaped {
        let n = chain.dof();
        let mut shaped = Shaped::default();
        let mut v = *dq / dt;
        // 1. Cartesian speed at the flange.
        let twist = j.apply(&v);
        let linear = Vector3::new(twist[0], twist[1], twist[2]).norm();
        let angular = Vector3::new(twist[3], twist[4], twist[5]).norm();
        let mut s = 1.0f64;
        if linear > limits.cartesian_speed {
            s = s.min(limits.cartesian_speed / linear);
        }
        if angular > limits.angular_speed {
            s = s.min(limits.angular_speed / angular);
        }
        if s < 1.0 {
            v *= s;
            shaped.cartesian_limited = true;
        }
        // 2. Acceleration: scale the reference's change as a whole.
        let change = v - self.reference;
        let mut s = 1.0f64;
        for i in 0..n {
            let max = limits.acceleration[i] * dt;
            if change[i].abs() > max {
                s = s.min(max / change[i].abs());
            }
        }
        if s < 1.0 {
            v = self.reference + change * s;
            shaped.acceleration_limited = true;
        }
        // 3. Braking before the position limits, 4. velocity limits.
        for (i, joint) in chain.joints().iter().enumerate() {
            let a = limits.acceleration[i];
            let l = &joint.limits;
            let towards = if v[i] > 0.0 {
                l.upper - q[i]
            } else {
                q[i] - l.lower
            };
            let distance = towards.max(0.0);
            let cap = if distance.is_finite() {
                braking_speed(distance, a, limits.jerk[i], dt).min(l.velocity)
            } else {
                l.velocity
            };
            if v[i].abs() > cap {
                v[i] = cap.copysign(v[i]);
                shaped.acceleration_limited = true;
            }
        }
        self.reference = v;
        // 5. Jerk: the command follows the reference.
        for (i, joint) in chain.joints().iter().enumerate() {
            let bounds = JointBounds {
                velocity: joint.limits.velocity,
                acceleration: limits.acceleration[i],
                jerk: limits.jerk[i],
                lower: joint.limits.lower,
                upper: joint.limits.upper,
            };
            let (vi, ai) = (self.velocity[i], self.acceleration[i]);
            let a = next_acceleration(q[i], vi, ai, v[i], &bounds, dt);
            self.acceleration[i] = a;
            self.velocity[i] = (vi + a * dt).clamp(-bounds.velocity, bounds.velocity);
        }
        *dq = self.velocity * dt;
        shaped
    }

    /// Records the step actually taken over `dt` (after the guards and the final clamp): where a
    /// joint moved less than shaped, its velocity, acceleration and reference follow.
    pub fn taken(&mut self, dq: &JointVector, dt: f64) {
        let taken = *dq / dt;
        for i in 0..taken.len() {
            let cut = taken[i] - self.velocity[i];
            if cut != 0.0 {
                self.acceleration[i] += cut / dt;
                self.velocity[i] = taken[i];
                // Rounding (q + dq − q) is not a cut; a guard's or the clamp's is.
                if cut.abs() > 1e-9 {
                    self.reference[i] = taken[i];
                }
            }
        }
    }
}
