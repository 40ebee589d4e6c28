//! `selfmotion probe`: smoke-test a running server as an operator client.

use std::path::PathBuf;

use super::common::load_config;

/// Smoke-test a running server: publish operator inputs (right clutch pressed, the hand moving
/// on a 2 cm circle) and report how many were acknowledged and the input → state latency.
#[derive(clap::Args)]
pub struct Args {
    /// Configuration file (TOML) naming the services.
    #[arg(long)]
    config: Option<PathBuf>,
    /// How long to publish, seconds.
    #[arg(long, default_value_t = 3.0)]
    seconds: f64,
    /// Inputs per second.
    #[arg(long, default_value_t = 1000.0)]
    rate: f64,
    /// Client id to send.
    #[arg(long, default_value_t = 1)]
    client_id: u64,
}

/// Probes and prints the report.
pub fn run(args: Args) -> Result<(), String> {
    let c = load_config(args.config.as_ref())?;
    let report = crate::apps::probe::probe(&c.services, args.seconds, args.rate, args.client_id)
        .map_err(|e| e.to_string())?;
    println!("{report}");
    Ok(())
}
