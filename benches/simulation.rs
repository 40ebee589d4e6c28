//! One 1 ms simulation step of the iiwa on rapier3d, with the kinematic backend as the baseline.
//!
//! `cargo bench -p selfmotion-server --bench simulation`; figures go to `benches/README.md`.

use std::hint::black_box;

use criterion::{Criterion, criterion_group, criterion_main};
use selfmotion_kinematics::{Chain, JointVector};
use selfmotion_server::config::SimulationConfig;
use selfmotion_server::robot::{Backend, KinematicBackend, RapierBackend};

const Q0: [f64; 7] = [0.0, 0.6, 0.0, -1.2, 0.0, 0.9, 0.0];

fn step(c: &mut Criterion) {
    let chain = Chain::iiwa7();
    let mut g = c.benchmark_group("simulation_step_1ms");
    for (name, ground, colliders) in [
        ("rapier_default_floor_and_colliders", true, true),
        ("rapier_colliders_no_floor", false, true),
        ("baseline_rapier_bare_multibody", false, false),
    ] {
        let config = SimulationConfig {
            ground,
            colliders,
            ..Default::default()
        };
        let mut sim = RapierBackend::new(&chain, &Q0, 0.001, &config).unwrap();
        let mut k = 0u64;
        g.bench_function(name, |b| {
            b.iter(|| {
                k += 1;
                // A slow sinusoid on every joint, so the motors and contacts do real work.
                let mut q = JointVector::zeros();
                for i in 0..7 {
                    q[i] = Q0[i] + 0.2 * ((k as f64) * 1e-3 + i as f64).sin();
                }
                sim.command(black_box(&q)).unwrap();
                sim.advance(0.001).unwrap()
            })
        });
    }
    let mut kin = KinematicBackend::new(&chain, &Q0);
    g.bench_function("baseline_kinematic_backend", |b| {
        b.iter(|| {
            kin.command(black_box(&JointVector::zeros())).unwrap();
            kin.advance(0.001).unwrap()
        })
    });
    g.finish();
}

criterion_group!(benches, step);
criterion_main!(benches);
