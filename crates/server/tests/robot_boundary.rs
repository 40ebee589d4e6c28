//! The command stream meets robots that are not ideal, over the real binaries: a compliant arm
//! that sags off its setpoint and a joint read 0.06 rad wrong, each behind `serve --backend fri`
//! with `fri-sim` and behind `serve --backend external` with `robot-sim`; and a client that holds
//! its trigger through a restart of the server. What must hold: no command the robot's own check
//! refuses, no motion while nobody clutches, a bias is a `tracking_deviation` fault (never a new
//! target), and a held trigger never engages without a press edge.
#![cfg(feature = "fri")]
#![allow(clippy::needless_range_loop)] // joint-by-joint checks read best with indices

use std::io::{BufRead, BufReader};
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

use selfmotion_kinematics::Chain;
use selfmotion_server::config::ServerConfig;
use selfmotion_server::ipc::Client;
use selfmotion_server::{Hand, Mode, StatusCode};

/// One pair of processes at a time (ports, timing).
static SERIAL: std::sync::Mutex<()> = std::sync::Mutex::new(());

/// A compliant arm: 500 N·m/rad per joint, about critically damped (it sags under gravity and
/// settles), reporting an impedance mode.
const COMPLIANT: &str = "[simulation]\nstiffness = [500.0, 500.0, 500.0, 500.0, 500.0, 500.0, 500.0]\n\
    damping = [60.0, 60.0, 60.0, 60.0, 60.0, 60.0, 60.0]\ncompliant = true\n";
/// A2 read 0.06 rad low (the default tolerance is 0.05 rad).
const BIASED: &str = "[simulation]\nreading_offset = [0.0, -0.06]\n";

/// `serve` and its robot (`fri-sim` or `robot-sim`) on one configuration of this test.
struct Cell {
    serve: Option<Child>,
    robot: Child,
    config: ServerConfig,
    path: std::path::PathBuf,
    dir: std::path::PathBuf,
    _serial: std::sync::MutexGuard<'static, ()>,
}

/// Which robot stands behind the server.
#[derive(Clone, Copy)]
enum Robot {
    Fri,
    External,
}

impl Cell {
    fn start(tag: &str, kind: Robot, extra: &str, sim_backend: &str) -> Cell {
        let guard = SERIAL.lock().unwrap_or_else(|e| e.into_inner());
        let prefix = format!("selfmotion-boundary-{}-{tag}", std::process::id());
        let dir = std::env::temp_dir().join(&prefix);
        std::fs::create_dir_all(&dir).unwrap();
        let port = std::net::UdpSocket::bind("127.0.0.1:0")
            .unwrap()
            .local_addr()
            .unwrap()
            .port();
        let backend = match kind {
            Robot::Fri => "fri",
            Robot::External => "external",
        };
        let text = format!(
            "backend = \"{backend}\"\n[loop]\nrealtime_priority = 0\nlock_memory = false\n\
             overrun_budget_us = 20000.0\nmax_missed_periods = 100\n\
             [fri]\nbind = \"127.0.0.1:{port}\"\nrobot_address = \"127.0.0.1\"\n\
             [services]\ninput = \"{p}/input\"\nstate = \"{p}/state\"\nfeedback = \"{p}/feedback\"\n\
             joint_command = \"{p}/cmd\"\njoint_state = \"{p}/js\"\nevent = \"{p}/event\"\n{extra}",
            p = prefix
        );
        let path = dir.join("config.toml");
        std::fs::write(&path, &text).unwrap();
        let serve = spawn_serve(&path);
        let sub = match kind {
            Robot::Fri => "fri-sim",
            Robot::External => "robot-sim",
        };
        let mut robot = Command::new(env!("CARGO_BIN_EXE_selfmotion"));
        robot
            .args([sub, "--backend", sim_backend, "--config"])
            .arg(&path);
        if let Robot::Fri = kind {
            // The simulated controller's own port, free (it sends from there, as a cabinet does).
            let own = std::net::UdpSocket::bind("127.0.0.1:0")
                .unwrap()
                .local_addr()
                .unwrap()
                .port();
            robot.args(["--port", &own.to_string()]);
        }
        let robot = robot
            .stdout(Stdio::piped())
            .stderr(Stdio::piped())
            .spawn()
            .unwrap();
        Cell {
            serve: Some(serve),
            robot,
            config: ServerConfig::from_toml(&text).unwrap(),
            path,
            dir,
            _serial: guard,
        }
    }

