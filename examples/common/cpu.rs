//! The process's CPU time, for the examples that report the cost of what they run: a loaded
//! machine does not inflate it as it does wall time.

/// CPU time this process has used so far, every thread (user and system), in seconds; NaN when
/// the clock cannot be read.
pub fn process_cpu_s() -> f64 {
    let mut ts = libc::timespec {
        tv_sec: 0,
        tv_nsec: 0,
    };
    // SAFETY: `ts` is a valid, writable timespec for the call.
    let r = unsafe { libc::clock_gettime(libc::CLOCK_PROCESS_CPUTIME_ID, &mut ts) };
    if r != 0 {
        return f64::NAN;
    }
    ts.tv_sec as f64 + 1e-9 * ts.tv_nsec as f64
}
