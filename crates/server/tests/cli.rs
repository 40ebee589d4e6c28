//! The `selfmotion` binary: info, demo (table, JSON, MCAP) and configuration errors.

use std::process::Command;

fn selfmotion() -> Command {
    Command::new(env!("CARGO_BIN_EXE_selfmotion"))
}

#[test]
fn info_prints_the_model() {
    let out = selfmotion().arg("info").output().unwrap();
    assert!(out.status.success());
    let text = String::from_utf8(out.stdout).unwrap();
    assert!(text.contains("A4") && text.contains("-120.0") && text.contains("{A1, A2, A3}"));
    assert!(text.contains("(0.0000, 0.0000, 1.2660)"), "{text}");
}

#[test]
fn info_on_a_broken_urdf_names_the_joint() {
    let path = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../../tests/urdf/missing_limit.urdf"
    );
    let out = selfmotion()
        .args(["info", "--urdf", path, "--base", "base", "--tip", "tool"])
        .output()
        .unwrap();
    assert!(!out.status.success());
    assert!(String::from_utf8(out.stderr).unwrap().contains("j2"));
}

#[test]
fn demo_json_reports_the_stall_and_the_completion_and_writes_mcap() {
    let dir = std::env::temp_dir().join(format!("selfmotion-cli-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let mcap = dir.join("demo.mcap");
    let out = selfmotion()
        .args(["demo", "--json", "--backend", "kinematic", "--record"])
        .arg(&mcap)
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let summary: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    let c = summary["conditions"].as_array().unwrap();
    assert_eq!(c[0]["completed"], false);
    assert_eq!(c[0]["stalled_joint"], "A6");
    let f = c[0]["stall_fraction"].as_f64().unwrap();
    assert!((0.6..=0.9).contains(&f));
    assert_eq!(c[1]["completed"], true);
    assert!(c[1]["completion_time"].as_f64().unwrap() > 0.0);
    assert_eq!(
        c.len(),
        5,
        "the thesis' two conditions, the posture run and the table runs"
    );
    assert_eq!(c[2]["condition"], "end_effector_with_posture");
    // The table scenario: nothing touched, the baseline slowed by the shelf, the avoidance
    // task kept farther from it.
    assert_eq!(c[3]["scenario"], "thesis_with_table");
    let (alone, avoiding) = (&c[3], &c[4]);
    assert_eq!(alone["contact"], false);
    assert_eq!(avoiding["contact"], false);
    assert!(alone["slowed_time"].as_f64().unwrap() > 0.0);
    let clearance = |c: &serde_json::Value| c["min_obstacle_clearance"].as_f64().unwrap();
    assert!(clearance(alone) >= 0.009 && clearance(avoiding) > clearance(alone));
    // Each condition has a file of its own, named after it, holding exactly its states.
    for (i, condition) in c.iter().enumerate() {
        let name = condition["condition"].as_str().unwrap();
        let file = dir.join(format!("demo-{}-{name}.mcap", i + 1));
        let rec = &condition["recording"];
        assert_eq!(rec["path"].as_str().unwrap(), file.to_str().unwrap());
        assert_eq!(rec["state"], condition["cycles"]);
        assert_eq!(rec["dropped"].as_u64().unwrap(), 0);
        let bytes = std::fs::read(&file).unwrap();
        let states = mcap::MessageStream::new(&bytes)
            .unwrap()
            .filter(|m| m.as_ref().unwrap().channel.topic == "/state")
            .count();
        assert_eq!(Some(states as u64), condition["cycles"].as_u64());
        assert_eq!(session_metadata(&bytes)["condition"], name);
    }
    assert!(!mcap.exists(), "no file for all conditions together");
    // The table recordings hold the table scenario's obstacles and every state's clearance.
    let bytes = std::fs::read(dir.join("demo-4-table_end_effector_only.mcap")).unwrap();
    let obstacles: serde_json::Value =
        serde_json::from_str(&session_metadata(&bytes)["obstacles.thesis_with_table"]).unwrap();
    assert_eq!(obstacles[1]["name"], "shelf");
    let last = mcap::MessageStream::new(&bytes)
        .unwrap()
        .map(|m| m.unwrap())
        .filter(|m| m.channel.topic == "/state")
        .last()
        .unwrap();
    let state: serde_json::Value = serde_json::from_slice(&last.data).unwrap();
    assert!(state["closest_distance"].as_f64().unwrap() > 0.0);
    assert_eq!(state["has_closest"], 1);
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn unknown_config_key_is_an_error_naming_it() {
    let dir = std::env::temp_dir().join(format!("selfmotion-cfg-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let bad = dir.join("bad.toml");
    std::fs::write(&bad, "[loop]\nrate_hz = 1000.0\nratee = 3\n").unwrap();
    let out = selfmotion()
        .args(["demo", "--config"])
        .arg(&bad)
        .output()
        .unwrap();
    assert!(!out.status.success());
    assert!(String::from_utf8(out.stderr).unwrap().contains("ratee"));
    std::fs::write(&bad, "[teleop.input]\ntimeout = -1.0\n").unwrap();
    let out = selfmotion()
        .args(["demo", "--config"])
        .arg(&bad)
        .output()
        .unwrap();
    assert!(!out.status.success());
    assert!(
        String::from_utf8(out.stderr)
            .unwrap()
            .contains("input.timeout")
    );
    std::fs::remove_dir_all(&dir).ok();
}

/// Spawns `selfmotion ARGS` with stdout piped and waits (up to a minute: a busy machine may be
/// slow to start it) for the first stdout line containing `ready`; the child and a reader of the
/// rest of its output.
fn spawn_until_ready(
    args: &[&std::ffi::OsStr],
    ready: &str,
) -> (std::process::Child, std::sync::mpsc::Receiver<String>) {
    use std::io::BufRead;
    let mut child = selfmotion()
        .args(args)
        .stdout(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    let stdout = child.stdout.take().unwrap();
    let (tx, rx) = std::sync::mpsc::channel();
    std::thread::spawn(move || {
        for line in std::io::BufReader::new(stdout)
            .lines()
            .map_while(Result::ok)
        {
            if tx.send(line).is_err() {
                break;
            }
        }
    });
    let deadline = std::time::Instant::now() + std::time::Duration::from_secs(60);
    loop {
        let left = deadline.saturating_duration_since(std::time::Instant::now());
        match rx.recv_timeout(left) {
            Ok(line) if line.contains(ready) => return (child, rx),
            Ok(_) => {}
            Err(e) => {
                let _ = child.kill();
                panic!("no `{ready}` line from selfmotion {args:?}: {e}");
            }
        }
    }
}

/// Sends every stray signal to `child` right after its start line, then SIGTERM; the output
/// after the start line.
fn stray_signals_then_sigterm(
    mut child: std::process::Child,
    rest: std::sync::mpsc::Receiver<String>,
) -> String {
    let pid = child.id() as i32;
    // SIGHUP, SIGUSR1, SIGUSR2, SIGPIPE, SIGALRM, SIGTSTP, SIGPROF: none of them ends it.
    for sig in [1, 10, 12, 13, 14, 20, 27] {
        unsafe { kill(pid, sig) };
    }
    // Pending signals are delivered lowest number first, so a stray one that ended the process
    // shows in its exit status whenever it is scheduled: no wall-clock window is needed.
    unsafe { kill(pid, 15) };
    let deadline = std::time::Instant::now() + std::time::Duration::from_secs(60);
    let status = loop {
        if let Some(status) = child.try_wait().unwrap() {
            break status;
        }
        if std::time::Instant::now() > deadline {
            // Stopped (SIGTSTP not ignored) or hung: end it and fail.
            unsafe { kill(pid, 18) };
            let _ = child.kill();
            panic!("still running 60 s after SIGTERM");
        }
        std::thread::sleep(std::time::Duration::from_millis(20));
    };
    assert!(
        status.success(),
        "ended by a stray signal or failed: {status}"
    );
    rest.iter().collect::<Vec<_>>().join("\n")
}

#[test]
fn console_ignores_stray_signals_and_stops_on_sigterm() {
    // A page directory of its own, so the test does not depend on the built page.
    let dir = std::env::temp_dir().join(format!("selfmotion-console-sig-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    std::fs::write(dir.join("index.html"), "<!doctype html><title>t</title>").unwrap();
    let (child, rest) = spawn_until_ready(
        &[
            "console".as_ref(),
            "--bind".as_ref(),
            "127.0.0.1:0".as_ref(),
            "--web".as_ref(),
            dir.as_os_str(),
        ],
        "console: relaying",
    );
    let out = stray_signals_then_sigterm(child, rest);
    assert!(out.contains("console stopped"), "{out}");
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn robot_sim_ignores_stray_signals_sent_right_after_its_start_line() {
    let dir = std::env::temp_dir().join(format!("selfmotion-robot-sim-sig-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let p = format!("robot-sim-sig-{}", std::process::id());
    let config = dir.join("config.toml");
    std::fs::write(
        &config,
        format!(
            "[services]\njoint_command = \"{p}/cmd\"\njoint_state = \"{p}/js\"\n\
             input = \"{p}/input\"\nstate = \"{p}/state\"\nfeedback = \"{p}/feedback\"\n\
             event = \"{p}/event\"\n"
        ),
    )
    .unwrap();
    let (child, rest) = spawn_until_ready(
        &[
            "robot-sim".as_ref(),
            "--backend".as_ref(),
            "kinematic".as_ref(),
            "--config".as_ref(),
            config.as_os_str(),
        ],
        "robot-sim:",
    );
    let out = stray_signals_then_sigterm(child, rest);
    assert!(out.contains("robot-sim stopped"), "{out}");
    std::fs::remove_dir_all(&dir).ok();
}

unsafe extern "C" {
    fn kill(pid: i32, sig: i32) -> i32;
}

/// The `selfmotion.session` metadata record of a finished recording.
fn session_metadata(bytes: &[u8]) -> std::collections::BTreeMap<String, String> {
    let summary = mcap::read::Summary::read(bytes).unwrap().unwrap();
    let session = summary
        .metadata_indexes
        .iter()
        .find(|m| m.name == "selfmotion.session")
        .expect("session metadata");
    mcap::read::metadata(bytes, session).unwrap().metadata
}