    fn client(&self) -> Client {
        Client::connect(
            &self.config.services,
            Duration::from_secs(20),
            Chain::iiwa7(),
        )
        .unwrap()
    }

    /// Stops both (SIGTERM); the robot's own summary line(s).
    fn stop(mut self) -> String {
        unsafe { kill(self.robot.id() as i32, 15) };
        if let Some(mut serve) = self.serve.take() {
            unsafe { kill(serve.id() as i32, 15) };
            let _ = serve.wait();
        }
        let robot = std::mem::replace(&mut self.robot, Command::new("true").spawn().unwrap());
        let out = robot.wait_with_output().unwrap();
        format!(
            "{}{}",
            String::from_utf8_lossy(&out.stdout),
            String::from_utf8_lossy(&out.stderr)
        )
    }
}

impl Drop for Cell {
    fn drop(&mut self) {
        let _ = self.robot.kill();
        let _ = self.robot.wait();
        if let Some(mut s) = self.serve.take() {
            let _ = s.kill();
            let _ = s.wait();
        }
        std::fs::remove_dir_all(&self.dir).ok();
    }
}

unsafe extern "C" {
    fn kill(pid: i32, sig: i32) -> i32;
}

/// `serve` on `path`, once it printed its "serving" line.
fn spawn_serve(path: &std::path::Path) -> Child {
    let mut serve = Command::new(env!("CARGO_BIN_EXE_selfmotion"))
        .args(["serve", "--config"])
        .arg(path)
        .stdout(Stdio::piped())
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    let mut lines = BufReader::new(serve.stdout.take().unwrap()).lines();
    loop {
        match lines.next() {
            Some(Ok(line)) if line.starts_with("serving") => break,
            Some(_) => {}
            None => panic!("serve exited before serving"),
        }
    }
    std::thread::spawn(move || for _ in lines {});
    serve
}

fn hand(z: f64, trigger: f64) -> Hand {
    Hand::at([0.3, -0.2, z], [0.0, 0.0, 0.0, 1.0], trigger)
}

/// The 1, 5 and 15 minute load averages, for a failure that may depend on the machine.
fn load_average() -> String {
    std::fs::read_to_string("/proc/loadavg").unwrap_or_default()
}

/// Sends released hands until the server reports `until` (or, with `None`, until the robot is
/// connected and the server waits for a clutch), within a generous deadline.
fn released_until(
    client: &mut Client,
    until: Option<StatusCode>,
) -> selfmotion_server::wire::State {
    let deadline = Instant::now() + Duration::from_secs(60);
    let waiting = [
        StatusCode::BackendFault,
        StatusCode::NoInput,
        StatusCode::Resynced,
        StatusCode::ReclutchRequired,
    ];
    loop {
        client.send(Some(hand(1.0, 0.0)), None, None).unwrap();
        let s = client.state().unwrap();
        let done = match until {
            Some(code) => s.status.code == code,
            None => !waiting.contains(&s.status.code),
        };
        if done {
            return s;
        }
        assert!(
            Instant::now() < deadline,
            "waited for {until:?}, last status {:?} (load average {})",
            s.status.code,
            load_average()
        );
        std::thread::sleep(Duration::from_millis(2));
    }
}

/// With the hand released for `seconds`: the largest change of the measured joints and of the
/// command since the start of the window, rad, and every status seen.
fn still_for(client: &mut Client, seconds: f64) -> (f64, f64, Vec<StatusCode>) {
    let first = client.state().unwrap();
    let (mut measured, mut commanded) = (0.0f64, 0.0f64);
    let mut statuses = Vec::new();
    let until = Instant::now() + Duration::from_secs_f64(seconds);
    while Instant::now() < until {
        client.send(Some(hand(1.0, 0.0)), None, None).unwrap();
        let s = client.state().unwrap();
        for i in 0..7 {
            measured = measured.max((s.q[i] - first.q[i]).abs());
            commanded = commanded.max((s.q_cmd[i] - first.q_cmd[i]).abs());
        }
        if !statuses.contains(&s.status.code) {
            statuses.push(s.status.code);
        }
        std::thread::sleep(Duration::from_millis(2));
    }
    (measured, commanded, statuses)
}

