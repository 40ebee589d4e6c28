//! Control arbitration, shared by the page sessions and the relay: who controls, the channel
//! inputs take to the relay and the newest state for every page. Never touched by the control
//! loop.

use std::sync::atomic::{AtomicBool, AtomicU64};
use std::sync::mpsc::Sender;
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use super::messages::PageInput;

/// What the relay gets from connections.
pub(super) enum RelayInput {
    /// An input of the controlling connection `id`.
    Input(u64, PageInput),
    /// The controller left or released: hold.
    Released,
}

/// The controlling page and when its last input came.
#[derive(Debug, Clone, Copy)]
pub(super) struct Controller {
    pub id: u64,
    pub last_input: Instant,
}

/// Shared between the page sessions and the relay (never touched by the control loop).
pub(super) struct Hub {
    pub controller: Mutex<Option<Controller>>,
    /// A controller silent for longer than this loses control to a page that asks for it.
    pub lease: Duration,
    /// The newest state message; every page session sends the latest one it has not sent.
    pub states: tokio::sync::watch::Sender<Option<Outbound>>,
    pub input: Mutex<Sender<RelayInput>>,
    pub next_id: AtomicU64,
    pub server_up: AtomicBool,
}

impl Hub {
    /// The controlling page's id.
    pub fn controller_id(&self) -> Option<u64> {
        self.controller.lock().expect("hub lock").map(|c| c.id)
    }

    /// Hands a message to the relay (which outlives every session while the gateway runs).
    pub fn relay(&self, message: RelayInput) {
        let _ = self.input.lock().expect("hub lock").send(message);
    }
}

/// A message for one connection: the state message for watchers, and the one with `ack` for the
/// controller.
#[derive(Clone)]
pub(super) struct Outbound {
    pub plain: Arc<String>,
    pub acked: Option<Arc<String>>,
}
