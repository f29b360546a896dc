//! ESST1A, the PSS/E excitation system model: its data and equations (documented on the type).

use crate::controls::params::{Param, Rule, check, join, names, p};
use crate::controls::*;

/// PSS/E ESST1A, IEEE 421.5 type ST1A: Vc from 1/(1 + s TR); Vref - Vc
/// (+ Vs with VOS = 1) - VF within VIMIN..VIMAX; lead-lags (1 + s TC)/(1 +
/// s TB), (1 + s TC1)/(1 + s TB1); regulator KA/(1 + s TA) with non-windup
/// limits VAMIN..VAMAX (VA); (+ Vs with VOS = 2) minus the field current
/// limiter max(0, KLR (Ifd - ILR)); Efd within Vt VRMIN .. Vt VRMAX - KC
/// Ifd; rate feedback VF = KF s/(1 + s TF) of the signal before that
/// limit. No under- or over-excitation limiter is modelled, so the UEL
/// code's gates pass the signal through.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Esst1a {
    /// VOS = 2: the stabilizer signal enters after the regulator (VOS = 1:
    /// at the voltage error).
    pub vs_after_regulator: bool,
    pub tr_s: f64,
    pub vimax_pu: f64,
    pub vimin_pu: f64,
    pub tc_s: f64,
    pub tb_s: f64,
    pub tc1_s: f64,
    pub tb1_s: f64,
    pub ka_pu: f64,
    pub ta_s: f64,
    pub vamax_pu: f64,
    pub vamin_pu: f64,
    pub vrmax_pu: f64,
    pub vrmin_pu: f64,
    pub kc_pu: f64,
    pub kf_pu: f64,
    pub tf_s: f64,
    pub klr_pu: f64,
    pub ilr_pu: f64,
}

