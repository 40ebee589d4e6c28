//! The kinematic backend and the external-robot seam.
#![allow(clippy::needless_range_loop)] // index-heavy joint checks read best with indices

use std::collections::VecDeque;

use selfmotion_kinematics::{Chain, joint_vector};
use selfmotion_server::MeasuredState;
use selfmotion_server::robot::{
    Backend, BackendError, ExternalBackend, ExternalLink, JointCommand, KinematicBackend,
};
use selfmotion_server::wire::MeasuredStateMsg;

const Q0: [f64; 7] = [0.0, 0.6, 0.0, -1.2, 0.0, 0.9, 0.0];

#[test]
fn kinematic_backend_follows_within_velocity_limits_and_never_past_limits() {
    let chain = Chain::iiwa7();
    let mut b = KinematicBackend::new(&chain, &Q0);
    let mut goal = Q0;
    goal[0] = 1.0;
    goal[3] = -5.0; // beyond the limit
    let mut last = b.state();
    for _ in 0..2000 {
        b.command(&joint_vector(&goal)).unwrap();
        let s = b.advance(0.001).unwrap();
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

/// The "other process": a kinematic robot that publishes one state per period and takes the
/// newest command it has received.
struct FakeRobot {
    inbox: VecDeque<JointCommand>,
    robot: KinematicBackend,
    alive: bool,
    answered: bool,
    delivered: usize,
}

impl FakeRobot {
    fn new() -> Self {
        FakeRobot {
            inbox: VecDeque::new(),
            robot: KinematicBackend::new(&Chain::iiwa7(), &Q0),
            alive: true,
            answered: false,
            delivered: 0,
        }
    }
}

impl ExternalLink for FakeRobot {
    fn publish(&mut self, command: &JointCommand) {
        self.inbox.push_back(*command);
    }
    fn receive(&mut self) -> Option<MeasuredStateMsg> {
        // One state per call pair (the backend drains until None).
        if !self.alive || std::mem::take(&mut self.answered) {
            return None;
        }
        while let Some(c) = self.inbox.pop_front() {
            self.robot.command(&c.q).unwrap();
            self.delivered += 1;
        }
        self.answered = true;
        Some(message(&self.robot.advance(0.001).unwrap(), 7))
    }
}

fn message(s: &MeasuredState, dof: u32) -> MeasuredStateMsg {
    let mut q = [0.0; 8];
    let mut qd = [0.0; 8];
    q.copy_from_slice(s.q.as_slice());
    qd.copy_from_slice(s.qd.as_slice());
    MeasuredStateMsg {
        t: s.t,
        dof,
        collision: 0,
        q,
        qd,
        setpoint: [0.0; 8],
        has_setpoint: 0,
        compliant: 0,
    }
}

/// Sends the given messages, one per advance, then nothing.
struct Script(VecDeque<MeasuredStateMsg>, bool);

impl ExternalLink for Script {
    fn publish(&mut self, _: &JointCommand) {}
    fn receive(&mut self) -> Option<MeasuredStateMsg> {
        if std::mem::take(&mut self.1) {
            return None;
        }
        self.1 = true;
        self.0.pop_front()
    }
}

fn scripted(messages: Vec<MeasuredStateMsg>) -> ExternalBackend<Script> {
    ExternalBackend::new(
        Script(messages.into(), false),
        &Chain::iiwa7(),
        MeasuredState::at_rest(&Q0),
        0.05,
    )
}

fn at(t: f64) -> MeasuredStateMsg {
    let mut s = MeasuredState::at_rest(&Q0);
    s.t = t;
    message(&s, 7)
}

#[test]
fn external_backend_publishes_commands_and_reads_states() {
    let mut b = ExternalBackend::new(
        FakeRobot::new(),
        &Chain::iiwa7(),
        MeasuredState::at_rest(&Q0),
        0.05,
    );
    let mut goal = Q0;
    goal[1] += 0.1;
    for _ in 0..200 {
        b.command(&joint_vector(&goal)).unwrap();
        b.advance(0.001).unwrap();
    }
    assert!((b.state().q[1] - goal[1]).abs() < 1e-9);
    assert_eq!(
        b.link().delivered,
        199,
        "every command after the first state"
    );

    // The robot process dies: after the timeout the backend reports it.
    b.link_mut().alive = false;
    let mut err = None;
    for _ in 0..100 {
        if let Err(e) = b.advance(0.001) {
            err = Some(e);
            break;
        }
    }
    assert!(
        matches!(err, Some(BackendError::StateTimeout { .. })),
        "{err:?}"
    );
    assert!(!b.connected(), "a silent robot must connect again");
}

#[test]
fn external_backend_sends_nothing_and_faults_until_the_robot_connects() {
    let mut b = scripted(vec![]);
    assert_eq!(b.advance(0.001), Err(BackendError::NotConnected));
    let mut b = ExternalBackend::new(
        FakeRobot {
            alive: false,
            ..FakeRobot::new()
        },
        &Chain::iiwa7(),
        MeasuredState::at_rest(&Q0),
        0.05,
    );
    for _ in 0..10 {
        assert_eq!(b.advance(0.001), Err(BackendError::NotConnected));
    }
    assert!(
        b.link().inbox.is_empty(),
        "no command before the first state"
    );
}

#[test]
fn external_states_with_the_wrong_number_of_joints_are_refused() {
    for dof in [0, 3, 8] {
        let mut b = scripted(vec![message(&MeasuredState::at_rest(&Q0), dof)]);
        assert_eq!(
            b.advance(0.001),
            Err(BackendError::DofMismatch {
                expected: 7,
                got: dof as usize
            })
        );
    }
}

#[test]
fn external_states_outside_the_limits_or_with_infinite_velocities_are_refused() {
    let mut far = at(0.001);
    far.q[3] = 3.0; // A4's limit is 2.09 rad
    assert!(matches!(
        scripted(vec![far]).advance(0.001),
        Err(BackendError::OutOfLimits { joint: 3, .. })
    ));
    let mut fast = at(0.001);
    fast.qd[2] = f64::INFINITY;
    assert!(matches!(
        scripted(vec![fast]).advance(0.001),
        Err(BackendError::InvalidState(_))
    ));
    let mut nan = at(0.001);
    nan.q[0] = f64::NAN;
    let mut b = scripted(vec![nan]);
    assert!(matches!(
        b.advance(0.001),
        Err(BackendError::InvalidState(_))
    ));
    assert_eq!(b.state().q[0], Q0[0], "the bad state was not taken");
}

#[test]
fn an_external_state_re_sent_forever_is_a_fault() {
    let mut b = scripted(vec![at(0.5); 200]);
    let mut err = None;
    for _ in 0..200 {
        if let Err(e) = b.advance(0.001) {
            err = Some(e);
            break;
        }
    }
    assert!(
        matches!(err, Some(BackendError::StateNotAdvancing { .. })),
        "{err:?}"
    );
}

#[test]
fn external_backend_refuses_non_finite_commands() {
    let mut b = scripted(vec![]);
    let mut q = joint_vector(&Q0);
    q[6] = f64::INFINITY;
    assert_eq!(
        b.command(&q),
        Err(BackendError::NonFiniteCommand { joint: 6 })
    );
}
