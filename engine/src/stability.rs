//! The stability verdict, defined once for every command that gives one
//! (`cosim simulate`, `cosim run` in one process or many, sweeps).
//!
//! Two properties are judged apart and reported apart:
//! - synchronism: every rotor-angle difference between generators in
//!   service stays at or below `max_angle_difference_rad` (default pi) over
//!   the whole run;
//! - frequency: every generator in service ends back within
//!   `omega_band_pu` of nominal speed and stays there: its settling time is
//!   the first time after which |omega - 1| stays inside the band to the end
//!   of the run, measured from the first study event (the paper's stability
//!   time, Table II).
//!
//! A run is *stable* only when both hold. *Synchronized* is the frequency
//! test against the centre of inertia (omega - omega_COI): the machines
//! swing together again though the system runs off nominal.
//!
//! The verdict is computed while the run steps ([`Tracker::observe`] per
//! recorded row), so `simulate`, which keeps no trajectory in memory, and
//! the closed-loop runners, which do, judge by the same code.

use serde_json::{Value, json};

/// What the verdict tests against (the scenario's `[stability]` table).
#[derive(Debug, Clone, Copy)]
pub struct Criteria {
    pub omega_band_pu: f64,
    pub max_angle_difference_rad: f64,
    /// A stable run whose last generator settled less than this before the
    /// end says so: a longer run may still lose synchronism.
    pub settle_margin_s: f64,
}

/// The verdict's parts, per generator where it applies.
#[derive(Debug, Clone)]
pub struct Stability {
    pub stable: bool,
    pub synchronized: bool,
    pub synchronism_kept: bool,
    pub frequency_settled: bool,
    pub lost_synchronism_at_s: Option<f64>,
    pub max_angle_difference_rad: f64,
    /// Per generator, s from the first event (None: not settled, or
    /// tripped).
    pub settle_s: Vec<Option<f64>>,
    pub average_s: Option<f64>,
    pub sync_s: Vec<Option<f64>>,
    pub average_sync_s: Option<f64>,
    /// Per generator, the speed at the last row, pu.
    pub final_omega_pu: Vec<f64>,
    /// Per generator, whether it was in service to the end.
    pub kept: Vec<bool>,
    /// The time of the last row, s.
    pub t_end_s: f64,
    /// The first event's time (where settling times count from), s.
    pub t0_s: f64,
}

/// One settling clock: when the deviation last left the band and the row
/// after it.
#[derive(Debug, Clone, Copy, Default)]
struct Settling {
    out_now: bool,
    ever_out: bool,
    back_at_s: f64,
}

impl Settling {
    fn observe(&mut self, t_s: f64, deviation: f64, band: f64) {
        if deviation.abs() >= band || deviation.is_nan() {
            self.out_now = true;
            self.ever_out = true;
        } else if self.out_now {
            self.out_now = false;
            self.back_at_s = t_s;
        }
    }
    fn settle_s(&self, t0_s: f64) -> Option<f64> {
        if self.out_now {
            return None;
        }
        Some(if self.ever_out { (self.back_at_s - t0_s).max(0.0) } else { 0.0 })
    }
}

/// The verdict, built row by row. Allocates only in `new`.
pub struct Tracker {
    criteria: Criteria,
    t0_s: f64,
    lost_at_s: Option<f64>,
    max_spread_rad: f64,
    settling: Vec<Settling>,
    synchronizing: Vec<Settling>,
    kept: Vec<bool>,
    final_omega_pu: Vec<f64>,
    t_end_s: f64,
    rows: u64,
}

impl Tracker {
    /// `m` generators; settling times count from `t0_s` (the first event).
    pub fn new(m: usize, criteria: Criteria, t0_s: f64) -> Tracker {
        Tracker {
            criteria,
            t0_s,
            lost_at_s: None,
            max_spread_rad: 0.0,
            settling: vec![Settling::default(); m],
            synchronizing: vec![Settling::default(); m],
            kept: vec![true; m],
            final_omega_pu: vec![1.0; m],
            t_end_s: 0.0,
            rows: 0,
        }
    }

