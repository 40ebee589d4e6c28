//! `selfmotion`: the teleoperation server's command line. One file per subcommand; this file
//! alone maps their outcomes to exit codes:
//!
//! | code | meaning |
//! |---|---|
//! | 0 | success |
//! | 1 | failure, the reason on stderr (bad configuration, no server, refused by the server, …) |
//! | 2 | bad arguments (from clap) |
//! | 3 | `serve` stopped normally but its recording failed (the stop summary is printed) |

mod common;
mod console;
mod demo;
mod fri_sim;
mod info;
mod probe;
mod robot_sim;
mod serve;

use std::process::ExitCode;

use clap::{Parser, Subcommand};

#[derive(Parser)]
#[command(
    name = "selfmotion",
    version,
    about = "Real-time teleoperation of redundant arms with null-space self-motion control"
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    Demo(demo::Args),
    Serve(serve::Args),
    Console(console::Args),
    Probe(probe::Args),
    RobotSim(robot_sim::Args),
    FriSim(fri_sim::Args),
    Info(info::Args),
}

fn main() -> ExitCode {
    let result = match Cli::parse().command {
        Command::Demo(args) => demo::run(args),
        Command::Serve(args) => match serve::run(args) {
            Ok(serve::Outcome::Done) => Ok(()),
            Ok(serve::Outcome::RecordingFailed) => return ExitCode::from(3),
            Err(e) => Err(e),
        },
        Command::Console(args) => console::run(args),
        Command::Probe(args) => probe::run(args),
        Command::RobotSim(args) => robot_sim::run(args),
        Command::FriSim(args) => fri_sim::run(args),
        Command::Info(args) => info::run(args),
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("selfmotion: {e}");
            ExitCode::FAILURE
        }
    }
}
