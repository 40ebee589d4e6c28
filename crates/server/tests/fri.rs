//! `serve --backend fri` against `selfmotion fri-sim`, both real binaries over loopback UDP:
//! start-up to commanding, a teleoperated motion tracked within 2 mrad, heavy packet loss holds
//! the arm (and the simulated controller never sees a command it would reject).
#![cfg(feature = "fri")]

use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

use selfmotion_kinematics::Chain;
use selfmotion_server::config::ServerConfig;
use selfmotion_server::ipc::Client;
use selfmotion_server::{Hand, StatusCode};

/// One FRI pair at a time (ports and timing).
static SERIAL: std::sync::Mutex<()> = std::sync::Mutex::new(());

struct Pair {
    serve: Child,
    sim: Child,
    /// The simulated controller's own port (it sends from there, as a cabinet does).
    sim_port: u16,
    config: ServerConfig,
    dir: std::path::PathBuf,
    path: std::path::PathBuf,
    _serial: std::sync::MutexGuard<'static, ()>,
}

fn free_udp_port() -> u16 {
    std::net::UdpSocket::bind("127.0.0.1:0")
        .unwrap()
        .local_addr()
        .unwrap()
        .port()
}

impl Pair {
    fn start(tag: &str, sim_args: &[&str]) -> Pair {
        let guard = SERIAL.lock().unwrap_or_else(|e| e.into_inner());
        let prefix = format!("selfmotion-fri-{}-{tag}", std::process::id());
        let dir = std::env::temp_dir().join(&prefix);
        std::fs::create_dir_all(&dir).unwrap();
        let port = free_udp_port();
        let sim_port = free_udp_port();
        let text = format!(
            "backend = \"fri\"\n[loop]\nrealtime_priority = 0\nlock_memory = false\noverrun_budget_us = 20000.0\n\
             [fri]\nbind = \"127.0.0.1:{port}\"\nrobot_address = \"127.0.0.1\"\n\
             [services]\ninput = \"{p}/input\"\nstate = \"{p}/state\"\nfeedback = \"{p}/feedback\"\n\
             joint_command = \"{p}/cmd\"\njoint_state = \"{p}/js\"\nevent = \"{p}/event\"\n",
            p = prefix
        );
        let path = dir.join("config.toml");
        std::fs::write(&path, &text).unwrap();
        let serve = Command::new(env!("CARGO_BIN_EXE_selfmotion"))
            .args(["serve", "--config"])
            .arg(&path)
            .stdout(Stdio::null())
            .stderr(Stdio::null())
            .spawn()
            .unwrap();
        let sim = Command::new(env!("CARGO_BIN_EXE_selfmotion"))
            .args(["fri-sim", "--port", &sim_port.to_string(), "--config"])
            .arg(&path)
            .args(sim_args)
            .stdout(Stdio::piped())
            .stderr(Stdio::piped())
            .spawn()
            .unwrap();
        Pair {
            serve,
            sim,
            sim_port,
            config: ServerConfig::from_toml(&text).unwrap(),
            dir,
            path,
            _serial: guard,
        }
    }

    /// An operator client of the pair's server.
    fn client(&self) -> Client {
        Client::connect(
            &self.config.services,
            Duration::from_secs(10),
            Chain::iiwa7(),
        )
        .unwrap()
    }

    /// Kills the simulated controller and starts a new one (a controller restart).
    fn restart_sim(&mut self, sim_args: &[&str]) {
        let _ = self.sim.kill();
        let _ = self.sim.wait();
        self.sim = Command::new(env!("CARGO_BIN_EXE_selfmotion"))
            .args(["fri-sim", "--port", &self.sim_port.to_string(), "--config"])
            .arg(&self.path)
            .args(sim_args)
            .stdout(Stdio::piped())
            .stderr(Stdio::piped())
            .spawn()
            .unwrap();
    }

