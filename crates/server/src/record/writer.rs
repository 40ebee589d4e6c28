//! Recording to MCAP on a separate thread fed by a lock-free ring.
//!
//! The control loop calls [`Recorder::record`], which copies a fixed-size record into the ring
//! and never blocks; the writer thread turns records into JSON messages on the channels
//! `/input`, `/state`, `/feedback` and `/tf` (`foxglove.FrameTransforms`, one transform per
//! joint from forward kinematics), `/joint_states` and `/joint_commands` (shaped like
//! `sensor_msgs/msg/JointState`, URDF joint names), and `/robot_description` once at the start
//! (the URDF as a `std_msgs/msg/String`, which Foxglove's 3D panel reads to draw the arm on
//! `/tf`); the URDF is also an attachment and metadata.
//!
//! **Time** is on the Unix epoch: a message's log time is the wall clock when recording started
//! plus the session time `t` of the message (monotonic), and the start is in the
//! [`RECORDING_METADATA`] record (`start_time_unix_ns`), so `t = (log_time − start) · 1e-9`.
//!
//! **Crash tolerance**: chunks are assembled in memory and written whole, at the latest every
//! [`FLUSH_INTERVAL`], each write followed by a provisional footer without a summary and the end
//! magic (which the next write overwrites). So the file on disk is always a complete MCAP file:
//! a killed process loses at most that interval, and any reader — the reference ones included,
//! which look for the footer first — reads the rest in order. [`Recorder::finish`] writes the
//! summary and the real footer.

use std::collections::BTreeMap;
use std::fs::File;
use std::io::BufWriter;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

use mcap::write::NoSeek;
use nalgebra::{IsometryMatrix3, UnitQuaternion};
use serde_json::json;
use thiserror::Error;

use selfmotion_kinematics::{Chain, LinkFrames};

use super::ring::{Consumer, Producer, ring};
use crate::core::status::StatusCode;
use crate::core::switcher::Mode;
use crate::wire::{FeedbackMsg, OperatorInputMsg, RobotStateMsg};

/// How often the writer writes a chunk to disk at the latest (the most a crash loses).
pub const FLUSH_INTERVAL: Duration = Duration::from_millis(100);

/// Name of the MCAP metadata record describing the recording itself: `start_time_unix_ns` (the
/// wall clock at `t = 0`), `writer` (selfmotion and its version).
pub const RECORDING_METADATA: &str = "selfmotion.recording";

/// The MCAP header's `library` and the [`RECORDING_METADATA`] `writer`.
pub const LIBRARY: &str = concat!("selfmotion ", env!("CARGO_PKG_VERSION"));

/// Name of the MCAP metadata record with the caller's key/value pairs (study, participant, …).
pub const SESSION_METADATA: &str = "selfmotion.session";

/// One record the loop hands to the writer.
// Fixed-size, unboxed on purpose: the real-time loop must not allocate to record.
#[allow(clippy::large_enum_variant)]
#[derive(Debug, Clone, Copy)]
pub enum Record {
    /// An operator input, with the server time it was received.
    Input {
        /// Server time, s.
        t: f64,
        /// The message.
        msg: OperatorInputMsg,
    },
    /// A robot state (also drives `/tf`).
    State(RobotStateMsg),
    /// Operator feedback.
    Feedback(FeedbackMsg),
}

/// Why recording could not start or finish.
#[derive(Debug, Error)]
#[non_exhaustive]
pub enum RecorderError {
    /// The file could not be created.
    #[error("cannot create {path}: {source}")]
    Create {
        /// The file.
        path: PathBuf,
        /// The cause.
        source: std::io::Error,
    },
    /// Writing MCAP failed.
    #[error("MCAP: {0}")]
    Mcap(String),
    /// The writer thread panicked.
    #[error("the recorder thread died")]
    ThreadDied,
}

