//! ESAC1A and EXAC1, the PSS/E AC rotating exciters with non-controlled
//! rectifiers: their data and equations (documented on the type).

use crate::controls::params::{Param, Rule, check, join, names, p};
use crate::controls::*;

/// PSS/E ESAC1A, IEEE 421.5-2005 type AC1A, and EXAC1 (IEEE 1981 type
/// AC1): Vc from 1/(1 + s TR); Vref - Vc + Vs - VF; lead-lag
/// (1 + s TC)/(1 + s TB); regulator KA/(1 + s TA) (VA) with non-windup
/// limits VAMIN..VAMAX; VR = VA within VRMIN..VRMAX; the exciter
/// VE = 1/(s TE) (VR - VFE), VE >= 0, VFE = KE VE + SE(VE) VE + KD Ifd;
/// the rate feedback VF = KF s/(1 + s TF) VFE; the rectifier IN = KC Ifd/VE,
/// Efd = VE FEX(IN). EXAC1 has one limit pair, VRMIN..VRMAX, on the
/// regulator (non-windup): it is this model with VA's limits equal to VR's.
/// The under- and over-excitation limiters' gates are not modelled.
///
/// The DYR field order is PSS/E's ([`Esac1a::PARAMS`], as PSS/E's model
/// library lists ESAC1A's CONs); ANDES 2.0.0 reads ESAC1A records in
/// another order (TR TB TC VAMAX VAMIN KA TA VRMAX VRMIN TE E1 SE1 E2 SE2
/// KC KD KE KF TF), so a file written for ANDES is misread here and the
/// other way round (docs/psse.md). EXAC1's order is the same in both.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Esac1a {
    pub tr_s: f64,
    pub tb_s: f64,
    pub tc_s: f64,
    pub ka_pu: f64,
    pub ta_s: f64,
    pub vamax_pu: f64,
    pub vamin_pu: f64,
    pub te_s: f64,
    pub kf_pu: f64,
    pub tf_s: f64,
    pub kc_pu: f64,
    pub kd_pu: f64,
    pub ke_pu: f64,
    pub e1_pu: f64,
    pub se1: f64,
    pub e2_pu: f64,
    pub se2: f64,
    pub vrmax_pu: f64,
    pub vrmin_pu: f64,
}

const TR: Param = p("TR", "s", Rule::Bypass("the voltage transducer"), "voltage transducer time constant");
const TB: Param = p("TB", "s", Rule::Bypass("the lead-lag (with TC = 0)"), "lead-lag denominator time constant");
const TC: Param = p("TC", "s", Rule::NonNegative, "lead-lag numerator time constant");
const KA: Param = p("KA", "pu", Rule::Positive, "regulator gain");
const TA: Param = p("TA", "s", Rule::Bypass("the regulator's lag"), "regulator time constant");
const TE: Param = p("TE", "s", Rule::Positive, "exciter time constant");
const KF: Param = p("KF", "pu", Rule::NonNegative, "rate feedback gain");
const TF: Param = p("TF", "s", Rule::Bypass("the rate feedback (with KF = 0)"), "rate feedback time constant");
const KC: Param = p("KC", "pu", Rule::NonNegative, "rectifier loading factor (commutating reactance)");
const KD: Param = p("KD", "pu", Rule::NonNegative, "demagnetizing factor");
const KE: Param = p("KE", "pu", Rule::Any, "exciter field constant");
const E1: Param = p("E1", "pu", Rule::NonNegative, "first saturation point's voltage (0: no saturation)");
const SE1: Param = p("SE(E1)", "", Rule::NonNegative, "saturation factor at E1");
const E2: Param = p("E2", "pu", Rule::NonNegative, "second saturation point's voltage (0: no saturation)");
const SE2: Param = p("SE(E2)", "", Rule::NonNegative, "saturation factor at E2");
/// The two records' shared runs: the transducer and regulator, then the
/// exciter, its rate feedback, rectifier and saturation.
const REGULATOR: [Param; 5] = [TR, TB, TC, KA, TA];
const EXCITER: [Param; 10] = [TE, KF, TF, KC, KD, KE, E1, SE1, E2, SE2];

