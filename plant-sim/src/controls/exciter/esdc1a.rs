//! ESDC1A, the PSS/E excitation system model: its data and equations (documented on the type).

use crate::controls::*;

/// PSS/E ESDC1A, IEEE 421.5-2005 type DC1A: IEEET1 with a lead-lag
/// (1 + s TC)/(1 + s TB) between the summing point and the regulator
/// (bypassed when TB = 0); with `limits_times_vt`, ESDC2A (type DC2A).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Esdc1a {
    pub dc: Ieeet1,
    pub tb_s: f64,
    pub tc_s: f64,
    /// ESDC2A: the regulator's limits are VRMAX Vt and VRMIN Vt (a
    /// rectifier fed from the terminals); ESDC1A: VRMAX and VRMIN.
    pub limits_times_vt: bool,
}

impl Esdc1a {
    pub const STATES: usize = 5;

    pub fn validate(&self) -> Result<(), ControlError> {
        self.dc.validate()?;
        finite(&[("TB", self.tb_s), ("TC", self.tc_s)])?;
        need(self.tb_s >= 0.0, "TB", || format!("{} s must not be negative", self.tb_s))?;
        need(self.tc_s >= 0.0, "TC", || format!("{} s must not be negative", self.tc_s))?;
        need(self.tb_s > 0.0 || self.tc_s == 0.0, "TC", || {
            "TC > 0 needs TB > 0 (the lead-lag would be improper)".into()
        })?;
        Ok(())
    }

    /// The regulator's limits (VRMIN, VRMAX) at terminal voltage `vt`.
    pub(in crate::controls) fn limits(&self, vt: f64) -> (f64, f64) {
        let k = if self.limits_times_vt { vt } else { 1.0 };
        (self.dc.vrmin_pu * k, self.dc.vrmax_pu * k)
    }

    /// States [Vc, VR, Efd, xf, lead-lag] and Vref.
    pub fn init(&self, efd0: f64, vt0: f64) -> Result<([f64; 5], f64), ControlError> {
        let (vrmin_pu, vrmax_pu) = self.limits(vt0);
        let ([vc, vr, efd, xf], vref) = Ieeet1 { vrmin_pu, vrmax_pu, ..self.dc }.init(efd0, vt0)?;
        Ok(([vc, vr, efd, xf, vref - vt0], vref))
    }

    pub fn derivatives(&self, s: &[f64], vref: f64, vt: f64, vs: f64, d: &mut [f64]) {
        self.derivatives_with(self.dc.saturation(), s, vref, vt, vs, d);
    }

    /// The same with the saturation curve computed once by the caller.
    pub fn derivatives_with(&self, sat: Saturation, s: &[f64], vref: f64, vt: f64, vs: f64, d: &mut [f64]) {
        let p = &self.dc;
        let vc = if p.tr_s > 0.0 { s[0] } else { vt };
        let e = vref - vc + vs - p.kf_pu / p.tf_s * (s[2] - s[3]);
        let y = if self.tb_s > 0.0 {
            d[4] = (e - s[4]) / self.tb_s;
            s[4] + self.tc_s * d[4]
        } else {
            d[4] = 0.0;
            e
        };
        p.derivatives_from(&s[..4], vt, y, self.limits(vt), sat, &mut d[..4]);
    }
}
