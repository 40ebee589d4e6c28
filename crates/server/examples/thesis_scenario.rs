//! Runs the thesis scenario twice on the simulated (rapier3d) iiwa with the scripted operator —
//! condition 1: end-effector control only; condition 2: with the null-space adjustment — and
//! prints a table per condition. `--kinematic` uses the ideal kinematic backend instead.
//!
//! `cargo run --release -p selfmotion-server --example thesis_scenario [-- --kinematic]`

use selfmotion_kinematics::Chain;
use selfmotion_server::backend::{Backend, KinematicBackend, RapierBackend, RapierConfig};
use selfmotion_server::metrics::trajectory_accuracy;
use selfmotion_server::{
    OperatorScript, Scenario, Strategy, Teleop, TeleopConfig, TrialResult, run_trial,
};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let kinematic = std::env::args().any(|a| a == "--kinematic");
    let chain = Chain::iiwa7();
    let scenario = Scenario::thesis();
    let (start, end) = scenario.path(&chain)?;
    let mut teleop = Teleop::new(chain.clone(), TeleopConfig::default())?;
    let script = OperatorScript::default();
    println!("scenario `{}`: {}", scenario.name, scenario.description);
    println!(
        "path ({:.3}, {:.3}, {:.3}) → ({:.3}, {:.3}, {:.3}) m, {:.3} m long; backend: {}",
        start.x,
        start.y,
        start.z,
        end.x,
        end.y,
        end.z,
        (end - start).norm(),
        if kinematic { "kinematic" } else { "rapier3d" }
    );
    for (label, strategy) in [
        (
            "condition 1: end-effector control only",
            Strategy::EndEffectorOnly,
        ),
        (
            "condition 2: with null-space adjustment (group 1)",
            Strategy::NullSpaceAdjust,
        ),
    ] {
        let mut backend: Box<dyn Backend> = if kinematic {
            Box::new(KinematicBackend::new(&chain, &scenario.q_start(), 0.001))
        } else {
            Box::new(RapierBackend::new(
                &chain,
                &scenario.q_start(),
                &RapierConfig::default(),
            )?)
        };
        let result: TrialResult =
            run_trial(&mut teleop, &scenario, strategy, &script, 0.001, |out| {
                backend.command(&out.q_cmd).expect("finite command");
                backend.advance().expect("simulation step")
            });
        let ta = trajectory_accuracy(&result.path, &start, &end, 30, 0.005)?;
        println!("\n{label}");
        println!(
            "  {:<28} {}",
            "completed",
            if result.completed { "yes" } else { "no" }
        );
        match (result.stalled_joint, result.stall_fraction) {
            (Some(j), Some(f)) => println!(
                "  {:<28} A{} at {:.0} % of the path",
                "stalled at",
                j + 1,
                f * 100.0
            ),
            _ => println!("  {:<28} —", "stalled at"),
        }
        println!(
            "  {:<28} {:.0} %",
            "path fraction reached",
            result.max_fraction.min(1.0) * 100.0
        );
        println!(
            "  {:<28} {:.2} mm ({} of 30 planes reached)",
            "trajectory accuracy (TA)",
            ta.value * 1e3,
            30 - ta.empty_planes.len()
        );
        match result.completion_time {
            Some(t) => println!("  {:<28} {:.2} s", "completion time", t),
            None => println!("  {:<28} — (not completed)", "completion time"),
        }
        println!("  {:<28} {}", "null-space adjustments", result.adjustments);
    }
    Ok(())
}