/// Clutches (a press edge) and raises the hand until the flange (at the command) is 3 cm up,
/// within a generous deadline. A hold that asks for a fresh clutch on the way (a stalled loop on
/// a loaded machine) is answered as an operator would: let go, clutch again for the rest.
fn clutch_and_raise(client: &mut Client) -> f64 {
    let start = client.state().unwrap().flange_cmd.translation.z;
    let target = start + 0.03;
    let deadline = Instant::now() + Duration::from_secs(60);
    let mut seen: Vec<(StatusCode, Option<u8>)> = Vec::new();
    // The clutch in progress: when it was pressed and the flange height then.
    let mut pressed: Option<(Instant, f64)> = None;
    loop {
        let s = client.state().unwrap();
        if seen.last() != Some(&(s.status.code, s.status.joint)) {
            seen.push((s.status.code, s.status.joint));
        }
        let z_now = s.flange_cmd.translation.z;
        if (z_now - target).abs() < 1e-3 && s.mode == Mode::EndEffector {
            return z_now - start;
        }
        assert!(
            Instant::now() < deadline,
            "the clutched hand did not move the arm: risen {} m, statuses {seen:?} (load \
             average {})",
            z_now - start,
            load_average()
        );
        let waiting = matches!(
            s.status.code,
            StatusCode::ReclutchRequired | StatusCode::LoopStalled | StatusCode::Resynced
        );
        match pressed {
            Some(_) if waiting => {
                pressed = None;
                for _ in 0..25 {
                    client.send(Some(hand(1.0, 0.0)), None, None).unwrap();
                    std::thread::sleep(Duration::from_millis(2));
                }
                continue;
            }
            None => pressed = Some((Instant::now(), z_now)),
            _ => {}
        }
        let (at, from) = pressed.unwrap();
        let rise = (0.06 * at.elapsed().as_secs_f64()).min(target - from);
        client
            .send(Some(hand(1.0 + rise, 1.0)), None, None)
            .unwrap();
        std::thread::sleep(Duration::from_millis(2));
    }
}

fn compliant_arm_gets_no_step_and_stays_still_without_a_clutch(robot: Robot, tag: &str) {
    let cell = Cell::start(tag, robot, COMPLIANT, "rapier");
    let mut client = cell.client();
    released_until(&mut client, None);
    // The arm sags off its setpoint under gravity (0.13 rad on A2) and settles; a command that
    // stepped or chased the reading would keep it moving.
    let deadline = Instant::now() + Duration::from_secs(60);
    while still_for(&mut client, 0.5).0 > 5e-4 {
        assert!(Instant::now() < deadline, "the arm never came to rest");
    }
    // The arm sagged off its setpoint before commanding began; commanding starts at the
    // setpoint, so nothing moves while the hand is released.
    let (measured, commanded, statuses) = still_for(&mut client, 2.0);
    assert!(
        measured <= 1e-3,
        "the arm moved {measured} rad unclutched ({statuses:?})"
    );
    assert!(
        commanded <= 1e-9,
        "the command moved {commanded} rad unclutched"
    );
    assert!(
        !statuses.contains(&StatusCode::TrackingDeviation),
        "the sag is inside the impedance band: {statuses:?}"
    );
    // A clutched motion still works.
    clutch_and_raise(&mut client);
    drop(client);
    let summary = cell.stop();
    assert!(summary.contains(" 0 commands rejected"), "{summary}");
}

