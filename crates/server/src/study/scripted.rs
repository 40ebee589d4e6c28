//! A scripted operator that runs the thesis scenario: follow the straight path with the right
//! hand; when the arm stalls, either give up (end-effector control only) or reshape the arm with
//! null-space group 1 and carry on (the novel controller), as the thesis' participants did.

use nalgebra::{UnitQuaternion, Vector3};

use super::scenario::Scenario;
use crate::core::input::{Hand, OperatorInput};
use crate::core::status::StatusCode;
use crate::cycle::{Cycle, CycleSink};

/// What the scripted operator does when the arm stalls.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Strategy {
    /// Condition 1: end-effector control only; a stall ends the trial.
    EndEffectorOnly,
    /// Condition 2: switch to null space, turn group 1 until the stalled joint has room, switch back.
    NullSpaceAdjust,
}

/// How a scripted trial ended.
#[derive(Debug, Clone, PartialEq)]
pub struct TrialResult {
    /// Whether the flange reached the finish sphere.
    pub completed: bool,
    /// The joint (0-based) that first stalled the arm, if any.
    pub stalled_joint: Option<usize>,
    /// Path fraction at the first stall.
    pub stall_fraction: Option<f64>,
    /// Largest path fraction reached.
    pub max_fraction: f64,
    /// Time from leaving the start sphere to entering the finish sphere, seconds.
    pub completion_time: Option<f64>,
    /// Flange positions, one per cycle.
    pub path: Vec<Vector3<f64>>,
    /// Largest distance of the flange from the straight line while in null-space mode, metres.
    pub null_space_drift: f64,
    /// Number of null-space adjustments made.
    pub adjustments: usize,
}

/// Settings of the scripted operator.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct OperatorScript {
    /// Give up after this long, seconds.
    pub time_limit: f64,
    /// A halt lasting this long counts as a stall, seconds.
    pub stall_time: f64,
    /// Twist applied to the left hand during an adjustment, radians.
    pub twist: f64,
    /// Length of the first adjustment (group 1 turning), seconds; each further one lasts half
    /// of it longer (3, 4.5, 6 … s by default), so alternating turns sweep wider.
    pub adjust_time: f64,
    /// Most adjustments before giving up.
    pub max_adjustments: usize,
    /// Direction (+1 or −1) of the first twist when the interface shows no hint; later ones
    /// alternate. Searching tasks with both signs finds those freed either way.
    pub first_twist: f64,
    /// Whether to twist towards the interface's hint arrow when it shows one (this product's
    /// feedback; the thesis' interface showed none).
    pub follow_hint: bool,
}

impl Default for OperatorScript {
    fn default() -> Self {
        OperatorScript {
            time_limit: 60.0,
            stall_time: 0.25,
            twist: 0.6,
            adjust_time: 3.0,
            max_adjustments: 6,
            first_twist: 1.0,
            follow_hint: true,
        }
    }
}

#[derive(Debug, Clone, Copy, PartialEq)]
enum Phase {
    Follow,
    Adjust { since: f64, direction: f64 },
    Release { since: f64 },
}

