//! The console's WebSocket messages (JSON text, documented in `docs/console.md`): parsing and
//! validating what a page sends, building what the gateway sends back.

use serde_json::{Value, json};
use thiserror::Error;

use crate::core::input::Hand;
use crate::core::status::StatusCode;
use crate::core::switcher::Mode;
use crate::wire::{FeedbackMsg, RobotStateMsg};

/// Largest text message a page may send, bytes (a full input is ≈ 300 B).
pub const MAX_MESSAGE_BYTES: usize = 4096;

/// What a page asks for.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Role {
    /// Drive the arm (one client at a time).
    Control,
    /// Only watch.
    Watch,
}

impl Role {
    /// `"control"` or `"watch"`.
    pub fn as_str(self) -> &'static str {
        match self {
            Role::Control => "control",
            Role::Watch => "watch",
        }
    }
}

/// One operator input from a page.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PageInput {
    /// The page's sequence number (strictly increasing per connection).
    pub seq: u64,
    /// Right hand (`None`: untracked).
    pub right: Option<Hand>,
    /// Left hand.
    pub left: Option<Hand>,
    /// Selected group, 0-based.
    pub group: Option<usize>,
}

/// A message from a page.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum PageMessage {
    /// `{"type":"hello","role":"control"|"watch"}`.
    Hello(Role),
    /// `{"type":"input", …}`.
    Input(PageInput),
    /// `{"type":"release"}`: give control back.
    Release,
    /// `{"type":"ping","t":…}`: answered with a pong carrying `t`.
    Ping(f64),
}

/// Why a page's message was refused (sent back as `{"type":"error","code":…,"message":…}`).
#[derive(Debug, Error, Clone, PartialEq)]
#[non_exhaustive]
pub enum MessageError {
    /// Longer than [`MAX_MESSAGE_BYTES`].
    #[error("message of {0} bytes is longer than {MAX_MESSAGE_BYTES}")]
    Oversized(usize),
    /// Over the WebSocket layer's 64 KiB limit, or a broken frame: answered, then the
    /// connection closes (the frame cannot be skipped).
    #[error("a message over the 64 KiB WebSocket limit (or a broken frame); the connection closes")]
    Unreadable,
    /// A binary message (the protocol is JSON text).
    #[error("binary messages are not part of the protocol")]
    Binary,
    /// Not JSON, or not a known message, or a field is missing or out of range.
    #[error("{0}")]
    Malformed(String),
    /// An input whose sequence number is not above the last one.
    #[error("input #{got} after #{last}: sequence numbers must increase")]
    OutOfOrder {
        /// The last accepted sequence number.
        last: u64,
        /// The refused one.
        got: u64,
    },
    /// An input from a client that does not hold control.
    #[error("this client does not hold control (another one does, or it asked to watch)")]
    NotController,
    /// Control was asked for while another client holds it.
    #[error("another client holds control; watching")]
    ControlTaken,
    /// No server answers on the iceoryx2 services.
    #[error("no selfmotion server is running on the configured services")]
    NoServer,
}

impl MessageError {
    /// The `code` of the error message.
    pub fn code(&self) -> &'static str {
        match self {
            MessageError::Oversized(_) | MessageError::Unreadable => "oversized",
            MessageError::Binary => "binary",
            MessageError::Malformed(_) => "malformed",
            MessageError::OutOfOrder { .. } => "out_of_order",
            MessageError::NotController => "not_controller",
            MessageError::ControlTaken => "control_taken",
            MessageError::NoServer => "no_server",
        }
    }

    /// The error message.
    pub fn to_json(&self) -> String {
        json!({ "type": "error", "code": self.code(), "message": self.to_string() }).to_string()
    }
}

fn malformed(reason: impl Into<String>) -> MessageError {
    MessageError::Malformed(reason.into())
}

