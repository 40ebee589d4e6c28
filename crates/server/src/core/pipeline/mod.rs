//! The stages of one [`Teleop::step`](super::Teleop::step), in the order it calls them:
//!
//! ```text
//! admit (period, measured state, input) → sync (first sync, re-sync, contact)
//! → select (hold reasons, switcher, anchors) → control (end-effector | null space, posture,
//! avoidance) → guard (clearance: escape cap, approach) → shape (limits) → guard (braking)
//! → status (one precedence) → clamp → monitor
//! ```
//!
//! Each stage is a function of the [`StepContext`] (what flows between the stages in one cycle)
//! and of the piece of the core's state it owns; each has its own unit tests. A stage that
//! decides the cycle must hold records a [`Hold`] in the context: the deciding stages after it
//! (the rest of admit, sync and select, and control) then do nothing, while guard, shape,
//! clamp and monitor always run, so a hold still brakes within the limits and still reports.
//!
//! # Status precedence
//! The cycle's [`Status`] is decided in one place, [`status::decide`], highest first:
//! 1. a hold, the first stage's that recorded one: `invalid_period`, `measured_state_invalid`
//!    (admit); a re-sync — a requested reason such as `loop_stalled`, `resynced` after a fault,
//!    `tracking_deviation` — then `collision` on a new contact (sync); the input's refusal,
//!    `backend_fault`, `no_input`, `input_timeout` (select);
//! 2. the mode's own status: in Hold `collision` (waiting for a fresh clutch in contact),
//!    `reclutch_required`, `no_group_selected` or `ok`; while moving the controller's
//!    `halt_joint_limit`, `halt_singularity`, `joint_limit_active`, `singularity_damped` or `ok`;
//! 3. while moving, over `ok` and `cartesian_speed_limited` only: `clearance_stop` /
//!    `clearance_near` (guard), else `contact_escape` while backing out of a contact;
//! 4. `cartesian_speed_limited` (shape) over `ok`.

pub mod admit;
pub mod clamp;
pub mod control;
pub mod guard;
pub mod monitor;
pub mod select;
pub mod shape;
pub mod status;
pub mod sync;

use nalgebra::IsometryMatrix3;
use selfmotion_kinematics::{Chain, Damping, JointGroups, JointVector, KinematicsState};

use super::clearance::{Clearance, ClearanceReport};
use super::config::{ConfigError, ObstacleConfig, TeleopConfig, validate_obstacles};
use super::end_effector::Posture;
use super::input::OperatorInput;
use super::measured::MeasuredState;
use super::shaping::{Shaper, ShapingLimits};
use super::status::Status;
use super::switcher::Mode;

/// A hold decided by a stage: why, and whether a fresh clutch is needed before the arm moves.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Hold {
    /// The cycle's status.
    pub status: Status,
    /// Both triggers must be let go before either clutch engages again (a re-sync, a contact).
    pub reclutch: bool,
}

/// What flows between the stages of one cycle.
#[derive(Debug, Clone, Copy)]
pub struct StepContext<'a> {
    /// The newest operator input received since the last cycle, if any.
    pub input: Option<&'a OperatorInput>,
    /// The robot's measured state.
    pub measured: &'a MeasuredState,
    /// The period, s, as given (admit checks it).
    pub dt: f64,
    /// The hold a stage decided, the first one's (see the module's precedence).
    pub hold: Option<Hold>,
    /// Why this cycle's input was refused, if it was (admit; select turns it into a hold).
    pub refusal: Option<super::status::StatusCode>,
    /// The mode the cycle runs in (select).
    pub mode: Mode,
    /// The mode's own status: Hold's reason or the controller's (select, control).
    pub status: Status,
    /// The joint step, rad: the controller's, then limited by guard and shape.
    pub dq: JointVector,
    /// The controller's target pose.
    pub target: Option<IsometryMatrix3<f64>>,
    /// The left hand's twist since engaging null space, rad.
    pub twist: f64,
    /// The null-space speed factor, −1..1.
    pub direction: f64,
    /// Whether an automatic null-space task (posture, avoidance) was added (control).
    pub posture_active: bool,
    /// The clearance status, when guard limited the step (approach or braking).
    pub clearance: Option<Status>,
    /// Shaping scaled the step to the Cartesian speed limits.
    pub cartesian_limited: bool,
    /// The arm is in contact or backing out of one (sync).
    pub contact: bool,
    /// Sequence number of the last accepted input (admit).
    pub input_seq: Option<u64>,
    /// The latched tracking fault: the joint and how far it is off its command, rad (sync).
    pub deviation: Option<(u8, f64)>,
}

