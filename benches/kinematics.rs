//! Kinematics benches, with the `k` crate (openrr) as the peer on the same URDF.
//!
//! Run with `cargo bench -p selfmotion-kinematics`; figures go to `benches/README.md`.

use std::hint::black_box;

use criterion::{Criterion, criterion_group, criterion_main};
use nalgebra::{DMatrix, Vector3, Vector6};
use selfmotion_kinematics::{Chain, GroupVectors, JointGroups, KinematicsState, NullSpace};

const Q: [f64; 7] = [0.2, 0.6, -0.1, -1.3, 0.1, 0.8, 0.3];
const URDF: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/../../urdf/iiwa7.urdf");

fn k_arm() -> k::SerialChain<f64> {
    let chain = k::Chain::<f64>::from_urdf_file(URDF).expect("k reads the iiwa URDF");
    let end = chain.find("flange").expect("flange joint").clone();
    k::SerialChain::from_end(&end)
}

fn fk(c: &mut Criterion) {
    let chain = Chain::iiwa7();
    let arm = k_arm();
    // Cross-check once that both libraries agree before timing them.
    arm.set_joint_positions_unchecked(&Q);
    let theirs = arm.end_transform().translation.vector;
    let ours = chain.flange_pose(&Q).unwrap().translation.vector;
    assert!((ours - Vector3::new(theirs.x, theirs.y, theirs.z)).norm() < 1e-12);

    let mut g = c.benchmark_group("fk_flange");
    g.bench_function("selfmotion", |b| {
        b.iter(|| chain.flange_pose(black_box(&Q)).unwrap())
    });
    g.bench_function("k", |b| {
        b.iter(|| {
            arm.set_joint_positions_unchecked(black_box(&Q));
            arm.end_transform()
        })
    });
    g.finish();

    let mut g = c.benchmark_group("fk_plus_jacobian");
    g.bench_function("selfmotion", |b| {
        b.iter(|| chain.jacobian(black_box(&Q)).unwrap())
    });
    g.bench_function("k", |b| {
        b.iter(|| {
            arm.set_joint_positions_unchecked(black_box(&Q));
            k::jacobian(&arm)
        })
    });
    g.finish();
}

fn decompositions(c: &mut Criterion) {
    let chain = Chain::iiwa7();
    let j = chain.jacobian(&Q).unwrap();
    let dynamic = DMatrix::from_fn(6, 7, |r, col| j.matrix()[(r, col)]);
    let mut g = c.benchmark_group("singular_values");
    g.bench_function("selfmotion_J_and_Jp", |b| {
        b.iter(|| {
            let j = black_box(&j);
            (
                j.decompose().sigma_min(),
                j.position().decompose().sigma_min(),
            )
        })
    });
    g.bench_function("nalgebra_dynamic_svd_J", |b| {
        b.iter(|| black_box(&dynamic).clone().singular_values())
    });
    g.finish();

    let groups = JointGroups::iiwa_thesis();
    let jp = j.position();
    let mut vectors = GroupVectors::new(&groups);
    c.bench_function("nullspace_and_groups", |b| {
        b.iter(|| {
            let null = NullSpace::of(black_box(&jp));
            vectors.update(&null, &groups);
            vectors.get(0).unwrap().residual
        })
    });
}

fn full_update(c: &mut Criterion) {
    let chain = Chain::iiwa7();
    let mut state = KinematicsState::new(&chain, JointGroups::iiwa_thesis());
    let dx = Vector6::new(0.001, 0.0, 0.0, 0.0, 0.0, 0.0);
    c.bench_function("kinematics_update", |b| {
        b.iter(|| {
            state.update(&chain, black_box(&Q)).unwrap();
            let j = state.jacobian();
            let jp = state.position_jacobian();
            let dq = state.svd().pseudo_inverse(j).apply(&dx);
            let dqp = state
                .position_svd()
                .pseudo_inverse(jp)
                .apply(&dx.fixed_rows::<3>(0).into_owned());
            dq.norm() + dqp.norm()
        })
    });
}

criterion_group!(benches, fk, decompositions, full_update);
criterion_main!(benches, part_benches);

fn parts(c: &mut Criterion) {
    let chain = Chain::iiwa7();
    let j = chain.jacobian(&Q).unwrap();
    let jp = j.position();
    c.bench_function("breakdown/svd_J_6x6", |b| {
        b.iter(|| black_box(&j).decompose())
    });
    c.bench_function("breakdown/svd_Jp_3x3", |b| {
        b.iter(|| black_box(&jp).decompose())
    });
    c.bench_function("breakdown/nullspace", |b| {
        b.iter(|| NullSpace::of(black_box(&jp)))
    });
    let groups = JointGroups::iiwa_thesis();
    let null = NullSpace::of(&jp);
    let mut vectors = GroupVectors::new(&groups);
    c.bench_function("breakdown/group_vectors", |b| {
        b.iter(|| vectors.update(black_box(&null), &groups))
    });
}
criterion_group!(part_benches, parts);
