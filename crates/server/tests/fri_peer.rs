//! The real `serve --backend fri` against a scripted cabinet on loopback: what a real cell or an
//! independent emulator may send that `fri-sim` does not — another framing, another sender, bad
//! CRCs, another message identifier, a repeated counter, silence, a counter that begins again,
//! a message without joints, a 1 500-byte 1.x message, a safety stop with the interpolator's
//! setpoint far from the arm. Unusable datagrams never starve the loop: it keeps its rate,
//! publishes states and holds with a `fault` that names why. Each test owns its ports, services
//! and directory.
#![cfg(feature = "fri")]

use std::io::{BufRead, BufReader};
use std::net::{SocketAddr, UdpSocket};
use std::path::PathBuf;
use std::process::{Child, Command, Stdio};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use selfmotion_kinematics::Chain;
use selfmotion_server::StatusCode;
use selfmotion_server::config::ServerConfig;
use selfmotion_server::ipc::Client;
use selfmotion_server::robot::fri::proto::{
    FriCommandMessage, FriConnectionQuality, FriMonitoringMessage, FriSessionState, SafetyState,
};
use selfmotion_server::robot::fri::{Framing, decode_command, encode_monitoring, joints};
use selfmotion_server::wire::RobotStateMsg;

#[path = "../../../tests/support/fri_messages.rs"]
mod fri_messages;

/// The measured joints the scripted cabinet reports.
const Q: [f64; 7] = [0.0, 0.6, 0.0, -1.2, 0.0, 0.9, 0.0];

/// The state message's `fault` numbers (`docs/protocol.md`): FRI's 9 + the fault's own.
const NOT_COMMANDING: u32 = 9;
const STALE: u32 = 14;
const SILENT: u32 = 15;
const FOREIGN_SENDER: u32 = 16;
const FRAMING: u32 = 17;
const CORRUPT: u32 = 18;
const IDENTIFIER: u32 = 19;

/// One scripted cabinet at a time: the server runs a 1 kHz loop and this machine has two cores.
static SERIAL: Mutex<()> = Mutex::new(());

/// A `serve --backend fri` process and everything it printed.
struct Serve {
    child: Child,
    output: Arc<Mutex<String>>,
    config: ServerConfig,
    port: u16,
    dir: PathBuf,
    _serial: std::sync::MutexGuard<'static, ()>,
}

fn free_udp_port() -> u16 {
    UdpSocket::bind("127.0.0.1:0")
        .unwrap()
        .local_addr()
        .unwrap()
        .port()
}

impl Serve {
    /// Starts the server with `version` framing (`auto`, `1`, `2.7`), accepting only 127.0.0.1.
    fn start(tag: &str, version: &str) -> Serve {
        let serial = SERIAL.lock().unwrap_or_else(|e| e.into_inner());
        let prefix = format!("selfmotion-fripeer-{}-{tag}", std::process::id());
        let dir = std::env::temp_dir().join(&prefix);
        std::fs::create_dir_all(&dir).unwrap();
        let port = free_udp_port();
        let text = format!(
            "backend = \"fri\"\n[loop]\nrealtime_priority = 0\nlock_memory = false\noverrun_budget_us = 20000.0\n\
             [fri]\nbind = \"127.0.0.1:{port}\"\nrobot_address = \"127.0.0.1\"\nversion = \"{version}\"\n\
             [services]\ninput = \"{p}/input\"\nstate = \"{p}/state\"\nfeedback = \"{p}/feedback\"\n\
             joint_command = \"{p}/cmd\"\njoint_state = \"{p}/js\"\nevent = \"{p}/event\"\n",
            p = prefix
        );
        let path = dir.join("config.toml");
        std::fs::write(&path, &text).unwrap();
        let mut child = Command::new(env!("CARGO_BIN_EXE_selfmotion"))
            .args(["serve", "--config"])
            .arg(&path)
            .stdout(Stdio::piped())
            .stderr(Stdio::piped())
            .spawn()
            .unwrap();
        let output = Arc::new(Mutex::new(String::new()));
        let out = child.stdout.take().unwrap();
        let err = child.stderr.take().unwrap();
        for stream in [
            Box::new(out) as Box<dyn std::io::Read + Send>,
            Box::new(err) as Box<dyn std::io::Read + Send>,
        ] {
            let output = Arc::clone(&output);
            std::thread::spawn(move || {
                for line in BufReader::new(stream).lines().map_while(Result::ok) {
                    let mut o = output.lock().unwrap();
                    o.push_str(&line);
                    o.push('\n');
                }
            });
        }
        let serve = Serve {
            child,
            output,
            config: ServerConfig::from_toml(&text).unwrap(),
            port,
            dir,
            _serial: serial,
        };
        // Its first state: the FRI socket is bound and the loop runs.
        serve.client().wait_state().expect("the server starts");
        serve
    }

