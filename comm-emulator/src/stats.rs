//! Delivered delays of a link, in ticks, counted exactly: the mean and any
//! quantile come from the counts (delays are whole ticks in the emulator).

#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct DelayCounts {
    /// counts[d]: messages delivered d ticks after they were sent.
    counts: Vec<u64>,
    n: u64,
    sum_ticks: u128,
}

/// A link's delivered delays in ms (None without deliveries).
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct DelaySummary {
    pub mean_ms: Option<f64>,
    pub p50_ms: Option<f64>,
    pub p99_ms: Option<f64>,
}

impl DelayCounts {
    /// Count one delivery `ticks` after sending. The table grows to the
    /// longest delay seen, then no more (no allocation per message).
    pub fn record(&mut self, ticks: u64) {
        let d = ticks as usize;
        if d >= self.counts.len() {
            self.counts.resize(d + 1, 0);
        }
        self.counts[d] += 1;
        self.n += 1;
        self.sum_ticks += ticks as u128;
    }

    pub fn n(&self) -> u64 {
        self.n
    }

    /// The smallest delay (ticks) with at least a fraction q of the
    /// deliveries at or below it (the nearest-rank quantile).
    pub fn quantile_ticks(&self, q: f64) -> Option<u64> {
        if self.n == 0 {
            return None;
        }
        let rank = ((q * self.n as f64).ceil() as u64).clamp(1, self.n);
        let mut seen = 0;
        for (d, &c) in self.counts.iter().enumerate() {
            seen += c;
            if seen >= rank {
                return Some(d as u64);
            }
        }
        None
    }

    pub fn summary(&self, tick_s: f64) -> DelaySummary {
        let ms = |t: u64| t as f64 * tick_s * 1e3;
        DelaySummary {
            mean_ms: (self.n > 0).then(|| self.sum_ticks as f64 / self.n as f64 * tick_s * 1e3),
            p50_ms: self.quantile_ticks(0.5).map(ms),
            p99_ms: self.quantile_ticks(0.99).map(ms),
        }
    }
}
