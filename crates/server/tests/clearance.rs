//! Clearance: distances every cycle (floor, configured obstacles, the arm itself), the approach
//! slowed and stopped before contact in both control modes, motion away never slowed, and after
//! a contact a hold, a fresh clutch and a way out — never a stuck arm.
#![allow(clippy::needless_range_loop)] // index-heavy joint checks read best with indices

mod common;

use common::{DT, Q0, input, right_hand};
use nalgebra::{IsometryMatrix3, UnitQuaternion, Vector3};
use proptest::prelude::*;
use proptest::strategy::Strategy as _;
use selfmotion_kinematics::{Chain, CollisionGeometry, JointVector, LinkFrames};
use selfmotion_server::config::{BackendKind, ServerConfig};
use selfmotion_server::core::clearance::{
    ApproachPolicy, Body, Clearance, Proximity, limit_approach,
};
use selfmotion_server::core::config::{ClearanceConfig, ObstacleConfig, ObstacleShape};
use selfmotion_server::core::monitor::{BarColor, ClearanceState};
use selfmotion_server::robot::{Backend, KinematicBackend, RapierBackend};
use selfmotion_server::study::scenario::Scenario;
use selfmotion_server::study::scripted::{OperatorScript, Strategy, run_trial};
use selfmotion_server::{
    Cycle, CycleReport, CycleSink, Hand, MeasuredState, Mode, OperatorInput, StatusCode, Teleop,
    TeleopConfig, TeleopOutput,
};

/// The distances at `q`, by a model of its own (the test's referee).
fn report_at(chain: &Chain, obstacles: &[ObstacleConfig], q: &[f64]) -> (Clearance, f64) {
    let mut c = Clearance::new(chain, &ClearanceConfig::default(), obstacles).unwrap();
    let mut frames = LinkFrames::new(chain);
    chain.link_frames(q, &mut frames).unwrap();
    let d = c.update(chain, &frames).min_distance();
    (c, d)
}

/// The test's referee: the smallest distance of a pose to the obstacles and the floor (not the
/// arm itself), by a model of its own.
struct Referee {
    chain: Chain,
    clearance: Clearance,
    frames: LinkFrames,
}

impl Referee {
    fn new(obstacles: &[ObstacleConfig]) -> Self {
        let chain = Chain::iiwa7();
        let config = ClearanceConfig {
            self_collision: false,
            ..Default::default()
        };
        Referee {
            clearance: Clearance::new(&chain, &config, obstacles).unwrap(),
            frames: LinkFrames::new(&chain),
            chain,
        }
    }

    fn distance(&mut self, q: &[f64]) -> f64 {
        self.chain.link_frames(q, &mut self.frames).unwrap();
        self.clearance
            .update(&self.chain, &self.frames)
            .min_distance()
    }
}

fn scene_distance(obstacles: &[ObstacleConfig], q: &[f64]) -> f64 {
    Referee::new(obstacles).distance(q)
}

fn frames_at(chain: &Chain, q: &[f64]) -> LinkFrames {
    let mut frames = LinkFrames::new(chain);
    chain.link_frames(q, &mut frames).unwrap();
    frames
}

#[test]
fn candle_pose_closest_pair_is_the_first_link_above_the_floor_by_its_urdf_height() {
    let chain = Chain::iiwa7();
    let mut c = Clearance::new(&chain, &ClearanceConfig::default(), &[]).unwrap();
    let p = c
        .update(&chain, &frames_at(&chain, &[0.0; 7]))
        .closest
        .unwrap();
    // link_1's frame is 0.1475 m up; its cylinder (length 0.1525) is centred 0.09625 m above it.
    assert_eq!((p.a, p.b), (Body::Link(1), Body::Floor));
    assert!((p.distance - (0.1475 + 0.09625 - 0.1525 / 2.0)).abs() < 1e-9);
    assert!((p.normal - Vector3::z()).norm() < 1e-12);
    assert_eq!(c.body_name(p.a), "link_1");
    assert_eq!(c.body_name(p.b), "floor");
}

#[test]
fn distance_to_a_sphere_on_the_flange_axis_is_the_gap_to_its_end_cap() {
    let chain = Chain::iiwa7();
    let frames = frames_at(&chain, &Q0);
    // link_7's cylinder (radius 0.036, 0.035 long, centred 0.0175 up) ends 0.035 m along its z.
    let link7 = frames.as_slice()[6];
    let cap = link7 * nalgebra::Point3::new(0.0, 0.0, 0.035);
    let axis = link7.rotation * Vector3::z();
    let centre = cap.coords + axis * 0.045;
    let ball = ObstacleConfig::sphere("ball", 0.015, centre.into());
    let mut c = Clearance::new(&chain, &ClearanceConfig::default(), &[ball]).unwrap();
    let r = c.update(&chain, &frames);
    let p = r
        .near()
        .iter()
        .find(|p| p.b == Body::Obstacle(0) && p.a == Body::Link(7))
        .copied()
        .expect("the ball is near the flange");
    assert!((p.distance - 0.030).abs() < 1e-6, "{}", p.distance);
    assert!(
        (p.normal + axis).norm() < 1e-4,
        "away from the ball: down the axis"
    );
    assert!((p.point_a - cap.coords).norm() < 1e-4);
    assert_eq!(c.body_name(Body::Obstacle(0)), "ball");
}

