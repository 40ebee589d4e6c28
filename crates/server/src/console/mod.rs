//! The operator console's gateway (`selfmotion console`, `selfmotion serve --console`): serves
//! the WebXR page (`web/dist`) and a WebSocket that relays operator input to the server's iceoryx2
//! input service and state/feedback back to the pages. It is an ordinary iceoryx2 client on its
//! own threads (a relay thread and a two-worker tokio runtime for axum), so the control loop's
//! timing does not depend on it.
//!
//! - Binds to localhost by default; binding elsewhere requires an access token (generated unless
//!   given) on every request — page, scripts, source map, URDF and WebSocket: pages pass it as
//!   `?token=` and get it back as an `HttpOnly` cookie for the page's own requests.
//! - HTTPS and WSS with [`ConsoleOptions::tls`] (WebXR needs a secure context off localhost):
//!   a generated self-signed certificate kept in the user's configuration directory, or the
//!   user's own ([`tls`]).
//! - One page holds control at a time (the first to ask); others watch. A dropped or released
//!   controller sends one input with both hands released, so the arm holds at once (the server's
//!   input timeout would hold it anyway).
//! - A controller silent for longer than the input timeout (`teleop.input.timeout`) loses
//!   control to another page that asks for it (the arm's clutch drops on the change).
//! - Browser hiccups shorter than [`KEEPALIVE_FOR`] are bridged by repeating the controller's
//!   newest input; a page silent for longer lets the server's input timeout hold the arm.
//! - Malformed, oversized, binary or out-of-order messages are answered with an error message and
//!   never reach the server.

pub mod http;
mod hub;
pub mod messages;
mod page;
mod relay;
pub mod tls;

use std::net::{IpAddr, SocketAddr, TcpListener};
use std::path::PathBuf;
use std::sync::atomic::AtomicU64;
use std::sync::mpsc::channel;
use std::sync::{Arc, Mutex};
use std::thread::JoinHandle;
use std::time::Duration;

use selfmotion_kinematics::Chain;
use serde_json::json;
use thiserror::Error;

use crate::config::ServerConfig;
use crate::core::config::ConfigError;
use crate::core::status::StatusCode;
use crate::study::scenario::Scenario;
use hub::Hub;
pub use messages::{MAX_MESSAGE_BYTES, MessageError, PageInput, PageMessage, Role};
use relay::relay;
pub use relay::{KEEPALIVE_FOR, KEEPALIVE_PERIOD};
pub use tls::{CertificateSource, Tls, TlsError};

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
    /// The certificate cannot be loaded or generated.
    #[error("TLS: {0}")]
    Tls(#[from] TlsError),
    /// The gateway's threads cannot be started.
    #[error("cannot start the gateway's threads: {0}")]
    Runtime(std::io::Error),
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
    /// State messages per second to watchers (the controller also gets one per acknowledged input).
    pub rate_hz: f64,
    /// Serve HTTPS and WSS with this certificate (`None`: plain HTTP and WS).
    pub tls: Option<CertificateSource>,
}

impl Default for ConsoleOptions {
    fn default() -> Self {
        ConsoleOptions {
            bind: SocketAddr::from(([127, 0, 0, 1], 8080)),
            web: None,
            token: None,
            rate_hz: 60.0,
            tls: None,
        }
    }
}

/// A running gateway (it stops when dropped).
#[derive(Debug)]
pub struct Console {
    addr: SocketAddr,
    token: Option<String>,
    tls: Option<Tls>,
    host: Option<IpAddr>,
    _runtime: tokio::runtime::Runtime,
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

    /// The TLS side: the certificate's fingerprint and file (`None` for plain HTTP).
    pub fn tls(&self) -> Option<&Tls> {
        self.tls.as_ref()
    }

