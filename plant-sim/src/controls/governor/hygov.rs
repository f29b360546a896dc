//! HYGOV, the PSS/E turbine-governor model: its data and equations (documented on the type).

use crate::controls::params::{Param, Rule, check, names, p};
use crate::controls::*;

/// PSS/E HYGOV hydro turbine-governor: nref - speed deviation - R c
/// through the filter 1/(1 + s Tf) (e), the governor (1 + s Tr)/(r Tr s)
/// giving the desired gate c within GMIN..GMAX (non-windup), the gate servo
/// 1/(1 + s Tg) with its velocity within +-VELM (g), and the water column
/// TW dq/dt = 1 - h with head h = (q/g)^2; Pm = At h (q - qNL) - Dturb
/// (speed deviation) g. Machine base. (The gate in h is kept above 1e-4 so
/// that a fully closed gate does not divide by zero.)
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Hygov {
    /// Permanent droop R.
    pub r_pu: f64,
    /// Temporary droop r.
    pub r_temp_pu: f64,
    pub tr_s: f64,
    pub tf_s: f64,
    pub tg_s: f64,
    pub velm_pu_s: f64,
    pub gmax_pu: f64,
    pub gmin_pu: f64,
    pub tw_s: f64,
    pub at_pu: f64,
    pub dturb_pu: f64,
    pub qnl_pu: f64,
}

impl Hygov {
    pub const STATES: usize = 4;
    /// The smallest gate opening the head h = (q/g)^2 divides by.
    pub(in crate::controls) const G_FLOOR: f64 = 1e-4;

    pub const PARAMS: [Param; 12] = [
        p("R", "pu", Rule::NonNegative, "permanent droop"),
        p("r", "pu", Rule::Positive, "temporary droop"),
        p("Tr", "s", Rule::Positive, "governor time constant"),
        p("Tf", "s", Rule::Positive, "filter time constant"),
        p("Tg", "s", Rule::Positive, "gate servo time constant"),
        p("VELM", "pu/s", Rule::Positive, "gate velocity limit"),
        p("GMAX", "pu", Rule::Any, "gate maximum"),
        p("GMIN", "pu", Rule::Any, "gate minimum"),
        p("TW", "s", Rule::Positive, "water inertia time constant"),
        p("At", "pu", Rule::Positive, "turbine gain"),
        p("Dturb", "pu", Rule::NonNegative, "turbine damping"),
        p("qNL", "pu", Rule::NonNegative, "no-load flow (below 1)"),
    ];
    pub const FIELDS: [&'static str; 12] = names(&Self::PARAMS);

    pub fn from_constants(v: &[f64]) -> Hygov {
        Hygov {
            r_pu: v[0],
            r_temp_pu: v[1],
            tr_s: v[2],
            tf_s: v[3],
            tg_s: v[4],
            velm_pu_s: v[5],
            gmax_pu: v[6],
            gmin_pu: v[7],
            tw_s: v[8],
            at_pu: v[9],
            dturb_pu: v[10],
            qnl_pu: v[11],
        }
    }

    pub fn constants(&self) -> [f64; 12] {
        let p = self;
        [
            p.r_pu,
            p.r_temp_pu,
            p.tr_s,
            p.tf_s,
            p.tg_s,
            p.velm_pu_s,
            p.gmax_pu,
            p.gmin_pu,
            p.tw_s,
            p.at_pu,
            p.dturb_pu,
            p.qnl_pu,
        ]
    }

    pub fn validate(&self) -> Result<(), ControlError> {
        let p = self;
        check(&Self::PARAMS, &p.constants())?;
        need(p.gmax_pu > p.gmin_pu, "GMAX", || format!("GMAX {} must exceed GMIN {}", p.gmax_pu, p.gmin_pu))?;
        need((0.0..1.0).contains(&p.qnl_pu), "qNL", || format!("{} must be at least 0 and below 1", p.qnl_pu))
    }

    /// States [e, PI integral, gate, flow] and nref for Pm0 (machine base):
    /// at rest the head is 1, so the flow and the gate are Pm0/At + qNL.
    pub fn init(&self, pm0_pu_m: f64) -> Result<([f64; 4], f64), ControlError> {
        let g0 = pm0_pu_m / self.at_pu + self.qnl_pu;
        need((self.gmin_pu..=self.gmax_pu).contains(&g0) && g0 > 0.0, "GMAX/GMIN", || {
            format!(
                "the initial gate {g0:.4} pu (Pm0 {pm0_pu_m:.4} pu / At + qNL) is outside GMIN..GMAX = {}..{} or not positive",
                self.gmin_pu, self.gmax_pu
            )
        })?;
        Ok(([0.0, g0, g0, g0], self.r_pu * g0))
    }

    /// The desired gate c, limited.
    pub(in crate::controls) fn desired_gate(&self, s: &[f64]) -> f64 {
        (s[1] + s[0] / self.r_temp_pu).clamp(self.gmin_pu, self.gmax_pu)
    }

    pub(in crate::controls) fn head(&self, s: &[f64]) -> f64 {
        let g = s[2].max(Self::G_FLOOR);
        (s[3] / g).powi(2)
    }

    /// Mechanical power, machine base.
    pub fn pm(&self, s: &[f64], domega_pu: f64) -> f64 {
        self.at_pu * self.head(s) * (s[3] - self.qnl_pu) - self.dturb_pu * domega_pu * s[2]
    }

    pub fn derivatives(&self, s: &[f64], nref: f64, domega_pu: f64, d: &mut [f64]) {
        let c = self.desired_gate(s);
        d[0] = (nref - domega_pu - self.r_pu * c - s[0]) / self.tf_s;
        // Non-windup: the integral stops while the desired gate is held at
        // a limit and would move further out.
        let c_free = s[1] + s[0] / self.r_temp_pu;
        let di = s[0] / (self.r_temp_pu * self.tr_s);
        d[1] = if (c_free >= self.gmax_pu && di > 0.0) || (c_free <= self.gmin_pu && di < 0.0) { 0.0 } else { di };
        d[2] = ((c - s[2]) / self.tg_s).clamp(-self.velm_pu_s, self.velm_pu_s);
        d[3] = (1.0 - self.head(s)) / self.tw_s;
    }
}