    /// Stops both; the simulator's summary line.
    fn stop(mut self) -> String {
        unsafe { kill(self.sim.id() as i32, 15) };
        unsafe { kill(self.serve.id() as i32, 15) };
        let out = std::mem::replace(&mut self.sim, Command::new("true").spawn().unwrap())
            .wait_with_output()
            .unwrap();
        let _ = self.serve.wait();
        std::fs::remove_dir_all(&self.dir).ok();
        format!(
            "{}{}",
            String::from_utf8_lossy(&out.stdout),
            String::from_utf8_lossy(&out.stderr)
        )
    }
}

impl Drop for Pair {
    fn drop(&mut self) {
        let _ = self.sim.kill();
        let _ = self.serve.kill();
        let _ = self.sim.wait();
        let _ = self.serve.wait();
    }
}

unsafe extern "C" {
    fn kill(pid: i32, sig: i32) -> i32;
}

/// What [`teleoperate`] saw.
struct Motion {
    /// The worst |q − q_cmd| while in end-effector mode, rad.
    worst: f64,
    /// How far the flange moved from where the first clutch found it, m.
    moved: f64,
    /// How often the session degraded mid-motion (the operator let go and clutched again).
    interruptions: u32,
}

/// The 1, 5 and 15 minute load averages, for a verdict that depends on the machine.
fn load_average() -> String {
    std::fs::read_to_string("/proc/loadavg").unwrap_or_default()
}

/// Moves the flange `dz` up by a clutched hand motion (the hand rises at `dz` per second), and
/// carries on until the flange is within 1 mm of its target: if the session degrades mid-motion
/// (the simulated controller judges quality from reply timing, and this machine is shared), the
/// operator lets go and clutches again for the rest of the way. No wall-clock window decides the
/// verdict: the deadline (120 s) is only there so a broken link fails instead of hanging.
fn teleoperate(client: &mut Client, dz: f64) -> Motion {
    let deadline = Instant::now() + Duration::from_secs(120);
    let hold = [
        StatusCode::BackendFault,
        StatusCode::Resynced,
        StatusCode::ReclutchRequired,
        StatusCode::NoInput,
    ];
    let mut motion = Motion {
        worst: 0.0,
        moved: 0.0,
        interruptions: 0,
    };
    let mut origin = None;
    // The clutch in progress: when it engaged and the flange height it should bring.
    let mut pressed: Option<(Instant, f64)> = None;
    let mut settled_since: Option<Instant> = None;
    while Instant::now() < deadline {
        let s = client.state().unwrap();
        let flange = s.flange.translation.vector;
        let start = *origin.get_or_insert(flange);
        motion.moved = (flange - start).norm();
        let target_z = start.z + dz;
        let ready = !hold.contains(&s.status.code);
        match pressed {
            None if ready => pressed = Some((Instant::now(), target_z - flange.z)),
            Some(_) if hold.contains(&s.status.code) => {
                // Interrupted: let go (the hand returns to the start height) and clutch again.
                motion.interruptions += 1;
                pressed = None;
                settled_since = None;
                for _ in 0..50 {
                    client
                        .send(
                            Some(Hand::at([0.3, -0.2, 1.0], [0.0, 0.0, 0.0, 1.0], 0.0)),
                            None,
                            None,
                        )
                        .unwrap();
                    std::thread::sleep(Duration::from_millis(2));
                }
                continue;
            }
            _ => {}
        }
        let (trigger, z) = match pressed {
            Some((t, rest)) => {
                let rise = (dz.abs() * t.elapsed().as_secs_f64()).min(rest.abs());
                (1.0, 1.0 + rise.copysign(rest))
            }
            None => (0.0, 1.0),
        };
        client
            .send(
                Some(Hand::at([0.3, -0.2, z], [0.0, 0.0, 0.0, 1.0], trigger)),
                None,
                None,
            )
            .unwrap();
        if pressed.is_some() && s.mode == selfmotion_server::Mode::EndEffector {
            for i in 0..7 {
                motion.worst = motion.worst.max((s.q[i] - s.q_cmd[i]).abs());
            }
            // Done once the flange has stayed within 1 mm of the target for 0.2 s.
            if (flange.z - target_z).abs() < 1e-3 {
                let since = *settled_since.get_or_insert_with(Instant::now);
                if since.elapsed() > Duration::from_millis(200) {
                    return motion;
                }
            } else {
                settled_since = None;
            }
        }
        std::thread::sleep(Duration::from_millis(2));
    }
    panic!(
        "the flange never reached its target: moved {} m of {dz} after {} interruptions \
         (load average {})",
        motion.moved,
        motion.interruptions,
        load_average()
    );
}