    /// One row: the time, each generator's speed and angle, its inertia and
    /// whether it is in service. A generator out of service at any row is
    /// left out of every test (its states are held after a trip).
    pub fn observe(&mut self, t_s: f64, omega_pu: &[f64], delta_rad: &[f64], h_s: &[f64], in_service: &[bool]) {
        let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
        let (mut h_sum, mut hw_sum) = (0.0, 0.0);
        for g in 0..omega_pu.len() {
            if !in_service[g] {
                self.kept[g] = false;
                continue;
            }
            lo = lo.min(delta_rad[g]);
            hi = hi.max(delta_rad[g]);
            h_sum += h_s[g];
            hw_sum += h_s[g] * omega_pu[g];
        }
        let spread = hi - lo;
        if spread.is_finite() {
            self.max_spread_rad = self.max_spread_rad.max(spread);
        }
        if self.lost_at_s.is_none() && (spread > self.criteria.max_angle_difference_rad || spread.is_nan()) {
            self.lost_at_s = Some(t_s);
        }
        let coi = hw_sum / h_sum;
        let band = self.criteria.omega_band_pu;
        for g in 0..omega_pu.len() {
            if in_service[g] {
                self.settling[g].observe(t_s, omega_pu[g] - 1.0, band);
                self.synchronizing[g].observe(t_s, omega_pu[g] - coi, band);
            }
            self.final_omega_pu[g] = omega_pu[g];
        }
        self.t_end_s = t_s;
        self.rows += 1;
    }

    /// The verdict at the last row observed. `ran_to_end`: false when the
    /// integration diverged (then nothing settled).
    pub fn finish(&self, ran_to_end: bool) -> Stability {
        let m = self.kept.len();
        let kept: Vec<usize> = (0..m).filter(|&g| self.kept[g]).collect();
        let some_rows = self.rows > 0;
        let per = |clocks: &[Settling]| -> Vec<Option<f64>> {
            (0..m).map(|g| (self.kept[g] && some_rows).then(|| clocks[g].settle_s(self.t0_s)).flatten()).collect()
        };
        let settle_s = per(&self.settling);
        let sync_s = per(&self.synchronizing);
        let all = |v: &[Option<f64>]| kept.iter().all(|&g| v[g].is_some());
        let mean = |v: &[Option<f64>]| kept.iter().map(|&g| v[g].unwrap_or(f64::NAN)).sum::<f64>() / kept.len() as f64;
        let synchronism_kept = ran_to_end && self.lost_at_s.is_none();
        let frequency_settled = ran_to_end && some_rows && all(&settle_s);
        let stable = synchronism_kept && frequency_settled;
        let synchronized = synchronism_kept && some_rows && all(&sync_s);
        Stability {
            stable,
            synchronized,
            synchronism_kept,
            frequency_settled,
            lost_synchronism_at_s: self.lost_at_s,
            max_angle_difference_rad: self.max_spread_rad,
            average_s: stable.then(|| mean(&settle_s)),
            settle_s,
            average_sync_s: synchronized.then(|| mean(&sync_s)),
            sync_s,
            final_omega_pu: self.final_omega_pu.clone(),
            kept: self.kept.clone(),
            t_end_s: self.t_end_s,
            t0_s: self.t0_s,
        }
    }
}

impl Stability {
    /// The generator that settled last and its settling time (s from the
    /// first event), among those in service to the end.
    pub fn last_settled(&self) -> Option<(usize, f64)> {
        self.settle_s.iter().enumerate().filter_map(|(g, s)| s.map(|s| (g, s))).max_by(|a, b| a.1.total_cmp(&b.1))
    }

    /// The generator in service furthest from nominal speed at the end.
    pub fn worst_final(&self) -> Option<(usize, f64)> {
        (0..self.kept.len())
            .filter(|&g| self.kept[g])
            .map(|g| (g, self.final_omega_pu[g]))
            .max_by(|a, b| (a.1 - 1.0).abs().total_cmp(&(b.1 - 1.0).abs()))
    }

