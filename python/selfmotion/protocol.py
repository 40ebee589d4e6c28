"""``ctypes`` mirrors of the iceoryx2 messages (``docs/protocol.md``), for programs that talk to
the server with the PyPI ``iceoryx2`` package directly. :class:`selfmotion.Client` does not need
them (it uses the Rust client); a test checks every offset against the Rust layout.

Each structure's ``type_name()`` is the name the Rust side registers, which iceoryx2 compares
when a service is opened.
"""

from __future__ import annotations

import ctypes

__all__ = [
    "MAX_JOINTS",
    "MAX_GROUPS",
    "HandMsg",
    "OperatorInputMsg",
    "RobotStateMsg",
    "FeedbackMsg",
    "JointCommandMsg",
    "MeasuredStateMsg",
    "MESSAGES",
]

#: Joint capacity of every message; ``dof`` says how many entries are valid.
MAX_JOINTS = 8
#: Joint-group capacity of the feedback message.
MAX_GROUPS = 8

_F64 = ctypes.c_double
_JOINTS = _F64 * MAX_JOINTS


class HandMsg(ctypes.Structure):
    """One hand controller."""

    _fields_ = [
        ("position", _F64 * 3),
        ("orientation", _F64 * 4),
        ("trigger", _F64),
        ("grip", _F64),
        ("buttons", ctypes.c_uint32),
        ("tracked", ctypes.c_uint32),
    ]

    @staticmethod
    def type_name() -> str:
        return "selfmotion::Hand"


class OperatorInputMsg(ctypes.Structure):
    """Operator input (service ``selfmotion/input``)."""

    _fields_ = [
        ("seq", ctypes.c_uint64),
        ("timestamp", _F64),
        ("client_id", ctypes.c_uint64),
        ("right", HandMsg),
        ("left", HandMsg),
        ("group", ctypes.c_int32),
        ("flags", ctypes.c_uint32),
    ]

    @staticmethod
    def type_name() -> str:
        return "selfmotion::OperatorInput"


class RobotStateMsg(ctypes.Structure):
    """Robot state (service ``selfmotion/state``), one per control cycle."""

    _fields_ = [
        ("cycle", ctypes.c_uint64),
        ("t", _F64),
        ("input_seq", ctypes.c_uint64),
        ("dof", ctypes.c_uint32),
        ("mode", ctypes.c_uint32),
        ("status", ctypes.c_uint32),
        ("status_joint", ctypes.c_int32),
        ("q", _JOINTS),
        ("qd", _JOINTS),
        ("q_cmd", _JOINTS),
        ("flange_position", _F64 * 3),
        ("flange_orientation", _F64 * 4),
        ("target_position", _F64 * 3),
        ("target_orientation", _F64 * 4),
        ("has_target", ctypes.c_uint32),
        ("collision", ctypes.c_uint32),
        ("sigma_min", _F64),
        ("sigma_min_position", _F64),
        ("twist", _F64),
        ("direction", _F64),
        ("period_error", _F64),
        ("compute_time", _F64),
        ("overruns", ctypes.c_uint64),
        ("inputs_received", ctypes.c_uint32),
        ("clients_seen", ctypes.c_uint32),
        ("owner", ctypes.c_uint64),
        ("has_owner", ctypes.c_uint32),
        ("refused_inputs", ctypes.c_uint32),
        ("flags", ctypes.c_uint32),
        ("fault", ctypes.c_uint32),
        ("torque", _JOINTS),
        ("external_torque", _JOINTS),
        ("has_robot_report", ctypes.c_uint32),
        ("robot_session", ctypes.c_uint32),
        ("robot_quality", ctypes.c_uint32),
        ("robot_safety", ctypes.c_uint32),
        ("robot_drives_active", ctypes.c_uint32),
        ("has_redundancy", ctypes.c_uint32),
        ("robot_tracking", _F64),
        ("robot_redundancy", _F64),
        ("status_pair", ctypes.c_uint32 * 2),
        ("clearance_state", ctypes.c_uint32),
        ("has_closest", ctypes.c_uint32),
        ("closest_pair", ctypes.c_uint32 * 2),
        ("closest_distance", _F64),
        ("closest_point_a", _F64 * 3),
        ("closest_point_b", _F64 * 3),
    ]

    @staticmethod
    def type_name() -> str:
        return "selfmotion::RobotState"


class FeedbackMsg(ctypes.Structure):
    """Operator feedback (service ``selfmotion/feedback``)."""

    _fields_ = [
        ("cycle", ctypes.c_uint64),
        ("t", _F64),
        ("dof", ctypes.c_uint32),
        ("groups", ctypes.c_uint32),
        ("normalized", _JOINTS),
        ("joint_state", ctypes.c_uint8 * MAX_JOINTS),
        ("color", ctypes.c_uint8 * MAX_JOINTS),
        ("hints", ctypes.c_int8 * MAX_GROUPS),
        ("singular", ctypes.c_uint32),
        ("haptic_hand", ctypes.c_int32),
        ("haptic_amplitude", _F64),
        ("haptic_duration", _F64),
        ("group_residuals", _F64 * MAX_GROUPS),
        ("clearance_state", ctypes.c_uint32),
        ("clearance_color", ctypes.c_uint32),
    ]

    @staticmethod
    def type_name() -> str:
        return "selfmotion::Feedback"


class JointCommandMsg(ctypes.Structure):
    """Joint position command to an external robot (service ``selfmotion/joint_command``)."""

    _fields_ = [
        ("seq", ctypes.c_uint64),
        ("t", _F64),
        ("dof", ctypes.c_uint32),
        ("reserved", ctypes.c_uint32),
        ("q", _JOINTS),
    ]

    @staticmethod
    def type_name() -> str:
        return "selfmotion::JointCommand"


class MeasuredStateMsg(ctypes.Structure):
    """Measured joint state from an external robot (service ``selfmotion/joint_state``)."""

    _fields_ = [
        ("t", _F64),
        ("dof", ctypes.c_uint32),
        ("collision", ctypes.c_uint32),
        ("q", _JOINTS),
        ("qd", _JOINTS),
        ("setpoint", _JOINTS),
        ("has_setpoint", ctypes.c_uint32),
        ("compliant", ctypes.c_uint32),
    ]

    @staticmethod
    def type_name() -> str:
        return "selfmotion::MeasuredState"


#: Rust type name → mirror.
MESSAGES: dict[str, type[ctypes.Structure]] = {
    "HandMsg": HandMsg,
    "OperatorInputMsg": OperatorInputMsg,
    "RobotStateMsg": RobotStateMsg,
    "FeedbackMsg": FeedbackMsg,
    "JointCommandMsg": JointCommandMsg,
    "MeasuredStateMsg": MeasuredStateMsg,
}
