//! The live view: the Foxglove WebSocket protocol (the `foxglove` crate's server), on a thread
//! of its own fed like the recorder — the loop copies fixed-size records into a lock-free ring
//! and never blocks; this thread encodes them exactly as the recording does
//! ([`Encoder`]) and publishes them on the same channels, schemas included.
//!
//! Foxglove (the app, or any client of the protocol) connects to `ws://ADDR`, subscribes to
//! what it shows, and sees the arm move on `/tf` with its geometry from `/robot_description`.
//! The protocol has no latched topics, so `/robot_description` and `/scene` are published again
//! whenever a client subscribes to them. Nothing is encoded for a channel no client subscribes
//! to. The server's tokio runtime has one worker thread, so a viewer costs the loop little.

use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::thread::JoinHandle;
use std::time::Duration;

use foxglove::websocket::{ChannelView, Client, ServerListener};
use foxglove::{Context, PartialMetadata, RawChannel, Schema, WebSocketServer};
use thiserror::Error;

use selfmotion_kinematics::Chain;

use super::encode::{CHANNELS, Channel, Encoder, Record, Scene};
use super::ring::{Consumer, Producer, ring};
use super::writer::{channel_schemas, unix_now_ns};
use crate::cycle::{CycleReport, CycleSink};
use crate::wire::OperatorInputMsg;

/// Why the live view could not start or stop.
#[derive(Debug, Error)]
#[non_exhaustive]
pub enum LiveError {
    /// The address is not `HOST:PORT`.
    #[error("live view address `{0}` is not HOST:PORT")]
    Address(String),
    /// The WebSocket server could not start (the port is taken, …).
    #[error("the Foxglove WebSocket server could not start on {addr}: {reason}")]
    Start {
        /// The address asked for.
        addr: String,
        /// What the server said.
        reason: String,
    },
    /// The live view's thread or runtime could not be created, or died.
    #[error("the live view thread: {0}")]
    Thread(String),
}

/// What the live view publishes besides the loop's records.
#[derive(Debug, Clone, PartialEq)]
#[non_exhaustive]
pub struct LiveSetup {
    /// Records the ring between the loop and the live thread holds.
    pub capacity: usize,
    /// `/tf` for every `tf_every`-th state.
    pub tf_every: u64,
    /// What `/scene` draws.
    pub scene: Scene,
}

impl LiveSetup {
    /// A ring of `capacity` records, `/tf` every `tf_every`-th state, `scene` on `/scene`.
    pub fn new(capacity: usize, tf_every: u64, scene: Scene) -> Self {
        LiveSetup {
            capacity,
            tf_every,
            scene,
        }
    }
}

/// What the live view sent, when it stops.
#[derive(Debug, Clone, Default, PartialEq, Eq, serde::Serialize)]
pub struct LiveSummary {
    /// Messages published (to at least one subscriber).
    pub published: u64,
    /// Records dropped because the ring was full.
    pub dropped: u64,
}

/// The loop's end of the live view.
pub struct LiveView {
    producer: Producer<Record>,
    thread: JoinHandle<LiveSummary>,
    port: u16,
    addr: String,
}

impl std::fmt::Debug for LiveView {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("LiveView")
            .field("addr", &self.addr)
            .field("port", &self.port)
            .finish()
    }
}

/// Sets a flag when a client subscribes to a latched channel.
struct Listener {
    latched: [u64; 2],
    resend: Arc<AtomicBool>,
}

impl ServerListener for Listener {
    fn on_subscribe(&self, _client: Client, channel: ChannelView) {
        if self.latched.contains(&u64::from(channel.id())) {
            self.resend.store(true, Ordering::Release);
        }
    }
}

/// Splits `HOST:PORT` (IPv6 hosts in brackets).
fn split_addr(addr: &str) -> Result<(String, u16), LiveError> {
    let bad = || LiveError::Address(addr.to_owned());
    let (host, port) = addr.rsplit_once(':').ok_or_else(bad)?;
    let port: u16 = port.parse().map_err(|_| bad())?;
    let host = host.trim_start_matches('[').trim_end_matches(']');
    if host.is_empty() {
        return Err(bad());
    }
    Ok((host.to_owned(), port))
}

impl LiveView {
    /// Starts the Foxglove WebSocket server on `addr` (`HOST:PORT`; port 0 picks a free one)
    /// and the thread that feeds it.
    pub fn start(addr: &str, chain: &Chain, setup: &LiveSetup) -> Result<Self, LiveError> {
        let (host, port) = split_addr(addr)?;
        let runtime = tokio::runtime::Builder::new_multi_thread()
            .worker_threads(1)
            .thread_name("selfmotion-foxglove")
            .enable_all()
            .build()
            .map_err(|e| LiveError::Thread(e.to_string()))?;
        let context = Context::new();
        let schemas = channel_schemas();
        let mut channels: Vec<Arc<RawChannel>> = Vec::with_capacity(CHANNELS);
        for (topic, name, schema) in schemas {
            let channel = context
                .channel_builder(topic)
                .message_encoding("json")
                .schema(Schema::new(name, "jsonschema", schema.into_bytes()))
                .build_raw()
                .map_err(|e| LiveError::Thread(e.to_string()))?;
            channels.push(channel);
        }
        let resend = Arc::new(AtomicBool::new(false));
        let listener = Listener {
            latched: [
                u64::from(channels[Channel::RobotDescription as usize].id()),
                u64::from(channels[Channel::Scene as usize].id()),
            ],
            resend: resend.clone(),
        };
        let server = WebSocketServer::new()
            .name(concat!("selfmotion ", env!("CARGO_PKG_VERSION")))
            .bind(host, port)
            .context(&context)
            .listener(Arc::new(listener))
            .tokio_runtime(runtime.handle())
            .start_blocking()
            .map_err(|e| LiveError::Start {
                addr: addr.to_owned(),
                reason: e.to_string(),
            })?;
        let port = server.port();
        let (producer, consumer) = ring::<Record>(setup.capacity);
        let mut feeder = Feeder {
            encoder: Encoder::new(chain, unix_now_ns(), setup.tf_every),
            channels,
            scene: setup.scene.clone(),
            resend,
            summary: LiveSummary::default(),
            t: 0.0,
        };
        let thread = std::thread::Builder::new()
            .name("selfmotion-live".into())
            .spawn(move || {
                let mut consumer = consumer;
                feeder.run(&mut consumer);
                server.stop().wait_blocking();
                drop(context);
                runtime.shutdown_timeout(Duration::from_secs(1));
                feeder.summary.dropped = consumer.dropped();
                feeder.summary
            })
            .map_err(|e| LiveError::Thread(e.to_string()))?;
        Ok(LiveView {
            producer,
            thread,
            port,
            addr: addr.to_owned(),
        })
    }

