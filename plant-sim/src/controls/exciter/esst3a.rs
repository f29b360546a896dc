//! ESST3A, the PSS/E excitation system model: its data and equations (documented on the type).

use crate::controls::params::{Param, Rule, check, names, p};
use crate::controls::*;

/// PSS/E ESST3A, IEEE 421.5 type ST3A (compound source): Vc from
/// 1/(1 + s TR); Vref - Vc + Vs within VIMIN..VIMAX; lead-lag
/// (1 + s TC)/(1 + s TB); regulator KA/(1 + s TA) with non-windup limits
/// VRMIN..VRMAX (VR); inner loop KM/(1 + s TM) on VR - VG with non-windup
/// limits VMMIN..VMMAX (VM), VG = min(KG Efd, VGMAX); the power source
/// VE = |KP e^{j THETAP} V + j (KI + KP e^{j THETAP} XL) I|, IN = KC Ifd/VE,
/// VB = min(VE FEX(IN), VBMAX) with the rectifier regulation FEX of IEEE
/// 421.5; Efd = VB VM. No under-excitation limiter is modelled.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Esst3a {
    pub tr_s: f64,
    pub vimax_pu: f64,
    pub vimin_pu: f64,
    pub km_pu: f64,
    pub tc_s: f64,
    pub tb_s: f64,
    pub ka_pu: f64,
    pub ta_s: f64,
    pub vrmax_pu: f64,
    pub vrmin_pu: f64,
    pub kg_pu: f64,
    pub kp_pu: f64,
    pub ki_pu: f64,
    pub vbmax_pu: f64,
    pub kc_pu: f64,
    pub xl_pu: f64,
    pub vgmax_pu: f64,
    pub thetap_deg: f64,
    pub tm_s: f64,
    pub vmmax_pu: f64,
    pub vmmin_pu: f64,
}

