//! The thesis scenario: stalls with end-effector control in halt mode, completes with a null-space
#![allow(clippy::needless_range_loop)] // index-heavy joint checks read best with indices
//! adjustment (kinematic plant).

mod common;

use common::kinematic_cycle;
use selfmotion_kinematics::Chain;
use selfmotion_server::config::SimulationConfig;
use selfmotion_server::robot::RapierBackend;
use selfmotion_server::{
    Cycle, CycleReport, CycleSink, OperatorScript, Scenario, Strategy, Teleop, TeleopConfig,
    run_trial,
};

#[test]
fn scenario_stalls_with_halt_and_completes_with_null_space_adjustment() {
    let scenario = Scenario::thesis();
    let script = OperatorScript::default();
    let ee = run_trial(
        &mut kinematic_cycle(&scenario.q_start()),
        &scenario,
        Strategy::EndEffectorOnly,
        &script,
        0.001,
        &mut (),
    );
    assert!(!ee.completed);
    let joint = ee.stalled_joint.expect("stalls");
    assert!(joint == 3 || joint == 5, "stalled on A{}", joint + 1);
    let f = ee.stall_fraction.unwrap();
    assert!((0.6..=0.9).contains(&f), "stalled at {f}");

    let ns = run_trial(
        &mut kinematic_cycle(&scenario.q_start()),
        &scenario,
        Strategy::NullSpaceAdjust,
        &script,
        0.001,
        &mut (),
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
    let script = OperatorScript::default();
    /// The worst tracking error and whether a contact was ever reported.
    #[derive(Default)]
    struct Tracking {
        worst: f64,
        contact: bool,
    }
    impl CycleSink for Tracking {
        fn cycle(&mut self, r: &CycleReport) {
            for i in 0..7 {
                self.worst = self.worst.max((r.measured.q[i] - r.output.q_cmd[i]).abs());
            }
            self.contact |= r.measured.collision;
        }
    }
    for (strategy, completes) in [
        (Strategy::EndEffectorOnly, false),
        (Strategy::NullSpaceAdjust, true),
    ] {
        let sim = RapierBackend::new(
            &chain,
            &scenario.q_start(),
            0.001,
            &SimulationConfig::default(),
        )
        .unwrap();
        let teleop = Teleop::new(chain.clone(), TeleopConfig::default()).unwrap();
        let mut cycle = Cycle::new(teleop, Box::new(sim));
        let mut tracking = Tracking::default();
        let result = run_trial(
            &mut cycle,
            &scenario,
            strategy,
            &script,
            0.001,
            &mut tracking,
        );
        assert_eq!(
            result.completed, completes,
            "{strategy:?}: reached {:.2}",
            result.max_fraction
        );
        assert!(!tracking.contact, "unexpected contact");
        assert!(
            tracking.worst < 0.05,
            "{strategy:?}: simulated arm lagged the command by {} rad",
            tracking.worst
        );
    }
}

#[test]
fn without_the_hint_the_first_twist_goes_the_way_the_script_says() {
    let scenario = Scenario::thesis();
    /// The null-space speed factor of the first turning cycle.
    #[derive(Default)]
    struct FirstTurn(Option<f64>);
    impl CycleSink for FirstTurn {
        fn cycle(&mut self, r: &CycleReport) {
            if self.0.is_none() && r.output.direction != 0.0 {
                self.0 = Some(r.output.direction);
            }
        }
    }
    for first in [1.0, -1.0] {
        let script = OperatorScript {
            first_twist: first,
            follow_hint: false,
            max_adjustments: 1,
            ..OperatorScript::default()
        };
        let mut turn = FirstTurn::default();
        let result = run_trial(
            &mut kinematic_cycle(&scenario.q_start()),
            &scenario,
            Strategy::NullSpaceAdjust,
            &script,
            0.001,
            &mut turn,
        );
        assert_eq!(result.adjustments, 1);
        assert_eq!(turn.0, Some(first), "first twist");
    }
}