/// Points on the surface of a URDF cylinder (radius, length along z) placed at `pose`.
fn cylinder_surface(pose: &IsometryMatrix3<f64>, radius: f64, length: f64) -> Vec<Vector3<f64>> {
    let mut points = Vec::new();
    let (na, nz, nr) = (180, 60, 24);
    for i in 0..na {
        let a = i as f64 / na as f64 * std::f64::consts::TAU;
        for k in 0..=nz {
            let z = -length / 2.0 + length * k as f64 / nz as f64;
            points.push(pose * nalgebra::Point3::new(radius * a.cos(), radius * a.sin(), z));
        }
        for k in 0..nr {
            let r = radius * k as f64 / nr as f64;
            for z in [-length / 2.0, length / 2.0] {
                points.push(pose * nalgebra::Point3::new(r * a.cos(), r * a.sin(), z));
            }
        }
    }
    points.into_iter().map(|p| p.coords).collect()
}

#[test]
fn self_distance_on_a_folded_pose_matches_a_sampled_surface_distance() {
    // Shoulder forward, elbow folded back, wrist bent: the wrist (link_6) comes down beside the
    // base (link_0).
    let q = [-0.9014, 1.9499, -0.1116, -2.0324, -0.4747, 1.7723, 1.1875];
    let chain = Chain::iiwa7();
    let frames = frames_at(&chain, &q);
    let mut c = Clearance::new(&chain, &ClearanceConfig::default(), &[]).unwrap();
    let r = c.update(&chain, &frames);
    let p = r
        .near()
        .iter()
        .find(|p| p.a == Body::Link(0) && p.b == Body::Link(6))
        .copied()
        .expect("link_0 and link_6 are within the self slow distance");
    // The referee: sampled surfaces of both URDF cylinders.
    let shape = |link: usize| {
        let s = chain
            .collision_shapes()
            .iter()
            .find(|s| s.link == link)
            .unwrap();
        let frame = if link == 0 {
            IsometryMatrix3::identity()
        } else {
            frames.as_slice()[link - 1]
        };
        match s.geometry {
            CollisionGeometry::Cylinder { radius, length } => {
                cylinder_surface(&(frame * s.origin), radius, length)
            }
            _ => unreachable!("the iiwa's shapes are cylinders"),
        }
    };
    let (a, b) = (shape(0), shape(6));
    let sampled = a
        .iter()
        .flat_map(|x| b.iter().map(move |y| (x - y).norm()))
        .fold(f64::INFINITY, f64::min);
    assert!(p.distance > 0.0 && p.distance < 0.02, "{}", p.distance);
    assert!(p.distance <= sampled + 1e-9, "{} vs {sampled}", p.distance);
    assert!(sampled - p.distance < 2e-3, "{} vs {sampled}", p.distance);
    // Moving along the gradient opens the gap at the predicted rate.
    let g = p.gradient;
    let mut q2 = q;
    let h = 1e-5 / g.norm();
    for i in 0..7 {
        q2[i] += g[i] * h;
    }
    let mut c2 = Clearance::new(&chain, &ClearanceConfig::default(), &[]).unwrap();
    let p2 = c2
        .update(&chain, &frames_at(&chain, &q2))
        .near()
        .iter()
        .find(|x| x.a == Body::Link(0) && x.b == Body::Link(6))
        .copied()
        .unwrap();
    let predicted = g.norm_squared() * h;
    assert!(((p2.distance - p.distance) - predicted).abs() < 0.05 * predicted);
}

#[test]
fn penetration_is_a_negative_distance_with_the_way_out() {
    let chain = Chain::iiwa7();
    let q = [0.0, 1.5, 0.0, -1.5, 0.0, 1.5, 0.0];
    let (c, d) = report_at(&chain, &[], &q);
    assert!(d < -0.05, "the wrist is under the floor: {d}");
    let mut c = c;
    let p = c.update(&chain, &frames_at(&chain, &q)).closest.unwrap();
    assert_eq!(p.b, Body::Floor);
    assert!(p.normal.z > 0.99);
    // Inside a box too: a negative distance whose normal points out of it.
    let frames = frames_at(&chain, &Q0);
    let flange = frames.flange().translation.vector;
    let block = ObstacleConfig::cuboid(
        "block",
        [0.2, 0.2, 0.2],
        (flange + Vector3::x() * 0.09).into(),
    );
    let mut c = Clearance::new(&chain, &ClearanceConfig::default(), &[block]).unwrap();
    let p = c
        .update(&chain, &frames)
        .near()
        .iter()
        .filter(|p| p.b == Body::Obstacle(0))
        .min_by(|x, y| x.distance.total_cmp(&y.distance))
        .copied()
        .unwrap();
    assert!(p.distance < 0.0, "{}", p.distance);
    assert!(p.normal.x < -0.5, "out of the block is −x: {:?}", p.normal);
}

