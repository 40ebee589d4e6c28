//! The FRI client session on its own: replies per session state, the receive multiplier, the
//! counters (wrap, reflected), stale messages, and the faults that keep the arm from moving.
#![cfg(feature = "fri")]

use selfmotion_kinematics::joint_vector;
use selfmotion_server::robot::fri::proto::{
    DriveState, FriCommandMessage, FriConnectionQuality, FriMonitoringMessage, FriSessionState,
    SafetyState,
};
use selfmotion_server::robot::fri::{FriFault, Session, joints};

#[path = "../../../tests/support/fri_messages.rs"]
mod fri_messages;

const Q: [f64; 7] = [0.1, 0.2, 0.3, -1.0, 0.0, 0.8, 0.0];
const IPO: [f64; 7] = [0.11, 0.2, 0.3, -1.0, 0.0, 0.8, 0.0];

fn message(
    seq: u32,
    state: FriSessionState,
    quality: FriConnectionQuality,
    m: u32,
) -> FriMonitoringMessage {
    fri_messages::monitoring(seq, state, quality, 2, m, &Q, &IPO)
}

fn sent_joints(out: &FriCommandMessage) -> Option<Vec<f64>> {
    out.command_data
        .as_ref()
        .and_then(|d| joints(&d.joint_position))
        .map(<[f64]>::to_vec)
}

#[test]
fn each_session_state_gets_its_reply() {
    use FriSessionState::*;
    let mut s = Session::new();
    let mut out = FriCommandMessage::default();
    let command = joint_vector(&[0.12, 0.2, 0.3, -1.0, 0.0, 0.8, 0.0]);
    let good = FriConnectionQuality::Excellent;
    let o = s.observe(&message(1, Idle, good, 1)).unwrap();
    assert!(!s.reply(&o, Some(&command), &mut out), "nothing in IDLE");
    let o = s.observe(&message(2, MonitoringWait, good, 1)).unwrap();
    assert!(s.reply(&o, Some(&command), &mut out));
    assert_eq!(out.command_data, None, "header only while monitoring");
    let o = s.observe(&message(3, MonitoringReady, good, 1)).unwrap();
    assert!(s.reply(&o, Some(&command), &mut out));
    assert_eq!(out.command_data, None);
    let o = s.observe(&message(4, CommandingWait, good, 1)).unwrap();
    assert!(s.reply(&o, Some(&command), &mut out));
    assert_eq!(
        sent_joints(&out).unwrap(),
        IPO.to_vec(),
        "the IPO setpoint, echoed"
    );
    let o = s.observe(&message(5, CommandingActive, good, 1)).unwrap();
    assert!(o.commandable().is_ok());
    assert!(s.reply(&o, Some(&command), &mut out));
    assert_eq!(sent_joints(&out).unwrap(), command.as_slice()[..7].to_vec());
    assert_eq!(out.header.reflected_sequence_counter, 5);
    assert_eq!(
        out.header.sequence_counter, 3,
        "0 for the first reply, one more per reply sent (none in IDLE)"
    );
}

#[test]
fn the_receive_multiplier_sets_the_reply_cadence() {
    let mut s = Session::new();
    let mut out = FriCommandMessage::default();
    let mut sent = 0;
    for seq in 1..=20 {
        let o = s
            .observe(&message(
                seq,
                FriSessionState::MonitoringReady,
                FriConnectionQuality::Good,
                5,
            ))
            .unwrap();
        sent += u32::from(s.reply(&o, None, &mut out));
    }
    assert_eq!(sent, 4);
}

#[test]
fn stale_and_repeated_messages_are_not_answered_and_gaps_count_as_lost() {
    let mut s = Session::new();
    let m = |seq| {
        message(
            seq,
            FriSessionState::MonitoringReady,
            FriConnectionQuality::Good,
            1,
        )
    };
    s.observe(&m(10)).unwrap();
    assert_eq!(s.observe(&m(10)), Err(FriFault::Stale));
    assert_eq!(s.observe(&m(9)), Err(FriFault::Stale));
    s.observe(&m(13)).unwrap();
    assert_eq!(s.lost(), 2);
    // Counters wrap at 2³².
    let mut s = Session::new();
    s.observe(&m(u32::MAX)).unwrap();
    assert!(s.observe(&m(0)).is_ok());
}

