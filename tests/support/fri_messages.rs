//! A monitoring message as a KUKA controller sends it, for the FRI tests and benches
//! (`#[path]`-included): header, connection info, robot info (normal operation, all drives
//! active, automatic mode), measured and external torques, measured joints, timestamp, and the
//! interpolator's setpoint; and a joint position command as the client answers it.

use selfmotion_server::robot::fri::proto::{
    ConnectionInfo, DriveState, FriCommandMessage, FriConnectionQuality, FriMonitoringMessage,
    FriSessionState, JointValues, MessageCommandData, MessageHeader, MessageIpoData,
    MessageMonitorData, OperationMode, RobotInfo, SafetyState, TimeStamp,
};
use selfmotion_server::robot::fri::{COMMAND_ID, MONITORING_ID};

/// Message `seq` in `state` with `quality`, every `period_ms`, a reply due every `multiplier`
/// messages; measured joints `q`, interpolator setpoint `ipo`.
#[allow(dead_code)] // not every including file uses both builders
pub fn monitoring(
    seq: u32,
    state: FriSessionState,
    quality: FriConnectionQuality,
    period_ms: u32,
    multiplier: u32,
    q: &[f64],
    ipo: &[f64],
) -> FriMonitoringMessage {
    FriMonitoringMessage {
        header: MessageHeader {
            message_identifier: MONITORING_ID,
            sequence_counter: seq,
            reflected_sequence_counter: 0,
        },
        connection_info: Some(ConnectionInfo {
            session_state: state as i32,
            quality: quality as i32,
            send_period: Some(period_ms),
            receive_multiplier: Some(multiplier),
        }),
        robot_info: Some(RobotInfo {
            number_of_joints: Some(7),
            safety_state: Some(SafetyState::NormalOperation as i32),
            drive_state: vec![DriveState::Active as i32; 7],
            operation_mode: Some(OperationMode::AutomaticMode as i32),
            ..Default::default()
        }),
        monitor_data: Some(MessageMonitorData {
            measured_joint_position: Some(JointValues { value: q.to_vec() }),
            measured_torque: Some(JointValues {
                value: vec![0.5; 7],
            }),
            external_torque: Some(JointValues {
                value: vec![0.1; 7],
            }),
            timestamp: Some(TimeStamp {
                sec: 1_700_000_000,
                nanosec: 500_000_000,
            }),
            ..Default::default()
        }),
        ipo_data: Some(MessageIpoData {
            joint_position: Some(JointValues {
                value: ipo.to_vec(),
            }),
            tracking_performance: Some(1.0),
            ..Default::default()
        }),
        ..Default::default()
    }
}

/// A joint position command: the client's counter `seq`, answering message `reflected`.
#[allow(dead_code)] // not every including file uses both builders
pub fn command(seq: u32, reflected: u32, q: &[f64]) -> FriCommandMessage {
    FriCommandMessage {
        header: MessageHeader {
            message_identifier: COMMAND_ID,
            sequence_counter: seq,
            reflected_sequence_counter: reflected,
        },
        command_data: Some(MessageCommandData {
            joint_position: Some(JointValues { value: q.to_vec() }),
            ..Default::default()
        }),
    }
}
