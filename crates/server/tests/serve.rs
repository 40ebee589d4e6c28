//! Reliability tests that start the real `selfmotion serve` binary and talk to it over iceoryx2.
#![allow(clippy::needless_range_loop)] // index-heavy joint checks read best with indices

use std::io::{BufRead, BufReader};
use std::path::PathBuf;
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

use iceoryx2::prelude::*;
use selfmotion_kinematics::Chain;
use selfmotion_server::StatusCode;
use selfmotion_server::wire::{HandMsg, OperatorInputMsg, RobotStateMsg};

/// One server at a time: the timing assertions assume the loop has a core to itself.
static SERIAL: std::sync::Mutex<()> = std::sync::Mutex::new(());

/// The test servers count a cycle as an overrun only when its compute time exceeds 20 ms (a
/// stall, not jitter): the tests share a noisy 2-core machine with the compiler and each other.
/// The production default is 500 µs; measured figures are in benches/README.md. Likewise a stall
/// (hold and re-sync) is 100 missed periods here, 5 in production.
struct Server {
    /// `None` once stopped; a server left running by a failing test is killed on drop.
    child: Option<Child>,
    dir: PathBuf,
    prefix: String,
    output: std::thread::JoinHandle<String>,
    _serial: std::sync::MutexGuard<'static, ()>,
}

impl Server {
    fn start(tag: &str, extra: &[&str]) -> Server {
        let guard = SERIAL.lock().unwrap_or_else(|e| e.into_inner());
        let prefix = format!("selfmotion-test-{}-{tag}", std::process::id());
        let dir = std::env::temp_dir().join(&prefix);
        std::fs::create_dir_all(&dir).unwrap();
        let config = dir.join("config.toml");
        std::fs::write(
            &config,
            format!(
                "backend = \"kinematic\"\n[loop]\nrealtime_priority = 0\nlock_memory = false\noverrun_budget_us = 20000.0\nmax_missed_periods = 100\n[services]\ninput = \"{p}/input\"\nstate = \"{p}/state\"\nfeedback = \"{p}/feedback\"\njoint_command = \"{p}/cmd\"\njoint_state = \"{p}/js\"\nevent = \"{p}/event\"\n",
                p = prefix
            ),
        )
        .unwrap();
        let mut child = Command::new(env!("CARGO_BIN_EXE_selfmotion"))
            .arg("serve")
            .arg("--config")
            .arg(&config)
            .args(extra)
            .stdout(Stdio::piped())
            .stderr(Stdio::piped())
            .spawn()
            .unwrap();
        // Wait for the "serving" line.
        let stdout = child.stdout.take().unwrap();
        let mut lines = BufReader::new(stdout).lines();
        let deadline = Instant::now() + Duration::from_secs(20);
        loop {
            let line = lines.next().expect("server output").unwrap();
            if line.starts_with("serving") {
                break;
            }
            assert!(Instant::now() < deadline, "server did not start");
        }
        let output =
            std::thread::spawn(move || lines.map_while(Result::ok).collect::<Vec<_>>().join("\n"));
        Server {
            child: Some(child),
            dir,
            prefix,
            output,
            _serial: guard,
        }
    }

    fn service(&self, what: &str) -> String {
        format!("{}/{what}", self.prefix)
    }

    /// SIGTERM, then the exit status, the rest of stdout and stderr.
    fn pid(&self) -> i32 {
        self.child.as_ref().expect("running").id() as i32
    }

    fn stop(mut self) -> (std::process::ExitStatus, String, String) {
        let child = self.child.take().expect("running");
        unsafe { libc_kill(child.id() as i32, 15) };
        let out = child.wait_with_output().unwrap();
        let output = std::mem::replace(&mut self.output, std::thread::spawn(String::new));
        let stdout = output.join().unwrap();
        std::fs::remove_dir_all(&self.dir).ok();
        (
            out.status,
            stdout,
            String::from_utf8_lossy(&out.stderr).into_owned(),
        )
    }
}

impl Drop for Server {
    fn drop(&mut self) {
        if let Some(mut child) = self.child.take() {
            let _ = child.kill();
            let _ = child.wait();
        }
    }
}

unsafe extern "C" {
    #[link_name = "kill"]
    fn libc_kill(pid: i32, sig: i32) -> i32;
}

struct Client {
    _node: Node<ipc::Service>,
    input: iceoryx2::port::publisher::Publisher<ipc::Service, OperatorInputMsg, ()>,
    state: iceoryx2::port::subscriber::Subscriber<ipc::Service, RobotStateMsg, ()>,
}

