//! Signals: only SIGINT and SIGTERM stop `serve`, `console`, `robot-sim` and `fri-sim`. Every
//! other signal whose default action would end, stop or interrupt the process is ignored, so a
//! stray SIGUSR1, SIGHUP, SIGPROF or Ctrl-Z (SIGTSTP) neither kills the loop nor ends it cleanly
//! by mistake. SIGSTOP and SIGKILL cannot be ignored: after SIGSTOP/SIGCONT the loop carries on,
//! holding (its pacer sees the stall).
//!
//! Each of these processes calls [`handle_termination`] before anything else, so a signal sent
//! once it has printed its start line is always handled as said here. The handlers are this
//! module's own, not iceoryx2's: iceoryx2 keeps only the *last* signal it caught, so a SIGTERM
//! followed by any other signal before the loop looked was lost (seen with a burst of signals),
//! and its nodes are opened with its signal handling disabled (a Python process using the
//! `Client` keeps its own Ctrl-C).

use std::sync::atomic::{AtomicBool, Ordering};

/// Signals ignored by [`ignore_stray_signals`]. SIGXFSZ among them: a file-size limit makes the
/// recording's writes fail (reported), it must not kill the loop.
const STRAY: [libc::c_int; 14] = [
    libc::SIGXFSZ,
    libc::SIGHUP,
    libc::SIGUSR1,
    libc::SIGUSR2,
    libc::SIGPIPE,
    libc::SIGALRM,
    libc::SIGTSTP,
    libc::SIGTTIN,
    libc::SIGTTOU,
    libc::SIGPROF,
    libc::SIGVTALRM,
    libc::SIGURG,
    libc::SIGWINCH,
    libc::SIGCONT,
];

/// Ignores every stray signal.
pub fn ignore_stray_signals() {
    for sig in STRAY {
        // SAFETY: SIG_IGN is a valid disposition for each of these catchable signals.
        unsafe {
            libc::signal(sig, libc::SIG_IGN);
        }
    }
}

static STOP: AtomicBool = AtomicBool::new(false);

extern "C" fn request_stop(_: libc::c_int) {
    STOP.store(true, Ordering::SeqCst);
}

/// SIGINT and SIGTERM set a flag that [`stop_requested`] reads (and that
/// [`wait_until`](crate::ipc::services::wait_until) wakes on); stray signals are ignored. Call it
/// first thing in a run: it clears the flag, so a run in a process that ran one before (a Python
/// script calling the command line twice) starts unstopped.
pub fn handle_termination() {
    STOP.store(false, Ordering::SeqCst);
    ignore_stray_signals();
    for sig in [libc::SIGINT, libc::SIGTERM] {
        // SAFETY: the handler only stores to an atomic, which is async-signal-safe.
        unsafe {
            libc::signal(
                sig,
                request_stop as extern "C" fn(libc::c_int) as libc::sighandler_t,
            );
        }
    }
}

/// Whether SIGINT or SIGTERM arrived since [`handle_termination`].
pub fn stop_requested() -> bool {
    STOP.load(Ordering::SeqCst)
}
