//! Regression test: one control cycle never touches the heap.
#![allow(clippy::needless_range_loop)] // index-heavy joint checks read best with indices

mod common;

#[path = "../../../tests/support/counting_allocator.rs"]
mod counting_allocator;

use common::*;
use counting_allocator::{CountingAllocator, allocations};
use nalgebra::{UnitQuaternion, Vector3};
use selfmotion_kinematics::Chain;
use selfmotion_server::{Hand, LimitPolicy, MeasuredState, Teleop, TeleopConfig};

#[global_allocator]
static GLOBAL: CountingAllocator = CountingAllocator;

#[test]
fn teleop_step_does_not_allocate() {
    for policy in [LimitPolicy::Halt, LimitPolicy::Damped] {
        let mut teleop = Teleop::new(
            Chain::iiwa7(),
            TeleopConfig {
                limit_policy: policy,
                ..Default::default()
            },
        )
        .unwrap();
        let mut m = MeasuredState::at_rest(&[0.0, 0.9, 0.0, -2.0, 0.0, 0.6, 0.0]);
        let twist = UnitQuaternion::from_axis_angle(&Vector3::x_axis(), 0.5);
        let before = allocations();
        for seq in 1..3000u64 {
            let s = seq as f64 * 1e-3;
            // EE towards the elbow limit, then null space, then bad input and silence.
            let (rt, lt) = if seq < 1500 { (1.0, 0.0) } else { (0.0, 1.0) };
            let right = right_hand([-0.1 * s, 0.0, 1.0 - 0.1 * s], rt);
            let left = Hand::at(
                [0.0, 0.3, 1.0],
                if seq < 1600 {
                    LEVEL
                } else {
                    [twist.i, twist.j, twist.k, twist.w]
                },
                lt,
            );
            let mut inp = input(seq, right, left, Some(0));
            if seq % 700 == 0 {
                inp.right.trigger = 5.0;
            }
            let out = if seq > 2800 {
                teleop.step(None, &m, DT)
            } else {
                teleop.step(Some(&inp), &m, DT)
            };
            m = follow(&out);
        }
        let after = allocations();
        assert_eq!(
            after - before,
            0,
            "{policy:?}: {} allocations",
            after - before
        );
    }
}
