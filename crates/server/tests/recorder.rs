//! MCAP recording: counts per channel, Foxglove transforms, readability without a footer.

mod common;

use std::collections::BTreeMap;
use std::path::PathBuf;

use common::*;
use selfmotion_kinematics::Chain;
use selfmotion_server::CycleStats;
use selfmotion_server::record::{Record, Recorder};
use selfmotion_server::wire::{FeedbackMsg, OperatorInputMsg, RobotStateMsg};
use selfmotion_server::{Hand, MeasuredState};

/// Counts messages per topic until the end of the file or the first unreadable record.
fn count(path: &std::path::Path) -> (BTreeMap<String, usize>, Vec<serde_json::Value>) {
    let bytes = std::fs::read(path).unwrap();
    let mut counts = BTreeMap::new();
    let mut tf = Vec::new();
    for m in mcap::MessageStream::new(&bytes).unwrap() {
        let Ok(m) = m else { break };
        *counts.entry(m.channel.topic.clone()).or_insert(0) += 1;
        if m.channel.topic == "/tf" && tf.len() < 2 {
            tf.push(serde_json::from_slice(&m.data).unwrap());
        }
    }
    (counts, tf)
}

fn run(recorder: &mut Recorder, cycles: u64) {
    let mut teleop = teleop();
    let mut m = MeasuredState::at_rest(&Q0);
    for seq in 1..=cycles {
        let inp = input(
            seq,
            right_hand([0.3, 0.0, 1.0 + 1e-4 * seq as f64], 1.0),
            Hand::ABSENT,
            None,
        );
        let out = teleop.step(Some(&inp), &m, DT);
        m = follow(&out);
        let stats = CycleStats {
            cycle: seq,
            t: seq as f64 * DT,
            ..Default::default()
        };
        recorder.record(Record::Input {
            t: stats.t,
            msg: OperatorInputMsg::from_input(&inp, 7),
        });
        recorder.record(Record::State(RobotStateMsg::new(&out, &m, 7, &stats)));
        recorder.record(Record::Feedback(FeedbackMsg::new(&out, &stats)));
        if seq % 100 == 0 {
            std::thread::sleep(std::time::Duration::from_millis(1));
        }
    }
}

