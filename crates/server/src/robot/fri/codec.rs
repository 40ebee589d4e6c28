//! FRI datagrams ⇄ messages.
//!
//! Two framings (the cabinet's Sunrise.FRI version decides; facts §2):
//! - [`Framing::Bare`] (1.x and 2.5): the datagram is exactly one protobuf message;
//! - [`Framing::Framed`] (2.7): `N` (u32 LE) · `N` payload bytes · CRC-32/ISO-HDLC of the payload
//!   (u32 LE). Stricter than the SDK: the length must match the datagram exactly.
//!
//! Decoding merges into a message the caller keeps (its vectors keep their capacity) and encoding
//! writes into the caller's buffer, so after the first cycle nothing allocates.

use prost::Message;
use thiserror::Error;

use super::proto::{FriCommandMessage, FriMonitoringMessage, JointValues};

/// Message identifier of a monitoring message (controller → client).
pub const MONITORING_ID: u32 = 0x245142;
/// Message identifier of a command message (client → controller).
pub const COMMAND_ID: u32 = 0x34001;
/// Largest 2.7 payload, bytes (the SDK's 1500-byte buffers less the 2.7 length and CRC).
pub const MAX_PAYLOAD: usize = 1492;
/// Largest bare (1.x, 2.5) datagram, bytes: the SDK's decoder takes its whole 1500-byte buffer.
pub const MAX_BARE: usize = 1500;
/// Bytes 2.7's framing adds around the payload.
const FRAME_OVERHEAD: usize = 8;

/// How datagrams carry the protobuf payload.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[non_exhaustive]
pub enum Framing {
    /// FRI 1.x and 2.5: the datagram is the payload.
    Bare,
    /// FRI 2.7: length prefix, payload, CRC-32 trailer.
    Framed,
}

/// Why a datagram was not accepted, or a message not written.
#[derive(Debug, Error, Clone, PartialEq)]
#[non_exhaustive]
pub enum CodecError {
    /// A framed datagram shorter than its 8 framing bytes.
    #[error("datagram of {0} bytes is shorter than the 8-byte framing")]
    TooShort(usize),
    /// The payload is longer than [`MAX_PAYLOAD`] (2.7) or [`MAX_BARE`] (1.x, 2.5).
    #[error("payload of {0} bytes is longer than the framing allows")]
    TooLong(usize),
    /// The length prefix does not match the datagram.
    #[error("length prefix says {prefix} bytes, the datagram carries {carried}")]
    LengthMismatch {
        /// The prefix.
        prefix: usize,
        /// Payload bytes in the datagram.
        carried: usize,
    },
    /// The CRC-32 trailer does not match the payload.
    #[error("CRC mismatch: trailer {trailer:#010x}, payload {computed:#010x}")]
    CrcMismatch {
        /// The trailer.
        trailer: u32,
        /// The CRC of the payload.
        computed: u32,
    },
    /// The payload is not a valid message.
    #[error("not a valid FRI message: {0}")]
    Decode(String),
    /// A message with another identifier (a command where a monitoring message was due, …).
    #[error("message identifier {got:#x}, expected {expected:#x}")]
    WrongIdentifier {
        /// The identifier expected.
        expected: u32,
        /// The identifier received.
        got: u32,
    },
    /// The output buffer is too small for the message.
    #[error("the message needs {needed} bytes, the buffer has {available}")]
    BufferTooSmall {
        /// Bytes needed.
        needed: usize,
        /// Bytes available.
        available: usize,
    },
}

/// The framing a datagram uses, judged from its bytes (the first uint32 of a framed datagram is
/// its length − 8; a bare monitoring message starts with its header's tag); `None` when neither
/// fits.
pub fn detect_framing(datagram: &[u8]) -> Option<Framing> {
    if datagram.len() >= FRAME_OVERHEAD {
        let prefix = u32::from_le_bytes([datagram[0], datagram[1], datagram[2], datagram[3]]);
        if prefix as usize + FRAME_OVERHEAD == datagram.len() {
            return Some(Framing::Framed);
        }
    }
    // Top-level field 1 (the header), length-delimited: tag 0x0a.
    (datagram.first() == Some(&0x0a)).then_some(Framing::Bare)
}

/// The payload of a datagram, checked against `framing`.
fn payload(datagram: &[u8], framing: Framing) -> Result<&[u8], CodecError> {
    match framing {
        Framing::Bare => {
            if datagram.len() > MAX_BARE {
                return Err(CodecError::TooLong(datagram.len()));
            }
            Ok(datagram)
        }
        Framing::Framed => {
            if datagram.len() < FRAME_OVERHEAD {
                return Err(CodecError::TooShort(datagram.len()));
            }
            let prefix =
                u32::from_le_bytes([datagram[0], datagram[1], datagram[2], datagram[3]]) as usize;
            let carried = datagram.len() - FRAME_OVERHEAD;
            if prefix > MAX_PAYLOAD {
                return Err(CodecError::TooLong(prefix));
            }
            if prefix != carried {
                return Err(CodecError::LengthMismatch { prefix, carried });
            }
            let body = &datagram[4..4 + prefix];
            let t = &datagram[4 + prefix..];
            let trailer = u32::from_le_bytes([t[0], t[1], t[2], t[3]]);
            let computed = crc32fast::hash(body);
            if trailer != computed {
                return Err(CodecError::CrcMismatch { trailer, computed });
            }
            Ok(body)
        }
    }
}