/// Messages written per channel, and records dropped because the ring was full.
#[derive(Debug, Clone, Default, PartialEq, Eq, serde::Serialize)]
pub struct RecordingSummary {
    /// The file.
    pub path: PathBuf,
    /// `/input` messages.
    pub input: u64,
    /// `/state` messages.
    pub state: u64,
    /// `/feedback` messages.
    pub feedback: u64,
    /// `/tf` messages.
    pub tf: u64,
    /// Records dropped (ring full).
    pub dropped: u64,
}

impl std::fmt::Display for RecordingSummary {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "recorded {}: /input {}, /state {}, /feedback {}, /tf {}; dropped {}",
            self.path.display(),
            self.input,
            self.state,
            self.feedback,
            self.tf,
            self.dropped
        )
    }
}

/// The loop's end of a recording.
pub struct Recorder {
    producer: Producer<Record>,
    thread: JoinHandle<Result<RecordingSummary, RecorderError>>,
    failure: Arc<Failure>,
}

/// A write error of the writer thread, visible to the loop without a lock.
#[derive(Debug, Default)]
pub struct Failure {
    failed: AtomicBool,
    /// The file and the cause; read outside the real-time path only.
    message: Mutex<Option<String>>,
}

impl std::fmt::Debug for Recorder {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Recorder")
            .field("dropped", &self.producer.dropped())
            .finish()
    }
}

impl Recorder {
    /// Creates `path` and starts the writer thread with a ring of `capacity` records.
    /// `/tf` is written for every `tf_every`-th state.
    pub fn start(
        path: &Path,
        chain: &Chain,
        capacity: usize,
        tf_every: u64,
    ) -> Result<Self, RecorderError> {
        Self::start_with_metadata(path, chain, capacity, tf_every, &BTreeMap::new())
    }

    /// As [`Recorder::start`], and writes `metadata` (participant, condition, trial, …) as the
    /// MCAP metadata record [`SESSION_METADATA`] when it is not empty.
    pub fn start_with_metadata(
        path: &Path,
        chain: &Chain,
        capacity: usize,
        tf_every: u64,
        metadata: &BTreeMap<String, String>,
    ) -> Result<Self, RecorderError> {
        let file = File::create(path).map_err(|source| RecorderError::Create {
            path: path.to_owned(),
            source,
        })?;
        let mut writer = Writer::new(
            BufWriter::new(file),
            chain.clone(),
            tf_every.max(1),
            path.to_owned(),
        )?;
        if !metadata.is_empty() {
            writer
                .mcap
                .write_metadata(&mcap::records::Metadata {
                    name: SESSION_METADATA.into(),
                    metadata: metadata.clone(),
                })
                .map_err(mcap_err)?;
            writer.mcap.flush().map_err(mcap_err)?;
        }
        let (producer, mut consumer) = ring::<Record>(capacity);
        let failure = Arc::new(Failure::default());
        let shared = failure.clone();
        let thread = std::thread::Builder::new()
            .name("selfmotion-recorder".into())
            .spawn(move || {
                let written = writer
                    .run(&mut consumer)
                    .and_then(|()| writer.finish(consumer.dropped()));
                if let Err(e) = &written {
                    *shared.message.lock().unwrap_or_else(|p| p.into_inner()) = Some(format!(
                        "recording to {} failed: {e}",
                        writer.summary.path.display()
                    ));
                    shared.failed.store(true, Ordering::Release);
                    // Keep taking records so the loop never waits; they are lost (and counted).
                    while !consumer.producer_gone() {
                        while consumer.pop().is_some() {}
                        std::thread::sleep(Duration::from_millis(20));
                    }
                }
                written
            })
            .map_err(|e| RecorderError::Mcap(e.to_string()))?;
        Ok(Recorder {
            producer,
            thread,
            failure,
        })
    }

    /// Queues a record; never blocks. A full ring drops it (counted in the summary).
    pub fn record(&mut self, record: Record) {
        let _ = self.producer.push(record);
    }