/// Records `cycles` cycles into a fresh file (`/tf` every `tf_every`-th state) and finishes it:
/// the directory (to remove), the file and its bytes.
fn recorded(tag: &str, cycles: u64, tf_every: u64) -> (PathBuf, PathBuf, Vec<u8>) {
    let dir = std::env::temp_dir().join(format!("selfmotion-rec-{tag}-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join(format!("{tag}.mcap"));
    let mut recorder = Recorder::start(&path, &Chain::iiwa7(), 1 << 14, tf_every).unwrap();
    run(&mut recorder, cycles);
    recorder.finish().unwrap();
    let bytes = std::fs::read(&path).unwrap();
    (dir, path, bytes)
}

/// A `{sec, nsec}` stamp as nanoseconds.
fn stamp_ns(stamp: &serde_json::Value) -> u64 {
    stamp["sec"].as_u64().unwrap() * 1_000_000_000 + stamp["nsec"].as_u64().unwrap()
}

#[test]
fn recording_counts_match_and_transforms_animate_the_arm() {
    let dir = std::env::temp_dir().join(format!("selfmotion-rec-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("run.mcap");
    let mut recorder = Recorder::start(&path, &Chain::iiwa7(), 1 << 14, 10).unwrap();
    run(&mut recorder, 1000);
    let summary = recorder.finish().unwrap();
    assert_eq!(
        (
            summary.input,
            summary.state,
            summary.feedback,
            summary.tf,
            summary.dropped
        ),
        (1000, 1000, 1000, 100, 0)
    );
    let (counts, tf) = count(&path);
    assert_eq!(counts["/input"], 1000);
    assert_eq!(counts["/state"], 1000);
    assert_eq!(counts["/feedback"], 1000);
    assert_eq!(counts["/tf"], 100);
    let transforms = tf[0]["transforms"].as_array().unwrap();
    assert_eq!(transforms.len(), 8);
    assert_eq!(transforms[0]["parent_frame_id"], "link_0");
    assert_eq!(transforms[7]["child_frame_id"], "link_ee");
    // The URDF travels with the file: as an attachment, and as the first message on
    // `/robot_description` (what Foxglove's 3D panel reads).
    let bytes = std::fs::read(&path).unwrap();
    let summary = mcap::Summary::read(&bytes).unwrap().unwrap();
    assert_eq!(summary.attachment_indexes.len(), 1);
    let description: Vec<_> = mcap::MessageStream::new(&bytes)
        .unwrap()
        .map(Result::unwrap)
        .filter(|m| m.channel.topic == "/robot_description")
        .collect();
    assert_eq!(description.len(), 1);
    let schema = description[0].channel.schema.as_ref().unwrap();
    assert_eq!(schema.name, "std_msgs/msg/String");
    let text: serde_json::Value = serde_json::from_slice(&description[0].data).unwrap();
    assert_eq!(text["data"], Chain::iiwa7().urdf());
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn joint_states_are_shaped_like_ros_with_urdf_names_and_exactly_dof_entries() {
    let (dir, _, bytes) = recorded("js", 200, 10);
    let names: Vec<String> = Chain::iiwa7()
        .joints()
        .iter()
        .map(|j| j.name.clone())
        .collect();
    let mut seen = BTreeMap::new();
    let mut states = Vec::new();
    for m in mcap::MessageStream::new(&bytes)
        .unwrap()
        .map(Result::unwrap)
    {
        let v: serde_json::Value = serde_json::from_slice(&m.data).unwrap();
        match m.channel.topic.as_str() {
            "/state" => {
                assert!(v["mode_name"].is_string() && v["status_name"].is_string());
                states.push(v);
            }
            topic @ ("/joint_states" | "/joint_commands") => {
                let schema = m.channel.schema.as_ref().unwrap();
                assert_eq!(schema.name, "sensor_msgs/msg/JointState");
                assert_eq!(stamp_ns(&v["header"]["stamp"]), m.log_time);
                let got: Vec<String> = serde_json::from_value(v["name"].clone()).unwrap();
                assert_eq!(got, names);
                assert_eq!(v["position"].as_array().unwrap().len(), 7);
                // The test's states carry no torque: no effort, as ROS leaves it empty.
                assert!(v["effort"].as_array().unwrap().is_empty());
                seen.entry(topic.to_owned())
                    .or_insert_with(Vec::new)
                    .push(v);
            }
            _ => {}
        }
    }
    assert_eq!(seen["/joint_states"].len(), 200);
    assert_eq!(seen["/joint_commands"].len(), 200);
    let last = states.last().unwrap();
    for i in 0..7 {
        assert_eq!(seen["/joint_states"][199]["position"][i], last["q"][i]);
        assert_eq!(seen["/joint_states"][199]["velocity"][i], last["qd"][i]);
        assert_eq!(
            seen["/joint_commands"][199]["position"][i],
            last["q_cmd"][i]
        );
    }
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn log_times_are_on_the_unix_epoch_and_transforms_are_stamped_with_them() {
    let before = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .unwrap()
        .as_nanos() as u64;
    let (dir, path, bytes) = recorded("epoch", 300, 1);
    let header = mcap::read::LinearReader::new(&bytes)
        .unwrap()
        .next()
        .unwrap()
        .unwrap();
    match header {
        mcap::records::Record::Header(h) => {
            assert_eq!(h.library, selfmotion_server::record::writer::LIBRARY);
            assert!(h.library.starts_with("selfmotion "));
        }
        other => panic!("the file starts with {other:?}"),
    }
    let log = selfmotion_server::record::read_log(&path, &[]).unwrap();
    let start = log.start_time_unix_ns();
    assert!(start >= before, "start {start} before {before}");
    let states = &log.channels["/state"];
    let t = states.column("t").unwrap();
    for (i, &lt) in states.log_time.iter().enumerate() {
        assert_eq!(lt, start + (t[i] * 1e9).round() as u64);
    }
    for m in mcap::MessageStream::new(&bytes)
        .unwrap()
        .map(Result::unwrap)
    {
        if m.channel.topic == "/tf" {
            let v: serde_json::Value = serde_json::from_slice(&m.data).unwrap();
            assert_eq!(
                stamp_ns(&v["transforms"][0]["timestamp"]),
                m.log_time,
                "a transform is stamped with its message's log time"
            );
        }
    }
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn file_is_readable_up_to_the_last_flush_while_still_being_written() {
    let dir = std::env::temp_dir().join(format!("selfmotion-rec-open-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("open.mcap");
    let mut recorder = Recorder::start(&path, &Chain::iiwa7(), 1 << 14, 10).unwrap();
    run(&mut recorder, 500);
    std::thread::sleep(selfmotion_server::record::FLUSH_INTERVAL * 3);
    // Record one more so the writer wakes and flushes, then read the footer-less file.
    run(&mut recorder, 1);
    std::thread::sleep(selfmotion_server::record::FLUSH_INTERVAL * 2);
    let (counts, _) = count(&path);
    assert!(
        counts.get("/state").copied().unwrap_or(0) >= 500,
        "{counts:?}"
    );
    recorder.finish().unwrap();
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn a_full_ring_drops_and_counts_instead_of_blocking() {
    let dir = std::env::temp_dir().join(format!("selfmotion-rec-full-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("full.mcap");
    let mut recorder = Recorder::start(&path, &Chain::iiwa7(), 4, 1).unwrap();
    let m = MeasuredState::at_rest(&Q0);
    let out = teleop().step(None, &m, DT);
    for i in 0..10_000u64 {
        let stats = CycleStats {
            cycle: i,
            t: i as f64 * 1e-6,
            ..Default::default()
        };
        recorder.record(Record::State(RobotStateMsg::new(&out, &m, 7, &stats)));
    }
    let summary = recorder.finish().unwrap();
    assert!(summary.dropped > 0);
    assert_eq!(summary.state + summary.dropped, 10_000);
    std::fs::remove_dir_all(&dir).ok();
}
