//! CPU time of the calling thread. Wall time inside an operator overstates its cost
//! whenever a graph has more busy nodes than the machine has cores.

use std::time::Duration;

/// CPU time the calling thread has consumed; `None` where there is no per-thread clock.
pub fn thread_cpu_time() -> Option<Duration> {
    #[cfg(unix)]
    {
        let mut ts = libc::timespec { tv_sec: 0, tv_nsec: 0 };
        // SAFETY: `ts` is a valid, writable timespec; the call only writes it.
        let status = unsafe { libc::clock_gettime(libc::CLOCK_THREAD_CPUTIME_ID, &mut ts) };
        (status == 0).then(|| Duration::new(ts.tv_sec as u64, ts.tv_nsec as u32))
    }
    #[cfg(not(unix))]
    {
        None
    }
}

/// `f()` and the CPU time it took, µs (NaN without a per-thread clock).
pub fn cpu_timed<T>(f: impl FnOnce() -> T) -> (T, f64) {
    let start = thread_cpu_time();
    let r = f();
    let us = match (start, thread_cpu_time()) {
        (Some(a), Some(b)) => b.saturating_sub(a).as_secs_f64() * 1e6,
        _ => f64::NAN,
    };
    (r, us)
}

#[cfg(test)]
mod tests {
    #[test]
    fn spinning_consumes_cpu_time_sleeping_does_not() {
        let Some(t0) = super::thread_cpu_time() else { return };
        std::thread::sleep(std::time::Duration::from_millis(50));
        let t1 = super::thread_cpu_time().expect("clock");
        let mut x = 0u64;
        let start = std::time::Instant::now();
        while start.elapsed() < std::time::Duration::from_millis(50) {
            x = std::hint::black_box(x.wrapping_add(1));
        }
        let t2 = super::thread_cpu_time().expect("clock");
        assert!(t1 - t0 < std::time::Duration::from_millis(20), "sleep cost {:?}", t1 - t0);
        assert!(t2 - t1 > std::time::Duration::from_millis(10), "spin cost {:?}", t2 - t1);
    }
}
