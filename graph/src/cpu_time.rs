//! CPU time of the calling thread, and of threads an operator started. Wall time inside an
//! operator overstates its cost whenever a graph has more busy nodes than the machine has
//! cores.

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

/// Threads an operator started (a library's encoder or writer), whose CPU its own thread's
/// clock does not see: [`Helpers::cpu_time`] reads them from `/proc/self/task/<id>/schedstat`
/// (Linux; elsewhere there are none to read).
#[derive(Clone, Debug, Default)]
pub struct Helpers {
    ids: Vec<u64>,
}

impl Helpers {
    /// `f()` and the threads it left running. Calls are serialised, so that operators built
    /// in parallel (trials of one process) do not take each other's threads for theirs; a
    /// thread other code starts meanwhile (a parallel trial's nodes, a library's pool) would
    /// be counted too, and the runtime starts its node threads under the same lock
    /// ([`Helpers::exclusive`]).
    pub fn spawned_by<T>(f: impl FnOnce() -> T) -> (T, Helpers) {
        let _guard = Helpers::exclusive();
        let before = task_ids();
        let r = f();
        let ids = task_ids().into_iter().filter(|id| !before.contains(id)).collect();
        (r, Helpers { ids })
    }

    /// Holds other `spawned_by` calls off while the guard lives: for code that starts threads.
    pub fn exclusive() -> std::sync::MutexGuard<'static, ()> {
        static ONE_AT_A_TIME: std::sync::Mutex<()> = std::sync::Mutex::new(());
        ONE_AT_A_TIME.lock().unwrap_or_else(|poisoned| poisoned.into_inner())
    }

    /// CPU time the threads have consumed so far (`None` when none can be read: not Linux,
    /// or they have ended).
    pub fn cpu_time(&self) -> Option<Duration> {
        let times: Vec<Duration> = self.ids.iter().filter_map(|&id| task_cpu_time(id)).collect();
        (!times.is_empty()).then(|| times.iter().sum())
    }
}

fn task_ids() -> Vec<u64> {
    let Ok(dir) = std::fs::read_dir("/proc/self/task") else { return Vec::new() };
    dir.filter_map(|e| e.ok()?.file_name().to_str()?.parse().ok()).collect()
}

/// The first field of schedstat: nanoseconds on a CPU.
fn task_cpu_time(id: u64) -> Option<Duration> {
    let text = std::fs::read_to_string(format!("/proc/self/task/{id}/schedstat")).ok()?;
    Some(Duration::from_nanos(text.split_whitespace().next()?.parse().ok()?))
}

#[cfg(test)]
mod tests {
    #[cfg(target_os = "linux")]
    #[test]
    fn a_helper_threads_cpu_is_read_while_it_runs() {
        let stop = std::sync::Arc::new(std::sync::atomic::AtomicBool::new(false));
        let flag = stop.clone();
        let (handle, helpers) = super::Helpers::spawned_by(|| {
            std::thread::spawn(move || {
                let mut x = 0u64;
                while !flag.load(std::sync::atomic::Ordering::Relaxed) {
                    x = std::hint::black_box(x.wrapping_add(1));
                }
            })
        });
        std::thread::sleep(std::time::Duration::from_millis(60));
        let cpu = helpers.cpu_time();
        stop.store(true, std::sync::atomic::Ordering::Relaxed);
        handle.join().expect("spinner");
        let cpu = cpu.expect("a running helper's CPU");
        assert!(cpu > std::time::Duration::from_millis(10), "{cpu:?}");
        assert!(super::Helpers::default().cpu_time().is_none());
    }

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