fn biased_reading_is_a_tracking_fault_and_never_walks_the_arm(robot: Robot, tag: &str) {
    let cell = Cell::start(tag, robot, BIASED, "kinematic");
    let mut client = cell.client();
    let s = released_until(&mut client, Some(StatusCode::TrackingDeviation));
    assert_eq!(s.status.joint, Some(1), "the fault names A2");
    let (measured, commanded, statuses) = still_for(&mut client, 1.0);
    assert!(
        measured <= 1e-3,
        "the arm walked {measured} rad ({statuses:?})"
    );
    assert!(commanded <= 1e-9, "the command walked {commanded} rad");
    assert_eq!(statuses, [StatusCode::TrackingDeviation], "latched");
    // A press edge allows one more re-sync: the bias is still there, so the fault comes back and
    // still nothing moves.
    let before = client.state().unwrap().q_cmd;
    let until = Instant::now() + Duration::from_millis(500);
    while Instant::now() < until {
        client.send(Some(hand(1.0, 1.0)), None, None).unwrap();
        std::thread::sleep(Duration::from_millis(2));
    }
    let after = released_until(&mut client, Some(StatusCode::TrackingDeviation));
    let moved = (0..7)
        .map(|i| (after.q_cmd[i] - before[i]).abs())
        .fold(0.0, f64::max);
    assert!(moved <= 1e-3, "the clutch walked the command {moved} rad");
    drop(client);
    let summary = cell.stop();
    assert!(summary.contains(" 0 commands rejected"), "{summary}");
}

#[test]
fn over_fri_a_compliant_arm_gets_no_step_and_stays_still_without_a_clutch() {
    compliant_arm_gets_no_step_and_stays_still_without_a_clutch(Robot::Fri, "fri-compliant");
}

#[test]
fn over_fri_a_biased_reading_is_a_tracking_fault_and_never_walks_the_arm() {
    biased_reading_is_a_tracking_fault_and_never_walks_the_arm(Robot::Fri, "fri-biased");
}

#[test]
fn over_the_external_seam_a_compliant_arm_gets_no_step_and_stays_still_without_a_clutch() {
    compliant_arm_gets_no_step_and_stays_still_without_a_clutch(Robot::External, "ext-compliant");
}

#[test]
fn over_the_external_seam_a_biased_reading_is_a_tracking_fault_and_never_walks_the_arm() {
    biased_reading_is_a_tracking_fault_and_never_walks_the_arm(Robot::External, "ext-biased");
}

#[test]
fn a_trigger_held_through_a_server_restart_does_not_engage_until_pressed_again() {
    let mut cell = Cell::start("held", Robot::External, "", "kinematic");
    let mut client = cell.client();
    released_until(&mut client, None);
    clutch_and_raise(&mut client);
    // The server restarts while the client keeps its trigger held and its hand moving.
    let serve = cell.serve.take().unwrap();
    unsafe { kill(serve.id() as i32, 9) };
    let mut serve = serve;
    let _ = serve.wait();
    cell.serve = Some(spawn_serve(&cell.path));
    let mut client = cell.client();
    // Connected to the robot again, the held trigger waits for a press edge.
    let deadline = Instant::now() + Duration::from_secs(60);
    loop {
        client.send(Some(hand(1.03, 1.0)), None, None).unwrap();
        let s = client.state().unwrap();
        assert_ne!(
            s.mode,
            Mode::EndEffector,
            "a held trigger engaged after the restart"
        );
        if s.status.code == StatusCode::ReclutchRequired {
            break;
        }
        assert!(Instant::now() < deadline, "last status {:?}", s.status.code);
        std::thread::sleep(Duration::from_millis(2));
    }
    let start = Instant::now();
    let mut first = None;
    let mut moved = 0.0f64;
    while start.elapsed() < Duration::from_secs(2) {
        let z = 1.03 + 0.05 * start.elapsed().as_secs_f64();
        client.send(Some(hand(z, 1.0)), None, None).unwrap();
        let s = client.state().unwrap();
        assert_ne!(
            s.mode,
            Mode::EndEffector,
            "a held trigger engaged after the restart"
        );
        let q0 = first.get_or_insert_with(|| s.q_cmd.clone());
        for i in 0..7 {
            moved = moved.max((s.q_cmd[i] - q0[i]).abs());
        }
        std::thread::sleep(Duration::from_millis(2));
    }
    assert!(
        moved <= 1e-9,
        "the command moved {moved} rad with the stale trigger"
    );
    // Let go, press: it engages.
    released_until(&mut client, None);
    clutch_and_raise(&mut client);
    drop(client);
    let summary = cell.stop();
    assert!(summary.contains("robot-sim stopped"), "{summary}");
}
