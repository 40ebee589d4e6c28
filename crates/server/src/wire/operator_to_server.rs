//! Operator → server: the operator input (service `selfmotion/input`).

#[cfg(feature = "ipc")]
use iceoryx2::prelude::ZeroCopySend;
use serde::Serialize;

use crate::core::input::{Hand, OperatorInput};

/// One hand controller.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
#[cfg_attr(feature = "ipc", derive(ZeroCopySend))]
#[cfg_attr(feature = "record", derive(schemars::JsonSchema))]
#[repr(C)]
#[cfg_attr(feature = "ipc", type_name("selfmotion::Hand"))]
pub struct HandMsg {
    /// Position, m, world frame.
    pub position: [f64; 3],
    /// Orientation `[x, y, z, w]`, world frame.
    pub orientation: [f64; 4],
    /// Trigger 0..1.
    pub trigger: f64,
    /// Grip 0..1.
    pub grip: f64,
    /// Button bit mask.
    pub buttons: u32,
    /// 1 when tracked, 0 when absent.
    pub tracked: u32,
}

/// Operator input (service `selfmotion/input`).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
#[cfg_attr(feature = "ipc", derive(ZeroCopySend))]
#[cfg_attr(feature = "record", derive(schemars::JsonSchema))]
#[repr(C)]
#[cfg_attr(feature = "ipc", type_name("selfmotion::OperatorInput"))]
pub struct OperatorInputMsg {
    /// Strictly increasing per client.
    pub seq: u64,
    /// Sender clock, s.
    pub timestamp: f64,
    /// Sender id (any number unique per client; 0 is fine for a single client).
    pub client_id: u64,
    /// Right hand.
    pub right: HandMsg,
    /// Left hand.
    pub left: HandMsg,
    /// Selected group 0..n_groups−1, or −1 for none.
    pub group: i32,
    /// Bit mask: [`OperatorInputMsg::RELEASE`] gives control back; other bits 0.
    pub flags: u32,
}

impl HandMsg {
    /// An absent hand.
    pub const ABSENT: HandMsg = HandMsg {
        position: [0.0; 3],
        orientation: [0.0, 0.0, 0.0, 1.0],
        trigger: 0.0,
        grip: 0.0,
        buttons: 0,
        tracked: 0,
    };

    fn to_input(self) -> Hand {
        Hand {
            tracked: self.tracked != 0,
            position: self.position,
            orientation: self.orientation,
            trigger: self.trigger,
            grip: self.grip,
            buttons: self.buttons,
        }
    }

    /// The message of a hand.
    pub fn from_input(h: &Hand) -> Self {
        HandMsg {
            position: h.position,
            orientation: h.orientation,
            trigger: h.trigger,
            grip: h.grip,
            buttons: h.buttons,
            tracked: u32::from(h.tracked),
        }
    }
}

impl OperatorInputMsg {
    /// `flags` bit: this client gives up control (its hands are not used).
    pub const RELEASE: u32 = 1;

    /// Whether the input gives control back.
    pub fn releases(&self) -> bool {
        self.flags & Self::RELEASE != 0
    }

    /// The core's input. A negative group means none; a group too large stays too large, so
    /// validation refuses it with `input_unknown_group`.
    pub fn to_input(&self) -> OperatorInput {
        OperatorInput {
            seq: self.seq,
            timestamp: self.timestamp,
            right: self.right.to_input(),
            left: self.left.to_input(),
            group: usize::try_from(self.group).ok(),
        }
    }

    /// The message of an input.
    pub fn from_input(input: &OperatorInput, client_id: u64) -> Self {
        OperatorInputMsg {
            seq: input.seq,
            timestamp: input.timestamp,
            client_id,
            right: HandMsg::from_input(&input.right),
            left: HandMsg::from_input(&input.left),
            group: input.group.map_or(-1, |g| g.min(i32::MAX as usize) as i32),
            flags: 0,
        }
    }
}