/// Writes `message` into `out` with `framing`; returns the datagram's length.
fn encode<M: Message>(message: &M, framing: Framing, out: &mut [u8]) -> Result<usize, CodecError> {
    let n = message.encoded_len();
    let limit = match framing {
        Framing::Bare => MAX_BARE,
        Framing::Framed => MAX_PAYLOAD,
    };
    if n > limit {
        return Err(CodecError::TooLong(n));
    }
    let (start, total) = match framing {
        Framing::Bare => (0, n),
        Framing::Framed => (4, n + FRAME_OVERHEAD),
    };
    if out.len() < total {
        return Err(CodecError::BufferTooSmall {
            needed: total,
            available: out.len(),
        });
    }
    let mut body = &mut out[start..start + n];
    message
        .encode(&mut body)
        .map_err(|e| CodecError::Decode(e.to_string()))?;
    if framing == Framing::Framed {
        out[..4].copy_from_slice(&(n as u32).to_le_bytes());
        let crc = crc32fast::hash(&out[4..4 + n]);
        out[4 + n..total].copy_from_slice(&crc.to_le_bytes());
    }
    Ok(total)
}

/// Empties a monitoring message but keeps its vectors' capacity (a sub-message that was present
/// stays, emptied: read joint values through [`joints`], which treats an empty list as absent).
pub fn reset_monitoring(m: &mut FriMonitoringMessage) {
    m.header = Default::default();
    m.connection_info = None;
    m.requested_transformations.clear();
    if let Some(r) = m.robot_info.as_mut() {
        r.number_of_joints = None;
        r.safety_state = None;
        r.drive_state.clear();
        r.operation_mode = None;
        r.control_mode = None;
    }
    if let Some(d) = m.monitor_data.as_mut() {
        for v in [
            &mut d.measured_joint_position,
            &mut d.measured_torque,
            &mut d.commanded_joint_position,
            &mut d.commanded_torque,
            &mut d.external_torque,
        ]
        .into_iter()
        .flatten()
        {
            v.value.clear();
        }
        if let Some(f) = d.external_force.as_mut() {
            f.element.clear();
        }
        d.read_io_request.clear();
        if let Some(p) = d.measured_cartesian_pose.as_mut() {
            p.name.clear();
            p.element.clear();
            p.timestamp = None;
        }
        d.measured_redundancy_information = None;
        d.timestamp = None;
    }
    if let Some(i) = m.ipo_data.as_mut() {
        if let Some(v) = i.joint_position.as_mut() {
            v.value.clear();
        }
        if let Some(p) = i.cartesian_pose.as_mut() {
            p.name.clear();
            p.element.clear();
            p.timestamp = None;
        }
        i.redundancy_information = None;
        i.client_command_mode = None;
        i.overlay_type = None;
        i.tracking_performance = None;
    }
}

/// Empties a command message but keeps its vectors' capacity (see [`reset_monitoring`]).
pub fn reset_command(m: &mut FriCommandMessage) {
    m.header = Default::default();
    if let Some(c) = m.command_data.as_mut() {
        for v in [&mut c.joint_position, &mut c.joint_torque]
            .into_iter()
            .flatten()
        {
            v.value.clear();
        }
        if let Some(w) = c.cartesian_wrench_feed_forward.as_mut() {
            w.element.clear();
        }
        c.commanded_transformations.clear();
        c.write_io_request.clear();
        if let Some(p) = c.cartesian_pose.as_mut() {
            p.name.clear();
            p.element.clear();
            p.timestamp = None;
        }
        c.redundancy_information = None;
    }
}

/// The values of an optional joint-value list, `None` when absent or empty.
pub fn joints(values: &Option<JointValues>) -> Option<&[f64]> {
    values
        .as_ref()
        .map(|v| v.value.as_slice())
        .filter(|v| !v.is_empty())
}

/// Decodes a monitoring datagram into `into` (emptied first by [`reset_monitoring`], so after
/// the first message of a session nothing allocates).
pub fn decode_monitoring(
    datagram: &[u8],
    framing: Framing,
    into: &mut FriMonitoringMessage,
) -> Result<(), CodecError> {
    let body = payload(datagram, framing)?;
    reset_monitoring(into);
    into.merge(body)
        .map_err(|e| CodecError::Decode(e.to_string()))?;
    let got = into.header.message_identifier;
    if got != MONITORING_ID {
        return Err(CodecError::WrongIdentifier {
            expected: MONITORING_ID,
            got,
        });
    }
    Ok(())
}

/// Decodes a command datagram into `into` (the simulated controller's side; emptied first by
/// [`reset_command`]).
pub fn decode_command(
    datagram: &[u8],
    framing: Framing,
    into: &mut FriCommandMessage,
) -> Result<(), CodecError> {
    let body = payload(datagram, framing)?;
    reset_command(into);
    into.merge(body)
        .map_err(|e| CodecError::Decode(e.to_string()))?;
    let got = into.header.message_identifier;
    if got != COMMAND_ID {
        return Err(CodecError::WrongIdentifier {
            expected: COMMAND_ID,
            got,
        });
    }
    Ok(())
}

/// Writes a command datagram into `out`; returns its length.
pub fn encode_command(
    message: &FriCommandMessage,
    framing: Framing,
    out: &mut [u8],
) -> Result<usize, CodecError> {
    encode(message, framing, out)
}

/// Writes a monitoring datagram into `out` (the simulated controller's side); returns its length.
pub fn encode_monitoring(
    message: &FriMonitoringMessage,
    framing: Framing,
    out: &mut [u8],
) -> Result<usize, CodecError> {
    encode(message, framing, out)
}
