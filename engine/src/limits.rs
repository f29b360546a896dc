//! Bounds on every size a user can give, checked before any work starts
//! (docs/limits.md lists them). Each keeps a run's memory and time
//! proportional to something the machine can hold: a trajectory in memory
//! costs 8 bytes per value, (1 + 4 m) values per tick for m generators.

use crate::error::Error;

/// Shortest tick, ms (100 us ticks are supported; below 10 us the
/// lockstep's own cost exceeds the tick).
pub const MIN_TICK_MS: f64 = 0.01;
/// Longest tick, ms.
pub const MAX_TICK_MS: f64 = 1000.0;
/// Most ticks in one run (a day at 1 ms ticks is 86.4 million).
pub const MAX_TICKS: u64 = 100_000_000;
/// Most values one run's trajectory may hold in memory: (1 + 4 m) per
/// tick; 2^28 values are 2 GiB (NE-39: 6.5 million ticks).
pub const MAX_TRAJECTORY_VALUES: u64 = 1 << 28;
/// Most RK4 substeps per tick.
pub const MAX_SUBSTEPS: u32 = 10_000;
/// Most integration steps (ticks x substeps) in one run; NE-39 does about
/// 0.5 million per second on one core, so this is about half an hour.
pub const MAX_INTEGRATION_STEPS: u64 = 1_000_000_000;
/// Most runs in one sweep.
pub const MAX_SWEEP_POINTS: usize = 10_000;
/// Most ping-pong round trips in `cosim bench latency`.
pub const MAX_PING_PONG_ROUNDS: u64 = 10_000_000;
/// Longest timeout a user may ask for, ms (an hour).
pub const MAX_TIMEOUT_MS: u64 = 3_600_000;
/// The longest replay lag, ticks: a replaying link keeps this many of its
/// messages (100 s at 1 ms, about 6 MB a link).
pub const MAX_REPLAY_LAG_TICKS: u64 = 100_000;

/// The most PMUs in one C37.118 stream (`[pmu].buses`): NUM_PMU is 16
/// bits, and a data frame must fit FRAMESIZE's 65535 bytes.
pub const MAX_PMUS: usize = 1000;

/// Check a run's length against the bounds above; `what` names the keys
/// (scenario keys or command-line flags) in the message.
pub fn check_run_size(
    t_end_s: f64,
    tick_ms: f64,
    substeps: u32,
    n_generators: usize,
    keys: (&str, &str, &str),
) -> Result<u64, Error> {
    let (t_key, tick_key, sub_key) = keys;
    // "--t-end 5" for a flag, "t_end_s = 5" for a scenario key.
    let kv = |k: &str, v: &dyn std::fmt::Display| {
        if k.starts_with("--") { format!("{k} {v}") } else { format!("{k} = {v}") }
    };
    if !(t_end_s.is_finite() && t_end_s > 0.0) {
        return Err(Error::Scenario(format!("{}: must be a positive number of seconds", kv(t_key, &t_end_s))));
    }
    if !(tick_ms.is_finite() && (MIN_TICK_MS..=MAX_TICK_MS).contains(&tick_ms)) {
        return Err(Error::Scenario(format!(
            "{}: must be between {MIN_TICK_MS} and {MAX_TICK_MS} ms",
            kv(tick_key, &tick_ms)
        )));
    }
    if !(1..=MAX_SUBSTEPS).contains(&substeps) {
        return Err(Error::Scenario(format!("{}: must be between 1 and {MAX_SUBSTEPS}", kv(sub_key, &substeps))));
    }
    let ticks = t_end_s / (tick_ms * 1e-3);
    if ticks > MAX_TICKS as f64 {
        return Err(Error::Scenario(format!(
            "{} s at {} ms is {ticks:.3e} ticks; at most {MAX_TICKS} ticks per run (docs/limits.md)",
            kv(t_key, &t_end_s),
            kv(tick_key, &tick_ms)
        )));
    }
    let ticks = ticks.round() as u64;
    let values = (ticks + 1).saturating_mul(1 + 4 * n_generators as u64);
    if values > MAX_TRAJECTORY_VALUES {
        return Err(Error::Scenario(format!(
            "{} s at {} ms with {n_generators} generators is {values} trajectory values; at most {MAX_TRAJECTORY_VALUES} (2 GiB) per run: shorten the run or lengthen the tick (docs/limits.md)",
            kv(t_key, &t_end_s),
            kv(tick_key, &tick_ms)
        )));
    }
    let steps = ticks.saturating_mul(substeps as u64);
    if steps > MAX_INTEGRATION_STEPS {
        return Err(Error::Scenario(format!(
            "{ticks} ticks x {} is {steps} integration steps; at most {MAX_INTEGRATION_STEPS} per run (docs/limits.md)",
            kv(sub_key, &substeps)
        )));
    }
    Ok(ticks)
}

#[cfg(test)]
mod tests {
    use super::*;
    const K: (&str, &str, &str) = ("t_end_s", "tick_ms", "substeps");

    #[test]
    fn huge_and_tiny_sizes_are_refused_with_the_key() {
        for (t, tick, sub, key) in [
            (1e17, 1.0, 1, "t_end_s"),
            (1e308, 1.0, 1, "t_end_s"),
            (f64::INFINITY, 1.0, 1, "t_end_s"),
            (1e12, 1e-9, 1, "tick_ms"),
            (10.0, 1.0, 4_000_000_000, "substeps"),
            (10.0, 1.0, 0, "substeps"),
            (2e3, 1.0, 1000, "integration steps"),
        ] {
            let e = check_run_size(t, tick, sub, 10, K).unwrap_err().to_string();
            assert!(e.contains(key), "{t} {tick} {sub}: {e}");
        }
        assert_eq!(check_run_size(10.0, 1.0, 1, 10, K).unwrap(), 10_000);
        assert_eq!(check_run_size(10.0, 0.1, 1, 10, K).unwrap(), 100_000);
    }

    #[test]
    fn memory_bound_scales_with_generators() {
        assert!(check_run_size(6000.0, 1.0, 1, 10, K).is_ok());
        assert!(check_run_size(6000.0, 1.0, 1, 510, K).unwrap_err().to_string().contains("trajectory values"));
    }
}