impl Esst3a {
    pub const STATES: usize = 4;
    pub const PARAMS: [Param; 21] = [
        p("TR", "s", Rule::Bypass("the voltage transducer"), "voltage transducer time constant"),
        p("VIMAX", "pu", Rule::Any, "voltage error maximum"),
        p("VIMIN", "pu", Rule::Any, "voltage error minimum"),
        p("KM", "pu", Rule::Positive, "inner loop gain"),
        p("TC", "s", Rule::NonNegative, "lead-lag numerator time constant"),
        p("TB", "s", Rule::Bypass("the lead-lag (with TC = 0)"), "lead-lag denominator time constant"),
        p("KA", "pu", Rule::Positive, "regulator gain"),
        p("TA", "s", Rule::Bypass("the regulator's lag"), "regulator time constant"),
        p("VRMAX", "pu", Rule::Any, "regulator maximum"),
        p("VRMIN", "pu", Rule::Any, "regulator minimum"),
        p("KG", "pu", Rule::NonNegative, "inner loop feedback gain"),
        p("KP", "pu", Rule::Positive, "potential circuit gain"),
        CompoundSource::KI,
        CompoundSource::VBMAX,
        CompoundSource::KC,
        CompoundSource::XL,
        p("VGMAX", "pu", Rule::Any, "inner loop feedback maximum"),
        CompoundSource::THETAP,
        p("TM", "s", Rule::Positive, "inner loop time constant"),
        p("VMMAX", "pu", Rule::Any, "inner loop maximum"),
        p("VMMIN", "pu", Rule::Any, "inner loop minimum"),
    ];
    pub const FIELDS: [&'static str; 21] = names(&Self::PARAMS);

    pub fn from_constants(v: &[f64]) -> Esst3a {
        Esst3a {
            tr_s: v[0],
            vimax_pu: v[1],
            vimin_pu: v[2],
            km_pu: v[3],
            tc_s: v[4],
            tb_s: v[5],
            ka_pu: v[6],
            ta_s: v[7],
            vrmax_pu: v[8],
            vrmin_pu: v[9],
            kg_pu: v[10],
            kp_pu: v[11],
            ki_pu: v[12],
            vbmax_pu: v[13],
            kc_pu: v[14],
            xl_pu: v[15],
            vgmax_pu: v[16],
            thetap_deg: v[17],
            tm_s: v[18],
            vmmax_pu: v[19],
            vmmin_pu: v[20],
        }
    }

    pub fn constants(&self) -> [f64; 21] {
        let p = self;
        [
            p.tr_s,
            p.vimax_pu,
            p.vimin_pu,
            p.km_pu,
            p.tc_s,
            p.tb_s,
            p.ka_pu,
            p.ta_s,
            p.vrmax_pu,
            p.vrmin_pu,
            p.kg_pu,
            p.kp_pu,
            p.ki_pu,
            p.vbmax_pu,
            p.kc_pu,
            p.xl_pu,
            p.vgmax_pu,
            p.thetap_deg,
            p.tm_s,
            p.vmmax_pu,
            p.vmmin_pu,
        ]
    }

    pub fn validate(&self) -> Result<(), ControlError> {
        let p = self;
        check(&Self::PARAMS, &p.constants())?;
        need(p.tb_s > 0.0 || p.tc_s == 0.0, "TC", || "TC > 0 needs TB > 0 (the lead-lag would be improper)".into())?;
        need(p.vimax_pu > p.vimin_pu, "VIMAX", || format!("VIMAX {} must exceed VIMIN {}", p.vimax_pu, p.vimin_pu))?;
        need(p.vrmax_pu > p.vrmin_pu, "VRMAX", || format!("VRMAX {} must exceed VRMIN {}", p.vrmax_pu, p.vrmin_pu))?;
        need(p.vmmax_pu > p.vmmin_pu, "VMMAX", || format!("VMMAX {} must exceed VMMIN {}", p.vmmax_pu, p.vmmin_pu))
    }

    /// The power source's voltage VB at terminal `t`.
    pub fn vb(&self, t: &Terminal) -> f64 {
        let p = self;
        CompoundSource {
            kp_pu: p.kp_pu,
            thetap_deg: p.thetap_deg,
            ki_pu: p.ki_pu,
            xl_pu: p.xl_pu,
            kc_pu: p.kc_pu,
            vbmax_pu: p.vbmax_pu,
        }
        .vb(t)
    }

    pub(in crate::controls) fn vg(&self, efd: f64) -> f64 {
        (self.kg_pu * efd).min(self.vgmax_pu)
    }

    /// States [Vc, lead-lag, VR, VM] and Vref (without a stabilizer signal).
    pub fn init(&self, efd0: f64, t: &Terminal) -> Result<([f64; 4], f64), ControlError> {
        let vb0 = self.vb(t);
        need(vb0 > 0.0, "KP/KI/KC", || {
            format!(
                "the power source's initial voltage VB = {vb0:.4} pu is not positive: no field voltage can be supplied"
            )
        })?;
        let vm0 = efd0 / vb0;
        initial_within(vm0, (self.vmmin_pu, self.vmmax_pu), "VMMAX/VMMIN", "inner-loop output VM", "VMMIN..VMMAX")?;
        let vr0 = vm0 / self.km_pu + self.vg(efd0);
        initial_within(vr0, (self.vrmin_pu, self.vrmax_pu), "VRMAX/VRMIN", "regulator output VR", "VRMIN..VRMAX")?;
        let y0 = vr0 / self.ka_pu;
        initial_within(y0, (self.vimin_pu, self.vimax_pu), "VIMAX/VIMIN", "voltage error", "VIMIN..VIMAX")?;
        Ok(([t.vt, y0, vr0, vm0], t.vt + y0))
    }

    pub fn efd(&self, s: &[f64], t: &Terminal) -> f64 {
        self.vb(t) * s[3].clamp(self.vmmin_pu, self.vmmax_pu)
    }

    pub fn derivatives(&self, s: &[f64], vref: f64, t: &Terminal, vs: f64, d: &mut [f64]) {
        let (vc, dvc) = sensed(s[0], t.vt, self.tr_s);
        d[0] = dvc;
        let e = (vref - vc + vs).clamp(self.vimin_pu, self.vimax_pu);
        let y = lead_lag(s[1], e, self.tc_s, self.tb_s, &mut d[1]);
        if self.tb_s <= 0.0 {
            d[1] = 0.0;
        }
        let vr = if self.ta_s > 0.0 {
            d[2] = non_windup(s[2], (self.ka_pu * y - s[2]) / self.ta_s, self.vrmin_pu, self.vrmax_pu);
            s[2].clamp(self.vrmin_pu, self.vrmax_pu)
        } else {
            // Bypassed lag: VR is algebraic (its state is left as it was).
            d[2] = 0.0;
            (self.ka_pu * y).clamp(self.vrmin_pu, self.vrmax_pu)
        };
        let efd = self.efd(s, t);
        d[3] = non_windup(s[3], (self.km_pu * (vr - self.vg(efd)) - s[3]) / self.tm_s, self.vmmin_pu, self.vmmax_pu);
    }
}
