//! One control cycle, written once: input → core step → command → robot → messages → sinks.
//!
//! [`Cycle::run`] is the only place a cycle is assembled. `selfmotion serve`, the offline
//! [`Session`](crate::apps::session::Session), the demo and the scripted study operator all run
//! their cycles through it; what they differ in is where the input comes from (iceoryx2, a
//! script, a Python call) and which [`CycleSink`]s receive the result (the iceoryx2 publishers,
//! the recorder, nothing). A cycle never allocates, locks or does I/O itself; sinks on the
//! real-time path (the iceoryx2 publishers, the recorder's lock-free ring) must not either.
//!
//! Steps of [`Cycle::run`]:
//! 1. the input (newest of the cycle, if any) is handed to the sink (`/input` is recorded as
//!    received) and to the core; a new client forgets the old client's sequence;
//! 2. [`Teleop::step`] validates it and computes the joint command;
//! 3. the robot backend takes the command and advances; a failure flags the measured state
//!    (`backend_fault`), so the next step holds;
//! 4. the state and feedback messages are built and handed to the sink.

use crate::core::input::OperatorInput;
use crate::core::{MeasuredState, Teleop, TeleopOutput};
use crate::robot::{Backend, BackendError};
use crate::wire::{FeedbackMsg, OperatorInputMsg, RobotStateMsg};

/// Loop statistics that go into every state message.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct CycleStats {
    /// Cycle counter (set by [`Cycle::run`]).
    pub cycle: u64,
    /// Server time, s.
    pub t: f64,
    /// Lateness of this cycle's start, s.
    pub period_error: f64,
    /// Compute time of the previous cycle, s.
    pub compute_time: f64,
    /// Overruns so far.
    pub overruns: u64,
    /// Inputs received this cycle.
    pub inputs_received: u32,
    /// Distinct clients seen.
    pub clients_seen: u32,
}

impl CycleStats {
    /// The statistics of an offline cycle at simulated time `t` with one input from one client.
    pub fn offline(t: f64) -> Self {
        CycleStats {
            t,
            inputs_received: 1,
            clients_seen: 1,
            ..Default::default()
        }
    }
}

/// What one cycle produced.
#[derive(Debug, Clone, PartialEq)]
pub struct CycleReport {
    /// The core's output (command, mode, status, feedback).
    pub output: TeleopOutput,
    /// The robot's state after the cycle.
    pub measured: MeasuredState,
    /// The state message of the cycle.
    pub state: RobotStateMsg,
    /// The feedback message of the cycle.
    pub feedback: FeedbackMsg,
    /// Why the backend failed this cycle, if it did (the next cycle holds).
    pub backend_error: Option<BackendError>,
}

/// Where a cycle's results go: the iceoryx2 publishers, the recorder, a test's probe.
///
/// Implementations on the real-time path must not allocate, lock, block or print.
pub trait CycleSink {
    /// An operator input received this cycle, at server time `t` (called for every input
    /// received, the applied one included, before the step).
    fn input(&mut self, t: f64, input: &OperatorInputMsg) {
        let _ = (t, input);
    }

    /// The cycle's result.
    fn cycle(&mut self, report: &CycleReport);
}

/// No sink.
impl CycleSink for () {
    fn cycle(&mut self, _: &CycleReport) {}
}

/// An optional sink (a recorder that may not be running).
impl<S: CycleSink> CycleSink for Option<S> {
    fn input(&mut self, t: f64, input: &OperatorInputMsg) {
        if let Some(s) = self {
            s.input(t, input);
        }
    }

    fn cycle(&mut self, report: &CycleReport) {
        if let Some(s) = self {
            s.cycle(report);
        }
    }
}

/// Two sinks, in order.
impl<A: CycleSink, B: CycleSink> CycleSink for (A, B) {
    fn input(&mut self, t: f64, input: &OperatorInputMsg) {
        self.0.input(t, input);
        self.1.input(t, input);
    }

    fn cycle(&mut self, report: &CycleReport) {
        self.0.cycle(report);
        self.1.cycle(report);
    }
}