#[test]
fn commanding_needs_good_quality_no_safety_stop_and_active_drives() {
    let mut s = Session::new();
    let o = s
        .observe(&message(
            1,
            FriSessionState::CommandingActive,
            FriConnectionQuality::Fair,
            1,
        ))
        .unwrap();
    assert_eq!(
        o.commandable(),
        Err(FriFault::Quality(FriConnectionQuality::Fair))
    );
    let mut stop = message(
        2,
        FriSessionState::CommandingActive,
        FriConnectionQuality::Good,
        1,
    );
    stop.robot_info.as_mut().unwrap().safety_state = Some(SafetyState::SafetyStopLevel0 as i32);
    let o = s.observe(&stop).unwrap();
    assert_eq!(
        o.commandable(),
        Err(FriFault::SafetyStop(SafetyState::SafetyStopLevel0))
    );
    let mut off = message(
        3,
        FriSessionState::CommandingActive,
        FriConnectionQuality::Good,
        1,
    );
    off.robot_info.as_mut().unwrap().drive_state[3] = DriveState::Off as i32;
    let o = s.observe(&off).unwrap();
    assert_eq!(o.commandable(), Err(FriFault::DrivesNotActive));
    let o = s
        .observe(&message(
            4,
            FriSessionState::MonitoringReady,
            FriConnectionQuality::Good,
            1,
        ))
        .unwrap();
    assert_eq!(
        o.commandable(),
        Err(FriFault::NotCommanding(FriSessionState::MonitoringReady))
    );
    let mut empty = message(
        5,
        FriSessionState::CommandingActive,
        FriConnectionQuality::Good,
        1,
    );
    empty.monitor_data = None;
    let o = s.observe(&empty).unwrap();
    assert_eq!(o.q, None);
    assert_eq!(o.commandable(), Err(FriFault::MissingJoints));
}

fn with_safety(mut m: FriMonitoringMessage, stop: bool) -> FriMonitoringMessage {
    if stop {
        m.robot_info.as_mut().unwrap().safety_state = Some(SafetyState::SafetyStopLevel1 as i32);
    }
    m
}

#[test]
fn the_first_reply_carries_counter_0_and_the_counter_goes_on_across_sessions() {
    use FriSessionState::*;
    let good = FriConnectionQuality::Good;
    let mut s = Session::new();
    let mut out = FriCommandMessage::default();
    let mut sent = Vec::new();
    for (seq, state) in [
        (5, MonitoringWait),
        (6, MonitoringReady),
        (7, Idle),
        (0, MonitoringWait),
    ] {
        let o = s.observe(&message(seq, state, good, 1)).unwrap();
        if s.reply(&o, None, &mut out) {
            sent.push((
                out.header.sequence_counter,
                out.header.reflected_sequence_counter,
            ));
        }
    }
    assert_eq!(
        sent,
        vec![(0, 5), (1, 6), (2, 0)],
        "no reply in IDLE, never reset"
    );
    assert_eq!(s.sequence(), 3);
}

#[test]
fn a_message_without_joints_is_answered_with_the_header() {
    let mut s = Session::new();
    let mut out = FriCommandMessage::default();
    for (seq, state) in [
        (1, FriSessionState::MonitoringWait),
        (2, FriSessionState::MonitoringReady),
    ] {
        let mut m = message(seq, state, FriConnectionQuality::Excellent, 1);
        m.monitor_data = None;
        let o = s.observe(&m).unwrap();
        assert!(s.reply(&o, None, &mut out), "answered as the SDK does");
        assert_eq!(out.command_data, None);
        assert_eq!(out.header.reflected_sequence_counter, seq);
    }
}

