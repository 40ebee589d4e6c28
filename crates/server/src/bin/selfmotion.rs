//! `selfmotion`: the teleoperation server's command line.

use std::path::PathBuf;
use std::process::ExitCode;

use clap::{Parser, Subcommand};

use selfmotion_kinematics::{Chain, DEFAULT_BASE, DEFAULT_TIP, JointGroups};
use selfmotion_server::server_config::{BackendKind, ServerConfig};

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

/// Options of the console gateway.
#[derive(clap::Args, Clone)]
struct ConsoleArgs {
    /// Address to listen on; anything but localhost requires the access token printed in the URL.
    #[arg(long, default_value = "127.0.0.1:8080")]
    bind: std::net::SocketAddr,
    /// Directory of the built page (default: web/dist of this checkout).
    #[arg(long)]
    web: Option<PathBuf>,
    /// Access token to require (default: generated when binding off localhost, none on localhost).
    #[arg(long)]
    token: Option<String>,
}

impl ConsoleArgs {
    fn start(&self, config: &ServerConfig) -> Result<selfmotion_server::console::Console, String> {
        let options = selfmotion_server::console::ConsoleOptions {
            bind: self.bind,
            web: self.web.clone(),
            token: self.token.clone(),
            ..Default::default()
        };
        let console = selfmotion_server::console::Console::spawn(config, &options)
            .map_err(|e| e.to_string())?;
        println!("console: open {}", console.url());
        Ok(console)
    }
}

#[derive(Subcommand)]
enum Command {
    /// Run the thesis scenario twice on the simulated arm (end-effector only; with the null-space adjustment).
    Demo {
        /// Record to this MCAP file.
        #[arg(long)]
        record: Option<PathBuf>,
        /// Print the summary as JSON on stdout.
        #[arg(long)]
        json: bool,
        /// Configuration file (TOML).
        #[arg(long)]
        config: Option<PathBuf>,
        /// Backend (default: rapier).
        #[arg(long, value_enum)]
        backend: Option<BackendKind>,
    },
    /// Run the control loop over iceoryx2 until SIGINT/SIGTERM.
    Serve {
        /// Configuration file (TOML).
        #[arg(long)]
        config: Option<PathBuf>,
        /// Record to this MCAP file.
        #[arg(long)]
        record: Option<PathBuf>,
        /// Backend (default: rapier).
        #[arg(long, value_enum)]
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
        #[command(flatten)]
        console_args: ConsoleArgs,
    },
    /// Serve the operator console (the WebXR/desktop page and its WebSocket gateway) for a server
    /// running on the same machine.
    Console {
        /// Configuration file (TOML) naming the services and the robot.
        #[arg(long)]
        config: Option<PathBuf>,
        /// Stop after this many seconds (default: run until a signal).
        #[arg(long)]
        duration: Option<f64>,
        #[command(flatten)]
        console_args: ConsoleArgs,
    },
    /// Smoke-test a running server: publish operator inputs (right clutch pressed, the hand moving
    /// on a 2 cm circle) and report how many were acknowledged and the input → state latency.
    Probe {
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
    },
    /// Run a simulated robot as a separate process for `serve --backend external`: it reads the
    /// joint command service and publishes the joint state.
    RobotSim {
        /// Configuration file (TOML): services, robot, rate; `backend` picks the simulation.
        #[arg(long)]
        config: Option<PathBuf>,
        /// Simulation (default: rapier).
        #[arg(long, value_enum)]
        backend: Option<BackendKind>,
        /// Stop after this many seconds (default: run until a signal).
        #[arg(long)]
        duration: Option<f64>,
    },
    /// Print the robot model: joints, limits, groups, flange at the zero pose.
    Info {
        /// URDF file (default: the embedded iiwa 7).
        #[arg(long)]
        urdf: Option<PathBuf>,
        /// Base link.
        #[arg(long, default_value = DEFAULT_BASE)]
        base: String,
        /// Tip link.
        #[arg(long, default_value = DEFAULT_TIP)]
        tip: String,
    },
}

fn load_config(path: Option<&PathBuf>) -> Result<ServerConfig, String> {
    match path {
        Some(p) => ServerConfig::from_file(p).map_err(|e| e.to_string()),
        None => Ok(ServerConfig::default()),
    }
}

fn duration_arg(duration: Option<f64>) -> Result<Option<std::time::Duration>, String> {
    match duration {
        Some(d) if d.is_finite() && d > 0.0 => Ok(Some(std::time::Duration::from_secs_f64(d))),
        Some(d) => Err(format!(
            "--duration {d} must be a positive number of seconds"
        )),
        None => Ok(None),
    }
}

