//! Joint limits and the helpers a limit monitor needs.

use crate::error::ModelError;

/// The kind of a movable joint.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[non_exhaustive]
pub enum JointKind {
    /// A revolute joint with finite position limits.
    Revolute,
    /// A continuous (unbounded) revolute joint.
    Continuous,
}

/// Which limit of a joint.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum LimitSide {
    /// The lower position limit.
    Lower,
    /// The upper position limit.
    Upper,
}

/// Limits of one movable joint, in SI units (radians, rad/s, N·m).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct JointLimits {
    /// Lower position limit (−∞ for a continuous joint).
    pub lower: f64,
    /// Upper position limit (+∞ for a continuous joint).
    pub upper: f64,
    /// Maximum speed, always finite and positive.
    pub velocity: f64,
    /// Maximum effort (0 when the URDF gives none).
    pub effort: f64,
}

impl JointLimits {
    /// Validates URDF limits for a joint of the given kind.
    pub(crate) fn from_urdf(
        joint: &str,
        kind: JointKind,
        l: &urdf_rs::JointLimit,
    ) -> Result<Self, ModelError> {
        let invalid = |reason: String| ModelError::InvalidLimits {
            joint: joint.to_owned(),
            reason,
        };
        if l.lower == 0.0 && l.upper == 0.0 && l.velocity == 0.0 && l.effort == 0.0 {
            return Err(ModelError::MissingLimits {
                joint: joint.to_owned(),
                reason: "no <limit> element (all values zero)",
            });
        }
        if !(l.velocity.is_finite() && l.velocity > 0.0) {
            return Err(ModelError::MissingLimits {
                joint: joint.to_owned(),
                reason: "velocity limit must be finite and positive",
            });
        }
        if !(l.effort.is_finite() && l.effort >= 0.0) {
            return Err(invalid(format!(
                "effort {} must be finite and non-negative",
                l.effort
            )));
        }
        let (lower, upper) = match kind {
            JointKind::Continuous => (f64::NEG_INFINITY, f64::INFINITY),
            JointKind::Revolute => {
                if !(l.lower.is_finite() && l.upper.is_finite()) {
                    return Err(ModelError::MissingLimits {
                        joint: joint.to_owned(),
                        reason: "revolute joint needs finite lower and upper limits",
                    });
                }
                if l.lower >= l.upper {
                    return Err(invalid(format!(
                        "lower {} is not below upper {}",
                        l.lower, l.upper
                    )));
                }
                (l.lower, l.upper)
            }
        };
        Ok(JointLimits {
            lower,
            upper,
            velocity: l.velocity,
            effort: l.effort,
        })
    }

    /// Whether the joint has finite position limits.
    pub fn is_bounded(&self) -> bool {
        self.lower.is_finite() && self.upper.is_finite()
    }

    /// Position between the limits mapped to [0, 1] (0 at the lower, 1 at the upper limit),
    /// clamped. An unbounded joint reports 0.5.
    ///
    /// ```
    /// use selfmotion_kinematics::JointLimits;
    /// let l = JointLimits { lower: -1.0, upper: 1.0, velocity: 1.0, effort: 0.0 };
    /// assert_eq!(l.normalized(0.0), 0.5);
    /// assert_eq!(l.normalized(3.0), 1.0);
    /// ```
    pub fn normalized(&self, q: f64) -> f64 {
        if !self.is_bounded() {
            return 0.5;
        }
        ((q - self.lower) / (self.upper - self.lower)).clamp(0.0, 1.0)
    }

    /// The limit nearest to `q` and the signed distance to it in radians: positive inside the
    /// range, zero on the limit, negative beyond it. `None` for an unbounded joint.
    ///
    /// ```
    /// use selfmotion_kinematics::{JointLimits, LimitSide};
    /// let l = JointLimits { lower: -1.0, upper: 1.0, velocity: 1.0, effort: 0.0 };
    /// assert_eq!(l.nearest_limit(0.75), Some((LimitSide::Upper, 0.25)));
    /// assert_eq!(l.nearest_limit(-1.5), Some((LimitSide::Lower, -0.5)));
    /// ```
    pub fn nearest_limit(&self, q: f64) -> Option<(LimitSide, f64)> {
        if !self.is_bounded() {
            return None;
        }
        let to_lower = q - self.lower;
        let to_upper = self.upper - q;
        if to_lower <= to_upper {
            Some((LimitSide::Lower, to_lower))
        } else {
            Some((LimitSide::Upper, to_upper))
        }
    }

    /// Distance to the nearest limit in radians (negative beyond a limit, +∞ when unbounded).
    pub fn margin(&self, q: f64) -> f64 {
        self.nearest_limit(q).map_or(f64::INFINITY, |(_, d)| d)
    }

    /// `q` clamped into the position limits.
    pub fn clamp(&self, q: f64) -> f64 {
        q.clamp(self.lower, self.upper)
    }
}
