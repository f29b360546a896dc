//! EXST1, the PSS/E excitation system model: its data and equations (documented on the type).

use crate::controls::params::{Param, Rule, check, names, p};
use crate::controls::*;

/// PSS/E EXST1, IEEE 1981 type ST1 (potential-source controlled
/// rectifier): Vc from 1/(1 + s TR); Vref - Vc + Vs - VF within
/// VIMIN..VIMAX; lead-lag (1 + s TC)/(1 + s TB) (bypassed when TB = 0);
/// regulator KA/(1 + s TA) (VR); Efd = VR within Vt VRMIN .. Vt VRMAX - KC
/// Ifd (an output limit: VR itself is not held, as the limits move with Vt
/// and Ifd); rate feedback VF = KF s/(1 + s TF) Efd.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Exst1 {
    pub tr_s: f64,
    pub vimax_pu: f64,
    pub vimin_pu: f64,
    pub tc_s: f64,
    pub tb_s: f64,
    pub ka_pu: f64,
    pub ta_s: f64,
    pub vrmax_pu: f64,
    pub vrmin_pu: f64,
    pub kc_pu: f64,
    pub kf_pu: f64,
    pub tf_s: f64,
}

impl Exst1 {
    pub const STATES: usize = 4;
    pub const PARAMS: [Param; 12] = [
        p("TR", "s", Rule::Bypass("the voltage transducer"), "voltage transducer time constant"),
        p("VIMAX", "pu", Rule::Any, "voltage error maximum"),
        p("VIMIN", "pu", Rule::Any, "voltage error minimum"),
        p("TC", "s", Rule::NonNegative, "lead-lag numerator time constant"),
        p("TB", "s", Rule::Bypass("the lead-lag (with TC = 0)"), "lead-lag denominator time constant"),
        p("KA", "pu", Rule::Positive, "regulator gain"),
        p("TA", "s", Rule::Positive, "regulator time constant"),
        p("VRMAX", "pu", Rule::Any, "output maximum (times Vt, less KC Ifd)"),
        p("VRMIN", "pu", Rule::Any, "output minimum (times Vt)"),
        p("KC", "pu", Rule::NonNegative, "rectifier loading factor"),
        p("KF", "pu", Rule::NonNegative, "rate feedback gain"),
        p("TF", "s", Rule::Bypass("the rate feedback (with KF = 0)"), "rate feedback time constant"),
    ];
    pub const FIELDS: [&'static str; 12] = names(&Self::PARAMS);

    pub fn from_constants(v: &[f64]) -> Exst1 {
        Exst1 {
            tr_s: v[0],
            vimax_pu: v[1],
            vimin_pu: v[2],
            tc_s: v[3],
            tb_s: v[4],
            ka_pu: v[5],
            ta_s: v[6],
            vrmax_pu: v[7],
            vrmin_pu: v[8],
            kc_pu: v[9],
            kf_pu: v[10],
            tf_s: v[11],
        }
    }

    pub fn constants(&self) -> [f64; 12] {
        let p = self;
        [
            p.tr_s, p.vimax_pu, p.vimin_pu, p.tc_s, p.tb_s, p.ka_pu, p.ta_s, p.vrmax_pu, p.vrmin_pu, p.kc_pu, p.kf_pu,
            p.tf_s,
        ]
    }

    pub fn validate(&self) -> Result<(), ControlError> {
        let p = self;
        check(&Self::PARAMS, &p.constants())?;
        need(p.tb_s > 0.0 || p.tc_s == 0.0, "TC", || "TC > 0 needs TB > 0 (the lead-lag would be improper)".into())?;
        need(p.tf_s > 0.0 || p.kf_pu == 0.0, "TF", || {
            format!("0 s with KF = {}: the rate feedback needs TF > 0 (or KF = 0 to bypass it)", p.kf_pu)
        })?;
        need(p.vimax_pu > p.vimin_pu, "VIMAX", || format!("VIMAX {} must exceed VIMIN {}", p.vimax_pu, p.vimin_pu))?;
        need(p.vrmax_pu > p.vrmin_pu, "VRMAX", || format!("VRMAX {} must exceed VRMIN {}", p.vrmax_pu, p.vrmin_pu))
    }

    pub(in crate::controls) fn limits(&self, t: &Terminal) -> (f64, f64) {
        (t.vt * self.vrmin_pu, t.vt * self.vrmax_pu - self.kc_pu * t.xad_ifd)
    }

    /// States [Vc, lead-lag, VR, feedback] and Vref (without a stabilizer signal).
    pub fn init(&self, efd0: f64, t: &Terminal) -> Result<([f64; 4], f64), ControlError> {
        initial_within(efd0, self.limits(t), "VRMAX/VRMIN", "field voltage", "Vt VRMIN .. Vt VRMAX - KC Ifd")?;
        let y0 = efd0 / self.ka_pu;
        initial_within(y0, (self.vimin_pu, self.vimax_pu), "VIMAX/VIMIN", "voltage error", "VIMIN..VIMAX")?;
        Ok(([t.vt, y0, efd0, efd0], t.vt + y0))
    }

    pub fn efd(&self, s: &[f64], t: &Terminal) -> f64 {
        let (lo, hi) = self.limits(t);
        s[2].min(hi).max(lo)
    }

    pub fn derivatives(&self, s: &[f64], vref: f64, t: &Terminal, vs: f64, d: &mut [f64]) {
        let (vc, dvc) = sensed(s[0], t.vt, self.tr_s);
        d[0] = dvc;
        let efd = self.efd(s, t);
        let vf = if self.kf_pu > 0.0 { self.kf_pu / self.tf_s * (efd - s[3]) } else { 0.0 };
        let e = (vref - vc + vs - vf).clamp(self.vimin_pu, self.vimax_pu);
        let y = lead_lag(s[1], e, self.tc_s, self.tb_s, &mut d[1]);
        if self.tb_s <= 0.0 {
            d[1] = 0.0;
        }
        d[2] = (self.ka_pu * y - s[2]) / self.ta_s;
        d[3] = if self.tf_s > 0.0 { (efd - s[3]) / self.tf_s } else { 0.0 };
    }
}
