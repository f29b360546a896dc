//! ESST4B, the PSS/E excitation system model: its data and equations (documented on the type).

use crate::controls::params::{Param, Rule, check, names, p};
use crate::controls::*;

/// PSS/E ESST4B, IEEE 421.5 type ST4B (potential- or compound-source
/// rectifier, proportional-integral regulators): Vc from 1/(1 + s TR);
/// the outer regulator KPR + KIR/s on Vref - Vc + Vs, its output VR held
/// within VRMIN..VRMAX (its integrator stops at a limit: non-windup); the
/// lag 1/(1 + s TA) gives VA; the inner regulator KPM + KIM/s on VA - VG,
/// VG = KG Efd, its output VM within VMMIN..VMMAX; the power source
/// VE = |KP e^{j THETAP} V + j (KI + KP e^{j THETAP} XL) I|, IN = KC Ifd/VE,
/// VB = min(VE FEX(IN), VBMAX); Efd = VB VM.
///
/// VG = KG Efd with KPM > 0 makes Efd depend on itself at an instant; the
/// loop is linear between VM's limits and is solved in closed form:
/// VM = (KPM VA + x) / (1 + VB KPM KG), x the inner integrator, then
/// clamped. PSS/E's ESST4B has no VGMAX (IEEE 421.5-2005's ST4B has; ANDES
/// gives it 20 pu, which these data do not reach). No under- or
/// over-excitation limiter is modelled (the ST4B's LV gate input).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Esst4b {
    pub tr_s: f64,
    pub kpr_pu: f64,
    pub kir_pu: f64,
    pub vrmax_pu: f64,
    pub vrmin_pu: f64,
    pub ta_s: f64,
    pub kpm_pu: f64,
    pub kim_pu: f64,
    pub vmmax_pu: f64,
    pub vmmin_pu: f64,
    pub kg_pu: f64,
    pub kp_pu: f64,
    pub ki_pu: f64,
    pub vbmax_pu: f64,
    pub kc_pu: f64,
    pub xl_pu: f64,
    pub thetap_deg: f64,
}