    /// Queues a record, waiting for room when the ring is full: for offline runs (the demo),
    /// which go faster than real time and must not lose data. Never call it from the real-time loop.
    pub fn record_waiting(&mut self, record: Record) {
        let mut record = record;
        while let Err(back) = self.producer.push_quietly(record) {
            record = back;
            std::thread::sleep(Duration::from_micros(200));
        }
    }

    /// Whether writing has failed (lock-free: the loop may ask every cycle). Recording stops,
    /// control goes on.
    pub fn failed(&self) -> bool {
        self.failure.failed.load(Ordering::Acquire)
    }

    /// The failure: the file and the cause (takes a lock: not for the real-time path).
    pub fn failure(&self) -> Option<String> {
        self.failure.message()
    }

    /// A handle on the failure for another thread (the status reporter).
    pub fn failure_handle(&self) -> Arc<Failure> {
        self.failure.clone()
    }

    /// Records dropped so far.
    pub fn dropped(&self) -> u64 {
        self.producer.dropped()
    }

    /// Stops the writer after it has written everything queued, and finalises the file.
    pub fn finish(self) -> Result<RecordingSummary, RecorderError> {
        drop(self.producer);
        self.thread.join().map_err(|_| RecorderError::ThreadDied)?
    }
}

impl Failure {
    /// Whether writing has failed.
    pub fn failed(&self) -> bool {
        self.failed.load(Ordering::Acquire)
    }

    /// The file and the cause, once writing has failed.
    pub fn message(&self) -> Option<String> {
        self.message
            .lock()
            .unwrap_or_else(|p| p.into_inner())
            .clone()
    }
}

/// A provisional end of file: a Footer record saying "no summary" (opcode 0x02, length 20, zero
/// summary start, offset start and CRC), then the end magic.
const PROVISIONAL_TAIL: [u8; 37] = {
    let mut tail = [0u8; 37];
    tail[0] = 0x02;
    tail[1] = 20;
    let mut i = 0;
    while i < 8 {
        tail[29 + i] = mcap::MAGIC[i];
        i += 1;
    }
    tail
};

/// The recording's file: what mcap writes is held until mcap flushes (at each chunk's end), then
/// written in one go followed by [`PROVISIONAL_TAIL`], and the position moved back over the tail
/// so the next write replaces it. Once `closing` is set the last flush writes no tail and cuts
/// the file at its real end.
struct TailedFile {
    file: BufWriter<File>,
    pending: Vec<u8>,
    closing: Arc<AtomicBool>,
}

impl std::io::Write for TailedFile {
    fn write(&mut self, buf: &[u8]) -> std::io::Result<usize> {
        self.pending.extend_from_slice(buf);
        Ok(buf.len())
    }

    fn flush(&mut self) -> std::io::Result<()> {
        use std::io::Seek;
        let closing = self.closing.load(Ordering::Acquire);
        if !closing {
            self.pending.extend_from_slice(&PROVISIONAL_TAIL);
        }
        self.file.write_all(&self.pending)?;
        self.file.flush()?;
        self.pending.clear();
        let file = self.file.get_mut();
        if closing {
            let end = file.stream_position()?;
            file.set_len(end)?;
        } else {
            file.seek(std::io::SeekFrom::Current(-(PROVISIONAL_TAIL.len() as i64)))?;
        }
        Ok(())
    }
}

struct Writer {
    mcap: mcap::Writer<NoSeek<TailedFile>>,
    closing: Arc<AtomicBool>,
    /// Wall clock at `t = 0`, ns since the Unix epoch.
    start_unix_ns: u64,
    chain: Chain,
    frames: LinkFrames,
    channels: [u16; CHANNELS],
    sequence: [u32; CHANNELS],
    /// The URDF names of the movable joints, base to tip.
    joint_names: Vec<String>,
    summary: RecordingSummary,
    tf_every: u64,
    states: u64,
    last_flush: Instant,
}

const INPUT: usize = 0;
const STATE: usize = 1;
const FEEDBACK: usize = 2;
const TF: usize = 3;
const DESCRIPTION: usize = 4;
const JOINT_STATES: usize = 5;
const JOINT_COMMANDS: usize = 6;
/// Channels of a recording.
const CHANNELS: usize = 7;