fn run_motion(framing: &str, period: &str) {
    let pair = Pair::start(
        &format!("motion-{framing}-{period}"),
        &["--version", framing, "--period-ms", period],
    );
    let mut client = pair.client();
    let motion = teleoperate(&mut client, 0.05);
    // The robot's own report reaches the state: commanding, quality GOOD or better.
    let raw = *client.latest_state().unwrap();
    assert_eq!(raw.has_robot_report, 1);
    assert_eq!(raw.robot_session, 4, "COMMANDING_ACTIVE");
    assert!(raw.robot_quality >= 2, "quality {}", raw.robot_quality);
    assert_eq!((raw.robot_safety, raw.robot_drives_active), (0, 1));
    let summary = pair.stop();
    assert!(
        (motion.moved - 0.05).abs() < 0.002,
        "{framing} at {period} ms: the flange moved {} m ({summary})",
        motion.moved
    );
    // The measured joints are one robot period behind the command at most.
    let bound = 0.002 + 3.2 * 0.001 * period.parse::<f64>().unwrap();
    assert!(
        motion.worst < bound,
        "{framing} at {period} ms: tracking {} rad ({} interruptions, load average {})",
        motion.worst,
        motion.interruptions,
        load_average()
    );
    assert!(summary.contains("0 commands rejected"), "{summary}");
}

#[test]
fn a_teleoperated_motion_reaches_the_robot_over_fri_2_7_at_1_ms() {
    run_motion("2.7", "1");
}

#[test]
fn a_teleoperated_motion_reaches_the_robot_over_fri_1_at_5_ms() {
    run_motion("1", "5");
}

#[test]
fn a_teleoperated_motion_reaches_the_robot_over_fri_2_7_at_5_ms() {
    run_motion("2.7", "5");
}

#[test]
fn a_teleoperated_motion_reaches_the_robot_over_fri_1_at_1_ms() {
    run_motion("1", "1");
}

#[test]
fn heavy_packet_loss_drops_the_quality_and_the_arm_holds() {
    let pair = Pair::start("loss", &["--loss", "0.5"]);
    let mut client = pair.client();
    let until = Instant::now() + Duration::from_secs(2);
    let mut statuses = Vec::new();
    while Instant::now() < until {
        client
            .send(
                Some(Hand::at([0.3, -0.2, 1.0], [0.0, 0.0, 0.0, 1.0], 1.0)),
                None,
                None,
            )
            .unwrap();
        if let Ok(s) = client.state() {
            statuses.push((s.status.code, s.mode));
        }
        std::thread::sleep(Duration::from_millis(5));
    }
    let summary = pair.stop();
    assert!(!statuses.is_empty());
    assert!(
        statuses
            .iter()
            .all(|(_, m)| *m == selfmotion_server::Mode::Hold),
        "the arm never moves at 50 % loss"
    );
    assert!(
        statuses.iter().any(|(c, _)| *c == StatusCode::BackendFault),
        "{statuses:?}"
    );
    assert!(summary.contains("0 activations"), "{summary}");
}

/// Sends the right hand at `position` with `trigger` and returns the newest state's status and mode.
fn send(
    client: &mut Client,
    position: [f64; 3],
    trigger: f64,
) -> (StatusCode, selfmotion_server::Mode) {
    client
        .send(
            Some(Hand::at(position, [0.0, 0.0, 0.0, 1.0], trigger)),
            None,
            None,
        )
        .unwrap();
    let s = client.state().unwrap();
    (s.status.code, s.mode)
}

