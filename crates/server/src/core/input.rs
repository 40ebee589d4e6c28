//! Operator input (both hands) and its validation.

use nalgebra::{Quaternion, UnitQuaternion, Vector3};

use super::config::InputConfig;
use super::status::StatusCode;

/// One hand controller: pose in the world frame, analog trigger and grip, buttons.
///
/// Hand frame convention: x points forward (along the controller), z up. Orientation is a unit
/// quaternion `[x, y, z, w]`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Hand {
    /// Whether the controller is tracked; an untracked hand counts as released and its pose is
    /// not validated.
    pub tracked: bool,
    /// Position in metres, world frame.
    pub position: [f64; 3],
    /// Orientation `[x, y, z, w]`, world frame.
    pub orientation: [f64; 4],
    /// Analog trigger, 0..1.
    pub trigger: f64,
    /// Analog grip, 0..1.
    pub grip: f64,
    /// Button bit mask (application-defined).
    pub buttons: u32,
}

impl Hand {
    /// An untracked, released hand.
    pub const ABSENT: Hand = Hand {
        tracked: false,
        position: [0.0; 3],
        orientation: [0.0, 0.0, 0.0, 1.0],
        trigger: 0.0,
        grip: 0.0,
        buttons: 0,
    };

    /// A tracked hand at a pose with a trigger value.
    pub fn at(position: [f64; 3], orientation: [f64; 4], trigger: f64) -> Self {
        Hand {
            tracked: true,
            position,
            orientation,
            trigger,
            grip: 0.0,
            buttons: 0,
        }
    }

    /// The trigger as the clutch sees it (0 when untracked).
    pub fn clutch_value(&self) -> f64 {
        if self.tracked { self.trigger } else { 0.0 }
    }

    /// Position as a vector.
    pub fn position_vector(&self) -> Vector3<f64> {
        Vector3::from(self.position)
    }

    /// Orientation as a unit quaternion (renormalised; validation has bounded the error).
    pub fn rotation(&self) -> UnitQuaternion<f64> {
        let [x, y, z, w] = self.orientation;
        UnitQuaternion::from_quaternion(Quaternion::new(w, x, y, z))
    }

    /// Whether every number of the pose is finite.
    pub fn is_finite(&self) -> bool {
        self.position
            .iter()
            .chain(&self.orientation)
            .all(|v| v.is_finite())
    }

    fn validate(&self, quaternion_tolerance: f64) -> Result<(), StatusCode> {
        if !self.tracked {
            return Ok(());
        }
        let numbers = self
            .position
            .iter()
            .chain(&self.orientation)
            .chain([&self.trigger, &self.grip]);
        if numbers.into_iter().any(|v| !v.is_finite()) {
            return Err(StatusCode::InputNonFinite);
        }
        let norm = self.orientation.iter().map(|v| v * v).sum::<f64>().sqrt();
        if (norm - 1.0).abs() > quaternion_tolerance {
            return Err(StatusCode::InputBadQuaternion);
        }
        if !(0.0..=1.0).contains(&self.trigger) || !(0.0..=1.0).contains(&self.grip) {
            return Err(StatusCode::InputTriggerOutOfRange);
        }
        Ok(())
    }
}

/// One operator input message: both hands, the selected joint group, a sequence number and a
/// timestamp.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct OperatorInput {
    /// Strictly increasing per client; a smaller number than the last accepted one is refused.
    pub seq: u64,
    /// Sender's clock, seconds (informational; the core uses its own clock for timeouts).
    pub timestamp: f64,
    /// Right hand: end-effector clutch.
    pub right: Hand,
    /// Left hand: null-space clutch and twist.
    pub left: Hand,
    /// Joint group selected on the interface, 0-based in the thesis' order; `None` if none.
    pub group: Option<usize>,
}

impl OperatorInput {
    /// Checks every field; the error is the status code of the refusal.
    pub fn validate(&self, groups: usize, quaternion_tolerance: f64) -> Result<(), StatusCode> {
        if !self.timestamp.is_finite() {
            return Err(StatusCode::InputNonFinite);
        }
        self.right.validate(quaternion_tolerance)?;
        self.left.validate(quaternion_tolerance)?;
        if let Some(g) = self.group {
            if g >= groups {
                return Err(StatusCode::InputUnknownGroup);
            }
        }
        Ok(())
    }

    /// Checks that every tracked hand is inside the operator workspace of `config`.
    pub fn check_workspace(&self, config: &InputConfig) -> Result<(), StatusCode> {
        let inside = |h: &Hand| {
            !h.tracked
                || (0..3).all(|k| {
                    (config.workspace_min[k]..=config.workspace_max[k]).contains(&h.position[k])
                })
        };
        if inside(&self.right) && inside(&self.left) {
            Ok(())
        } else {
            Err(StatusCode::InputOutOfWorkspace)
        }
    }
}
