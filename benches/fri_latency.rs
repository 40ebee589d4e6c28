//! Datagram arrival → command sent through `selfmotion serve --backend fri` at 1 ms, on loopback,
//! against a UDP echo of the same datagrams in the same run (the network's share). The bench is
//! the controller: it sends a COMMANDING_ACTIVE monitoring message (EXCELLENT quality) every
//! millisecond and times each reply. A table-printing bench (separate processes, not criterion).
//!
//! `cargo bench -p selfmotion-server --bench fri_latency -- --seconds 10`; figures go to
//! `benches/README.md`.

#[path = "../tests/support/fri_messages.rs"]
mod fri_messages;

use std::net::UdpSocket;
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

use selfmotion_server::robot::fri::proto::{
    FriCommandMessage, FriConnectionQuality, FriMonitoringMessage, FriSessionState,
};
use selfmotion_server::robot::fri::{Framing, decode_command, encode_monitoring};

fn monitoring(seq: u32, q: &[f64]) -> FriMonitoringMessage {
    fri_messages::monitoring(
        seq,
        FriSessionState::CommandingActive,
        FriConnectionQuality::Excellent,
        1,
        1,
        q,
        q,
    )
}

fn percentiles(mut v: Vec<f64>) -> (f64, f64, f64) {
    v.sort_by(f64::total_cmp);
    let at = |p: f64| v[((v.len() - 1) as f64 * p).round() as usize] * 1e6;
    (at(0.5), at(0.99), at(1.0))
}

/// Sends one monitoring message per millisecond to `to` from `socket` for `seconds` and returns
/// the round trip of every reply that came back within the period, s.
fn drive(socket: &UdpSocket, to: std::net::SocketAddr, seconds: f64, q: &[f64]) -> Vec<f64> {
    socket
        .set_read_timeout(Some(Duration::from_micros(900)))
        .unwrap();
    let mut tx = [0u8; 2048];
    let mut rx = [0u8; 2048];
    let mut reply = FriCommandMessage::default();
    let mut rtts = Vec::new();
    let start = Instant::now();
    let mut next = start;
    let mut seq = 0u32;
    while start.elapsed().as_secs_f64() < seconds {
        seq += 1;
        let n = encode_monitoring(&monitoring(seq, q), Framing::Framed, &mut tx).unwrap();
        let sent = Instant::now();
        socket.send_to(&tx[..n], to).unwrap();
        while let Ok((m, _)) = socket.recv_from(&mut rx) {
            if decode_command(&rx[..m], Framing::Framed, &mut reply).is_ok()
                && reply.header.reflected_sequence_counter == seq
            {
                rtts.push(sent.elapsed().as_secs_f64());
                break;
            }
            if sent.elapsed() > Duration::from_millis(1) {
                break;
            }
        }
        next += Duration::from_millis(1);
        std::thread::sleep(next.saturating_duration_since(Instant::now()));
    }
    rtts
}

fn main() {
    let seconds: f64 = std::env::args()
        .skip_while(|a| a != "--seconds")
        .nth(1)
        .and_then(|s| s.parse().ok())
        .unwrap_or(10.0);
    let q = selfmotion_server::config::ServerConfig::default()
        .q_start(&selfmotion_kinematics::Chain::iiwa7())
        .unwrap();

    // Baseline: an echo on loopback answering each datagram with an 85-byte reply.
    let echo = UdpSocket::bind("127.0.0.1:0").unwrap();
    let echo_addr = echo.local_addr().unwrap();
    std::thread::spawn(move || {
        let mut buf = [0u8; 2048];
        let mut reply = [0u8; 2048];
        let mut command = FriCommandMessage::default();
        command.header.message_identifier = selfmotion_server::robot::fri::COMMAND_ID;
        let mut m = FriMonitoringMessage::default();
        while let Ok((n, from)) = echo.recv_from(&mut buf) {
            if selfmotion_server::robot::fri::decode_monitoring(&buf[..n], Framing::Framed, &mut m)
                .is_ok()
            {
                command.header.reflected_sequence_counter = m.header.sequence_counter;
                let k = selfmotion_server::robot::fri::encode_command(
                    &command,
                    Framing::Framed,
                    &mut reply,
                )
                .unwrap();
                let _ = echo.send_to(&reply[..k], from);
            }
        }
    });
    let controller = UdpSocket::bind("127.0.0.1:0").unwrap();
    let baseline = drive(&controller, echo_addr, seconds.min(5.0), &q);

    // Through the server.
    let port = UdpSocket::bind("127.0.0.1:0")
        .unwrap()
        .local_addr()
        .unwrap()
        .port();
    let prefix = format!("selfmotion-bench-fri-{}", std::process::id());
    let dir = std::env::temp_dir().join(&prefix);
    std::fs::create_dir_all(&dir).unwrap();
    let config = dir.join("config.toml");
    std::fs::write(
        &config,
        format!(
            "backend = \"fri\"\n[fri]\nbind = \"127.0.0.1:{port}\"\nrobot_address = \"127.0.0.1\"\n\
             [services]\ninput = \"{p}/input\"\nstate = \"{p}/state\"\nfeedback = \"{p}/feedback\"\n\
             joint_command = \"{p}/cmd\"\njoint_state = \"{p}/js\"\nevent = \"{p}/event\"\n",
            p = prefix
        ),
    )
    .unwrap();
    let mut server = Command::new(env!("CARGO_BIN_EXE_selfmotion"))
        .args(["serve", "--config"])
        .arg(&config)
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    std::thread::sleep(Duration::from_millis(500));
    let through = drive(
        &controller,
        std::net::SocketAddr::from(([127, 0, 0, 1], port)),
        seconds,
        &q,
    );
    let _ = server.kill();
    let _ = server.wait();
    std::fs::remove_dir_all(&dir).ok();

    let sent_through = (seconds * 1000.0) as usize;
    let (b50, b99, bmax) = percentiles(baseline);
    let answered = through.len();
    let (t50, t99, tmax) = percentiles(through);
    println!(
        "| FRI round trip at 1 ms on loopback, 2.7 framing | p50 | p99 | max |\n|---|---|---|---|"
    );
    println!("| UDP echo (baseline) | {b50:.0} µs | {b99:.0} µs | {bmax:.0} µs |");
    println!(
        "| through `selfmotion serve --backend fri` | {t50:.0} µs | {t99:.0} µs | {tmax:.0} µs |"
    );
    println!(
        "| server share (through − echo) | {:.0} µs | {:.0} µs | |",
        t50 - b50,
        t99 - b99
    );
    println!("| replies within the period | {answered} of {sent_through} | | |");
}
