//! `selfmotion demo`: the thesis scenario twice on the simulated arm, driven by the scripted
//! operator — condition 1 end-effector control only, condition 2 with the null-space adjustment —
//! and runs beyond the thesis: end-effector control with the automatic posture task, and the
//! thesis path over a table with a shelf (`scenarios/thesis_with_table.toml`), by the operator
//! alone and with the automatic obstacle-avoidance task.

use std::path::Path;

use serde::Serialize;
use thiserror::Error;

use super::build::{recording_setup, simulated_backend};
use crate::config::ServerConfig;
use crate::core::clearance::Body;
use crate::core::config::ConfigError;
use crate::core::status::StatusCode;
use crate::cycle::{Cycle, CycleReport, CycleSink};
use crate::record::{Offline, Recorder, RecorderError, RecordingSummary};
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
    /// The scenario it ran.
    pub scenario: String,
    /// The smallest distance of the arm to an obstacle or the floor, m (at the command).
    pub min_obstacle_clearance: Option<f64>,
    /// Time the clearance check slowed or stopped the arm, s.
    pub slowed_time: f64,
    /// Whether the simulated arm touched anything.
    pub contact: bool,
    /// Its recording, when one was written.
    pub recording: Option<RecordingSummary>,
}

/// The whole demo.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct DemoSummary {
    /// The thesis scenario's name (the first three conditions).
    pub scenario: String,
    /// Backend used.
    pub backend: String,
    /// Every condition, in the order run.
    pub conditions: Vec<ConditionSummary>,
}

/// The file condition `index` (1-based) called `name` is recorded to, for `--record PATH`:
/// `PATH` with `-<index>-<name>` before its extension (`demo.mcap` → `demo-1-end_effector_only.mcap`).
pub fn condition_path(record: &Path, index: usize, name: &str) -> std::path::PathBuf {
    let stem = record
        .file_stem()
        .map_or_else(|| "demo".into(), |s| s.to_string_lossy().into_owned());
    let ext = record
        .extension()
        .map_or_else(|| "mcap".into(), |s| s.to_string_lossy().into_owned());
    record.with_file_name(format!("{stem}-{index}-{name}.{ext}"))
}

