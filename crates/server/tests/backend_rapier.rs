//! The rapier3d arm: tracking under gravity, limits, determinism, contact, URDF consistency.
#![allow(clippy::needless_range_loop)] // index-heavy joint checks read best with indices

use selfmotion_kinematics::{Chain, joint_vector};
use selfmotion_server::config::SimulationConfig;
use selfmotion_server::robot::{Backend, RapierBackend};

const Q0: [f64; 7] = [0.0, 0.6, 0.0, -1.2, 0.0, 0.9, 0.0];

fn arm(q0: &[f64]) -> RapierBackend {
    RapierBackend::new(&Chain::iiwa7(), q0, 0.001, &SimulationConfig::default()).unwrap()
}

#[test]
fn starts_at_q0_and_simulated_flange_matches_fk_of_simulated_joints() {
    let chain = Chain::iiwa7();
    let mut sim = arm(&Q0);
    for i in 0..7 {
        assert!(
            (sim.state().q[i] - Q0[i]).abs() < 1e-9,
            "joint {i} starts at {}",
            sim.state().q[i]
        );
    }
    sim.command(&joint_vector(&Q0)).unwrap();
    for k in 0..500 {
        let mut q = Q0;
        q[0] += 0.3 * (k as f64 * 0.004).sin();
        q[3] += 0.2 * (k as f64 * 0.004).sin();
        sim.command(&joint_vector(&q)).unwrap();
        sim.advance(0.001).unwrap();
    }
    let state = sim.state();
    let fk = chain.flange_pose(&state.q.as_slice()[..7]).unwrap();
    let simulated = sim.link_pose(8).unwrap();
    assert!(
        (fk.translation.vector - simulated.translation.vector).norm() < 1e-6,
        "{} vs {}",
        fk.translation.vector,
        simulated.translation.vector
    );
    assert!((fk.rotation.matrix() - simulated.rotation.matrix()).norm() < 1e-6);
}

#[test]
fn holds_a_pose_and_follows_a_ramp_under_gravity_within_2_mrad() {
    let mut sim = arm(&Q0);
    // Hold: settle 0.5 s, then every joint within 2 mrad.
    for _ in 0..500 {
        sim.command(&joint_vector(&Q0)).unwrap();
        sim.advance(0.001).unwrap();
    }
    let mut worst_hold: f64 = 0.0;
    for _ in 0..500 {
        sim.command(&joint_vector(&Q0)).unwrap();
        let s = sim.advance(0.001).unwrap();
        for i in 0..7 {
            worst_hold = worst_hold.max((s.q[i] - Q0[i]).abs());
        }
    }
    // Ramp all joints at 0.5 rad/s for 1 s (A4 towards its middle), error measured after 0.2 s.
    let mut worst_ramp: f64 = 0.0;
    let sign = [1.0, -1.0, 1.0, 1.0, 1.0, -1.0, 1.0];
    for k in 1..=1000 {
        let t = k as f64 * 0.001;
        let q: Vec<f64> = (0..7).map(|i| Q0[i] + sign[i] * 0.5 * t).collect();
        sim.command(&joint_vector(&q)).unwrap();
        let s = sim.advance(0.001).unwrap();
        if t > 0.2 {
            for i in 0..7 {
                worst_ramp = worst_ramp.max((s.q[i] - q[i]).abs());
            }
        }
    }
    println!("hold error {worst_hold:.2e} rad, ramp error {worst_ramp:.2e} rad");
    assert!(worst_hold < 2e-3, "hold error {worst_hold}");
    assert!(worst_ramp < 2e-3, "ramp tracking error {worst_ramp}");
}

#[test]
fn commanding_beyond_a_limit_never_drives_a_joint_past_it() {
    let chain = Chain::iiwa7();
    let mut sim = arm(&Q0);
    let mut q = Q0;
    q[3] = -3.0; // A4 beyond −120°
    q[5] = 3.0; // A6 beyond +120°
    for _ in 0..3000 {
        sim.command(&joint_vector(&q)).unwrap();
        let s = sim.advance(0.001).unwrap();
        for i in 0..7 {
            let l = chain.joints()[i].limits;
            assert!(
                s.q[i] >= l.lower && s.q[i] <= l.upper,
                "joint {i} at {} beyond [{}, {}]",
                s.q[i],
                l.lower,
                l.upper
            );
        }
    }
    assert!(sim.state().q[3] < -2.0, "A4 went towards its limit");
}

#[test]
fn same_command_sequence_gives_identical_states() {
    let run = || {
        let mut sim = arm(&Q0);
        let mut out = Vec::new();
        for k in 0..400 {
            let mut q = Q0;
            q[1] += 0.001 * k as f64;
            sim.command(&joint_vector(&q)).unwrap();
            out.push(sim.advance(0.001).unwrap());
        }
        out
    };
    let (a, b) = (run(), run());
    for (x, y) in a.iter().zip(&b) {
        for i in 0..7 {
            assert_eq!(x.q[i].to_bits(), y.q[i].to_bits());
        }
    }
}

#[test]
fn flange_into_the_floor_reports_contact() {
    let mut sim = arm(&Q0);
    assert!(!sim.state().collision);
    // Swing the shoulder forward and fold the elbow: the forearm goes down into the floor.
    let target = [0.0, 1.9, 0.0, -0.3, 0.0, 0.0, 0.0];
    let mut touched = None;
    for k in 0..4000 {
        let a = (k as f64 / 3000.0).min(1.0);
        let q: Vec<f64> = (0..7).map(|i| Q0[i] + a * (target[i] - Q0[i])).collect();
        sim.command(&joint_vector(&q)).unwrap();
        if sim.advance(0.001).unwrap().collision {
            touched = sim.contact().map(|(a, b)| (a.to_owned(), b.to_owned()));
            break;
        }
    }
    let (a, b) = touched.expect("the arm touches the floor");
    assert!(
        a == "ground" || b == "ground",
        "contact between {a} and {b}"
    );
}

#[test]
fn non_finite_command_is_refused() {
    let mut sim = arm(&Q0);
    let mut q = joint_vector(&Q0);
    q[2] = f64::NAN;
    assert!(sim.command(&q).is_err());
}
