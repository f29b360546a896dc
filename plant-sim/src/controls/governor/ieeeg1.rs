//! IEEEG1, the PSS/E turbine-governor model: its data and equations (documented on the type).

use crate::controls::params::{Param, Rule, check, join, names, p};
use crate::controls::*;

/// PSS/E IEEEG1, IEEE type 1 speed-governing model (steam): the speed
/// deviation through K (1 + s T2)/(1 + s T1) subtracted from Pref and the
/// gate, over T3 into a rate limit UC..UO and an integrator with non-windup
/// limits PMIN..PMAX (the gate); four lags T4..T7 (bypassed when 0) with
/// power fractions K1..K8 taken after each. The machine gets the sum of
/// the high- and low-pressure outputs (JBUS = 0: one shaft; a cross-compound
/// second machine is refused when read). Machine base.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Ieeeg1 {
    pub k_pu: f64,
    pub t1_s: f64,
    pub t2_s: f64,
    pub t3_s: f64,
    /// Valve opening and closing rates, pu/s (UO > 0 > UC).
    pub uo_pu_s: f64,
    pub uc_pu_s: f64,
    pub pmax_pu: f64,
    pub pmin_pu: f64,
    /// T4..T7.
    pub t_s: [f64; 4],
    /// K1..K8: after lag j (0..3), K(2j+1) high pressure, K(2j+2) low.
    pub k: [f64; 8],
}

impl Ieeeg1 {
    pub const STATES: usize = 6;

