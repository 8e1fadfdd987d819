//! CPU time of this process or of the calling thread, for the benchmarks: unlike wall time it
//! does not grow while other processes share the cores. One clock for every benchmark
//! (`clock_gettime`, nanoseconds): `/proc/self/stat` counts in ticks of an assumed USER_HZ
//! (10 ms), too coarse for one correction.
use std::time::Duration;

/// CPU time all threads of this process have run so far (finished ones included).
pub fn process() -> Option<Duration> {
    #[cfg(unix)]
    return clock(libc::CLOCK_PROCESS_CPUTIME_ID);
    #[cfg(not(unix))]
    return None;
}

/// CPU time the calling thread has run so far.
pub fn thread() -> Option<Duration> {
    #[cfg(unix)]
    return clock(libc::CLOCK_THREAD_CPUTIME_ID);
    #[cfg(not(unix))]
    return None;
}

#[cfg(unix)]
fn clock(id: libc::clockid_t) -> Option<Duration> {
    let mut ts = libc::timespec {
        tv_sec: 0,
        tv_nsec: 0,
    };
    // SAFETY: clock_gettime writes one timespec through a valid pointer and reads nothing else.
    let rc = unsafe { libc::clock_gettime(id, &mut ts) };
    (rc == 0).then(|| Duration::new(ts.tv_sec as u64, ts.tv_nsec as u32))
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A busy thread's clock advances no faster than the wall clock, the process's at least
    /// as fast as the thread's, and a sleeping thread's barely at all.
    #[test]
    fn clocks_count_cpu_not_wall_time() {
        let (p0, t0) = (process().unwrap(), thread().unwrap());
        let start = std::time::Instant::now();
        let mut x = 0u64;
        while thread().unwrap() - t0 < Duration::from_millis(20) {
            assert!(
                start.elapsed() < Duration::from_secs(20),
                "the thread clock does not advance"
            );
            for _ in 0..10_000 {
                x = std::hint::black_box(x.wrapping_mul(6364136223846793005).wrapping_add(1));
            }
        }
        let busy = thread().unwrap() - t0;
        assert!(start.elapsed() + Duration::from_millis(1) >= busy);
        assert!(process().unwrap() - p0 >= busy);
        let t1 = thread().unwrap();
        std::thread::sleep(Duration::from_millis(30));
        assert!(thread().unwrap() - t1 < Duration::from_millis(5));
    }
}
