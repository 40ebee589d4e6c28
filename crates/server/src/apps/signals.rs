//! Signals: only SIGINT and SIGTERM stop `serve`, `console` and `robot-sim`. Every other signal
//! whose default action would end, stop or interrupt the process is ignored, so a stray
//! SIGUSR1, SIGHUP, SIGPROF or Ctrl-Z (SIGTSTP) neither kills the loop nor ends it cleanly
//! by mistake. SIGSTOP and SIGKILL cannot be ignored: after SIGSTOP/SIGCONT the loop carries on,
//! holding (its pacer sees the stall).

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

/// Ignores every stray signal (call after the iceoryx2 node is created, which handles SIGINT
/// and SIGTERM).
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

/// For processes without an iceoryx2 node of their own (the console gateway): SIGINT and
/// SIGTERM set a flag that [`stop_requested`] reads; stray signals are ignored.
pub fn handle_termination() {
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
