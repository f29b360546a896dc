//! SEXS, the PSS/E excitation system model: its data and equations (documented on the type).

use crate::controls::params::{Param, Rule, check, names, p};
use crate::controls::*;

/// PSS/E SEXS, simplified excitation system: lead-lag (1 + s TA)/(1 + s TB)
/// (given as TA/TB and TB) on Vref - Vt + Vs, then K/(1 + s TE) with
/// non-windup limits EMIN..EMAX (algebraic and clamped when TE = 0).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Sexs {
    pub ta_tb: f64,
    pub tb_s: f64,
    pub k_pu: f64,
    pub te_s: f64,
    pub emin_pu: f64,
    pub emax_pu: f64,
}

impl Sexs {
    pub const STATES: usize = 2;
    pub const PARAMS: [Param; 6] = [
        p("TA/TB", "", Rule::NonNegative, "lead over lag time constant"),
        p("TB", "s", Rule::Positive, "lead-lag denominator time constant"),
        p("K", "pu", Rule::Positive, "gain"),
        p("TE", "s", Rule::Bypass("the exciter's lag"), "exciter time constant"),
        p("EMIN", "pu", Rule::Any, "field voltage minimum"),
        p("EMAX", "pu", Rule::Any, "field voltage maximum"),
    ];
    pub const FIELDS: [&'static str; 6] = names(&Self::PARAMS);

    pub fn from_constants(v: &[f64]) -> Sexs {
        Sexs { ta_tb: v[0], tb_s: v[1], k_pu: v[2], te_s: v[3], emin_pu: v[4], emax_pu: v[5] }
    }

    pub fn constants(&self) -> [f64; 6] {
        [self.ta_tb, self.tb_s, self.k_pu, self.te_s, self.emin_pu, self.emax_pu]
    }

    pub fn validate(&self) -> Result<(), ControlError> {
        let p = self;
        check(&Self::PARAMS, &p.constants())?;
        need(p.emax_pu > p.emin_pu, "EMAX", || format!("EMAX {} must exceed EMIN {}", p.emax_pu, p.emin_pu))?;
        Ok(())
    }

    /// States [lead-lag, Efd] and Vref (without a stabilizer signal).
    pub fn init(&self, efd0: f64, vt0: f64) -> Result<([f64; 2], f64), ControlError> {
        need((self.emin_pu..=self.emax_pu).contains(&efd0), "EMAX/EMIN", || {
            format!("the initial field voltage {efd0:.4} pu is outside EMIN..EMAX = {}..{}", self.emin_pu, self.emax_pu)
        })?;
        let e0 = efd0 / self.k_pu;
        Ok(([e0, efd0], vt0 + e0))
    }

    pub(in crate::controls) fn lead_lag(&self, s: &[f64], e: f64) -> (f64, f64) {
        let dx = (e - s[0]) / self.tb_s;
        (s[0] + self.ta_tb * self.tb_s * dx, dx)
    }

    /// With TE = 0 the output stage is algebraic: Efd = K y limited.
    pub fn efd(&self, s: &[f64], vref: f64, vt: f64, vs: f64) -> f64 {
        if self.te_s > 0.0 {
            s[1].clamp(self.emin_pu, self.emax_pu)
        } else {
            (self.k_pu * self.lead_lag(s, vref - vt + vs).0).clamp(self.emin_pu, self.emax_pu)
        }
    }

    pub fn derivatives(&self, s: &[f64], vref: f64, vt: f64, vs: f64, d: &mut [f64]) {
        let (y, dx) = self.lead_lag(s, vref - vt + vs);
        d[0] = dx;
        // With TE = 0 the second state is unused (the output is algebraic).
        d[1] = if self.te_s > 0.0 {
            non_windup(s[1], (self.k_pu * y - s[1]) / self.te_s, self.emin_pu, self.emax_pu)
        } else {
            0.0
        };
    }
}