    /// The URL to open: for a wildcard bind, at this machine's first network address.
    pub fn url(&self) -> String {
        let scheme = if self.tls.is_some() { "https" } else { "http" };
        let host = match (self.addr.ip().is_unspecified(), self.host) {
            (false, _) => self.addr.to_string(),
            (true, Some(ip)) => SocketAddr::new(ip, self.addr.port()).to_string(),
            (true, None) => format!("<this machine's address>:{}", self.addr.port()),
        };
        match &self.token {
            Some(t) => format!("{scheme}://{host}/?token={t}"),
            None => format!("{scheme}://{host}/"),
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
        listener
            .set_nonblocking(true)
            .map_err(ConsoleError::Runtime)?;
        // Only a wildcard bind needs them: for its URL and a generated certificate's names.
        let addresses = if addr.ip().is_unspecified() {
            network_addresses()
        } else {
            Vec::new()
        };
        let tls = match &options.tls {
            Some(source) => Some(tls::load(source, &certificate_names(addr, &addresses))?),
            None => None,
        };
        let (input_tx, input_rx) = channel();
        let hub = Arc::new(Hub {
            controller: Mutex::new(None),
            lease: Duration::from_secs_f64(config.teleop.input.timeout),
            states: tokio::sync::watch::Sender::new(None),
            input: Mutex::new(input_tx),
            next_id: AtomicU64::new(1),
            server_up: std::sync::atomic::AtomicBool::new(false),
        });
        let gateway = http::Gateway {
            hub: hub.clone(),
            welcome: Arc::new(welcome_info(config, &chain)),
            urdf: Arc::from(chain.urdf()),
            groups: config.teleop.groups.len(),
            token: token.as_deref().map(Arc::from),
            secure: tls.is_some(),
        };
        let relay = {
            let services = config.services.clone();
            let chain = chain.clone();
            let period = Duration::from_secs_f64(1.0 / options.rate_hz.clamp(1.0, 1000.0));
            std::thread::Builder::new()
                .name("selfmotion-console-relay".into())
                .spawn(move || relay(hub, services, chain, input_rx, period))
                .map_err(ConsoleError::Runtime)?
        };
        let runtime = tokio::runtime::Builder::new_multi_thread()
            .worker_threads(2)
            .thread_name("selfmotion-console")
            .enable_io()
            .enable_time()
            .build()
            .map_err(ConsoleError::Runtime)?;
        let app = http::router(gateway, &web);
        let acceptor = tls.as_ref().map(|t| t.acceptor.clone());
        let listener = {
            let _entered = runtime.enter();
            tokio::net::TcpListener::from_std(listener).map_err(ConsoleError::Runtime)?
        };
        runtime.spawn(http::serve(listener, app, acceptor));
        Ok(Console {
            addr,
            token,
            tls,
            host: addresses.first().copied(),
            _runtime: runtime,
            _relay: relay,
        })
    }
}

/// This machine's network addresses (IPv4 first, no loopback or link-local), for the URL of a
/// wildcard bind and the names of a generated certificate.
pub fn network_addresses() -> Vec<IpAddr> {
    let mut out = Vec::new();
    let mut list: *mut libc::ifaddrs = std::ptr::null_mut();
    // SAFETY: getifaddrs fills `list` with a linked list we only read and then free once.
    if unsafe { libc::getifaddrs(&mut list) } != 0 {
        return out;
    }
    let mut node = list;
    while !node.is_null() {
        // SAFETY: `node` is an element of the list getifaddrs returned, not yet freed.
        let entry = unsafe { &*node };
        node = entry.ifa_next;
        if entry.ifa_addr.is_null() {
            continue;
        }
        // SAFETY: ifa_addr points to a sockaddr whose family says which struct it is.
        let ip = unsafe {
            match i32::from((*entry.ifa_addr).sa_family) {
                libc::AF_INET => {
                    let a = &*(entry.ifa_addr as *const libc::sockaddr_in);
                    IpAddr::from(u32::from_be(a.sin_addr.s_addr).to_be_bytes())
                }
                libc::AF_INET6 => {
                    let a = &*(entry.ifa_addr as *const libc::sockaddr_in6);
                    IpAddr::from(a.sin6_addr.s6_addr)
                }
                _ => continue,
            }
        };
        let link_local = match ip {
            IpAddr::V4(v4) => v4.is_link_local(),
            IpAddr::V6(v6) => v6.is_unicast_link_local(),
        };
        if !ip.is_loopback() && !link_local && !out.contains(&ip) {
            out.push(ip);
        }
    }
    // SAFETY: `list` came from getifaddrs and is freed exactly once.
    unsafe { libc::freeifaddrs(list) };
    out.sort_by_key(|ip| ip.is_ipv6());
    out
}

/// What a generated certificate is for: localhost, this host's name, the bound address or,
/// for a wildcard bind, every network address.
fn certificate_names(addr: SocketAddr, addresses: &[IpAddr]) -> Vec<String> {
    let mut names = vec![
        "localhost".to_owned(),
        "127.0.0.1".to_owned(),
        "::1".to_owned(),
    ];
    if let Ok(host) = std::fs::read_to_string("/proc/sys/kernel/hostname") {
        let host = host.trim();
        if !host.is_empty() && host != "localhost" {
            names.push(host.to_owned());
            names.push(format!("{host}.local"));
        }
    }
    if addr.ip().is_unspecified() {
        names.extend(addresses.iter().map(IpAddr::to_string));
    } else if !addr.ip().is_loopback() {
        names.push(addr.ip().to_string());
    }
    names
}

fn random_token() -> std::io::Result<String> {
    use std::io::Read;
    let mut bytes = [0u8; 16];
    std::fs::File::open("/dev/urandom")?.read_exact(&mut bytes)?;
    Ok(bytes.iter().map(|b| format!("{b:02x}")).collect())
}

/// An obstacle for the page: shape, sizes (m), position (m) and orientation `[x, y, z, w]`.
pub(crate) fn obstacle_json(o: &crate::core::config::ObstacleConfig) -> serde_json::Value {
    let q = nalgebra::UnitQuaternion::from_rotation_matrix(&o.pose().rotation);
    json!({
        "name": o.name,
        "shape": o.shape.as_str(),
        "size": o.size,
        "radius": o.radius,
        "length": o.length,
        "position": o.position,
        "orientation": [q.i, q.j, q.k, q.w],
    })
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
        "obstacles": config.obstacles.iter().map(obstacle_json).collect::<Vec<_>>(),
        "clearance": {
            "slow_distance": config.teleop.clearance.slow_distance,
            "stop_distance": config.teleop.clearance.stop_distance,
            "floor": config.teleop.clearance.floor.then_some(config.teleop.clearance.floor_height),
        },
        "period": config.period(),
        "max_frame_bytes": MAX_MESSAGE_BYTES,
        "statuses": StatusCode::ALL
            .iter()
            .map(|c| (c.as_str().to_owned(), json!(c.describe())))
            .collect::<serde_json::Map<_, _>>(),
        "version": env!("CARGO_PKG_VERSION"),
    })
}
