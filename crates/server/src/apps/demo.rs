//! `selfmotion demo`: the thesis scenario twice on the simulated arm, driven by the scripted
//! operator — condition 1 end-effector control only, condition 2 with the null-space adjustment —
//! and a third run beyond the thesis: end-effector control with the automatic posture task.

use std::path::Path;

use serde::Serialize;
use thiserror::Error;

use super::build::{simulated_backend, start_recorder};
use crate::config::ServerConfig;
use crate::core::config::ConfigError;
use crate::cycle::{Cycle, CycleReport, CycleSink};
use crate::record::{Offline, RecorderError, RecordingSummary};
use crate::robot::BackendError;
use crate::study::metrics::{MetricsError, trajectory_accuracy};
use crate::study::scenario::Scenario;
use crate::study::scripted::{OperatorScript, Strategy, run_trial};

/// Why the demo could not run.
#[derive(Debug, Error)]
#[non_exhaustive]
pub enum DemoError {
    /// Bad configuration.
    #[error(transparent)]
    Config(#[from] ConfigError),
    /// The backend failed.
    #[error("backend: {0}")]
    Backend(#[from] BackendError),
    /// Recording failed.
    #[error(transparent)]
    Recorder(#[from] RecorderError),
    /// A metric could not be computed.
    #[error("metrics: {0}")]
    Metrics(#[from] MetricsError),
    /// The demo needs a simulated backend.
    #[error("the demo runs on the rapier or kinematic backend, not `external`")]
    ExternalBackend,
}

/// The outcome of one condition.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ConditionSummary {
    /// `"end_effector_only"`, `"null_space_adjustment"` (the thesis' two conditions) or
    /// `"end_effector_with_posture"` (end-effector control with the automatic null-space task).
    pub condition: String,
    /// Whether the finish sphere was reached.
    pub completed: bool,
    /// The joint that first stalled the arm (`"A6"`), if any.
    pub stalled_joint: Option<String>,
    /// Path fraction at the first stall.
    pub stall_fraction: Option<f64>,
    /// Largest path fraction reached.
    pub path_fraction: f64,
    /// Trajectory accuracy (eq. A.1), m.
    pub trajectory_accuracy: f64,
    /// Normal planes the path never reached (of 30).
    pub empty_planes: usize,
    /// Completion time, s.
    pub completion_time: Option<f64>,
    /// Null-space adjustments the operator made.
    pub adjustments: usize,
    /// Largest flange distance from the line in null-space mode, m.
    pub null_space_drift: f64,
    /// Control cycles run.
    pub cycles: usize,
}

/// The whole demo.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct DemoSummary {
    /// Scenario name.
    pub scenario: String,
    /// Backend used.
    pub backend: String,
    /// Both conditions.
    pub conditions: Vec<ConditionSummary>,
    /// The recording, when one was written.
    pub recording: Option<RecordingSummary>,
}

/// Runs the demo; with `record`, every condition goes into one MCAP file (each follows the
/// previous one in time).
pub fn run_demo(config: &ServerConfig, record: Option<&Path>) -> Result<DemoSummary, DemoError> {
    let chain = config.chain()?;
    let scenario = Scenario::thesis();
    let (start, end) = scenario
        .path(&chain)
        .map_err(|e| ConfigError::InvalidValue {
            field: "robot",
            reason: e.to_string(),
        })?;
    let dt = config.period();
    // Conditions 1 and 2 are the thesis' (no automatic task); condition 3 adds it.
    let mut with_posture = config.teleop.clone();
    with_posture.posture.enabled = true;
    let mut thesis = config.teleop.clone();
    thesis.posture.enabled = false;
    let teleop = config.teleop(&chain, &thesis)?;
    let fresh_arm = || {
        simulated_backend(config, &chain, &scenario.q_start())?.ok_or(DemoError::ExternalBackend)
    };
    let mut cycle = Cycle::new(teleop, fresh_arm()?);
    let mut recorder = start_recorder(config, record, &chain)?;
    let script = OperatorScript::default();
    let mut conditions = Vec::new();
    for (index, (name, strategy, core)) in [
        ("end_effector_only", Strategy::EndEffectorOnly, &thesis),
        ("null_space_adjustment", Strategy::NullSpaceAdjust, &thesis),
        (
            "end_effector_with_posture",
            Strategy::EndEffectorOnly,
            &with_posture,
        ),
    ]
    .into_iter()
    .enumerate()
    {
        if index > 0 {
            cycle.replace(config.teleop(&chain, core)?, fresh_arm()?);
        }
        let mut failure = FirstFailure(None);
        // Offline and faster than real time: a recording waits for the writer rather than drop.
        let recording = recorder.as_mut().map(|r| Offline::new(r, 1));
        let result = run_trial(
            &mut cycle,
            &scenario,
            strategy,
            &script,
            dt,
            &mut (&mut failure, recording),
        );
        if let Some(e) = failure.0 {
            return Err(e.into());
        }
        let ta = trajectory_accuracy(&result.path, &start, &end, 30, 0.005)?;
        conditions.push(ConditionSummary {
            condition: name.into(),
            completed: result.completed,
            stalled_joint: result.stalled_joint.map(|j| chain.joints()[j].name.clone()),
            stall_fraction: result.stall_fraction,
            path_fraction: result.max_fraction.min(1.0),
            trajectory_accuracy: ta.value,
            empty_planes: ta.empty_planes.len(),
            completion_time: result.completion_time,
            adjustments: result.adjustments,
            null_space_drift: result.null_space_drift,
            cycles: result.path.len(),
        });
    }
    let recording = match recorder {
        Some(r) => Some(r.finish()?),
        None => None,
    };
    Ok(DemoSummary {
        scenario: scenario.name,
        backend: config.backend.as_str().into(),
        conditions,
        recording,
    })
}

impl std::fmt::Display for DemoSummary {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        writeln!(
            f,
            "scenario `{}` on the {} backend",
            self.scenario, self.backend
        )?;
        for c in &self.conditions {
            let title = match c.condition.as_str() {
                "end_effector_only" => "condition 1 — end-effector control only",
                "null_space_adjustment" => "condition 2 — with null-space adjustment (group 1)",
                _ => "beyond the thesis — end-effector control with the automatic posture task",
            };
            writeln!(f, "\n{title}")?;
            writeln!(
                f,
                "  {:<26} {}",
                "completed",
                if c.completed { "yes" } else { "no" }
            )?;
            match (&c.stalled_joint, c.stall_fraction) {
                (Some(j), Some(s)) => writeln!(
                    f,
                    "  {:<26} {j} at {:.0} % of the path",
                    "stalled at",
                    s * 100.0
                )?,
                _ => writeln!(f, "  {:<26} —", "stalled at")?,
            }
            writeln!(
                f,
                "  {:<26} {:.0} %",
                "path fraction reached",
                c.path_fraction * 100.0
            )?;
            writeln!(
                f,
                "  {:<26} {:.2} mm ({} of 30 planes reached)",
                "trajectory accuracy",
                c.trajectory_accuracy * 1e3,
                30 - c.empty_planes
            )?;
            match c.completion_time {
                Some(t) => writeln!(f, "  {:<26} {t:.2} s", "completion time")?,
                None => writeln!(f, "  {:<26} — (not completed)", "completion time")?,
            }
            writeln!(f, "  {:<26} {}", "null-space adjustments", c.adjustments)?;
        }
        if let Some(r) = &self.recording {
            writeln!(f, "\n{r}")?;
        }
        Ok(())
    }
}

/// Keeps the first backend failure of a trial (the simulated arm should never fail).
struct FirstFailure(Option<BackendError>);

impl CycleSink for FirstFailure {
    fn cycle(&mut self, report: &CycleReport) {
        if self.0.is_none() {
            self.0.clone_from(&report.backend_error);
        }
    }
}
