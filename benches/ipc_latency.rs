//! Latency of the server's transport, printed as a table (not criterion: it needs a second process).
//!
//! `cargo bench -p selfmotion-server --bench ipc_latency [-- --seconds 60]`
//!
//! 1. Bare round trip of one `OperatorInputMsg` to an echo process and back: iceoryx2
//!    publish–subscribe (busy-polling) against UDP loopback, same payload, same run.
//! 2. Input → state latency through a running `selfmotion serve` (kinematic backend, 1 kHz): a
//!    client process publishes an input and waits for the first state that acknowledges it.
//! 3. The server's loop period error over the run (from the `period_error` of every state).

use std::net::UdpSocket;
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

use iceoryx2::prelude::*;
use selfmotion_server::wire::{HandMsg, OperatorInputMsg, RobotStateMsg};

fn payload(seq: u64) -> OperatorInputMsg {
    OperatorInputMsg {
        seq,
        timestamp: 0.0,
        client_id: 9,
        right: HandMsg::ABSENT,
        left: HandMsg::ABSENT,
        group: -1,
        flags: 0,
    }
}

fn as_bytes(m: &OperatorInputMsg) -> &[u8] {
    // SAFETY: a repr(C) struct of plain numbers viewed as bytes for the UDP comparison.
    unsafe {
        std::slice::from_raw_parts(
            (m as *const OperatorInputMsg).cast::<u8>(),
            std::mem::size_of::<OperatorInputMsg>(),
        )
    }
}

type Publisher<T> = iceoryx2::port::publisher::Publisher<ipc::Service, T, ()>;
type Subscriber<T> = iceoryx2::port::subscriber::Subscriber<ipc::Service, T, ()>;

fn publisher<T: std::fmt::Debug + ZeroCopySend + 'static>(
    node: &Node<ipc::Service>,
    name: &str,
) -> Publisher<T> {
    node.service_builder(&name.try_into().unwrap())
        .publish_subscribe::<T>()
        .open_or_create()
        .unwrap()
        .publisher_builder()
        .create()
        .unwrap()
}

fn subscriber<T: std::fmt::Debug + ZeroCopySend + 'static>(
    node: &Node<ipc::Service>,
    name: &str,
    buffer: usize,
) -> Subscriber<T> {
    node.service_builder(&name.try_into().unwrap())
        .publish_subscribe::<T>()
        .open_or_create()
        .unwrap()
        .subscriber_builder()
        .buffer_size(buffer)
        .create()
        .unwrap()
}

fn stats(mut v: Vec<f64>) -> (f64, f64, f64) {
    v.sort_by(|a, b| a.total_cmp(b));
    let p = |q: f64| v[((v.len() - 1) as f64 * q).round() as usize];
    (p(0.5), p(0.99), *v.last().unwrap())
}

fn echo_iceoryx2(prefix: &str) {
    let node = NodeBuilder::new().create::<ipc::Service>().unwrap();
    let ping: Subscriber<OperatorInputMsg> = subscriber(&node, &format!("{prefix}/ping"), 1);
    let pong: Publisher<OperatorInputMsg> = publisher(&node, &format!("{prefix}/pong"));
    let start = Instant::now();
    while start.elapsed() < Duration::from_secs(60) {
        if let Some(s) = ping.receive().unwrap() {
            let m = *s.payload();
            pong.loan_uninit().unwrap().write_payload(m).send().unwrap();
            if m.seq == u64::MAX {
                return;
            }
        }
    }
}

fn echo_udp(port: u16) {
    let sock = UdpSocket::bind("127.0.0.1:0").unwrap();
    sock.connect(("127.0.0.1", port)).unwrap();
    sock.send(b"hello").unwrap();
    sock.set_read_timeout(Some(Duration::from_secs(60)))
        .unwrap();
    let mut buf = [0u8; 1024];
    while let Ok(n) = sock.recv(&mut buf) {
        sock.send(&buf[..n]).unwrap();
        if n == 5 && &buf[..5] == b"stop!" {
            return;
        }
    }
}

fn spawn_self(args: &[&str]) -> Child {
    Command::new(std::env::current_exe().unwrap())
        .args(args)
        .stdout(Stdio::null())
        .spawn()
        .unwrap()
}

fn round_trips(n: usize) -> (Vec<f64>, Vec<f64>) {
    let prefix = format!("selfmotion-bench-{}", std::process::id());
    let node = NodeBuilder::new().create::<ipc::Service>().unwrap();
    let ping: Publisher<OperatorInputMsg> = publisher(&node, &format!("{prefix}/ping"));
    let pong: Subscriber<OperatorInputMsg> = subscriber(&node, &format!("{prefix}/pong"), 1);
    let mut child = spawn_self(&["--echo-iceoryx2", &prefix]);
    std::thread::sleep(Duration::from_millis(300));
    let mut ipc_rtt = Vec::with_capacity(n);
    for seq in 0..(n as u64 + 1000) {
        let t0 = Instant::now();
        ping.loan_uninit()
            .unwrap()
            .write_payload(payload(seq))
            .send()
            .unwrap();
        loop {
            if let Some(s) = pong.receive().unwrap() {
                if s.payload().seq == seq {
                    break;
                }
            }
            if t0.elapsed() > Duration::from_secs(1) {
                break;
            }
        }
        if seq >= 1000 {
            ipc_rtt.push(t0.elapsed().as_secs_f64());
        }
    }
    ping.loan_uninit()
        .unwrap()
        .write_payload(payload(u64::MAX))
        .send()
        .unwrap();
    child.wait().unwrap();

    let sock = UdpSocket::bind("127.0.0.1:0").unwrap();
    let port = sock.local_addr().unwrap().port();
    let mut child = spawn_self(&["--echo-udp", &port.to_string()]);
    let mut buf = [0u8; 1024];
    let (_, peer) = sock.recv_from(&mut buf).unwrap();
    sock.connect(peer).unwrap();
    let mut udp_rtt = Vec::with_capacity(n);
    for seq in 0..(n as u64 + 1000) {
        let m = payload(seq);
        let t0 = Instant::now();
        sock.send(as_bytes(&m)).unwrap();
        let _ = sock.recv(&mut buf).unwrap();
        if seq >= 1000 {
            udp_rtt.push(t0.elapsed().as_secs_f64());
        }
    }
    sock.send(b"stop!").unwrap();
    child.wait().unwrap();
    (ipc_rtt, udp_rtt)
}