impl Client {
    fn connect(server: &Server) -> Client {
        let node = NodeBuilder::new().create::<ipc::Service>().unwrap();
        let input_service = node
            .service_builder(&server.service("input").as_str().try_into().unwrap())
            .publish_subscribe::<OperatorInputMsg>()
            .open()
            .unwrap();
        let input = input_service.publisher_builder().create().unwrap();
        let state = node
            .service_builder(&server.service("state").as_str().try_into().unwrap())
            .publish_subscribe::<RobotStateMsg>()
            .open()
            .unwrap()
            .subscriber_builder()
            .buffer_size(selfmotion_server::ipc::STATE_BUFFER)
            .create()
            .unwrap();
        Client {
            _node: node,
            input,
            state,
        }
    }

    fn send(&self, msg: OperatorInputMsg) {
        self.input
            .loan_uninit()
            .unwrap()
            .write_payload(msg)
            .send()
            .unwrap();
    }

    fn drain(&self) -> Vec<RobotStateMsg> {
        let mut out = Vec::new();
        while let Some(s) = self.state.receive().unwrap() {
            out.push(*s.payload());
        }
        out
    }
}

fn hand(x: f64, trigger: f64) -> HandMsg {
    HandMsg {
        position: [x, 0.0, 1.0],
        orientation: [0.0, 0.0, 0.0, 1.0],
        trigger,
        grip: 0.0,
        buttons: 0,
        tracked: 1,
    }
}

fn msg(seq: u64, right: HandMsg) -> OperatorInputMsg {
    OperatorInputMsg {
        seq,
        timestamp: 0.0,
        client_id: 1,
        right,
        left: HandMsg::ABSENT,
        group: -1,
        flags: 0,
    }
}

fn assert_inside_limits(states: &[RobotStateMsg]) {
    let chain = Chain::iiwa7();
    for s in states {
        for i in 0..7 {
            let l = chain.joints()[i].limits;
            assert!(s.q_cmd[i].is_finite() && s.q_cmd[i] >= l.lower && s.q_cmd[i] <= l.upper);
        }
    }
}

/// Drains `client` into `states` until `done` holds for what was seen (at most 30 s: the deadline
/// only turns a stuck server into a failure, it is no verdict on speed).
fn drain_until(
    client: &Client,
    states: &mut Vec<RobotStateMsg>,
    done: impl Fn(&[RobotStateMsg]) -> bool,
) -> bool {
    let deadline = Instant::now() + Duration::from_secs(30);
    loop {
        states.extend(client.drain());
        if done(states) {
            return true;
        }
        if Instant::now() > deadline {
            return false;
        }
        std::thread::sleep(Duration::from_millis(1));
    }
}

#[test]
fn client_at_1khz_sees_a_state_for_every_input() {
    let server = Server::start("rate", &[]);
    let client = Client::connect(&server);
    let mut states = Vec::new();
    let start = Instant::now();
    let mut seq = 0;
    while start.elapsed() < Duration::from_secs(4) {
        seq += 1;
        // Released for the first 50 inputs, then pressed (the clutch engages on a press edge).
        let trigger = if seq <= 50 { 0.0 } else { 1.0 };
        client.send(msg(seq, hand(0.3 + 1e-5 * seq as f64, trigger)));
        std::thread::sleep(Duration::from_micros(1000));
        states.extend(client.drain());
    }
    // Every input is answered: the accepted sequence numbers in the states reach the last one
    // sent (waited for: a loaded machine may run the server late, never wrong).
    let answered = drain_until(&client, &mut states, |s| {
        s.iter().any(|s| s.input_seq == seq)
    });
    let (status, _, stderr) = server.stop();
    assert!(status.success(), "{stderr}");
    let last = states.iter().map(|s| s.input_seq).max().unwrap();
    assert!(answered, "last acknowledged {last} of {seq}");
    assert!(
        states.iter().any(|s| s.mode == 1),
        "end-effector mode engaged"
    );
    // How often a cycle overran its budget depends on the machine's load: the serve benches
    // measure it (benches/README.md), a test does not judge it.
    assert_inside_limits(&states);
}