fn pair(distance: f64, gradient: &[f64], other: Body) -> Proximity {
    let mut g = JointVector::zeros();
    for (i, v) in gradient.iter().enumerate() {
        g[i] = *v;
    }
    Proximity {
        a: Body::Link(7),
        b: other,
        distance,
        point_a: Vector3::zeros(),
        point_b: Vector3::zeros(),
        normal: Vector3::z(),
        gradient: g,
    }
}

fn step(values: &[f64]) -> JointVector {
    let mut dq = JointVector::zeros();
    for (i, v) in values.iter().enumerate() {
        dq[i] = *v;
    }
    dq
}

#[test]
fn approach_is_scaled_by_the_remaining_distance_and_stops_at_the_stop_distance() {
    let config = ClearanceConfig::default();
    let near = [pair(0.03, &[1.0, 0.0], Body::Floor)];
    // Half-way between slow (0.05) and stop (0.01): half the approach is left.
    let mut dq = step(&[-0.001, 0.0]);
    let limit = limit_approach(&mut dq, &near, &config, ApproachPolicy::Project);
    assert!((dq[0] + 0.0005).abs() < 1e-12, "{}", dq[0]);
    assert_eq!(limit.limited, Some((Body::Link(7), Body::Floor)));
    assert!(!limit.stopped);
    // At the stop distance nothing of the approach is left, the tangential motion stays.
    let near = [pair(0.01, &[1.0, 0.0], Body::Floor)];
    let mut dq = step(&[-0.001, 0.002]);
    let limit = limit_approach(&mut dq, &near, &config, ApproachPolicy::Project);
    assert_eq!(dq[0], 0.0);
    assert_eq!(dq[1], 0.002);
    assert!(limit.stopped);
    // Scaling (null-space mode) keeps the step's direction: the whole step stops.
    let mut dq = step(&[-0.001, 0.002]);
    limit_approach(&mut dq, &near, &config, ApproachPolicy::Scale);
    assert_eq!(dq, JointVector::zeros());
}

#[test]
fn motion_away_is_never_scaled() {
    let config = ClearanceConfig::default();
    let near = [
        pair(0.011, &[1.0, 0.5], Body::Floor),
        pair(-0.02, &[0.2, 1.0], Body::Obstacle(0)),
        pair(0.006, &[0.0, 0.0, 1.0], Body::Link(3)),
    ];
    for policy in [ApproachPolicy::Project, ApproachPolicy::Scale] {
        let request = step(&[0.003, 0.001, 0.0005]);
        let mut dq = request;
        let limit = limit_approach(&mut dq, &near, &config, policy);
        assert_eq!(dq, request);
        assert!(limit.limited.is_none());
    }
}

proptest! {
    #[test]
    fn no_pair_approaches_more_than_its_distance_allows(
        distances in prop::collection::vec(-0.02f64..0.08, 1..6),
        gradients in prop::collection::vec(prop::collection::vec(-1.0f64..1.0, 7), 6),
        request in prop::collection::vec(-0.003f64..0.003, 7),
        scale in any::<bool>(),
    ) {
        let config = ClearanceConfig::default();
        let near: Vec<Proximity> = distances
            .iter()
            .zip(&gradients)
            .map(|(d, g)| pair(*d, g, Body::Obstacle(0)))
            .collect();
        let original = step(&request);
        let mut dq = original;
        let policy = if scale { ApproachPolicy::Scale } else { ApproachPolicy::Project };
        limit_approach(&mut dq, &near, &config, policy);
        prop_assert!(dq.iter().all(|v| v.is_finite()));
        for p in &near {
            let rate = p.gradient.dot(&dq);
            let asked = p.gradient.dot(&original);
            let s = ((p.distance - 0.01) / 0.04).clamp(0.0, 1.0);
            let allowed = (s * (-asked).max(0.0)).min((p.distance - 0.01).max(0.0));
            prop_assert!(rate >= -allowed - 1e-12, "rate {rate} allowed {allowed}");
        }
        if near.iter().all(|p| p.gradient.dot(&original) >= 0.0) {
            prop_assert_eq!(dq, original);
        }
    }
}

/// An operator script for the core on an ideal plant (or a backend through a [`Cycle`]).
struct Run {
    teleop: Teleop,
    measured: MeasuredState,
    seq: u64,
}

impl Run {
    fn new(obstacles: &[ObstacleConfig], config: TeleopConfig, q0: &[f64]) -> Self {
        Run {
            teleop: common::ready(
                Teleop::with_obstacles(Chain::iiwa7(), config, obstacles).unwrap(),
                q0,
            ),
            measured: MeasuredState::at_rest(q0),
            seq: 0,
        }
    }

    fn step(&mut self, right: Hand, left: Hand, group: Option<usize>) -> TeleopOutput {
        self.seq += 1;
        let out = self.teleop.step(
            Some(&input(self.seq, right, left, group)),
            &self.measured,
            DT,
        );
        self.measured = MeasuredState::at_rest(&out.q_cmd.as_slice()[..7]);
        out
    }

