//! EXST1, the PSS/E excitation system model: its data and equations (documented on the type).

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

    pub fn validate(&self) -> Result<(), ControlError> {
        let p = self;
        finite(&[
            ("TR", p.tr_s),
            ("VIMAX", p.vimax_pu),
            ("VIMIN", p.vimin_pu),
            ("TC", p.tc_s),
            ("TB", p.tb_s),
            ("KA", p.ka_pu),
            ("TA", p.ta_s),
            ("VRMAX", p.vrmax_pu),
            ("VRMIN", p.vrmin_pu),
            ("KC", p.kc_pu),
            ("KF", p.kf_pu),
            ("TF", p.tf_s),
        ])?;
        for (f, t) in [("TR", p.tr_s), ("TC", p.tc_s), ("TB", p.tb_s)] {
            need(t >= 0.0, f, || format!("{t} s must not be negative"))?;
        }
        need(p.tb_s > 0.0 || p.tc_s == 0.0, "TC", || "TC > 0 needs TB > 0 (the lead-lag would be improper)".into())?;
        need(p.ka_pu > 0.0, "KA", || format!("{} must be positive", p.ka_pu))?;
        need(p.ta_s > 0.0, "TA", || format!("{} s must be positive", p.ta_s))?;
        need(p.tf_s > 0.0, "TF", || format!("{} s must be positive", p.tf_s))?;
        need(p.kf_pu >= 0.0, "KF", || format!("{} must not be negative", p.kf_pu))?;
        need(p.kc_pu >= 0.0, "KC", || format!("{} must not be negative", p.kc_pu))?;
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
        let vf = self.kf_pu / self.tf_s * (efd - s[3]);
        let e = (vref - vc + vs - vf).clamp(self.vimin_pu, self.vimax_pu);
        let y = lead_lag(s[1], e, self.tc_s, self.tb_s, &mut d[1]);
        if self.tb_s <= 0.0 {
            d[1] = 0.0;
        }
        d[2] = (self.ka_pu * y - s[2]) / self.ta_s;
        d[3] = (efd - s[3]) / self.tf_s;
    }
}