fn info(urdf: Option<PathBuf>, base: &str, tip: &str) -> Result<(), String> {
    let chain = match &urdf {
        Some(p) => Chain::from_urdf_file(p, base, tip),
        None => Chain::from_urdf_str(selfmotion_kinematics::IIWA7_URDF, base, tip),
    }
    .map_err(|e| e.to_string())?;
    println!(
        "robot `{}` ({}), chain {} → {}, {} joints",
        chain.robot_name(),
        urdf.as_ref()
            .map_or("embedded".into(), |p| p.display().to_string()),
        chain.base_link(),
        chain.tip_link(),
        chain.dof()
    );
    println!(
        "{:<8} {:<11} {:>9} {:>9} {:>10} {:>9}  axis",
        "joint", "type", "lower °", "upper °", "vel °/s", "effort"
    );
    for j in chain.joints() {
        println!(
            "{:<8} {:<11} {:>9.1} {:>9.1} {:>10.1} {:>9.1}  ({:+.0}, {:+.0}, {:+.0})",
            j.name,
            format!("{:?}", j.kind).to_lowercase(),
            j.limits.lower.to_degrees(),
            j.limits.upper.to_degrees(),
            j.limits.velocity.to_degrees(),
            j.limits.effort,
            j.axis.x,
            j.axis.y,
            j.axis.z
        );
    }
    if chain.dof() == 7 {
        let groups = JointGroups::iiwa_thesis();
        println!("\njoint groups (null space of J_p, thesis order):");
        for (i, g) in groups.iter().enumerate() {
            let names: Vec<_> = g.joints().map(|j| chain.joints()[j].name.clone()).collect();
            println!("  {i}: {{{}}}", names.join(", "));
        }
    }
    let flange = chain
        .flange_pose(&vec![0.0; chain.dof()])
        .map_err(|e| e.to_string())?;
    let p = flange.translation.vector;
    let (r, pitch, y) = flange.rotation.euler_angles();
    println!(
        "\nflange `{}` at the zero pose: ({:.4}, {:.4}, {:.4}) m, rpy ({:.1}, {:.1}, {:.1})°",
        chain.tip_link(),
        p.x,
        p.y,
        p.z,
        r.to_degrees(),
        pitch.to_degrees(),
        y.to_degrees()
    );
    Ok(())
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    let result = match cli.command {
        Command::Info { urdf, base, tip } => info(urdf, &base, &tip),
        Command::RobotSim {
            config,
            backend,
            duration,
        } => load_config(config.as_ref()).and_then(|mut c| {
            c.backend = backend.unwrap_or(BackendKind::Rapier);
            let max = duration_arg(duration)?;
            println!(
                "robot-sim: {:?} arm on `{}` → `{}`",
                c.backend, c.services.joint_command, c.services.joint_state
            );
            let periods =
                selfmotion_server::robot_sim::robot_sim(&c, max).map_err(|e| e.to_string())?;
            println!("robot-sim stopped after {periods} periods");
            Ok(())
        }),
        Command::Console {
            config,
            duration,
            console_args,
        } => load_config(config.as_ref()).and_then(|c| {
            let max = duration_arg(duration)?;
            let _console = console_args.start(&c)?;
            println!(
                "console: relaying to the server on `{}` (start it with `selfmotion serve`)",
                c.services.input
            );
            let start = std::time::Instant::now();
            loop {
                std::thread::sleep(std::time::Duration::from_millis(100));
                if max.is_some_and(|m| start.elapsed() >= m) {
                    return Ok(());
                }
            }
        }),
        Command::Probe {
            config,
            seconds,
            rate,
            client_id,
        } => load_config(config.as_ref()).and_then(|c| {
            let report = selfmotion_server::probe::probe(&c.services, seconds, rate, client_id)
                .map_err(|e| e.to_string())?;
            println!("{report}");
            Ok(())
        }),
        Command::Serve {
            config,
            record,
            backend,
            duration,
            meta,
            console,
            console_args,
        } => load_config(config.as_ref()).and_then(|mut c| {
            if let Some(b) = backend {
                c.backend = b;
            }
            for pair in &meta {
                let (k, v) = pair
                    .split_once('=')
                    .filter(|(k, _)| !k.is_empty())
                    .ok_or_else(|| format!("--meta {pair:?} must be KEY=VALUE"))?;
                c.recording.metadata.insert(k.to_owned(), v.to_owned());
            }
            let max = duration_arg(duration)?;
            // The gateway runs on its own threads; the loop never waits for it.
            let _console = if console {
                Some(console_args.start(&c)?)
            } else {
                None
            };
            let summary = selfmotion_server::serve::serve(&c, record.as_deref(), max, |line| {
                println!("{line}")
            })
            .map_err(|e| e.to_string())?;
            println!(
                "stopped after {} cycles: {} overruns, {} inputs from {} clients",
                summary.cycles, summary.overruns, summary.inputs, summary.clients
            );
            if let Some(r) = summary.recording {
                println!("{r}");
            }
            Ok(())
        }),
        Command::Demo {
            record,
            json,
            config,
            backend,
        } => load_config(config.as_ref()).and_then(|mut c| {
            if let Some(b) = backend {
                c.backend = b;
            }
            let summary = selfmotion_server::demo::run_demo(&c, record.as_deref())
                .map_err(|e| e.to_string())?;
            if json {
                println!(
                    "{}",
                    serde_json::to_string_pretty(&summary).map_err(|e| e.to_string())?
                );
            } else {
                print!("{summary}");
            }
            Ok(())
        }),
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("selfmotion: {e}");
            ExitCode::FAILURE
        }
    }
}