impl Esst4b {
    /// [Vc, outer integrator, VA, inner integrator].
    pub const STATES: usize = 4;
    pub const PARAMS: [Param; 17] = [
        p("TR", "s", Rule::Bypass("the voltage transducer"), "voltage transducer time constant"),
        p("KPR", "pu", Rule::NonNegative, "outer regulator proportional gain"),
        p("KIR", "pu", Rule::NonNegative, "outer regulator integral gain (0: proportional only)"),
        p("VRMAX", "pu", Rule::Any, "outer regulator output maximum"),
        p("VRMIN", "pu", Rule::Any, "outer regulator output minimum"),
        p("TA", "s", Rule::Bypass("the regulator's lag"), "regulator lag time constant"),
        p("KPM", "pu", Rule::NonNegative, "inner regulator proportional gain"),
        p("KIM", "pu", Rule::NonNegative, "inner regulator integral gain (0: proportional only)"),
        p("VMMAX", "pu", Rule::Any, "inner regulator output maximum"),
        p("VMMIN", "pu", Rule::Any, "inner regulator output minimum"),
        p("KG", "pu", Rule::NonNegative, "field voltage feedback gain"),
        p("KP", "pu", Rule::NonNegative, "potential circuit gain"),
        CompoundSource::KI,
        CompoundSource::VBMAX,
        CompoundSource::KC,
        CompoundSource::XL,
        CompoundSource::THETAP,
    ];
    pub const FIELDS: [&'static str; 17] = names(&Self::PARAMS);

    pub fn from_constants(v: &[f64]) -> Esst4b {
        Esst4b {
            tr_s: v[0],
            kpr_pu: v[1],
            kir_pu: v[2],
            vrmax_pu: v[3],
            vrmin_pu: v[4],
            ta_s: v[5],
            kpm_pu: v[6],
            kim_pu: v[7],
            vmmax_pu: v[8],
            vmmin_pu: v[9],
            kg_pu: v[10],
            kp_pu: v[11],
            ki_pu: v[12],
            vbmax_pu: v[13],
            kc_pu: v[14],
            xl_pu: v[15],
            thetap_deg: v[16],
        }
    }

    pub fn constants(&self) -> [f64; 17] {
        let p = self;
        [
            p.tr_s,
            p.kpr_pu,
            p.kir_pu,
            p.vrmax_pu,
            p.vrmin_pu,
            p.ta_s,
            p.kpm_pu,
            p.kim_pu,
            p.vmmax_pu,
            p.vmmin_pu,
            p.kg_pu,
            p.kp_pu,
            p.ki_pu,
            p.vbmax_pu,
            p.kc_pu,
            p.xl_pu,
            p.thetap_deg,
        ]
    }

    pub fn validate(&self) -> Result<(), ControlError> {
        let p = self;
        check(&Self::PARAMS, &p.constants())?;
        need(p.kpr_pu > 0.0 || p.kir_pu > 0.0, "KPR, KIR", || {
            "one of the outer regulator's gains must be positive".into()
        })?;
        need(p.kpm_pu > 0.0 || p.kim_pu > 0.0, "KPM, KIM", || {
            "one of the inner regulator's gains must be positive".into()
        })?;
        need(p.kp_pu > 0.0 || p.ki_pu > 0.0, "KP, KI", || "the power source needs KP > 0 or KI > 0".into())?;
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

    /// States and Vref (without a stabilizer signal) for field voltage `efd0`
    /// at terminal `t`.
    pub fn init(&self, efd0: f64, t: &Terminal) -> Result<([f64; 4], f64), ControlError> {
        let vb0 = self.vb(t);
        need(vb0 > 0.0, "KP/KI/KC", || {
            format!(
                "the power source's initial voltage VB = {vb0:.4} pu is not positive: no field voltage can be supplied"
            )
        })?;
        let vm0 = efd0 / vb0;
        initial_within(
            vm0,
            (self.vmmin_pu, self.vmmax_pu),
            "VMMAX/VMMIN",
            "inner regulator output VM",
            "VMMIN..VMMAX",
        )?;
        // The inner regulator's input is zero at rest when it integrates;
        // otherwise its proportional part alone carries VM.
        let vg0 = self.kg_pu * efd0;
        let (x_inner, va0) = if self.kim_pu > 0.0 { (vm0, vg0) } else { (0.0, vg0 + vm0 / self.kpm_pu) };
        initial_within(
            va0,
            (self.vrmin_pu, self.vrmax_pu),
            "VRMAX/VRMIN",
            "outer regulator output VR",
            "VRMIN..VRMAX",
        )?;
        let (x_outer, e0) = if self.kir_pu > 0.0 { (va0, 0.0) } else { (0.0, va0 / self.kpr_pu) };
        Ok(([t.vt, x_outer, va0, x_inner], t.vt + e0))
    }

    /// The outer regulator's output VR (limited) and its unlimited value.
    fn outer(&self, s: &[f64], vref: f64, t: &Terminal, vs: f64) -> (f64, f64) {
        let vc = if self.tr_s > 0.0 { s[0] } else { t.vt };
        let e = vref - vc + vs;
        let y = self.kpr_pu * e + s[1];
        (y.clamp(self.vrmin_pu, self.vrmax_pu), e)
    }

    /// VA: the lag's state, or VR itself when TA = 0.
    fn va(&self, s: &[f64], vref: f64, t: &Terminal, vs: f64) -> f64 {
        if self.ta_s > 0.0 { s[2] } else { self.outer(s, vref, t, vs).0 }
    }

    /// VM (limited) and its input VA - VG at VB, solving VG = KG Efd.
    fn inner(&self, s: &[f64], va: f64, vb: f64) -> (f64, f64) {
        let vm_free = (self.kpm_pu * va + s[3]) / (1.0 + vb * self.kpm_pu * self.kg_pu);
        let vm = vm_free.clamp(self.vmmin_pu, self.vmmax_pu);
        (vm, va - self.kg_pu * vb * vm)
    }

    pub fn efd(&self, s: &[f64], vref: f64, t: &Terminal, vs: f64) -> f64 {
        let vb = self.vb(t);
        vb * self.inner(s, self.va(s, vref, t, vs), vb).0
    }

    pub fn derivatives(&self, s: &[f64], vref: f64, t: &Terminal, vs: f64, d: &mut [f64]) {
        let (_, dvc) = sensed(s[0], t.vt, self.tr_s);
        d[0] = dvc;
        let (vr, e) = self.outer(s, vref, t, vs);
        // The integrator stops while the output is held at a limit it pushes against.
        let y = self.kpr_pu * e + s[1];
        d[1] = pi_non_windup(y, self.kir_pu * e, self.vrmin_pu, self.vrmax_pu);
        d[2] = if self.ta_s > 0.0 { (vr - s[2]) / self.ta_s } else { 0.0 };
        let vb = self.vb(t);
        let va = self.va(s, vref, t, vs);
        let (_, u) = self.inner(s, va, vb);
        let y = self.kpm_pu * u + s[3];
        d[3] = pi_non_windup(y, self.kim_pu * u, self.vmmin_pu, self.vmmax_pu);
    }
}

/// A PI regulator's integrator derivative `dx` with its output `y` held
/// within `lo..hi`: zero while `y` is at a limit and `dx` pushes beyond it.
fn pi_non_windup(y: f64, dx: f64, lo: f64, hi: f64) -> f64 {
    if (y >= hi && dx > 0.0) || (y <= lo && dx < 0.0) { 0.0 } else { dx }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// IEEE 421.5-2005's sample ST4B data (as PSS/E's ESST4B record lists
    /// them): a potential source, KP = 9.3, THETAP = 0.
    const ST4B: Esst4b = Esst4b {
        tr_s: 0.0,
        kpr_pu: 10.75,
        kir_pu: 10.75,
        vrmax_pu: 1.0,
        vrmin_pu: -0.87,
        ta_s: 0.02,
        kpm_pu: 1.0,
        kim_pu: 0.0,
        vmmax_pu: 99.0,
        vmmin_pu: -99.0,
        kg_pu: 0.0,
        kp_pu: 9.3,
        ki_pu: 0.0,
        vbmax_pu: 11.63,
        kc_pu: 0.113,
        xl_pu: 0.124,
        thetap_deg: 0.0,
    };

    fn terminal() -> Terminal {
        Terminal { vt: 1.0, v: (1.0, 0.0), i: (0.8, -0.3), xad_ifd: 1.8 }
    }

    #[test]
    fn starts_at_rest_and_gives_its_initial_field_voltage() {
        for e in [ST4B, Esst4b { kim_pu: 2.0, kg_pu: 0.1, tr_s: 0.02, ..ST4B }, Esst4b { kir_pu: 0.0, ..ST4B }] {
            e.validate().unwrap();
            let t = terminal();
            let (s, vref) = e.init(1.8, &t).unwrap();
            let mut d = [1.0; 4];
            e.derivatives(&s, vref, &t, 0.0, &mut d);
            assert!(d.iter().all(|x| x.abs() < 1e-12), "{e:?}: {d:?}");
            assert!((e.efd(&s, vref, &t, 0.0) - 1.8).abs() < 1e-12);
        }
    }

    /// The outer PI alone (TA = 0, KIM = 0, KPM = 1, KG = 0, VB fixed):
    /// a step h in the voltage error gives VR = KPR h + KIR h t until the
    /// limit, so Efd = VB (VR0 + KPR h + KIR h t), checked while unlimited.
    #[test]
    fn step_response_follows_the_pi_transfer_function() {
        let e = Esst4b { ta_s: 0.0, vrmax_pu: 50.0, ..ST4B };
        let t = terminal();
        let (mut s, vref) = e.init(1.8, &t).unwrap();
        let vb = e.vb(&t);
        let (h, dt) = (0.001, 1e-4);
        let vr0 = 1.8 / vb;
        let mut d = [0.0; 4];
        let mut worst = 0.0_f64;
        for k in 1..=5000 {
            e.derivatives(&s, vref + h, &t, 0.0, &mut d);
            s.iter_mut().zip(&d).for_each(|(x, dx)| *x += dt * dx);
            let want = vb * (vr0 + e.kpr_pu * h + e.kir_pu * h * k as f64 * dt);
            worst = worst.max((e.efd(&s, vref + h, &t, 0.0) - want).abs());
        }
        assert!(worst < 1e-10, "{worst}");
    }

    #[test]
    fn limits_hold_and_bad_data_is_named() {
        let t = terminal();
        let (s, vref) = ST4B.init(1.8, &t).unwrap();
        // A large error drives VR to VRMAX: with TA = 0 Efd = VB VRMAX at once.
        let e = Esst4b { ta_s: 0.0, ..ST4B };
        let efd = e.efd(&s, vref + 10.0, &t, 0.0);
        assert!((efd - e.vb(&t) * ST4B.vrmax_pu).abs() < 1e-12, "{efd}");
        // The integrator does not wind up at the limit.
        let mut d = [0.0; 4];
        e.derivatives(&s, vref + 10.0, &t, 0.0, &mut d);
        assert_eq!(d[1], 0.0);
        assert_eq!(Esst4b { ta_s: -1.0, ..ST4B }.validate().unwrap_err().field, "TA");
        assert_eq!(Esst4b { kpr_pu: 0.0, kir_pu: 0.0, ..ST4B }.validate().unwrap_err().field, "KPR, KIR");
        assert_eq!(Esst4b { vbmax_pu: 0.0, ..ST4B }.validate().unwrap_err().field, "VBMAX");
        // An initial point beyond VRMAX is refused by name.
        assert_eq!(Esst4b { vrmax_pu: 0.1, ..ST4B }.init(1.8, &t).unwrap_err().field, "VRMAX/VRMIN");
    }
}