    /// Where the robot sends.
    fn address(&self) -> SocketAddr {
        SocketAddr::from(([127, 0, 0, 1], self.port))
    }

    /// A client of the server's states (waits up to 10 s for each: states must keep coming).
    fn client(&self) -> Client {
        Client::connect(
            &self.config.services,
            Duration::from_secs(10),
            Chain::iiwa7(),
        )
        .unwrap()
    }

    /// Waits (up to 60 s) until the server has printed `needle`; everything it printed.
    fn printed(&self, needle: &str) -> String {
        let until = Instant::now() + Duration::from_secs(60);
        loop {
            let text = self.output.lock().unwrap().clone();
            if text.contains(needle) || Instant::now() > until {
                return text;
            }
            std::thread::sleep(Duration::from_millis(20));
        }
    }
}

impl Drop for Serve {
    fn drop(&mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
        std::fs::remove_dir_all(&self.dir).ok();
    }
}

/// A scripted robot controller: one UDP socket, messages encoded in one framing.
struct Cabinet {
    socket: UdpSocket,
    server: SocketAddr,
    framing: Framing,
    tx: [u8; 2048],
    rx: [u8; 2048],
    reply: FriCommandMessage,
    /// The reflected counters of every reply received.
    answered: Vec<u32>,
}

impl Cabinet {
    /// A cabinet on `ip` (any free port) sending to `server`.
    fn new(ip: [u8; 4], server: SocketAddr, framing: Framing) -> Cabinet {
        let socket = UdpSocket::bind(SocketAddr::from((ip, 0))).unwrap();
        Cabinet {
            socket,
            server,
            framing,
            tx: [0; 2048],
            rx: [0; 2048],
            reply: FriCommandMessage::default(),
            answered: Vec::new(),
        }
    }

    fn send(&mut self, m: &FriMonitoringMessage) {
        let n = encode_monitoring(m, self.framing, &mut self.tx).unwrap();
        self.socket.send_to(&self.tx[..n], self.server).unwrap();
    }

    fn send_bytes(&self, datagram: &[u8]) {
        self.socket.send_to(datagram, self.server).unwrap();
    }

    /// Waits up to `wait` for a reply; decodes it (a reply that does not decode fails the test).
    fn reply(&mut self, wait: Duration) -> Option<&FriCommandMessage> {
        self.socket.set_read_timeout(Some(wait)).unwrap();
        let (n, _) = self.socket.recv_from(&mut self.rx).ok()?;
        decode_command(&self.rx[..n], self.framing, &mut self.reply).unwrap();
        self.answered
            .push(self.reply.header.reflected_sequence_counter);
        Some(&self.reply)
    }