/// Keeps the clutch pressed until `done` holds for the states seen so far (at most a minute: the
/// deadline only turns a broken link into a failure); every state's status and mode.
fn hold_clutch_until(
    client: &mut Client,
    done: impl Fn(&[(StatusCode, selfmotion_server::Mode)]) -> bool,
) -> Vec<(StatusCode, selfmotion_server::Mode)> {
    let mut seen = Vec::new();
    let until = Instant::now() + Duration::from_secs(60);
    while !done(&seen) && Instant::now() < until {
        seen.push(send(client, [0.3, -0.2, 1.0], 1.0));
        std::thread::sleep(Duration::from_millis(2));
    }
    seen
}

/// Whether the arm held with a backend fault, and after it a held clutch waited for a fresh one.
fn held_then_asked_for_a_fresh_clutch(seen: &[(StatusCode, selfmotion_server::Mode)]) -> bool {
    let fault = seen
        .iter()
        .position(|(c, m)| *c == StatusCode::BackendFault && *m == selfmotion_server::Mode::Hold);
    fault.is_some_and(|at| {
        seen[at..]
            .iter()
            .any(|(c, _)| *c == StatusCode::ReclutchRequired)
    })
}

/// Holds the clutch until the arm is in end-effector mode again (releasing it whenever the
/// server asks for a fresh clutch); fails after `within`.
fn clutch_until_moving(client: &mut Client, within: Duration) {
    let deadline = Instant::now() + within;
    let mut trigger = 0.0;
    while Instant::now() < deadline {
        let (status, mode) = send(client, [0.3, -0.2, 1.0], trigger);
        if mode == selfmotion_server::Mode::EndEffector {
            return;
        }
        trigger = match status {
            StatusCode::ReclutchRequired | StatusCode::Resynced | StatusCode::BackendFault => 0.0,
            _ => 1.0,
        };
        std::thread::sleep(Duration::from_millis(2));
    }
    panic!("the arm did not become commandable again");
}

#[test]
fn an_e_stop_mid_motion_holds_and_commanding_resumes_with_a_fresh_clutch() {
    // At 5 s of the simulator's clock: room for a slow start on a loaded machine.
    let pair = Pair::start("estop", &["--estop-at", "5", "--estop-for", "1.0"]);
    let mut client = pair.client();
    clutch_until_moving(&mut client, Duration::from_secs(60));
    // Keep the clutch through the E-stop window (the simulator's 5–6 s) and after it.
    let during = hold_clutch_until(&mut client, held_then_asked_for_a_fresh_clutch);
    assert!(
        held_then_asked_for_a_fresh_clutch(&during),
        "the E-stop holds the arm, and after it a held clutch does not move the arm"
    );
    clutch_until_moving(&mut client, Duration::from_secs(60));
    let summary = pair.stop();
    assert!(summary.contains("0 commands rejected"), "{summary}");
}

#[test]
fn a_controller_restart_is_survived_with_a_re_sync() {
    let started = Instant::now();
    let mut pair = Pair::start("restart", &[]);
    let mut client = pair.client();
    // The first session moves the arm and runs for 10 s at least (its counter past 10 000).
    let first = teleoperate(&mut client, 0.02);
    assert!(
        (first.moved - 0.02).abs() < 0.002,
        "moved {} m",
        first.moved
    );
    while started.elapsed() < Duration::from_secs(11) {
        send(&mut client, [0.3, -0.2, 1.0], 0.0);
        std::thread::sleep(Duration::from_millis(5));
    }
    // The restarted controller counts from 0 again.
    pair.restart_sim(&[]);
    // The restart is a backend fault: wait for the server to say so (generous: a loaded machine
    // may be slow to notice the silence).
    let mut saw_fault = false;
    let until = Instant::now() + Duration::from_secs(30);
    while !saw_fault && Instant::now() < until {
        saw_fault = send(&mut client, [0.3, -0.2, 1.0], 0.0).0 == StatusCode::BackendFault;
        std::thread::sleep(Duration::from_millis(1));
    }
    assert!(saw_fault, "the restart is a backend fault");
    let second = teleoperate(&mut client, -0.02);
    assert!(
        (second.moved - 0.02).abs() < 0.002,
        "moved {} m",
        second.moved
    );
    let summary = pair.stop();
    // Answered from its first messages, not from where the first session's counter had got to.
    let first_answered: u32 = summary
        .split("first answered #")
        .nth(1)
        .and_then(|rest| rest.split(',').next())
        .and_then(|n| n.parse().ok())
        .unwrap_or_else(|| panic!("{summary}"));
    assert!(first_answered < 1000, "{summary}");
    assert!(summary.contains("0 commands rejected"), "{summary}");
}

