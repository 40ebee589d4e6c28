//! Searches start configurations and path ends for the thesis scenario: with end-effector control
//! in `halt` mode the straight front-to-back path must stall on A4 or A6 between 60 % and 90 % of
//! the path, and a null-space adjustment with group {A1, A2, A3} must let it finish.
//!
//! With a robustness margin (metres, default 0), a candidate must also behave the same with the
//! path end moved that far in the four directions across the path — up, down and to either side —
//! as a participant's path is when it drifts off the line: end-effector control still stalls (on A4
//! or A6, between 40 % and 95 % of the moved path) and the novel controller still finishes.
//!
//! With `either` as the fourth argument, the novel controller must also finish after a single
//! 3 s group-1 turn, without the hint arrow, whichever way it turns first (a participant of the
//! thesis had no hint of the direction).
//!
//! `cargo run --release -p selfmotion-server --example find_scenario -- [candidates] [seed] [margin] [either]`

use nalgebra::Vector3;
use selfmotion_kinematics::Chain;
use selfmotion_server::robot::KinematicBackend;
use selfmotion_server::{
    Cycle, OperatorScript, Scenario, Strategy, Teleop, TeleopConfig, TrialResult, run_trial,
};

fn main() {
    let mut args = std::env::args().skip(1);
    let candidates: usize = args.next().and_then(|a| a.parse().ok()).unwrap_or(300);
    let mut seed: u64 = args.next().and_then(|a| a.parse().ok()).unwrap_or(7);
    let margin: f64 = args.next().and_then(|a| a.parse().ok()).unwrap_or(0.0);
    let either = args.next().is_some_and(|a| a == "either");
    let mut rand = move || {
        // xorshift64*: deterministic and dependency-free.
        seed ^= seed >> 12;
        seed ^= seed << 25;
        seed ^= seed >> 27;
        (seed.wrapping_mul(0x2545F4914F6CDD1D) >> 11) as f64 / (1u64 << 53) as f64
    };
    let chain = Chain::iiwa7();
    let script = OperatorScript {
        time_limit: 40.0,
        ..Default::default()
    };
    for c in 0..candidates {
        let u = |r: f64, lo: f64, hi: f64| lo + r * (hi - lo);
        let q_deg = [
            u(rand(), -30.0, 30.0),
            u(rand(), 20.0, 70.0),
            u(rand(), -40.0, 40.0),
            u(rand(), -100.0, -30.0),
            u(rand(), -40.0, 40.0),
            u(rand(), -60.0, 100.0),
            0.0,
        ];
        // Round first (0.1°, 1 mm) so that what is printed is exactly what was simulated.
        let q_deg: Vec<f64> = q_deg
            .iter()
            .map(|v: &f64| (v * 10.0).round() / 10.0)
            .collect();
        let q: Vec<f64> = q_deg.iter().map(|d: &f64| d.to_radians()).collect();
        let start = chain.flange_pose(&q).unwrap().translation.vector;
        if start.x < 0.35 || start.z < 0.15 {
            continue;
        }
        let end = [
            u(rand(), -0.45, -0.15),
            start.y + u(rand(), -0.1, 0.1),
            start.z + u(rand(), -0.1, 0.25),
        ]
        .map(|v: f64| (v * 1000.0).round() / 1000.0);
        let scenario = Scenario {
            name: "candidate".into(),
            description: String::new(),
            q_start_deg: q_deg.clone(),
            path_end: end,
            sphere_radius: 0.03,
            hand_speed: 0.1,
            obstacles: Vec::new(),
        };
        let Some((joint, frac)) = stalls(&chain, &scenario, &script, 0.6..=0.9) else {
            continue;
        };
        let Some(ns) = finishes(&chain, &scenario, &script) else {
            continue;
        };
        // Why a candidate that stalls and finishes on the line is still turned down, if it is.
        let mut failure = None;
        if margin > 0.0 {
            let along = (Vector3::from(end) - start).normalize();
            let side = along.cross(&Vector3::z()).normalize();
            let up = side.cross(&along);
            let off_line = [side, -side, up, -up].into_iter().any(|offset| {
                let moved = Scenario {
                    path_end: (Vector3::from(end) + offset * margin).into(),
                    ..scenario.clone()
                };
                stalls(&chain, &moved, &script, 0.4..=0.95).is_none()
                    || finishes(&chain, &moved, &script).is_none()
            });
            if off_line {
                failure = Some(format!("not {margin} m off the line"));
            }
        }
        if failure.is_none() && either {
            let blind_either_way = [1.0, -1.0].iter().all(|&first| {
                let blind = OperatorScript {
                    first_twist: first,
                    follow_hint: false,
                    max_adjustments: 1,
                    ..script
                };
                finishes(&chain, &scenario, &blind).is_some()
            });
            if !blind_either_way {
                failure = Some("not after one blind turn either way".to_string());
            }
        }
        if let Some(why) = failure {
            eprintln!("candidate {c}: stalls and finishes, but {why}");
            continue;
        }
        println!(
            "candidate {c}: q_start_deg = {:?} path_end = {:?} stall A{} at {:.2}; novel completed {} (adjustments {}, max frac {:.2})",
            q_deg,
            end,
            joint + 1,
            frac,
            ns.completed,
            ns.adjustments,
            ns.max_fraction
        );
    }
}

/// Where end-effector control alone stalls on A4 or A6 within `range` of the path, if it does.
fn stalls(
    chain: &Chain,
    scenario: &Scenario,
    script: &OperatorScript,
    range: std::ops::RangeInclusive<f64>,
) -> Option<(usize, f64)> {
    let ee = trial(chain, scenario, Strategy::EndEffectorOnly, script);
    let joint = ee.stalled_joint?;
    let frac = ee.stall_fraction.unwrap_or(0.0);
    ((joint == 3 || joint == 5) && range.contains(&frac)).then_some((joint, frac))
}

/// The novel controller's trial, if it finishes the path.
fn finishes(chain: &Chain, scenario: &Scenario, script: &OperatorScript) -> Option<TrialResult> {
    let ns = trial(chain, scenario, Strategy::NullSpaceAdjust, script);
    ns.completed.then_some(ns)
}

/// One scripted trial from the scenario's start, on a fresh kinematic cycle at 1 kHz.
fn trial(
    chain: &Chain,
    scenario: &Scenario,
    strategy: Strategy,
    script: &OperatorScript,
) -> TrialResult {
    let mut cycle = Cycle::new(
        Teleop::new(chain.clone(), TeleopConfig::default()).expect("default teleop config"),
        Box::new(KinematicBackend::new(chain, &scenario.q_start())),
    );
    run_trial(&mut cycle, scenario, strategy, script, 0.001, &mut ())
}
