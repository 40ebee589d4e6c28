//! The kinematic backend and the external-robot seam.
#![allow(clippy::needless_range_loop)] // index-heavy joint checks read best with indices

use std::collections::VecDeque;

use selfmotion_kinematics::{Chain, joint_vector};
use selfmotion_server::MeasuredState;
use selfmotion_server::robot::{
    Backend, BackendError, ExternalBackend, ExternalLink, JointCommand, KinematicBackend,
};

const Q0: [f64; 7] = [0.0, 0.6, 0.0, -1.2, 0.0, 0.9, 0.0];

#[test]
fn kinematic_backend_follows_within_velocity_limits_and_never_past_limits() {
    let chain = Chain::iiwa7();
    let mut b = KinematicBackend::new(&chain, &Q0, 0.001);
    let mut goal = Q0;
    goal[0] = 1.0;
    goal[3] = -5.0; // beyond the limit
    let mut last = b.state();
    for _ in 0..2000 {
        b.command(&joint_vector(&goal)).unwrap();
        let s = b.advance().unwrap();
        for i in 0..7 {
            let l = chain.joints()[i].limits;
            assert!(s.q[i] >= l.lower && s.q[i] <= l.upper);
            assert!((s.q[i] - last.q[i]).abs() <= l.velocity * 0.001 + 1e-12);
        }
        last = s;
    }
    assert!((last.q[0] - 1.0).abs() < 1e-12);
    assert_eq!(last.q[3], chain.lower()[3]);
    assert!((last.t - 2.0).abs() < 1e-9);
}

/// The "other process": a kinematic robot on the far side of a queue pair.
struct FakeRobot {
    inbox: VecDeque<JointCommand>,
    robot: KinematicBackend,
    alive: bool,
    delivered: usize,
}

impl ExternalLink for FakeRobot {
    fn publish(&mut self, command: &JointCommand) {
        self.inbox.push_back(*command);
    }
    fn receive(&mut self) -> Option<MeasuredState> {
        // The robot consumes commands and answers each with its state, unless it died.
        let command = self.inbox.pop_front()?;
        if !self.alive {
            return None;
        }
        self.robot.command(&command.q).unwrap();
        self.delivered += 1;
        Some(self.robot.advance().unwrap())
    }
}

#[test]
fn external_backend_publishes_commands_and_reads_states() {
    let chain = Chain::iiwa7();
    let link = FakeRobot {
        inbox: VecDeque::new(),
        robot: KinematicBackend::new(&chain, &Q0, 0.001),
        alive: true,
        delivered: 0,
    };
    let mut b = ExternalBackend::new(link, 7, MeasuredState::at_rest(&Q0), 0.001, 0.05);
    let mut goal = Q0;
    goal[1] += 0.1;
    for _ in 0..200 {
        b.command(&joint_vector(&goal)).unwrap();
        b.advance().unwrap();
    }
    assert!((b.state().q[1] - goal[1]).abs() < 1e-9);
    assert_eq!(b.link().delivered, 200);

    // The robot process dies: after the timeout the backend reports it.
    b.link_mut().alive = false;
    let mut err = None;
    for _ in 0..100 {
        if let Err(e) = b.advance() {
            err = Some(e);
            break;
        }
    }
    assert!(
        matches!(err, Some(BackendError::StateTimeout { .. })),
        "{err:?}"
    );
}

#[test]
fn external_backend_refuses_non_finite_commands_and_states() {
    /// Sends one state with a NaN, then nothing.
    struct NanOnce(bool);
    impl ExternalLink for NanOnce {
        fn publish(&mut self, _: &JointCommand) {}
        fn receive(&mut self) -> Option<MeasuredState> {
            if std::mem::take(&mut self.0) {
                let mut s = MeasuredState::at_rest(&Q0);
                s.q[0] = f64::NAN;
                Some(s)
            } else {
                None
            }
        }
    }
    let mut b = ExternalBackend::new(NanOnce(true), 7, MeasuredState::at_rest(&Q0), 0.001, 0.05);
    let mut q = joint_vector(&Q0);
    q[6] = f64::INFINITY;
    assert_eq!(
        b.command(&q),
        Err(BackendError::NonFiniteCommand { joint: 6 })
    );
    assert!(matches!(b.advance(), Err(BackendError::InvalidState(_))));
    assert_eq!(b.state().q[0], Q0[0], "the bad state was not taken");
}