/// Runs the demo; with `record`, each condition goes into a file of its own
/// ([`condition_path`]), with its scenario on `/scene` and a `/log` note naming it.
pub fn run_demo(config: &ServerConfig, record: Option<&Path>) -> Result<DemoSummary, DemoError> {
    let chain = config.chain()?;
    let thesis_scenario = Scenario::thesis();
    let table_scenario =
        Scenario::from_toml(TABLE_SCENARIO).map_err(|e| ConfigError::InvalidValue {
            field: "scenario",
            reason: e.to_string(),
        })?;
    let dt = config.period();
    // Conditions 1 and 2 are the thesis' (no automatic task); the others add one.
    let mut thesis = config.teleop.clone();
    thesis.posture.enabled = false;
    thesis.clearance.avoidance = false;
    let mut with_posture = thesis.clone();
    with_posture.posture.enabled = true;
    let mut with_avoidance = thesis.clone();
    with_avoidance.clearance.avoidance = true;
    let script = OperatorScript::default();
    let mut conditions = Vec::new();
    let mut cycle: Option<Cycle> = None;
    for (index, (name, scenario, strategy, core)) in [
        (
            "end_effector_only",
            &thesis_scenario,
            Strategy::EndEffectorOnly,
            &thesis,
        ),
        (
            "null_space_adjustment",
            &thesis_scenario,
            Strategy::NullSpaceAdjust,
            &thesis,
        ),
        (
            "end_effector_with_posture",
            &thesis_scenario,
            Strategy::EndEffectorOnly,
            &with_posture,
        ),
        (
            "table_end_effector_only",
            &table_scenario,
            Strategy::EndEffectorOnly,
            &thesis,
        ),
        (
            "table_with_avoidance",
            &table_scenario,
            Strategy::EndEffectorOnly,
            &with_avoidance,
        ),
    ]
    .into_iter()
    .enumerate()
    {
        // The scenario's obstacles join the configuration's, for the core and the simulated arm.
        let mut scene = config.clone();
        scene.obstacles.extend(scenario.obstacles.iter().cloned());
        let (start, end) = scenario
            .path(&chain)
            .map_err(|e| ConfigError::InvalidValue {
                field: "robot",
                reason: e.to_string(),
            })?;
        let teleop = scene.teleop(&chain, core)?;
        let arm = simulated_backend(&scene, &chain, &scenario.q_start())?
            .ok_or(DemoError::ExternalBackend)?;
        let cycle = match &mut cycle {
            Some(c) => {
                c.replace(teleop, arm);
                c
            }
            None => cycle.insert(Cycle::new(teleop, arm)),
        };
        let mut watch = Watch::new(dt);
        let mut recorder = match record {
            Some(path) => {
                let mut setup = recording_setup(config, &chain, &[scenario])
                    .session_time(cycle.cycles() as f64 * dt)
                    .note(format!("demo condition {}: {}", index + 1, title(name)));
                setup.metadata.insert("condition".into(), name.into());
                setup
                    .metadata
                    .insert("scenario".into(), scenario.name.clone());
                let file = condition_path(path, index + 1, name);
                Some(Recorder::start_with(&file, &chain, &setup)?)
            }
            None => None,
        };
        // Offline and faster than real time: a recording waits for the writer rather than drop.
        let recording = recorder.as_mut().map(|r| Offline::new(r, 1));
        let result = run_trial(
            cycle,
            scenario,
            strategy,
            &script,
            dt,
            &mut (&mut watch, recording),
        );
        if let Some(e) = watch.failure {
            return Err(e.into());
        }
        let recording = match recorder {
            Some(r) => Some(r.finish()?),
            None => None,
        };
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
            scenario: scenario.name.clone(),
            min_obstacle_clearance: watch
                .min_clearance
                .is_finite()
                .then_some(watch.min_clearance),
            slowed_time: watch.slowed_time,
            contact: watch.contact,
            recording,
        });
    }
    Ok(DemoSummary {
        scenario: thesis_scenario.name,
        backend: config.backend.as_str().into(),
        conditions,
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
            writeln!(f, "\n{}", title(&c.condition))?;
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
            if c.scenario != self.scenario {
                match c.min_obstacle_clearance {
                    Some(d) => writeln!(f, "  {:<26} {:.1} mm", "closest to an obstacle", d * 1e3)?,
                    None => writeln!(f, "  {:<26} —", "closest to an obstacle")?,
                }
                writeln!(f, "  {:<26} {:.2} s", "slowed by clearance", c.slowed_time)?;
                writeln!(
                    f,
                    "  {:<26} {}",
                    "contact",
                    if c.contact { "yes" } else { "none" }
                )?;
            }
        }
        for r in self.conditions.iter().filter_map(|c| c.recording.as_ref()) {
            writeln!(f, "\n{r}")?;
        }
        Ok(())
    }
}

/// How the demo names a condition.
fn title(condition: &str) -> &'static str {
    match condition {
        "end_effector_only" => "condition 1 — end-effector control only",
        "null_space_adjustment" => "condition 2 — with null-space adjustment (group 1)",
        "end_effector_with_posture" => {
            "beyond the thesis — end-effector control with the automatic posture task"
        }
        "table_end_effector_only" => "with a table and a shelf — end-effector control only",
        _ => "with a table and a shelf — end-effector control with obstacle avoidance",
    }
}

/// The embedded `scenarios/thesis_with_table.toml`.
pub const TABLE_SCENARIO: &str = include_str!("../../../../scenarios/thesis_with_table.toml");

/// Watches a trial: the first backend failure (the simulated arm should never fail), the
/// clearance to obstacles, the time slowed by it, and any contact.
struct Watch {
    dt: f64,
    failure: Option<BackendError>,
    min_clearance: f64,
    slowed_time: f64,
    contact: bool,
}

impl Watch {
    fn new(dt: f64) -> Self {
        Watch {
            dt,
            failure: None,
            min_clearance: f64::INFINITY,
            slowed_time: 0.0,
            contact: false,
        }
    }
}

impl CycleSink for Watch {
    fn cycle(&mut self, report: &CycleReport) {
        if self.failure.is_none() {
            self.failure.clone_from(&report.backend_error);
        }
        let out = &report.output;
        if let Some(p) = out.feedback.clearance.closest
            && !matches!(p.b, Body::Link(_))
        {
            self.min_clearance = self.min_clearance.min(p.distance);
        }
        if matches!(
            out.status.code,
            StatusCode::ClearanceNear | StatusCode::ClearanceStop
        ) {
            self.slowed_time += self.dt;
        }
        self.contact |= report.measured.collision;
    }
}
