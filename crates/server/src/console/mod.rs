//! The operator console's gateway (`selfmotion console`, `selfmotion serve --console`): serves
//! the WebXR page (`web/dist`) and a WebSocket that relays operator input to the server's iceoryx2
//! input service and state/feedback back to the pages. It is an ordinary iceoryx2 client on its
//! own threads, so the control loop's timing does not depend on it.
//!
//! - Binds to localhost by default; binding elsewhere requires an access token (generated unless
//!   given), which pages pass as `?token=`.
//! - One page holds control at a time (the first to ask); others watch. A dropped or released
//!   controller sends one input with both hands released, so the arm holds at once (the server's
//!   input timeout would hold it anyway).
//! - Browser hiccups shorter than [`KEEPALIVE_FOR`] are bridged by repeating the controller's
//!   newest input; a page silent for longer lets the server's input timeout hold the arm.
//! - Malformed, oversized, binary or out-of-order frames are answered with an error frame and
//!   never reach the server.

mod http;
pub mod messages;

use std::net::{SocketAddr, TcpListener, TcpStream};
use std::path::PathBuf;
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::mpsc::{Receiver, RecvTimeoutError, Sender, channel};
use std::sync::{Arc, Mutex};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

use selfmotion_kinematics::Chain;
use serde_json::json;
use thiserror::Error;
use tungstenite::handshake::server::{ErrorResponse, Request, Response};
use tungstenite::protocol::WebSocketConfig;
use tungstenite::{Message, WebSocket};

use crate::client::Client;
use crate::config::ConfigError;
use crate::input::HandInput;
use crate::scenario::Scenario;
use crate::server_config::ServerConfig;
pub use messages::{FrameError, MAX_FRAME_BYTES, PageFrame, PageInput, Role};

/// Where the page is looked for when no directory is given: `$SELFMOTION_WEB`, then `web/dist`
/// next to the workspace the binary was built in, then `./web/dist`.
pub fn default_web_dir() -> Option<PathBuf> {
    let mut candidates = Vec::new();
    if let Some(dir) = std::env::var_os("SELFMOTION_WEB") {
        candidates.push(PathBuf::from(dir));
    }
    candidates.push(PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../web/dist"));
    if let Ok(exe) = std::env::current_exe() {
        if let Some(root) = exe.ancestors().nth(3) {
            candidates.push(root.join("web/dist"));
        }
    }
    candidates.push(PathBuf::from("web/dist"));
    candidates
        .into_iter()
        .find(|d| d.join("index.html").is_file())
}

/// Why the gateway could not start.
#[derive(Debug, Error)]
#[non_exhaustive]
pub enum ConsoleError {
    /// The configuration is invalid.
    #[error(transparent)]
    Config(#[from] ConfigError),
    /// The address cannot be bound.
    #[error("cannot listen on {addr}: {source}")]
    Bind {
        /// The address.
        addr: SocketAddr,
        /// The cause.
        source: std::io::Error,
    },
    /// The page has not been built.
    #[error(
        "the console page was not found (looked for web/dist/index.html; build it with `npm ci && npm run build` in web/, or pass --web DIR)"
    )]
    NoPage,
    /// No randomness for a token.
    #[error("cannot generate an access token: {0}")]
    Token(std::io::Error),
}

/// Gateway settings.
#[derive(Debug, Clone)]
pub struct ConsoleOptions {
    /// Address to listen on (default 127.0.0.1:8080).
    pub bind: SocketAddr,
    /// Directory of the built page (default: [`default_web_dir`]).
    pub web: Option<PathBuf>,
    /// Access token; required off localhost (generated if `None` there). On localhost a given
    /// token is required too.
    pub token: Option<String>,
    /// State frames per second to watchers (the controller also gets one per acknowledged input).
    pub rate_hz: f64,
}

impl Default for ConsoleOptions {
    fn default() -> Self {
        ConsoleOptions {
            bind: SocketAddr::from(([127, 0, 0, 1], 8080)),
            web: None,
            token: None,
            rate_hz: 60.0,
        }
    }
}

/// A running gateway.
#[derive(Debug)]
pub struct Console {
    addr: SocketAddr,
    token: Option<String>,
    _accept: JoinHandle<()>,
    _relay: JoinHandle<()>,
}

