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
//! 1. timing: a [`Tick`] from the [`Pacer`] gives the cycle's `dt` (the wall-clock time since the
//!    last cycle, never more than the nominal period: a late cycle runs once, and no command
//!    steps further than one period's worth); a stall of more than `max_missed` periods
//!    re-syncs the core to the robot and needs a fresh clutch;
//! 2. inputs: every input received is handed to the sink (`/input` records them as received);
//!    [`Ownership`] picks the owner's newest (others are refused and counted); a change of
//!    client forgets the old client's sequence, a change of owner drops the clutch;
//! 3. [`Teleop::step`] validates the input, runs the controllers and shapes the command;
//! 4. the robot backend takes the command and advances; a failure flags the measured state
//!    (`backend_fault`), so the next step holds and re-syncs when the robot is back;
//! 5. the state and feedback messages are built and handed to the sink.

use crate::core::input::OperatorInput;
use crate::core::ownership::{Admission, Ownership};
use crate::core::status::StatusCode;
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
    /// The client owning control (set by [`Cycle::run`]).
    pub owner: Option<u64>,
    /// Inputs refused this cycle because another client owns control (set by [`Cycle::run`]).
    pub refused_inputs: u32,
    /// Whether writing the recording has failed.
    pub recording_failed: bool,
    /// The backend's fault code this cycle, 0 for none (set by [`Cycle::run`]).
    pub fault: u32,
}

/// The timing of one cycle, from a [`Pacer`] (or made up by an offline caller).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Tick {
    /// When the cycle started, s (wall clock since the start, or simulated time).
    pub now: f64,
    /// The cycle's period: the time since the previous cycle, at most the nominal period, s.
    pub dt: f64,
    /// Whole periods missed since the previous cycle (0 when on time).
    pub missed: u64,
    /// More periods were missed than allowed: the core re-syncs and needs a fresh clutch.
    pub stalled: bool,
}

impl Tick {
    /// An on-time cycle at `now` of `dt` seconds (offline runs).
    pub fn on_time(now: f64, dt: f64) -> Self {
        Tick {
            now,
            dt,
            missed: 0,
            stalled: false,
        }
    }
}

/// Wall-clock pacing on absolute deadlines that never catches up: a late cycle runs once, with
/// the real elapsed time bounded by the nominal period, and the next deadline is a period after
/// it. Pure: it is fed the clock's readings, so tests can make the clock jump.
///
/// ```
/// use selfmotion_server::Pacer;
/// let mut pacer = Pacer::new(0.001, 5);
/// let first = pacer.tick(0.0);
/// assert_eq!(first.dt, 0.001);
/// assert!((pacer.deadline() - 0.001).abs() < 1e-12);
/// let late = pacer.tick(0.0035); // 2.5 periods late
/// assert_eq!((late.dt, late.missed, late.stalled), (0.001, 2, false));
/// let stalled = pacer.tick(2.0); // the process was stopped for 2 s
/// assert!(stalled.stalled && stalled.dt == 0.001);
/// assert!((pacer.deadline() - 2.001).abs() < 1e-12, "no catch-up burst");
/// ```
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Pacer {
    period: f64,
    max_missed: u64,
    last: Option<f64>,
    deadline: f64,
}

impl Pacer {
    /// Pacing at `period` seconds; more than `max_missed` missed periods is a stall.
    pub fn new(period: f64, max_missed: u64) -> Self {
        Pacer {
            period,
            max_missed,
            last: None,
            deadline: 0.0,
        }
    }

    /// The nominal period, s.
    pub fn period(&self) -> f64 {
        self.period
    }

    /// When the next cycle is due, on the clock [`Pacer::tick`] is fed.
    pub fn deadline(&self) -> f64 {
        self.deadline
    }

    /// A cycle starts at `now`.
    pub fn tick(&mut self, now: f64) -> Tick {
        let elapsed = match self.last {
            Some(last) => now - last,
            None => self.period,
        };
        self.last = Some(now);
        let missed = if elapsed.is_finite() && elapsed > self.period {
            ((elapsed - self.period) / self.period + 1e-9).floor() as u64
        } else {
            0
        };
        // On the grid while less than a period late; a period after now otherwise (no catch-up).
        self.deadline += self.period;
        if self.deadline < now || !self.deadline.is_finite() {
            self.deadline = now + self.period;
        }
        Tick {
            now,
            dt: if elapsed.is_finite() {
                elapsed.clamp(self.period * 1e-3, self.period)
            } else {
                self.period
            },
            missed,
            stalled: missed > self.max_missed,
        }
    }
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
    ownership: Ownership,
    report: CycleReport,
}

