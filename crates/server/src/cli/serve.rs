//! `selfmotion serve`: the control loop over iceoryx2.

use std::path::PathBuf;

use crate::apps::serve::ServeOptions;
use crate::config::BackendKind;

use super::common::{ConsoleArgs, backend, duration, load_config};

/// Run the control loop over iceoryx2 until SIGINT/SIGTERM.
#[derive(clap::Args)]
pub struct Args {
    /// Configuration file (TOML).
    #[arg(long)]
    config: Option<PathBuf>,
    /// Record to this MCAP file.
    #[arg(long)]
    record: Option<PathBuf>,
    /// Backend: rapier (default), kinematic or external.
    #[arg(long, value_parser = backend)]
    backend: Option<BackendKind>,
    /// Stop after this many seconds (default: run until a signal).
    #[arg(long)]
    duration: Option<f64>,
    /// Metadata for the recording, `KEY=VALUE` (repeatable): participant, condition, trial, …
    #[arg(long = "meta", value_name = "KEY=VALUE")]
    meta: Vec<String>,
    /// Also run the operator console's gateway (page + WebSocket) on its own threads.
    #[arg(long)]
    console: bool,
    /// Serve a live view for Foxglove (the Foxglove WebSocket protocol), the recording's channels.
    #[arg(long)]
    foxglove: bool,
    /// Where the live view listens (implies --foxglove; default 127.0.0.1:8765, Foxglove's).
    #[arg(long, value_name = "HOST:PORT")]
    foxglove_bind: Option<String>,
    #[command(flatten)]
    console_args: ConsoleArgs,
}

/// Serves until SIGINT/SIGTERM or `--duration`, then prints the stop summary (always, also when
/// the recording failed: that outcome is [`Outcome::RecordingFailed`]).
pub fn run(args: Args) -> Result<Outcome, String> {
    let mut c = load_config(args.config.as_ref())?;
    if let Some(b) = args.backend {
        c.backend = b;
    }
    for pair in &args.meta {
        let (k, v) = pair
            .split_once('=')
            .filter(|(k, _)| !k.is_empty())
            .ok_or_else(|| format!("--meta {pair:?} must be KEY=VALUE"))?;
        c.recording.metadata.insert(k.to_owned(), v.to_owned());
    }
    let max = duration(args.duration)?;
    // The gateway runs on its own threads; the loop never waits for it.
    let _console = if args.console {
        Some(args.console_args.start(&c)?)
    } else {
        None
    };
    let mut options = ServeOptions::new(args.record.as_deref(), max);
    if let Some(addr) = args
        .foxglove_bind
        .or_else(|| args.foxglove.then(|| "127.0.0.1:8765".to_owned()))
    {
        options = options.foxglove(addr);
    }
    let summary = crate::apps::serve::serve_with(&c, &options, |line| println!("{line}"))
        .map_err(|e| e.to_string())?;
    println!(
        "stopped after {} cycles: {} overruns, {} late cycles, {} stalls (longest {:.0} ms), {} inputs from {} clients",
        summary.cycles,
        summary.overruns,
        summary.late_cycles,
        summary.stalls,
        summary.longest_stall * 1e3,
        summary.inputs,
        summary.clients
    );
    if let Some(r) = summary.recording {
        println!("{r}");
    }
    if let Some(l) = summary.live {
        println!(
            "live view: {} messages published, {} records dropped",
            l.published, l.dropped
        );
    }
    Ok(match summary.recording_error {
        Some(e) => {
            eprintln!("selfmotion: {e}");
            Outcome::RecordingFailed
        }
        None => Outcome::Done,
    })
}

/// How a serve run ended.
pub enum Outcome {
    /// Stopped by a signal or `--duration`, everything written.
    Done,
    /// Stopped normally, but the recording could not be written to the end.
    RecordingFailed,
}
