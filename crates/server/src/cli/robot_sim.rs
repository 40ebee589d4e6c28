//! `selfmotion robot-sim`: a simulated robot in its own process for `serve --backend external`.

use std::path::PathBuf;

use crate::config::BackendKind;

use super::common::{backend, duration, load_config};

/// Run a simulated robot as a separate process for `serve --backend external`: it reads the
/// joint command service and publishes the joint state.
#[derive(clap::Args)]
pub struct Args {
    /// Configuration file (TOML): services, robot, rate; `backend` picks the simulation.
    #[arg(long)]
    config: Option<PathBuf>,
    /// Simulation: rapier (default) or kinematic.
    #[arg(long, value_parser = backend)]
    backend: Option<BackendKind>,
    /// Stop after this many seconds (default: run until a signal).
    #[arg(long)]
    duration: Option<f64>,
}

/// Runs the simulated robot until a signal or `--duration`.
pub fn run(args: Args) -> Result<(), String> {
    let mut c = load_config(args.config.as_ref())?;
    c.backend = args.backend.unwrap_or(BackendKind::Rapier);
    let max = duration(args.duration)?;
    let summary = crate::apps::robot_sim::robot_sim(&c, max, |line| println!("{line}"))
        .map_err(|e| e.to_string())?;
    println!(
        "robot-sim stopped after {} periods, {} commands rejected",
        summary.periods, summary.rejected
    );
    Ok(())
}
