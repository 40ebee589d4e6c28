//! Factories: the configuration (plain data) turned into backends and recorders.

use std::path::Path;

use selfmotion_kinematics::Chain;

use crate::config::{BackendKind, ServerConfig};
use crate::record::{Recorder, RecorderError};
use crate::robot::{Backend, BackendError, KinematicBackend, RapierBackend};

/// The configured simulated backend at `q0` (`None` for `external`, which needs the server's
/// iceoryx2 node).
pub fn simulated_backend(
    config: &ServerConfig,
    chain: &Chain,
    q0: &[f64],
) -> Result<Option<Box<dyn Backend>>, BackendError> {
    Ok(match config.backend {
        BackendKind::Rapier => Some(Box::new(RapierBackend::new(
            chain,
            q0,
            config.period(),
            &config.simulation,
        )?)),
        BackendKind::Kinematic => Some(Box::new(KinematicBackend::new(chain, q0))),
        BackendKind::External => None,
    })
}

/// A recorder to `path` with the configured ring, `/tf` rate and metadata, if a path is given.
pub fn start_recorder(
    config: &ServerConfig,
    path: Option<&Path>,
    chain: &Chain,
) -> Result<Option<Recorder>, RecorderError> {
    path.map(|p| {
        Recorder::start_with_metadata(
            p,
            chain,
            config.recording.ring_capacity,
            config.recording.tf_every,
            &config.recording.metadata,
        )
    })
    .transpose()
}