impl<S: CycleSink + ?Sized> CycleSink for &mut S {
    fn input(&mut self, t: f64, input: &OperatorInputMsg) {
        (**self).input(t, input);
    }

    fn cycle(&mut self, report: &CycleReport) {
        (**self).cycle(report);
    }
}

/// The control core and the robot it drives, run one cycle at a time.
pub struct Cycle {
    teleop: Teleop,
    backend: Box<dyn Backend>,
    measured: MeasuredState,
    cycle: u64,
    client: Option<u64>,
    report: CycleReport,
}

impl std::fmt::Debug for Cycle {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Cycle")
            .field("cycle", &self.cycle)
            .field("dof", &self.backend.dof())
            .finish()
    }
}

impl Cycle {
    /// A cycle of `teleop` driving `backend`, starting from the backend's current state.
    pub fn new(teleop: Teleop, backend: Box<dyn Backend>) -> Self {
        let measured = backend.state();
        let dof = teleop.chain().dof();
        let output = teleop.idle_output();
        let stats = CycleStats::default();
        let report = CycleReport {
            state: RobotStateMsg::new(&output, &measured, dof, &stats),
            feedback: FeedbackMsg::new(&output, &stats),
            output,
            measured,
            backend_error: None,
        };
        Cycle {
            teleop,
            backend,
            measured,
            cycle: 0,
            client: None,
            report,
        }
    }

    /// The core.
    pub fn teleop(&self) -> &Teleop {
        &self.teleop
    }

    /// The robot.
    pub fn backend(&self) -> &dyn Backend {
        self.backend.as_ref()
    }

    /// The robot's state after the last cycle.
    pub fn measured(&self) -> &MeasuredState {
        &self.measured
    }

    /// Cycles run.
    pub fn cycles(&self) -> u64 {
        self.cycle
    }

    /// The last cycle's report.
    pub fn last(&self) -> &CycleReport {
        &self.report
    }

    /// Drives another robot from now on (the demo's second condition starts a fresh arm) and
    /// forgets the command and the clutch, so the core re-starts from the new robot's state.
    pub fn replace_backend(&mut self, backend: Box<dyn Backend>) {
        self.backend = backend;
        self.restart();
    }

    /// Forgets the command, the clutch and the client; the next cycle starts again from the
    /// robot's measured state.
    pub fn restart(&mut self) {
        self.teleop.reset();
        self.client = None;
        self.measured = self.backend.state();
    }

    /// Runs one cycle of `dt` seconds on `input` (the newest operator input received since the
    /// last cycle, if any) and hands the result to `sink`. `stats` carries the caller's timing
    /// and input counts; the cycle counter is set here.
    pub fn run(
        &mut self,
        input: Option<&OperatorInputMsg>,
        dt: f64,
        stats: CycleStats,
        sink: &mut impl CycleSink,
    ) -> &CycleReport {
        self.cycle += 1;
        let stats = CycleStats {
            cycle: self.cycle,
            ..stats
        };
        let input: Option<OperatorInput> = input.map(|m| {
            sink.input(stats.t, m);
            if self.client != Some(m.client_id) {
                self.client = Some(m.client_id);
                self.teleop.forget_sequence();
            }
            m.to_input()
        });
        let output = self.teleop.step(input.as_ref(), &self.measured, dt);
        let advanced = self
            .backend
            .command(&output.q_cmd)
            .and_then(|_| self.backend.advance());
        let backend_error = match advanced {
            Ok(state) => {
                self.measured = state;
                None
            }
            Err(e) => {
                // The backend failed this cycle (an external robot went silent): flag the state so
                // the core holds the arm until the robot answers again.
                self.measured = self.backend.state();
                self.measured.backend_fault = true;
                Some(e)
            }
        };
        let dof = self.teleop.chain().dof();
        self.report.state = RobotStateMsg::new(&output, &self.measured, dof, &stats);
        self.report.feedback = FeedbackMsg::new(&output, &stats);
        self.report.output = output;
        self.report.measured = self.measured;
        self.report.backend_error = backend_error;
        sink.cycle(&self.report);
        &self.report
    }
}