impl std::fmt::Debug for Cycle {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Cycle")
            .field("cycle", &self.cycle)
            .field("dof", &self.backend.dof())
            .field("owner", &self.ownership.owner())
            .finish()
    }
}

impl Cycle {
    /// A cycle of `teleop` driving `backend`, starting from the backend's current state. The
    /// control lease lasts the core's input timeout.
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
        let lease = teleop.config().input.timeout;
        Cycle {
            teleop,
            backend,
            measured,
            cycle: 0,
            client: None,
            ownership: Ownership::new(lease),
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

    /// The client owning control, if any.
    pub fn owner(&self) -> Option<u64> {
        self.ownership.owner()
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

    /// Drives another robot with another core from now on (the cycle counter and time go on).
    pub fn replace(&mut self, teleop: Teleop, backend: Box<dyn Backend>) {
        self.teleop = teleop;
        self.replace_backend(backend);
    }

    /// Forgets the command, the clutch, the client and the lease; the next cycle starts again
    /// from the robot's measured state.
    pub fn restart(&mut self) {
        self.teleop.reset();
        self.client = None;
        self.ownership = Ownership::new(self.teleop.config().input.timeout);
        self.measured = self.backend.state();
    }

    /// Runs one offline cycle (a session, the demo, the scripted operator): `input` from client 0,
    /// on time, `dt` seconds, at simulated time (cycles run + 1) · `dt`.
    pub fn run_offline(
        &mut self,
        input: &OperatorInput,
        dt: f64,
        sink: &mut impl CycleSink,
    ) -> &CycleReport {
        let t = (self.cycle + 1) as f64 * dt;
        let msg = OperatorInputMsg::from_input(input, 0);
        self.run(
            std::slice::from_ref(&msg),
            Tick::on_time(t, dt),
            CycleStats::offline(t),
            sink,
        )
    }

    /// Runs one cycle timed by `tick` on `inputs` (every operator input received since the last
    /// cycle, oldest first) and hands the result to `sink`. `stats` carries the caller's loop
    /// figures; the cycle counter, time, owner and refusals are set here.
    pub fn run(
        &mut self,
        inputs: &[OperatorInputMsg],
        tick: Tick,
        stats: CycleStats,
        sink: &mut impl CycleSink,
    ) -> &CycleReport {
        self.cycle += 1;
        let mut stats = CycleStats {
            cycle: self.cycle,
            t: tick.now,
            ..stats
        };
        if tick.stalled {
            self.teleop.request_resync(StatusCode::LoopStalled);
        }
        if self.ownership.expire(tick.now) {
            self.teleop.forget_sequence();
        }
        // The owner's newest input (or, with no owner, the first claimant's), others refused.
        let mut chosen: Option<&OperatorInputMsg> = None;
        let mut refused = 0u32;
        for m in inputs {
            sink.input(tick.now, m);
            if m.releases() {
                if self.ownership.release(m.client_id) {
                    self.teleop.forget_sequence();
                    self.teleop.require_reclutch();
                }
                continue;
            }
            let admitted = match self.ownership.check(m.client_id) {
                Admission::Refused => false,
                Admission::Owner => true,
                Admission::Claim { .. } => chosen.is_none_or(|c| c.client_id == m.client_id),
            };
            if admitted {
                chosen = Some(m);
            } else {
                refused += 1;
            }
        }
        if let Some(m) = chosen {
            if let Admission::Claim { changed: true } = self.ownership.check(m.client_id) {
                self.teleop.require_reclutch();
            }
            if self.client != Some(m.client_id) {
                self.client = Some(m.client_id);
                self.teleop.forget_sequence();
            }
        }
        let input: Option<OperatorInput> = chosen.map(OperatorInputMsg::to_input);
        let output = self.teleop.step(input.as_ref(), &self.measured, tick.dt);
        if let Some(m) = chosen {
            if output.input_seq == Some(m.seq) {
                self.ownership.accepted(m.client_id, tick.now);
            }
        }
        let advanced = self
            .backend
            .command(&output.q_cmd)
            .and_then(|_| self.backend.advance(tick.dt));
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
        stats.owner = self.ownership.owner();
        stats.refused_inputs = refused;
        stats.fault = backend_error.as_ref().map_or(0, BackendError::code);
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
