//! `selfmotion fri-sim`: a simulated KUKA controller speaking FRI, for `serve --backend fri`.

use std::path::PathBuf;

use crate::apps::fri_sim::{FriSimOptions, fri_sim};
use crate::config::BackendKind;
use crate::robot::fri::Framing;

use super::common::{backend, duration, load_config};

/// Run a simulated KUKA controller (the robot side of FRI over UDP) for `serve --backend fri`:
/// its session state machine, connection quality from the client's replies, injected loss,
/// latency and jitter, and the controller's own command checks.
#[derive(clap::Args)]
pub struct Args {
    /// Configuration file (TOML): the robot and its start pose; `[fri] bind` is where the
    /// client listens (the simulator sends there unless `--client` says otherwise).
    #[arg(long)]
    config: Option<PathBuf>,
    /// The client's address (default: `[fri] bind` of the configuration, on 127.0.0.1).
    #[arg(long)]
    client: Option<std::net::SocketAddr>,
    /// The controller's own port, which it sends from (a cabinet sends from the robot app's
    /// port; an SDK client given the robot's host expects that port). Give another one when
    /// the client listens on 30200 of the same address.
    #[arg(long, default_value_t = 30200)]
    port: u16,
    /// The controller's own address (on one machine, e.g. 127.0.0.2 beside a client on
    /// 127.0.0.1, both may use port 30200).
    #[arg(long, default_value = "127.0.0.1")]
    host: std::net::IpAddr,
    /// The simulated arm: kinematic (default) or rapier.
    #[arg(long, value_parser = backend)]
    backend: Option<BackendKind>,
    /// Send period, ms (1–10).
    #[arg(long, default_value_t = 1)]
    period_ms: u32,
    /// FRI version of the framing: 1 (bare, also 2.5) or 2.7 (length + CRC).
    #[arg(long, default_value = "2.7")]
    version: String,
    /// Probability that a datagram is lost, each way (0..1).
    #[arg(long, default_value_t = 0.0)]
    loss: f64,
    /// Apply the loss only from this time on, s (with --loss-for).
    #[arg(long)]
    loss_at: Option<f64>,
    /// How long the loss lasts from --loss-at, s.
    #[arg(long, default_value_t = 1.0)]
    loss_for: f64,
    /// Added latency of the client's replies, ms.
    #[arg(long, default_value_t = 0.0)]
    latency_ms: f64,
    /// Jitter on the latency, ± ms.
    #[arg(long, default_value_t = 0.0)]
    jitter_ms: f64,
    /// A reply later than this counts as late for the quality, ms (default: the send period).
    #[arg(long)]
    late_after_ms: Option<f64>,
    /// Trigger an E-stop (safety stop 0) at this time, s.
    #[arg(long)]
    estop_at: Option<f64>,
    /// How long the E-stop lasts, s.
    #[arg(long, default_value_t = 1.0)]
    estop_for: f64,
    /// The robot app closes the FRI session (IDLE) at this time, s; the simulator goes on
    /// sending IDLE until it stops.
    #[arg(long)]
    close_after: Option<f64>,
    /// Random seed for loss and jitter.
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// Stop after this many seconds (default: until SIGINT/SIGTERM).
    #[arg(long)]
    duration: Option<f64>,
}

/// Runs the simulated controller and prints its summary.
pub fn run(args: Args) -> Result<(), String> {
    // Only SIGINT and SIGTERM stop the simulator, from before its start line on.
    crate::apps::signals::handle_termination();
    let mut c = load_config(args.config.as_ref())?;
    c.backend = args.backend.unwrap_or(BackendKind::Kinematic);
    let framing = match args.version.as_str() {
        "1" | "1.x" | "2.5" => Framing::Bare,
        "2.7" => Framing::Framed,
        v => return Err(format!("--version {v}: use 1 (also 2.5) or 2.7")),
    };
    let client = match args.client {
        Some(a) => a,
        None => {
            let bind: std::net::SocketAddr = c.fri.bind.parse().map_err(|_| "fri.bind")?;
            std::net::SocketAddr::from(([127, 0, 0, 1], bind.port()))
        }
    };
    let options = FriSimOptions {
        client,
        bind: std::net::SocketAddr::new(args.host, args.port),
        period_ms: args.period_ms,
        framing,
        loss: args.loss,
        loss_window: args.loss_at.map(|at| (at, args.loss_for)),
        latency_ms: args.latency_ms,
        jitter_ms: args.jitter_ms,
        late_after_ms: args.late_after_ms,
        estop_at: args.estop_at,
        estop_for: args.estop_for,
        close_after: args.close_after,
        duration: duration(args.duration)?,
        seed: args.seed,
    };
    println!(
        "fri-sim: {} arm, {} ms, {:?} framing, sending from {} to {client}",
        c.backend, args.period_ms, framing, options.bind
    );
    let summary = fri_sim(&c, &options).map_err(|e| e.to_string())?;
    println!("{summary}");
    Ok(())
}