    /// Sends `m` and waits (generously) for the reply that answers it; replies to earlier
    /// messages on the way are recorded in `answered`.
    fn exchange(&mut self, m: &FriMonitoringMessage) -> FriCommandMessage {
        let seq = m.header.sequence_counter;
        self.send(m);
        let until = Instant::now() + Duration::from_secs(10);
        while Instant::now() < until {
            if let Some(r) = self.reply(Duration::from_secs(1)) {
                if r.header.reflected_sequence_counter == seq {
                    return r.clone();
                }
            }
        }
        panic!("message {seq} was not answered");
    }

    /// Reads every reply already queued (after a short wait for stragglers).
    fn drain(&mut self) {
        while self.reply(Duration::from_millis(50)).is_some() {}
    }
}

/// A monitoring message: counter `seq` in `state`, 1 ms period, the measured joints [`Q`], the
/// interpolator's setpoint `ipo`.
fn monitoring(seq: u32, state: FriSessionState, ipo: &[f64]) -> FriMonitoringMessage {
    fri_messages::monitoring(seq, state, FriConnectionQuality::Excellent, 1, 1, &Q, ipo)
}

fn encoded(m: &FriMonitoringMessage, framing: Framing) -> Vec<u8> {
    let mut buf = [0u8; 2048];
    let n = encode_monitoring(m, framing, &mut buf).unwrap();
    buf[..n].to_vec()
}

/// Sends `datagram(i)` for i = 0, 1, … every `period` from a cabinet on `ip`, reading replies,
/// until stopped; returns the number sent and the replies' reflected counters.
fn spray(
    ip: [u8; 4],
    server: SocketAddr,
    period: Duration,
    stop: Arc<AtomicBool>,
    mut datagram: impl FnMut(u32) -> Vec<u8> + Send + 'static,
) -> std::thread::JoinHandle<(u32, Vec<u32>)> {
    std::thread::spawn(move || {
        let mut cabinet = Cabinet::new(ip, server, Framing::Bare);
        let mut sent = 0u32;
        let mut rx = [0u8; 2048];
        cabinet.socket.set_nonblocking(true).unwrap();
        while !stop.load(Ordering::Relaxed) {
            cabinet.send_bytes(&datagram(sent));
            sent += 1;
            std::thread::sleep(period);
            while let Ok((n, _)) = cabinet.socket.recv_from(&mut rx) {
                // The server answers in the framing of what it accepted.
                for framing in [Framing::Bare, Framing::Framed] {
                    if decode_command(&rx[..n], framing, &mut cabinet.reply).is_ok() {
                        cabinet
                            .answered
                            .push(cabinet.reply.header.reflected_sequence_counter);
                        break;
                    }
                }
            }
        }
        (sent, cabinet.answered)
    })
}

/// What [`hold_with`] saw.
struct Hold {
    /// Cycles run from the first state with the fault to the last one read.
    cycles: u64,
    /// Every fault seen in that span.
    faults: Vec<u32>,
}

/// Reads states until the loop has run `cycles` cycles since the first state with `fault`:
/// every state in that span holds (`backend_fault`), and states never stop coming (a state
/// wait that times out fails the test). Generous deadline: 120 s.
fn hold_with(client: &mut Client, fault: u32, cycles: u64) -> Hold {
    let until = Instant::now() + Duration::from_secs(120);
    let mut first: Option<u64> = None;
    let mut faults = Vec::new();
    while Instant::now() < until {
        let s: RobotStateMsg = client.wait_state().expect("states keep being published");
        // A state's status comes from the cycle's step, on the previous cycle's reading; its
        // fault from this cycle's: the span starts one state after the fault first shows.
        match first {
            None if s.fault == fault => {
                first = Some(s.cycle);
                continue;
            }
            None => continue,
            Some(_) => {}
        }
        assert_eq!(
            s.status,
            StatusCode::BackendFault as u32,
            "holding while the robot is not understood (fault {})",
            s.fault
        );
        if !faults.contains(&s.fault) {
            faults.push(s.fault);
        }
        let span = s.cycle - first.unwrap();
        if span >= cycles {
            return Hold {
                cycles: span,
                faults,
            };
        }
    }
    panic!("no {cycles} cycles holding with fault {fault} within 120 s (saw {faults:?})");
}

