//! Regression test: one control cycle never touches the heap.
#![allow(clippy::needless_range_loop)] // index-heavy joint checks read best with indices

mod common;

use std::alloc::{GlobalAlloc, Layout, System};
use std::sync::atomic::{AtomicUsize, Ordering};

use common::*;
use nalgebra::{UnitQuaternion, Vector3};
use selfmotion_kinematics::Chain;
use selfmotion_server::{HandInput, LimitPolicy, MeasuredState, Teleop, TeleopConfig};

struct CountingAllocator;
static ALLOCATIONS: AtomicUsize = AtomicUsize::new(0);

unsafe impl GlobalAlloc for CountingAllocator {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        ALLOCATIONS.fetch_add(1, Ordering::SeqCst);
        unsafe { System.alloc(layout) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        unsafe { System.dealloc(ptr, layout) }
    }
    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        ALLOCATIONS.fetch_add(1, Ordering::SeqCst);
        unsafe { System.realloc(ptr, layout, new_size) }
    }
}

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
        let before = ALLOCATIONS.load(Ordering::SeqCst);
        for seq in 1..3000u64 {
            let s = seq as f64 * 1e-3;
            // EE towards the elbow limit, then null space, then bad input and silence.
            let (rt, lt) = if seq < 1500 { (1.0, 0.0) } else { (0.0, 1.0) };
            let right = right_hand([-0.1 * s, 0.0, 1.0 - 0.1 * s], rt);
            let left = HandInput::at(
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
        let after = ALLOCATIONS.load(Ordering::SeqCst);
        assert_eq!(
            after - before,
            0,
            "{policy:?}: {} allocations",
            after - before
        );
    }
}
