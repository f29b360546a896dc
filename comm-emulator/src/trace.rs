//! Trace-driven links: a measured one-way delay trace (a CSV of
//! `time_s,delay_ms`, an empty delay or `lost` for a lost packet) replaces
//! a link's delay model; a Mahimahi delivery-opportunity trace (one
//! millisecond timestamp per line, each an opportunity to drain 1504 bytes,
//! mahimahi's MTU) replaces its rate. Both loop with their own period or
//! must cover the run.

/// A delay trace: (time, delay) steps, the delay holding until the next.
#[derive(Debug, Clone, PartialEq)]
pub struct DelayTrace {
    pub source: String,
    /// (time s, delay s or None: lost), times increasing.
    pub steps: Vec<(f64, Option<f64>)>,
    /// Repeat with period `period_s` (the last time plus the last step's
    /// length, taken as the step before it); else the last step holds
    /// and the set-up refuses a run longer than the trace.
    pub looped: bool,
}

/// Bytes one Mahimahi delivery opportunity drains (its MTU).
pub const MAHIMAHI_MTU_BYTES: u32 = 1504;

/// A Mahimahi trace: delivery opportunities at these ms, repeating with
/// the period of the last one (mahimahi's own looping).
#[derive(Debug, Clone, PartialEq)]
pub struct OpportunityTrace {
    pub source: String,
    pub ms: Vec<u64>,
    pub looped: bool,
}

/// Why a trace is refused; names the file and the line.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum TraceError {
    #[error("{file}:{line}: {why}")]
    Line { file: String, line: usize, why: String },
    #[error("{file}: {why}")]
    File { file: String, why: String },
}

/// The most steps or opportunities a trace may hold.
pub const MAX_TRACE_LINES: usize = 10_000_000;

impl DelayTrace {
    /// `time_s,delay_ms` lines after a header naming those columns;
    /// `#` starts a comment.
    pub fn parse(text: &str, file: &str, looped: bool) -> Result<DelayTrace, TraceError> {
        let line_err = |line: usize, why: String| TraceError::Line { file: file.into(), line, why };
        let mut lines =
            text.lines().enumerate().filter(|(_, l)| !l.trim().is_empty() && !l.trim_start().starts_with('#'));
        let Some((h, header)) = lines.next() else {
            return Err(TraceError::File {
                file: file.into(),
                why: "is empty (a header time_s,delay_ms, then one line per step)".into(),
            });
        };
        let cols: Vec<&str> = header.split(',').map(str::trim).collect();
        if cols != ["time_s", "delay_ms"] {
            return Err(line_err(h + 1, format!("header '{header}' must be time_s,delay_ms")));
        }
        let mut steps: Vec<(f64, Option<f64>)> = Vec::new();
        for (i, l) in lines {
            let f: Vec<&str> = l.split(',').map(str::trim).collect();
            if f.len() != 2 {
                return Err(line_err(i + 1, format!("'{l}' has {} fields, not 2 (time_s,delay_ms)", f.len())));
            }
            let t: f64 = f[0].parse().map_err(|_| line_err(i + 1, format!("time '{}' is not a number", f[0])))?;
            if !(t.is_finite() && t >= 0.0) {
                return Err(line_err(i + 1, format!("time {t} s must be a finite number >= 0")));
            }
            if let Some(&(prev, _)) = steps.last()
                && t <= prev
            {
                return Err(line_err(i + 1, format!("time {t} s is not after the line before's {prev} s")));
            }
            let d = match f[1] {
                "" | "lost" => None,
                w => {
                    let ms: f64 = w
                        .parse()
                        .map_err(|_| line_err(i + 1, format!("delay '{w}' is not a number of ms or 'lost'")))?;
                    if !(ms.is_finite() && (0.0..=3_600_000.0).contains(&ms)) {
                        return Err(line_err(i + 1, format!("delay {ms} ms must be 0 to 3600000 (an hour)")));
                    }
                    Some(ms * 1e-3)
                }
            };
            if steps.len() == MAX_TRACE_LINES {
                return Err(line_err(i + 1, format!("more than {MAX_TRACE_LINES} steps")));
            }
            steps.push((t, d));
        }
        if steps.is_empty() {
            return Err(TraceError::File { file: file.into(), why: "has a header but no steps".into() });
        }
        Ok(DelayTrace { source: file.into(), steps, looped })
    }