/// Sprays `datagram(i)` every millisecond from a cabinet on `ip` at a server configured with
/// `version`: none is answered, the loop holds for 500 cycles with `fault` (or a silence between
/// two datagrams of a stalled sender), and the server's `backend_fault:` line contains `text`.
fn unusable_datagrams_hold(
    tag: &str,
    version: &str,
    ip: [u8; 4],
    fault: u32,
    text: &str,
    datagram: impl FnMut(u32) -> Vec<u8> + Send + 'static,
) {
    let serve = Serve::start(tag, version);
    let mut client = serve.client();
    let stop = Arc::new(AtomicBool::new(false));
    let spraying = spray(
        ip,
        serve.address(),
        Duration::from_millis(1),
        Arc::clone(&stop),
        datagram,
    );
    let hold = hold_with(&mut client, fault, 500);
    stop.store(true, Ordering::Relaxed);
    let (sent, answered) = spraying.join().unwrap();
    assert!(
        hold.faults.iter().all(|f| [fault, SILENT].contains(f)),
        "{:?}",
        hold.faults
    );
    assert!(answered.is_empty(), "{sent} sent, none may be answered");
    let printed = serve.printed(text);
    assert!(printed.contains(text), "{printed}");
}

#[test]
fn a_cabinet_in_the_other_framing_holds_with_a_fault_naming_both_versions() {
    unusable_datagrams_hold(
        "framing",
        "1",
        [127, 0, 0, 1],
        FRAMING,
        "framing 2.7 received, 1.x configured",
        |i| {
            encoded(
                &monitoring(i, FriSessionState::MonitoringReady, &Q),
                Framing::Framed,
            )
        },
    );
}

#[test]
fn a_sender_other_than_the_robot_holds_with_a_fault_naming_it() {
    unusable_datagrams_hold(
        "foreign",
        "auto",
        [127, 0, 0, 2],
        FOREIGN_SENDER,
        "sender 127.0.0.2 not the robot address",
        |i| {
            encoded(
                &monitoring(i, FriSessionState::MonitoringReady, &Q),
                Framing::Framed,
            )
        },
    );
}

#[test]
fn datagrams_with_a_bad_crc_hold_with_a_corrupt_fault() {
    unusable_datagrams_hold(
        "crc",
        "2.7",
        [127, 0, 0, 1],
        CORRUPT,
        "unusable datagrams only: CRC-32 mismatch",
        |i| {
            let mut d = encoded(
                &monitoring(i, FriSessionState::MonitoringReady, &Q),
                Framing::Framed,
            );
            let last = d.len() - 1;
            d[last] ^= 0x5a;
            d
        },
    );
}

#[test]
fn messages_with_another_identifier_hold_with_a_fault_naming_it() {
    unusable_datagrams_hold(
        "ident",
        "auto",
        [127, 0, 0, 1],
        IDENTIFIER,
        "message identifier 0x1234 received",
        |i| {
            let mut m = monitoring(i, FriSessionState::MonitoringReady, &Q);
            m.header.message_identifier = 0x1234;
            encoded(&m, Framing::Bare)
        },
    );
}

