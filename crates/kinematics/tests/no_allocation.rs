//! Regression test: kinematics calls in a control cycle never touch the heap.
#![allow(clippy::needless_range_loop)] // index-heavy numerical checks read best with indices

#[path = "../../../tests/support/counting_allocator.rs"]
mod counting_allocator;

use counting_allocator::{CountingAllocator, allocations};
use nalgebra::{Vector3, Vector6};
use selfmotion_kinematics::{Chain, Damping, JointGroups, KinematicsState, NullSpace};

#[global_allocator]
static GLOBAL: CountingAllocator = CountingAllocator;

#[test]
fn kinematics_update_does_not_allocate() {
    let chain = Chain::iiwa7();
    let mut state = KinematicsState::new(&chain, JointGroups::iiwa_thesis());
    let q = [0.2, 0.6, -0.1, -1.3, 0.1, 0.8, 0.0];
    let damping = Damping::default();

    let before = allocations();
    let mut checksum = 0.0;
    for i in 0..100 {
        let mut qi = q;
        qi[0] += 1e-3 * i as f64;
        state.update(&chain, &qi).unwrap();
        let flange = chain.flange_pose(&qi).unwrap();
        let j = chain.jacobian(&qi).unwrap();
        let d = j.decompose();
        let pinv = d.pseudo_inverse(&j);
        let dls = d.damped_pseudo_inverse(&j, &damping);
        let jp = j.position();
        let dp = jp.decompose();
        let null = NullSpace::of(&jp);
        let dx = Vector6::new(0.01, 0.0, 0.0, 0.0, 0.0, 0.0);
        let dq = pinv.apply(&dx)
            + dls.apply(&dx)
            + dp.pseudo_inverse(&jp).apply(&Vector3::new(0.0, 0.0, 0.01));
        checksum +=
            flange.translation.x + dq.norm() + null.projector()[(0, 0)] + state.svd().sigma_min();
        let _ = chain.flange_pose(&[0.0; 3]); // an error path must not allocate either
    }
    let after = allocations();
    assert!(checksum.is_finite());
    assert_eq!(
        after - before,
        0,
        "kinematics allocated {} times in 100 cycles",
        after - before
    );
}