    /// The period of a looped trace, s: its last time plus its last step's
    /// length (the one before it; 1 s for a one-step trace).
    pub fn period_s(&self) -> f64 {
        let n = self.steps.len();
        let last = self.steps[n - 1].0;
        let step = if n > 1 { last - self.steps[n - 2].0 } else { 1.0 };
        last + step
    }

    /// The trace's delay at `t_s` (None: lost): the step at or before it
    /// (the first step before the first time).
    pub fn at(&self, t_s: f64) -> Option<f64> {
        let t = if self.looped { t_s % self.period_s() } else { t_s };
        let i = self.steps.partition_point(|&(s, _)| s <= t);
        self.steps[i.saturating_sub(1)].1
    }

    /// The smallest delay the trace holds, s.
    pub fn min_delay_s(&self) -> f64 {
        self.steps.iter().filter_map(|s| s.1).fold(f64::INFINITY, f64::min).min(3600.0)
    }

    /// The time the trace covers, s (infinite when looped).
    pub fn covers_s(&self) -> f64 {
        if self.looped { f64::INFINITY } else { self.period_s() }
    }
}

impl OpportunityTrace {
    /// Mahimahi's format: one integer (ms) per line, non-decreasing (a
    /// repeated time: several opportunities in that ms).
    pub fn parse(text: &str, file: &str, looped: bool) -> Result<OpportunityTrace, TraceError> {
        let mut ms = Vec::new();
        for (i, l) in text.lines().enumerate() {
            let w = l.trim();
            if w.is_empty() {
                continue;
            }
            let v: u64 = w.parse().map_err(|_| TraceError::Line {
                file: file.into(),
                line: i + 1,
                why: format!("'{w}' is not a whole number of ms"),
            })?;
            if ms.last().is_some_and(|&p| v < p) {
                return Err(TraceError::Line {
                    file: file.into(),
                    line: i + 1,
                    why: format!("{v} ms is before the line before's"),
                });
            }
            if ms.len() == MAX_TRACE_LINES {
                return Err(TraceError::Line {
                    file: file.into(),
                    line: i + 1,
                    why: format!("more than {MAX_TRACE_LINES} opportunities"),
                });
            }
            ms.push(v);
        }
        if ms.last().is_none_or(|&last| last == 0) {
            return Err(TraceError::File {
                file: file.into(),
                why: "needs opportunities and a last time above 0 ms (its period)".into(),
            });
        }
        Ok(OpportunityTrace { source: file.into(), ms, looped })
    }

    pub fn period_ms(&self) -> u64 {
        *self.ms.last().unwrap_or(&1)
    }

    /// The time of opportunity `n` (counting from 0 over the loops), s;
    /// None past the end of a trace that does not loop.
    pub fn time_s(&self, n: u64) -> Option<f64> {
        let len = self.ms.len() as u64;
        if !self.looped && n >= len {
            return None;
        }
        let (lap, i) = (n / len, n % len);
        Some((lap * self.period_ms() + self.ms[i as usize]) as f64 * 1e-3)
    }

    /// The mean capacity, bit/s.
    pub fn mean_bits_per_s(&self) -> f64 {
        self.ms.len() as f64 * MAHIMAHI_MTU_BYTES as f64 * 8.0 / (self.period_ms() as f64 * 1e-3)
    }

    /// The time the trace covers, s (infinite when looped).
    pub fn covers_s(&self) -> f64 {
        if self.looped { f64::INFINITY } else { self.period_ms() as f64 * 1e-3 }
    }
}