#[test]
fn a_counter_repeated_within_the_timeout_is_stale_and_answered_once() {
    let serve = Serve::start("stale", "auto");
    let mut client = serve.client();
    let stop = Arc::new(AtomicBool::new(false));
    let spraying = spray(
        [127, 0, 0, 1],
        serve.address(),
        Duration::from_millis(1),
        Arc::clone(&stop),
        |_| {
            encoded(
                &monitoring(7, FriSessionState::MonitoringReady, &Q),
                Framing::Framed,
            )
        },
    );
    let hold = hold_with(&mut client, STALE, 500);
    stop.store(true, Ordering::Relaxed);
    let (sent, answered) = spraying.join().unwrap();
    // Only the first of a stream is answered; a stall of this machine longer than the receive
    // timeout is a silence, after which the next repeat starts a stream again.
    assert!(
        !answered.is_empty() && (answered.len() as u32) * 10 < sent,
        "{} of {sent} answered",
        answered.len()
    );
    assert!(
        hold.faults
            .iter()
            .all(|f| [STALE, SILENT, NOT_COMMANDING].contains(f)),
        "{:?}",
        hold.faults
    );
    let text = serve.printed("stale monitoring messages only");
    assert!(text.contains("stale monitoring messages only"), "{text}");
}

#[test]
fn a_counter_repeated_at_10_hz_does_not_starve_the_loop() {
    let serve = Serve::start("slow", "auto");
    let mut client = serve.client();
    let stop = Arc::new(AtomicBool::new(false));
    let spraying = spray(
        [127, 0, 0, 1],
        serve.address(),
        Duration::from_millis(100),
        Arc::clone(&stop),
        |_| {
            encoded(
                &monitoring(7, FriSessionState::MonitoringReady, &Q),
                Framing::Framed,
            )
        },
    );
    // From the first silence on: 2 000 cycles while a datagram arrives every 100 ms.
    let hold = hold_with(&mut client, SILENT, 2000);
    stop.store(true, Ordering::Relaxed);
    let (sent, _) = spraying.join().unwrap();
    assert!(
        hold.cycles > 5 * u64::from(sent),
        "{} cycles for {sent} datagrams: the loop runs at its own rate while the robot is silent",
        hold.cycles
    );
}

#[test]
fn a_silent_robot_holds_with_a_fault_naming_the_kuka_controller() {
    let serve = Serve::start("silent", "auto");
    let mut client = serve.client();
    let hold = hold_with(&mut client, SILENT, 500);
    assert_eq!(hold.faults, vec![SILENT]);
    let text = serve.printed("no monitoring message from the KUKA controller in 50 ms");
    assert!(
        text.contains("no monitoring message from the KUKA controller in 50 ms"),
        "{text}"
    );
}

#[test]
fn a_message_without_joints_is_answered_with_the_header_from_counter_0() {
    let serve = Serve::start("nojoints", "auto");
    let mut cabinet = Cabinet::new([127, 0, 0, 1], serve.address(), Framing::Framed);
    for (i, seq) in [40u32, 41, 42].into_iter().enumerate() {
        let mut m = monitoring(seq, FriSessionState::MonitoringWait, &Q);
        m.monitor_data = None;
        m.ipo_data = None;
        let r = cabinet.exchange(&m);
        assert_eq!(r.header.sequence_counter, i as u32, "0 first, then +1");
        assert!(
            r.command_data
                .as_ref()
                .is_none_or(|d| joints(&d.joint_position).is_none()),
            "header only: {r:?}"
        );
    }
}

#[test]
fn a_bare_message_of_1500_bytes_is_answered_and_a_longer_one_is_not() {
    let serve = Serve::start("long", "1");
    let mut cabinet = Cabinet::new([127, 0, 0, 1], serve.address(), Framing::Bare);
    // Padded with field 15, the end-of-message block of 1.x (undeclared: skipped by decoders).
    let padded = |seq: u32, total: usize| {
        let mut d = encoded(
            &monitoring(seq, FriSessionState::MonitoringReady, &Q),
            Framing::Bare,
        );
        let body = total - d.len() - 3;
        assert!((128..16384).contains(&body));
        d.push(15 << 3 | 2);
        d.push((body & 0x7f) as u8 | 0x80);
        d.push((body >> 7) as u8);
        d.resize(total, 0);
        d
    };
    cabinet.send_bytes(&padded(1, 1500));
    let until = Instant::now() + Duration::from_secs(10);
    while !cabinet.answered.contains(&1) && Instant::now() < until {
        cabinet.reply(Duration::from_millis(200));
    }
    assert!(cabinet.answered.contains(&1), "1 500 bytes are answered");
    cabinet.send_bytes(&padded(2, 1501));
    cabinet.exchange(&monitoring(3, FriSessionState::MonitoringReady, &Q));
    cabinet.drain();
    assert!(!cabinet.answered.contains(&2), "1 501 bytes are not");
}