impl Esac1a {
    /// [Vc, lead-lag, VA, VE, rate feedback].
    pub const STATES: usize = 5;
    pub const PARAMS: [Param; 19] = join(
        &join::<Param, 5, 2, 7>(
            &REGULATOR,
            &[
                p("VAMAX", "pu", Rule::Any, "regulator output maximum"),
                p("VAMIN", "pu", Rule::Any, "regulator output minimum"),
            ],
        ),
        &join::<Param, 10, 2, 12>(
            &EXCITER,
            &[
                p("VRMAX", "pu", Rule::Any, "exciter field input maximum"),
                p("VRMIN", "pu", Rule::Any, "exciter field input minimum"),
            ],
        ),
    );
    pub const FIELDS: [&'static str; 19] = names(&Self::PARAMS);
    /// EXAC1's constants: no VAMAX/VAMIN, its VRMAX/VRMIN after TA.
    pub const EXAC1_PARAMS: [Param; 17] = join(
        &join::<Param, 5, 2, 7>(
            &REGULATOR,
            &[
                p("VRMAX", "pu", Rule::Any, "regulator output maximum"),
                p("VRMIN", "pu", Rule::Any, "regulator output minimum"),
            ],
        ),
        &EXCITER,
    );
    pub const EXAC1_FIELDS: [&'static str; 17] = names(&Self::EXAC1_PARAMS);

    /// From ESAC1A's DYR constants, in [`Esac1a::PARAMS`] order.
    pub fn from_constants(v: &[f64]) -> Esac1a {
        Esac1a {
            tr_s: v[0],
            tb_s: v[1],
            tc_s: v[2],
            ka_pu: v[3],
            ta_s: v[4],
            vamax_pu: v[5],
            vamin_pu: v[6],
            te_s: v[7],
            kf_pu: v[8],
            tf_s: v[9],
            kc_pu: v[10],
            kd_pu: v[11],
            ke_pu: v[12],
            e1_pu: v[13],
            se1: v[14],
            e2_pu: v[15],
            se2: v[16],
            vrmax_pu: v[17],
            vrmin_pu: v[18],
        }
    }

    /// From EXAC1's DYR constants, in [`Esac1a::EXAC1_PARAMS`] order.
    pub fn from_exac1_constants(v: &[f64]) -> Esac1a {
        let mut w = v[..5].to_vec();
        w.extend_from_slice(&v[5..7]);
        w.extend_from_slice(&v[7..17]);
        w.extend_from_slice(&v[5..7]);
        Esac1a::from_constants(&w)
    }

    pub fn constants(&self) -> [f64; 19] {
        let p = self;
        [
            p.tr_s, p.tb_s, p.tc_s, p.ka_pu, p.ta_s, p.vamax_pu, p.vamin_pu, p.te_s, p.kf_pu, p.tf_s, p.kc_pu, p.kd_pu,
            p.ke_pu, p.e1_pu, p.se1, p.e2_pu, p.se2, p.vrmax_pu, p.vrmin_pu,
        ]
    }

    pub fn validate(&self) -> Result<(), ControlError> {
        let p = self;
        check(&Self::PARAMS, &p.constants())?;
        need(p.tb_s > 0.0 || p.tc_s == 0.0, "TC", || "TC > 0 needs TB > 0 (the lead-lag would be improper)".into())?;
        need(p.tf_s > 0.0 || p.kf_pu == 0.0, "TF", || {
            format!("0 s with KF = {}: the rate feedback needs TF > 0 (or KF = 0 to bypass it)", p.kf_pu)
        })?;
        need(p.vamax_pu > p.vamin_pu, "VAMAX", || format!("VAMAX {} must exceed VAMIN {}", p.vamax_pu, p.vamin_pu))?;
        need(p.vrmax_pu > p.vrmin_pu, "VRMAX", || format!("VRMAX {} must exceed VRMIN {}", p.vrmax_pu, p.vrmin_pu))?;
        quadratic_saturation(p.e1_pu, p.se1, p.e2_pu, p.se2)?;
        Ok(())
    }

    /// The exciter's saturation curve on VE.
    pub fn saturation(&self) -> Saturation {
        let (a, b) = quadratic_saturation(self.e1_pu, self.se1, self.e2_pu, self.se2).unwrap_or((0.0, 0.0));
        Saturation { a, b }
    }

    fn vfe(&self, sat: Saturation, ve: f64, xad_ifd: f64) -> f64 {
        self.ke_pu * ve + sat.voltage(ve) + self.kd_pu * xad_ifd
    }

    /// States and Vref (without a stabilizer signal) for field voltage
    /// `efd0` at terminal `t` (its field current Xad Ifd).
    pub fn init(&self, efd0: f64, t: &Terminal) -> Result<([f64; 5], f64), ControlError> {
        let ve0 = inverse_fex(efd0, self.kc_pu * t.xad_ifd).ok_or_else(|| ControlError {
            field: "KC",
            reason: format!(
                "the rectifier cannot deliver the initial field voltage {efd0:.4} pu at field current {:.4} pu",
                t.xad_ifd
            ),
        })?;
        let vfe0 = self.vfe(self.saturation(), ve0, t.xad_ifd);
        initial_within(vfe0, (self.vrmin_pu, self.vrmax_pu), "VRMAX/VRMIN", "exciter field input VR", "VRMIN..VRMAX")?;
        initial_within(vfe0, (self.vamin_pu, self.vamax_pu), "VAMAX/VAMIN", "regulator output VA", "VAMIN..VAMAX")?;
        let y0 = vfe0 / self.ka_pu;
        Ok(([t.vt, y0, vfe0, ve0, vfe0], t.vt + y0))
    }

    /// The regulator's input after the lead-lag, and VA.
    fn regulator(&self, s: &[f64], vref: f64, t: &Terminal, vs: f64, sat: Saturation, d: &mut [f64; 3]) -> f64 {
        let (vc, dvc) = sensed(s[0], t.vt, self.tr_s);
        d[0] = dvc;
        let vfe = self.vfe(sat, s[3], t.xad_ifd);
        let vf = if self.kf_pu > 0.0 { self.kf_pu / self.tf_s * (vfe - s[4]) } else { 0.0 };
        let y = lead_lag(s[1], vref - vc + vs - vf, self.tc_s, self.tb_s, &mut d[1]);
        if self.tb_s <= 0.0 {
            d[1] = 0.0;
        }
        if self.ta_s > 0.0 {
            d[2] = non_windup(s[2], (self.ka_pu * y - s[2]) / self.ta_s, self.vamin_pu, self.vamax_pu);
            s[2].clamp(self.vamin_pu, self.vamax_pu)
        } else {
            d[2] = 0.0;
            (self.ka_pu * y).clamp(self.vamin_pu, self.vamax_pu)
        }
    }

    pub fn efd(&self, s: &[f64], t: &Terminal) -> f64 {
        let ve = s[3].max(0.0);
        if ve <= 0.0 {
            return 0.0;
        }
        ve * fex(self.kc_pu * t.xad_ifd / ve)
    }

    pub fn derivatives(&self, sat: Saturation, s: &[f64], vref: f64, t: &Terminal, vs: f64, d: &mut [f64]) {
        let mut r = [0.0; 3];
        let va = self.regulator(s, vref, t, vs, sat, &mut r);
        d[..3].copy_from_slice(&r);
        let vr = va.clamp(self.vrmin_pu, self.vrmax_pu);
        let vfe = self.vfe(sat, s[3], t.xad_ifd);
        // VE >= 0: the rectifier cannot reverse the exciter's output.
        d[3] = non_windup(s[3], (vr - vfe) / self.te_s, 0.0, f64::INFINITY);
        d[4] = if self.tf_s > 0.0 { (vfe - s[4]) / self.tf_s } else { 0.0 };
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// IEEE 421.5-2005's sample AC1A data (its lower saturation point is
    /// at 3.14 pu, a voltage, not pi).
    const AC1A_E2: f64 = 314.0 / 100.0;
    const AC1A: Esac1a = Esac1a {
        tr_s: 0.0,
        tb_s: 0.0,
        tc_s: 0.0,
        ka_pu: 400.0,
        ta_s: 0.02,
        vamax_pu: 14.5,
        vamin_pu: -14.5,
        te_s: 0.8,
        kf_pu: 0.03,
        tf_s: 1.0,
        kc_pu: 0.2,
        kd_pu: 0.38,
        ke_pu: 1.0,
        e1_pu: 4.18,
        se1: 0.1,
        e2_pu: AC1A_E2,
        se2: 0.03,
        vrmax_pu: 6.03,
        vrmin_pu: -5.43,
    };

    fn terminal() -> Terminal {
        Terminal::at(1.0, 1.8)
    }

    #[test]
    fn inverse_fex_inverts_the_rectifier_in_every_region() {
        for (efd, i) in [(1.8, 0.36), (0.5, 0.6), (0.1, 0.5), (2.0, 0.0)] {
            let ve = inverse_fex(efd, i).unwrap();
            assert!((ve * fex(i / ve) - efd).abs() < 1e-12, "{efd} {i}: VE {ve}");
        }
    }

    #[test]
    fn starts_at_rest() {
        // The sample's saturation points are given high point first; put
        // them in order for the quadratic curve.
        let e = Esac1a { e1_pu: AC1A_E2, se1: 0.03, e2_pu: 4.18, se2: 0.1, tr_s: 0.02, tb_s: 1.0, tc_s: 0.5, ..AC1A };
        e.validate().unwrap();
        let t = terminal();
        let (s, vref) = e.init(1.8, &t).unwrap();
        let mut d = [1.0; 5];
        e.derivatives(e.saturation(), &s, vref, &t, 0.0, &mut d);
        assert!(d.iter().all(|x| x.abs() < 1e-12), "{d:?}");
        assert!((e.efd(&s, &t) - 1.8).abs() < 1e-12);
    }

    /// The exciter alone (KA large, TA = 0, no feedback, no saturation,
    /// KD = KC = 0, KE = 1): VR held at a step above VFE0 makes VE rise as
    /// 1 - e^{-t/TE} towards VR/KE: VE(t) = VE0 + (VR - VR0)(1 - e^{-t/TE}).
    #[test]
    fn exciter_step_follows_its_transfer_function() {
        let e = Esac1a {
            kf_pu: 0.0,
            ta_s: 0.0,
            kc_pu: 0.0,
            kd_pu: 0.0,
            e1_pu: 0.0,
            e2_pu: 0.0,
            vamax_pu: 3.0,
            vamin_pu: -3.0,
            vrmax_pu: 2.0,
            ..AC1A
        };
        let t = terminal();
        let (mut s, vref) = e.init(1.8, &t).unwrap();
        // A large error: VA is held at VAMAX 3, VR at VRMAX 2.
        let (dt, mut tt) = (1e-4, 0.0);
        let mut d = [0.0; 5];
        let mut worst = 0.0_f64;
        while tt < 2.0 {
            let mut mid = s;
            e.derivatives(e.saturation(), &s, vref + 1.0, &t, 0.0, &mut d);
            mid.iter_mut().zip(&d).for_each(|(x, dx)| *x += 0.5 * dt * dx);
            e.derivatives(e.saturation(), &mid, vref + 1.0, &t, 0.0, &mut d);
            s.iter_mut().zip(&d).for_each(|(x, dx)| *x += dt * dx);
            tt += dt;
            let want = 1.8 + (2.0 - 1.8) * (1.0 - (-tt / e.te_s).exp());
            worst = worst.max((s[3] - want).abs());
        }
        assert!(worst < 1e-8, "{worst}");
    }

    #[test]
    fn exac1_reads_its_shorter_record_and_bad_data_is_named() {
        // EXAC1: TR TB TC KA TA VRMAX VRMIN TE KF TF KC KD KE E1 SE1 E2 SE2.
        let v = [0.0, 0.0, 0.0, 400.0, 0.02, 6.03, -5.43, 0.8, 0.03, 1.0, 0.2, 0.38, 1.0, 0.0, 0.0, 0.0, 0.0];
        let e = Esac1a::from_exac1_constants(&v);
        assert_eq!((e.vamax_pu, e.vamin_pu, e.vrmax_pu, e.vrmin_pu), (6.03, -5.43, 6.03, -5.43));
        assert_eq!((e.te_s, e.ke_pu), (0.8, 1.0));
        assert_eq!(Esac1a::from_constants(&AC1A.constants()), AC1A);
        assert_eq!(Esac1a { te_s: 0.0, ..AC1A }.validate().unwrap_err().field, "TE");
        assert_eq!(Esac1a { tf_s: 0.0, ..AC1A }.validate().unwrap_err().field, "TF");
        assert!(Esac1a { tf_s: 0.0, kf_pu: 0.0, e1_pu: 0.0, ..AC1A }.validate().is_ok(), "TF = 0 with KF = 0 bypasses");
        assert_eq!(Esac1a { ka_pu: 0.0, ..AC1A }.validate().unwrap_err().field, "KA");
    }
}