    fn q(&self) -> Vec<f64> {
        self.measured.q.as_slice()[..7].to_vec()
    }
}

#[test]
fn driving_into_the_floor_stops_before_it_and_backing_out_is_not_slowed() {
    let mut run = Run::new(&[], TeleopConfig::default(), &Q0);
    let start = [0.3, -0.2, 1.0];
    let mut hand = Vector3::from(start);
    let mut statuses = Vec::new();
    let mut min = f64::INFINITY;
    let mut referee = Referee::new(&[]);
    // The flange starts 0.47 m up; the wrist reaches the stop distance after about 4.6 s.
    let mut pulses = 0;
    let mut amber = false;
    for _ in 0..5_500 {
        hand.z -= 0.1 * DT;
        let out = run.step(right_hand(hand.into(), 1.0), Hand::ABSENT, None);
        statuses.push(out.status.code);
        let c = out.feedback.clearance;
        amber |= c.state == ClearanceState::Near && c.state.color() == BarColor::Amber;
        if c.state == ClearanceState::Stopped && out.feedback.haptic.is_some() {
            pulses += 1;
        }
        min = min.min(referee.distance(&run.q()));
    }
    assert!(min >= 0.009, "came to {min} m of the floor");
    assert!(statuses.contains(&StatusCode::ClearanceNear));
    assert!(amber, "the indicator turns amber when near");
    assert!(pulses >= 1, "a pulse at the stop edge");
    let last = run.step(right_hand(hand.into(), 1.0), Hand::ABSENT, None);
    assert_eq!(
        last.status.code,
        StatusCode::ClearanceStop,
        "{:?}",
        last.status
    );
    assert_eq!(last.status.pair.map(|p| p.1), Some(Body::Floor));
    assert_eq!(last.feedback.clearance.state, ClearanceState::Stopped);
    assert!(statuses.iter().all(|s| *s != StatusCode::Collision));
    // Back up: the hand goes up from where the arm stopped (re-clutch there), and the flange
    // follows it at the hand's speed, never slowed.
    for _ in 0..3 {
        run.step(right_hand(hand.into(), 0.0), Hand::ABSENT, None);
    }
    let mut z = Vec::new();
    for k in 0..1500 {
        hand.z += 0.05 * DT;
        let out = run.step(right_hand(hand.into(), 1.0), Hand::ABSENT, None);
        if k > 500 {
            assert!(
                !matches!(
                    out.status.code,
                    StatusCode::ClearanceNear | StatusCode::ClearanceStop
                ),
                "{:?}",
                out.status
            );
            z.push(out.flange.translation.z);
        }
    }
    let speed = (z[z.len() - 1] - z[0]) / ((z.len() - 1) as f64 * DT);
    assert!((speed - 0.05).abs() < 0.0025, "flange rose at {speed} m/s");
}

/// Where the flange of `q0` is, and a box whose near face is `gap` m ahead of it along +x.
fn box_ahead(q0: &[f64], gap: f64) -> (Vector3<f64>, ObstacleConfig) {
    let chain = Chain::iiwa7();
    let flange = chain.flange_pose(q0).unwrap().translation.vector;
    assert!(report_at(&chain, &[], q0).1 > 0.05);
    let block = ObstacleConfig::cuboid(
        "block",
        [0.1, 0.4, 0.4],
        (flange + Vector3::new(gap + 0.05, 0.0, 0.0)).into(),
    );
    (flange, block)
}

/// The right hand pushing +x at 0.1 m/s through a [`Cycle`] for `seconds`; the smallest
/// distance of the measured arm to the scene, and whether the backend reported a contact.
fn push_ahead(cycle: &mut Cycle, obstacles: &[ObstacleConfig], seconds: f64) -> (f64, bool) {
    let mut referee = Referee::new(obstacles);
    let mut hand = Vector3::new(0.3, -0.2, 1.0);
    let mut min = f64::INFINITY;
    let mut contact = false;
    let steps = (seconds / DT) as u64;
    common::release_first(cycle);
    for seq in 1..=steps {
        hand.x += 0.1 * DT;
        let inp = input(seq, right_hand(hand.into(), 1.0), Hand::ABSENT, None);
        let report = cycle.run_offline(&inp, DT, &mut ());
        contact |= report.measured.collision;
        let q = &report.measured.q.as_slice()[..7];
        min = min.min(referee.distance(q));
    }
    (min, contact)
}

