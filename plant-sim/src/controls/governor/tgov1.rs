//! TGOV1, the PSS/E turbine-governor model: its data and equations (documented on the type).

use crate::controls::params::{Param, Rule, check, names, p};
use crate::controls::*;

/// PSS/E TGOV1 steam turbine-governor: droop 1/R into a gate lag
/// 1/(1 + s T1) with non-windup limits VMIN..VMAX, reheater lead-lag
/// (1 + s T2)/(1 + s T3), minus Dt times the speed deviation. Machine base.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Tgov1 {
    pub r_pu: f64,
    pub t1_s: f64,
    pub vmax_pu: f64,
    pub vmin_pu: f64,
    pub t2_s: f64,
    pub t3_s: f64,
    pub dt_pu: f64,
}

impl Tgov1 {
    pub const STATES: usize = 2;
    pub const PARAMS: [Param; 7] = [
        p("R", "pu", Rule::Positive, "permanent droop"),
        p("T1", "s", Rule::Positive, "governor (valve) time constant"),
        p("VMAX", "pu", Rule::Any, "valve position maximum"),
        p("VMIN", "pu", Rule::Any, "valve position minimum"),
        p("T2", "s", Rule::NonNegative, "reheater lead time constant"),
        p("T3", "s", Rule::Positive, "reheater lag time constant"),
        p("Dt", "pu", Rule::Any, "turbine damping"),
    ];
    pub const FIELDS: [&'static str; 7] = names(&Self::PARAMS);

    pub fn from_constants(v: &[f64]) -> Tgov1 {
        Tgov1 { r_pu: v[0], t1_s: v[1], vmax_pu: v[2], vmin_pu: v[3], t2_s: v[4], t3_s: v[5], dt_pu: v[6] }
    }

    pub fn constants(&self) -> [f64; 7] {
        [self.r_pu, self.t1_s, self.vmax_pu, self.vmin_pu, self.t2_s, self.t3_s, self.dt_pu]
    }

    pub fn validate(&self) -> Result<(), ControlError> {
        let p = self;
        check(&Self::PARAMS, &p.constants())?;
        need(p.vmax_pu > p.vmin_pu, "VMAX", || format!("VMAX {} must exceed VMIN {}", p.vmax_pu, p.vmin_pu))?;
        Ok(())
    }

    /// States [gate, reheater] and Pref (machine base) for Pm0 (machine base).
    pub fn init(&self, pm0_pu_m: f64) -> Result<([f64; 2], f64), ControlError> {
        within_valve_limits(pm0_pu_m, self.vmin_pu, self.vmax_pu)?;
        Ok(([pm0_pu_m, pm0_pu_m], pm0_pu_m))
    }

    /// Mechanical power, machine base.
    pub fn pm(&self, s: &[f64], domega_pu: f64) -> f64 {
        let gate = s[0].clamp(self.vmin_pu, self.vmax_pu);
        s[1] + self.t2_s / self.t3_s * (gate - s[1]) - self.dt_pu * domega_pu
    }

    pub fn derivatives(&self, s: &[f64], pref: f64, domega_pu: f64, d: &mut [f64]) {
        let dgate = (pref - domega_pu / self.r_pu - s[0]) / self.t1_s;
        d[0] = non_windup(s[0], dgate, self.vmin_pu, self.vmax_pu);
        d[1] = (s[0].clamp(self.vmin_pu, self.vmax_pu) - s[1]) / self.t3_s;
    }
}
