//! `selfmotion demo`: the thesis scenario twice on the simulated arm.

use std::path::PathBuf;

use crate::config::BackendKind;

use super::common::{backend, load_config};

/// Run the thesis scenario twice on the simulated arm (end-effector only; with the null-space adjustment).
#[derive(clap::Args)]
pub struct Args {
    /// Record to this MCAP file.
    #[arg(long)]
    record: Option<PathBuf>,
    /// Print the summary as JSON on stdout.
    #[arg(long)]
    json: bool,
    /// Configuration file (TOML).
    #[arg(long)]
    config: Option<PathBuf>,
    /// Backend: rapier (default) or kinematic.
    #[arg(long, value_parser = backend)]
    backend: Option<BackendKind>,
}

/// Runs the demo and prints its summary.
pub fn run(args: Args) -> Result<(), String> {
    let mut c = load_config(args.config.as_ref())?;
    if let Some(b) = args.backend {
        c.backend = b;
    }
    let summary =
        crate::apps::demo::run_demo(&c, args.record.as_deref()).map_err(|e| e.to_string())?;
    if args.json {
        println!(
            "{}",
            serde_json::to_string_pretty(&summary).map_err(|e| e.to_string())?
        );
    } else {
        print!("{summary}");
    }
    Ok(())
}
