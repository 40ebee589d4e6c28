//! Regression test: one control cycle never touches the heap.
#![allow(clippy::needless_range_loop)] // index-heavy joint checks read best with indices

mod common;

#[path = "../../../tests/support/counting_allocator.rs"]
mod counting_allocator;

use common::*;
use counting_allocator::{CountingAllocator, allocations};
use nalgebra::{UnitQuaternion, Vector3};
use selfmotion_kinematics::Chain;
use selfmotion_server::{Hand, LimitPolicy, MeasuredState, Teleop, TeleopConfig};

#[global_allocator]
static GLOBAL: CountingAllocator = CountingAllocator;

#[test]
fn teleop_step_does_not_allocate() {
    for policy in [LimitPolicy::Halt, LimitPolicy::Damped] {
        let mut teleop = Teleop::new(
            Chain::iiwa7(),
            TeleopConfig {
                limit_policy: policy,
                ..Default::default()
            },
        )
        .unwrap();
        let mut m = MeasuredState::at_rest(&[0.0, 0.9, 0.0, -2.0, 0.0, 0.6, 0.0]);
        let twist = UnitQuaternion::from_axis_angle(&Vector3::x_axis(), 0.5);
        let before = allocations();
        for seq in 1..3000u64 {
            let s = seq as f64 * 1e-3;
            // EE towards the elbow limit, then null space, then bad input and silence.
            let (rt, lt) = if seq < 1500 { (1.0, 0.0) } else { (0.0, 1.0) };
            let right = right_hand([-0.1 * s, 0.0, 1.0 - 0.1 * s], rt);
            let left = Hand::at(
                [0.0, 0.3, 1.0],
                if seq < 1600 {
                    LEVEL
                } else {
                    [twist.i, twist.j, twist.k, twist.w]
                },
                lt,
            );
            let mut inp = input(seq, right, left, Some(0));
            if seq % 700 == 0 {
                inp.right.trigger = 5.0;
            }
            let out = if seq > 2800 {
                teleop.step(None, &m, DT)
            } else {
                teleop.step(Some(&inp), &m, DT)
            };
            m = follow(&out);
        }
        let after = allocations();
        assert_eq!(
            after - before,
            0,
            "{policy:?}: {} allocations",
            after - before
        );
    }
}

#[test]
fn a_cycle_with_two_clients_a_stall_and_the_posture_task_does_not_allocate() {
    use selfmotion_server::wire::OperatorInputMsg;
    use selfmotion_server::{CycleStats, Pacer};
    let mut config = TeleopConfig::default();
    config.posture.enabled = true;
    let chain = Chain::iiwa7();
    let mut cycle = selfmotion_server::Cycle::new(
        Teleop::new(chain.clone(), config).unwrap(),
        Box::new(selfmotion_server::robot::KinematicBackend::new(&chain, &Q0)),
    );
    let mut pacer = Pacer::new(DT, 5);
    let mut inputs = Vec::with_capacity(4);
    let before = allocations();
    let mut now = 0.0;
    for seq in 1..3000u64 {
        now += if seq == 1500 { 0.5 } else { DT };
        let s = seq as f64 * 1e-4;
        let a = input(
            seq,
            right_hand([0.3 + s, 0.0, 1.0], 1.0),
            Hand::ABSENT,
            None,
        );
        let b = input(seq, right_hand([0.5, 0.2, 1.0], 1.0), Hand::ABSENT, None);
        inputs.clear();
        inputs.push(OperatorInputMsg::from_input(&a, 1));
        inputs.push(OperatorInputMsg::from_input(&b, 2));
        let tick = pacer.tick(now);
        cycle.run(&inputs, tick, CycleStats::default(), &mut ());
    }
    let after = allocations();
    assert_eq!(after - before, 0, "{} allocations", after - before);
}

