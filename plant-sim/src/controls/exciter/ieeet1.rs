//! IEEET1, the PSS/E excitation system model: its data and equations (documented on the type).

use crate::controls::params::{Param, check, names};
use crate::controls::*;

/// PSS/E IEEET1, IEEE (1968) type 1 / DC1 excitation system: voltage
/// transducer 1/(1 + s TR), regulator KA/(1 + s TA) with non-windup limits
/// VRMIN..VRMAX, exciter 1/(KE + s TE) with saturation SE(Efd), rate
/// feedback s KF/(1 + s TF) subtracted at the regulator's input.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Ieeet1 {
    pub tr_s: f64,
    pub ka_pu: f64,
    pub ta_s: f64,
    pub vrmax_pu: f64,
    pub vrmin_pu: f64,
    pub ke_pu: f64,
    pub te_s: f64,
    pub kf_pu: f64,
    pub tf_s: f64,
    /// Saturation points: SE(E1) = SE1, SE(E2) = SE2 (SE multiplies Efd).
    pub e1_pu: f64,
    pub se1: f64,
    pub e2_pu: f64,
    pub se2: f64,
}

/// The DC exciters' shared constants (IEEET1, IEEET2, ESDC1A, ESDC2A,
/// EXDC2, IEEEX1 read them with their own additions).
pub(in crate::controls) mod dc {
    use crate::controls::params::{Param, Rule, p};
    pub const TR: Param = p("TR", "s", Rule::Bypass("the voltage transducer"), "voltage transducer time constant");
    pub const KA: Param = p("KA", "pu", Rule::Positive, "regulator gain");
    pub const TA: Param = p("TA", "s", Rule::Bypass("the regulator's lag"), "regulator time constant");
    pub const VRMAX: Param = p("VRMAX", "pu", Rule::Any, "regulator maximum (0: computed at the start, `dyr_zeros`)");
    pub const VRMIN: Param = p("VRMIN", "pu", Rule::Any, "regulator minimum");
    pub const KE: Param = p("KE", "pu", Rule::Any, "exciter field constant (0: computed at the start, `dyr_zeros`)");
    pub const TE: Param = p("TE", "s", Rule::Positive, "exciter time constant");
    pub const KF: Param = p("KF", "pu", Rule::NonNegative, "rate feedback gain");
    pub const SWITCH: Param = p("SWITCH", "", Rule::Any, "not used");
    pub const E1: Param = p("E1", "pu", Rule::NonNegative, "first saturation point's voltage (0: no saturation)");
    pub const SE1: Param = p("SE(E1)", "", Rule::NonNegative, "saturation factor at E1");
    pub const E2: Param = p("E2", "pu", Rule::NonNegative, "second saturation point's voltage (0: no saturation)");
    pub const SE2: Param = p("SE(E2)", "", Rule::NonNegative, "saturation factor at E2");
    pub const fn tf(name: &'static str) -> Param {
        p(name, "s", Rule::Bypass("the rate feedback (with KF = 0)"), "rate feedback time constant")
    }
}

