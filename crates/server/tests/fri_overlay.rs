//! `selfmotion fri-sim` hosting an overlay client written the way KUKA's SDK examples behave
//! (from `../shared/robot/fri.md` §4 and §8, not from SDK code): the client `connect()`s to the
//! robot's host on its own port number, answers every non-IDLE message, echoes the IPO in
//! COMMANDING_WAIT, commands IPO + a sine on A4 in COMMANDING_ACTIVE (the IPO being the hold pose
//! of a `positionHold` overlay) and exits when the session goes IDLE. The simulator must keep
//! the IPO at the hold pose, so the offset never integrates and no command is refused.
#![cfg(feature = "fri")]

use std::net::{SocketAddr, UdpSocket};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

use selfmotion_server::robot::fri::proto::{
    FriCommandMessage, FriMonitoringMessage, FriSessionState, JointValues, MessageCommandData,
    MessageHeader,
};
use selfmotion_server::robot::fri::{
    COMMAND_ID, Framing, decode_monitoring, encode_command, joints,
};

/// The sine on A4: amplitude, rad, and frequency, Hz.
const AMPLITUDE: f64 = 0.04;
const FREQUENCY: f64 = 0.25;

/// What the overlay client saw over one session.
#[derive(Debug, Default)]
struct Seen {
    /// The session state of the first message.
    first_state: Option<FriSessionState>,
    /// Monitoring messages read and replies sent.
    messages: u64,
    replies: u64,
    /// COMMANDING_ACTIVE messages; the largest change of the IPO within one ACTIVE stretch, rad.
    active: u64,
    ipo_drift: f64,
    /// The largest |measured A4 − the hold pose's A4| while ACTIVE, rad.
    a4_excursion: f64,
    /// 1.x monitoring messages without `commanded_joint_position`.
    without_commanded: u64,
    /// Whether the client ended because the session went IDLE.
    ended_on_idle: bool,
}

/// Runs the overlay client on `local`, connected to the controller at `robot`.
fn overlay_client(local: SocketAddr, robot: SocketAddr, framing: Framing) -> Seen {
    let socket = UdpSocket::bind(local).unwrap();
    socket.connect(robot).unwrap();
    socket
        .set_read_timeout(Some(Duration::from_secs(10)))
        .unwrap();
    let mut seen = Seen::default();
    let mut rx = [0u8; 2048];
    let mut tx = [0u8; 2048];
    let mut monitor = FriMonitoringMessage::default();
    let mut counter = 0u32;
    // The hold pose of the current ACTIVE stretch and when the stretch began.
    let mut hold: Option<(Vec<f64>, Instant)> = None;
    let until = Instant::now() + Duration::from_secs(120);
    while Instant::now() < until {
        let n = socket.recv(&mut rx).expect("the controller keeps sending");
        decode_monitoring(&rx[..n], framing, &mut monitor).unwrap();
        seen.messages += 1;
        let state =
            FriSessionState::try_from(monitor.connection_info.unwrap().session_state).unwrap();
        seen.first_state.get_or_insert(state);
        if state == FriSessionState::Idle {
            seen.ended_on_idle = true;
            return seen;
        }
        let data = monitor.monitor_data.as_ref();
        let measured = data.and_then(|d| joints(&d.measured_joint_position));
        let commanded = data.and_then(|d| joints(&d.commanded_joint_position));
        let ipo = monitor
            .ipo_data
            .as_ref()
            .and_then(|i| joints(&i.joint_position));
        if framing == Framing::Bare && commanded.is_none() {
            seen.without_commanded += 1;
        }
        let joint_command: Option<Vec<f64>> = match state {
            FriSessionState::CommandingWait => {
                hold = None;
                ipo.map(<[f64]>::to_vec)
            }
            FriSessionState::CommandingActive => {
                let ipo = ipo.expect("the IPO while commanding").to_vec();
                seen.active += 1;
                let (pose, since) = hold.get_or_insert_with(|| (ipo.clone(), Instant::now()));
                let drift = ipo
                    .iter()
                    .zip(pose.iter())
                    .map(|(a, b)| (a - b).abs())
                    .fold(0.0, f64::max);
                seen.ipo_drift = seen.ipo_drift.max(drift);
                if let Some(q) = measured {
                    seen.a4_excursion = seen.a4_excursion.max((q[3] - pose[3]).abs());
                }
                let t = since.elapsed().as_secs_f64();
                let mut q = ipo;
                q[3] += AMPLITUDE * (std::f64::consts::TAU * FREQUENCY * t).sin();
                Some(q)
            }
            // Monitoring: 1.x clients echo the commanded joints, 2.x send the header.
            _ => {
                hold = None;
                commanded
                    .filter(|_| framing == Framing::Bare)
                    .map(<[f64]>::to_vec)
            }
        };
        let reply = FriCommandMessage {
            header: MessageHeader {
                message_identifier: COMMAND_ID,
                sequence_counter: counter,
                reflected_sequence_counter: monitor.header.sequence_counter,
            },
            command_data: joint_command.map(|value| MessageCommandData {
                joint_position: Some(JointValues { value }),
                ..Default::default()
            }),
        };
        // Post-increment: the first reply carries 0.
        counter = counter.wrapping_add(1);
        let n = encode_command(&reply, framing, &mut tx).unwrap();
        socket.send(&tx[..n]).unwrap();
        seen.replies += 1;
    }
    panic!("the session never went IDLE: {seen:?}");
}