#[test]
fn bad_inputs_hold_the_arm_with_their_status_and_the_server_keeps_running() {
    let server = Server::start("bad", &[]);
    let client = Client::connect(&server);
    let mut seq = 0;
    let mut send = |m: &dyn Fn(u64) -> OperatorInputMsg| {
        // A valid input first renews the lease: refused inputs do not, and the waits below may
        // add up to more than the lease on a loaded machine (the stale one would then be a new
        // owner's first input, accepted).
        seq += 1;
        client.send(msg(seq, hand(0.3, 1.0)));
        let renewed = seq;
        let mut before = Vec::new();
        drain_until(&client, &mut before, |s| {
            s.iter().any(|s| s.input_seq == renewed)
        });
        seq += 1;
        client.send(m(seq));
        std::thread::sleep(Duration::from_millis(5));
        client.drain()
    };
    // Engage and move a little.
    for _ in 0..20 {
        send(&|s| msg(s, hand(0.3 + 0.001 * s as f64, 1.0)));
    }
    // The refusal shows in the state of the cycle that took the input: wait for it.
    let expect = |mut states: Vec<RobotStateMsg>, code: StatusCode| {
        let seen = drain_until(&client, &mut states, |s| {
            s.iter().any(|s| s.status == code as u32 && s.mode == 0)
        });
        assert!(
            seen,
            "no {code:?} in {:?}",
            states.iter().map(|s| s.status).collect::<Vec<_>>()
        );
        assert_inside_limits(&states);
    };
    expect(
        send(&|s| {
            let mut m = msg(s, hand(0.3, 1.0));
            m.right.position[0] = f64::NAN;
            m
        }),
        StatusCode::InputNonFinite,
    );
    expect(
        send(&|s| {
            let mut m = msg(s, hand(0.3, 1.0));
            m.right.position[2] = f64::INFINITY;
            m
        }),
        StatusCode::InputNonFinite,
    );
    expect(
        send(&|s| {
            let mut m = msg(s, hand(0.3, 1.0));
            m.right.orientation = [0.0; 4];
            m
        }),
        StatusCode::InputBadQuaternion,
    );
    expect(
        send(&|s| {
            let mut m = msg(s, hand(0.3, 1.0));
            m.right.orientation = [0.0, 0.0, 0.0, 2.0];
            m
        }),
        StatusCode::InputBadQuaternion,
    );
    expect(
        send(&|s| msg(s, hand(0.3, 5.0))),
        StatusCode::InputTriggerOutOfRange,
    );
    expect(
        send(&|s| {
            let mut m = msg(s, hand(0.3, 1.0));
            m.group = 9;
            m
        }),
        StatusCode::InputUnknownGroup,
    );
    expect(
        send(&|_| msg(1, hand(0.3, 1.0))),
        StatusCode::InputStaleSequence,
    );
    // A burst of 10 000 inputs in one cycle.
    let base = 1_000_000;
    for k in 0..10_000 {
        client.send(msg(base + k, hand(0.3, 1.0)));
    }
    std::thread::sleep(Duration::from_millis(50));
    assert_inside_limits(&client.drain());
    // No input: timeout and hold.
    let mut states = Vec::new();
    assert!(drain_until(&client, &mut states, |s| {
        s.last()
            .is_some_and(|s| s.status == StatusCode::InputTimeout as u32 && s.mode == 0)
    }));
    // A client that dies mid-stream (dropped without a goodbye) does not disturb the loop.
    drop(client);
    let client = Client::connect(&server);
    let mut states = Vec::new();
    assert!(
        drain_until(&client, &mut states, |s| s.len() > 50),
        "the loop kept publishing: {}",
        states.len()
    );
    let (status, _, stderr) = server.stop();
    assert!(status.success(), "{stderr}");
}

#[test]
fn second_server_on_the_same_services_is_refused_clearly() {
    let server = Server::start("twice", &[]);
    let config = server.dir.join("config.toml");
    let out = Command::new(env!("CARGO_BIN_EXE_selfmotion"))
        .args(["serve", "--duration", "1", "--config"])
        .arg(&config)
        .output()
        .unwrap();
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("already running"), "{err}");
    server.stop();
}