fn numbers<const N: usize>(v: &Value, name: &str) -> Result<[f64; N], MessageError> {
    let items = v
        .as_array()
        .ok_or_else(|| malformed(format!("`{name}` must be an array of {N} numbers")))?;
    if items.len() != N {
        return Err(malformed(format!(
            "`{name}` must have {N} numbers, has {}",
            items.len()
        )));
    }
    let mut out = [0.0; N];
    for (o, item) in out.iter_mut().zip(items) {
        *o = item
            .as_f64()
            .filter(|x| x.is_finite())
            .ok_or_else(|| malformed(format!("`{name}` must hold finite numbers")))?;
    }
    Ok(out)
}

fn unit(v: Option<&Value>, name: &str) -> Result<f64, MessageError> {
    match v {
        None | Some(Value::Null) => Ok(0.0),
        Some(x) => x
            .as_f64()
            .filter(|x| (0.0..=1.0).contains(x))
            .ok_or_else(|| malformed(format!("`{name}` must be a number in 0..1"))),
    }
}

fn hand(v: Option<&Value>, name: &str) -> Result<Option<Hand>, MessageError> {
    let v = match v {
        None | Some(Value::Null) => return Ok(None),
        Some(v) => v,
    };
    let obj = v
        .as_object()
        .ok_or_else(|| malformed(format!("`{name}` must be an object or null")))?;
    let position = numbers::<3>(
        obj.get("position")
            .ok_or_else(|| malformed(format!("`{name}.position` is missing")))?,
        &format!("{name}.position"),
    )?;
    let orientation = numbers::<4>(
        obj.get("orientation")
            .ok_or_else(|| malformed(format!("`{name}.orientation` is missing")))?,
        &format!("{name}.orientation"),
    )?;
    let mut h = Hand::at(
        position,
        orientation,
        unit(obj.get("trigger"), &format!("{name}.trigger"))?,
    );
    h.grip = unit(obj.get("grip"), &format!("{name}.grip"))?;
    if let Some(b) = obj.get("buttons") {
        h.buttons = b
            .as_u64()
            .and_then(|b| u32::try_from(b).ok())
            .ok_or_else(|| malformed(format!("`{name}.buttons` must be a 32-bit unsigned int")))?;
    }
    if let Some(t) = obj.get("tracked") {
        h.tracked = t
            .as_bool()
            .ok_or_else(|| malformed(format!("`{name}.tracked` must be a bool")))?;
    }
    Ok(Some(h))
}

/// Parses and validates one text message for a robot with `groups` joint groups.
pub fn parse(text: &str, groups: usize) -> Result<PageMessage, MessageError> {
    if text.len() > MAX_MESSAGE_BYTES {
        return Err(MessageError::Oversized(text.len()));
    }
    let v: Value = serde_json::from_str(text).map_err(|e| malformed(format!("not JSON: {e}")))?;
    let kind = v
        .get("type")
        .and_then(Value::as_str)
        .ok_or_else(|| malformed("a message needs a string `type`"))?;
    match kind {
        "hello" => match v.get("role").and_then(Value::as_str) {
            Some("control") | None => Ok(PageMessage::Hello(Role::Control)),
            Some("watch") => Ok(PageMessage::Hello(Role::Watch)),
            Some(other) => Err(malformed(format!(
                "unknown role {other:?} (control or watch)"
            ))),
        },
        "release" => Ok(PageMessage::Release),
        "ping" => Ok(PageMessage::Ping(
            v.get("t")
                .and_then(Value::as_f64)
                .filter(|t| t.is_finite())
                .unwrap_or(0.0),
        )),
        "input" => {
            let seq = v
                .get("seq")
                .and_then(Value::as_u64)
                .filter(|s| *s > 0)
                .ok_or_else(|| malformed("`seq` must be a positive integer"))?;
            let group = match v.get("group") {
                None | Some(Value::Null) => None,
                Some(g) => {
                    let g = g.as_u64().ok_or_else(|| {
                        malformed("`group` must be a non-negative integer or null")
                    })?;
                    if g as usize >= groups {
                        return Err(malformed(format!(
                            "`group` {g} does not exist (0..{})",
                            groups.saturating_sub(1)
                        )));
                    }
                    Some(g as usize)
                }
            };
            Ok(PageMessage::Input(PageInput {
                seq,
                right: hand(v.get("right"), "right")?,
                left: hand(v.get("left"), "left")?,
                group,
            }))
        }
        other => Err(malformed(format!("unknown message type {other:?}"))),
    }
}

