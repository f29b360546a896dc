//! GAST, the PSS/E turbine-governor model: its data and equations (documented on the type).

use crate::controls::*;

/// PSS/E GAST gas turbine-governor: the load reference minus the speed
/// deviation over the droop R, taken through a low-value gate with the
/// exhaust-temperature limit AT + KT (AT - x3), into the fuel valve
/// 1/(1 + s T1) with non-windup limits VMIN..VMAX (x1), the fuel flow
/// 1/(1 + s T2) (x2, the turbine's power) and the exhaust temperature
/// measurement 1/(1 + s T3) (x3, of x2); Pm = x2 - DTURB times the speed
/// deviation. Machine base.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Gast {
    pub r_pu: f64,
    pub t1_s: f64,
    pub t2_s: f64,
    pub t3_s: f64,
    /// Ambient temperature load limit.
    pub at_pu: f64,
    /// Temperature limiter gain.
    pub kt_pu: f64,
    pub vmax_pu: f64,
    pub vmin_pu: f64,
    pub dturb_pu: f64,
}

impl Gast {
    pub const STATES: usize = 3;

    pub fn validate(&self) -> Result<(), ControlError> {
        let p = self;
        finite(&[
            ("R", p.r_pu),
            ("T1", p.t1_s),
            ("T2", p.t2_s),
            ("T3", p.t3_s),
            ("AT", p.at_pu),
            ("KT", p.kt_pu),
            ("VMAX", p.vmax_pu),
            ("VMIN", p.vmin_pu),
            ("DTURB", p.dturb_pu),
        ])?;
        need(p.r_pu > 0.0, "R", || format!("{} must be positive", p.r_pu))?;
        for (f, t) in [("T1", p.t1_s), ("T2", p.t2_s), ("T3", p.t3_s)] {
            need(t > 0.0, f, || format!("{t} s must be positive"))?;
        }
        need(p.kt_pu >= 0.0, "KT", || format!("{} must not be negative", p.kt_pu))?;
        need(p.vmax_pu > p.vmin_pu, "VMAX", || format!("VMAX {} must exceed VMIN {}", p.vmax_pu, p.vmin_pu))?;
        Ok(())
    }

    /// States [valve, fuel flow, exhaust temperature] and Pref (machine
    /// base) for Pm0 (machine base). The temperature limit must not be
    /// what sets the initial point (Pm0 below AT), else the flat run would
    /// start against it.
    pub fn init(&self, pm0_pu_m: f64) -> Result<([f64; 3], f64), ControlError> {
        within_valve_limits(pm0_pu_m, self.vmin_pu, self.vmax_pu)?;
        need(pm0_pu_m < self.at_pu, "AT", || {
            format!(
                "the initial mechanical power {pm0_pu_m:.4} pu (machine base) is not below the temperature load limit AT = {}",
                self.at_pu
            )
        })?;
        Ok(([pm0_pu_m; 3], pm0_pu_m))
    }

    /// Mechanical power, machine base.
    pub fn pm(&self, s: &[f64], domega_pu: f64) -> f64 {
        s[1] - self.dturb_pu * domega_pu
    }

    pub fn derivatives(&self, s: &[f64], pref: f64, domega_pu: f64, d: &mut [f64]) {
        let demand = pref - domega_pu / self.r_pu;
        let temperature_limit = self.at_pu + self.kt_pu * (self.at_pu - s[2]);
        let valve_in = demand.min(temperature_limit);
        d[0] = non_windup(s[0], (valve_in - s[0]) / self.t1_s, self.vmin_pu, self.vmax_pu);
        d[1] = (s[0].clamp(self.vmin_pu, self.vmax_pu) - s[1]) / self.t2_s;
        d[2] = (s[1] - s[2]) / self.t3_s;
    }
}
