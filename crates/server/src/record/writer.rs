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
use thiserror::Error;

use selfmotion_kinematics::Chain;

use super::encode::{CHANNELS, Channel, Encoder, Record, Scene};
use super::messages::{
    FOXGLOVE_FRAME_TRANSFORMS, FOXGLOVE_LOG, FOXGLOVE_SCENE_UPDATE, FeedbackRecord, InputRecord,
    JointState, RobotDescription, StateRecord, schema_for,
};
use super::ring::{Consumer, Producer, ring};

/// How often the writer writes a chunk to disk at the latest (the most a crash loses).
pub const FLUSH_INTERVAL: Duration = Duration::from_millis(100);

/// Name of the MCAP metadata record describing the recording itself: `start_time_unix_ns` (the
/// wall clock at `t = 0`), `writer` (selfmotion and its version).
pub const RECORDING_METADATA: &str = "selfmotion.recording";

/// The MCAP header's `library` and the [`RECORDING_METADATA`] `writer`.
pub const LIBRARY: &str = concat!("selfmotion ", env!("CARGO_PKG_VERSION"));

/// Name of the MCAP metadata record with the caller's key/value pairs (study, participant, …).
pub const SESSION_METADATA: &str = "selfmotion.session";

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

/// How to record: the ring, the `/tf` rate, the session metadata, the scene, a first note.
#[derive(Debug, Clone, PartialEq)]
#[non_exhaustive]
pub struct RecordingSetup {
    /// Records the ring between the loop and the writer holds.
    pub capacity: usize,
    /// `/tf` is written for every `tf_every`-th state (at least 1).
    pub tf_every: u64,
    /// Key/value pairs (participant, condition, trial, …) for the [`SESSION_METADATA`] record,
    /// written when not empty.
    pub metadata: BTreeMap<String, String>,
    /// What `/scene` draws (obstacles, a scenario's path and spheres, the floor).
    pub scene: Scene,
    /// A `/log` message at the start (what this recording is: a demo condition, a trial).
    pub note: Option<String>,
    /// The session time when recording starts, s (a recording of a run already going: the
    /// demo's later conditions). Its first messages are stamped with the wall clock now, and
    /// `start_time_unix_ns` is the wall clock at session time 0.
    pub session_time: f64,
}

impl RecordingSetup {
    /// A ring of `capacity` records and `/tf` every `tf_every`-th state; no metadata, an empty
    /// scene, no note.
    pub fn new(capacity: usize, tf_every: u64) -> Self {
        RecordingSetup {
            capacity,
            tf_every,
            metadata: BTreeMap::new(),
            scene: Scene::default(),
            note: None,
            session_time: 0.0,
        }
    }

    /// Starting at session time `t`, s.
    pub fn session_time(mut self, t: f64) -> Self {
        self.session_time = if t.is_finite() { t.max(0.0) } else { 0.0 };
        self
    }

    /// With the session metadata.
    pub fn metadata(mut self, metadata: BTreeMap<String, String>) -> Self {
        self.metadata = metadata;
        self
    }

    /// With a scene.
    pub fn scene(mut self, scene: Scene) -> Self {
        self.scene = scene;
        self
    }

    /// With a note at the start.
    pub fn note(mut self, note: impl Into<String>) -> Self {
        self.note = Some(note.into());
        self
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
        Self::start_with(path, chain, &RecordingSetup::new(capacity, tf_every))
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
        let setup = RecordingSetup::new(capacity, tf_every).metadata(metadata.clone());
        Self::start_with(path, chain, &setup)
    }