/// The robot's own report (KUKA FRI: session, quality, safety, drives), for the page.
fn robot_report(state: &RobotStateMsg) -> Option<serde_json::Value> {
    const SESSIONS: [&str; 5] = [
        "idle",
        "monitoring_wait",
        "monitoring_ready",
        "commanding_wait",
        "commanding_active",
    ];
    const QUALITIES: [&str; 4] = ["poor", "fair", "good", "excellent"];
    (state.has_robot_report != 0).then(|| {
        json!({
            "session": SESSIONS.get(state.robot_session as usize).copied().unwrap_or("unknown"),
            "quality": QUALITIES.get(state.robot_quality as usize).copied().unwrap_or("unknown"),
            "safety_stop": state.robot_safety != 0,
            "drives_active": state.robot_drives_active != 0,
            "tracking": state.robot_tracking,
        })
    })
}

/// The clearance indicator and the closest pair (body codes as on the wire; its witness points
/// draw the page's distance line).
fn clearance(state: &RobotStateMsg) -> serde_json::Value {
    const STATES: [&str; 4] = ["clear", "near", "stopped", "contact"];
    json!({
        "state": STATES.get(state.clearance_state as usize).copied().unwrap_or("unknown"),
        "closest": (state.has_closest != 0).then(|| json!({
            "pair": state.closest_pair,
            "distance": state.closest_distance,
            "a": state.closest_point_a,
            "b": state.closest_point_b,
        })),
        "status_pair": (state.status_pair[0] != u32::MAX).then_some(state.status_pair),
    })
}

/// The `state` message of a cycle: robot state, the newest feedback, and for the controlling page
/// `ack` — its newest input the state reflects (for the round-trip measurement).
pub fn state_message(
    state: &RobotStateMsg,
    feedback: Option<&FeedbackMsg>,
    haptic: Option<&FeedbackMsg>,
    ack: Option<u64>,
    controlled: bool,
) -> String {
    let n = (state.dof as usize).min(state.q.len());
    let mode = Mode::from_code(state.mode).map_or("unknown", Mode::as_str);
    let status = StatusCode::from_code(state.status).map_or("unknown", StatusCode::as_str);
    let fb = feedback.map(|f| {
        let pulse = haptic
            .and_then(FeedbackMsg::haptic_pulse)
            .or(f.haptic_pulse());
        json!({
            "normalized": f.normalized(),
            "joint_status": f.joint_statuses().map(|s| s.as_str()).collect::<Vec<_>>(),
            "colors": f.colors().map(|c| c.as_str()).collect::<Vec<_>>(),
            "hints": f.group_hints(),
            "singular": f.is_singular(),
            "haptic": pulse.map(|p| json!({
                "hand": p.hand.as_str(), "amplitude": p.amplitude, "duration": p.duration
            })),
        })
    });
    json!({
        "type": "state",
        "t": state.t,
        "cycle": state.cycle,
        "mode": mode,
        "status": status,
        "status_joint": (state.status_joint >= 0).then_some(state.status_joint),
        "q": &state.q[..n],
        "q_cmd": &state.q_cmd[..n],
        "flange": { "position": state.flange_position, "orientation": state.flange_orientation },
        "target": (state.has_target != 0).then(|| json!({
            "position": state.target_position, "orientation": state.target_orientation
        })),
        "sigma_min": state.sigma_min,
        "collision": state.collision != 0,
        "clearance": clearance(state),
        "overruns": state.overruns,
        "posture": state.flags & RobotStateMsg::POSTURE_ACTIVE != 0,
        "robot": robot_report(state),
        "ack": ack,
        "controlled": controlled,
        "feedback": fb,
    })
    .to_string()
}
