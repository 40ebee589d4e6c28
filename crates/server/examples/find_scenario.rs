//! Searches start configurations and path ends for the thesis scenario: with end-effector control
//! in `halt` mode the straight front-to-back path must stall on A4 or A6 between 60 % and 90 % of
//! the path, and a null-space adjustment with group {A1, A2, A3} must let it finish.
//!
//! `cargo run --release -p selfmotion-server --example find_scenario -- [candidates] [seed]`

use selfmotion_kinematics::Chain;
use selfmotion_server::robot::KinematicBackend;
use selfmotion_server::{
    Cycle, OperatorScript, Scenario, Strategy, Teleop, TeleopConfig, run_trial,
};

fn main() {
    let mut args = std::env::args().skip(1);
    let candidates: usize = args.next().and_then(|a| a.parse().ok()).unwrap_or(300);
    let mut seed: u64 = args.next().and_then(|a| a.parse().ok()).unwrap_or(7);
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
        let cycle = || {
            Cycle::new(
                Teleop::new(chain.clone(), TeleopConfig::default()).unwrap(),
                Box::new(KinematicBackend::new(&chain, &scenario.q_start())),
            )
        };
        let ee = run_trial(
            &mut cycle(),
            &scenario,
            Strategy::EndEffectorOnly,
            &script,
            0.001,
            &mut (),
        );
        let Some(joint) = ee.stalled_joint else {
            continue;
        };
        let frac = ee.stall_fraction.unwrap_or(0.0);
        if !(joint == 3 || joint == 5) || !(0.6..=0.9).contains(&frac) {
            continue;
        }
        let ns = run_trial(
            &mut cycle(),
            &scenario,
            Strategy::NullSpaceAdjust,
            &script,
            0.001,
            &mut (),
        );
        if !ns.completed {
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