impl Console {
    /// The address it listens on.
    pub fn addr(&self) -> SocketAddr {
        self.addr
    }

    /// The access token pages must pass, if any.
    pub fn token(&self) -> Option<&str> {
        self.token.as_deref()
    }

    /// The URL to open.
    pub fn url(&self) -> String {
        let host = if self.addr.ip().is_unspecified() {
            "<this machine's address>".to_owned()
        } else {
            self.addr.ip().to_string()
        };
        match &self.token {
            Some(t) => format!("http://{host}:{}/?token={t}", self.addr.port()),
            None => format!("http://{host}:{}/", self.addr.port()),
        }
    }

    /// Starts the gateway for the server configured by `config` (services, robot).
    pub fn spawn(config: &ServerConfig, options: &ConsoleOptions) -> Result<Console, ConsoleError> {
        let chain = config.chain()?;
        let web = match &options.web {
            Some(d) if d.join("index.html").is_file() => d.clone(),
            Some(_) => return Err(ConsoleError::NoPage),
            None => default_web_dir().ok_or(ConsoleError::NoPage)?,
        };
        let token = match (&options.token, options.bind.ip().is_loopback()) {
            (Some(t), _) => Some(t.clone()),
            (None, true) => None,
            (None, false) => Some(random_token().map_err(ConsoleError::Token)?),
        };
        let listener = TcpListener::bind(options.bind).map_err(|source| ConsoleError::Bind {
            addr: options.bind,
            source,
        })?;
        let addr = listener.local_addr().map_err(|source| ConsoleError::Bind {
            addr: options.bind,
            source,
        })?;
        let (input_tx, input_rx) = channel();
        let hub = Arc::new(Hub {
            controller: Mutex::new(None),
            watchers: Mutex::new(Vec::new()),
            input: Mutex::new(input_tx),
            next_id: AtomicU64::new(1),
            server_up: std::sync::atomic::AtomicBool::new(false),
        });
        let welcome = welcome_info(config, &chain);
        let groups = config.teleop.groups.len();
        let relay = {
            let hub = hub.clone();
            let services = config.services.clone();
            let chain = chain.clone();
            let period = Duration::from_secs_f64(1.0 / options.rate_hz.clamp(1.0, 1000.0));
            std::thread::Builder::new()
                .name("selfmotion-console-relay".into())
                .spawn(move || relay(hub, services, chain, input_rx, period))
                .expect("spawn relay thread")
        };
        let accept = {
            let hub = hub.clone();
            let token = token.clone();
            let urdf = Arc::new(chain.urdf().to_owned());
            let welcome = Arc::new(welcome);
            std::thread::Builder::new()
                .name("selfmotion-console".into())
                .spawn(move || {
                    for stream in listener.incoming().flatten() {
                        let hub = hub.clone();
                        let token = token.clone();
                        let web = web.clone();
                        let urdf = urdf.clone();
                        let welcome = welcome.clone();
                        let _ = std::thread::Builder::new()
                            .name("selfmotion-console-client".into())
                            .spawn(move || {
                                connection(
                                    stream,
                                    &hub,
                                    token.as_deref(),
                                    &web,
                                    &urdf,
                                    &welcome,
                                    groups,
                                )
                            });
                    }
                })
                .expect("spawn accept thread")
        };
        Ok(Console {
            addr,
            token,
            _accept: accept,
            _relay: relay,
        })
    }
}

fn random_token() -> std::io::Result<String> {
    use std::io::Read;
    let mut bytes = [0u8; 16];
    std::fs::File::open("/dev/urandom")?.read_exact(&mut bytes)?;
    Ok(bytes.iter().map(|b| format!("{b:02x}")).collect())
}

fn welcome_info(config: &ServerConfig, chain: &Chain) -> serde_json::Value {
    let scenario = if config.robot.urdf.is_none() {
        let s = Scenario::thesis();
        s.path(chain).ok().map(|(start, end)| {
            json!({
                "name": s.name,
                "start": [start.x, start.y, start.z],
                "end": [end.x, end.y, end.z],
                "radius": s.sphere_radius,
            })
        })
    } else {
        None
    };
    json!({
        "type": "welcome",
        "robot": {
            "name": chain.robot_name(),
            "base": chain.base_link(),
            "tip": chain.tip_link(),
            "joints": chain.joints().iter().map(|j| j.name.clone()).collect::<Vec<_>>(),
            "lower": chain.lower(),
            "upper": chain.upper(),
            "groups": config.teleop.groups,
        },
        "scenario": scenario,
        "period": config.period(),
        "max_frame_bytes": MAX_FRAME_BYTES,
        "version": env!("CARGO_PKG_VERSION"),
    })
}

