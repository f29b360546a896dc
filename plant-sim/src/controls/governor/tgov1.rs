//! TGOV1, the PSS/E turbine-governor model: its data and equations (documented on the type).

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

    pub fn validate(&self) -> Result<(), ControlError> {
        let p = self;
        finite(&[
            ("R", p.r_pu),
            ("T1", p.t1_s),
            ("VMAX", p.vmax_pu),
            ("VMIN", p.vmin_pu),
            ("T2", p.t2_s),
            ("T3", p.t3_s),
            ("Dt", p.dt_pu),
        ])?;
        need(p.r_pu > 0.0, "R", || format!("{} must be positive", p.r_pu))?;
        need(p.t1_s > 0.0, "T1", || format!("{} s must be positive", p.t1_s))?;
        need(p.t3_s > 0.0, "T3", || format!("{} s must be positive", p.t3_s))?;
        need(p.t2_s >= 0.0, "T2", || format!("{} s must not be negative", p.t2_s))?;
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
