//! Command shaping, after the controllers and before the robot, in every mode: the step the
//! controller asks for becomes one a real robot can take.
//!
//! Per cycle of `dt` seconds (never longer than the nominal period, so the bounds hold per
//! command as a robot clocked at that period receives them):
//! 1. **Cartesian speed**: the flange's linear speed ‖J_v·q̇‖ ≤ `cartesian_speed` (default
//!    0.25 m/s, ISO 10218-1's reduced speed) and angular speed ‖J_ω·q̇‖ ≤ `angular_speed_deg`;
//!    the whole velocity is scaled, so its direction is kept.
//! 2. **Acceleration**: the change of joint velocity is scaled as a whole so that no joint
//!    changes faster than its acceleration limit; a stop (the controllers asking for zero)
//!    therefore decelerates instead of stepping to zero.
//! 3. **Braking before position limits**: a joint moving towards a limit never goes faster than
//!    it can still stop at that limit with its acceleration limit
//!    (v·dt + v²/2a ≤ distance), so acceleration-limited stops never overshoot.
//! 4. **Velocity**: each joint stays within its velocity limit.
//!
//! The shaper keeps the velocity of the last command; [`Shaper::reset`] forgets it (after a
//! re-sync the robot is taken to be at rest).

use nalgebra::Vector3;
use selfmotion_kinematics::{Chain, JacobianMatrix, JointVector};

/// Limits the shaper applies, in SI units.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ShapingLimits {
    /// Per joint acceleration limit, rad/s² (first `dof` entries).
    pub acceleration: JointVector,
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

/// The command shaper: the velocity of the last command.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Shaper {
    velocity: JointVector,
}

impl Shaper {
    /// The velocity of the last shaped command, rad/s.
    pub fn velocity(&self) -> &JointVector {
        &self.velocity
    }

    /// Forgets the velocity: the next command starts from rest.
    pub fn reset(&mut self) {
        self.velocity = JointVector::zeros();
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
        // 2. Acceleration: scale the velocity change as a whole.
        let change = v - self.velocity;
        let mut s = 1.0f64;
        for i in 0..n {
            let max = limits.acceleration[i] * dt;
            if change[i].abs() > max {
                s = s.min(max / change[i].abs());
            }
        }
        if s < 1.0 {
            v = self.velocity + change * s;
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
                (a * ((dt * dt + 2.0 * distance / a).sqrt() - dt)).min(l.velocity)
            } else {
                l.velocity
            };
            if v[i].abs() > cap {
                v[i] = cap.copysign(v[i]);
                shaped.acceleration_limited = true;
            }
        }
        *dq = v * dt;
        self.velocity = v;
        shaped
    }

    /// Records the step actually taken over `dt` (after the final clamp into the limits).
    pub fn taken(&mut self, dq: &JointVector, dt: f64) {
        self.velocity = *dq / dt;
    }
}