fn mcap_err(e: mcap::McapError) -> RecorderError {
    // The OS cause (ENOSPC, EIO, …) is in the source chain, not in mcap's own message.
    let mut text = e.to_string();
    let mut source = std::error::Error::source(&e);
    while let Some(cause) = source {
        text.push_str(": ");
        text.push_str(&cause.to_string());
        source = cause.source();
    }
    RecorderError::Mcap(text)
}

fn nanos(t: f64) -> u64 {
    (t.max(0.0) * 1e9).round() as u64
}

impl Writer {
    fn new(
        out: BufWriter<File>,
        chain: Chain,
        tf_every: u64,
        path: PathBuf,
    ) -> Result<Self, RecorderError> {
        let closing = Arc::new(AtomicBool::new(false));
        // Without seeking, mcap assembles each chunk in memory and writes it whole: a crash
        // never leaves a half-written chunk (with a placeholder length) for readers to trip on.
        let mut mcap = mcap::WriteOptions::new()
            .compression(Some(mcap::Compression::Zstd))
            .chunk_size(Some(256 * 1024))
            .profile("")
            .library(LIBRARY)
            .disable_seeking(true)
            .create(NoSeek::new(TailedFile {
                file: out,
                pending: Vec::with_capacity(512 * 1024),
                closing: closing.clone(),
            }))
            .map_err(mcap_err)?;
        let start_unix_ns = std::time::SystemTime::now()
            .duration_since(std::time::UNIX_EPOCH)
            .map_or(0, |d| d.as_nanos() as u64);
        mcap.write_metadata(&mcap::records::Metadata {
            name: RECORDING_METADATA.into(),
            metadata: BTreeMap::from([
                ("start_time_unix_ns".to_owned(), start_unix_ns.to_string()),
                ("writer".to_owned(), LIBRARY.to_owned()),
            ]),
        })
        .map_err(mcap_err)?;
        let urdf = chain.urdf().as_bytes().to_vec();
        mcap.attach(&mcap::Attachment {
            log_time: 0,
            create_time: 0,
            name: "robot_description.urdf".into(),
            media_type: "application/xml".into(),
            data: urdf.into(),
        })
        .map_err(mcap_err)?;
        let mut meta = BTreeMap::new();
        meta.insert("robot_description".to_owned(), chain.urdf().to_owned());
        meta.insert("base_link".to_owned(), chain.base_link().to_owned());
        meta.insert("tip_link".to_owned(), chain.tip_link().to_owned());
        mcap.write_metadata(&mcap::records::Metadata {
            name: "robot_description".into(),
            metadata: meta,
        })
        .map_err(mcap_err)?;
        let mut channels = [0u16; CHANNELS];
        for (i, (topic, schema_name, schema)) in channel_schemas().into_iter().enumerate() {
            let schema_id = mcap
                .add_schema(schema_name, "jsonschema", schema.as_bytes())
                .map_err(mcap_err)?;
            channels[i] = mcap
                .add_channel(schema_id, topic, "json", &BTreeMap::new())
                .map_err(mcap_err)?;
        }
        let joint_names = chain.joints().iter().map(|j| j.name.clone()).collect();
        let mut writer = Writer {
            mcap,
            closing,
            start_unix_ns,
            frames: LinkFrames::new(&chain),
            chain,
            channels,
            sequence: [0; CHANNELS],
            joint_names,
            summary: RecordingSummary {
                path,
                ..Default::default()
            },
            tf_every,
            states: 0,
            last_flush: Instant::now(),
        };
        let urdf = json!({ "data": writer.chain.urdf() });
        writer.write(DESCRIPTION, 0.0, &urdf)?;
        // On disk at once: a crash in the first interval still leaves a readable file.
        writer.mcap.flush().map_err(mcap_err)?;
        Ok(writer)
    }