    /// The codes ahead of the constants (JBUS, M: 0, 0, checked by the reader).
    pub const ICONS: [&'static str; 2] = ["JBUS", "M"];
    pub const PARAMS: [Param; 20] = [
        p("K", "pu", Rule::NonNegative, "governor gain (1/droop)"),
        p("T1", "s", Rule::Bypass("the governor lead-lag (with T2 = 0)"), "governor lag time constant"),
        p("T2", "s", Rule::NonNegative, "governor lead time constant"),
        p("T3", "s", Rule::Positive, "valve positioner time constant"),
        p("Uo", "pu/s", Rule::Positive, "valve opening rate limit"),
        p("Uc", "pu/s", Rule::Any, "valve closing rate limit (< 0)"),
        p("PMAX", "pu", Rule::Any, "valve maximum"),
        p("PMIN", "pu", Rule::Any, "valve minimum"),
        p("T4", "s", Rule::Bypass("the first turbine lag"), "steam chest time constant"),
        p("K1", "", Rule::NonNegative, "high-pressure fraction after T4"),
        p("K2", "", Rule::NonNegative, "low-pressure fraction after T4"),
        p("T5", "s", Rule::Bypass("the second turbine lag"), "second stage time constant"),
        p("K3", "", Rule::NonNegative, "high-pressure fraction after T5"),
        p("K4", "", Rule::NonNegative, "low-pressure fraction after T5"),
        p("T6", "s", Rule::Bypass("the third turbine lag"), "third stage time constant"),
        p("K5", "", Rule::NonNegative, "high-pressure fraction after T6"),
        p("K6", "", Rule::NonNegative, "low-pressure fraction after T6"),
        p("T7", "s", Rule::Bypass("the fourth turbine lag"), "fourth stage time constant"),
        p("K7", "", Rule::NonNegative, "high-pressure fraction after T7"),
        p("K8", "", Rule::NonNegative, "low-pressure fraction after T7"),
    ];
    pub const FIELDS: [&'static str; 20] = names(&Self::PARAMS);
    /// The record's fields after BUS 'IEEEG1' ID.
    pub const RECORD: [&'static str; 22] = join(&Self::ICONS, &Self::FIELDS);

    /// From the constants in [`Ieeeg1::PARAMS`] order (after JBUS and M).
    pub fn from_constants(v: &[f64]) -> Ieeeg1 {
        let mut k = [0.0; 8];
        for (j, kj) in k.iter_mut().enumerate() {
            // K1 K2 after T4, K3 K4 after T5, ...: fields 9, 10, 12, 13, 15, 16, 18, 19.
            *kj = v[9 + 3 * (j / 2) + j % 2];
        }
        Ieeeg1 {
            k_pu: v[0],
            t1_s: v[1],
            t2_s: v[2],
            t3_s: v[3],
            uo_pu_s: v[4],
            uc_pu_s: v[5],
            pmax_pu: v[6],
            pmin_pu: v[7],
            t_s: [v[8], v[11], v[14], v[17]],
            k,
        }
    }

    pub fn constants(&self) -> [f64; 20] {
        let p = self;
        let mut v = [
            p.k_pu, p.t1_s, p.t2_s, p.t3_s, p.uo_pu_s, p.uc_pu_s, p.pmax_pu, p.pmin_pu, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0,
            0.0, 0.0, 0.0, 0.0, 0.0, 0.0,
        ];
        for (i, t) in p.t_s.iter().enumerate() {
            v[8 + 3 * i] = *t;
            v[9 + 3 * i] = p.k[2 * i];
            v[10 + 3 * i] = p.k[2 * i + 1];
        }
        v
    }

    pub fn validate(&self) -> Result<(), ControlError> {
        let p = self;
        check(&Self::PARAMS, &p.constants())?;
        need(p.t1_s > 0.0 || p.t2_s == 0.0, "T2", || "T2 > 0 needs T1 > 0 (the lead-lag would be improper)".into())?;
        need(p.uc_pu_s < 0.0, "Uc", || format!("{} pu/s must be negative (the closing rate)", p.uc_pu_s))?;
        need(p.pmax_pu > p.pmin_pu, "PMAX", || format!("PMAX {} must exceed PMIN {}", p.pmax_pu, p.pmin_pu))?;
        need(self.k_sum() > 0.0, "K1..K8", || "the power fractions sum to 0: the turbine gives no power".into())
    }

    pub(in crate::controls) fn k_sum(&self) -> f64 {
        self.k.iter().sum()
    }

    /// States [lead-lag, gate, lag 4..7] and Pref (machine base) for Pm0:
    /// the gate is Pm0 over the sum of the fractions.
    pub fn init(&self, pm0_pu_m: f64) -> Result<([f64; 6], f64), ControlError> {
        let gate = pm0_pu_m / self.k_sum();
        need((self.pmin_pu..=self.pmax_pu).contains(&gate), "PMAX/PMIN", || {
            format!(
                "the initial gate {gate:.4} pu (Pm0 {pm0_pu_m:.4} pu over K1 + ... + K8) is outside PMIN..PMAX = {}..{}",
                self.pmin_pu, self.pmax_pu
            )
        })?;
        Ok(([0.0, gate, gate, gate, gate, gate], gate))
    }

    /// The four lags' outputs from the gate (clamped) and their derivatives.
    pub(in crate::controls) fn stages(&self, s: &[f64], d: &mut [f64; 6]) -> [f64; 4] {
        let mut y = s[1].clamp(self.pmin_pu, self.pmax_pu);
        let mut out = [0.0; 4];
        for j in 0..4 {
            y = lag(s[2 + j], y, self.t_s[j], &mut d[2 + j]);
            out[j] = y;
        }
        out
    }

    /// Mechanical power, machine base (high plus low pressure).
    pub fn pm(&self, s: &[f64], _domega_pu: f64) -> f64 {
        let y = self.stages(s, &mut [0.0; 6]);
        (0..4).map(|j| (self.k[2 * j] + self.k[2 * j + 1]) * y[j]).sum()
    }

    pub fn derivatives(&self, s: &[f64], pref: f64, domega_pu: f64, d: &mut [f64]) {
        let mut dd = [0.0; 6];
        let signal = if self.t1_s > 0.0 {
            dd[0] = (domega_pu - s[0]) / self.t1_s;
            self.k_pu * (s[0] + self.t2_s * dd[0])
        } else {
            self.k_pu * domega_pu
        };
        let rate =
            ((pref - signal - s[1].clamp(self.pmin_pu, self.pmax_pu)) / self.t3_s).clamp(self.uc_pu_s, self.uo_pu_s);
        dd[1] = non_windup(s[1], rate, self.pmin_pu, self.pmax_pu);
        self.stages(s, &mut dd);
        d[..6].copy_from_slice(&dd);
    }
}