#[test]
fn approaching_a_configured_box_stops_before_it_on_both_backends() {
    let chain = Chain::iiwa7();
    let (_, block) = box_ahead(&Q0, 0.12);
    let obstacles = [block];
    for backend in [BackendKind::Kinematic, BackendKind::Rapier] {
        let arm: Box<dyn Backend> = match backend {
            BackendKind::Kinematic => Box::new(KinematicBackend::new(&chain, &Q0)),
            _ => Box::new(
                RapierBackend::with_obstacles(
                    &chain,
                    &Q0,
                    DT,
                    &ServerConfig::default().simulation,
                    &obstacles,
                )
                .unwrap(),
            ),
        };
        let teleop =
            Teleop::with_obstacles(chain.clone(), TeleopConfig::default(), &obstacles).unwrap();
        let mut cycle = Cycle::new(teleop, arm);
        let (min, contact) = push_ahead(&mut cycle, &obstacles, 3.0);
        assert!(!contact, "{backend}: the arm touched the box");
        assert!(min >= 0.009, "{backend}: came to {min} m of the box");
        assert!(
            min < 0.012,
            "{backend}: stopped at {min} m, not at the stop distance"
        );
    }
}

#[test]
fn a_null_space_turn_towards_a_table_stops_before_it_with_the_flange_held() {
    let chain = Chain::iiwa7();
    let left = |angle: f64| {
        let twist = UnitQuaternion::from_axis_angle(&Vector3::x_axis(), angle);
        Hand::at([0.0, 0.3, 1.0], [twist.i, twist.j, twist.k, twist.w], 1.0)
    };
    let turn = |run: &mut Run, seconds: f64| {
        // Engage level, then turn the hand over 0.2 s (group 1: A1, A2, A3 swing the elbow).
        let mut outs = Vec::new();
        for k in 0..(seconds / DT) as usize {
            let angle = 0.6 * (k as f64 / 200.0).min(1.0);
            outs.push(run.step(Hand::ABSENT, left(angle), Some(0)));
        }
        outs
    };
    // Where the elbow (link_4's frame) is after 3 s of turning, without obstacles.
    let mut free = Run::new(&[], TeleopConfig::default(), &Q0);
    turn(&mut free, 3.0);
    let elbow = frames_at(&chain, &free.q()).as_slice()[3]
        .translation
        .vector;
    let start_elbow = frames_at(&chain, &Q0).as_slice()[3].translation.vector;
    assert!(
        (elbow - start_elbow).norm() > 0.1,
        "the turn swings the elbow"
    );
    // The edge of a table right there, in the elbow's way.
    let table = ObstacleConfig::cuboid("table", [0.1, 0.05, 0.1], elbow.into());
    let (_, d0) = report_at(&chain, std::slice::from_ref(&table), &Q0);
    assert!(d0 > 0.05, "the table starts out of reach: {d0}");
    let obstacles = [table];
    let mut run = Run::new(&obstacles, TeleopConfig::default(), &Q0);
    let flange0 = chain.flange_pose(&Q0).unwrap().translation.vector;
    let outs = turn(&mut run, 4.0);
    let mut min = f64::INFINITY;
    let mut referee = Referee::new(&obstacles);
    assert!(outs.iter().all(|o| o.mode == Mode::NullSpace));
    assert!(
        outs.iter()
            .any(|o| o.status.code == StatusCode::ClearanceStop)
    );
    for o in &outs {
        min = min.min(referee.distance(&o.q_cmd.as_slice()[..7]));
        assert!((o.flange.translation.vector - flange0).norm() < 2e-3);
    }
    assert!(min >= 0.009, "the elbow came to {min} m of the table");
}

#[test]
fn a_contact_holds_until_a_fresh_clutch_then_allows_only_backing_away_slowly() {
    let chain = Chain::iiwa7();
    // Started with the wrist under the floor (a model that does not match the room, or a
    // mis-set floor height).
    let q0 = [0.0, 1.5, 0.0, -1.5, 0.0, 1.5, 0.0];
    let mut run = Run::new(&[], TeleopConfig::default(), &q0);
    let flange = chain.flange_pose(&q0).unwrap().translation.vector;
    let mut hand = Vector3::new(0.3, -0.2, 1.0);
    // Clutched from the start: held, the status names the pair.
    for _ in 0..300 {
        hand.z += 0.1 * DT;
        let out = run.step(right_hand(hand.into(), 1.0), Hand::ABSENT, None);
        assert_eq!(out.status.code, StatusCode::Collision);
        assert_eq!(out.status.pair.map(|p| p.1), Some(Body::Floor));
        assert_eq!(out.feedback.clearance.state, ClearanceState::Contact);
        assert_eq!(out.mode, Mode::Hold);
    }
    assert_eq!(run.q(), q0.to_vec(), "nothing moved before a fresh clutch");
    for _ in 0..5 {
        run.step(right_hand(hand.into(), 0.0), Hand::ABSENT, None);
    }
    // Clutched again: down (deeper in) does nothing.
    let d_before = scene_distance(&[], &run.q());
    for _ in 0..500 {
        hand.z -= 0.1 * DT;
        let out = run.step(right_hand(hand.into(), 1.0), Hand::ABSENT, None);
        assert_eq!(out.mode, Mode::EndEffector);
    }
    let d_after = scene_distance(&[], &run.q());
    assert!(d_after >= d_before - 1e-9, "{d_before} → {d_after}");
    // Re-clutch and go up: the arm backs out, slowly, then carries on normally.
    for _ in 0..5 {
        run.step(right_hand(hand.into(), 0.0), Hand::ABSENT, None);
    }
    let mut escaped_at = None;
    let mut escape_z = Vec::new();
    for k in 0..8000 {
        hand.z += 0.1 * DT;
        let out = run.step(right_hand(hand.into(), 1.0), Hand::ABSENT, None);
        match out.status.code {
            StatusCode::ContactEscape => {
                assert!(escaped_at.is_none(), "contact again after it cleared");
                escape_z.push(out.flange.translation.z);
            }
            _ if escaped_at.is_none() && !escape_z.is_empty() => escaped_at = Some(k),
            _ => {}
        }
    }
    assert!(escaped_at.is_some(), "the arm got out of the stop distance");
    assert!(escape_z.len() > 100);
    let speed = (escape_z[escape_z.len() - 1] - escape_z[0]) / (escape_z.len() as f64 * DT);
    // At most `escape_speed` (0.25) of the Cartesian speed limit (0.25 m/s).
    assert!(
        speed > 0.0 && speed <= 0.0625 + 1e-3,
        "backing out at {speed} m/s"
    );
    assert!(scene_distance(&[], &run.q()) > 0.01);
    assert!(run.q()[1] < 1.5 && chain.flange_pose(&run.q()).unwrap().translation.z > flange.z);
}

