//! `selfmotion console`: the operator console's gateway for a server on the same machine.

use std::path::PathBuf;

use super::common::{ConsoleArgs, duration, load_config};

/// Serve the operator console (the WebXR/desktop page and its WebSocket gateway) for a server
/// running on the same machine.
#[derive(clap::Args)]
pub struct Args {
    /// Configuration file (TOML) naming the services and the robot.
    #[arg(long)]
    config: Option<PathBuf>,
    /// Stop after this many seconds (default: run until a signal).
    #[arg(long)]
    duration: Option<f64>,
    #[command(flatten)]
    console_args: ConsoleArgs,
}

/// Runs the gateway until `--duration`, SIGINT or SIGTERM.
pub fn run(args: Args) -> Result<(), String> {
    // Only SIGINT and SIGTERM stop the gateway; other signals are ignored — from the start, so a
    // signal sent after the start line below is always handled that way.
    crate::apps::signals::handle_termination();
    let c = load_config(args.config.as_ref())?;
    let max = duration(args.duration)?;
    let _console = args.console_args.start(&c)?;
    println!(
        "console: relaying to the server on `{}` (start it with `selfmotion serve`)",
        c.services.input
    );
    let start = std::time::Instant::now();
    loop {
        std::thread::sleep(std::time::Duration::from_millis(50));
        if crate::apps::signals::stop_requested() || max.is_some_and(|m| start.elapsed() >= m) {
            println!("console stopped");
            return Ok(());
        }
    }
}
