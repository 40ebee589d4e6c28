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
        out.header.sequence_counter, 4,
        "one per reply sent (none in IDLE)"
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
    assert_eq!(s.observe(&empty), Err(FriFault::MissingJoints));
}
