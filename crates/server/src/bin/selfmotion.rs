//! The `selfmotion` binary: the command line of [`selfmotion_server::cli`], which maps every
//! subcommand's outcome to the exit code returned here.

use std::process::ExitCode;

fn main() -> ExitCode {
    ExitCode::from(selfmotion_server::cli::main(std::env::args_os()))
}
