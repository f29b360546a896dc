//! Real-time settings of a participant process and absolute-deadline
//! pacing on the monotonic clock. Each setting is applied where the user
//! has the rights; a refusal is reported plainly, never fatal.

use crate::error::Error;
use std::time::Duration;

/// What `cosim run --rt-priority N --cpus LIST --mlock` asks of every participant.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct RtOptions {
    /// SCHED_FIFO at this priority (1..=99).
    pub priority: Option<i32>,
    /// Run on these CPUs only.
    pub cpus: Option<Vec<usize>>,
    /// Lock all memory (no page faults mid-run).
    pub mlock: bool,
}

/// Parse a CPU list such as "0", "0,1" or "0-3".
pub fn parse_cpus(text: &str) -> Result<Vec<usize>, Error> {
    let n = std::thread::available_parallelism().map(|n| n.get()).unwrap_or(1);
    let mut cpus = Vec::new();
    for part in text.split(',') {
        let bad =
            || Error::Realtime(format!("--cpus '{text}': use CPU numbers 0..{} as a list (0,1) or range (0-1)", n - 1));
        let (a, b) = match part.trim().split_once('-') {
            Some((a, b)) => {
                (a.trim().parse::<usize>().map_err(|_| bad())?, b.trim().parse::<usize>().map_err(|_| bad())?)
            }
            None => {
                let a = part.trim().parse::<usize>().map_err(|_| bad())?;
                (a, a)
            }
        };
        if a > b || b >= n {
            return Err(bad());
        }
        cpus.extend(a..=b);
    }
    cpus.sort_unstable();
    cpus.dedup();
    Ok(cpus)
}

/// Apply `opts` to this process; one line per setting, saying whether it
/// took effect.
pub fn apply(opts: &RtOptions) -> Vec<String> {
    let mut report = Vec::new();
    // Timer slack 1 ns: sleeps and timed waits end when asked, not up to
    // 50 us later (the default), which is most of a 100 us tick.
    report.push(match nix::sys::prctl::set_timerslack(1) {
        Ok(()) => "timer slack 1 ns: applied".to_string(),
        Err(e) => format!("timer slack 1 ns: refused ({e})"),
    });
    if let Some(p) = opts.priority {
        report.push(match set_fifo(p) {
            Ok(()) => format!("SCHED_FIFO priority {p}: applied"),
            Err(e) => format!("SCHED_FIFO priority {p}: refused ({e}; needs CAP_SYS_NICE or an rtprio limit)"),
        });
    }
    if let Some(cpus) = &opts.cpus {
        let mut set = nix::sched::CpuSet::new();
        let r = cpus
            .iter()
            .try_for_each(|&c| set.set(c))
            .and_then(|_| nix::sched::sched_setaffinity(nix::unistd::Pid::from_raw(0), &set));
        report.push(match r {
            Ok(()) => format!("CPU affinity {cpus:?}: applied"),
            Err(e) => format!("CPU affinity {cpus:?}: refused ({e})"),
        });
    }
    if opts.mlock {
        use nix::sys::mman::{MlockAllFlags, mlockall};
        report.push(match mlockall(MlockAllFlags::MCL_CURRENT | MlockAllFlags::MCL_FUTURE) {
            Ok(()) => "mlockall: applied".to_string(),
            Err(e) => format!("mlockall: refused ({e}; needs CAP_IPC_LOCK or a memlock limit)"),
        });
    }
    report
}

#[allow(unsafe_code)]
fn set_fifo(priority: i32) -> Result<(), Error> {
    let param = libc::sched_param { sched_priority: priority };
    // SAFETY: sched_setscheduler reads one plain struct that outlives the
    // call; pid 0 is this process; no memory is shared or retained.
    let r = unsafe { libc::sched_setscheduler(0, libc::SCHED_FIFO, &param) };
    if r == 0 { Ok(()) } else { Err(Error::Realtime(std::io::Error::last_os_error().to_string())) }
}

/// The monotonic clock, ns (the clock `Instant` reads on Linux).
pub fn now_ns() -> u64 {
    nix::time::clock_gettime(nix::time::ClockId::CLOCK_MONOTONIC)
        .map(|t| t.tv_sec() as u64 * 1_000_000_000 + t.tv_nsec() as u64)
        .unwrap_or(0)
}

/// Sleep until `deadline_ns` on the monotonic clock: an absolute sleep
/// (no drift from computing a relative one) to `spin` before it, then
/// spin to the deadline (the wake-up latency of a sleep is tens of us).
pub fn sleep_until_ns(deadline_ns: u64, spin: Duration) {
    let spin_ns = spin.as_nanos() as u64;
    let wake_ns = deadline_ns.saturating_sub(spin_ns);
    if now_ns() < wake_ns {
        let ts = nix::sys::time::TimeSpec::new((wake_ns / 1_000_000_000) as i64, (wake_ns % 1_000_000_000) as i64);
        // EINTR (a signal) ends the sleep early: the spin below finishes it.
        let _ = nix::time::clock_nanosleep(
            nix::time::ClockId::CLOCK_MONOTONIC,
            nix::time::ClockNanosleepFlags::TIMER_ABSTIME,
            &ts,
        );
    }
    while now_ns() < deadline_ns {
        std::hint::spin_loop();
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn cpu_lists() {
        assert_eq!(parse_cpus("0").unwrap(), vec![0]);
        assert!(parse_cpus("0-999").is_err());
        assert!(parse_cpus("x").is_err());
        assert!(parse_cpus("1-0").is_err());
    }

    #[test]
    fn sleeps_never_end_early() {
        for _ in 0..20 {
            let d = now_ns() + 300_000;
            sleep_until_ns(d, Duration::from_micros(50));
            assert!(now_ns() >= d);
        }
    }
}