    /// Log time of session time `t`: the recording's start on the wall clock plus `t`, ns.
    fn log_time(&self, t: f64) -> u64 {
        self.start_unix_ns + nanos(t)
    }

    /// The `{sec, nsec}` stamp of session time `t`: its log time, split exactly.
    fn stamp(&self, t: f64) -> serde_json::Value {
        let ns = self.log_time(t);
        json!({ "sec": ns / 1_000_000_000, "nsec": ns % 1_000_000_000 })
    }

    fn write(
        &mut self,
        channel: usize,
        t: f64,
        value: &serde_json::Value,
    ) -> Result<(), RecorderError> {
        let data = serde_json::to_vec(value).map_err(|e| RecorderError::Mcap(e.to_string()))?;
        self.sequence[channel] += 1;
        let header = mcap::records::MessageHeader {
            channel_id: self.channels[channel],
            sequence: self.sequence[channel],
            log_time: self.log_time(t),
            publish_time: self.log_time(t),
        };
        self.mcap
            .write_to_known_channel(&header, &data)
            .map_err(mcap_err)?;
        match channel {
            INPUT => self.summary.input += 1,
            STATE => self.summary.state += 1,
            FEEDBACK => self.summary.feedback += 1,
            TF => self.summary.tf += 1,
            _ => {}
        }
        Ok(())
    }

    fn run(&mut self, consumer: &mut Consumer<Record>) -> Result<(), RecorderError> {
        loop {
            let mut idle = true;
            while let Some(record) = consumer.pop() {
                idle = false;
                self.handle(&record)?;
            }
            if self.last_flush.elapsed() >= FLUSH_INTERVAL {
                self.mcap.flush().map_err(mcap_err)?;
                self.last_flush = Instant::now();
            }
            if idle {
                if consumer.producer_gone() {
                    // Drain what was pushed between the last pop and the producer leaving.
                    while let Some(record) = consumer.pop() {
                        self.handle(&record)?;
                    }
                    return Ok(());
                }
                std::thread::sleep(Duration::from_millis(2));
            }
        }
    }

    fn handle(&mut self, record: &Record) -> Result<(), RecorderError> {
        match record {
            Record::Input { t, msg } => {
                let mut v =
                    serde_json::to_value(msg).map_err(|e| RecorderError::Mcap(e.to_string()))?;
                v["received"] = json!(t);
                self.write(INPUT, *t, &v)
            }
            Record::State(s) => {
                let mut v =
                    serde_json::to_value(s).map_err(|e| RecorderError::Mcap(e.to_string()))?;
                v["mode_name"] = json!(Mode::from_code(s.mode).map_or("unknown", Mode::as_str));
                v["status_name"] =
                    json!(StatusCode::from_code(s.status).map_or("unknown", StatusCode::as_str));
                self.write(STATE, s.t, &v)?;
                let (measured, commanded) = self.joint_states(s);
                self.write(JOINT_STATES, s.t, &measured)?;
                self.write(JOINT_COMMANDS, s.t, &commanded)?;
                if self.states % self.tf_every == 0 {
                    let tf = self.transforms(s);
                    self.write(TF, s.t, &tf)?;
                }
                self.states += 1;
                Ok(())
            }
            Record::Feedback(f) => {
                let v = serde_json::to_value(f).map_err(|e| RecorderError::Mcap(e.to_string()))?;
                self.write(FEEDBACK, f.t, &v)
            }
        }
    }

    /// `sensor_msgs/JointState`-shaped messages of a state: the measured joints (position,
    /// velocity, and effort when the backend measures torques — an all-zero torque means it does
    /// not, and the effort is left empty as ROS does) and the commanded positions; exactly `dof`
    /// entries, named as in the URDF.
    fn joint_states(&self, s: &RobotStateMsg) -> (serde_json::Value, serde_json::Value) {
        let n = (s.dof as usize).min(self.joint_names.len()).min(s.q.len());
        let header = json!({ "stamp": self.stamp(s.t), "frame_id": "" });
        let names = &self.joint_names[..n];
        let measured_effort = s.torque[..n].iter().any(|&t| t != 0.0);
        let effort: &[f64] = if measured_effort { &s.torque[..n] } else { &[] };
        let measured = json!({
            "header": header,
            "name": names,
            "position": &s.q[..n],
            "velocity": &s.qd[..n],
            "effort": effort,
        });
        let empty: &[f64] = &[];
        let commanded = json!({
            "header": header,
            "name": names,
            "position": &s.q_cmd[..n],
            "velocity": empty,
            "effort": empty,
        });
        (measured, commanded)
    }