impl<'a> StepContext<'a> {
    /// The context at the start of a cycle: nothing decided, no motion.
    pub fn new(input: Option<&'a OperatorInput>, measured: &'a MeasuredState, dt: f64) -> Self {
        StepContext {
            input,
            measured,
            dt,
            hold: None,
            refusal: None,
            mode: Mode::Hold,
            status: Status::OK,
            dq: JointVector::zeros(),
            target: None,
            twist: 0.0,
            direction: 0.0,
            posture_active: false,
            clearance: None,
            cartesian_limited: false,
            contact: false,
            input_seq: None,
            deviation: None,
        }
    }

    /// Records a hold unless an earlier stage recorded one.
    pub fn hold(&mut self, status: Status, reclutch: bool) {
        if self.hold.is_none() {
            self.hold = Some(Hold { status, reclutch });
        }
    }

    /// Whether a stage decided the cycle holds.
    pub fn held(&self) -> bool {
        self.hold.is_some()
    }
}

/// What stays fixed once the core is built: the model, the settings and what follows from them.
#[derive(Debug, Clone)]
pub struct Setup {
    /// The robot model.
    pub chain: Chain,
    /// The validated settings.
    pub config: TeleopConfig,
    /// The joint groups.
    pub groups: JointGroups,
    /// The singularity damping of the end-effector controller.
    pub damping: Damping,
    /// The shaping limits in SI units (per-joint accelerations resolved).
    pub shaping: ShapingLimits,
    /// The automatic posture task of end-effector mode, when enabled.
    pub posture: Option<Posture>,
}

impl Setup {
    /// Validates `config` for `chain` and `obstacles`; the setup and the collision model.
    pub fn new(
        chain: Chain,
        config: TeleopConfig,
        obstacles: &[ObstacleConfig],
    ) -> Result<(Setup, Clearance), ConfigError> {
        let groups = config.validate(chain.dof())?;
        validate_obstacles(obstacles)?;
        let clearance = Clearance::new(&chain, &config.clearance, obstacles)?;
        let sh = &config.shaping;
        let mut acceleration = JointVector::zeros();
        let mut jerk = JointVector::zeros();
        for i in 0..chain.dof() {
            acceleration[i] = sh
                .joint_acceleration
                .get(i)
                .copied()
                .unwrap_or(sh.acceleration);
            jerk[i] = sh.joint_jerk.get(i).copied().unwrap_or(sh.jerk);
        }
        let p = &config.posture;
        let posture = p.enabled.then(|| Posture {
            limit_gain: p.limit_gain,
            preferred: (!p.preferred_deg.is_empty()).then(|| {
                let rad: Vec<f64> = p.preferred_deg.iter().map(|d| d.to_radians()).collect();
                selfmotion_kinematics::joint_vector(&rad)
            }),
            preferred_gain: p.preferred_gain,
            extra: JointVector::zeros(),
        });
        let shaping = ShapingLimits {
            acceleration,
            jerk,
            cartesian_speed: sh.cartesian_speed,
            angular_speed: sh.angular_speed_deg.to_radians(),
        };
        let setup = Setup {
            damping: config.damping(),
            chain,
            config,
            groups,
            shaping,
            posture,
        };
        Ok((setup, clearance))
    }
}

/// The command and everything computed at it, with the core's clock.
#[derive(Debug, Clone)]
pub struct Commanded {
    /// The joint command, rad (first `dof` entries); always inside the limits.
    pub q: JointVector,
    /// Kinematics at the command.
    pub kin: KinematicsState,
    /// The collision model.
    pub clearance: Clearance,
    /// The distances at the command.
    pub report: ClearanceReport,
    /// The shaper (the velocity of the last command).
    pub shaper: Shaper,
    /// The last valid period, s (0 before the first).
    pub dt: f64,
    /// Core time, s since the first step.
    pub time: f64,
}