/// One run of the simulator on 127.0.0.2 and the overlay client on 127.0.0.1, both on port
/// `port` as a cabinet and an SDK client are; the simulator's summary.
fn run(version: &str, framing: Framing) -> (Seen, String) {
    let port = UdpSocket::bind("127.0.0.1:0")
        .unwrap()
        .local_addr()
        .unwrap()
        .port();
    let robot = SocketAddr::from(([127, 0, 0, 2], port));
    let local = SocketAddr::from(([127, 0, 0, 1], port));
    // The client is listening before the controller sends its first message.
    let client = std::thread::spawn(move || overlay_client(local, robot, framing));
    std::thread::sleep(Duration::from_millis(200));
    let sim = Command::new(env!("CARGO_BIN_EXE_selfmotion"))
        .args([
            "fri-sim",
            "--host",
            "127.0.0.2",
            "--port",
            &port.to_string(),
        ])
        .args(["--client", &local.to_string(), "--version", version])
        // The session closes after 6 s; only the overlay is judged, not this machine's
        // scheduling: a reply counts as late after 20 ms.
        .args([
            "--close-after",
            "6",
            "--duration",
            "7",
            "--late-after-ms",
            "20",
        ])
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let seen = client.join().unwrap();
    let out = sim.wait_with_output().unwrap();
    let summary = format!(
        "{}{}",
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    );
    (seen, summary)
}

fn check(version: &str, framing: Framing) {
    let (seen, summary) = run(version, framing);
    assert_eq!(
        seen.first_state,
        Some(FriSessionState::MonitoringWait),
        "a session starts in MONITORING_WAIT ({summary})"
    );
    assert!(seen.ended_on_idle, "{summary}");
    assert!(
        seen.active > 1000,
        "commanded for a second at least: {seen:?} ({summary})"
    );
    assert!(
        seen.ipo_drift < 1e-12,
        "the IPO stays at the hold pose while commanding: {seen:?}"
    );
    assert!(
        seen.a4_excursion > AMPLITUDE / 2.0 && seen.a4_excursion <= AMPLITUDE + 1e-3,
        "A4 swings around the hold pose and does not walk away: {seen:?}"
    );
    assert!(summary.contains("0 commands rejected"), "{summary}");
    assert!(summary.contains("first answered #0"), "{summary}");
    assert!(!summary.contains(" 0 activations"), "{summary}");
    if framing == Framing::Bare {
        assert_eq!(
            seen.without_commanded, 0,
            "1.x monitoring carries the commanded joints"
        );
    }
}

#[test]
fn an_sdk_style_overlay_client_swings_a4_around_the_hold_pose_over_fri_2_7() {
    check("2.7", Framing::Framed);
}

#[test]
fn an_sdk_style_overlay_client_swings_a4_around_the_hold_pose_over_fri_1() {
    check("1", Framing::Bare);
}
