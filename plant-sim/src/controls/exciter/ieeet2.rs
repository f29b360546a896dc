//! PSS/E IEEET2, the IEEE (1968) type 2 excitation system: IEEET1's
//! transducer, regulator (non-windup limits VRMIN..VRMAX), exciter with
//! saturation, and a rate feedback through two lags,
//! s KF / ((1 + s TF1)(1 + s TF2)) of Efd, in place of IEEET1's one.

use super::ieeet1::dc;
use crate::controls::params::{Param, Rule, check, names, p};
use crate::controls::{ControlError, Ieeet1, Saturation, need};

#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Ieeet2 {
    /// TR, KA, TA, VRMAX, VRMIN, KE, TE, KF, TF1 (as IEEET1's TF) and the
    /// saturation points, with IEEET1's rules for zeros.
    pub t1: Ieeet1,
    /// The second feedback lag.
    pub tf2_s: f64,
}

impl Ieeet2 {
    /// Vc, VR, Efd, the first feedback lag, the second.
    pub const STATES: usize = 5;
    /// IEEET1's, with TF1 for TF and TF2 in SWITCH's place.
    pub const PARAMS: [Param; 14] = {
        let mut q = Ieeet1::PARAMS;
        q[8] = dc::tf("TF1");
        q[9] = p("TF2", "s", Rule::Bypass("the rate feedback (with KF = 0)"), "rate feedback second time constant");
        q
    };
    pub const FIELDS: [&'static str; 14] = names(&Self::PARAMS);

    /// From the DYR record's constants, in [`Ieeet2::FIELDS`] order.
    pub fn from_constants(v: &[f64]) -> Ieeet2 {
        // IEEET1's layout, TF2 where IEEET1 has SWITCH.
        Ieeet2 { t1: Ieeet1::from_constants(v), tf2_s: v[9] }
    }

    pub fn constants(&self) -> [f64; 14] {
        let mut v = self.t1.constants();
        v[9] = self.tf2_s;
        v
    }

    pub fn validate(&self) -> Result<(), ControlError> {
        check(&Self::PARAMS, &self.constants())?;
        self.t1.validate_between().map_err(|e| if e.field == "TF" { ControlError { field: "TF1", ..e } } else { e })?;
        need(self.tf2_s > 0.0 || self.t1.kf_pu == 0.0, "TF2", || {
            format!("0 s with KF = {}: the rate feedback needs TF2 > 0 (or KF = 0 to bypass it)", self.t1.kf_pu)
        })
    }

    pub fn saturation(&self) -> Saturation {
        self.t1.saturation()
    }

    /// States [Vc, VR, Efd, xf1, xf2] and Vref at the initial point.
    pub fn init(&self, efd0: f64, vt0: f64) -> Result<([f64; 5], f64), ControlError> {
        let (s, vref) = self.t1.init(efd0, vt0)?;
        Ok(([s[0], s[1], s[2], s[3], 0.0], vref))
    }

    pub fn derivatives_with(&self, sat: Saturation, s: &[f64], vref: f64, vt: f64, vs: f64, d: &mut [f64]) {
        let p = &self.t1;
        let vc_now = if p.tr_s > 0.0 { s[0] } else { vt };
        // First lag: s KF/(1 + s TF1) Efd = KF/TF1 (Efd - xf1); the second
        // lags it: its state is the feedback.
        let vf1 = p.rate_feedback(s);
        let vf = s[4];
        p.derivatives_from(s, vt, vref - vc_now + vs - vf, (p.vrmin_pu, p.vrmax_pu), sat, d);
        d[4] = if self.tf2_s > 0.0 { (vf1 - vf) / self.tf2_s } else { 0.0 };
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// One of the public Nordic 44 case's IEEET2 records.
    fn n44() -> Ieeet2 {
        Ieeet2::from_constants(&[0.0, 729.0, 0.04, 5.32, -4.05, 1.0, 0.44, 0.0667, 2.0, 0.44, 6.5, 0.054, 8.0, 0.202])
    }

    #[test]
    fn starts_at_rest() {
        let e = n44();
        e.validate().unwrap();
        let (s, vref) = e.init(2.0, 1.02).unwrap();
        let mut d = [1.0; 5];
        e.derivatives_with(e.saturation(), &s, vref, 1.02, 0.0, &mut d);
        assert!(d.iter().all(|x| x.abs() < 1e-9), "{d:?}");
    }

    /// The feedback path alone: Efd stepped by 0.1 pu and held, the feedback signal is KF/(TF1 - TF2) (e^{-t/TF1} -
    /// e^{-t/TF2}) x 0.1 for TF1 != TF2, the impulse response of
    /// s KF/((1 + s TF1)(1 + s TF2)) to a step.
    #[test]
    fn rate_feedback_follows_its_transfer_function() {
        let e = n44();
        let (tf1, tf2, kf) = (e.t1.tf_s, e.tf2_s, e.t1.kf_pu);
        let (mut s, vref) = e.init(2.0, 1.02).unwrap();
        s[2] += 0.1; // Efd steps; hold it (and the rest) while the feedback runs.
        let dt = 1e-5;
        let mut d = [0.0; 5];
        let mut t = 0.0;
        while t < 0.5 - 1e-12 {
            let mid = {
                e.derivatives_with(e.saturation(), &s, vref, 1.02, 0.0, &mut d);
                let mut m = s;
                m[3] += 0.5 * dt * d[3];
                m[4] += 0.5 * dt * d[4];
                m
            };
            e.derivatives_with(e.saturation(), &mid, vref, 1.02, 0.0, &mut d);
            s[3] += dt * d[3];
            s[4] += dt * d[4];
            t += dt;
        }
        let want = kf / (tf1 - tf2) * ((-t / tf1).exp() - (-t / tf2).exp()) * 0.1;
        assert!((s[4] - want).abs() < 1e-9, "{} vs {want}", s[4]);
    }

    #[test]
    fn bad_data_is_named() {
        let mut e = n44();
        e.tf2_s = 0.0;
        assert_eq!(e.validate().unwrap_err().field, "TF2");
        let mut e = n44();
        e.t1.tf_s = 0.0;
        assert_eq!(e.validate().unwrap_err().field, "TF1");
    }
}