impl Commanded {
    /// At the zero joints, at rest, before any cycle (the first cycle syncs to the robot).
    pub fn new(chain: &Chain, groups: JointGroups, clearance: Clearance) -> Self {
        Commanded {
            q: JointVector::zeros(),
            kin: KinematicsState::new(chain, groups),
            clearance,
            report: ClearanceReport::EMPTY,
            shaper: Shaper::default(),
            dt: 0.0,
            time: 0.0,
        }
    }

    /// Re-starts the command where the robot is — its own setpoint when it reports one, else its
    /// measured joints (clamped into the limits) — at rest: for the first command to a robot
    /// that was sent none (a fresh start, a robot that came back), which then is no step for it.
    pub fn sync_to_robot(&mut self, chain: &Chain, measured: &MeasuredState) {
        self.q = sync::robot_target(measured, chain);
        self.refresh(chain);
        self.shaper.reset();
    }

    /// Kinematics and clearance at the (new) command: computed once per command, together.
    pub fn refresh(&mut self, chain: &Chain) {
        let n = chain.dof();
        // The command is finite and inside the limits (clamped wherever it is set), which is
        // all `update` checks; it cannot fail here.
        let _ = self.kin.update(chain, &self.q.as_slice()[..n]);
        self.report = self.clearance.update(chain, self.kin.frames());
    }
}

/// What the stages' unit tests start from.
#[cfg(test)]
pub(crate) mod testing {
    use super::{Commanded, Setup};
    use crate::core::MeasuredState;
    use crate::core::config::{ObstacleConfig, TeleopConfig};
    use selfmotion_kinematics::Chain;

    /// The bench pose of the iiwa 7, rad.
    pub const POSE: [f64; 7] = [0.0, 0.6, 0.0, -1.2, 0.0, 0.9, 0.0];

    /// A core's setup with `config` and a command that has never been synced.
    pub fn fresh(config: TeleopConfig) -> (Setup, Commanded) {
        let chain = Chain::iiwa7();
        let (setup, clearance) = Setup::new(chain.clone(), config, &[]).unwrap();
        let command = Commanded::new(&chain, setup.groups, clearance);
        (setup, command)
    }

    /// The same with the command synced to [`POSE`] (no period yet).
    pub fn at_pose(config: TeleopConfig) -> (Setup, Commanded) {
        at_pose_among(config, &[])
    }

    /// [`at_pose`] with `obstacles` in the scene.
    pub fn at_pose_among(config: TeleopConfig, obstacles: &[ObstacleConfig]) -> (Setup, Commanded) {
        let chain = Chain::iiwa7();
        let (setup, clearance) = Setup::new(chain.clone(), config, obstacles).unwrap();
        let mut command = Commanded::new(&chain, setup.groups, clearance);
        command.sync_to_robot(&chain, &MeasuredState::at_rest(&POSE));
        (setup, command)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::core::status::StatusCode;

    #[test]
    fn the_first_hold_recorded_wins() {
        let measured = MeasuredState::at_rest(&[0.0; 7]);
        let mut ctx = StepContext::new(None, &measured, 0.001);
        assert!(!ctx.held());
        ctx.hold(Status::of(StatusCode::InvalidPeriod), false);
        ctx.hold(Status::of(StatusCode::Collision), true);
        let hold = ctx.hold.unwrap();
        assert_eq!(hold.status.code, StatusCode::InvalidPeriod);
        assert!(!hold.reclutch);
    }

    #[test]
    fn syncing_clamps_the_measured_joints_into_the_limits_and_stops_the_shaper() {
        let chain = Chain::iiwa7();
        let (setup, clearance) = Setup::new(chain.clone(), TeleopConfig::default(), &[]).unwrap();
        let mut command = Commanded::new(&chain, setup.groups, clearance);
        let mut measured = MeasuredState::at_rest(&[0.0, 0.6, 0.0, -1.2, 0.0, 0.9, 0.0]);
        measured.q[0] = 10.0;
        command.sync_to_robot(&chain, &measured);
        assert_eq!(command.q[0], chain.joints()[0].limits.upper);
        assert_eq!(command.q[1], 0.6);
        assert_eq!(*command.shaper.velocity(), JointVector::zeros());
        assert!(
            command.report.closest.is_some(),
            "distances at the new command"
        );
    }
}