impl Esst1a {
    pub const STATES: usize = 5;
    /// The codes ahead of the constants (UEL 1..3, VOS 1 or 2: checked by the reader).
    pub const ICONS: [&'static str; 2] = ["UEL", "VOS"];
    pub const PARAMS: [Param; 18] = [
        p("TR", "s", Rule::Bypass("the voltage transducer"), "voltage transducer time constant"),
        p("VIMAX", "pu", Rule::Any, "voltage error maximum"),
        p("VIMIN", "pu", Rule::Any, "voltage error minimum"),
        p("TC", "s", Rule::NonNegative, "first lead-lag numerator time constant"),
        p("TB", "s", Rule::Bypass("the first lead-lag (with TC = 0)"), "first lead-lag denominator time constant"),
        p("TC1", "s", Rule::NonNegative, "second lead-lag numerator time constant"),
        p("TB1", "s", Rule::Bypass("the second lead-lag (with TC1 = 0)"), "second lead-lag denominator time constant"),
        p("KA", "pu", Rule::Positive, "regulator gain"),
        p("TA", "s", Rule::Positive, "regulator time constant"),
        p("VAMAX", "pu", Rule::Any, "regulator output maximum"),
        p("VAMIN", "pu", Rule::Any, "regulator output minimum"),
        p("VRMAX", "pu", Rule::Any, "output maximum (times Vt, less KC Ifd)"),
        p("VRMIN", "pu", Rule::Any, "output minimum (times Vt)"),
        p("KC", "pu", Rule::NonNegative, "rectifier loading factor"),
        p("KF", "pu", Rule::NonNegative, "rate feedback gain"),
        p("TF", "s", Rule::Bypass("the rate feedback (with KF = 0)"), "rate feedback time constant"),
        p("KLR", "pu", Rule::NonNegative, "field current limiter gain"),
        p("ILR", "pu", Rule::Any, "field current limiter reference"),
    ];
    pub const FIELDS: [&'static str; 18] = names(&Self::PARAMS);
    /// The record's fields after BUS 'ESST1A' ID.
    pub const RECORD: [&'static str; 20] = join(&Self::ICONS, &Self::FIELDS);

    /// From the record's VOS code (1 or 2: checked by the reader) and its
    /// constants in [`Esst1a::PARAMS`] order.
    pub fn from_constants(vos: f64, v: &[f64]) -> Esst1a {
        Esst1a {
            vs_after_regulator: vos == 2.0,
            tr_s: v[0],
            vimax_pu: v[1],
            vimin_pu: v[2],
            tc_s: v[3],
            tb_s: v[4],
            tc1_s: v[5],
            tb1_s: v[6],
            ka_pu: v[7],
            ta_s: v[8],
            vamax_pu: v[9],
            vamin_pu: v[10],
            vrmax_pu: v[11],
            vrmin_pu: v[12],
            kc_pu: v[13],
            kf_pu: v[14],
            tf_s: v[15],
            klr_pu: v[16],
            ilr_pu: v[17],
        }
    }

    pub fn constants(&self) -> [f64; 18] {
        let p = self;
        [
            p.tr_s, p.vimax_pu, p.vimin_pu, p.tc_s, p.tb_s, p.tc1_s, p.tb1_s, p.ka_pu, p.ta_s, p.vamax_pu, p.vamin_pu,
            p.vrmax_pu, p.vrmin_pu, p.kc_pu, p.kf_pu, p.tf_s, p.klr_pu, p.ilr_pu,
        ]
    }

    pub fn validate(&self) -> Result<(), ControlError> {
        let p = self;
        check(&Self::PARAMS, &p.constants())?;
        need(p.tf_s > 0.0 || p.kf_pu == 0.0, "TF", || {
            format!("0 s with KF = {}: the rate feedback needs TF > 0 (or KF = 0 to bypass it)", p.kf_pu)
        })?;
        need(p.tb_s > 0.0 || p.tc_s == 0.0, "TC", || "TC > 0 needs TB > 0 (the lead-lag would be improper)".into())?;
        need(p.tb1_s > 0.0 || p.tc1_s == 0.0, "TC1", || {
            "TC1 > 0 needs TB1 > 0 (the lead-lag would be improper)".into()
        })?;
        need(p.vimax_pu > p.vimin_pu, "VIMAX", || format!("VIMAX {} must exceed VIMIN {}", p.vimax_pu, p.vimin_pu))?;
        need(p.vamax_pu > p.vamin_pu, "VAMAX", || format!("VAMAX {} must exceed VAMIN {}", p.vamax_pu, p.vamin_pu))?;
        need(p.vrmax_pu > p.vrmin_pu, "VRMAX", || format!("VRMAX {} must exceed VRMIN {}", p.vrmax_pu, p.vrmin_pu))
    }

    pub(in crate::controls) fn limits(&self, t: &Terminal) -> (f64, f64) {
        (t.vt * self.vrmin_pu, t.vt * self.vrmax_pu - self.kc_pu * t.xad_ifd)
    }

    pub(in crate::controls) fn field_current_limiter(&self, t: &Terminal) -> f64 {
        (self.klr_pu * (t.xad_ifd - self.ilr_pu)).max(0.0)
    }

    /// The signal before the output limit: VA (+ Vs) minus the limiter.
    pub(in crate::controls) fn before_limit(&self, s: &[f64], t: &Terminal, vs: f64) -> f64 {
        let va = s[3].clamp(self.vamin_pu, self.vamax_pu);
        va + if self.vs_after_regulator { vs } else { 0.0 } - self.field_current_limiter(t)
    }

    /// States [Vc, lead-lag, lead-lag 1, VA, feedback] and Vref for the
    /// initial stabilizer signal `vs0`.
    pub fn init(&self, efd0: f64, t: &Terminal, vs0: f64) -> Result<([f64; 5], f64), ControlError> {
        initial_within(efd0, self.limits(t), "VRMAX/VRMIN", "field voltage", "Vt VRMIN .. Vt VRMAX - KC Ifd")?;
        let va0 = efd0 + self.field_current_limiter(t) - if self.vs_after_regulator { vs0 } else { 0.0 };
        initial_within(va0, (self.vamin_pu, self.vamax_pu), "VAMAX/VAMIN", "regulator output VA", "VAMIN..VAMAX")?;
        let y0 = va0 / self.ka_pu;
        initial_within(y0, (self.vimin_pu, self.vimax_pu), "VIMAX/VIMIN", "voltage error", "VIMIN..VIMAX")?;
        let vref = t.vt + y0 - if self.vs_after_regulator { 0.0 } else { vs0 };
        Ok(([t.vt, y0, y0, va0, efd0], vref))
    }

    pub fn efd(&self, s: &[f64], t: &Terminal, vs: f64) -> f64 {
        let (lo, hi) = self.limits(t);
        self.before_limit(s, t, vs).min(hi).max(lo)
    }

    pub fn derivatives(&self, s: &[f64], vref: f64, t: &Terminal, vs: f64, d: &mut [f64]) {
        let (vc, dvc) = sensed(s[0], t.vt, self.tr_s);
        d[0] = dvc;
        let u = self.before_limit(s, t, vs);
        let vf = if self.kf_pu > 0.0 { self.kf_pu / self.tf_s * (u - s[4]) } else { 0.0 };
        let vs_in = if self.vs_after_regulator { 0.0 } else { vs };
        let e = (vref - vc + vs_in - vf).clamp(self.vimin_pu, self.vimax_pu);
        let y = lead_lag(s[1], e, self.tc_s, self.tb_s, &mut d[1]);
        let y = lead_lag(s[2], y, self.tc1_s, self.tb1_s, &mut d[2]);
        if self.tb_s <= 0.0 {
            d[1] = 0.0;
        }
        if self.tb1_s <= 0.0 {
            d[2] = 0.0;
        }
        d[3] = non_windup(s[3], (self.ka_pu * y - s[3]) / self.ta_s, self.vamin_pu, self.vamax_pu);
        d[4] = if self.tf_s > 0.0 { (u - s[4]) / self.tf_s } else { 0.0 };
    }
}