#[test]
fn a_contact_the_simulator_reports_holds_then_the_arm_backs_out() {
    // An obstacle the core does not know (not in its configuration): only the simulator sees it.
    let chain = Chain::iiwa7();
    let (_, block) = box_ahead(&Q0, 0.06);
    let sim = RapierBackend::with_obstacles(
        &chain,
        &Q0,
        DT,
        &ServerConfig::default().simulation,
        std::slice::from_ref(&block),
    )
    .unwrap();
    let mut cycle = Cycle::new(
        Teleop::new(chain.clone(), TeleopConfig::default()).unwrap(),
        Box::new(sim),
    );
    common::release_first(&mut cycle);
    let mut hand = Vector3::new(0.3, -0.2, 1.0);
    let mut seq = 0;
    let mut go = |cycle: &mut Cycle, hand: &Vector3<f64>, trigger: f64| {
        seq += 1;
        let inp: OperatorInput =
            input(seq, right_hand((*hand).into(), trigger), Hand::ABSENT, None);
        let r = cycle.run_offline(&inp, DT, &mut ());
        (r.output, r.measured.collision)
    };
    let mut held = false;
    for _ in 0..2000 {
        hand.x += 0.1 * DT;
        let (out, _) = go(&mut cycle, &hand, 1.0);
        if out.status.code == StatusCode::Collision {
            held = true;
            break;
        }
    }
    assert!(held, "the reported contact holds the arm");
    // The command brakes (within the acceleration limit), then stays.
    for _ in 0..100 {
        hand.x -= 0.1 * DT;
        go(&mut cycle, &hand, 1.0);
    }
    let q_held = cycle.teleop().kinematics().q().as_slice()[..7].to_vec();
    for _ in 0..200 {
        hand.x -= 0.1 * DT;
        let (out, _) = go(&mut cycle, &hand, 1.0);
        assert_eq!(
            out.mode,
            Mode::Hold,
            "a clutch held from before does not move the arm"
        );
    }
    assert_eq!(cycle.teleop().kinematics().q().as_slice()[..7], q_held[..]);
    for _ in 0..5 {
        go(&mut cycle, &hand, 0.0);
    }
    let mut free = false;
    for _ in 0..4000 {
        hand.x -= 0.1 * DT;
        let (out, contact) = go(&mut cycle, &hand, 1.0);
        if !contact && out.status.code == StatusCode::Ok {
            free = true;
            break;
        }
    }
    assert!(
        free,
        "backing away ends the contact and the arm moves normally again"
    );
}

/// A random operator: clutches, hand moves, null-space turns.
#[derive(Debug, Clone)]
struct Segment {
    right: bool,
    left: bool,
    group: usize,
    velocity: [f64; 3],
    twist: f64,
    steps: usize,
}