/// How long the relay keeps repeating a silent controller's newest input.
pub const KEEPALIVE_FOR: Duration = Duration::from_millis(250);

/// How often it repeats it (the server's input timeout is 100 ms by default).
pub const KEEPALIVE_PERIOD: Duration = Duration::from_millis(20);

/// What the relay gets from connections.
enum RelayInput {
    /// An input of the controlling connection `id`.
    Input(u64, PageInput),
    /// The controller left or released: hold.
    Released,
}

/// Shared between connection threads and the relay (never touched by the control loop).
struct Hub {
    controller: Mutex<Option<u64>>,
    watchers: Mutex<Vec<(u64, Sender<Outbound>)>>,
    input: Mutex<Sender<RelayInput>>,
    next_id: AtomicU64,
    server_up: std::sync::atomic::AtomicBool,
}

/// A frame for one connection: the state frame for watchers, and the one with `ack` for the
/// controller.
#[derive(Clone)]
struct Outbound {
    plain: Arc<String>,
    acked: Option<Arc<String>>,
}

fn relay(
    hub: Arc<Hub>,
    services: crate::server_config::ServiceNames,
    chain: Chain,
    inputs: Receiver<RelayInput>,
    period: Duration,
) {
    let mut client: Option<Client> = None;
    let mut last_try = Instant::now() - Duration::from_secs(10);
    // (server seq, page seq, controller id) of inputs not yet reflected in a state.
    let mut pending: std::collections::VecDeque<(u64, u64, u64)> = Default::default();
    let mut last_sent = Instant::now();
    let mut last_cycle = 0u64;
    let mut ack: Option<(u64, u64)> = None; // (controller id, page seq)
    // The controller's newest input, when it came, and when it was last sent to the server.
    let mut newest: Option<(u64, PageInput, Instant)> = None;
    let mut last_relayed = Instant::now();
    loop {
        if client.is_none() && last_try.elapsed() > Duration::from_millis(500) {
            last_try = Instant::now();
            client = Client::connect(&services, Duration::from_millis(200), chain.clone()).ok();
            hub.server_up.store(client.is_some(), Ordering::Relaxed);
        }
        let mut fresh_ack = false;
        match inputs.recv_timeout(Duration::from_millis(1)) {
            Ok(msg) => {
                let mut batch = vec![msg];
                batch.extend(inputs.try_iter());
                for msg in batch {
                    let Some(c) = client.as_mut() else { continue };
                    match msg {
                        RelayInput::Input(id, input) => {
                            newest = Some((id, input, Instant::now()));
                            last_relayed = Instant::now();
                            if let Ok(seq) = c.send(input.right, input.left, input.group) {
                                pending.push_back((seq, input.seq, id));
                                if pending.len() > 4096 {
                                    pending.pop_front();
                                }
                            }
                        }
                        RelayInput::Released => {
                            newest = None;
                            let _ = c.send(Some(HandInput::ABSENT), Some(HandInput::ABSENT), None);
                            pending.clear();
                            ack = None;
                        }
                    }
                }
            }
            Err(RecvTimeoutError::Timeout) => {}
            Err(RecvTimeoutError::Disconnected) => return,
        }
        let Some(c) = client.as_mut() else { continue };
        // Bridge browser hiccups (a garbage-collection pause, a slow frame): repeat the newest
        // input every KEEPALIVE_PERIOD for up to KEEPALIVE_FOR after it came; a page that stays
        // silent longer lets the server's input timeout hold the arm.
        if let Some((_, input, at)) = newest {
            if at.elapsed() > KEEPALIVE_FOR {
                newest = None;
            } else if last_relayed.elapsed() >= KEEPALIVE_PERIOD {
                last_relayed = Instant::now();
                let _ = c.send(input.right, input.left, input.group);
            }
        }
        if c.poll().is_err() {
            client = None;
            hub.server_up.store(false, Ordering::Relaxed);
            continue;
        }
        let Some(state) = c.latest_state().copied() else {
            continue;
        };
        while let Some(&(server_seq, page_seq, id)) = pending.front() {
            if server_seq > state.input_seq {
                break;
            }
            ack = Some((id, page_seq));
            fresh_ack = true;
            pending.pop_front();
        }
        let new_cycle = state.cycle != last_cycle;
        if !(new_cycle && (fresh_ack || last_sent.elapsed() >= period)) {
            // A server that stopped answering: reconnect after a while.
            if !new_cycle && last_sent.elapsed() > Duration::from_secs(2) {
                client = None;
                hub.server_up.store(false, Ordering::Relaxed);
                last_sent = Instant::now();
            }
            continue;
        }
        last_cycle = state.cycle;
        last_sent = Instant::now();
        let haptic = c.take_haptic();
        let feedback = c.latest_feedback().copied();
        let controller = *hub.controller.lock().expect("hub lock");
        let plain = Arc::new(messages::state_frame(
            &state,
            feedback.as_ref(),
            haptic.as_ref(),
            None,
            controller.is_some(),
        ));
        let acked = ack
            .filter(|(id, _)| Some(*id) == controller)
            .map(|(_, page_seq)| {
                Arc::new(messages::state_frame(
                    &state,
                    feedback.as_ref(),
                    haptic.as_ref(),
                    Some(page_seq),
                    true,
                ))
            });
        let out = Outbound { plain, acked };
        hub.watchers
            .lock()
            .expect("hub lock")
            .retain(|(_, tx)| tx.send(out.clone()).is_ok());
    }
}