#[test]
fn record_then_sigterm_gives_a_valid_mcap_with_matching_counts() {
    let dir = std::env::temp_dir().join(format!("selfmotion-serve-rec-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("serve.mcap");
    let server = Server::start("record", &["--record", path.to_str().unwrap()]);
    let client = Client::connect(&server);
    for seq in 1..=500 {
        client.send(msg(seq, hand(0.3, 1.0)));
        std::thread::sleep(Duration::from_millis(1));
    }
    std::thread::sleep(Duration::from_millis(50));
    let (status, text, stderr) = server.stop();
    assert!(status.success(), "{stderr}");
    let bytes = std::fs::read(&path).unwrap();
    let summary = mcap::Summary::read(&bytes)
        .unwrap()
        .expect("finalised file with a summary");
    let stats = summary.stats.unwrap();
    let mut per_topic = std::collections::BTreeMap::new();
    for (id, count) in &stats.channel_message_counts {
        per_topic.insert(summary.channels[id].topic.clone(), *count);
    }
    assert_eq!(per_topic["/input"], 500, "{text}");
    assert_eq!(per_topic["/state"], per_topic["/feedback"]);
    assert!(
        text.contains(&format!("/state {}", per_topic["/state"])),
        "{text}"
    );
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn recording_survives_a_killed_server_up_to_the_last_flushed_chunk() {
    let dir = std::env::temp_dir().join(format!("selfmotion-serve-kill-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("killed.mcap");
    let mut server = Server::start("kill", &["--record", path.to_str().unwrap()]);
    std::thread::sleep(std::time::Duration::from_secs(2));
    server.child.as_mut().unwrap().kill().unwrap(); // SIGKILL: no chance to finalise
    server.child.as_mut().unwrap().wait().unwrap();
    let bytes = std::fs::read(&path).unwrap();
    assert!(
        mcap::Summary::read(&bytes)
            .map(|s| s.is_none())
            .unwrap_or(true),
        "no summary after a crash"
    );
    // The file ends with a provisional footer: every message in it reads without an error.
    let mut states = 0;
    for m in mcap::MessageStream::new(&bytes).unwrap() {
        if m.unwrap().channel.topic == "/state" {
            states += 1;
        }
    }
    assert!(states > 500, "only {states} states readable");
    std::fs::remove_dir_all(&server.dir).ok();
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn a_client_process_killed_mid_stream_does_not_disturb_the_loop() {
    let server = Server::start("killclient", &[]);
    let observer = Client::connect(&server);
    // The client is a separate process: `selfmotion probe` publishing at 1 kHz for a minute.
    let mut client = Command::new(env!("CARGO_BIN_EXE_selfmotion"))
        .args(["probe", "--seconds", "60", "--client-id", "77", "--config"])
        .arg(server.dir.join("config.toml"))
        .stdout(Stdio::null())
        .spawn()
        .unwrap();
    // Wait until the server follows the client, then kill it without a goodbye.
    let deadline = Instant::now() + Duration::from_secs(20);
    loop {
        std::thread::sleep(Duration::from_millis(50));
        if observer
            .drain()
            .iter()
            .any(|s| s.mode == 1 && s.clients_seen >= 1)
        {
            break;
        }
        assert!(
            Instant::now() < deadline,
            "the client process never engaged the arm"
        );
    }
    client.kill().unwrap(); // SIGKILL mid-stream
    client.wait().unwrap();
    // The loop keeps running, and holds once the dead client's input times out.
    let mut states = Vec::new();
    drain_until(&observer, &mut states, |s| {
        s.len() > 200
            && s.last()
                .is_some_and(|l| l.status == StatusCode::InputTimeout as u32)
    });
    assert!(
        states.len() > 200,
        "the loop kept running: {} states",
        states.len()
    );
    let last = states.last().unwrap();
    assert_eq!(
        last.status,
        StatusCode::InputTimeout as u32,
        "holds after the client died"
    );
    assert_eq!(last.mode, 0);
    assert_eq!(last.overruns, 0);
    assert_inside_limits(&states);
    let (status, _, stderr) = server.stop();
    assert!(status.success(), "{stderr}");
}

#[test]
fn probe_reports_acknowledged_inputs_and_latency() {
    let server = Server::start("probe", &[]);
    let out = Command::new(env!("CARGO_BIN_EXE_selfmotion"))
        .args(["probe", "--seconds", "1", "--config"])
        .arg(server.dir.join("config.toml"))
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(text.contains("server acknowledged up to #"), "{text}");
    server.stop();
}

#[test]
fn probe_without_a_server_says_so() {
    let dir = std::env::temp_dir().join(format!("selfmotion-noserver-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let config = dir.join("config.toml");
    std::fs::write(
        &config,
        format!(
            "[services]\ninput = \"nosuch-{0}/input\"\nstate = \"nosuch-{0}/state\"\n",
            std::process::id()
        ),
    )
    .unwrap();
    let out = Command::new(env!("CARGO_BIN_EXE_selfmotion"))
        .args(["probe", "--seconds", "0.2", "--config"])
        .arg(&config)
        .output()
        .unwrap();
    assert!(!out.status.success());
    assert!(
        String::from_utf8_lossy(&out.stderr).contains("no selfmotion server"),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn external_backend_drives_a_robot_in_another_process_and_holds_when_it_dies() {
    let server = Server::start("external", &["--backend", "external"]);
    let mut robot = Command::new(env!("CARGO_BIN_EXE_selfmotion"))
        .args([
            "robot-sim",
            "--backend",
            "kinematic",
            "--duration",
            "60",
            "--config",
        ])
        .arg(server.dir.join("config.toml"))
        .stdout(Stdio::null())
        .spawn()
        .unwrap();
    let client = Client::connect(&server);
    // Move the flange 5 cm towards the robot (the scenario's start pose is far forward): the
    // measured joints, from the robot process, follow the command.
    let mut seq = 0;
    let mut followed = None;
    let mut seen = None;
    let deadline = Instant::now() + Duration::from_secs(20);
    while Instant::now() < deadline {
        seq += 1;
        // Clutch once the robot is connected and the server is ready for a fresh clutch.
        let ready = seen.is_some_and(|s: RobotStateMsg| {
            ![
                StatusCode::BackendFault,
                StatusCode::Resynced,
                StatusCode::ReclutchRequired,
                StatusCode::NoInput,
            ]
            .map(|c| c as u32)
            .contains(&s.status)
        });
        let trigger = if ready { 1.0 } else { 0.0 };
        client.send(msg(seq, hand(0.3 - (seq as f64 * 1e-4).min(0.05), trigger)));
        std::thread::sleep(Duration::from_millis(1));
        let states = client.drain();
        seen = states.last().copied().or(seen);
        if let Some(s) = states.into_iter().rev().find(|s| s.mode == 1) {
            let moved = (0..7)
                .map(|i| (s.q_cmd[i] - s.q[i]).abs())
                .fold(0.0, f64::max)
                < 0.01
                && seq > 600
                && s.status == StatusCode::Ok as u32;
            if moved {
                followed = Some(s);
                break;
            }
        }
    }
    let s = followed.unwrap_or_else(|| {
        let last = seen;
        panic!(
            "the external robot did not follow: last (mode, status, max |q − q_cmd|) = {:?}",
            last.map(|s| (
                s.mode,
                s.status,
                (0..7)
                    .map(|i| (s.q_cmd[i] - s.q[i]).abs())
                    .fold(0.0, f64::max)
            ))
        )
    });
    assert!(
        s.q.iter()
            .zip(&s.q_cmd)
            .take(7)
            .all(|(a, b)| (a - b).abs() < 0.01)
    );
    // The robot process dies: after the external timeout the server holds with `backend_fault`.
    robot.kill().unwrap();
    robot.wait().unwrap();
    for _ in 0..300 {
        seq += 1;
        client.send(msg(seq, hand(0.25, 1.0)));
        std::thread::sleep(Duration::from_millis(1));
    }
    let states = client.drain();
    let last = states.last().unwrap();
    assert_eq!(last.status, StatusCode::BackendFault as u32);
    assert_eq!(last.mode, 0);
    assert_inside_limits(&states);

    // The robot comes back at another pose (moved by hand while its driver was down): the server
    // re-syncs to it and does not drive it back, although the operator still holds the clutch.
    let chain = Chain::iiwa7();
    let mut q_deg: Vec<f64> = selfmotion_server::config::ServerConfig::default()
        .q_start(&chain)
        .unwrap()
        .iter()
        .map(|q| q.to_degrees())
        .collect();
    q_deg[0] += 15.0;
    let moved_config = server.dir.join("moved.toml");
    let base = std::fs::read_to_string(server.dir.join("config.toml")).unwrap();
    std::fs::write(
        &moved_config,
        format!("{base}[robot]\nq_start_deg = {q_deg:?}\n"),
    )
    .unwrap();
    let mut robot = Command::new(env!("CARGO_BIN_EXE_selfmotion"))
        .args([
            "robot-sim",
            "--backend",
            "kinematic",
            "--duration",
            "60",
            "--config",
        ])
        .arg(&moved_config)
        .stdout(Stdio::null())
        .spawn()
        .unwrap();
    let mut after = Vec::new();
    let deadline = Instant::now() + Duration::from_secs(10);
    while Instant::now() < deadline
        && !after
            .iter()
            .any(|s: &RobotStateMsg| s.status == StatusCode::ReclutchRequired as u32)
    {
        seq += 1;
        client.send(msg(seq, hand(0.25, 1.0)));
        std::thread::sleep(Duration::from_millis(1));
        after.extend(client.drain());
    }
    for _ in 0..300 {
        seq += 1;
        client.send(msg(seq, hand(0.25, 1.0)));
        std::thread::sleep(Duration::from_millis(1));
        after.extend(client.drain());
    }
    robot.kill().unwrap();
    robot.wait().unwrap();
    assert!(
        after
            .iter()
            .any(|s| s.status == StatusCode::Resynced as u32),
        "the server re-synced to the robot that came back"
    );
    let last = after.last().unwrap();
    assert_eq!(last.status, StatusCode::ReclutchRequired as u32);
    let a1 = q_deg[0].to_radians();
    assert!(
        (last.q_cmd[0] - a1).abs() < 0.005 && (last.q[0] - a1).abs() < 0.005,
        "command {} and robot {} stay where the robot came back ({a1})",
        last.q_cmd[0],
        last.q[0]
    );
    let (status, _, stderr) = server.stop();
    assert!(status.success(), "{stderr}");
}

const SIGCONT: i32 = 18;
const SIGSTOP: i32 = 19;

#[test]
fn stray_signals_do_not_stop_serve_and_only_sigterm_does() {
    let server = Server::start("signals", &[]);
    let pid = server.pid();
    // SIGHUP 1, SIGUSR1 10, SIGUSR2 12, SIGALRM 14, SIGCONT 18, SIGTSTP 20, SIGURG 23, SIGPROF 27.
    for sig in [10, 12, 1, 14, 18, 20, 23, 27] {
        unsafe { libc_kill(pid, sig) };
        std::thread::sleep(Duration::from_millis(100));
    }
    let client = Client::connect(&server);
    client.drain();
    let mut states = Vec::new();
    assert!(
        drain_until(&client, &mut states, |s| !s.is_empty()),
        "the loop still publishes after the stray signals"
    );
    let (status, stdout, stderr) = server.stop();
    assert!(status.success(), "{stderr}");
    assert!(stdout.contains("stopped after"), "{stdout}");
}

#[test]
fn robot_sim_ignores_stray_signals_and_stops_on_sigterm() {
    let prefix = format!("selfmotion-test-{}-robotsig", std::process::id());
    let dir = std::env::temp_dir().join(&prefix);
    std::fs::create_dir_all(&dir).unwrap();
    let config = dir.join("config.toml");
    std::fs::write(
        &config,
        format!("[services]\njoint_command = \"{prefix}/cmd\"\njoint_state = \"{prefix}/js\"\n"),
    )
    .unwrap();
    let child = Command::new(env!("CARGO_BIN_EXE_selfmotion"))
        .args(["robot-sim", "--backend", "kinematic", "--config"])
        .arg(&config)
        .stdout(Stdio::piped())
        .spawn()
        .unwrap();
    std::thread::sleep(Duration::from_millis(300));
    let pid = child.id() as i32;
    for sig in [10, 1, 18, 20, 23, 27] {
        unsafe { libc_kill(pid, sig) };
        std::thread::sleep(Duration::from_millis(50));
    }
    unsafe { libc_kill(pid, 15) };
    let out = child.wait_with_output().unwrap();
    assert!(out.status.success());
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(text.contains("robot-sim stopped after"), "{text}");
    let periods: u64 = text
        .split("stopped after ")
        .nth(1)
        .and_then(|t| t.split_whitespace().next())
        .and_then(|n| n.parse().ok())
        .unwrap();
    assert!(
        periods > 400,
        "it ran through the signals ({periods} periods)"
    );
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn a_full_disk_is_reported_and_the_loop_and_the_stop_summary_go_on() {
    // A 256 KiB tmpfs: the recording starts, then the disk is full (ENOSPC) within seconds.
    let disk = std::env::temp_dir().join(format!("selfmotion-full-{}", std::process::id()));
    std::fs::create_dir_all(&disk).unwrap();
    let mounted = Command::new("mount")
        .args(["-t", "tmpfs", "-o", "size=256k", "tmpfs"])
        .arg(&disk)
        .status()
        .is_ok_and(|s| s.success());
    if !mounted {
        // Mounting needs root (CI runs as root and always runs this test).
        eprintln!("skipped: cannot mount a small tmpfs here (not root)");
        return;
    }
    let record = disk.join("full.mcap");
    let server = Server::start("diskfull", &["--record", record.to_str().unwrap()]);
    let client = Client::connect(&server);
    let deadline = Instant::now() + Duration::from_secs(30);
    let mut states = Vec::new();
    while Instant::now() < deadline
        && !states
            .iter()
            .any(|s: &RobotStateMsg| s.flags & RobotStateMsg::RECORDING_FAILED != 0)
    {
        std::thread::sleep(Duration::from_millis(200));
        states.extend(client.drain());
    }
    assert!(
        states
            .iter()
            .any(|s| s.flags & RobotStateMsg::RECORDING_FAILED != 0),
        "the state carries the recording failure"
    );
    // Control goes on: states keep coming.
    client.drain();
    let mut more = Vec::new();
    assert!(drain_until(&client, &mut more, |s| !s.is_empty()));
    let (status, stdout, stderr) = server.stop();
    let _ = Command::new("umount").arg(&disk).status();
    assert_eq!(
        status.code(),
        Some(3),
        "exit code 3: stopped, recording failed"
    );
    assert!(
        stdout.contains("stopped after"),
        "the stop summary is printed: {stdout}"
    );
    assert!(stdout.contains("recording=FAILED"), "{stdout}");
    assert!(
        stderr.contains(record.to_str().unwrap()) && stderr.contains("No space left"),
        "file and cause on stderr: {stderr}"
    );
    std::fs::remove_dir_all(&disk).ok();
}

#[test]
fn probe_fails_naming_the_status_when_another_client_owns_control() {
    let server = Server::start("probeowner", &[]);
    let client = Client::connect(&server);
    let owner = std::thread::spawn({
        let prefix = server.prefix.clone();
        move || {
            // Keep control as client 99 for 2 s.
            let node = NodeBuilder::new().create::<ipc::Service>().unwrap();
            let input = node
                .service_builder(&format!("{prefix}/input").as_str().try_into().unwrap())
                .publish_subscribe::<OperatorInputMsg>()
                .open()
                .unwrap()
                .publisher_builder()
                .create()
                .unwrap();
            for seq in 1..2000u64 {
                let mut m = msg(seq, hand(0.3, 0.0));
                m.client_id = 99;
                input
                    .loan_uninit()
                    .unwrap()
                    .write_payload(m)
                    .send()
                    .unwrap();
                std::thread::sleep(Duration::from_millis(1));
            }
        }
    });
    std::thread::sleep(Duration::from_millis(200));
    let out = Command::new(env!("CARGO_BIN_EXE_selfmotion"))
        .args(["probe", "--seconds", "0.5", "--config"])
        .arg(server.dir.join("config.toml"))
        .output()
        .unwrap();
    assert!(!out.status.success(), "a refused probe fails");
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(stderr.contains("not_owner"), "{stderr}");
    owner.join().unwrap();
    assert!(
        client
            .drain()
            .iter()
            .any(|s| s.has_owner == 1 && s.owner == 99)
    );
    server.stop();
}

/// The robot's side of `--backend external`, in this process: every millisecond it takes the
/// newest joint command (as a 1 kHz robot does) and reports it back as the measured state.
/// Commands as the robot received them: arrival time and joint positions.
type Samples = std::sync::Arc<std::sync::Mutex<Vec<(Instant, [f64; 8])>>>;

struct RobotPeer {
    samples: Samples,
    stop: std::sync::Arc<std::sync::atomic::AtomicBool>,
    thread: Option<std::thread::JoinHandle<()>>,
}

impl RobotPeer {
    fn start(server: &Server) -> RobotPeer {
        let names = selfmotion_server::config::ServiceNames {
            joint_command: server.service("cmd"),
            joint_state: server.service("js"),
            ..Default::default()
        };
        let samples = std::sync::Arc::new(std::sync::Mutex::new(Vec::new()));
        let stop = std::sync::Arc::new(std::sync::atomic::AtomicBool::new(false));
        let thread = std::thread::spawn({
            let samples = samples.clone();
            let stop = stop.clone();
            move || {
                let node = NodeBuilder::new().create::<ipc::Service>().unwrap();
                let ports =
                    selfmotion_server::ipc::services::RobotPorts::open(&node, &names).unwrap();
                let chain = Chain::iiwa7();
                let q0 = selfmotion_server::config::ServerConfig::default()
                    .q_start(&chain)
                    .unwrap();
                let mut q = [0.0; 8];
                q[..7].copy_from_slice(&q0);
                let start = Instant::now();
                let mut next = start;
                while !stop.load(std::sync::atomic::Ordering::Relaxed) {
                    let mut newest = None;
                    while let Ok(Some(c)) = ports.command.receive() {
                        newest = Some(c.payload().q);
                    }
                    if let Some(c) = newest {
                        q = c;
                        samples.lock().unwrap().push((Instant::now(), c));
                    }
                    let state = selfmotion_server::wire::MeasuredStateMsg {
                        t: start.elapsed().as_secs_f64(),
                        dof: 7,
                        collision: 0,
                        q,
                        qd: [0.0; 8],
                        setpoint: [0.0; 8],
                        has_setpoint: 0,
                        compliant: 0,
                    };
                    let _ = ports
                        .state
                        .loan_uninit()
                        .map(|s| s.write_payload(state).send());
                    next += Duration::from_millis(1);
                    std::thread::sleep(next.saturating_duration_since(Instant::now()));
                }
            }
        });
        RobotPeer {
            samples,
            stop,
            thread: Some(thread),
        }
    }

    fn finish(mut self) -> Vec<(Instant, [f64; 8])> {
        self.stop.store(true, std::sync::atomic::Ordering::Relaxed);
        self.thread.take().unwrap().join().unwrap();
        std::mem::take(&mut *self.samples.lock().unwrap())
    }
}

#[test]
fn after_sigstop_and_sigcont_the_robot_gets_no_catch_up_burst_and_the_arm_holds() {
    let server = Server::start("sigstop", &["--backend", "external"]);
    let robot = RobotPeer::start(&server);
    let client = Client::connect(&server);
    let pid = server.pid();
    let mut seq = 0u64;
    let mut seen: Option<RobotStateMsg> = None;
    let mut statuses = Vec::new();
    let start = Instant::now();
    let mut stopped = false;
    while start.elapsed() < Duration::from_secs(6) {
        seq += 1;
        let ready = seen.is_some_and(|s| {
            ![
                StatusCode::BackendFault,
                StatusCode::Resynced,
                StatusCode::ReclutchRequired,
                StatusCode::NoInput,
                StatusCode::LoopStalled,
            ]
            .map(|c| c as u32)
            .contains(&s.status)
        });
        // The hand sweeps 10 cm back and forth at 0.1 m/s.
        let phase = start.elapsed().as_secs_f64();
        let x = 0.3 - 0.05 * (1.0 - (phase * 2.0).cos());
        client.send(msg(seq, hand(x, if ready { 1.0 } else { 0.0 })));
        std::thread::sleep(Duration::from_millis(1));
        for s in client.drain() {
            statuses.push(s.status);
            seen = Some(s);
        }
        if !stopped && start.elapsed() > Duration::from_secs(2) {
            stopped = true;
            unsafe { libc_kill(pid, SIGSTOP) };
            std::thread::sleep(Duration::from_secs(2));
            unsafe { libc_kill(pid, SIGCONT) };
        }
    }
    let samples = robot.finish();
    let (status, stdout, stderr) = server.stop();
    assert!(status.success(), "serve survives SIGSTOP/SIGCONT: {stderr}");
    assert!(
        statuses.contains(&(StatusCode::Ok as u32)),
        "the arm moved before the stop"
    );
    assert!(
        statuses.contains(&(StatusCode::LoopStalled as u32)),
        "the stall is reported: {stdout}"
    );
    // On the robot's wall clock no joint moves faster than its limit, up to the sampling: in a
    // robot period the server may have sent two commands (each at most one period's motion), so
    // the bound is 2× plus jitter; the burst this guards against was 99×.
    let chain = Chain::iiwa7();
    let mut worst: f64 = 0.0;
    for w in samples.windows(2) {
        let gap = (w[1].0 - w[0].0).as_secs_f64().max(1e-3);
        for i in 0..7 {
            let speed = (w[1].1[i] - w[0].1[i]).abs() / gap;
            worst = worst.max(speed / chain.joints()[i].limits.velocity);
        }
    }
    assert!(
        worst <= 3.0,
        "a joint moved at {worst:.1}× its velocity limit on the wall clock"
    );
}
