//! The offline session (core + simulated backend in-process), decoded snapshots, recordings read
//! back with the log reader, and the codes' wire round trips.

use std::f64::consts::FRAC_PI_2;

use selfmotion_server::apps::session::{SessionBuilder, SessionError};
use selfmotion_server::config::{BackendKind, ServerConfig};
use selfmotion_server::record::reader::read_log;
use selfmotion_server::{BarColor, Hand, JointStatus, Mode, StatusCode};

fn config(backend: BackendKind) -> ServerConfig {
    ServerConfig {
        backend,
        ..ServerConfig::default()
    }
}

const Q0: [f64; 7] = [0.0, 0.6, 0.0, -1.2, 0.0, 0.9, 0.0];

fn hand(z: f64) -> Hand {
    Hand::at([0.3, -0.2, z], [0.0, 0.0, 0.0, 1.0], 1.0)
}

#[test]
fn end_effector_motion_moves_the_measured_flange() {
    for backend in [BackendKind::Kinematic, BackendKind::Rapier] {
        let mut s = SessionBuilder::new(config(backend))
            .q0(Q0.to_vec())
            .build()
            .unwrap();
        // The hand comes in released: the clutch engages on a press edge.
        let released = Hand {
            trigger: 0.0,
            ..hand(1.0)
        };
        assert_eq!(
            s.step(Some(released), None, None, 1).unwrap().mode,
            Mode::Hold
        );
        let first = s.step(Some(hand(1.0)), None, None, 1).unwrap();
        assert_eq!(first.mode, Mode::EndEffector);
        for k in 1..=500 {
            s.step(Some(hand(1.0 + 0.05 * k as f64 / 500.0)), None, None, 1)
                .unwrap();
        }
        let last = s.step(Some(hand(1.05)), None, None, 300).unwrap();
        let dz = last.flange.translation.z - first.flange.translation.z;
        assert!((dz - 0.05).abs() < 2e-3, "{backend:?}: moved {dz}");
        assert_eq!(last.q.len(), 7);
        assert!((s.time() - 0.802).abs() < 1e-9);
    }
}

#[test]
fn disabled_null_space_keeps_the_left_hand_from_moving_the_arm() {
    let mut cfg = config(BackendKind::Kinematic);
    cfg.teleop.null_space.enabled = false;
    let mut s = SessionBuilder::new(cfg).q0(Q0.to_vec()).build().unwrap();
    let left = |angle: f64| {
        Hand::at(
            [0.0, 0.3, 1.0],
            [(angle / 2.0).sin(), 0.0, 0.0, (angle / 2.0).cos()],
            1.0,
        )
    };
    // A hand turns over a few inputs (a jump of more than 30° in one input is refused).
    let turn = |s: &mut selfmotion_server::apps::session::Session| {
        let released = Hand {
            trigger: 0.0,
            ..left(0.0)
        };
        s.step(None, Some(released), Some(0), 1).unwrap();
        s.step(None, Some(left(0.0)), Some(0), 10).unwrap();
        for k in 1..8 {
            s.step(None, Some(left(0.1 * k as f64)), Some(0), 10)
                .unwrap();
        }
        s.step(None, Some(left(0.8)), Some(0), 500).unwrap()
    };
    let st = turn(&mut s);
    assert_eq!(st.mode, Mode::Hold);
    assert!(st.q.iter().zip(Q0).all(|(a, b)| (a - b).abs() < 1e-9));

    let mut enabled = SessionBuilder::new(config(BackendKind::Kinematic))
        .q0(Q0.to_vec())
        .build()
        .unwrap();
    let moved = turn(&mut enabled);
    assert_eq!(moved.mode, Mode::NullSpace);
    assert!((moved.q[0] - Q0[0]).abs() > 0.05);
}

#[test]
fn bad_arguments_are_typed_errors() {
    let err = SessionBuilder::new(config(BackendKind::Kinematic))
        .q0(vec![0.0; 6])
        .build()
        .unwrap_err();
    assert!(matches!(
        err,
        SessionError::InvalidArgument { name: "q0", .. }
    ));
    let mut q = Q0.to_vec();
    q[1] = FRAC_PI_2 * 3.0;
    assert!(
        SessionBuilder::new(config(BackendKind::Kinematic))
            .q0(q)
            .build()
            .is_err()
    );
    assert!(matches!(
        SessionBuilder::new(config(BackendKind::External))
            .build()
            .unwrap_err(),
        SessionError::ExternalBackend
    ));
    let mut s = SessionBuilder::new(config(BackendKind::Kinematic))
        .build()
        .unwrap();
    assert!(s.step(None, None, None, 0).is_err());
    s.finish().unwrap();
    assert!(matches!(
        s.step(None, None, None, 1).unwrap_err(),
        SessionError::Finished
    ));
}

#[test]
fn recording_reads_back_with_metadata_and_decimation() {
    let dir = std::env::temp_dir().join(format!("selfmotion-session-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("trial.mcap");
    let mut s = SessionBuilder::new(config(BackendKind::Kinematic))
        .record(&path)
        .record_every(10)
        .metadata("participant", "7")
        .build()
        .unwrap();
    let st = s.step(Some(hand(1.0)), None, None, 1000).unwrap();
    let summary = s.finish().unwrap().unwrap();
    assert_eq!(
        (summary.state, summary.input, summary.dropped),
        (100, 100, 0)
    );
    let log = read_log(&path, &[]).unwrap();
    assert!(!log.truncated);
    assert_eq!(log.metadata["selfmotion.session"]["participant"], "7");
    let state = &log.channels["/state"];
    assert_eq!(state.len(), 100);
    assert_eq!(state.column("q[3]").unwrap()[99], st.q[3]);
    // Log times are on the Unix epoch; the first state is 10 ms into the session.
    assert!(log.start_time_unix_ns() > 1_700_000_000_000_000_000);
    assert_eq!(state.log_time[0] - log.start_time_unix_ns(), 10_000_000);
    assert_eq!(log.session_time(state.log_time[0]), 0.01);
    let only = read_log(&path, &["/input"]).unwrap();
    assert_eq!(only.channels.keys().collect::<Vec<_>>(), ["/input"]);
    assert_eq!(
        only.channels["/input"].column("right.position[2]").unwrap()[0],
        1.0
    );
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn wire_codes_round_trip() {
    for code in StatusCode::ALL {
        assert_eq!(StatusCode::from_code(code as u32), Some(code));
    }
    assert_eq!(StatusCode::from_code(99), None);
    for m in [Mode::Hold, Mode::EndEffector, Mode::NullSpace] {
        assert_eq!(Mode::from_code(m as u32), Some(m));
    }
    for j in [
        JointStatus::Ok,
        JointStatus::Near,
        JointStatus::AtLower,
        JointStatus::AtUpper,
    ] {
        assert_eq!(JointStatus::from_code(j as u8), Some(j));
    }
    for c in [BarColor::Green, BarColor::Red, BarColor::Magenta] {
        assert_eq!(BarColor::from_code(c as u8), Some(c));
        assert!(!c.as_str().is_empty());
    }
}