fn segment() -> impl proptest::strategy::Strategy<Value = Segment> {
    (
        any::<bool>(),
        any::<bool>(),
        0usize..4,
        prop::array::uniform3(-0.3f64..0.3),
        -0.8f64..0.8,
        50usize..600,
    )
        .prop_map(|(right, left, group, velocity, twist, steps)| Segment {
            right,
            left,
            group,
            velocity,
            twist,
            steps,
        })
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 12, ..ProptestConfig::default() })]

    /// Whatever the operator did before, and wherever the arm ended up, some clutched hand
    /// motion moves it again (a contact is never a dead end).
    #[test]
    fn no_input_sequence_leaves_the_arm_stuck(segments in prop::collection::vec(segment(), 1..8)) {
        let chain = Chain::iiwa7();
        let flange = chain.flange_pose(&Q0).unwrap().translation.vector;
        let obstacles = [
            ObstacleConfig::cuboid("table", [1.0, 1.0, 0.05], [flange.x, flange.y, flange.z - 0.15]),
            ObstacleConfig::sphere("lamp", 0.05, [flange.x - 0.2, flange.y + 0.25, flange.z + 0.1]),
        ];
        let mut run = Run::new(&obstacles, TeleopConfig::default(), &Q0);
        let mut referee = Referee::new(&obstacles);
        let mut hand = Vector3::new(0.3, -0.2, 1.0);
        for s in &segments {
            let q = UnitQuaternion::from_axis_angle(&Vector3::x_axis(), s.twist);
            for _ in 0..s.steps {
                hand += Vector3::from(s.velocity) * DT;
                run.step(
                    right_hand(hand.into(), if s.right { 1.0 } else { 0.0 }),
                    Hand::at([0.0, 0.3, 1.0], [q.i, q.j, q.k, q.w], if s.left { 1.0 } else { 0.0 }),
                    (s.left && !s.right).then_some(s.group),
                );
                prop_assert!(referee.distance(&run.q()) >= 0.009);
            }
        }
        // Recovery: let go, then try the six directions of the right hand.
        let mut moved = false;
        for axis in 0..6 {
            for _ in 0..5 {
                run.step(right_hand(hand.into(), 0.0), Hand::ABSENT, None);
            }
            let before = run.q();
            let mut direction = Vector3::zeros();
            direction[axis / 2] = if axis % 2 == 0 { 1.0 } else { -1.0 };
            for _ in 0..300 {
                hand += direction * 0.1 * DT;
                run.step(right_hand(hand.into(), 1.0), Hand::ABSENT, None);
            }
            let after = run.q();
            if before.iter().zip(&after).any(|(a, b)| (a - b).abs() > 1e-3) {
                moved = true;
                break;
            }
        }
        prop_assert!(moved, "no hand direction moved the arm");
    }
}

/// Collects what the table scenario's trial did.
struct Watch {
    referee: Referee,
    min: f64,
    contact: bool,
}

impl CycleSink for Watch {
    fn cycle(&mut self, report: &CycleReport) {
        let q = &report.measured.q.as_slice()[..7];
        self.min = self.min.min(self.referee.distance(q));
        self.contact |= report.measured.collision;
    }
}

#[test]
fn the_table_scenario_runs_by_the_scripted_operator_without_touching_anything() {
    let scenario = Scenario::from_toml(
        &std::fs::read_to_string("../../scenarios/thesis_with_table.toml").unwrap(),
    )
    .unwrap();
    assert_eq!(scenario.obstacles.len(), 2);
    let chain = Chain::iiwa7();
    for avoidance in [false, true] {
        let mut config = TeleopConfig::default();
        config.clearance.avoidance = avoidance;
        let sim = RapierBackend::with_obstacles(
            &chain,
            &scenario.q_start(),
            DT,
            &ServerConfig::default().simulation,
            &scenario.obstacles,
        )
        .unwrap();
        let mut cycle = Cycle::new(
            Teleop::with_obstacles(chain.clone(), config, &scenario.obstacles).unwrap(),
            Box::new(sim),
        );
        let mut watch = Watch {
            referee: Referee::new(&scenario.obstacles),
            min: f64::INFINITY,
            contact: false,
        };
        let result = run_trial(
            &mut cycle,
            &scenario,
            Strategy::EndEffectorOnly,
            &OperatorScript::default(),
            DT,
            &mut watch,
        );
        assert!(
            result.max_fraction > 0.5,
            "avoidance {avoidance}: {}",
            result.max_fraction
        );
        assert!(!watch.contact, "avoidance {avoidance}: touched");
        assert!(watch.min >= 0.009, "avoidance {avoidance}: {} m", watch.min);
    }
}

#[test]
fn obstacles_are_validated_like_the_rest_of_the_config() {
    let bad = [
        "[[obstacles]]\nname = \"t\"\nshape = \"box\"\nsize = [1.0, 0.0, 1.0]\nposition = [0, 0, 0]",
        "[[obstacles]]\nname = \"t\"\nshape = \"sphere\"\nradius = 0.1\nlength = 0.2\nposition = [0, 0, 0]",
        "[[obstacles]]\nname = \"\"\nshape = \"sphere\"\nradius = 0.1\nposition = [0, 0, 0]",
        "[[obstacles]]\nname = \"t\"\nshape = \"cone\"\nradius = 0.1\nposition = [0, 0, 0]",
        "[[obstacles]]\nname = \"t\"\nshape = \"sphere\"\nradius = 0.1\nposition = [0, 0, 0]\n[[obstacles]]\nname = \"t\"\nshape = \"sphere\"\nradius = 0.2\nposition = [1, 0, 0]",
        "[teleop.clearance]\nslow_distance = 0.01\nstop_distance = 0.02",
        "[teleop.clearance]\nescape_speed = 0.0",
        "[teleop.clearance]\nignore_pairs = [[\"link_1\", \"link_99\"]]",
    ];
    for text in bad {
        let refused = ServerConfig::from_toml(text).and_then(|c| {
            let chain = c.chain()?;
            c.teleop(&chain, &c.teleop).map(|_| ())
        });
        assert!(refused.is_err(), "accepted: {text}");
    }
    let good = ServerConfig::from_toml(
        "[[obstacles]]\nname = \"pole\"\nshape = \"cylinder\"\nradius = 0.05\nlength = 1.0\nposition = [0.6, 0.3, 0.5]\nrpy_deg = [90, 0, 0]",
    )
    .unwrap();
    assert_eq!(good.obstacles[0].shape, ObstacleShape::Cylinder);
    let chain = good.chain().unwrap();
    assert_eq!(
        good.teleop(&chain, &good.teleop)
            .unwrap()
            .clearance()
            .pair_count(),
        21 + 7 + 7
    );
}

