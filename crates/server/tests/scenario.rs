//! The thesis scenario: stalls with end-effector control in halt mode, completes with a null-space
#![allow(clippy::needless_range_loop)] // index-heavy joint checks read best with indices
//! adjustment (kinematic plant).

mod common;

use common::follow;
use selfmotion_kinematics::Chain;
use selfmotion_server::backend::{Backend, RapierBackend, RapierConfig};
use selfmotion_server::{OperatorScript, Scenario, Strategy, Teleop, TeleopConfig, run_trial};

#[test]
fn scenario_stalls_with_halt_and_completes_with_null_space_adjustment() {
    let scenario = Scenario::thesis();
    let mut teleop = Teleop::new(Chain::iiwa7(), TeleopConfig::default()).unwrap();
    let script = OperatorScript::default();
    let ee = run_trial(
        &mut teleop,
        &scenario,
        Strategy::EndEffectorOnly,
        &script,
        0.001,
        |_, o| follow(o),
    );
    assert!(!ee.completed);
    let joint = ee.stalled_joint.expect("stalls");
    assert!(joint == 3 || joint == 5, "stalled on A{}", joint + 1);
    let f = ee.stall_fraction.unwrap();
    assert!((0.6..=0.9).contains(&f), "stalled at {f}");

    let ns = run_trial(
        &mut teleop,
        &scenario,
        Strategy::NullSpaceAdjust,
        &script,
        0.001,
        |_, o| follow(o),
    );
    assert!(
        ns.completed,
        "novel controller reached {:.2} of the path",
        ns.max_fraction
    );
    assert!(ns.adjustments >= 1);
    assert!(
        ns.null_space_drift < 0.01,
        "flange left the line by {} m in null space",
        ns.null_space_drift
    );
    assert!(ns.completion_time.unwrap() > 0.0);
}

#[test]
fn bad_scenarios_are_refused() {
    assert!(Scenario::from_toml("name = 1").is_err());
    let text =
        selfmotion_server::THESIS_SCENARIO.replace("sphere_radius = 0.03", "sphere_radius = -1.0");
    assert!(Scenario::from_toml(&text).is_err());
}

#[test]
fn scenario_behaves_the_same_on_the_rapier_arm() {
    let chain = Chain::iiwa7();
    let scenario = Scenario::thesis();
    let mut teleop = Teleop::new(chain.clone(), TeleopConfig::default()).unwrap();
    let script = OperatorScript::default();
    for (strategy, completes) in [
        (Strategy::EndEffectorOnly, false),
        (Strategy::NullSpaceAdjust, true),
    ] {
        let mut sim =
            RapierBackend::new(&chain, &scenario.q_start(), &RapierConfig::default()).unwrap();
        let mut worst: f64 = 0.0;
        let result = run_trial(
            &mut teleop,
            &scenario,
            strategy,
            &script,
            0.001,
            |_, out| {
                sim.command(&out.q_cmd).unwrap();
                let s = sim.advance().unwrap();
                for i in 0..7 {
                    worst = worst.max((s.q[i] - out.q_cmd[i]).abs());
                }
                s
            },
        );
        assert_eq!(
            result.completed, completes,
            "{strategy:?}: reached {:.2}",
            result.max_fraction
        );
        assert!(
            !sim.state().collision,
            "unexpected contact {:?}",
            sim.contact()
        );
        assert!(
            worst < 0.05,
            "{strategy:?}: simulated arm lagged the command by {worst} rad"
        );
    }
}
