//! What a PMU would report from the plant's bus voltages: phasors at the
//! frame's exact time, and frequency and ROCOF from the phasor's angle.
//!
//! The plant's network phasors are in the frame that rotates at the
//! nominal frequency, which is a PMU's reference (UTC-synchronized
//! nominal-frequency cosine), so a bus voltage phasor is what a PMU
//! measures. Frames are reported at n / fps within each second (the
//! standard's reporting times); a frame between two ticks gets its phasor
//! by linear interpolation of magnitude and (unwrapped) angle between
//! them. Frequency is the angle's rate over a window W (by default two
//! nominal cycles, as a P-class PMU's estimation window is short):
//! f(t) = f0 + (theta(t) - theta(t - W)) / (2 pi W), which lags a
//! frequency ramp by W / 2; ROCOF is the rate of that estimate over the
//! same window, (f(t) - f(t - W)) / W, exact for a ramp.

use std::f64::consts::PI;

/// Why a reporting set-up is refused, in the terms of its keys.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum PmuError {
    #[error("reporting rate {0} frames/s: C37.118.1 rates are 10 to 240 (use a whole number)")]
    Rate(u32),
    #[error("reporting rate {fps} frames/s needs a sample per frame: the tick of {tick_ms} ms gives {max:.0} at most")]
    RateOverTick { fps: u32, tick_ms: f64, max: f64 },
    #[error("estimation window of {window_ms} ms must cover at least one tick ({tick_ms} ms)")]
    Window { window_ms: f64, tick_ms: f64 },
}

/// The reporting times of a stream at `fps`: n / fps s.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FrameClock {
    pub fps: u32,
}

impl FrameClock {
    /// A reporting rate the standard lists and the tick can feed.
    pub fn new(fps: u32, tick_s: f64) -> Result<FrameClock, PmuError> {
        if !(10..=240).contains(&fps) {
            return Err(PmuError::Rate(fps));
        }
        if fps as f64 * tick_s > 1.0 + 1e-9 {
            return Err(PmuError::RateOverTick { fps, tick_ms: tick_s * 1e3, max: 1.0 / tick_s });
        }
        Ok(FrameClock { fps })
    }

    /// The frames due after `from_s` up to and including `to_s`: their
    /// numbers n (time n / fps).
    pub fn frames(&self, from_s: f64, to_s: f64) -> std::ops::RangeInclusive<u64> {
        let f = self.fps as f64;
        // The first n with n / fps > from_s, the last with n / fps <= to_s
        // (a tolerance keeps an exact tick on its frame).
        let first = ((from_s * f) + 1e-9).floor() as u64 + 1;
        let last = ((to_s * f) + 1e-9).floor() as u64;
        if from_s < 0.0 { 0..=last } else { first..=last }
    }

    pub fn time_s(&self, n: u64) -> f64 {
        n as f64 / self.fps as f64
    }
}

/// One bus's report at a frame time.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Estimate {
    pub magnitude: f64,
    /// Wrapped to (-pi, pi].
    pub angle_rad: f64,
    pub freq_hz: f64,
    pub rocof_hz_per_s: f64,
}

/// The recent samples of every bus, for interpolation and the frequency
/// window. Allocated once: no allocation per sample or per frame.
pub struct Estimator {
    tick_s: f64,
    fnom_hz: f64,
    window_s: f64,
    n_bus: usize,
    /// Ring of the last `cap` samples: times, and per bus (|V|, unwrapped angle).
    times: Vec<f64>,
    samples: Vec<(f64, f64)>,
    cap: usize,
    len: usize,
    head: usize,
}

fn wrap(a: f64) -> f64 {
    let w = (a + PI).rem_euclid(2.0 * PI) - PI;
    if w == -PI { PI } else { w }
}