fn through_server(seconds: f64) -> (Vec<f64>, Vec<f64>, u64) {
    let prefix = format!("selfmotion-bench-srv-{}", std::process::id());
    let dir = std::env::temp_dir().join(&prefix);
    std::fs::create_dir_all(&dir).unwrap();
    let config = dir.join("config.toml");
    std::fs::write(&config, format!(
        "backend = \"kinematic\"\n[services]\ninput = \"{p}/input\"\nstate = \"{p}/state\"\nfeedback = \"{p}/feedback\"\njoint_command = \"{p}/cmd\"\njoint_state = \"{p}/js\"\nevent = \"{p}/event\"\n",
        p = prefix
    )).unwrap();
    let mut server = Command::new(env!("CARGO_BIN_EXE_selfmotion"))
        .args([
            "serve",
            "--duration",
            &format!("{}", seconds + 3.0),
            "--config",
        ])
        .arg(&config)
        .stdout(Stdio::null())
        .spawn()
        .unwrap();
    std::thread::sleep(Duration::from_millis(1500));
    let node = NodeBuilder::new().create::<ipc::Service>().unwrap();
    let input: Publisher<OperatorInputMsg> = publisher(&node, &format!("{prefix}/input"));
    let state: Subscriber<RobotStateMsg> = subscriber(
        &node,
        &format!("{prefix}/state"),
        selfmotion_server::ipc::STATE_BUFFER,
    );
    let mut latency = Vec::new();
    let mut period_errors = Vec::new();
    let mut overruns = 0;
    let start = Instant::now();
    let mut seq = 0;
    while start.elapsed().as_secs_f64() < seconds {
        seq += 1;
        let t0 = Instant::now();
        input
            .loan_uninit()
            .unwrap()
            .write_payload(payload(seq))
            .send()
            .unwrap();
        'wait: loop {
            while let Some(s) = state.receive().unwrap() {
                let s = *s.payload();
                period_errors.push(s.period_error);
                overruns = s.overruns;
                if s.input_seq >= seq {
                    latency.push(t0.elapsed().as_secs_f64());
                    break 'wait;
                }
            }
            if t0.elapsed() > Duration::from_millis(200) {
                break;
            }
        }
        // One input per millisecond, as a 1 kHz client.
        while t0.elapsed() < Duration::from_millis(1) {}
    }
    let _ = server.kill();
    let _ = server.wait();
    std::fs::remove_dir_all(&dir).ok();
    (latency, period_errors, overruns)
}

fn main() {
    set_log_level(LogLevel::Error);
    let args: Vec<String> = std::env::args().collect();
    if let Some(i) = args.iter().position(|a| a == "--echo-iceoryx2") {
        return echo_iceoryx2(&args[i + 1]);
    }
    if let Some(i) = args.iter().position(|a| a == "--echo-udp") {
        return echo_udp(args[i + 1].parse().unwrap());
    }
    let seconds: f64 = args
        .iter()
        .position(|a| a == "--seconds")
        .and_then(|i| args.get(i + 1))
        .and_then(|s| s.parse().ok())
        .unwrap_or(20.0);
    let (ipc_rtt, udp_rtt) = round_trips(20_000);
    let (ip50, ip99, imax) = stats(ipc_rtt);
    let (up50, up99, umax) = stats(udp_rtt);
    println!(
        "| bare round trip, {} B payload, 20 000 samples | p50 | p99 | max |",
        std::mem::size_of::<OperatorInputMsg>()
    );
    println!("|---|---|---|---|");
    println!(
        "| iceoryx2 publish–subscribe (busy-poll) | {:.2} µs | {:.2} µs | {:.1} µs |",
        ip50 * 1e6,
        ip99 * 1e6,
        imax * 1e6
    );
    println!(
        "| UDP loopback | {:.2} µs | {:.2} µs | {:.1} µs |",
        up50 * 1e6,
        up99 * 1e6,
        umax * 1e6
    );
    println!("| ratio UDP / iceoryx2 (p50) | {:.1}× | | |", up50 / ip50);
    let (lat, errors, overruns) = through_server(seconds);
    let (lp50, lp99, lmax) = stats(lat);
    let (ep50, ep99, emax) = stats(errors);
    println!();
    println!("| through `selfmotion serve` at 1 kHz, {seconds:.0} s | p50 | p99 | max |");
    println!("|---|---|---|---|");
    println!(
        "| input → state latency | {:.0} µs | {:.0} µs | {:.0} µs |",
        lp50 * 1e6,
        lp99 * 1e6,
        lmax * 1e6
    );
    println!(
        "| loop period error | {:.0} µs | {:.0} µs | {:.0} µs |",
        ep50 * 1e6,
        ep99 * 1e6,
        emax * 1e6
    );
    println!("| overruns (compute > 500 µs budget) | {overruns} | | |");
}
