//! The thesis' trajectory-following scenario as data.

use nalgebra::{IsometryMatrix3, Vector3};
use serde::Deserialize;
use thiserror::Error;

use selfmotion_kinematics::{Chain, KinematicsError};

use crate::core::config::{ObstacleConfig, validate_obstacles};

/// The embedded `scenarios/thesis_front_to_back.toml`.
pub const THESIS_SCENARIO: &str = include_str!("../../../../scenarios/thesis_front_to_back.toml");

/// Why a scenario could not be loaded.
#[derive(Debug, Error, Clone, PartialEq)]
#[non_exhaustive]
pub enum ScenarioError {
    /// Bad TOML, unknown key or wrong type.
    #[error("invalid scenario: {0}")]
    Parse(String),
    /// The start configuration does not fit the robot.
    #[error("scenario start configuration: {0}")]
    Start(#[from] KinematicsError),
    /// A value is out of range.
    #[error("invalid scenario value `{field}`: {reason}")]
    InvalidValue {
        /// The key.
        field: &'static str,
        /// What is wrong.
        reason: String,
    },
}

/// A straight flange path from the front of the workspace to the back at constant orientation,
/// with its start configuration and the start/finish spheres.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Scenario {
    /// Short name.
    pub name: String,
    /// What it shows and how it was found.
    pub description: String,
    /// Start joint configuration, degrees (the file is a user interface).
    pub q_start_deg: Vec<f64>,
    /// End of the path (centre of the red finish sphere), metres, base frame. The path starts at
    /// the flange position of the start configuration (centre of the green start sphere).
    pub path_end: [f64; 3],
    /// Radius of the start and finish spheres, metres.
    pub sphere_radius: f64,
    /// Speed of the scripted operator's hand along the path, m/s.
    pub hand_speed: f64,
    /// Obstacles of the scenario's workspace (`[[obstacles]]`, as in the server configuration),
    /// added to the configuration's own when the scenario runs.
    #[serde(default)]
    pub obstacles: Vec<ObstacleConfig>,
}

impl Scenario {
    /// The thesis scenario shipped with selfmotion.
    pub fn thesis() -> Self {
        Self::from_toml(THESIS_SCENARIO).expect("the embedded scenario is valid (tested)")
    }

    /// Parses a scenario.
    pub fn from_toml(text: &str) -> Result<Self, ScenarioError> {
        let s: Scenario = toml::from_str(text).map_err(|e| ScenarioError::Parse(e.to_string()))?;
        if !(s.sphere_radius.is_finite() && s.sphere_radius > 0.0) {
            return Err(ScenarioError::InvalidValue {
                field: "sphere_radius",
                reason: "must be positive".into(),
            });
        }
        if !(s.hand_speed.is_finite() && s.hand_speed > 0.0) {
            return Err(ScenarioError::InvalidValue {
                field: "hand_speed",
                reason: "must be positive".into(),
            });
        }
        if s.path_end
            .iter()
            .chain(&s.q_start_deg)
            .any(|v| !v.is_finite())
        {
            return Err(ScenarioError::InvalidValue {
                field: "path_end",
                reason: "must be finite".into(),
            });
        }
        validate_obstacles(&s.obstacles).map_err(|e| ScenarioError::InvalidValue {
            field: "obstacles",
            reason: e.to_string(),
        })?;
        Ok(s)
    }

    /// Start configuration in radians.
    pub fn q_start(&self) -> Vec<f64> {
        self.q_start_deg.iter().map(|d| d.to_radians()).collect()
    }

    /// The flange pose at the start configuration.
    pub fn start_pose(&self, chain: &Chain) -> Result<IsometryMatrix3<f64>, ScenarioError> {
        Ok(chain.flange_pose(&self.q_start())?)
    }

    /// Path start and end points.
    pub fn path(&self, chain: &Chain) -> Result<(Vector3<f64>, Vector3<f64>), ScenarioError> {
        Ok((
            self.start_pose(chain)?.translation.vector,
            Vector3::from(self.path_end),
        ))
    }

    /// Fraction of the path covered at flange position `p`: projection onto the line, 0 at the
    /// start, 1 at the end (not clamped).
    pub fn fraction(start: &Vector3<f64>, end: &Vector3<f64>, p: &Vector3<f64>) -> f64 {
        let d = end - start;
        (p - start).dot(&d) / d.norm_squared()
    }
}
