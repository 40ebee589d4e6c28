//! Real-time scheduling, memory locking and CPU pinning for the loop thread.

/// Real-time scheduling, memory locking and CPU pinning, each when permitted; returns what
/// happened, one line each.
pub(crate) fn configure_realtime(
    priority: i32,
    cpu: Option<usize>,
    lock_memory: bool,
) -> Vec<String> {
    let mut report = Vec::new();
    if lock_memory {
        // SAFETY: plain syscall with constant flags.
        let rc = unsafe { libc::mlockall(libc::MCL_CURRENT | libc::MCL_FUTURE) };
        report.push(if rc == 0 {
            "memory locked (mlockall)".into()
        } else {
            format!("memory not locked: {}", std::io::Error::last_os_error())
        });
    }
    if priority > 0 {
        let param = libc::sched_param {
            sched_priority: priority,
        };
        // SAFETY: `param` is a valid sched_param for this thread (pid 0).
        let rc = unsafe { libc::sched_setscheduler(0, libc::SCHED_FIFO, &param) };
        report.push(if rc == 0 {
            format!("SCHED_FIFO priority {priority}")
        } else {
            format!(
                "real-time scheduling not permitted ({}); running SCHED_OTHER",
                std::io::Error::last_os_error()
            )
        });
    }
    if let Some(cpu) = cpu {
        // SAFETY: cpu_set_t is plain data; CPU_SET writes inside it.
        let rc = unsafe {
            let mut set: libc::cpu_set_t = std::mem::zeroed();
            libc::CPU_SET(cpu, &mut set);
            libc::sched_setaffinity(0, std::mem::size_of::<libc::cpu_set_t>(), &set)
        };
        report.push(if rc == 0 {
            format!("pinned to CPU {cpu}")
        } else {
            format!(
                "not pinned to CPU {cpu}: {}",
                std::io::Error::last_os_error()
            )
        });
    }
    report
}