    /// The port the server listens on (the one asked for, or the one picked for port 0).
    pub fn port(&self) -> u16 {
        self.port
    }

    /// Queues a record; never blocks. A full ring drops it (counted).
    pub fn record(&mut self, record: Record) {
        let _ = self.producer.push(record);
    }

    /// Records dropped so far.
    pub fn dropped(&self) -> u64 {
        self.producer.dropped()
    }

    /// Stops the server after the thread has published what was queued.
    pub fn finish(self) -> Result<LiveSummary, LiveError> {
        drop(self.producer);
        self.thread
            .join()
            .map_err(|_| LiveError::Thread("the live view thread panicked".into()))
    }
}

/// The real-time loop's live view: every input, state and feedback, never blocking.
impl CycleSink for LiveView {
    fn input(&mut self, t: f64, input: &OperatorInputMsg) {
        self.record(Record::Input { t, msg: *input });
    }

    fn cycle(&mut self, report: &CycleReport) {
        self.record(Record::State(report.state));
        self.record(Record::Feedback(report.feedback));
    }
}

struct Feeder {
    encoder: Encoder,
    channels: Vec<Arc<RawChannel>>,
    scene: Scene,
    resend: Arc<AtomicBool>,
    summary: LiveSummary,
    /// Session time of the last record, s.
    t: f64,
}

impl Feeder {
    fn run(&mut self, consumer: &mut Consumer<Record>) {
        loop {
            let mut idle = true;
            if self.resend.swap(false, Ordering::AcqRel) {
                self.latched();
            }
            while let Some(record) = consumer.pop() {
                idle = false;
                self.t = match &record {
                    Record::Input { t, .. } => *t,
                    Record::State(s) => s.t,
                    Record::Feedback(f) => f.t,
                };
                // Nothing to encode when nobody listens.
                if self.channels.iter().any(|c| c.has_sinks()) {
                    let Feeder {
                        encoder,
                        channels,
                        summary,
                        ..
                    } = self;
                    let _ = encoder.record(&record, &mut |c, log_time, data: &[u8]| {
                        publish(channels, summary, c, log_time, data)
                    });
                }
            }
            if idle {
                if consumer.producer_gone() {
                    return;
                }
                // Nobody watching: wake up rarely (the ring holds seconds of records).
                let watched = self.channels.iter().any(|c| c.has_sinks());
                std::thread::sleep(Duration::from_millis(if watched { 2 } else { 20 }));
            }
        }
    }

    /// `/robot_description` and `/scene` again (a client subscribed to one of them).
    fn latched(&mut self) {
        let Feeder {
            encoder,
            channels,
            summary,
            scene,
            t,
            ..
        } = self;
        let mut out = |c, log_time, data: &[u8]| publish(channels, summary, c, log_time, data);
        let _ = encoder.description(*t, &mut out);
        let _ = encoder.scene(*t, scene, &mut out);
    }
}

fn publish(
    channels: &[Arc<RawChannel>],
    summary: &mut LiveSummary,
    channel: Channel,
    log_time: u64,
    data: &[u8],
) -> Result<(), std::convert::Infallible> {
    let c = &channels[channel as usize];
    if c.has_sinks() {
        c.log_with_meta(
            data,
            PartialMetadata {
                log_time: Some(log_time),
            },
        );
        summary.published += 1;
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn addresses_split_into_host_and_port() {
        assert_eq!(
            split_addr("127.0.0.1:8765").unwrap(),
            ("127.0.0.1".into(), 8765)
        );
        assert_eq!(split_addr("[::1]:0").unwrap(), ("::1".into(), 0));
        for bad in ["8765", "host:", ":8765", "host:99999", "host:port"] {
            assert!(
                matches!(split_addr(bad), Err(LiveError::Address(_))),
                "{bad}"
            );
        }
    }

    #[test]
    fn a_taken_port_is_a_start_error_naming_the_address() {
        let chain = Chain::iiwa7();
        let setup = LiveSetup::new(64, 10, Scene::default());
        let first = LiveView::start("127.0.0.1:0", &chain, &setup).unwrap();
        let addr = format!("127.0.0.1:{}", first.port());
        match LiveView::start(&addr, &chain, &setup) {
            Err(LiveError::Start { addr: a, .. }) => assert_eq!(a, addr),
            other => panic!("expected a start error, got {other:?}"),
        }
        assert_eq!(first.finish().unwrap().dropped, 0);
    }
}