#[test]
fn a_fast_hand_never_makes_the_server_send_a_command_the_controller_would_reject() {
    let pair = Pair::start("fast", &[]);
    let mut client = pair.client();
    clutch_until_moving(&mut client, Duration::from_secs(60));
    // 1 m/s back and forth over 20 cm, in 2 mm steps: far faster than the arm may follow.
    let start = Instant::now();
    while start.elapsed() < Duration::from_secs(2) {
        let t = start.elapsed().as_secs_f64();
        let x = 0.3 + 0.1 * (1.0 - (5.0 * t).cos());
        send(&mut client, [x, -0.2, 1.0], 1.0);
        std::thread::sleep(Duration::from_millis(2));
    }
    let summary = pair.stop();
    assert!(summary.contains("0 commands rejected"), "{summary}");
}

#[test]
fn one_percent_packet_loss_still_commands_the_arm() {
    // 0.5 % each way: 1 % of the round trips lost. Only the injected loss is judged here, not
    // this shared machine's scheduling: a reply counts as late after 5 ms.
    let pair = Pair::start("loss1", &["--loss", "0.005", "--late-after-ms", "5"]);
    let mut client = pair.client();
    let motion = teleoperate(&mut client, 0.05);
    let summary = pair.stop();
    assert!(
        (motion.moved - 0.05).abs() < 0.002,
        "moved {} m at 1 % loss ({summary})",
        motion.moved
    );
    assert!(summary.contains("0 commands rejected"), "{summary}");
}

#[test]
fn ten_percent_loss_holds_the_arm_and_commanding_resumes_when_quality_returns() {
    let pair = Pair::start(
        "loss10",
        &[
            "--loss",
            "0.1",
            "--loss-at",
            "5",
            "--loss-for",
            "1.5",
            "--late-after-ms",
            "5",
        ],
    );
    let mut client = pair.client();
    clutch_until_moving(&mut client, Duration::from_secs(60));
    let during = hold_clutch_until(&mut client, held_then_asked_for_a_fresh_clutch);
    assert!(
        held_then_asked_for_a_fresh_clutch(&during),
        "the quality falls and the arm holds"
    );
    clutch_until_moving(&mut client, Duration::from_secs(60));
    let summary = pair.stop();
    assert!(summary.contains("0 commands rejected"), "{summary}");
}

#[test]
fn a_killed_and_restarted_client_takes_the_session_back() {
    let mut pair = Pair::start("clientkill", &[]);
    clutch_until_moving(&mut pair.client(), Duration::from_secs(60));
    // SIGKILL the server (the FRI client) mid-session, then start it again.
    let _ = pair.serve.kill();
    let _ = pair.serve.wait();
    std::thread::sleep(Duration::from_millis(300));
    pair.serve = Command::new(env!("CARGO_BIN_EXE_selfmotion"))
        .args(["serve", "--config"])
        .arg(&pair.path)
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    let mut client = pair.client();
    clutch_until_moving(&mut client, Duration::from_secs(60));
    let summary = pair.stop();
    assert!(summary.contains("0 commands rejected"), "{summary}");
}