impl Ieeet1 {
    pub const STATES: usize = 4;
    pub const PARAMS: [Param; 14] = [
        dc::TR,
        dc::KA,
        dc::TA,
        dc::VRMAX,
        dc::VRMIN,
        dc::KE,
        dc::TE,
        dc::KF,
        dc::tf("TF"),
        dc::SWITCH,
        dc::E1,
        dc::SE1,
        dc::E2,
        dc::SE2,
    ];
    pub const FIELDS: [&'static str; 14] = names(&Self::PARAMS);

    /// From IEEET1's DYR constants (TR KA TA VRMAX VRMIN KE TE KF TF SWITCH
    /// E1 SE(E1) E2 SE(E2); SWITCH, the 10th, is not used). IEEET2 shares
    /// the layout with TF2 in SWITCH's place.
    pub fn from_constants(v: &[f64]) -> Ieeet1 {
        Ieeet1 {
            tr_s: v[0],
            ka_pu: v[1],
            ta_s: v[2],
            vrmax_pu: v[3],
            vrmin_pu: v[4],
            ke_pu: v[5],
            te_s: v[6],
            kf_pu: v[7],
            tf_s: v[8],
            e1_pu: v[10],
            se1: v[11],
            e2_pu: v[12],
            se2: v[13],
        }
    }

    /// Its constants in [`Ieeet1::PARAMS`] order (SWITCH as 0).
    pub fn constants(&self) -> [f64; 14] {
        let p = self;
        [
            p.tr_s, p.ka_pu, p.ta_s, p.vrmax_pu, p.vrmin_pu, p.ke_pu, p.te_s, p.kf_pu, p.tf_s, 0.0, p.e1_pu, p.se1,
            p.e2_pu, p.se2,
        ]
    }

    pub fn validate(&self) -> Result<(), ControlError> {
        let p = self;
        check(&Self::PARAMS, &p.constants())?;
        self.validate_between()
    }

    /// The checks between constants (the DC family shares them).
    pub(in crate::controls) fn validate_between(&self) -> Result<(), ControlError> {
        let p = self;
        need(p.tf_s > 0.0 || p.kf_pu == 0.0, "TF", || {
            format!("0 s with KF = {}: the rate feedback needs TF > 0 (or KF = 0 to bypass it)", p.kf_pu)
        })?;
        // VRMAX = 0 is resolved at the start ([`DcZeros`]); any other must exceed VRMIN.
        need(p.vrmax_pu == 0.0 || p.vrmax_pu > p.vrmin_pu, "VRMAX", || {
            format!("VRMAX {} must exceed VRMIN {}", p.vrmax_pu, p.vrmin_pu)
        })?;
        quadratic_saturation(p.e1_pu, p.se1, p.e2_pu, p.se2)?;
        Ok(())
    }

    /// The exciter's saturation curve (none for data [`validate`](Self::validate) refuses).
    pub fn saturation(&self) -> Saturation {
        let (a, b) = quadratic_saturation(self.e1_pu, self.se1, self.e2_pu, self.se2).unwrap_or((0.0, 0.0));
        Saturation { a, b }
    }

    /// States [Vc, VR, Efd, xf] and Vref at the initial point.
    pub fn init(&self, efd0: f64, vt0: f64) -> Result<([f64; 4], f64), ControlError> {
        let vr0 = self.ke_pu * efd0 + self.saturation().voltage(efd0);
        need((self.vrmin_pu..=self.vrmax_pu).contains(&vr0), "VRMAX/VRMIN", || {
            format!(
                "the initial regulator output VR = {vr0:.4} pu (for Efd = {efd0:.4} pu) is outside VRMIN..VRMAX = {}..{}",
                self.vrmin_pu, self.vrmax_pu
            )
        })?;
        Ok(([vt0, vr0, efd0, efd0], vt0 + vr0 / self.ka_pu))
    }

    pub fn efd(s: &[f64]) -> f64 {
        s[2]
    }

    /// d/dt of [Vc, VR, Efd, xf] for terminal voltage `vt` and stabilizer signal `vs`.
    pub fn derivatives(&self, s: &[f64], vref: f64, vt: f64, vs: f64, d: &mut [f64]) {
        self.derivatives_with(self.saturation(), s, vref, vt, vs, d);
    }

    /// The same with the saturation curve computed once by the caller.
    pub fn derivatives_with(&self, sat: Saturation, s: &[f64], vref: f64, vt: f64, vs: f64, d: &mut [f64]) {
        // With TR = 0 the transducer is algebraic: Vc follows Vt (its state is kept equal).
        let vc_now = if self.tr_s > 0.0 { s[0] } else { vt };
        let vf = self.rate_feedback(s);
        self.derivatives_from(s, vt, vref - vc_now + vs - vf, (self.vrmin_pu, self.vrmax_pu), sat, d);
    }

    /// The same with the regulator's input `e` and limits given (ESDC1A
    /// puts a lead-lag in front of it, ESDC2A scales the limits by Vt).
    pub(in crate::controls) fn derivatives_from(
        &self,
        s: &[f64],
        vt: f64,
        e: f64,
        (lo, hi): (f64, f64),
        sat: Saturation,
        d: &mut [f64],
    ) {
        let (vc, efd, xf) = (s[0], s[2], s[3]);
        d[0] = if self.tr_s > 0.0 { (vt - vc) / self.tr_s } else { 0.0 };
        let vr = if self.ta_s > 0.0 {
            let vr = s[1];
            d[1] = non_windup(vr, (self.ka_pu * e - vr) / self.ta_s, lo, hi);
            vr
        } else {
            // Bypassed lag: VR is algebraic (its state is left as it was).
            d[1] = 0.0;
            self.ka_pu * e
        };
        d[2] = (vr.clamp(lo, hi) - self.ke_pu * efd - sat.voltage(efd)) / self.te_s;
        d[3] = if self.tf_s > 0.0 { (efd - xf) / self.tf_s } else { 0.0 };
    }

    /// The rate feedback KF s/(1 + s TF) of Efd from the states (0 when
    /// bypassed, KF = 0).
    pub(in crate::controls) fn rate_feedback(&self, s: &[f64]) -> f64 {
        if self.kf_pu > 0.0 { self.kf_pu / self.tf_s * (s[2] - s[3]) } else { 0.0 }
    }
}