    /// `foxglove.FrameTransforms`: parent → child for every link, from FK of the measured joints.
    fn transforms(&mut self, s: &RobotStateMsg) -> serde_json::Value {
        let n = self.chain.dof();
        if self.chain.link_frames(&s.q[..n], &mut self.frames).is_err() {
            return json!({ "transforms": [] });
        }
        let stamp = self.stamp(s.t);
        let mut parent_name = self.chain.base_link().to_owned();
        let mut parent = IsometryMatrix3::identity();
        let mut list = Vec::with_capacity(self.frames.len());
        for (frame, name) in self.frames.as_slice().iter().zip(self.chain.link_names()) {
            let local = parent.inverse() * frame;
            let q = UnitQuaternion::from_rotation_matrix(&local.rotation);
            let t = local.translation.vector;
            list.push(json!({
                "timestamp": stamp,
                "parent_frame_id": parent_name,
                "child_frame_id": name,
                "translation": { "x": t.x, "y": t.y, "z": t.z },
                "rotation": { "x": q.i, "y": q.j, "z": q.k, "w": q.w },
            }));
            parent = *frame;
            parent_name = name.to_owned();
        }
        json!({ "transforms": list })
    }

    fn finish(&mut self, dropped: u64) -> Result<RecordingSummary, RecorderError> {
        self.summary.dropped = dropped;
        self.closing.store(true, Ordering::Release);
        self.mcap.finish().map_err(mcap_err)?;
        Ok(self.summary.clone())
    }
}

