//! Factories: the configuration (plain data) turned into backends and recorders.

use std::path::Path;

use selfmotion_kinematics::{Chain, JointVector, joint_vector};

use crate::config::{BackendKind, ServerConfig};
use crate::record::{Recorder, RecorderError, RecordingSetup, Scene};
use crate::robot::{Backend, BackendError, KinematicBackend, RapierBackend};

/// The configured simulated backend at `q0` (`None` for `external`, which needs the server's
/// iceoryx2 node).
pub fn simulated_backend(
    config: &ServerConfig,
    chain: &Chain,
    q0: &[f64],
) -> Result<Option<Box<dyn Backend>>, BackendError> {
    Ok(match config.backend {
        BackendKind::Rapier => Some(Box::new(RapierBackend::with_obstacles(
            chain,
            q0,
            config.period(),
            &config.simulation,
            &config.obstacles,
        )?)),
        BackendKind::Kinematic => Some(Box::new(KinematicBackend::new(chain, q0))),
        BackendKind::External | BackendKind::Fri => None,
    })
}

/// The KUKA FRI robot of `[fri]`, bound and waiting for the robot; `q0` is reported until the
/// robot speaks (nothing is sent before that).
#[cfg(feature = "fri")]
pub fn fri_backend(
    config: &ServerConfig,
    q0: &[f64],
) -> Result<crate::robot::fri::FriBackend, BackendError> {
    use crate::config::FriVersion;
    use crate::robot::fri::{Framing, FriBackend, FriLink};
    let f = &config.fri;
    let link = FriLink {
        bind: f
            .bind
            .parse()
            .map_err(|_| BackendError::Model(format!("fri.bind `{}`", f.bind)))?,
        robot: if f.robot_address.is_empty() {
            None
        } else {
            Some(f.robot_address.parse().map_err(|_| {
                BackendError::Model(format!("fri.robot_address `{}`", f.robot_address))
            })?)
        },
        framing: match f.version {
            FriVersion::Auto => None,
            FriVersion::V1 => Some(Framing::Bare),
            FriVersion::V2_7 => Some(Framing::Framed),
        },
        receive_timeout: f.receive_timeout,
        silent_period: 1.0 / config.loop_.rate_hz,
    };
    FriBackend::bind(link, crate::core::MeasuredState::at_rest(q0))
}

/// A recorder to `path` with the configured ring, `/tf` rate and metadata, if a path is given.
pub fn start_recorder(
    config: &ServerConfig,
    path: Option<&Path>,
    chain: &Chain,
) -> Result<Option<Recorder>, RecorderError> {
    start_recorder_with(config, path, chain, &[])
}

/// The session metadata a recording starts with: `recording.metadata`, the configuration's
/// obstacles as JSON under `obstacles`, and each scenario's under `obstacles.<scenario>`.
pub fn recording_metadata(
    config: &ServerConfig,
    scenarios: &[&crate::study::scenario::Scenario],
) -> std::collections::BTreeMap<String, String> {
    let mut metadata = config.recording.metadata.clone();
    let json = |o| serde_json::to_string(o).unwrap_or_default();
    if !config.obstacles.is_empty() {
        metadata.insert("obstacles".into(), json(&config.obstacles));
    }
    for s in scenarios.iter().filter(|s| !s.obstacles.is_empty()) {
        metadata.insert(format!("obstacles.{}", s.name), json(&s.obstacles));
    }
    metadata
}

/// The scene a recording of `config` draws: its obstacles, its floor, and `scenarios`' paths,
/// spheres and obstacles.
pub fn recording_scene(
    config: &ServerConfig,
    chain: &Chain,
    scenarios: &[&crate::study::scenario::Scenario],
) -> Scene {
    let clearance = &config.teleop.clearance;
    let mut scene = Scene::new(
        &config.obstacles,
        clearance.floor.then_some(clearance.floor_height),
    );
    for s in scenarios {
        scene = scene.with_scenario(s, chain);
    }
    scene
}

/// How `config` records, with `scenarios` in the scene and the metadata (see
/// [`recording_metadata`]).
pub fn recording_setup(
    config: &ServerConfig,
    chain: &Chain,
    scenarios: &[&crate::study::scenario::Scenario],
) -> RecordingSetup {
    RecordingSetup::new(config.recording.ring_capacity, config.recording.tf_every)
        .metadata(recording_metadata(config, scenarios))
        .scene(recording_scene(config, chain, scenarios))
}

/// As [`start_recorder`], with more obstacles recorded (a scenario's, under
/// `obstacles.<scenario>`, and drawn on `/scene` with its path): the session metadata holds the
/// configuration's obstacles as JSON under `obstacles`.
pub fn start_recorder_with(
    config: &ServerConfig,
    path: Option<&Path>,
    chain: &Chain,
    scenarios: &[&crate::study::scenario::Scenario],
) -> Result<Option<Recorder>, RecorderError> {
    let setup = recording_setup(config, chain, scenarios);
    path.map(|p| Recorder::start_with(p, chain, &setup))
        .transpose()
}

/// The check a simulated robot controller (`fri-sim`, `robot-sim`) makes of each command, as a
/// real one does: refused when a joint is not a number, outside its position limits, or farther
/// from the position it holds than its velocity limit allows over the time since (10 % margin).
#[derive(Debug, Clone, Copy)]
pub struct ControllerCheck {
    dof: usize,
    lower: JointVector,
    upper: JointVector,
    velocity: JointVector,
}

impl ControllerCheck {
    /// The check for `chain`'s limits.
    pub fn of(chain: &Chain) -> Self {
        ControllerCheck {
            dof: chain.dof(),
            lower: joint_vector(chain.lower()),
            upper: joint_vector(chain.upper()),
            velocity: joint_vector(chain.velocity_limits()),
        }
    }

    /// Whether `q` is refused by a controller holding `held` for `seconds`.
    pub fn refuses(&self, held: &JointVector, q: &JointVector, seconds: f64) -> bool {
        let allowed = seconds * 1.1;
        (0..self.dof).any(|i| {
            !q[i].is_finite()
                || q[i] < self.lower[i]
                || q[i] > self.upper[i]
                || (q[i] - held[i]).abs() > self.velocity[i] * allowed
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_controller_check_refuses_steps_limits_and_nan_and_takes_the_rest() {
        let chain = Chain::iiwa7();
        let check = ControllerCheck::of(&chain);
        let held = joint_vector(&[0.0, 0.6, 0.0, -1.2, 0.0, 0.9, 0.0]);
        let v = chain.velocity_limits()[0];
        let mut q = held;
        q[0] += v * 0.001;
        assert!(!check.refuses(&held, &q, 0.001), "one period at full speed");
        q[0] = held[0] + v * 0.0012;
        assert!(check.refuses(&held, &q, 0.001), "beyond the 10 % margin");
        assert!(!check.refuses(&held, &q, 0.002), "over two periods");
        let mut q = held;
        q[3] = chain.lower()[3] - 1e-6;
        assert!(check.refuses(&held, &q, 10.0));
        q[3] = f64::NAN;
        assert!(check.refuses(&held, &q, 10.0));
    }
}