#[test]
fn the_same_inputs_give_bit_identical_distances() {
    let chain = Chain::iiwa7();
    let obstacles = [ObstacleConfig::cuboid(
        "block",
        [0.3, 0.3, 0.3],
        [0.6, 0.0, 0.3],
    )];
    let run = || {
        let mut c = Clearance::new(&chain, &ClearanceConfig::default(), &obstacles).unwrap();
        let mut out = Vec::new();
        for k in 0..200 {
            let s = k as f64 * 0.01;
            let q = [s, 0.6 + s, -s, -1.2, 0.3 * s, 0.9, 0.0];
            let r = c.update(&chain, &frames_at(&chain, &q));
            out.push(r.min_distance().to_bits());
            out.extend(r.near().iter().map(|p| p.distance.to_bits()));
        }
        out
    };
    assert_eq!(run(), run());
}

/// A box whose top face is `depth` m above the flange, 0.2 m wide and reaching 0.3 m down:
/// the wrist dips into it from above.
fn box_around_the_wrist(depth: f64) -> ObstacleConfig {
    let flange = Chain::iiwa7().flange_pose(&Q0).unwrap().translation.vector;
    ObstacleConfig::cuboid(
        "crate",
        [0.2, 0.2, 0.3],
        [flange.x, flange.y, flange.z + depth - 0.15],
    )
}

#[test]
fn started_inside_a_box_every_way_out_moves_and_only_deeper_is_refused() {
    // Issue 27 item 5: the first state already reports the contact with its pair; after a fresh
    // clutch, any hand direction that does not push the wrist deeper moves the arm (up and out,
    // and sideways towards the box's sides), at no more than the escape speed; down, deeper in,
    // does nothing.
    let obstacles = [box_around_the_wrist(0.03)];
    let directions: [(&str, Vector3<f64>, bool); 6] = [
        ("+z", Vector3::z(), true),
        ("+x", Vector3::x(), true),
        ("-x", -Vector3::x(), true),
        ("+y", Vector3::y(), true),
        ("-y", -Vector3::y(), true),
        ("-z", -Vector3::z(), false),
    ];
    let chain = Chain::iiwa7();
    for (name, direction, leads_out) in directions {
        let mut run = Run {
            teleop: Teleop::with_obstacles(chain.clone(), TeleopConfig::default(), &obstacles)
                .unwrap(),
            measured: MeasuredState::at_rest(&Q0),
            seq: 0,
        };
        let home = Vector3::new(0.3, -0.2, 1.0);
        let first = run.step(right_hand(home.into(), 0.0), Hand::ABSENT, None);
        assert_eq!(
            first.status.code,
            StatusCode::Collision,
            "{name}: {:?} at {} m",
            first.status,
            scene_distance(&obstacles, &run.q())
        );
        assert_eq!(first.status.pair.map(|p| p.1), Some(Body::Obstacle(0)));
        for _ in 0..5 {
            run.step(right_hand(home.into(), 0.0), Hand::ABSENT, None);
        }
        let start = chain.flange_pose(&run.q()).unwrap().translation.vector;
        let depth0 = scene_distance(&obstacles, &run.q());
        let mut hand = home;
        let mut fastest = 0.0f64;
        let mut last = start;
        let mut referee = Referee::new(&obstacles);
        for k in 0..1000 {
            hand += direction * (0.05 * DT);
            let out = run.step(right_hand(hand.into(), 1.0), Hand::ABSENT, None);
            let flange = out.flange.translation.vector;
            fastest = fastest.max((flange - last).norm() / DT);
            last = flange;
            // Never deeper than at the start (the referee's own model, every 20 ms).
            if k % 20 == 0 {
                assert!(
                    referee.distance(&run.q()) >= depth0 - 1e-6,
                    "{name}: deeper"
                );
            }
        }
        let moved = (last - start).dot(&direction);
        if leads_out {
            assert!(
                moved > 0.02,
                "{name}: the flange moved {moved} m along the hand"
            );
        } else {
            assert!(moved < 1e-3, "{name}: pushed {moved} m deeper");
        }
        // At most the escape speed (0.25 of 0.25 m/s) while in contact.
        assert!(fastest <= 0.0625 + 2e-3, "{name}: {fastest} m/s");
    }
}
