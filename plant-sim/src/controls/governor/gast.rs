//! GAST, the PSS/E turbine-governor model: its data and equations (documented on the type).

use crate::controls::params::{Param, Rule, check, names, p};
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
    pub const PARAMS: [Param; 9] = [
        p("R", "pu", Rule::Positive, "permanent droop"),
        p("T1", "s", Rule::Positive, "fuel valve time constant"),
        p("T2", "s", Rule::Positive, "fuel flow time constant"),
        p("T3", "s", Rule::Positive, "exhaust temperature measurement time constant"),
        p("AT", "pu", Rule::Any, "ambient temperature load limit"),
        p("KT", "pu", Rule::NonNegative, "temperature limiter gain"),
        p("VMAX", "pu", Rule::Any, "valve maximum"),
        p("VMIN", "pu", Rule::Any, "valve minimum"),
        p("DTURB", "pu", Rule::Any, "turbine damping"),
    ];
    pub const FIELDS: [&'static str; 9] = names(&Self::PARAMS);

    pub fn from_constants(v: &[f64]) -> Gast {
        Gast {
            r_pu: v[0],
            t1_s: v[1],
            t2_s: v[2],
            t3_s: v[3],
            at_pu: v[4],
            kt_pu: v[5],
            vmax_pu: v[6],
            vmin_pu: v[7],
            dturb_pu: v[8],
        }
    }

    pub fn constants(&self) -> [f64; 9] {
        let p = self;
        [p.r_pu, p.t1_s, p.t2_s, p.t3_s, p.at_pu, p.kt_pu, p.vmax_pu, p.vmin_pu, p.dturb_pu]
    }

    pub fn validate(&self) -> Result<(), ControlError> {
        let p = self;
        check(&Self::PARAMS, &p.constants())?;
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