    /// The verdict's keys of summary.json, the same for every command.
    /// `decided`: the run is complete, or already decided unstable (lost
    /// synchronism or diverged, which no later tick can undo); otherwise
    /// `stable` and `synchronized` are null.
    pub fn summary_keys(&self, c: &Criteria, names: &[String], frequency_hz: f64, decided: bool) -> Value {
        let verdict = |v: bool| if decided { Some(v) } else { None };
        let last = self.last_settled();
        let margin_left_s = last.map(|(_, s)| self.t_end_s - (self.t0_s + s));
        let worst = self.worst_final();
        json!({
            "stable": verdict(self.stable),
            "synchronized": verdict(self.synchronized),
            "lost_synchronism_at_s": self.lost_synchronism_at_s,
            "max_angle_difference_rad": self.max_angle_difference_rad,
            "stability_definition": format!(
                "stable = synchronism kept (every rotor-angle difference between generators in service stays at or below {} rad over the run) and frequency settled (every generator in service ends within {} pu of nominal speed and stays there)",
                c.max_angle_difference_rad, c.omega_band_pu
            ),
            "synchronism": {
                "kept": verdict(self.synchronism_kept),
                "lost_at_s": self.lost_synchronism_at_s,
                "max_angle_difference_rad": self.max_angle_difference_rad,
                "limit_rad": c.max_angle_difference_rad,
            },
            "frequency": {
                "settled": verdict(self.frequency_settled),
                "band_pu": c.omega_band_pu,
                "final_largest_deviation_pu": worst.map(|(_, w)| (w - 1.0).abs()),
                "final_largest_deviation_hz": worst.map(|(_, w)| (w - 1.0).abs() * frequency_hz),
                "furthest_generator": worst.map(|(g, _)| names[g].clone()),
            },
            "settle_margin": {
                "margin_s": c.settle_margin_s,
                "last_settled": last.map(|(g, _)| names[g].clone()),
                "settled_before_end_s": margin_left_s,
                "within_margin": self.stable && margin_left_s.is_some_and(|l| l < c.settle_margin_s),
            },
            "stability_time_s": {
                "definition": format!("time from the first event until |omega - 1| stays below {} pu to the end of the run; null for a generator that never settles or was tripped", c.omega_band_pu),
                "average": self.average_s,
                "per_generator": names.iter().zip(&self.settle_s).map(|(n, v)| json!({"gen": n, "settle_s": v})).collect::<Vec<_>>(),
            },
            "synchronization_time_s": {
                "definition": format!("time from the first event until |omega - omega_COI| stays below {} pu to the end of the run", c.omega_band_pu),
                "average": self.average_sync_s,
                "per_generator": names.iter().zip(&self.sync_s).map(|(n, v)| json!({"gen": n, "sync_s": v})).collect::<Vec<_>>(),
            },
        })
    }
}

/// The verdict of a summary.json in words, the same for every command:
/// synchronism and frequency each stated, "stable" only when both hold.
pub fn verdict_text(sum: &Value) -> String {
    let f = |v: &Value| v.as_f64().unwrap_or(f64::NAN);
    let band = f(&sum["frequency"]["band_pu"]);
    let spread = f(&sum["synchronism"]["max_angle_difference_rad"]);
    let frequency_hz = sum["frequency_hz"].as_f64();
    let off = || {
        let dev = f(&sum["frequency"]["final_largest_deviation_pu"]);
        let gen_ = sum["frequency"]["furthest_generator"].as_str().unwrap_or("?");
        match frequency_hz {
            Some(hz) => format!("{gen_} ends {dev:.3e} pu ({:.3} Hz) off nominal", dev * hz),
            None => format!("{gen_} ends {dev:.3e} pu off nominal"),
        }
    };
    if let Some(t) = sum["diverged"]["t_s"].as_f64() {
        return format!("unstable: the integration diverged at {t:.3} s");
    }
    if let Some(t) = sum["lost_synchronism_at_s"].as_f64() {
        return format!(
            "unstable: synchronism lost at {t:.3} s (an angle difference above {:.4} rad)",
            f(&sum["synchronism"]["limit_rad"])
        );
    }
    let Some(stable) = sum["stable"].as_bool() else {
        return format!(
            "incomplete run: no stability verdict (synchronism kept so far, largest angle difference {spread:.3} rad)"
        );
    };
    if stable {
        let mut s = format!(
            "stable: synchronism kept (largest angle difference {spread:.3} rad) and every speed back within {band:e} pu of nominal, average stability time {:.3} s",
            f(&sum["stability_time_s"]["average"])
        );
        let m = &sum["settle_margin"];
        if m["within_margin"].as_bool() == Some(true) {
            s += &format!(
                "; but {} settled only {:.3} s before the end (margin {} s): a longer run may still lose synchronism",
                m["last_settled"].as_str().unwrap_or("?"),
                f(&m["settled_before_end_s"]),
                m["margin_s"]
            );
        }
        return s;
    }
    let mut s = format!(
        "unstable: synchronism kept (largest angle difference {spread:.3} rad) but speeds not back within {band:e} pu of nominal ({})",
        off()
    );
    if sum["synchronized"].as_bool() == Some(true) {
        s += &format!(
            "; the machines swing together again (synchronized after {:.3} s on average)",
            f(&sum["synchronization_time_s"]["average"])
        );
    }
    s
}