    /// Creates `path` and starts the writer thread as `setup` says.
    pub fn start_with(
        path: &Path,
        chain: &Chain,
        setup: &RecordingSetup,
    ) -> Result<Self, RecorderError> {
        let file = File::create(path).map_err(|source| RecorderError::Create {
            path: path.to_owned(),
            source,
        })?;
        let mut writer = Writer::new(BufWriter::new(file), chain, setup, path.to_owned())?;
        let (producer, mut consumer) = ring::<Record>(setup.capacity);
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
                        writer.sink.summary.path.display()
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

/// The MCAP side of the writer: the file, its channels, and what was written.
struct Sink {
    mcap: mcap::Writer<NoSeek<TailedFile>>,
    channels: [u16; CHANNELS],
    sequence: [u32; CHANNELS],
    summary: RecordingSummary,
}

struct Writer {
    sink: Sink,
    closing: Arc<AtomicBool>,
    encoder: Encoder,
    last_flush: Instant,
}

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

/// The wall clock now, ns since the Unix epoch.
pub(crate) fn unix_now_ns() -> u64 {
    std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map_or(0, |d| d.as_nanos() as u64)
}

impl Writer {
    fn new(
        out: BufWriter<File>,
        chain: &Chain,
        setup: &RecordingSetup,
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
        let t0 = setup.session_time;
        let start_unix_ns = unix_now_ns().saturating_sub((t0 * 1e9).round() as u64);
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
            log_time: start_unix_ns,
            create_time: start_unix_ns,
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
        if !setup.metadata.is_empty() {
            mcap.write_metadata(&mcap::records::Metadata {
                name: SESSION_METADATA.into(),
                metadata: setup.metadata.clone(),
            })
            .map_err(mcap_err)?;
        }
        let mut channels = [0u16; CHANNELS];
        for (i, (topic, schema_name, schema)) in channel_schemas().into_iter().enumerate() {
            let schema_id = mcap
                .add_schema(schema_name, "jsonschema", schema.as_bytes())
                .map_err(mcap_err)?;
            channels[i] = mcap
                .add_channel(schema_id, topic, "json", &BTreeMap::new())
                .map_err(mcap_err)?;
        }
        let mut sink = Sink {
            mcap,
            channels,
            sequence: [0; CHANNELS],
            summary: RecordingSummary {
                path,
                ..Default::default()
            },
        };
        let mut encoder = Encoder::new(chain, start_unix_ns, setup.tf_every);
        let mut out = |c, log_time, data: &[u8]| sink.write(c, log_time, data);
        encoder.description(t0, &mut out)?;
        encoder.scene(t0, &setup.scene, &mut out)?;
        if let Some(note) = &setup.note {
            encoder.log(t0, 2, note, &mut out)?;
        }
        // On disk at once: a crash in the first interval still leaves a readable file.
        sink.mcap.flush().map_err(mcap_err)?;
        Ok(Writer {
            sink,
            closing,
            encoder,
            last_flush: Instant::now(),
        })
    }

    fn run(&mut self, consumer: &mut Consumer<Record>) -> Result<(), RecorderError> {
        loop {
            let mut idle = true;
            while let Some(record) = consumer.pop() {
                idle = false;
                self.handle(&record)?;
            }
            if self.last_flush.elapsed() >= FLUSH_INTERVAL {
                self.sink.mcap.flush().map_err(mcap_err)?;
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
        let sink = &mut self.sink;
        self.encoder
            .record(record, &mut |c, log_time, data: &[u8]| {
                sink.write(c, log_time, data)
            })
    }

    fn finish(&mut self, dropped: u64) -> Result<RecordingSummary, RecorderError> {
        self.sink.summary.dropped = dropped;
        self.closing.store(true, Ordering::Release);
        self.sink.mcap.finish().map_err(mcap_err)?;
        Ok(self.sink.summary.clone())
    }
}

impl Sink {
    fn write(&mut self, channel: Channel, log_time: u64, data: &[u8]) -> Result<(), RecorderError> {
        let i = channel as usize;
        self.sequence[i] += 1;
        let header = mcap::records::MessageHeader {
            channel_id: self.channels[i],
            sequence: self.sequence[i],
            log_time,
            publish_time: log_time,
        };
        self.mcap
            .write_to_known_channel(&header, data)
            .map_err(mcap_err)?;
        match channel {
            Channel::Input => self.summary.input += 1,
            Channel::State => self.summary.state += 1,
            Channel::Feedback => self.summary.feedback += 1,
            Channel::Tf => self.summary.tf += 1,
            _ => {}
        }
        Ok(())
    }
}

/// `(topic, schema name, JSON schema)` of every channel a recording has, in [`Channel`] order:
/// our own generated from the Rust types, Foxglove's as Foxglove publishes them.
pub fn channel_schemas() -> [(&'static str, &'static str, String); CHANNELS] {
    [
        (
            "/input",
            "selfmotion.OperatorInput",
            schema_for::<InputRecord>(),
        ),
        (
            "/state",
            "selfmotion.RobotState",
            schema_for::<StateRecord>(),
        ),
        (
            "/feedback",
            "selfmotion.Feedback",
            schema_for::<FeedbackRecord>(),
        ),
        (
            "/tf",
            "foxglove.FrameTransforms",
            FOXGLOVE_FRAME_TRANSFORMS.to_owned(),
        ),
        (
            "/robot_description",
            "std_msgs/msg/String",
            schema_for::<RobotDescription<'static>>(),
        ),
        (
            "/joint_states",
            "sensor_msgs/msg/JointState",
            schema_for::<JointState<'static>>(),
        ),
        (
            "/joint_commands",
            "sensor_msgs/msg/JointState",
            schema_for::<JointState<'static>>(),
        ),
        (
            "/scene",
            "foxglove.SceneUpdate",
            FOXGLOVE_SCENE_UPDATE.to_owned(),
        ),
        ("/log", "foxglove.Log", FOXGLOVE_LOG.to_owned()),
    ]
}