#[test]
fn a_restarted_controller_whose_counter_begins_again_is_a_new_stream() {
    use FriSessionState::*;
    let good = FriConnectionQuality::Good;
    let mut s = Session::new();
    for seq in 0..6476 {
        s.observe(&message(seq, CommandingActive, good, 1)).unwrap();
    }
    assert_eq!(s.streams(), 1);
    // The new session's counter starts at 0, in monitoring: answered at once.
    let o = s.observe(&message(0, MonitoringWait, good, 1)).unwrap();
    assert!(o.new_stream);
    assert_eq!(s.streams(), 2);
    assert_eq!(s.lost(), 0, "a new stream is no loss");
    s.observe(&message(1, MonitoringWait, good, 1)).unwrap();
    // Within the stream a duplicate or a reordered message stays stale.
    assert_eq!(
        s.observe(&message(1, MonitoringWait, good, 1)),
        Err(FriFault::Stale)
    );
    for seq in 2..200 {
        s.observe(&message(seq, MonitoringReady, good, 1)).unwrap();
    }
    let window = selfmotion_server::robot::fri::session::REORDER_WINDOW;
    assert_eq!(
        s.observe(&message(199 - window, MonitoringReady, good, 1)),
        Err(FriFault::Stale),
        "reordered within the window"
    );
    // An old datagram that claims commanding is never a new session (sessions start monitoring).
    s.observe(&message(5000, CommandingActive, good, 1))
        .unwrap();
    assert_eq!(
        s.observe(&message(10, CommandingActive, good, 1)),
        Err(FriFault::Stale)
    );
    assert_eq!(s.streams(), 2);
}

#[test]
fn idle_or_a_silence_ends_the_stream_so_any_counter_starts_the_next() {
    use FriSessionState::*;
    let good = FriConnectionQuality::Good;
    let mut s = Session::new();
    s.observe(&message(40, MonitoringReady, good, 1)).unwrap();
    s.observe(&message(41, Idle, good, 1)).unwrap();
    let o = s.observe(&message(41, MonitoringWait, good, 1)).unwrap();
    assert!(
        o.new_stream,
        "after IDLE even the same counter is a new session's"
    );
    s.observe(&message(42, MonitoringReady, good, 1)).unwrap();
    s.end_stream();
    let o = s.observe(&message(3, MonitoringWait, good, 1)).unwrap();
    assert!(o.new_stream, "after a silence");
    assert_eq!(s.streams(), 3);
}

#[test]
fn under_a_safety_stop_in_commanding_the_reply_holds_the_last_command_not_the_ipo() {
    use FriSessionState::*;
    let good = FriConnectionQuality::Excellent;
    let mut s = Session::new();
    let mut out = FriCommandMessage::default();
    let command = joint_vector(&[0.3, 0.2, 0.3, -1.0, 0.0, 0.8, 0.0]);
    let o = s.observe(&message(1, CommandingWait, good, 1)).unwrap();
    s.reply(&o, None, &mut out);
    assert_eq!(sent_joints(&out).unwrap(), IPO.to_vec());
    let o = s.observe(&message(2, CommandingActive, good, 1)).unwrap();
    s.reply(&o, Some(&command), &mut out);
    assert_eq!(sent_joints(&out).unwrap(), command.as_slice()[..7].to_vec());
    // A safety stop: the IPO (the positionHold pose) lies 0.19 rad from the command.
    for seq in 3..6 {
        let o = s
            .observe(&with_safety(message(seq, CommandingActive, good, 1), true))
            .unwrap();
        assert!(o.commandable().is_err());
        assert!(s.reply(&o, Some(&command), &mut out));
        assert_eq!(
            sent_joints(&out).unwrap(),
            command.as_slice()[..7].to_vec(),
            "the hold is the last command sent"
        );
    }
    assert_eq!(s.last_sent(), Some(command));
    // Back in monitoring nothing is held; the next overlay echoes IPO again.
    let o = s.observe(&message(6, MonitoringReady, good, 1)).unwrap();
    s.reply(&o, None, &mut out);
    assert_eq!((out.command_data.clone(), s.last_sent()), (None, None));
}
