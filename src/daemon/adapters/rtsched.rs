//! Real-time scheduling and memory locking for the control thread.
//!
//! Purpose: the control loop asks for SCHED_FIFO at a configured priority and
//! the process locks its memory, so a page fault or a busy CPU does not make
//! a tick late. Both need privileges (CAP_SYS_NICE / RLIMIT_RTPRIO,
//! CAP_IPC_LOCK / RLIMIT_MEMLOCK); without them the daemon warns and carries
//! on with normal scheduling: a stock kernel is fine at 100–200 Hz.
//!
//! Invariants: only the calling thread's policy changes (never the process's
//! other threads), and a failure is reported, never fatal.

/// Why a real-time request was refused.
#[derive(Debug, thiserror::Error)]
pub(crate) enum RtError {
    /// `sched_setscheduler` failed (usually EPERM without CAP_SYS_NICE or
    /// LimitRTPRIO).
    #[error("SCHED_FIFO priority {priority} refused: {source}")]
    Scheduler {
        /// The priority asked for.
        priority: u8,
        /// The OS error.
        source: std::io::Error,
    },
    /// `mlockall` failed (usually ENOMEM/EPERM under RLIMIT_MEMLOCK).
    #[error("mlockall refused: {0}")]
    LockMemory(std::io::Error),
}

/// Switches the calling thread to SCHED_FIFO at `priority` (1–99).
pub(crate) fn set_fifo_priority(priority: u8) -> Result<(), RtError> {
    let param = libc::sched_param {
        sched_priority: i32::from(priority),
    };
    // SAFETY: `param` is a valid sched_param for the duration of the call;
    // pid 0 means the calling thread (Linux applies the policy per thread).
    let rc = unsafe { libc::sched_setscheduler(0, libc::SCHED_FIFO, &param) };
    if rc == 0 {
        Ok(())
    } else {
        Err(RtError::Scheduler {
            priority,
            source: std::io::Error::last_os_error(),
        })
    }
}

#[cfg(test)]
/// The calling thread's scheduling policy (`libc::SCHED_*`).
pub(crate) fn current_policy() -> i32 {
    // SAFETY: plain syscall without pointers; pid 0 = calling thread.
    unsafe { libc::sched_getscheduler(0) }
}

/// Locks all current and future pages of the process into RAM.
pub(crate) fn lock_all_memory() -> Result<(), RtError> {
    // SAFETY: plain syscall without pointers.
    let rc = unsafe { libc::mlockall(libc::MCL_CURRENT | libc::MCL_FUTURE) };
    if rc == 0 {
        Ok(())
    } else {
        Err(RtError::LockMemory(std::io::Error::last_os_error()))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn fifo_request_succeeds_or_reports_why() {
        // Run in a scratch thread so the test runner's threads keep their
        // policy whatever happens.
        std::thread::spawn(|| match set_fifo_priority(10) {
            Ok(()) => assert_eq!(current_policy(), libc::SCHED_FIFO),
            Err(e) => {
                assert_eq!(current_policy(), libc::SCHED_OTHER);
                assert!(e.to_string().contains("SCHED_FIFO priority 10"), "{e}");
            }
        })
        .join()
        .unwrap();
    }
}
