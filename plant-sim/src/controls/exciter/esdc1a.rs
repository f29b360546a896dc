//! ESDC1A, the PSS/E excitation system model: its data and equations (documented on the type).

use super::ieeet1::dc;
use crate::controls::params::{Param, Rule, check, names, p};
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
    /// ESDC1A's, ESDC2A's, EXDC2's and IEEEX1's constants.
    pub const PARAMS: [Param; 16] = [
        dc::TR,
        dc::KA,
        dc::TA,
        p("TB", "s", Rule::Bypass("the lead-lag (with TC = 0)"), "lead-lag denominator time constant"),
        p("TC", "s", Rule::NonNegative, "lead-lag numerator time constant"),
        dc::VRMAX,
        dc::VRMIN,
        dc::KE,
        dc::TE,
        dc::KF,
        dc::tf("TF1"),
        dc::SWITCH,
        dc::E1,
        dc::SE1,
        dc::E2,
        dc::SE2,
    ];
    pub const FIELDS: [&'static str; 16] = names(&Self::PARAMS);

    /// From the DYR constants: IEEET1's with TB, TC after TA.
    pub fn from_constants(v: &[f64], limits_times_vt: bool) -> Esdc1a {
        let dc = Ieeet1::from_constants(&[&v[..3], &v[5..]].concat());
        Esdc1a { dc, tb_s: v[3], tc_s: v[4], limits_times_vt }
    }

    pub fn constants(&self) -> [f64; 16] {
        let t = self.dc.constants();
        let mut v = [0.0; 16];
        v[..3].copy_from_slice(&t[..3]);
        v[3] = self.tb_s;
        v[4] = self.tc_s;
        v[5..].copy_from_slice(&t[3..]);
        v
    }

    pub fn validate(&self) -> Result<(), ControlError> {
        check(&Self::PARAMS, &self.constants())?;
        self.dc.validate_between().map_err(|e| if e.field == "TF" { ControlError { field: "TF1", ..e } } else { e })?;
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
        let e = vref - vc + vs - p.rate_feedback(s);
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
