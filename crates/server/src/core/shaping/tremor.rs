//! The optional low-pass against hand tremor (`[teleop.shaping] smoothing_hz`): a first-order
//! filter on a clutched hand's pose, before the controllers, so the target the arm follows is
//! smooth while the feedback loop of the controllers is untouched.

use nalgebra::{Quaternion, UnitQuaternion, Vector3};

use crate::core::input::Hand;

/// A first-order low-pass of one hand's position and orientation.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct HandFilter {
    state: Option<(Vector3<f64>, UnitQuaternion<f64>)>,
}

impl HandFilter {
    /// Forgets the filtered pose: the next hand passes unchanged (a new clutch).
    pub fn reset(&mut self) {
        self.state = None;
    }

    /// The share of the way from the filtered pose to a new one taken in `dt` seconds at a
    /// cut-off of `hz`: `1 − exp(−2π·hz·dt)`.
    pub fn gain(hz: f64, dt: f64) -> f64 {
        1.0 - (-std::f64::consts::TAU * hz * dt).exp()
    }

    /// `hand` with its pose low-passed at `hz` over the period `dt` (the first hand after a
    /// reset passes unchanged); the trigger, grip and buttons pass as they are.
    ///
    /// ```
    /// use selfmotion_server::Hand;
    /// use selfmotion_server::core::shaping::HandFilter;
    /// let mut filter = HandFilter::default();
    /// let at = |x: f64| Hand::at([x, 0.0, 1.0], [0.0, 0.0, 0.0, 1.0], 1.0);
    /// assert_eq!(filter.filter(&at(0.0), 4.0, 0.001).position[0], 0.0);
    /// // A 1 cm step is followed with the filter's time constant (≈ 40 ms at 4 Hz).
    /// let x = filter.filter(&at(0.01), 4.0, 0.001).position[0];
    /// assert!(x > 0.0 && x < 0.0003);
    /// ```
    pub fn filter(&mut self, hand: &Hand, hz: f64, dt: f64) -> Hand {
        let (p, r) = (hand.position_vector(), hand.rotation());
        let (p, r) = match self.state {
            None => (p, r),
            Some((fp, fr)) => {
                let k = Self::gain(hz, dt);
                // The shorter way round: q and −q are the same rotation.
                let raw = if fr.coords.dot(&r.coords) < 0.0 {
                    -r.into_inner()
                } else {
                    r.into_inner()
                };
                let blend: Quaternion<f64> = fr.into_inner() + (raw - fr.into_inner()) * k;
                (fp + (p - fp) * k, UnitQuaternion::new_normalize(blend))
            }
        };
        self.state = Some((p, r));
        let q = r.coords;
        Hand {
            position: p.into(),
            orientation: [q[0], q[1], q[2], q[3]],
            ..*hand
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const DT: f64 = 0.001;

    /// The largest |filtered − reference| over the last 2 s of 4 s of `signal` filtered at 3 Hz.
    fn residual(signal: impl Fn(f64) -> f64, reference: impl Fn(f64) -> f64) -> f64 {
        let mut filter = HandFilter::default();
        let mut worst = 0.0f64;
        for k in 0..4000 {
            let t = k as f64 * DT;
            let hand = Hand::at([signal(t), 0.0, 1.0], [0.0, 0.0, 0.0, 1.0], 1.0);
            let out = filter.filter(&hand, 3.0, DT);
            if k > 2000 {
                worst = worst.max((out.position[0] - reference(t)).abs());
            }
        }
        worst
    }

    #[test]
    fn tremor_at_ten_hertz_is_damped_and_a_slow_motion_passes() {
        use std::f64::consts::{PI, TAU};
        // 1 mm of 10 Hz tremor: a first order at 3 Hz passes |1/(1 + j·10/3)| ≈ 0.29 of it.
        let shake = residual(|t| 0.001 * (TAU * 10.0 * t).sin(), |_| 0.0);
        assert!(shake > 0.00025 && shake < 0.00033, "{shake}");
        // A 5 cm, 0.5 Hz hand motion passes with 1 − |H| and its phase: ≈ 8 mm behind at most.
        let slow = residual(|t| 0.05 * (PI * t).sin(), |t| 0.05 * (PI * t).sin());
        assert!(slow > 0.006 && slow < 0.0095, "{slow}");
    }

    #[test]
    fn the_orientation_is_filtered_the_short_way_and_stays_a_unit_quaternion() {
        let mut filter = HandFilter::default();
        let level = Hand::at([0.0; 3], [0.0, 0.0, 0.0, 1.0], 1.0);
        filter.filter(&level, 4.0, DT);
        // The same rotation written as −q: nothing turns.
        let negated = Hand::at([0.0; 3], [0.0, 0.0, 0.0, -1.0], 1.0);
        let out = filter.filter(&negated, 4.0, DT);
        let angle = out.rotation().angle_to(&level.rotation());
        assert!(angle < 1e-12, "{angle}");
        let turned = Hand::at(
            [0.0; 3],
            [0.0, 0.0, 0.3826834323650898, 0.9238795325112867],
            1.0,
        );
        let out = filter.filter(&turned, 4.0, DT);
        let q = out.orientation;
        let norm = (q[0] * q[0] + q[1] * q[1] + q[2] * q[2] + q[3] * q[3]).sqrt();
        assert!((norm - 1.0).abs() < 1e-12);
        let a = out.rotation().angle_to(&level.rotation());
        assert!(a > 0.0 && a < 0.05, "{a}");
    }

    #[test]
    fn after_a_reset_the_hand_passes_unchanged() {
        let mut filter = HandFilter::default();
        filter.filter(&Hand::at([0.0; 3], [0.0, 0.0, 0.0, 1.0], 1.0), 4.0, DT);
        filter.reset();
        let far = Hand::at([0.3, 0.0, 0.0], [0.0, 0.0, 0.0, 1.0], 0.7);
        let out = filter.filter(&far, 4.0, DT);
        assert_eq!(out.position, far.position);
        assert_eq!(out.trigger, 0.7);
    }
}
