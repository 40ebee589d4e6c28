//! One page's WebSocket session, after the HTTP side ([`super::http`]) has checked the path and
//! the token and upgraded the connection: it parses the page's messages, applies the control
//! rules (one controller, leases, sequence numbers) and sends the newest state.

use std::sync::Arc;
use std::sync::atomic::Ordering;
use std::time::Instant;

use axum::extract::ws::{Message, WebSocket};
use serde_json::json;

use super::hub::{Controller, Hub, RelayInput};
use super::messages::{self, MessageError, PageMessage, Role};

/// Runs one page's session until it closes or breaks the protocol.
pub(super) async fn session(
    mut ws: WebSocket,
    hub: Arc<Hub>,
    welcome: Arc<serde_json::Value>,
    groups: usize,
) {
    let id = hub.next_id.fetch_add(1, Ordering::Relaxed);
    let mut states = hub.states.subscribe();
    let mut session = PageSession {
        id,
        last_seq: 0,
        groups,
    };
    let mut hello = (*welcome).clone();
    hello["role"] = json!("watch");
    if ws.send(Message::text(hello.to_string())).await.is_ok()
        && (hub.server_up.load(Ordering::Relaxed)
            || ws
                .send(Message::text(MessageError::NoServer.to_json()))
                .await
                .is_ok())
    {
        session.run(&mut ws, &hub, &mut states).await;
    }
    session.release(&hub);
}

struct PageSession {
    id: u64,
    last_seq: u64,
    groups: usize,
}

impl PageSession {
    fn is_controller(&self, hub: &Hub) -> bool {
        hub.controller_id() == Some(self.id)
    }

    async fn run(
        &mut self,
        ws: &mut WebSocket,
        hub: &Hub,
        states: &mut tokio::sync::watch::Receiver<Option<super::hub::Outbound>>,
    ) {
        loop {
            tokio::select! {
                incoming = ws.recv() => {
                    let reply = match incoming {
                        Some(Ok(Message::Text(text))) => self.handle(text.as_str(), hub),
                        Some(Ok(Message::Binary(_))) => Some(MessageError::Binary.to_json()),
                        Some(Ok(Message::Close(_))) | None => return,
                        Some(Ok(_)) => None,
                        Some(Err(_)) => {
                            // Over the 64 KiB frame limit (or a broken frame): say why, then close
                            // with 1009 (message too big), as RFC 6455 has it.
                            let _ = ws.send(Message::text(MessageError::Unreadable.to_json())).await;
                            let close = axum::extract::ws::CloseFrame {
                                code: axum::extract::ws::close_code::SIZE,
                                reason: "oversized: a message over the 64 KiB WebSocket limit".into(),
                            };
                            let _ = ws.send(Message::Close(Some(close))).await;
                            return;
                        }
                    };
                    if let Some(reply) = reply {
                        if ws.send(Message::text(reply)).await.is_err() {
                            return;
                        }
                    }
                }
                changed = states.changed() => {
                    if changed.is_err() {
                        return;
                    }
                    let Some(out) = states.borrow_and_update().clone() else { continue };
                    let message = match (&out.acked, self.is_controller(hub)) {
                        (Some(a), true) => a.clone(),
                        _ => out.plain.clone(),
                    };
                    if ws.send(Message::text(message.as_str())).await.is_err() {
                        return;
                    }
                }
            }
        }
    }

    /// Handles one text message; the reply message, if any.
    fn handle(&mut self, text: &str, hub: &Hub) -> Option<String> {
        let message = match messages::parse(text, self.groups) {
            Ok(f) => f,
            Err(e) => return Some(e.to_json()),
        };
        match message {
            PageMessage::Hello(Role::Control) => {
                let mut c = hub.controller.lock().expect("hub lock");
                let granted = json!({ "type": "control", "role": "control" }).to_string();
                match *c {
                    Some(ctrl) if ctrl.id == self.id => Some(granted),
                    Some(ctrl) if ctrl.last_input.elapsed() <= hub.lease => {
                        Some(MessageError::ControlTaken.to_json())
                    }
                    previous => {
                        if previous.is_some() {
                            // A silent controller loses control: the arm holds (the clutch drops).
                            hub.relay(RelayInput::Released);
                        }
                        *c = Some(Controller {
                            id: self.id,
                            last_input: Instant::now(),
                        });
                        self.last_seq = 0;
                        Some(granted)
                    }
                }
            }
            PageMessage::Hello(Role::Watch) | PageMessage::Release => {
                self.release(hub);
                Some(json!({ "type": "control", "role": "watch" }).to_string())
            }
            PageMessage::Ping(t) => Some(json!({ "type": "pong", "t": t }).to_string()),
            PageMessage::Input(input) => {
                if !self.is_controller(hub) {
                    return Some(MessageError::NotController.to_json());
                }
                if input.seq <= self.last_seq {
                    return Some(
                        MessageError::OutOfOrder {
                            last: self.last_seq,
                            got: input.seq,
                        }
                        .to_json(),
                    );
                }
                self.last_seq = input.seq;
                if let Some(c) = hub.controller.lock().expect("hub lock").as_mut() {
                    if c.id == self.id {
                        c.last_input = Instant::now();
                    }
                }
                hub.relay(RelayInput::Input(self.id, input));
                None
            }
        }
    }

    /// Gives control back if this page holds it: the arm holds at once.
    fn release(&mut self, hub: &Hub) {
        let mut c = hub.controller.lock().expect("hub lock");
        if c.is_some_and(|c| c.id == self.id) {
            *c = None;
            hub.relay(RelayInput::Released);
        }
    }
}