impl Estimator {
    /// `n_bus` buses sampled every `tick_s`; the window in nominal cycles.
    pub fn new(n_bus: usize, tick_s: f64, fnom_hz: f64, window_cycles: f64) -> Result<Estimator, PmuError> {
        let window_s = window_cycles / fnom_hz;
        if window_s.is_nan() || window_s < tick_s - 1e-12 {
            return Err(PmuError::Window { window_ms: window_s * 1e3, tick_ms: tick_s * 1e3 });
        }
        // Two windows back from a frame, plus the tick it falls in.
        let cap = (2.0 * window_s / tick_s).ceil() as usize + 3;
        Ok(Estimator {
            tick_s,
            fnom_hz,
            window_s,
            n_bus,
            times: vec![0.0; cap],
            samples: vec![(0.0, 0.0); cap * n_bus],
            cap,
            len: 0,
            head: 0,
        })
    }

    /// The buses' phasors (re, im) at `t_s` (one call per tick, in order).
    pub fn push(&mut self, t_s: f64, v: &[(f64, f64)]) {
        let prev = (self.len > 0).then(|| (self.head + self.cap - 1) % self.cap);
        let at = self.head;
        self.times[at] = t_s;
        for (b, &(re, im)) in v.iter().enumerate().take(self.n_bus) {
            let mag = re.hypot(im);
            let ang = im.atan2(re);
            // Unwrap against the previous sample: a tick's step is small.
            let unwrapped = match prev {
                Some(p) => {
                    let last = self.samples[p * self.n_bus + b].1;
                    last + wrap(ang - last)
                }
                None => ang,
            };
            self.samples[at * self.n_bus + b] = (mag, unwrapped);
        }
        self.head = (self.head + 1) % self.cap;
        self.len = (self.len + 1).min(self.cap);
    }

    /// (|V|, unwrapped angle) of `bus` at `t_s`, interpolated between the
    /// samples around it; None outside the samples kept.
    fn at(&self, t_s: f64, bus: usize) -> Option<(f64, f64)> {
        let idx = |k: usize| (self.head + self.cap - 1 - k) % self.cap; // k = 0: newest
        for k in 0..self.len.saturating_sub(1) {
            let (hi, lo) = (idx(k), idx(k + 1));
            let (t1, t0) = (self.times[hi], self.times[lo]);
            if t0 - 1e-12 <= t_s && t_s <= t1 + 1e-12 {
                let w = if t1 > t0 { ((t_s - t0) / (t1 - t0)).clamp(0.0, 1.0) } else { 1.0 };
                let (m0, a0) = self.samples[lo * self.n_bus + bus];
                let (m1, a1) = self.samples[hi * self.n_bus + bus];
                return Some((m0 + w * (m1 - m0), a0 + w * (a1 - a0)));
            }
        }
        None
    }

    /// Fill the window with `v` held constant before `t0_s` (a run that
    /// starts from equilibrium), so the first frames have a frequency.
    pub fn prime(&mut self, t0_s: f64, v: &[(f64, f64)]) {
        for j in (1..self.cap).rev() {
            self.push(t0_s - j as f64 * self.tick_s, v);
        }
    }

    /// `bus`'s (|V|, angle) at `t_s` (angle unwrapped), interpolated; None
    /// outside the samples kept.
    pub fn phasor(&self, t_s: f64, bus: usize) -> Option<(f64, f64)> {
        self.at(t_s, bus)
    }

    /// `bus`'s report at frame time `t_s`; None until two windows of
    /// samples before it are kept.
    pub fn estimate(&self, t_s: f64, bus: usize) -> Option<Estimate> {
        let w = self.window_s;
        let (mag, a0) = self.at(t_s, bus)?;
        let (_, a1) = self.at(t_s - w, bus)?;
        let (_, a2) = self.at(t_s - 2.0 * w, bus)?;
        let f = |da: f64| self.fnom_hz + da / (2.0 * PI * w);
        let (f0, f1) = (f(a0 - a1), f(a1 - a2));
        Some(Estimate { magnitude: mag, angle_rad: wrap(a0), freq_hz: f0, rocof_hz_per_s: (f0 - f1) / w })
    }

    pub fn tick_s(&self) -> f64 {
        self.tick_s
    }
}
