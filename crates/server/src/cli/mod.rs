//! The `selfmotion` command line: one file per subcommand; this file alone maps their outcomes
//! to exit codes. The `selfmotion` binary and the Python package's `selfmotion` console script
//! (`selfmotion._native.main`) both run [`main`]:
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

use std::ffi::OsString;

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

/// Runs the command line on `args` (the first is the program name, as in `std::env::args_os`)
/// and returns the exit code; messages go to stdout and stderr.
///
/// ```
/// // `--version` prints and succeeds without doing anything else.
/// assert_eq!(selfmotion_server::cli::main(["selfmotion", "--version"]), 0);
/// assert_eq!(selfmotion_server::cli::main(["selfmotion", "no-such-command"]), 2);
/// ```
pub fn main<I, T>(args: I) -> u8
where
    I: IntoIterator<Item = T>,
    T: Into<OsString> + Clone,
{
    let cli = match Cli::try_parse_from(args) {
        Ok(cli) => cli,
        Err(e) => {
            // Help and version are "errors" to clap that exit with 0.
            let _ = e.print();
            return u8::try_from(e.exit_code()).unwrap_or(2);
        }
    };
    let result = match cli.command {
        Command::Demo(args) => demo::run(args),
        Command::Serve(args) => match serve::run(args) {
            Ok(serve::Outcome::Done) => Ok(()),
            Ok(serve::Outcome::RecordingFailed) => return 3,
            Err(e) => Err(e),
        },
        Command::Console(args) => console::run(args),
        Command::Probe(args) => probe::run(args),
        Command::RobotSim(args) => robot_sim::run(args),
        Command::FriSim(args) => fri_sim::run(args),
        Command::Info(args) => info::run(args),
    };
    match result {
        Ok(()) => 0,
        Err(e) => {
            eprintln!("selfmotion: {e}");
            1
        }
    }
}