#[test]
fn a_counter_that_begins_again_is_a_new_stream_answered_at_once() {
    let serve = Serve::start("restart", "auto");
    let mut cabinet = Cabinet::new([127, 0, 0, 1], serve.address(), Framing::Framed);
    for seq in 5000..=5100 {
        cabinet.exchange(&monitoring(seq, FriSessionState::MonitoringReady, &Q));
    }
    // Within the reorder window: late, not answered.
    cabinet.send(&monitoring(5090, FriSessionState::MonitoringReady, &Q));
    // Far behind, without a pause: a restarted robot app, answered at once.
    cabinet.exchange(&monitoring(0, FriSessionState::MonitoringWait, &Q));
    for seq in 1..=200 {
        cabinet.exchange(&monitoring(seq, FriSessionState::MonitoringReady, &Q));
    }
    // The app closes its session (IDLE, not answered); the next one may count from anywhere,
    // even a little behind.
    cabinet.send(&monitoring(201, FriSessionState::Idle, &Q));
    cabinet.exchange(&monitoring(150, FriSessionState::MonitoringWait, &Q));
    cabinet.drain();
    let after = cabinet.answered.iter().position(|s| *s == 5100).unwrap();
    assert!(
        !cabinet.answered[after..].contains(&5090),
        "a late message is stale"
    );
    assert!(!cabinet.answered.contains(&201), "IDLE gets no reply");
}

#[test]
fn a_safety_stop_in_commanding_holds_the_last_command_not_the_ipo() {
    let serve = Serve::start("hold", "auto");
    let mut cabinet = Cabinet::new([127, 0, 0, 1], serve.address(), Framing::Framed);
    let far = {
        let mut ipo = Q;
        ipo[0] += 0.1;
        ipo
    };
    let mut seq = 0u32;
    let mut next = |state, ipo: &[f64]| {
        seq += 1;
        monitoring(seq, state, ipo)
    };
    let sent = |r: &FriCommandMessage| -> Vec<f64> {
        joints(&r.command_data.as_ref().unwrap().joint_position)
            .unwrap()
            .to_vec()
    };
    for _ in 0..30 {
        cabinet.exchange(&next(FriSessionState::MonitoringReady, &Q));
        std::thread::sleep(Duration::from_millis(1));
    }
    for _ in 0..30 {
        let r = cabinet.exchange(&next(FriSessionState::CommandingWait, &Q));
        assert_eq!(sent(&r), Q.to_vec(), "the IPO echoed exactly");
        std::thread::sleep(Duration::from_millis(1));
    }
    // A positionHold overlay: the IPO is its hold pose, 0.1 rad from where the arm is.
    let mut last = Vec::new();
    for _ in 0..200 {
        last = sent(&cabinet.exchange(&next(FriSessionState::CommandingActive, &far)));
        for (a, b) in last.iter().zip(Q) {
            assert!(
                (a - b).abs() < 1e-3,
                "a held arm is commanded where it is: {last:?}"
            );
        }
        std::thread::sleep(Duration::from_millis(1));
    }
    for _ in 0..100 {
        let mut m = next(FriSessionState::CommandingActive, &far);
        m.robot_info.as_mut().unwrap().safety_state = Some(SafetyState::SafetyStopLevel1 as i32);
        let r = cabinet.exchange(&m);
        assert_eq!(sent(&r), last, "the last command, never the IPO");
        std::thread::sleep(Duration::from_millis(1));
    }
}
