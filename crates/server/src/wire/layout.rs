//! Message layouts, for checking mirrors in other languages (the Python `ctypes` mirror).

use super::{
    FeedbackMsg, HandMsg, JointCommandMsg, MeasuredStateMsg, OperatorInputMsg, RobotStateMsg,
};

/// One field of a message layout.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct FieldLayout {
    /// Field name, as in Rust and in the Python mirror.
    pub name: &'static str,
    /// Byte offset from the start of the message.
    pub offset: usize,
    /// Size in bytes.
    pub size: usize,
}

/// The in-memory layout of one message type, for checking mirrors in other languages.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct MessageLayout {
    /// Rust type name.
    pub name: &'static str,
    /// The iceoryx2 type name the services use.
    pub type_name: &'static str,
    /// `size_of`.
    pub size: usize,
    /// `align_of`.
    pub align: usize,
    /// Fields in declaration order.
    pub fields: Vec<FieldLayout>,
}

macro_rules! layout {
    ($t:ty, $type_name:literal, [$($f:ident),* $(,)?]) => {{
        fn size_of_field<T, F>(_: fn(&T) -> &F) -> usize {
            std::mem::size_of::<F>()
        }
        MessageLayout {
            name: stringify!($t),
            type_name: $type_name,
            size: std::mem::size_of::<$t>(),
            align: std::mem::align_of::<$t>(),
            fields: vec![$(FieldLayout {
                name: stringify!($f),
                offset: std::mem::offset_of!($t, $f),
                size: size_of_field::<$t, _>(|m| &m.$f),
            }),*],
        }
    }};
}

/// Layouts of every message type (the Python package checks its `ctypes` mirror against these).
pub fn layouts() -> Vec<MessageLayout> {
    vec![
        layout!(
            HandMsg,
            "selfmotion::Hand",
            [position, orientation, trigger, grip, buttons, tracked]
        ),
        layout!(
            OperatorInputMsg,
            "selfmotion::OperatorInput",
            [seq, timestamp, client_id, right, left, group, flags]
        ),
        layout!(
            RobotStateMsg,
            "selfmotion::RobotState",
            [
                cycle,
                t,
                input_seq,
                dof,
                mode,
                status,
                status_joint,
                q,
                qd,
                q_cmd,
                flange_position,
                flange_orientation,
                target_position,
                target_orientation,
                has_target,
                collision,
                sigma_min,
                sigma_min_position,
                twist,
                direction,
                period_error,
                compute_time,
                overruns,
                inputs_received,
                clients_seen,
                owner,
                has_owner,
                refused_inputs,
                flags,
                fault,
                torque,
                external_torque,
                has_robot_report,
                robot_session,
                robot_quality,
                robot_safety,
                robot_drives_active,
                has_redundancy,
                robot_tracking,
                robot_redundancy,
                status_pair,
                clearance_state,
                has_closest,
                closest_pair,
                closest_distance,
                closest_point_a,
                closest_point_b
            ]
        ),
        layout!(
            FeedbackMsg,
            "selfmotion::Feedback",
            [
                cycle,
                t,
                dof,
                groups,
                normalized,
                joint_state,
                color,
                hints,
                singular,
                haptic_hand,
                haptic_amplitude,
                haptic_duration,
                group_residuals,
                clearance_state,
                clearance_color
            ]
        ),
        layout!(
            JointCommandMsg,
            "selfmotion::JointCommand",
            [seq, t, dof, reserved, q]
        ),
        layout!(
            MeasuredStateMsg,
            "selfmotion::MeasuredState",
            [t, dof, collision, q, qd, setpoint, has_setpoint, compliant]
        ),
    ]
}