/// Runs one trial through `cycle` (restarted from its robot's state, which should be at the
/// scenario's start), handing every cycle to `sink`.
pub fn run_trial(
    cycle: &mut Cycle,
    scenario: &Scenario,
    strategy: Strategy,
    script: &OperatorScript,
    dt: f64,
    sink: &mut impl CycleSink,
) -> TrialResult {
    let chain = cycle.teleop().chain().clone();
    let (start, end) = scenario.path(&chain).expect("scenario fits the robot");
    let direction = (end - start).normalize();
    cycle.restart();
    // Hands: the right hand starts anywhere (the clutch re-anchors); the left hand points forward.
    let mut right_position = Vector3::new(0.3, -0.25, 1.0);
    let identity = [0.0, 0.0, 0.0, 1.0];
    let mut seq = 0u64;
    let mut phase = Phase::Follow;
    let mut halted_since: Option<f64> = None;
    let mut result = TrialResult {
        completed: false,
        stalled_joint: None,
        stall_fraction: None,
        max_fraction: 0.0,
        completion_time: None,
        path: Vec::new(),
        null_space_drift: 0.0,
        adjustments: 0,
    };
    let mut left_start: Option<f64> = None;
    let mut t = 0.0;
    while t < script.time_limit {
        t += dt;
        seq += 1;
        let (right_trigger, left_trigger, group, left_rotation) = match phase {
            // The hands come in released (the core engages on a press edge), then press.
            Phase::Follow if seq == 1 => (0.0, 0.0, None, identity),
            Phase::Follow => (1.0, 0.0, None, identity),
            Phase::Adjust { since, direction } => {
                // Engage first with the hand level, then turn it (the twist counts from engaging).
                // A hand turns in about 0.2 s, it does not jump.
                let ramp = ((t - since - 0.02) / 0.2).clamp(0.0, 1.0);
                let angle = direction * script.twist * ramp;
                let q = UnitQuaternion::from_axis_angle(&Vector3::x_axis(), angle);
                (0.0, 1.0, Some(0), [q.i, q.j, q.k, q.w])
            }
            Phase::Release { .. } => (0.0, 0.0, None, identity),
        };
        if phase == Phase::Follow {
            right_position += direction * scenario.hand_speed * dt;
        }
        let input = OperatorInput {
            seq,
            timestamp: t,
            right: Hand::at(right_position.into(), identity, right_trigger),
            left: Hand::at([0.0, 0.3, 1.0], left_rotation, left_trigger),
            group,
        };
        let out = cycle.run_offline(&input, dt, sink).output;
        let p = out.flange.translation.vector;
        result.path.push(p);
        let fraction = Scenario::fraction(&start, &end, &p);
        result.max_fraction = result.max_fraction.max(fraction);
        if left_start.is_none() && (p - start).norm() > scenario.sphere_radius {
            left_start = Some(t);
        }
        if (p - end).norm() <= scenario.sphere_radius {
            result.completed = true;
            result.completion_time = left_start.map(|t0| t - t0);
            break;
        }
        match phase {
            Phase::Follow => {
                if out.status.code == StatusCode::HaltJointLimit
                    || out.status.code == StatusCode::HaltSingularity
                {
                    let since = *halted_since.get_or_insert(t);
                    if t - since >= script.stall_time {
                        let joint = out.status.joint.map(usize::from);
                        if result.stalled_joint.is_none() {
                            result.stalled_joint = joint;
                            result.stall_fraction = Some(fraction);
                        }
                        match (strategy, joint) {
                            (Strategy::NullSpaceAdjust, Some(_))
                                if result.adjustments < script.max_adjustments =>
                            {
                                // Follow the interface's hint arrow (if the script does); without
                                // one, alternate directions from `first_twist`.
                                let hint = f64::from(out.feedback.hints[0]);
                                let first = if script.first_twist < 0.0 { -1.0 } else { 1.0 };
                                let alternate = if result.adjustments % 2 == 0 {
                                    first
                                } else {
                                    -first
                                };
                                let direction = if hint == 0.0 || !script.follow_hint {
                                    alternate
                                } else {
                                    hint
                                };
                                phase = Phase::Adjust {
                                    since: t,
                                    direction,
                                };
                                result.adjustments += 1;
                            }
                            _ => break,
                        }
                        halted_since = None;
                    }
                } else {
                    halted_since = None;
                }
            }
            Phase::Adjust { since, .. } => {
                let d = (p - start) - direction * (p - start).dot(&direction);
                if out.mode == crate::core::switcher::Mode::NullSpace {
                    result.null_space_drift = result.null_space_drift.max(d.norm());
                }
                let blocked = out.status.code == StatusCode::HaltJointLimit && t - since > 0.05;
                // Alternating turns of growing length sweep ever wider around the stalled pose
                // (turns of one length would only visit the same two poses again and again).
                let length =
                    script.adjust_time * (1.0 + 0.5 * result.adjustments.saturating_sub(1) as f64);
                if t - since >= length || blocked {
                    phase = Phase::Release { since: t };
                }
            }
            Phase::Release { since } => {
                if t - since >= 0.05 {
                    phase = Phase::Follow;
                }
            }
        }
    }
    result
}