/// `(topic, schema name, JSON schema)` of every channel a recording has.
pub fn channel_schemas() -> [(&'static str, &'static str, String); CHANNELS] {
    let number = json!({ "type": "number" });
    let integer = json!({ "type": "integer" });
    let numbers = json!({ "type": "array", "items": { "type": "number" } });
    let integers = json!({ "type": "array", "items": { "type": "integer" } });
    let object = |props: Vec<(&str, serde_json::Value)>| {
        let map: serde_json::Map<String, serde_json::Value> =
            props.into_iter().map(|(k, v)| (k.to_owned(), v)).collect();
        json!({ "type": "object", "properties": map })
    };
    let hand = object(vec![
        ("position", numbers.clone()),
        ("orientation", numbers.clone()),
        ("trigger", number.clone()),
        ("grip", number.clone()),
        ("buttons", integer.clone()),
        ("tracked", integer.clone()),
    ]);
    let input = object(vec![
        ("seq", integer.clone()),
        ("timestamp", number.clone()),
        ("client_id", integer.clone()),
        ("right", hand.clone()),
        ("left", hand),
        ("group", integer.clone()),
        ("flags", integer.clone()),
        ("received", number.clone()),
    ]);
    let mut state_props = vec![];
    for k in [
        "cycle",
        "input_seq",
        "dof",
        "mode",
        "status",
        "status_joint",
        "has_target",
        "collision",
        "overruns",
        "inputs_received",
        "clients_seen",
        "owner",
        "has_owner",
        "refused_inputs",
        "flags",
        "fault",
        "has_robot_report",
        "robot_session",
        "robot_quality",
        "robot_safety",
        "robot_drives_active",
        "has_redundancy",
        "clearance_state",
        "has_closest",
    ] {
        state_props.push((k, integer.clone()));
    }
    for k in ["status_pair", "closest_pair"] {
        state_props.push((k, integers.clone()));
    }
    for k in [
        "t",
        "sigma_min",
        "sigma_min_position",
        "twist",
        "direction",
        "period_error",
        "compute_time",
        "robot_tracking",
        "robot_redundancy",
        "closest_distance",
    ] {
        state_props.push((k, number.clone()));
    }
    for k in [
        "q",
        "qd",
        "q_cmd",
        "flange_position",
        "flange_orientation",
        "target_position",
        "target_orientation",
        "torque",
        "external_torque",
        "closest_point_a",
        "closest_point_b",
    ] {
        state_props.push((k, numbers.clone()));
    }
    let feedback = object(vec![
        ("cycle", integer.clone()),
        ("t", number.clone()),
        ("dof", integer.clone()),
        ("groups", integer.clone()),
        ("normalized", numbers.clone()),
        ("joint_state", integers.clone()),
        ("color", integers.clone()),
        ("hints", integers.clone()),
        ("singular", integer.clone()),
        ("haptic_hand", integer.clone()),
        ("haptic_amplitude", number.clone()),
        ("haptic_duration", number.clone()),
        ("group_residuals", numbers),
        ("clearance_state", integer.clone()),
        ("clearance_color", integer.clone()),
    ]);
    let time = object(vec![("sec", integer.clone()), ("nsec", integer)]);
    let vec3 = object(vec![
        ("x", number.clone()),
        ("y", number.clone()),
        ("z", number.clone()),
    ]);
    let quat = object(vec![
        ("x", number.clone()),
        ("y", number.clone()),
        ("z", number.clone()),
        ("w", number),
    ]);
    let transform = object(vec![
        ("timestamp", time),
        ("parent_frame_id", json!({ "type": "string" })),
        ("child_frame_id", json!({ "type": "string" })),
        ("translation", vec3),
        ("rotation", quat),
    ]);
    let tf = object(vec![(
        "transforms",
        json!({ "type": "array", "items": transform }),
    )]);
    [
        ("/input", "selfmotion.OperatorInput", input.to_string()),
        (
            "/state",
            "selfmotion.RobotState",
            object(state_props).to_string(),
        ),
        ("/feedback", "selfmotion.Feedback", feedback.to_string()),
        ("/tf", "foxglove.FrameTransforms", tf.to_string()),
        (
            "/robot_description",
            "std_msgs/msg/String",
            json!({
                "type": "object",
                "properties": { "data": { "type": "string", "description": "The robot's URDF (XML)" } },
                "required": ["data"],
            })
            .to_string(),
        ),
        (
            "/joint_states",
            "sensor_msgs/msg/JointState",
            joint_state_schema("measured joints: position rad, velocity rad/s, effort N·m (empty when not measured)"),
        ),
        (
            "/joint_commands",
            "sensor_msgs/msg/JointState",
            joint_state_schema("commanded joint positions, rad (velocity and effort empty)"),
        ),
    ]
}

/// JSON schema of a `sensor_msgs/msg/JointState`-shaped message.
fn joint_state_schema(description: &str) -> String {
    let numbers =
        |d: &str| json!({ "type": "array", "items": { "type": "number" }, "description": d });
    json!({
        "type": "object",
        "description": description,
        "properties": {
            "header": {
                "type": "object",
                "properties": {
                    "stamp": {
                        "type": "object",
                        "properties": {
                            "sec": { "type": "integer", "minimum": 0 },
                            "nsec": { "type": "integer", "minimum": 0, "maximum": 999_999_999 },
                        },
                        "required": ["sec", "nsec"],
                        "description": "time since the Unix epoch",
                    },
                    "frame_id": { "type": "string" },
                },
                "required": ["stamp", "frame_id"],
            },
            "name": { "type": "array", "items": { "type": "string" }, "description": "URDF joint names, base to tip" },
            "position": numbers("rad, one per name"),
            "velocity": numbers("rad/s, one per name or empty"),
            "effort": numbers("N·m, one per name or empty"),
        },
        "required": ["header", "name", "position", "velocity", "effort"],
    })
    .to_string()
}
