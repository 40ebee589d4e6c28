//! One page's connection: the HTTP side (page, URDF) or the WebSocket handshake with its token
//! check, then the per-page session that parses messages and applies the control rules.

use std::net::TcpStream;
use std::sync::atomic::Ordering;
use std::sync::mpsc::{Receiver, channel};
use std::time::{Duration, Instant};

use serde_json::json;
use tungstenite::handshake::server::{ErrorResponse, Request, Response};
use tungstenite::protocol::WebSocketConfig;
use tungstenite::{Message, WebSocket};

use super::http;
use super::hub::{Controller, Hub, Outbound, RelayInput};
use super::messages::{self, MessageError, PageMessage, Role};

fn reject(status: u16, reason: &str) -> ErrorResponse {
    let mut r = ErrorResponse::new(Some(reason.to_owned()));
    *r.status_mut() = tungstenite::http::StatusCode::from_u16(status).expect("valid status");
    r
}

pub(super) fn connection(
    stream: TcpStream,
    hub: &Hub,
    token: Option<&str>,
    web: &std::path::Path,
    urdf: &str,
    welcome: &serde_json::Value,
    groups: usize,
) {
    let Some(head) = http::peek_head(&stream, Duration::from_secs(5)) else {
        return;
    };
    if !head.websocket {
        http::serve_request(stream, &head, web, urdf);
        return;
    }
    let authorised = token.is_none_or(|t| {
        http::query_value(&head.query, "token").is_some_and(|given| constant_time_eq(given, t))
    });
    let path_ok = head.path == "/ws";
    let _ = stream.set_read_timeout(Some(Duration::from_secs(5)));
    let config = WebSocketConfig::default()
        .max_message_size(Some(64 * 1024))
        .max_frame_size(Some(64 * 1024));
    let callback = |_: &Request, response: Response| -> Result<Response, ErrorResponse> {
        if !path_ok {
            Err(reject(404, "the WebSocket is at /ws"))
        } else if !authorised {
            Err(reject(401, "a valid ?token= is required"))
        } else {
            Ok(response)
        }
    };
    let Ok(mut ws) = tungstenite::accept_hdr_with_config(stream, callback, Some(config)) else {
        return;
    };
    let _ = ws
        .get_ref()
        .set_read_timeout(Some(Duration::from_millis(5)));
    let _ = ws.get_ref().set_nodelay(true);
    let id = hub.next_id.fetch_add(1, Ordering::Relaxed);
    let (tx, rx) = channel::<Outbound>();
    hub.watchers.lock().expect("hub lock").push((id, tx));
    let mut session = PageSession {
        id,
        last_seq: 0,
        groups,
    };
    let mut hello = welcome.clone();
    hello["role"] = json!("watch");
    if ws.send(Message::text(hello.to_string())).is_err() {
        session.leave(hub);
        return;
    }
    if !hub.server_up.load(Ordering::Relaxed) {
        let _ = ws.send(Message::text(MessageError::NoServer.to_json()));
    }
    session.run(&mut ws, hub, &rx);
    session.leave(hub);
}

fn constant_time_eq(a: &str, b: &str) -> bool {
    a.len() == b.len()
        && a.bytes()
            .zip(b.bytes())
            .fold(0u8, |acc, (x, y)| acc | (x ^ y))
            == 0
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

    fn run(&mut self, ws: &mut WebSocket<TcpStream>, hub: &Hub, rx: &Receiver<Outbound>) {
        loop {
            match ws.read() {
                Ok(Message::Text(text)) => {
                    if let Some(reply) = self.handle(text.as_str(), hub) {
                        if ws.send(Message::text(reply)).is_err() {
                            return;
                        }
                    }
                }
                Ok(Message::Binary(_)) => {
                    if ws
                        .send(Message::text(MessageError::Binary.to_json()))
                        .is_err()
                    {
                        return;
                    }
                }
                Ok(Message::Close(_)) => {
                    let _ = ws.flush();
                    return;
                }
                Ok(_) => {}
                Err(tungstenite::Error::Io(e))
                    if e.kind() == std::io::ErrorKind::WouldBlock
                        || e.kind() == std::io::ErrorKind::TimedOut => {}
                Err(tungstenite::Error::Capacity(_)) => {
                    let _ = ws.send(Message::text(MessageError::Oversized(usize::MAX).to_json()));
                    return;
                }
                Err(_) => return,
            }
            let mut last = None;
            for out in rx.try_iter() {
                last = Some(out);
            }
            if let Some(out) = last {
                let message = match (&out.acked, self.is_controller(hub)) {
                    (Some(a), true) => a.clone(),
                    _ => out.plain.clone(),
                };
                if ws.send(Message::text(message.as_str())).is_err() {
                    return;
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
                            let _ = hub
                                .input
                                .lock()
                                .expect("hub lock")
                                .send(RelayInput::Released);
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
                let _ = hub
                    .input
                    .lock()
                    .expect("hub lock")
                    .send(RelayInput::Input(self.id, input));
                None
            }
        }
    }

    fn release(&mut self, hub: &Hub) {
        let mut c = hub.controller.lock().expect("hub lock");
        if c.is_some_and(|c| c.id == self.id) {
            *c = None;
            let _ = hub
                .input
                .lock()
                .expect("hub lock")
                .send(RelayInput::Released);
        }
    }

    fn leave(&mut self, hub: &Hub) {
        self.release(hub);
        hub.watchers
            .lock()
            .expect("hub lock")
            .retain(|(id, _)| *id != self.id);
    }
}
