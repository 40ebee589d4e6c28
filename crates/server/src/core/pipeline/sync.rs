//! Stage 2, sync: the command meets the robot. The first cycle starts from the measured joints;
//! a requested re-sync, the first healthy state after a backend fault and a measurement that
//! left the command's tolerance re-start the command from the measured joints and hold for a
//! fresh clutch; a new contact holds for a fresh clutch, and is over once the arm is out of the
//! stop distance again.

use super::{Commanded, Setup, StepContext, guard};
use crate::core::status::{Status, StatusCode};

/// What the sync stage remembers between cycles.
#[derive(Debug, Clone, Copy, Default)]
pub struct SyncState {
    /// The command has been synced to the robot once.
    pub initialized: bool,
    /// A re-sync asked for from outside the core (the loop stalled, the owner changed).
    pub resync_request: Option<StatusCode>,
    /// The backend reported a fault; the next healthy state re-syncs.
    pub faulted: bool,
    /// A contact was detected and the arm has not yet backed out of the stop distance.
    pub contact: bool,
}

impl SyncState {
    /// Forgets everything: the next cycle syncs again from the measured state.
    pub fn reset(&mut self) {
        *self = SyncState::default();
    }
}

/// Syncs the command on the first cycle, re-syncs it when needed, and detects contacts.
pub fn run(
    ctx: &mut StepContext<'_>,
    state: &mut SyncState,
    command: &mut Commanded,
    setup: &Setup,
) {
    detect(ctx, state, command, setup);
    ctx.contact = state.contact;
}

fn detect(
    ctx: &mut StepContext<'_>,
    state: &mut SyncState,
    command: &mut Commanded,
    setup: &Setup,
) {
    if ctx.held() {
        return;
    }
    if !state.initialized {
        command.sync_to(&setup.chain, ctx.measured);
        state.initialized = true;
    }
    if let Some(reason) = resync_reason(state, ctx, command, setup) {
        command.sync_to(&setup.chain, ctx.measured);
        ctx.hold(Status::of(reason), true);
        return;
    }
    contact(ctx, state, command, setup);
}

/// Why the command must re-start from the measured joints this cycle, if it must: a request,
/// else (a fault marks the state) the first healthy state after a fault, else a joint farther
/// than `resync.tolerance` from the command.
pub fn resync_reason(
    state: &mut SyncState,
    ctx: &StepContext<'_>,
    command: &Commanded,
    setup: &Setup,
) -> Option<StatusCode> {
    let measured = ctx.measured;
    if let Some(reason) = state.resync_request.take() {
        Some(reason)
    } else if measured.backend_fault {
        state.faulted = true;
        None
    } else if std::mem::take(&mut state.faulted) {
        Some(StatusCode::Resynced)
    } else if (0..setup.chain.dof())
        .any(|i| (measured.q[i] - command.q[i]).abs() > setup.config.resync.tolerance)
    {
        Some(StatusCode::TrackingDeviation)
    } else {
        None
    }
}

/// A contact (reported by the backend, or the shapes touch at the command) holds and needs a
/// fresh clutch; it ends once nothing touches and every pair is out of its stop distance.
pub fn contact(
    ctx: &mut StepContext<'_>,
    state: &mut SyncState,
    command: &Commanded,
    setup: &Setup,
) {
    let cl = &setup.config.clearance;
    let touching = ctx.measured.collision || command.report.min_distance() <= 0.0;
    if touching && !state.contact {
        state.contact = true;
        let pair = guard::near_pair(&command.report, cl);
        ctx.hold(Status::with_pair(StatusCode::Collision, pair), true);
        return;
    }
    if state.contact && !touching && !guard::inside_stop_distance(&command.report, cl) {
        state.contact = false;
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::core::MeasuredState;
    use crate::core::config::TeleopConfig;

    const Q: [f64; 7] = [0.0, 0.6, 0.0, -1.2, 0.0, 0.9, 0.0];

    fn setup() -> (Setup, Commanded) {
        super::super::testing::fresh(TeleopConfig::default())
    }

    #[test]
    fn the_first_cycle_starts_from_the_measured_joints_without_holding() {
        let (setup, mut command) = setup();
        let measured = MeasuredState::at_rest(&Q);
        let mut state = SyncState::default();
        let mut ctx = StepContext::new(None, &measured, 0.001);
        run(&mut ctx, &mut state, &mut command, &setup);
        assert!(!ctx.held());
        assert_eq!(command.q[3], -1.2);
    }

    #[test]
    fn a_request_comes_first_then_a_fault_then_the_deviation() {
        let (setup, mut command) = setup();
        let mut measured = MeasuredState::at_rest(&Q);
        let mut state = SyncState::default();
        command.sync_to(&setup.chain, &measured);
        state.initialized = true;
        let ctx = StepContext::new(None, &measured, 0.001);
        assert_eq!(resync_reason(&mut state, &ctx, &command, &setup), None);
        state.resync_request = Some(StatusCode::LoopStalled);
        measured.backend_fault = true;
        let ctx = StepContext::new(None, &measured, 0.001);
        assert_eq!(
            resync_reason(&mut state, &ctx, &command, &setup),
            Some(StatusCode::LoopStalled)
        );
        assert!(!state.faulted, "the request took the cycle");
        assert_eq!(resync_reason(&mut state, &ctx, &command, &setup), None);
        assert!(state.faulted);
        measured.backend_fault = false;
        measured.q[1] += 1.0;
        let ctx = StepContext::new(None, &measured, 0.001);
        assert_eq!(
            resync_reason(&mut state, &ctx, &command, &setup),
            Some(StatusCode::Resynced),
            "the fault's re-sync before the deviation"
        );
        assert_eq!(
            resync_reason(&mut state, &ctx, &command, &setup),
            Some(StatusCode::TrackingDeviation)
        );
    }

    #[test]
    fn a_reported_contact_holds_once_for_a_fresh_clutch() {
        let (setup, mut command) = setup();
        let mut measured = MeasuredState::at_rest(&Q);
        command.sync_to(&setup.chain, &measured);
        let mut state = SyncState {
            initialized: true,
            ..SyncState::default()
        };
        measured.collision = true;
        let mut ctx = StepContext::new(None, &measured, 0.001);
        run(&mut ctx, &mut state, &mut command, &setup);
        let hold = ctx.hold.unwrap();
        assert_eq!(hold.status.code, StatusCode::Collision);
        assert!(hold.reclutch);
        // Still touching: no second hold, the contact stays.
        let mut ctx = StepContext::new(None, &measured, 0.001);
        run(&mut ctx, &mut state, &mut command, &setup);
        assert!(!ctx.held());
        assert!(state.contact);
        // Clear of everything: the contact is over.
        measured.collision = false;
        let mut ctx = StepContext::new(None, &measured, 0.001);
        run(&mut ctx, &mut state, &mut command, &setup);
        assert!(!state.contact);
    }
}
