//! What the Foxglove live view costs the loop, printed as a table (not criterion: it runs the
//! server as a process). `cargo bench -p selfmotion-server --bench live_view [-- --seconds 20]`
//!
//! Three runs of `selfmotion serve --record` (kinematic backend, 1 kHz), in the same session:
//! 1. baseline: no live view;
//! 2. `--foxglove-bind 127.0.0.1:0`, nobody connected;
//! 3. the same with one viewer subscribed to every channel (a Foxglove WebSocket client here on
//!    tungstenite, reading everything the server sends).
//!
//! The loop's period error (how late each cycle started against its absolute deadline) comes
//! from every state of each run's recording.

use std::io::{BufRead, BufReader};
use std::net::TcpStream;
use std::path::Path;
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

use tungstenite::client::IntoClientRequest;
use tungstenite::{Message, WebSocket, stream::MaybeTlsStream};

fn config(dir: &Path, prefix: &str) -> std::path::PathBuf {
    let config = dir.join("config.toml");
    std::fs::write(&config, format!(
        "backend = \"kinematic\"\n[services]\ninput = \"{p}/input\"\nstate = \"{p}/state\"\nfeedback = \"{p}/feedback\"\njoint_command = \"{p}/cmd\"\njoint_state = \"{p}/js\"\nevent = \"{p}/event\"\n",
        p = prefix
    )).unwrap();
    config
}

fn spawn(config: &Path, record: &Path, seconds: f64, live: bool) -> (Child, Option<u16>) {
    let mut cmd = Command::new(env!("CARGO_BIN_EXE_selfmotion"));
    cmd.args(["serve", "--duration", &format!("{seconds}"), "--config"])
        .arg(config)
        .arg("--record")
        .arg(record)
        .stdout(Stdio::piped());
    if live {
        cmd.args(["--foxglove-bind", "127.0.0.1:0"]);
    }
    let mut child = cmd.spawn().unwrap();
    let mut port = None;
    if live {
        let stdout = child.stdout.take().unwrap();
        let mut lines = BufReader::new(stdout).lines();
        for line in lines.by_ref() {
            let line = line.unwrap();
            if let Some(rest) = line.split("Foxglove live view on ws://").nth(1) {
                let addr = rest.split_whitespace().next().unwrap();
                port = addr.rsplit_once(':').and_then(|(_, p)| p.parse().ok());
                break;
            }
        }
        // Keep draining the status lines so the server never blocks on a full pipe.
        std::thread::spawn(move || for _ in lines {});
    }
    (child, port)
}

type Socket = WebSocket<MaybeTlsStream<TcpStream>>;

/// Connects as a Foxglove client and subscribes to every advertised channel.
fn viewer(port: u16) -> (Socket, usize) {
    let mut request = format!("ws://127.0.0.1:{port}")
        .into_client_request()
        .unwrap();
    request
        .headers_mut()
        .insert("Sec-WebSocket-Protocol", "foxglove.sdk.v1".parse().unwrap());
    let (mut ws, _) = tungstenite::connect(request).unwrap();
    let mut ids = Vec::new();
    while ids.len() < selfmotion_server::record::CHANNELS {
        if let Message::Text(text) = ws.read().unwrap() {
            let v: serde_json::Value = serde_json::from_str(&text).unwrap();
            if v["op"] == "advertise" {
                for c in v["channels"].as_array().unwrap() {
                    ids.push(c["id"].as_u64().unwrap());
                }
            }
        }
    }
    let subscriptions: Vec<_> = ids
        .iter()
        .enumerate()
        .map(|(i, id)| serde_json::json!({ "id": i, "channelId": id }))
        .collect();
    let subscribe = serde_json::json!({ "op": "subscribe", "subscriptions": subscriptions });
    ws.send(Message::text(subscribe.to_string())).unwrap();
    (ws, ids.len())
}

fn period_errors(record: &Path) -> Vec<f64> {
    let log = selfmotion_server::record::read_log(record, &["/state"]).unwrap();
    log.channels["/state"]
        .column("period_error")
        .unwrap()
        .to_vec()
}

fn stats(mut v: Vec<f64>) -> (f64, f64, f64) {
    v.sort_by(f64::total_cmp);
    let at = |q: f64| v[((v.len() - 1) as f64 * q).round() as usize];
    (at(0.5), at(0.99), *v.last().unwrap())
}

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let seconds: f64 = args
        .iter()
        .position(|a| a == "--seconds")
        .and_then(|i| args.get(i + 1))
        .and_then(|s| s.parse().ok())
        .unwrap_or(20.0);
    let prefix = format!("selfmotion-bench-live-{}", std::process::id());
    let dir = std::env::temp_dir().join(&prefix);
    std::fs::create_dir_all(&dir).unwrap();
    let config = config(&dir, &prefix);
    let mut rows = Vec::new();
    for (name, live, connect) in [
        ("baseline: no live view", false, false),
        ("live view, no viewer", true, false),
        ("live view, one viewer on every channel", true, true),
    ] {
        let record = dir.join(format!("run-{}.mcap", rows.len()));
        let (mut child, port) = spawn(&config, &record, seconds, live);
        let mut received = (0u64, 0u64);
        if connect {
            let (mut ws, _) = viewer(port.expect("the live view's port"));
            let start = Instant::now();
            while start.elapsed() < Duration::from_secs_f64(seconds + 5.0) {
                match ws.read() {
                    Ok(Message::Binary(b)) => {
                        received.0 += 1;
                        received.1 += b.len() as u64;
                    }
                    Ok(_) => {}
                    Err(_) => break,
                }
            }
        }
        child.wait().unwrap();
        let (p50, p99, max) = stats(period_errors(&record));
        rows.push((name, p50, p99, max, received));
    }
    let base = rows[0].2;
    println!(
        "| `selfmotion serve` at 1 kHz, {seconds:.0} s each | period error p50 | p99 | max | p99 vs. baseline | viewer received |"
    );
    println!("|---|---|---|---|---|---|");
    for (name, p50, p99, max, (n, bytes)) in &rows {
        let got = if *n > 0 {
            format!("{n} messages, {:.1} MB/s", *bytes as f64 / seconds / 1e6)
        } else {
            "—".into()
        };
        println!(
            "| {name} | {:.0} µs | {:.0} µs | {:.0} µs | {:.2}× | {got} |",
            p50 * 1e6,
            p99 * 1e6,
            max * 1e6,
            p99 / base.max(1e-9)
        );
    }
    std::fs::remove_dir_all(&dir).ok();
}