#[test]
fn a_cycle_near_obstacles_through_a_contact_and_the_escape_does_not_allocate() {
    use selfmotion_server::core::config::ObstacleConfig;
    let chain = Chain::iiwa7();
    let flange = chain.flange_pose(&Q0).unwrap().translation.vector;
    // A box ahead of the flange, a ball and a capsule near the arm, and (through the start pose)
    // the wrist inside a cylinder: every query kind, EPA included.
    let obstacles = [
        ObstacleConfig::cuboid(
            "box",
            [0.1, 0.4, 0.4],
            [flange.x + 0.08, flange.y, flange.z],
        ),
        ObstacleConfig::sphere("ball", 0.05, [flange.x - 0.1, flange.y + 0.12, flange.z]),
        ObstacleConfig::capsule("pole", 0.03, 0.5, [0.3, -0.15, 0.6]),
        ObstacleConfig::cylinder("post", 0.04, 0.3, [flange.x, flange.y, flange.z]),
    ];
    let mut config = TeleopConfig::default();
    config.clearance.avoidance = true;
    let mut teleop = Teleop::with_obstacles(chain, config, &obstacles).unwrap();
    let mut m = MeasuredState::at_rest(&Q0);
    let before = allocations();
    let mut contact = false;
    for seq in 1..3000u64 {
        let s = seq as f64 * 1e-3;
        // Clutched from the start (held: contact), released, clutched again, backing away.
        let trigger = if (1000..1010).contains(&seq) {
            0.0
        } else {
            1.0
        };
        let right = right_hand([0.3 - 0.05 * s, -0.2, 1.0 + 0.05 * s], trigger);
        let out = teleop.step(Some(&input(seq, right, Hand::ABSENT, None)), &m, DT);
        contact |= out.status.code == selfmotion_server::StatusCode::Collision;
        m = follow(&out);
    }
    let after = allocations();
    assert!(contact, "the start pose is in contact");
    assert_eq!(after - before, 0, "{} allocations", after - before);
}

#[cfg(feature = "live")]
#[test]
fn cycles_feeding_a_recording_and_a_live_view_with_a_viewer_do_not_allocate() {
    use selfmotion_server::record::{LiveSetup, LiveView, Recorder, Scene};
    use selfmotion_server::{CycleStats, Pacer};
    let chain = Chain::iiwa7();
    let dir = std::env::temp_dir().join(format!("selfmotion-noalloc-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let mut recorder = Some(Recorder::start(&dir.join("r.mcap"), &chain, 1 << 14, 10).unwrap());
    let scene = Scene::new(&[], Some(0.0));
    let mut live =
        Some(LiveView::start("127.0.0.1:0", &chain, &LiveSetup::new(1 << 14, 10, scene)).unwrap());
    // A viewer subscribed to /state, so the live thread encodes and sends.
    let port = live.as_ref().unwrap().port();
    let mut request = tungstenite::client::IntoClientRequest::into_client_request(format!(
        "ws://127.0.0.1:{port}"
    ))
    .unwrap();
    request
        .headers_mut()
        .insert("Sec-WebSocket-Protocol", "foxglove.sdk.v1".parse().unwrap());
    let (mut ws, _) = tungstenite::connect(request).unwrap();
    let state_id = loop {
        if let tungstenite::Message::Text(text) = ws.read().unwrap() {
            let v: serde_json::Value = serde_json::from_str(&text).unwrap();
            if let Some(c) = v["channels"]
                .as_array()
                .and_then(|cs| cs.iter().find(|c| c["topic"] == "/state"))
            {
                break c["id"].as_u64().unwrap();
            }
        }
    };
    let subscribe = serde_json::json!({
        "op": "subscribe", "subscriptions": [{ "id": 1, "channelId": state_id }],
    });
    ws.send(tungstenite::Message::text(subscribe.to_string()))
        .unwrap();
    let mut cycle = selfmotion_server::Cycle::new(
        Teleop::new(chain.clone(), TeleopConfig::default()).unwrap(),
        Box::new(selfmotion_server::robot::KinematicBackend::new(&chain, &Q0)),
    );
    let mut pacer = Pacer::new(DT, 5);
    let mut inputs = Vec::with_capacity(1);
    let mut now = 0.0;
    let before = allocations();
    for seq in 1..2000u64 {
        now += DT;
        let a = input(
            seq,
            right_hand([0.3 + seq as f64 * 1e-5, 0.0, 1.0], 1.0),
            Hand::ABSENT,
            None,
        );
        inputs.clear();
        inputs.push(selfmotion_server::wire::OperatorInputMsg::from_input(&a, 1));
        let tick = pacer.tick(now);
        cycle.run(
            &inputs,
            tick,
            CycleStats::default(),
            &mut (&mut recorder, &mut live),
        );
    }
    let after = allocations();
    assert_eq!(after - before, 0, "{} allocations", after - before);
    // The viewer got states, the file has them all.
    let mut binary = 0;
    while binary < 10 {
        if let tungstenite::Message::Binary(_) = ws.read().unwrap() {
            binary += 1;
        }
    }
    live.take().unwrap().finish().unwrap();
    let summary = recorder.take().unwrap().finish().unwrap();
    assert_eq!(summary.state, 1999);
    std::fs::remove_dir_all(&dir).ok();
}