fn reject(status: u16, reason: &str) -> ErrorResponse {
    let mut r = ErrorResponse::new(Some(reason.to_owned()));
    *r.status_mut() = tungstenite::http::StatusCode::from_u16(status).expect("valid status");
    r
}

fn connection(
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
        let _ = ws.send(Message::text(FrameError::NoServer.frame()));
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
        *hub.controller.lock().expect("hub lock") == Some(self.id)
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
                    if ws.send(Message::text(FrameError::Binary.frame())).is_err() {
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
                    let _ = ws.send(Message::text(FrameError::Oversized(usize::MAX).frame()));
                    return;
                }
                Err(_) => return,
            }
            let mut last = None;
            for out in rx.try_iter() {
                last = Some(out);
            }
            if let Some(out) = last {
                let frame = match (&out.acked, self.is_controller(hub)) {
                    (Some(a), true) => a.clone(),
                    _ => out.plain.clone(),
                };
                if ws.send(Message::text(frame.as_str())).is_err() {
                    return;
                }
            }
        }
    }

    /// Handles one text frame; the reply frame, if any.
    fn handle(&mut self, text: &str, hub: &Hub) -> Option<String> {
        let frame = match messages::parse(text, self.groups) {
            Ok(f) => f,
            Err(e) => return Some(e.frame()),
        };
        match frame {
            PageFrame::Hello(Role::Control) => {
                let mut c = hub.controller.lock().expect("hub lock");
                match *c {
                    None => {
                        *c = Some(self.id);
                        self.last_seq = 0;
                        Some(json!({ "type": "control", "role": "control" }).to_string())
                    }
                    Some(id) if id == self.id => {
                        Some(json!({ "type": "control", "role": "control" }).to_string())
                    }
                    Some(_) => Some(FrameError::ControlTaken.frame()),
                }
            }
            PageFrame::Hello(Role::Watch) | PageFrame::Release => {
                self.release(hub);
                Some(json!({ "type": "control", "role": "watch" }).to_string())
            }
            PageFrame::Ping(t) => Some(json!({ "type": "pong", "t": t }).to_string()),
            PageFrame::Input(input) => {
                if !self.is_controller(hub) {
                    return Some(FrameError::NotController.frame());
                }
                if input.seq <= self.last_seq {
                    return Some(
                        FrameError::OutOfOrder {
                            last: self.last_seq,
                            got: input.seq,
                        }
                        .frame(),
                    );
                }
                self.last_seq = input.seq;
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
        if *c == Some(self.id) {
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
