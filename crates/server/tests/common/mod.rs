//! Helpers shared by the teleop tests.
#![allow(dead_code)]

use selfmotion_kinematics::Chain;
use selfmotion_server::robot::KinematicBackend;
use selfmotion_server::{
    Cycle, Hand, MeasuredState, OperatorInput, Teleop, TeleopConfig, TeleopOutput,
};

pub const Q0: [f64; 7] = [0.0, 0.6, 0.0, -1.2, 0.0, 0.9, 0.0];
pub const DT: f64 = 0.001;
pub const LEVEL: [f64; 4] = [0.0, 0.0, 0.0, 1.0];

/// The default core at [`Q0`], after a first input with both hands released (seq 0), as a
/// client starts: the first press after that is the press edge the core requires.
pub fn teleop() -> Teleop {
    teleop_at(&Q0)
}

/// [`teleop`] at `q0`.
pub fn teleop_at(q0: &[f64]) -> Teleop {
    ready(
        Teleop::new(Chain::iiwa7(), TeleopConfig::default()).unwrap(),
        q0,
    )
}

/// `teleop` after one cycle at `q0` with both hands absent, so released (seq 0).
pub fn ready(mut teleop: Teleop, q0: &[f64]) -> Teleop {
    let released = input(0, Hand::ABSENT, Hand::ABSENT, None);
    teleop.step(Some(&released), &MeasuredState::at_rest(q0), DT);
    teleop
}

pub fn input(seq: u64, right: Hand, left: Hand, group: Option<usize>) -> OperatorInput {
    OperatorInput {
        seq,
        timestamp: seq as f64 * DT,
        right,
        left,
        group,
    }
}

pub fn right_hand(position: [f64; 3], trigger: f64) -> Hand {
    Hand::at(position, LEVEL, trigger)
}

/// A cycle of the default core on ideal kinematic joints at `q0`.
pub fn kinematic_cycle(q0: &[f64]) -> Cycle {
    let chain = Chain::iiwa7();
    let backend = KinematicBackend::new(&chain, q0);
    Cycle::new(
        Teleop::new(chain, TeleopConfig::default()).unwrap(),
        Box::new(backend),
    )
}

/// An ideal plant: the measured state is the command.
pub fn follow(out: &TeleopOutput) -> MeasuredState {
    MeasuredState::at_rest(&out.q_cmd.as_slice()[..7])
}

/// One offline cycle of `cycle` with both hands absent (seq 0), as a client starts: the next
/// press is a press edge.
pub fn release_first(cycle: &mut Cycle) {
    cycle.run_offline(&input(0, Hand::ABSENT, Hand::ABSENT, None), DT, &mut ());
}
