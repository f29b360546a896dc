//! Machine controls: excitation systems (field voltage Efd from the
//! terminal voltage) and turbine-governors (mechanical power Pm from the
//! speed), as PSS/E defines them (docs/models.md, "Controls").
//!
//! Each model is a few states appended to the plant's state vector after
//! the machines' own. It is initialised from the power-flow point (Efd0,
//! Vt0, Pm0), so a flat run stays flat: its reference (Vref, Pref) is
//! whatever makes every derivative zero there.

mod ieeet2;
mod ieesgo;
mod stab2a;
pub use ieeet2::Ieeet2;
pub use ieesgo::Ieesgo;
pub use stab2a::Stab2a;

/// Which generator (index into `case.generator`) a control belongs to.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Controls {
    pub exciters: Vec<(usize, Exciter)>,
    pub governors: Vec<(usize, Governor)>,
    pub stabilizers: Vec<(usize, Stabilizer)>,
}

impl Controls {
    pub fn is_empty(&self) -> bool {
        self.exciters.is_empty() && self.governors.is_empty() && self.stabilizers.is_empty()
    }
}

/// An excitation system.
#[derive(Debug, Clone, PartialEq)]
pub enum Exciter {
    Ieeet1(Ieeet1),
    Esdc1a(Esdc1a),
    /// PSS/E EXDC2 (IEEE 1979 type DC2): the same blocks and data as
    /// ESDC2A, regulator limits times Vt (`limits_times_vt` is set).
    Exdc2(Esdc1a),
    /// PSS/E IEEEX1 (IEEE 1979 type 1, DC1): ESDC1A's blocks and data,
    /// constant regulator limits (ANDES 2.0.0 multiplies them by Vt; a
    /// difference of definitions, docs/psse.md).
    Ieeex1(Esdc1a),
    Sexs(Sexs),
    Scrx(Scrx),
    Exst1(Exst1),
    Esst1a(Esst1a),
    Esst3a(Esst3a),
    Ieeet2(Ieeet2),
}

/// What an exciter sees of its machine at one evaluation: the terminal
/// voltage's magnitude, the terminal voltage and current phasors (in any
/// one frame, the current on the machine's base: only ESST3A uses them,
/// through |KP V + j (KI + KP XL) I|) and the field current Xad Ifd (pu).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Terminal {
    pub vt: f64,
    pub v: (f64, f64),
    pub i: (f64, f64),
    pub xad_ifd: f64,
}

impl Terminal {
    /// A terminal with voltage `vt` (on the real axis), no current, and
    /// field current `xad_ifd`.
    pub fn at(vt: f64, xad_ifd: f64) -> Terminal {
        Terminal { vt, v: (vt, 0.0), i: (0.0, 0.0), xad_ifd }
    }
}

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

/// IEEE 421.5's rectifier regulation characteristic FEX(IN).
pub fn fex(i_n: f64) -> f64 {
    if i_n <= 0.0 {
        1.0
    } else if i_n <= 0.433 {
        1.0 - 0.577 * i_n
    } else if i_n <= 0.75 {
        (0.75 - i_n * i_n).sqrt()
    } else if i_n <= 1.0 {
        1.732 * (1.0 - i_n)
    } else {
        0.0
    }
}

/// The sensing lag's output (Vt itself when TR = 0) and derivative.
fn sensed(s0: f64, vt: f64, tr: f64) -> (f64, f64) {
    if tr > 0.0 { (s0, (vt - s0) / tr) } else { (vt, 0.0) }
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

    fn limits(&self, t: &Terminal) -> (f64, f64) {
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

impl Esst1a {
    pub const STATES: usize = 5;

    pub fn validate(&self) -> Result<(), ControlError> {
        let p = self;
        finite(&[
            ("TR", p.tr_s),
            ("VIMAX", p.vimax_pu),
            ("VIMIN", p.vimin_pu),
            ("TC", p.tc_s),
            ("TB", p.tb_s),
            ("TC1", p.tc1_s),
            ("TB1", p.tb1_s),
            ("KA", p.ka_pu),
            ("TA", p.ta_s),
            ("VAMAX", p.vamax_pu),
            ("VAMIN", p.vamin_pu),
            ("VRMAX", p.vrmax_pu),
            ("VRMIN", p.vrmin_pu),
            ("KC", p.kc_pu),
            ("KF", p.kf_pu),
            ("TF", p.tf_s),
            ("KLR", p.klr_pu),
            ("ILR", p.ilr_pu),
        ])?;
        for (f, t) in [("TR", p.tr_s), ("TC", p.tc_s), ("TB", p.tb_s), ("TC1", p.tc1_s), ("TB1", p.tb1_s)] {
            need(t >= 0.0, f, || format!("{t} s must not be negative"))?;
        }
        need(p.tb_s > 0.0 || p.tc_s == 0.0, "TC", || "TC > 0 needs TB > 0 (the lead-lag would be improper)".into())?;
        need(p.tb1_s > 0.0 || p.tc1_s == 0.0, "TC1", || {
            "TC1 > 0 needs TB1 > 0 (the lead-lag would be improper)".into()
        })?;
        need(p.ka_pu > 0.0, "KA", || format!("{} must be positive", p.ka_pu))?;
        need(p.ta_s > 0.0, "TA", || format!("{} s must be positive", p.ta_s))?;
        need(p.tf_s > 0.0, "TF", || format!("{} s must be positive", p.tf_s))?;
        for (f, k) in [("KF", p.kf_pu), ("KC", p.kc_pu), ("KLR", p.klr_pu)] {
            need(k >= 0.0, f, || format!("{k} must not be negative"))?;
        }
        need(p.vimax_pu > p.vimin_pu, "VIMAX", || format!("VIMAX {} must exceed VIMIN {}", p.vimax_pu, p.vimin_pu))?;
        need(p.vamax_pu > p.vamin_pu, "VAMAX", || format!("VAMAX {} must exceed VAMIN {}", p.vamax_pu, p.vamin_pu))?;
        need(p.vrmax_pu > p.vrmin_pu, "VRMAX", || format!("VRMAX {} must exceed VRMIN {}", p.vrmax_pu, p.vrmin_pu))
    }

    fn limits(&self, t: &Terminal) -> (f64, f64) {
        (t.vt * self.vrmin_pu, t.vt * self.vrmax_pu - self.kc_pu * t.xad_ifd)
    }

    fn field_current_limiter(&self, t: &Terminal) -> f64 {
        (self.klr_pu * (t.xad_ifd - self.ilr_pu)).max(0.0)
    }

    /// The signal before the output limit: VA (+ Vs) minus the limiter.
    fn before_limit(&self, s: &[f64], t: &Terminal, vs: f64) -> f64 {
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
        let vf = self.kf_pu / self.tf_s * (u - s[4]);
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
        d[4] = (u - s[4]) / self.tf_s;
    }
}

impl Esst3a {
    pub const STATES: usize = 4;

    pub fn validate(&self) -> Result<(), ControlError> {
        let p = self;
        finite(&[
            ("TR", p.tr_s),
            ("VIMAX", p.vimax_pu),
            ("VIMIN", p.vimin_pu),
            ("KM", p.km_pu),
            ("TC", p.tc_s),
            ("TB", p.tb_s),
            ("KA", p.ka_pu),
            ("TA", p.ta_s),
            ("VRMAX", p.vrmax_pu),
            ("VRMIN", p.vrmin_pu),
            ("KG", p.kg_pu),
            ("KP", p.kp_pu),
            ("KI", p.ki_pu),
            ("VBMAX", p.vbmax_pu),
            ("KC", p.kc_pu),
            ("XL", p.xl_pu),
            ("VGMAX", p.vgmax_pu),
            ("THETAP", p.thetap_deg),
            ("TM", p.tm_s),
            ("VMMAX", p.vmmax_pu),
            ("VMMIN", p.vmmin_pu),
        ])?;
        for (f, t) in [("TR", p.tr_s), ("TC", p.tc_s), ("TB", p.tb_s)] {
            need(t >= 0.0, f, || format!("{t} s must not be negative"))?;
        }
        need(p.tb_s > 0.0 || p.tc_s == 0.0, "TC", || "TC > 0 needs TB > 0 (the lead-lag would be improper)".into())?;
        need(p.ka_pu > 0.0, "KA", || format!("{} must be positive", p.ka_pu))?;
        // TA = 0: the regulator's lag is bypassed (VR = KA y, limited).
        need(p.ta_s >= 0.0, "TA", || format!("{} s must not be negative (0 bypasses the lag)", p.ta_s))?;
        need(p.km_pu > 0.0, "KM", || format!("{} must be positive", p.km_pu))?;
        need(p.tm_s > 0.0, "TM", || format!("{} s must be positive", p.tm_s))?;
        need(p.kp_pu > 0.0, "KP", || format!("{} must be positive", p.kp_pu))?;
        for (f, k) in [("KG", p.kg_pu), ("KI", p.ki_pu), ("KC", p.kc_pu), ("XL", p.xl_pu)] {
            need(k >= 0.0, f, || format!("{k} must not be negative"))?;
        }
        need(p.vbmax_pu > 0.0, "VBMAX", || format!("{} must be positive", p.vbmax_pu))?;
        need(p.vimax_pu > p.vimin_pu, "VIMAX", || format!("VIMAX {} must exceed VIMIN {}", p.vimax_pu, p.vimin_pu))?;
        need(p.vrmax_pu > p.vrmin_pu, "VRMAX", || format!("VRMAX {} must exceed VRMIN {}", p.vrmax_pu, p.vrmin_pu))?;
        need(p.vmmax_pu > p.vmmin_pu, "VMMAX", || format!("VMMAX {} must exceed VMMIN {}", p.vmmax_pu, p.vmmin_pu))
    }

    /// The power source's voltage VB at terminal `t`.
    pub fn vb(&self, t: &Terminal) -> f64 {
        let (c, s) = (self.thetap_deg.to_radians().cos(), self.thetap_deg.to_radians().sin());
        let kp = (self.kp_pu * c, self.kp_pu * s);
        let mul = |a: (f64, f64), b: (f64, f64)| (a.0 * b.0 - a.1 * b.1, a.0 * b.1 + a.1 * b.0);
        let kv = mul(kp, t.v);
        // j (KI + KP XL) I
        let z = (self.ki_pu + kp.0 * self.xl_pu, kp.1 * self.xl_pu);
        let zi = mul((-z.1, z.0), t.i);
        let ve = (kv.0 + zi.0).hypot(kv.1 + zi.1);
        let i_n = if ve > 0.0 { self.kc_pu * t.xad_ifd / ve } else { f64::INFINITY };
        (ve * fex(i_n)).min(self.vbmax_pu)
    }

    fn vg(&self, efd: f64) -> f64 {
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

/// PSS/E SCRX, bus- or solid-fed SCR excitation system: SEXS's lead-lag
/// and K/(1 + s TE) stage with EMIN..EMAX, times the terminal voltage when
/// bus fed (CSWITCH = 0; solid fed, CSWITCH = 1, not); when the field
/// current would be negative the bridge blocks it and Efd = -rc/rfd
/// times the field current (Xad Ifd), 0 for rc/rfd = 0.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Scrx {
    pub sexs: Sexs,
    /// CSWITCH = 0: the bridge is fed from the machine's terminals.
    pub bus_fed: bool,
    /// rc/rfd: crowbar over field resistance.
    pub rc_rfd: f64,
}

impl Scrx {
    pub const STATES: usize = Sexs::STATES;

    pub fn validate(&self) -> Result<(), ControlError> {
        self.sexs.validate()?;
        finite(&[("rc/rfd", self.rc_rfd)])?;
        need(self.rc_rfd >= 0.0, "rc/rfd", || format!("{} must not be negative", self.rc_rfd))
    }

    /// States and Vref for Efd0, Vt0 (the field current at the initial
    /// point is Efd0 in Xad Ifd units, so it is positive when Efd0 is).
    pub fn init(&self, efd0: f64, vt0: f64) -> Result<([f64; 2], f64), ControlError> {
        need(efd0 > 0.0, "rc/rfd", || {
            format!(
                "the initial field voltage {efd0:.4} pu is not positive: the bridge cannot start in its negative-current mode"
            )
        })?;
        self.sexs.init(if self.bus_fed { efd0 / vt0 } else { efd0 }, vt0)
    }

    /// Field voltage; `xad_ifd` is the machine's field current (Xad Ifd, pu).
    pub fn efd(&self, s: &[f64], vref: f64, vt: f64, vs: f64, xad_ifd: f64) -> f64 {
        if xad_ifd < 0.0 {
            return -self.rc_rfd * xad_ifd;
        }
        let e = self.sexs.efd(s, vref, vt, vs);
        if self.bus_fed { e * vt } else { e }
    }
}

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
    fn limits(&self, vt: f64) -> (f64, f64) {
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

/// A power system stabilizer (its output Vs enters the exciter's summing point).
#[derive(Debug, Clone, PartialEq)]
pub enum Stabilizer {
    Ieeest(Ieeest),
    St2cut(St2cut),
    Stab2a(Stab2a),
}

/// PSS/E ST2CUT, dual-input stabilizer: two inputs by MODE (0 none, 1 speed
/// deviation, 2 bus frequency deviation, 3 electrical power on MBASE, 4
/// accelerating power on MBASE, 5 terminal voltage, 6 its derivative), transducers K1/(1 + s T1) and K2/(1 + s T2),
/// summed into a washout s T3/(1 + s T4), lead-lags (1 + s T5)/(1 + s T6),
/// (1 + s T7)/(1 + s T8), (1 + s T9)/(1 + s T10), output limited to
/// LSMIN..LSMAX and cut to 0 when Vt leaves VCL..VCU (a bound of 0 is not
/// used).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct St2cut {
    pub modes: [u8; 2],
    pub k: [f64; 2],
    /// T1..T10.
    pub t_s: [f64; 10],
    pub lsmax: f64,
    pub lsmin: f64,
    pub vcu: f64,
    pub vcl: f64,
}

/// PSS/E SEXS, simplified excitation system: lead-lag (1 + s TA)/(1 + s TB)
/// (given as TA/TB and TB) on Vref - Vt + Vs, then K/(1 + s TE) with
/// non-windup limits EMIN..EMAX (algebraic and clamped when TE = 0).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Sexs {
    pub ta_tb: f64,
    pub tb_s: f64,
    pub k_pu: f64,
    pub te_s: f64,
    pub emin_pu: f64,
    pub emax_pu: f64,
}

/// PSS/E IEEEST stabilizer: input by MODE (1 speed deviation, 2 bus
/// frequency deviation, 3 electrical power on MBASE, 4 accelerating power
/// Pm - Pe on MBASE, 5 terminal voltage, 6 its derivative; 2 and 6 through
/// [`filtered_input`]), filter (1 + A5 s + A6 s^2)/((1 + A1 s + A2 s^2)(1 + A3 s + A4 s^2)),
/// lead-lags (1 + s T1)/(1 + s T2), (1 + s T3)/(1 + s T4), KS s T5/(1 + s T6)
/// (1/(1 + s T6) when T5 = 0), output limited to LSMIN..LSMAX and cut to 0
/// when Vt leaves VCL..VCU (a bound of 0 is not used).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Ieeest {
    pub mode: u8,
    pub a: [f64; 6],
    pub t_s: [f64; 6],
    pub ks: f64,
    pub lsmax: f64,
    pub lsmin: f64,
    pub vcu: f64,
    pub vcl: f64,
}

/// A turbine-governor.
#[derive(Debug, Clone, PartialEq)]
pub enum Governor {
    Tgov1(Tgov1),
    Gast(Gast),
    Ieeeg1(Ieeeg1),
    Hygov(Hygov),
    Ieesgo(Ieesgo),
}

/// PSS/E IEEEG1, IEEE type 1 speed-governing model (steam): the speed
/// deviation through K (1 + s T2)/(1 + s T1) subtracted from Pref and the
/// gate, over T3 into a rate limit UC..UO and an integrator with non-windup
/// limits PMIN..PMAX (the gate); four lags T4..T7 (bypassed when 0) with
/// power fractions K1..K8 taken after each. The machine gets the sum of
/// the high- and low-pressure outputs (JBUS = 0: one shaft; a cross-compound
/// second machine is refused when read). Machine base.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Ieeeg1 {
    pub k_pu: f64,
    pub t1_s: f64,
    pub t2_s: f64,
    pub t3_s: f64,
    /// Valve opening and closing rates, pu/s (UO > 0 > UC).
    pub uo_pu_s: f64,
    pub uc_pu_s: f64,
    pub pmax_pu: f64,
    pub pmin_pu: f64,
    /// T4..T7.
    pub t_s: [f64; 4],
    /// K1..K8: after lag j (0..3), K(2j+1) high pressure, K(2j+2) low.
    pub k: [f64; 8],
}

/// PSS/E HYGOV hydro turbine-governor: nref - speed deviation - R c
/// through the filter 1/(1 + s Tf) (e), the governor (1 + s Tr)/(r Tr s)
/// giving the desired gate c within GMIN..GMAX (non-windup), the gate servo
/// 1/(1 + s Tg) with its velocity within +-VELM (g), and the water column
/// TW dq/dt = 1 - h with head h = (q/g)^2; Pm = At h (q - qNL) - Dturb
/// (speed deviation) g. Machine base. (The gate in h is kept above 1e-4 so
/// that a fully closed gate does not divide by zero.)
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Hygov {
    /// Permanent droop R.
    pub r_pu: f64,
    /// Temporary droop r.
    pub r_temp_pu: f64,
    pub tr_s: f64,
    pub tf_s: f64,
    pub tg_s: f64,
    pub velm_pu_s: f64,
    pub gmax_pu: f64,
    pub gmin_pu: f64,
    pub tw_s: f64,
    pub at_pu: f64,
    pub dturb_pu: f64,
    pub qnl_pu: f64,
}

/// PSS/E GAST gas turbine-governor: the load reference minus the speed
/// deviation over the droop R, taken through a low-value gate with the
/// exhaust-temperature limit AT + KT (AT - x3), into the fuel valve
/// 1/(1 + s T1) with non-windup limits VMIN..VMAX (x1), the fuel flow
/// 1/(1 + s T2) (x2, the turbine's power) and the exhaust temperature
/// measurement 1/(1 + s T3) (x3, of x2); Pm = x2 - DTURB times the speed
/// deviation. Machine base.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Gast {
    pub r_pu: f64,
    pub t1_s: f64,
    pub t2_s: f64,
    pub t3_s: f64,
    /// Ambient temperature load limit.
    pub at_pu: f64,
    /// Temperature limiter gain.
    pub kt_pu: f64,
    pub vmax_pu: f64,
    pub vmin_pu: f64,
    pub dturb_pu: f64,
}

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

/// PSS/E TGOV1 steam turbine-governor: droop 1/R into a gate lag
/// 1/(1 + s T1) with non-windup limits VMIN..VMAX, reheater lead-lag
/// (1 + s T2)/(1 + s T3), minus Dt times the speed deviation. Machine base.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Tgov1 {
    pub r_pu: f64,
    pub t1_s: f64,
    pub vmax_pu: f64,
    pub vmin_pu: f64,
    pub t2_s: f64,
    pub t3_s: f64,
    pub dt_pu: f64,
}

/// Why a control's data or its initial point is refused.
#[derive(Debug, Clone, PartialEq)]
pub struct ControlError {
    pub field: &'static str,
    pub reason: String,
}

fn need(ok: bool, field: &'static str, reason: impl FnOnce() -> String) -> Result<(), ControlError> {
    if ok { Ok(()) } else { Err(ControlError { field, reason: reason() }) }
}

fn finite(v: &[(&'static str, f64)]) -> Result<(), ControlError> {
    for &(f, x) in v {
        need(x.is_finite(), f, || format!("{x} is not a number"))?;
    }
    Ok(())
}

/// The quadratic saturation through two points, SE(E) E = B (E - A)^2 for
/// E > A (PSS/E's convention): (A, B), or (0, 0) for none.
pub fn quadratic_saturation(e1: f64, se1: f64, e2: f64, se2: f64) -> Result<(f64, f64), ControlError> {
    // No saturation: SE(E1) = SE(E2) = 0, or a point at E = 0 (PSS/E and
    // ANDES data disable saturation so: ANDES's ExcQuadSat gives A = B = 0
    // for E1 = 0 or E2 = 0; docs/psse.md).
    if (se1 == 0.0 && se2 == 0.0) || e1 == 0.0 || e2 == 0.0 {
        return Ok((0.0, 0.0));
    }
    need(e1 > 0.0 && e2 > e1, "E1, E2", || format!("need 0 < E1 < E2 (E1 = {e1}, E2 = {e2})"))?;
    need(se1 >= 0.0 && se2 > se1, "SE(E1), SE(E2)", || {
        format!("need 0 <= SE(E1) < SE(E2) (SE(E1) = {se1}, SE(E2) = {se2})")
    })?;
    let r = (se1 * e1 / (se2 * e2)).sqrt();
    let a = (e1 - r * e2) / (1.0 - r);
    let b = se2 * e2 / (e2 - a).powi(2);
    Ok((a, b))
}

/// A quadratic saturation curve, SE(E) E = B (E - A)^2 above A (none when
/// B = 0), computed once from its two points ([`quadratic_saturation`]).
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct Saturation {
    pub a: f64,
    pub b: f64,
}

impl Saturation {
    /// SE(x) x, the saturation voltage (or flux) at x.
    pub fn voltage(&self, x: f64) -> f64 {
        if self.b > 0.0 && x > self.a { self.b * (x - self.a).powi(2) } else { 0.0 }
    }
}

impl Ieeet1 {
    pub const STATES: usize = 4;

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

    pub fn validate(&self) -> Result<(), ControlError> {
        let p = self;
        finite(&[
            ("TR", p.tr_s),
            ("KA", p.ka_pu),
            ("TA", p.ta_s),
            ("VRMAX", p.vrmax_pu),
            ("VRMIN", p.vrmin_pu),
            ("KE", p.ke_pu),
            ("TE", p.te_s),
            ("KF", p.kf_pu),
            ("TF", p.tf_s),
            ("E1", p.e1_pu),
            ("SE(E1)", p.se1),
            ("E2", p.e2_pu),
            ("SE(E2)", p.se2),
        ])?;
        need(p.tr_s >= 0.0, "TR", || format!("{} s must not be negative", p.tr_s))?;
        need(p.ka_pu > 0.0, "KA", || format!("{} must be positive", p.ka_pu))?;
        // TA = 0: the regulator's lag is bypassed (VR = KA e, limited).
        need(p.ta_s >= 0.0, "TA", || format!("{} s must not be negative (0 bypasses the lag)", p.ta_s))?;
        need(p.te_s > 0.0, "TE", || format!("{} s must be positive", p.te_s))?;
        need(p.tf_s > 0.0, "TF", || format!("{} s must be positive", p.tf_s))?;
        need(p.kf_pu >= 0.0, "KF", || format!("{} must not be negative", p.kf_pu))?;
        need(p.vrmax_pu > p.vrmin_pu, "VRMAX", || format!("VRMAX {} must exceed VRMIN {}", p.vrmax_pu, p.vrmin_pu))?;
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
        let vf = self.kf_pu / self.tf_s * (s[2] - s[3]);
        self.derivatives_from(s, vt, vref - vc_now + vs - vf, (self.vrmin_pu, self.vrmax_pu), sat, d);
    }

    /// The same with the regulator's input `e` and limits given (ESDC1A
    /// puts a lead-lag in front of it, ESDC2A scales the limits by Vt).
    fn derivatives_from(&self, s: &[f64], vt: f64, e: f64, (lo, hi): (f64, f64), sat: Saturation, d: &mut [f64]) {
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
        d[3] = (efd - xf) / self.tf_s;
    }
}

impl Tgov1 {
    pub const STATES: usize = 2;

    pub fn validate(&self) -> Result<(), ControlError> {
        let p = self;
        finite(&[
            ("R", p.r_pu),
            ("T1", p.t1_s),
            ("VMAX", p.vmax_pu),
            ("VMIN", p.vmin_pu),
            ("T2", p.t2_s),
            ("T3", p.t3_s),
            ("Dt", p.dt_pu),
        ])?;
        need(p.r_pu > 0.0, "R", || format!("{} must be positive", p.r_pu))?;
        need(p.t1_s > 0.0, "T1", || format!("{} s must be positive", p.t1_s))?;
        need(p.t3_s > 0.0, "T3", || format!("{} s must be positive", p.t3_s))?;
        need(p.t2_s >= 0.0, "T2", || format!("{} s must not be negative", p.t2_s))?;
        need(p.vmax_pu > p.vmin_pu, "VMAX", || format!("VMAX {} must exceed VMIN {}", p.vmax_pu, p.vmin_pu))?;
        Ok(())
    }

    /// States [gate, reheater] and Pref (machine base) for Pm0 (machine base).
    pub fn init(&self, pm0_pu_m: f64) -> Result<([f64; 2], f64), ControlError> {
        within_valve_limits(pm0_pu_m, self.vmin_pu, self.vmax_pu)?;
        Ok(([pm0_pu_m, pm0_pu_m], pm0_pu_m))
    }

    /// Mechanical power, machine base.
    pub fn pm(&self, s: &[f64], domega_pu: f64) -> f64 {
        let gate = s[0].clamp(self.vmin_pu, self.vmax_pu);
        s[1] + self.t2_s / self.t3_s * (gate - s[1]) - self.dt_pu * domega_pu
    }

    pub fn derivatives(&self, s: &[f64], pref: f64, domega_pu: f64, d: &mut [f64]) {
        let dgate = (pref - domega_pu / self.r_pu - s[0]) / self.t1_s;
        d[0] = non_windup(s[0], dgate, self.vmin_pu, self.vmax_pu);
        d[1] = (s[0].clamp(self.vmin_pu, self.vmax_pu) - s[1]) / self.t3_s;
    }
}

impl Gast {
    pub const STATES: usize = 3;

    pub fn validate(&self) -> Result<(), ControlError> {
        let p = self;
        finite(&[
            ("R", p.r_pu),
            ("T1", p.t1_s),
            ("T2", p.t2_s),
            ("T3", p.t3_s),
            ("AT", p.at_pu),
            ("KT", p.kt_pu),
            ("VMAX", p.vmax_pu),
            ("VMIN", p.vmin_pu),
            ("DTURB", p.dturb_pu),
        ])?;
        need(p.r_pu > 0.0, "R", || format!("{} must be positive", p.r_pu))?;
        for (f, t) in [("T1", p.t1_s), ("T2", p.t2_s), ("T3", p.t3_s)] {
            need(t > 0.0, f, || format!("{t} s must be positive"))?;
        }
        need(p.kt_pu >= 0.0, "KT", || format!("{} must not be negative", p.kt_pu))?;
        need(p.vmax_pu > p.vmin_pu, "VMAX", || format!("VMAX {} must exceed VMIN {}", p.vmax_pu, p.vmin_pu))?;
        Ok(())
    }

    /// States [valve, fuel flow, exhaust temperature] and Pref (machine
    /// base) for Pm0 (machine base). The temperature limit must not be
    /// what sets the initial point (Pm0 below AT), else the flat run would
    /// start against it.
    pub fn init(&self, pm0_pu_m: f64) -> Result<([f64; 3], f64), ControlError> {
        within_valve_limits(pm0_pu_m, self.vmin_pu, self.vmax_pu)?;
        need(pm0_pu_m < self.at_pu, "AT", || {
            format!(
                "the initial mechanical power {pm0_pu_m:.4} pu (machine base) is not below the temperature load limit AT = {}",
                self.at_pu
            )
        })?;
        Ok(([pm0_pu_m; 3], pm0_pu_m))
    }

    /// Mechanical power, machine base.
    pub fn pm(&self, s: &[f64], domega_pu: f64) -> f64 {
        s[1] - self.dturb_pu * domega_pu
    }

    pub fn derivatives(&self, s: &[f64], pref: f64, domega_pu: f64, d: &mut [f64]) {
        let demand = pref - domega_pu / self.r_pu;
        let temperature_limit = self.at_pu + self.kt_pu * (self.at_pu - s[2]);
        let valve_in = demand.min(temperature_limit);
        d[0] = non_windup(s[0], (valve_in - s[0]) / self.t1_s, self.vmin_pu, self.vmax_pu);
        d[1] = (s[0].clamp(self.vmin_pu, self.vmax_pu) - s[1]) / self.t2_s;
        d[2] = (s[1] - s[2]) / self.t3_s;
    }
}

/// A first-order lag 1/(1 + s t) on state `x` (bypassed when t = 0): its
/// output, with the state's derivative written to `dx`.
fn lag(x: f64, u: f64, t: f64, dx: &mut f64) -> f64 {
    if t > 0.0 {
        *dx = (u - x) / t;
        x
    } else {
        *dx = 0.0;
        u
    }
}

impl Ieeeg1 {
    pub const STATES: usize = 6;

    pub fn validate(&self) -> Result<(), ControlError> {
        let p = self;
        finite(&[
            ("K", p.k_pu),
            ("T1", p.t1_s),
            ("T2", p.t2_s),
            ("T3", p.t3_s),
            ("Uo", p.uo_pu_s),
            ("Uc", p.uc_pu_s),
            ("PMAX", p.pmax_pu),
            ("PMIN", p.pmin_pu),
        ])?;
        const T: [&str; 4] = ["T4", "T5", "T6", "T7"];
        const K: [&str; 8] = ["K1", "K2", "K3", "K4", "K5", "K6", "K7", "K8"];
        for (i, &t) in p.t_s.iter().enumerate() {
            finite(&[(T[i], t)])?;
            need(t >= 0.0, T[i], || format!("{t} s must not be negative"))?;
        }
        for (i, &k) in p.k.iter().enumerate() {
            finite(&[(K[i], k)])?;
            need(k >= 0.0, K[i], || format!("{k} must not be negative"))?;
        }
        need(p.k_pu >= 0.0, "K", || format!("{} must not be negative", p.k_pu))?;
        need(p.t1_s >= 0.0, "T1", || format!("{} s must not be negative", p.t1_s))?;
        need(p.t2_s >= 0.0, "T2", || format!("{} s must not be negative", p.t2_s))?;
        need(p.t1_s > 0.0 || p.t2_s == 0.0, "T2", || "T2 > 0 needs T1 > 0 (the lead-lag would be improper)".into())?;
        need(p.t3_s > 0.0, "T3", || format!("{} s must be positive", p.t3_s))?;
        need(p.uo_pu_s > 0.0, "Uo", || format!("{} pu/s must be positive (the opening rate)", p.uo_pu_s))?;
        need(p.uc_pu_s < 0.0, "Uc", || format!("{} pu/s must be negative (the closing rate)", p.uc_pu_s))?;
        need(p.pmax_pu > p.pmin_pu, "PMAX", || format!("PMAX {} must exceed PMIN {}", p.pmax_pu, p.pmin_pu))?;
        need(self.k_sum() > 0.0, "K1..K8", || "the power fractions sum to 0: the turbine gives no power".into())
    }

    fn k_sum(&self) -> f64 {
        self.k.iter().sum()
    }

    /// States [lead-lag, gate, lag 4..7] and Pref (machine base) for Pm0:
    /// the gate is Pm0 over the sum of the fractions.
    pub fn init(&self, pm0_pu_m: f64) -> Result<([f64; 6], f64), ControlError> {
        let gate = pm0_pu_m / self.k_sum();
        need((self.pmin_pu..=self.pmax_pu).contains(&gate), "PMAX/PMIN", || {
            format!(
                "the initial gate {gate:.4} pu (Pm0 {pm0_pu_m:.4} pu over K1 + ... + K8) is outside PMIN..PMAX = {}..{}",
                self.pmin_pu, self.pmax_pu
            )
        })?;
        Ok(([0.0, gate, gate, gate, gate, gate], gate))
    }

    /// The four lags' outputs from the gate (clamped) and their derivatives.
    fn stages(&self, s: &[f64], d: &mut [f64; 6]) -> [f64; 4] {
        let mut y = s[1].clamp(self.pmin_pu, self.pmax_pu);
        let mut out = [0.0; 4];
        for j in 0..4 {
            y = lag(s[2 + j], y, self.t_s[j], &mut d[2 + j]);
            out[j] = y;
        }
        out
    }

    /// Mechanical power, machine base (high plus low pressure).
    pub fn pm(&self, s: &[f64], _domega_pu: f64) -> f64 {
        let y = self.stages(s, &mut [0.0; 6]);
        (0..4).map(|j| (self.k[2 * j] + self.k[2 * j + 1]) * y[j]).sum()
    }

    pub fn derivatives(&self, s: &[f64], pref: f64, domega_pu: f64, d: &mut [f64]) {
        let mut dd = [0.0; 6];
        let signal = if self.t1_s > 0.0 {
            dd[0] = (domega_pu - s[0]) / self.t1_s;
            self.k_pu * (s[0] + self.t2_s * dd[0])
        } else {
            self.k_pu * domega_pu
        };
        let rate =
            ((pref - signal - s[1].clamp(self.pmin_pu, self.pmax_pu)) / self.t3_s).clamp(self.uc_pu_s, self.uo_pu_s);
        dd[1] = non_windup(s[1], rate, self.pmin_pu, self.pmax_pu);
        self.stages(s, &mut dd);
        d[..6].copy_from_slice(&dd);
    }
}

impl Hygov {
    pub const STATES: usize = 4;
    /// The smallest gate opening the head h = (q/g)^2 divides by.
    const G_FLOOR: f64 = 1e-4;

    pub fn validate(&self) -> Result<(), ControlError> {
        let p = self;
        finite(&[
            ("R", p.r_pu),
            ("r", p.r_temp_pu),
            ("Tr", p.tr_s),
            ("Tf", p.tf_s),
            ("Tg", p.tg_s),
            ("VELM", p.velm_pu_s),
            ("GMAX", p.gmax_pu),
            ("GMIN", p.gmin_pu),
            ("TW", p.tw_s),
            ("At", p.at_pu),
            ("Dturb", p.dturb_pu),
            ("qNL", p.qnl_pu),
        ])?;
        need(p.r_pu >= 0.0, "R", || format!("{} must not be negative", p.r_pu))?;
        need(p.r_temp_pu > 0.0, "r", || format!("{} must be positive (the temporary droop)", p.r_temp_pu))?;
        for (f, t) in [("Tr", p.tr_s), ("Tf", p.tf_s), ("Tg", p.tg_s), ("TW", p.tw_s)] {
            need(t > 0.0, f, || format!("{t} s must be positive"))?;
        }
        need(p.velm_pu_s > 0.0, "VELM", || format!("{} pu/s must be positive", p.velm_pu_s))?;
        need(p.gmax_pu > p.gmin_pu, "GMAX", || format!("GMAX {} must exceed GMIN {}", p.gmax_pu, p.gmin_pu))?;
        need(p.at_pu > 0.0, "At", || format!("{} must be positive", p.at_pu))?;
        need(p.dturb_pu >= 0.0, "Dturb", || format!("{} must not be negative", p.dturb_pu))?;
        need((0.0..1.0).contains(&p.qnl_pu), "qNL", || format!("{} must be at least 0 and below 1", p.qnl_pu))
    }

    /// States [e, PI integral, gate, flow] and nref for Pm0 (machine base):
    /// at rest the head is 1, so the flow and the gate are Pm0/At + qNL.
    pub fn init(&self, pm0_pu_m: f64) -> Result<([f64; 4], f64), ControlError> {
        let g0 = pm0_pu_m / self.at_pu + self.qnl_pu;
        need((self.gmin_pu..=self.gmax_pu).contains(&g0) && g0 > 0.0, "GMAX/GMIN", || {
            format!(
                "the initial gate {g0:.4} pu (Pm0 {pm0_pu_m:.4} pu / At + qNL) is outside GMIN..GMAX = {}..{} or not positive",
                self.gmin_pu, self.gmax_pu
            )
        })?;
        Ok(([0.0, g0, g0, g0], self.r_pu * g0))
    }

    /// The desired gate c, limited.
    fn desired_gate(&self, s: &[f64]) -> f64 {
        (s[1] + s[0] / self.r_temp_pu).clamp(self.gmin_pu, self.gmax_pu)
    }

    fn head(&self, s: &[f64]) -> f64 {
        let g = s[2].max(Self::G_FLOOR);
        (s[3] / g).powi(2)
    }

    /// Mechanical power, machine base.
    pub fn pm(&self, s: &[f64], domega_pu: f64) -> f64 {
        self.at_pu * self.head(s) * (s[3] - self.qnl_pu) - self.dturb_pu * domega_pu * s[2]
    }

    pub fn derivatives(&self, s: &[f64], nref: f64, domega_pu: f64, d: &mut [f64]) {
        let c = self.desired_gate(s);
        d[0] = (nref - domega_pu - self.r_pu * c - s[0]) / self.tf_s;
        // Non-windup: the integral stops while the desired gate is held at
        // a limit and would move further out.
        let c_free = s[1] + s[0] / self.r_temp_pu;
        let di = s[0] / (self.r_temp_pu * self.tr_s);
        d[1] = if (c_free >= self.gmax_pu && di > 0.0) || (c_free <= self.gmin_pu && di < 0.0) { 0.0 } else { di };
        d[2] = ((c - s[2]) / self.tg_s).clamp(-self.velm_pu_s, self.velm_pu_s);
        d[3] = (1.0 - self.head(s)) / self.tw_s;
    }
}

/// An initial value `x` (pu) of a control must lie within its limits:
/// `what` names the value, `limits` the limit pair as the data names it.
fn initial_within(
    x: f64,
    (lo, hi): (f64, f64),
    field: &'static str,
    what: &str,
    limits: &str,
) -> Result<(), ControlError> {
    need(within_round_off(x, lo, hi), field, || {
        format!("the initial {what} {x:.4} pu is outside {limits} = {lo}..{hi}")
    })
}

/// `lo <= x <= hi`, allowing the power flow's round-off: an initial value
/// the data puts exactly at a limit (a unit dispatched at its valve limit)
/// may come out 1e-16 beyond it.
fn within_round_off(x: f64, lo: f64, hi: f64) -> bool {
    const ROUND_OFF: f64 = 1e-9;
    x >= lo - ROUND_OFF * lo.abs().max(1.0) && x <= hi + ROUND_OFF * hi.abs().max(1.0)
}

/// A governor's initial output must lie within its valve (gate) limits.
fn within_valve_limits(pm0_pu_m: f64, vmin: f64, vmax: f64) -> Result<(), ControlError> {
    need(within_round_off(pm0_pu_m, vmin, vmax), "VMAX/VMIN", || {
        format!("the initial mechanical power {pm0_pu_m:.4} pu (machine base) is outside VMIN..VMAX = {vmin}..{vmax}")
    })
}

/// A non-windup (anti-windup) limiter on an integrating state: at a limit
/// the state stops moving outward.
fn non_windup(x: f64, dx: f64, lo: f64, hi: f64) -> f64 {
    if (x >= hi && dx > 0.0) || (x <= lo && dx < 0.0) { 0.0 } else { dx }
}

impl Exciter {
    pub fn name(&self) -> &'static str {
        match self {
            Exciter::Ieeet1(_) => "IEEET1",
            Exciter::Esdc1a(p) if p.limits_times_vt => "ESDC2A",
            Exciter::Esdc1a(_) => "ESDC1A",
            Exciter::Exdc2(_) => "EXDC2",
            Exciter::Ieeex1(_) => "IEEEX1",
            Exciter::Sexs(_) => "SEXS",
            Exciter::Scrx(_) => "SCRX",
            Exciter::Exst1(_) => "EXST1",
            Exciter::Esst1a(_) => "ESST1A",
            Exciter::Esst3a(_) => "ESST3A",
            Exciter::Ieeet2(_) => "IEEET2",
        }
    }
    pub fn n_states(&self) -> usize {
        match self {
            Exciter::Ieeet1(_) => Ieeet1::STATES,
            Exciter::Esdc1a(_) | Exciter::Exdc2(_) | Exciter::Ieeex1(_) => Esdc1a::STATES,
            Exciter::Sexs(_) => Sexs::STATES,
            Exciter::Scrx(_) => Scrx::STATES,
            Exciter::Exst1(_) => Exst1::STATES,
            Exciter::Esst1a(_) => Esst1a::STATES,
            Exciter::Esst3a(_) => Esst3a::STATES,
            Exciter::Ieeet2(_) => Ieeet2::STATES,
        }
    }
    pub fn validate(&self) -> Result<(), ControlError> {
        match self {
            Exciter::Ieeet1(p) => p.validate(),
            Exciter::Esdc1a(p) | Exciter::Exdc2(p) | Exciter::Ieeex1(p) => p.validate(),
            Exciter::Sexs(p) => p.validate(),
            Exciter::Scrx(p) => p.validate(),
            Exciter::Exst1(p) => p.validate(),
            Exciter::Esst1a(p) => p.validate(),
            Exciter::Esst3a(p) => p.validate(),
            Exciter::Ieeet2(p) => p.validate(),
        }
    }
    /// Whether its output depends on the machine's field current.
    pub fn needs_field_current(&self) -> bool {
        matches!(self, Exciter::Scrx(_) | Exciter::Exst1(_) | Exciter::Esst1a(_) | Exciter::Esst3a(_))
    }
    /// Whether it uses the terminal voltage and current phasors (not only |Vt|).
    pub fn needs_phasors(&self) -> bool {
        matches!(self, Exciter::Esst3a(_))
    }
    /// Its states and Vref for field voltage `efd0`, terminal voltage `vt0`
    /// and stabilizer signal `vs0` at the initial point (the field current
    /// there is Efd0 in Xad Ifd units).
    pub fn init(&self, efd0: f64, vt0: f64, vs0: f64) -> Result<(Vec<f64>, f64), ControlError> {
        self.init_at(efd0, &Terminal::at(vt0, efd0), vs0)
    }
    /// The same at terminal `t`.
    pub fn init_at(&self, efd0: f64, t: &Terminal, vs0: f64) -> Result<(Vec<f64>, f64), ControlError> {
        let vt0 = t.vt;
        match self {
            Exciter::Ieeet1(p) => p.init(efd0, vt0).map(|(s, vref)| (s.to_vec(), vref - vs0)),
            Exciter::Esdc1a(p) | Exciter::Exdc2(p) | Exciter::Ieeex1(p) => {
                p.init(efd0, vt0).map(|(s, vref)| (s.to_vec(), vref - vs0))
            }
            Exciter::Sexs(p) => p.init(efd0, vt0).map(|(s, vref)| (s.to_vec(), vref - vs0)),
            Exciter::Scrx(p) => p.init(efd0, vt0).map(|(s, vref)| (s.to_vec(), vref - vs0)),
            Exciter::Exst1(p) => p.init(efd0, t).map(|(s, vref)| (s.to_vec(), vref - vs0)),
            Exciter::Esst1a(p) => p.init(efd0, t, vs0).map(|(s, vref)| (s.to_vec(), vref)),
            Exciter::Esst3a(p) => p.init(efd0, t).map(|(s, vref)| (s.to_vec(), vref - vs0)),
            Exciter::Ieeet2(p) => p.init(efd0, vt0).map(|(s, vref)| (s.to_vec(), vref - vs0)),
        }
    }
    /// Field voltage from the states (and, for an algebraic output stage,
    /// the present inputs); `xad_ifd` is the machine's field current
    /// (used only where [`needs_field_current`](Self::needs_field_current)).
    pub fn efd(&self, s: &[f64], vref: f64, vt: f64, vs: f64, xad_ifd: f64) -> f64 {
        self.efd_at(s, vref, &Terminal::at(vt, xad_ifd), vs)
    }
    /// The same at terminal `t`.
    pub fn efd_at(&self, s: &[f64], vref: f64, t: &Terminal, vs: f64) -> f64 {
        match self {
            Exciter::Ieeet1(_) | Exciter::Esdc1a(_) | Exciter::Exdc2(_) | Exciter::Ieeex1(_) | Exciter::Ieeet2(_) => {
                Ieeet1::efd(s)
            }
            Exciter::Sexs(p) => p.efd(s, vref, t.vt, vs),
            Exciter::Scrx(p) => p.efd(s, vref, t.vt, vs, t.xad_ifd),
            Exciter::Exst1(p) => p.efd(s, t),
            Exciter::Esst1a(p) => p.efd(s, t, vs),
            Exciter::Esst3a(p) => p.efd(s, t),
        }
    }
    /// Its saturation curve (none for SEXS), for [`derivatives_with`](Self::derivatives_with).
    pub fn saturation(&self) -> Saturation {
        match self {
            Exciter::Ieeet1(p) => p.saturation(),
            Exciter::Esdc1a(p) | Exciter::Exdc2(p) | Exciter::Ieeex1(p) => p.dc.saturation(),
            Exciter::Ieeet2(p) => p.saturation(),
            _ => Saturation::default(),
        }
    }
    pub fn derivatives(&self, s: &[f64], vref: f64, vt: f64, vs: f64, d: &mut [f64]) {
        self.derivatives_with(self.saturation(), s, vref, vt, vs, d);
    }
    /// The same with the saturation curve computed once.
    pub fn derivatives_with(&self, sat: Saturation, s: &[f64], vref: f64, vt: f64, vs: f64, d: &mut [f64]) {
        self.derivatives_at(sat, s, vref, &Terminal::at(vt, 0.0), vs, d);
    }
    /// The same at terminal `t` (the plant's hot path).
    pub fn derivatives_at(&self, sat: Saturation, s: &[f64], vref: f64, t: &Terminal, vs: f64, d: &mut [f64]) {
        let vt = t.vt;
        match self {
            Exciter::Ieeet1(p) => p.derivatives_with(sat, s, vref, vt, vs, d),
            Exciter::Esdc1a(p) | Exciter::Exdc2(p) | Exciter::Ieeex1(p) => p.derivatives_with(sat, s, vref, vt, vs, d),
            Exciter::Sexs(p) => p.derivatives(s, vref, vt, vs, d),
            Exciter::Scrx(p) => p.sexs.derivatives(s, vref, vt, vs, d),
            Exciter::Exst1(p) => p.derivatives(s, vref, t, vs, d),
            Exciter::Esst1a(p) => p.derivatives(s, vref, t, vs, d),
            Exciter::Esst3a(p) => p.derivatives(s, vref, t, vs, d),
            Exciter::Ieeet2(p) => p.derivatives_with(sat, s, vref, vt, vs, d),
        }
    }
}

impl Stabilizer {
    pub fn name(&self) -> &'static str {
        match self {
            Stabilizer::Ieeest(_) => "IEEEST",
            Stabilizer::St2cut(_) => "ST2CUT",
            Stabilizer::Stab2a(_) => "STAB2A",
        }
    }
    /// Its own states and, after them, the filters of inputs 2 and 6.
    pub fn n_states(&self) -> usize {
        self.own_states() + self.modes().iter().map(|&m| input_filter_states(m)).sum::<usize>()
    }
    /// Its own states (the input filters' start after them).
    pub fn own_states(&self) -> usize {
        match self {
            Stabilizer::Ieeest(_) => Ieeest::STATES,
            Stabilizer::St2cut(_) => St2cut::STATES,
            Stabilizer::Stab2a(_) => Stab2a::STATES,
        }
    }
    /// Its input codes (IEEEST's one, ST2CUT's two).
    pub fn modes(&self) -> &[u8] {
        match self {
            Stabilizer::Ieeest(p) => std::slice::from_ref(&p.mode),
            Stabilizer::St2cut(p) => &p.modes,
            Stabilizer::Stab2a(_) => &[Stab2a::MODE],
        }
    }
    pub fn validate(&self) -> Result<(), ControlError> {
        match self {
            Stabilizer::Ieeest(p) => p.validate(),
            Stabilizer::St2cut(p) => p.validate(),
            Stabilizer::Stab2a(p) => p.validate(),
        }
    }
}

/// The bus frequency measurement behind stabilizer input 2: the bus
/// voltage angle through a lag 1/(1 + s TF) and a washout s/(1 + s TW)
/// over the synchronous speed, giving the frequency deviation in pu. The
/// time constants are those of ANDES's BusFreq (its defaults), since the
/// PSS/E model data give none.
pub const BUS_FREQUENCY_TF_S: f64 = 0.02;
pub const BUS_FREQUENCY_TW_S: f64 = 0.1;
/// Stabilizer input 6, the derivative of the terminal voltage, through
/// s/(1 + s T) with this T.
pub const VOLTAGE_DERIVATIVE_T_S: f64 = 0.02;

/// Filter states a stabilizer input needs (2: bus frequency, 6: dVt/dt).
pub fn input_filter_states(mode: u8) -> usize {
    match mode {
        2 => 2,
        6 => 1,
        _ => 0,
    }
}

/// The filter states of input `mode` at the initial point (bus angle
/// `theta0_rad`, terminal voltage `vt0`).
pub fn input_filter_init(mode: u8, theta0_rad: f64, vt0: f64) -> [f64; 2] {
    match mode {
        2 => [theta0_rad, theta0_rad],
        6 => [vt0, 0.0],
        _ => [0.0; 2],
    }
}

/// Input 2 or 6 from its filter states `s` at bus angle `theta_rad` and
/// terminal voltage `vt` (`omega_s` the synchronous speed, rad/s), with
/// the states' derivatives written to `d` when given.
pub fn filtered_input(mode: u8, s: &[f64], theta_rad: f64, vt: f64, omega_s: f64, d: Option<&mut [f64]>) -> f64 {
    match mode {
        2 => {
            // The angle's step from the lag's state, taken the short way
            // round, so that the wrap of the measured angle at +-pi does not
            // show (the states themselves follow the angle without bound).
            let step =
                (theta_rad - s[0] + std::f64::consts::PI).rem_euclid(std::f64::consts::TAU) - std::f64::consts::PI;
            if let Some(d) = d {
                d[0] = step / BUS_FREQUENCY_TF_S;
                d[1] = (s[0] - s[1]) / BUS_FREQUENCY_TW_S;
            }
            (s[0] - s[1]) / (BUS_FREQUENCY_TW_S * omega_s)
        }
        _ => {
            if let Some(d) = d {
                d[0] = (vt - s[0]) / VOLTAGE_DERIVATIVE_T_S;
            }
            (vt - s[0]) / VOLTAGE_DERIVATIVE_T_S
        }
    }
}

/// A lead-lag (1 + s tn)/(1 + s td) on state `x` (bypassed when td = 0):
/// its output, with the state's derivative written to `dx`.
fn lead_lag(x: f64, u: f64, tn: f64, td: f64, dx: &mut f64) -> f64 {
    if td > 0.0 {
        *dx = (u - x) / td;
        x + tn * *dx
    } else {
        u
    }
}

/// A stabilizer's output limits and voltage cut-off (a bound of 0 unused).
fn stabilizer_output(y: f64, vt: f64, (lsmin, lsmax): (f64, f64), (vcl, vcu): (f64, f64)) -> f64 {
    let cut = (vcu > 0.0 && vt > vcu) || (vcl > 0.0 && vt < vcl);
    if cut { 0.0 } else { y.clamp(lsmin, lsmax) }
}

impl St2cut {
    pub const STATES: usize = 6;

    pub fn validate(&self) -> Result<(), ControlError> {
        let p = self;
        for (field, mode) in [("MODE", p.modes[0]), ("MODE2", p.modes[1])] {
            need(mode <= 6, field, || format!("{mode} is not an ST2CUT input (0 to 6)"))?;
        }
        finite(&[("K1", p.k[0]), ("K2", p.k[1])])?;
        const T: [&str; 10] = ["T1", "T2", "T3", "T4", "T5", "T6", "T7", "T8", "T9", "T10"];
        for (i, &v) in p.t_s.iter().enumerate() {
            finite(&[(T[i], v)])?;
            need(v >= 0.0, T[i], || format!("{v} s must not be negative"))?;
        }
        need(p.t_s[3] > 0.0, "T4", || format!("{} s must be positive (the washout s T3/(1 + s T4))", p.t_s[3]))?;
        for (n, d) in [(4, 5), (6, 7), (8, 9)] {
            need(p.t_s[d] > 0.0 || p.t_s[n] == 0.0, T[n], || {
                format!("{} > 0 needs {} > 0 (the lead-lag would be improper)", T[n], T[d])
            })?;
        }
        finite(&[("LSMAX", p.lsmax), ("LSMIN", p.lsmin), ("VCU", p.vcu), ("VCL", p.vcl)])?;
        need(p.lsmax > p.lsmin, "LSMAX", || format!("LSMAX {} must exceed LSMIN {}", p.lsmax, p.lsmin))?;
        Ok(())
    }

    /// States at steady state for inputs `u0` (the washout's output and so
    /// every later stage's is 0).
    pub fn init(&self, u0: [f64; 2]) -> [f64; 6] {
        let (y1, y2) = (self.k[0] * u0[0], self.k[1] * u0[1]);
        [y1, y2, y1 + y2, 0.0, 0.0, 0.0]
    }

    /// The output Vs for inputs `u` and terminal voltage `vt`, and (when
    /// `d` is given) the states' derivatives.
    pub fn eval(&self, s: &[f64], u: [f64; 2], vt: f64, d: Option<&mut [f64]>) -> f64 {
        let t = &self.t_s;
        let mut dd = [0.0; 6];
        let mut transducer = |i: usize| {
            let v = self.k[i] * u[i];
            if t[i] > 0.0 {
                dd[i] = (v - s[i]) / t[i];
                s[i]
            } else {
                v
            }
        };
        let sum = transducer(0) + transducer(1);
        dd[2] = (sum - s[2]) / t[3];
        let w = t[2] * dd[2];
        let y = lead_lag(s[3], w, t[4], t[5], &mut dd[3]);
        let y = lead_lag(s[4], y, t[6], t[7], &mut dd[4]);
        let y = lead_lag(s[5], y, t[8], t[9], &mut dd[5]);
        if let Some(d) = d {
            d[..6].copy_from_slice(&dd);
        }
        stabilizer_output(y, vt, (self.lsmin, self.lsmax), (self.vcl, self.vcu))
    }
}

impl Sexs {
    pub const STATES: usize = 2;

    pub fn validate(&self) -> Result<(), ControlError> {
        let p = self;
        finite(&[
            ("TA/TB", p.ta_tb),
            ("TB", p.tb_s),
            ("K", p.k_pu),
            ("TE", p.te_s),
            ("EMIN", p.emin_pu),
            ("EMAX", p.emax_pu),
        ])?;
        need(p.ta_tb >= 0.0, "TA/TB", || format!("{} must not be negative", p.ta_tb))?;
        need(p.tb_s > 0.0, "TB", || format!("{} s must be positive", p.tb_s))?;
        need(p.k_pu > 0.0, "K", || format!("{} must be positive", p.k_pu))?;
        need(p.te_s >= 0.0, "TE", || format!("{} s must not be negative", p.te_s))?;
        need(p.emax_pu > p.emin_pu, "EMAX", || format!("EMAX {} must exceed EMIN {}", p.emax_pu, p.emin_pu))?;
        Ok(())
    }

    /// States [lead-lag, Efd] and Vref (without a stabilizer signal).
    pub fn init(&self, efd0: f64, vt0: f64) -> Result<([f64; 2], f64), ControlError> {
        need((self.emin_pu..=self.emax_pu).contains(&efd0), "EMAX/EMIN", || {
            format!("the initial field voltage {efd0:.4} pu is outside EMIN..EMAX = {}..{}", self.emin_pu, self.emax_pu)
        })?;
        let e0 = efd0 / self.k_pu;
        Ok(([e0, efd0], vt0 + e0))
    }

    fn lead_lag(&self, s: &[f64], e: f64) -> (f64, f64) {
        let dx = (e - s[0]) / self.tb_s;
        (s[0] + self.ta_tb * self.tb_s * dx, dx)
    }

    /// With TE = 0 the output stage is algebraic: Efd = K y limited.
    pub fn efd(&self, s: &[f64], vref: f64, vt: f64, vs: f64) -> f64 {
        if self.te_s > 0.0 {
            s[1].clamp(self.emin_pu, self.emax_pu)
        } else {
            (self.k_pu * self.lead_lag(s, vref - vt + vs).0).clamp(self.emin_pu, self.emax_pu)
        }
    }

    pub fn derivatives(&self, s: &[f64], vref: f64, vt: f64, vs: f64, d: &mut [f64]) {
        let (y, dx) = self.lead_lag(s, vref - vt + vs);
        d[0] = dx;
        // With TE = 0 the second state is unused (the output is algebraic).
        d[1] = if self.te_s > 0.0 {
            non_windup(s[1], (self.k_pu * y - s[1]) / self.te_s, self.emin_pu, self.emax_pu)
        } else {
            0.0
        };
    }
}

impl Ieeest {
    pub const STATES: usize = 7;

    pub fn validate(&self) -> Result<(), ControlError> {
        let p = self;
        need((1..=6).contains(&p.mode), "MODE", || format!("{} is not an IEEEST input (1 to 6)", p.mode))?;
        const A: [&str; 6] = ["A1", "A2", "A3", "A4", "A5", "A6"];
        const T: [&str; 6] = ["T1", "T2", "T3", "T4", "T5", "T6"];
        for (i, &v) in p.a.iter().enumerate() {
            finite(&[(A[i], v)])?;
            need(v >= 0.0, A[i], || format!("{v} must not be negative"))?;
        }
        for (i, &v) in p.t_s.iter().enumerate() {
            finite(&[(T[i], v)])?;
            need(v >= 0.0, T[i], || format!("{v} s must not be negative"))?;
        }
        finite(&[("KS", p.ks), ("LSMAX", p.lsmax), ("LSMIN", p.lsmin), ("VCU", p.vcu), ("VCL", p.vcl)])?;
        let [a1, a2, a3, a4, a5, a6] = p.a;
        let [t1, t2, t3, t4, t5, t6] = p.t_s;
        need(a2 > 0.0 || a1 >= 0.0, "A1", String::new)?;
        need(a4 > 0.0 || a6 == 0.0, "A6", || "A6 > 0 needs A4 > 0 (the filter would be improper)".into())?;
        need(a3 > 0.0 || a4 > 0.0 || a5 == 0.0, "A5", || {
            "A5 > 0 needs A3 or A4 > 0 (the filter would be improper)".into()
        })?;
        need(t2 > 0.0 || t1 == 0.0, "T1", || "T1 > 0 needs T2 > 0 (the lead-lag would be improper)".into())?;
        need(t4 > 0.0 || t3 == 0.0, "T3", || "T3 > 0 needs T4 > 0 (the lead-lag would be improper)".into())?;
        need(t6 > 0.0 || t5 == 0.0, "T6", || "T6 must be positive when T5 > 0 (a pure derivative)".into())?;
        need(p.lsmax > p.lsmin, "LSMAX", || format!("LSMAX {} must exceed LSMIN {}", p.lsmax, p.lsmin))?;
        Ok(())
    }

    /// States at steady state for input `u0`.
    pub fn init(&self, u0: f64) -> [f64; 7] {
        [u0, 0.0, u0, 0.0, u0, u0, self.ks * u0]
    }

    /// The output Vs for input `u` and terminal voltage `vt`, and (when
    /// `d` is given) the states' derivatives.
    pub fn eval(&self, s: &[f64], u: f64, vt: f64, d: Option<&mut [f64]>) -> f64 {
        let [a1, a2, a3, a4, a5, a6] = self.a;
        let [t1, t2, t3, t4, t5, t6] = self.t_s;
        let mut dd = [0.0; 7];
        // 1 / (1 + A1 s + A2 s^2)
        let y1 = if a2 > 0.0 {
            dd[0] = s[1];
            dd[1] = (u - a1 * s[1] - s[0]) / a2;
            s[0]
        } else if a1 > 0.0 {
            dd[0] = (u - s[0]) / a1;
            s[0]
        } else {
            u
        };
        // (1 + A5 s + A6 s^2) / (1 + A3 s + A4 s^2)
        let y2 = if a4 > 0.0 {
            let zdd = (y1 - a3 * s[3] - s[2]) / a4;
            dd[2] = s[3];
            dd[3] = zdd;
            s[2] + a5 * s[3] + a6 * zdd
        } else if a3 > 0.0 {
            dd[2] = (y1 - s[2]) / a3;
            s[2] + a5 * dd[2]
        } else {
            y1
        };
        let y3 = lead_lag(s[4], y2, t1, t2, &mut dd[4]);
        let y4 = lead_lag(s[5], y3, t3, t4, &mut dd[5]);
        let v = self.ks * y4;
        let y5 = if t6 > 0.0 {
            dd[6] = (v - s[6]) / t6;
            if t5 > 0.0 { t5 * dd[6] } else { s[6] }
        } else {
            v
        };
        if let Some(d) = d {
            d[..7].copy_from_slice(&dd);
        }
        stabilizer_output(y5, vt, (self.lsmin, self.lsmax), (self.vcl, self.vcu))
    }
}

impl Governor {
    pub fn name(&self) -> &'static str {
        match self {
            Governor::Tgov1(_) => "TGOV1",
            Governor::Gast(_) => "GAST",
            Governor::Ieeeg1(_) => "IEEEG1",
            Governor::Hygov(_) => "HYGOV",
            Governor::Ieesgo(_) => "IEESGO",
        }
    }
    pub fn n_states(&self) -> usize {
        match self {
            Governor::Tgov1(_) => Tgov1::STATES,
            Governor::Gast(_) => Gast::STATES,
            Governor::Ieeeg1(_) => Ieeeg1::STATES,
            Governor::Hygov(_) => Hygov::STATES,
            Governor::Ieesgo(_) => Ieesgo::STATES,
        }
    }
    pub fn validate(&self) -> Result<(), ControlError> {
        match self {
            Governor::Tgov1(p) => p.validate(),
            Governor::Gast(p) => p.validate(),
            Governor::Ieeeg1(p) => p.validate(),
            Governor::Hygov(p) => p.validate(),
            Governor::Ieesgo(p) => p.validate(),
        }
    }
    /// Its states and Pref (machine base) for Pm0 (machine base).
    pub fn init(&self, pm0_pu_m: f64) -> Result<(Vec<f64>, f64), ControlError> {
        match self {
            Governor::Tgov1(p) => p.init(pm0_pu_m).map(|(s, pref)| (s.to_vec(), pref)),
            Governor::Gast(p) => p.init(pm0_pu_m).map(|(s, pref)| (s.to_vec(), pref)),
            Governor::Ieeeg1(p) => p.init(pm0_pu_m).map(|(s, pref)| (s.to_vec(), pref)),
            Governor::Hygov(p) => p.init(pm0_pu_m).map(|(s, pref)| (s.to_vec(), pref)),
            Governor::Ieesgo(p) => p.init(pm0_pu_m).map(|(s, pref)| (s.to_vec(), pref)),
        }
    }
    /// Mechanical power, machine base (`pref` as [`Governor::init`] gave it).
    pub fn pm(&self, s: &[f64], pref: f64, domega_pu: f64) -> f64 {
        match self {
            Governor::Tgov1(p) => p.pm(s, domega_pu),
            Governor::Gast(p) => p.pm(s, domega_pu),
            Governor::Ieeeg1(p) => p.pm(s, domega_pu),
            Governor::Hygov(p) => p.pm(s, domega_pu),
            Governor::Ieesgo(p) => p.pm(s, pref, domega_pu),
        }
    }
    pub fn derivatives(&self, s: &[f64], pref: f64, domega_pu: f64, d: &mut [f64]) {
        match self {
            Governor::Tgov1(p) => p.derivatives(s, pref, domega_pu, d),
            Governor::Gast(p) => p.derivatives(s, pref, domega_pu, d),
            Governor::Ieeeg1(p) => p.derivatives(s, pref, domega_pu, d),
            Governor::Hygov(p) => p.derivatives(s, pref, domega_pu, d),
            Governor::Ieesgo(p) => p.derivatives(s, pref, domega_pu, d),
        }
    }
}

/// The IEEE type DC1 exciters of the NE-39 data set (Athay, Podmore and
/// Virmani 1979 / Pai 1989, as PST v3.0's datane.m lists them; the
/// generator at bus 39, the rest of the interconnection, has none): by
/// generator bus. KE as published there (signs as in that file).
pub fn ne39_ieeet1(bus: usize) -> Option<Ieeet1> {
    // bus, KA, TA, VRMAX, VRMIN, KE, TE, E1, SE(E1), E2, SE(E2), KF, TF
    type Row = (usize, f64, f64, f64, f64, f64, f64, f64, f64, f64, f64, f64, f64);
    const T: [Row; 9] = [
        (30, 5.0, 0.06, 5.0, -5.0, -0.05, 0.25, 1.7, 0.5, 3.0, 2.0, 0.04, 1.0),
        (31, 6.2, 0.05, 5.0, -5.0, 0.63, 0.41, 3.0, 0.66, 4.0, 0.88, 0.06, 0.5),
        (32, 5.0, 0.06, 5.0, -5.0, -0.02, 0.5, 3.0, 0.13, 4.0, 0.34, 0.08, 1.0),
        (33, 5.0, 0.06, 5.0, -5.0, -0.05, 0.5, 3.0, 0.08, 4.0, 0.31, 0.08, 1.0),
        (34, 40.0, 0.02, 10.0, -10.0, -0.04, 0.785, 3.0, 0.03, 4.0, 0.91, 0.03, 1.0),
        (35, 5.0, 0.02, 5.0, -5.0, 1.0, 0.471, 3.0, 0.08, 4.0, 0.25, 0.08, 1.25),
        (36, 40.0, 0.02, 6.5, -6.5, 1.0, 0.73, 3.0, 0.03, 4.0, 0.74, 0.03, 1.0),
        (37, 5.0, 0.02, 5.0, -5.0, -0.05, 0.528, 3.0, 0.09, 4.0, 0.28, 0.09, 1.26),
        (38, 40.0, 0.02, 10.5, -10.5, 1.0, 1.4, 3.0, 0.03, 4.0, 0.85, 0.03, 1.0),
    ];
    T.iter().find(|r| r.0 == bus).map(|&(_, ka, ta, vrmax, vrmin, ke, te, e1, se1, e2, se2, kf, tf)| Ieeet1 {
        tr_s: 0.0,
        ka_pu: ka,
        ta_s: ta,
        vrmax_pu: vrmax,
        vrmin_pu: vrmin,
        ke_pu: ke,
        te_s: te,
        kf_pu: kf,
        tf_s: tf,
        e1_pu: e1,
        se1,
        e2_pu: e2,
        se2,
    })
}

/// The TGOV1 added to every NE-39 machine by `controls = "ne39"`: typical
/// steam-unit values (5 % droop, 0.5 s gate, reheater lead-lag
/// (1 + 1 s)/(1 + 5 s), no turbine damping); the data set has no
/// governors, so these are stated choices, not data. The gate limits are
/// 0..1.5 pu of the machine's rating because the case's slack unit (G2,
/// bus 31) starts at 1.21 pu of its 560 MVA.
pub const NE39_TGOV1: Tgov1 =
    Tgov1 { r_pu: 0.05, t1_s: 0.5, vmax_pu: 1.5, vmin_pu: 0.0, t2_s: 1.0, t3_s: 5.0, dt_pu: 0.0 };

/// Which controls a run adds to its machines.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Preset {
    /// Constant Efd and Pm (the paper's study; the default).
    #[default]
    None,
    /// NE-39: the data set's IEEE type DC1 exciters ([`ne39_ieeet1`]) and a
    /// TGOV1 on every machine ([`NE39_TGOV1`]).
    Ne39,
    /// Only the NE-39 exciters.
    Ne39Exciters,
    /// Only the TGOV1 governors.
    Ne39Governors,
    /// What the case's DYR file has (IEEET1, TGOV1 records).
    Dyr,
}

impl Preset {
    pub fn name(self) -> &'static str {
        match self {
            Preset::None => "none",
            Preset::Ne39 => "ne39",
            Preset::Ne39Exciters => "ne39-exciters",
            Preset::Ne39Governors => "ne39-governors",
            Preset::Dyr => "dyr",
        }
    }

    pub fn parse(s: &str) -> Option<Preset> {
        [Preset::None, Preset::Ne39, Preset::Ne39Exciters, Preset::Ne39Governors, Preset::Dyr]
            .into_iter()
            .find(|p| p.name() == s)
    }

    /// The controls for `case` (generators matched by bus number); an
    /// NE-39 preset on a case whose generators are not NE-39's ten (buses
    /// 30 to 39) is refused.
    pub fn controls_checked(self, case: &crate::Case) -> Result<Controls, String> {
        if self == Preset::Dyr {
            // A DYR file without control records says "constant Efd and
            // Pm": that is what "dyr" (as the file says) runs. Without a
            // DYR file there is nothing to follow.
            if case.dyr_file.is_none() {
                return Err(format!(
                    "controls = 'dyr': case {} has no DYR file whose exciter, governor and stabilizer records could act",
                    case.name
                ));
            }
            return Ok(case.dyr_controls.clone());
        }
        if self != Preset::None {
            let mut buses: Vec<u32> = case.generator.iter().map(|g| g.bus).collect();
            buses.sort_unstable();
            if buses != (30..=39).collect::<Vec<u32>>() {
                return Err(format!(
                    "controls = '{}' is NE-39's data (generators at buses 30 to 39); case {} has generators at other buses",
                    self.name(),
                    case.name
                ));
            }
        }
        Ok(self.controls(case))
    }

    /// The controls for `case` (generators matched by bus number).
    pub fn controls(self, case: &crate::Case) -> Controls {
        let (exc, gov) = match self {
            Preset::None => (false, false),
            Preset::Dyr => return case.dyr_controls.clone(),
            Preset::Ne39 => (true, true),
            Preset::Ne39Exciters => (true, false),
            Preset::Ne39Governors => (false, true),
        };
        let mut c = Controls::default();
        for (g, unit) in case.generator.iter().enumerate() {
            if exc && let Some(e) = ne39_ieeet1(unit.bus as usize) {
                c.exciters.push((g, Exciter::Ieeet1(e)));
            }
            if gov {
                c.governors.push((g, Governor::Tgov1(NE39_TGOV1)));
            }
        }
        c
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The saturation passes through both of its points.
    #[test]
    fn quadratic_saturation_passes_through_its_points() {
        let (a, b) = quadratic_saturation(3.0, 0.08, 4.0, 0.31).unwrap();
        for (e, se) in [(3.0, 0.08), (4.0, 0.31)] {
            assert!((b * (e - a) * (e - a) / e - se).abs() < 1e-12, "{e}: {}", b * (e - a) * (e - a) / e);
        }
        assert_eq!(quadratic_saturation(1.0, 0.0, 2.0, 0.0).unwrap(), (0.0, 0.0));
        assert!(quadratic_saturation(2.0, 0.5, 1.0, 0.1).is_err());
        // A point at E = 0 disables saturation (kundur_full.dyr's EXDC2: E1 = 0, E2 = 1, SE(E2) = 1).
        assert_eq!(quadratic_saturation(0.0, 0.0, 1.0, 1.0).unwrap(), (0.0, 0.0));
    }

    /// TA = 0 bypasses the regulator's lag: the record validates, starts
    /// flat, and VR follows KA e at once (the field voltage's rate is then
    /// (KA e - KE Efd - SE) / TE from the first instant).
    #[test]
    fn a_zero_ta_bypasses_the_regulator_lag() {
        let e = Ieeet1 { ta_s: 0.0, ..ne39_ieeet1(30).unwrap() };
        e.validate().unwrap();
        let (s, vref) = e.init(2.1, 1.03).unwrap();
        let mut d = [1.0; 4];
        e.derivatives(&s, vref, 1.03, 0.0, &mut d);
        assert!(d.iter().all(|x| x.abs() < 1e-12), "{d:?}");
        // A step of the voltage error: VR jumps (within its limits), the state does not move.
        e.derivatives(&s, vref + 0.01, 1.03, 0.0, &mut d);
        let vr = (s[1] + e.ka_pu * 0.01).clamp(e.vrmin_pu, e.vrmax_pu);
        let sat = e.saturation().voltage(s[2]);
        assert_eq!(d[1], 0.0);
        assert!((d[2] - (vr - e.ke_pu * s[2] - sat) / e.te_s).abs() < 1e-12, "{d:?}");
        assert!(Ieeet1 { ta_s: -0.1, ..e }.validate().is_err());
    }

    /// At the initial point every derivative is zero (flat start).
    #[test]
    fn initial_points_are_equilibria() {
        for bus in 30..=38 {
            let e = ne39_ieeet1(bus).unwrap();
            e.validate().unwrap();
            let (s, vref) = e.init(2.1, 1.03).unwrap();
            let mut d = [1.0; 4];
            e.derivatives(&s, vref, 1.03, 0.0, &mut d);
            assert!(d.iter().all(|x| x.abs() < 1e-12), "bus {bus}: {d:?}");
        }
        let g = NE39_TGOV1;
        let (s, pref) = g.init(0.7).unwrap();
        let mut d = [1.0; 2];
        g.derivatives(&s, pref, 0.0, &mut d);
        assert_eq!(d, [0.0, 0.0]);
        assert_eq!(g.pm(&s, 0.0), 0.7);
        let g = TEST_GAST;
        let (s, pref) = g.init(0.7).unwrap();
        let mut d = [1.0; 3];
        g.derivatives(&s, pref, 0.0, &mut d);
        assert_eq!(d, [0.0; 3]);
        assert_eq!(g.pm(&s, 0.0), 0.7);
        let e = g.init(0.95).unwrap_err();
        assert_eq!(e.field, "AT");
    }

    /// SCRX against its block diagram: solid fed it is SEXS; bus fed it is
    /// SEXS times the terminal voltage; with a negative field current the
    /// bridge blocks and Efd = -rc/rfd Xad Ifd. The initial point (bus fed)
    /// is an equilibrium giving Efd0.
    #[test]
    fn scrx_is_sexs_times_vt_and_blocks_negative_field_current() {
        let sexs = Sexs { ta_tb: 0.1, tb_s: 10.0, k_pu: 100.0, te_s: 0.05, emin_pu: 0.0, emax_pu: 5.0 };
        let solid = Exciter::Scrx(Scrx { sexs, bus_fed: false, rc_rfd: 10.0 });
        let bus = Exciter::Scrx(Scrx { sexs, bus_fed: true, rc_rfd: 10.0 });
        let (efd0, vt0) = (2.1, 1.03);
        let (s0, vref) = bus.init(efd0, vt0, 0.0).unwrap();
        assert!((bus.efd(&s0, vref, vt0, 0.0, efd0) - efd0).abs() < 1e-12);
        let mut d = [1.0; 2];
        bus.derivatives(&s0, vref, vt0, 0.0, &mut d);
        assert!(d.iter().all(|x| x.abs() < 1e-12), "{d:?}");
        // Away from the initial point: the same states through each.
        let st = [0.03, 1.7];
        for vt in [0.4, 1.0, 1.1] {
            let e = sexs.efd(&st, vref, vt, 0.0);
            assert_eq!(solid.efd(&st, vref, vt, 0.0, 1.0), e);
            assert_eq!(bus.efd(&st, vref, vt, 0.0, 1.0), e * vt);
            let (mut a, mut b) = ([0.0; 2], [0.0; 2]);
            bus.derivatives(&st, vref, vt, 0.0, &mut a);
            sexs.derivatives(&st, vref, vt, 0.0, &mut b);
            assert_eq!(a, b);
        }
        assert_eq!(bus.efd(&st, vref, 1.0, 0.0, -0.2), 2.0);
        let blocked = Exciter::Scrx(Scrx { sexs, bus_fed: true, rc_rfd: 0.0 });
        assert_eq!(blocked.efd(&st, vref, 1.0, 0.0, -0.2), 0.0);
        let e = Scrx { sexs, bus_fed: true, rc_rfd: -1.0 }.validate().unwrap_err();
        assert_eq!(e.field, "rc/rfd");
    }

    /// ST2CUT against IEEEST, itself checked against its transfer function
    /// (above) and ANDES: with one input, no limits reached, a transducer
    /// lag T1, a washout s T3/(1 + s T4) and two lead-lags it is the IEEEST
    /// with A1 = T1, the same lead-lags and KS s T5/(1 + s T6), T5 = T3,
    /// T6 = T4: linear stages commute, so their step responses agree (to
    /// the integration error). The second input adds linearly; input 0 is
    /// none.
    #[test]
    fn st2cut_equals_ieeest_on_one_input_and_adds_its_second() {
        let st = St2cut {
            modes: [1, 1],
            k: [2.0, 0.0],
            t_s: [0.05, 0.1, 3.0, 3.0, 1.0, 0.2, 0.5, 0.1, 0.0, 0.0],
            lsmax: 10.0,
            lsmin: -10.0,
            vcu: 0.0,
            vcl: 0.0,
        };
        st.validate().unwrap();
        let ie = Ieeest {
            mode: 1,
            a: [0.05, 0.0, 0.0, 0.0, 0.0, 0.0],
            t_s: [1.0, 0.2, 0.5, 0.1, 3.0, 3.0],
            ks: 2.0,
            lsmax: 10.0,
            lsmin: -10.0,
            vcu: 0.0,
            vcl: 0.0,
        };
        ie.validate().unwrap();
        let u = 0.01;
        let (h, steps) = (1e-4, 40_000);
        let mut a = st.init([0.0, 0.0]);
        let mut b = ie.init(0.0);
        let mut worst = 0.0_f64;
        for _ in 0..steps {
            rk4(&mut a, h, 1, |x: &[f64; 6]| {
                let mut d = [0.0; 6];
                st.eval(x, [u, 0.0], 1.0, Some(&mut d));
                d
            });
            rk4(&mut b, h, 1, |x: &[f64; 7]| {
                let mut d = [0.0; 7];
                ie.eval(x, u, 1.0, Some(&mut d));
                d
            });
            worst = worst.max((st.eval(&a, [u, 0.0], 1.0, None) - ie.eval(&b, u, 1.0, None)).abs());
        }
        assert!(worst < 1e-9, "{worst}");
        // Superposition of the two inputs, and input 0 contributes nothing.
        let two = St2cut { k: [2.0, -0.7], ..st };
        let run = |p: St2cut, u: [f64; 2]| {
            let mut x = p.init([0.0, 0.0]);
            rk4(&mut x, 1e-3, 2_000, |y: &[f64; 6]| {
                let mut d = [0.0; 6];
                p.eval(y, u, 1.0, Some(&mut d));
                d
            });
            p.eval(&x, u, 1.0, None)
        };
        let both = run(two, [0.01, 0.03]);
        let sum = run(two, [0.01, 0.0]) + run(two, [0.0, 0.03]);
        assert!((both - sum).abs() < 1e-12, "{both} vs {sum}");
        assert!(St2cut { modes: [1, 7], ..st }.validate().unwrap_err().field == "MODE2");
        assert!(
            St2cut { t_s: [0.05, 0.1, 3.0, 0.0, 1.0, 0.2, 0.5, 0.1, 0.0, 0.0], ..st }.validate().unwrap_err().field
                == "T4"
        );
    }

    /// GAST data of the tests and the ANDES case (reference/andes_controls.py,
    /// "gast"): typical values (the PowerWorld/PSS/E defaults' order of
    /// magnitude), with AT below the largest output so the limit can bind.
    const TEST_GAST: Gast = Gast {
        r_pu: 0.05,
        t1_s: 0.4,
        t2_s: 0.1,
        t3_s: 3.0,
        at_pu: 0.9,
        kt_pu: 2.0,
        vmax_pu: 1.0,
        vmin_pu: -0.05,
        dturb_pu: 0.0,
    };

    /// GAST against its transfer function while neither the valve limits
    /// nor the temperature limit act: a speed step of -dw gives
    /// Pm(t) = Pm0 + (dw/R) (1 - (T1 e^{-t/T1} - T2 e^{-t/T2}) / (T1 - T2)),
    /// the step response of 1 / ((1 + s T1)(1 + s T2)). A larger step runs
    /// into the temperature limit: the output settles where
    /// x = AT + KT (AT - x), at AT.
    #[test]
    fn gast_step_response_matches_its_transfer_function_and_its_limit() {
        let g = Gast { dturb_pu: 0.3, ..TEST_GAST };
        let (s0, pref) = g.init(0.5).unwrap();
        let dw = -0.001; // demand rises by dw / R = 0.02 pu: far from AT
        let h = 1e-4;
        let (t1, t2) = (g.t1_s, g.t2_s);
        let f = |x: &[f64; 3]| {
            let mut d = [0.0; 3];
            g.derivatives(x, pref, dw, &mut d);
            d
        };
        let mut s = s0;
        let mut max_err = 0.0_f64;
        for step in 1..=50_000 {
            rk4(&mut s, h, 1, f);
            let t = step as f64 * h;
            let want = 0.5 + (-dw / g.r_pu) * (1.0 - (t1 * (-t / t1).exp() - t2 * (-t / t2).exp()) / (t1 - t2))
                - g.dturb_pu * dw;
            max_err = max_err.max((g.pm(&s, dw) - want).abs());
        }
        assert!(max_err < 1e-9, "{max_err}");
        // -5 % speed: a demand of 1.5 pu, above VMAX and AT; the
        // temperature loop holds the output at AT.
        let big = -0.05;
        let mut s = s0;
        rk4(&mut s, 1e-3, 100_000, |x: &[f64; 3]| {
            let mut d = [0.0; 3];
            g.derivatives(x, pref, big, &mut d);
            d
        });
        assert!((s[1] - g.at_pu).abs() < 1e-9, "{s:?}");
    }

    /// TGOV1 against its transfer function: a speed step of -dw gives, with
    /// no limit reached, Pm(t) = Pm0 + (dw/R) (1 - a e^{-t/T1} - b e^{-t/T3}),
    /// the step response of (1 + s T2) / ((1 + s T1)(1 + s T3)).
    #[test]
    fn tgov1_step_response_matches_its_transfer_function() {
        let g = NE39_TGOV1;
        let (mut s, pref) = g.init(0.5).unwrap();
        let dw = -0.001; // the machine slows: the gate opens by dw / R = 0.02 pu
        let h = 1e-4;
        let (t1, t2, t3) = (g.t1_s, g.t2_s, g.t3_s);
        let a = (t1 - t2) / (t1 - t3);
        let b = (t3 - t2) / (t3 - t1);
        let mut max_err = 0.0_f64;
        for step in 1..=100_000 {
            // RK4 on the two states.
            let f = |x: &[f64; 2]| {
                let mut d = [0.0; 2];
                g.derivatives(x, pref, dw, &mut d);
                d
            };
            let k1 = f(&s);
            let k2 = f(&[s[0] + 0.5 * h * k1[0], s[1] + 0.5 * h * k1[1]]);
            let k3 = f(&[s[0] + 0.5 * h * k2[0], s[1] + 0.5 * h * k2[1]]);
            let k4 = f(&[s[0] + h * k3[0], s[1] + h * k3[1]]);
            for i in 0..2 {
                s[i] += h / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i]);
            }
            let t = step as f64 * h;
            let want = 0.5 + (-dw / g.r_pu) * (1.0 - a * (-t / t1).exp() - b * (-t / t3).exp());
            max_err = max_err.max((g.pm(&s, dw) - want).abs());
        }
        assert!(max_err < 1e-9, "{max_err}");
    }

    /// The unit step response at t of N(s) / prod_k (1 + s T_k) (distinct
    /// T_k > 0) by partial fractions: N(0) + sum_k N(p_k) e^{p_k t} /
    /// (p_k T_k prod_{j != k} (1 + p_k T_j)), p_k = -1/T_k.
    fn step_response(num: impl Fn(f64) -> f64, t_k: &[f64], t: f64) -> f64 {
        let mut y = num(0.0);
        for (k, &tk) in t_k.iter().enumerate() {
            let p = -1.0 / tk;
            let den: f64 =
                t_k.iter().enumerate().filter(|&(j, _)| j != k).map(|(_, &tj)| 1.0 + p * tj).product::<f64>();
            y += num(p) * (p * t).exp() / (p * tk * den);
        }
        y
    }

    /// IEEEG1 against its transfer function: a speed step dw gives, with no
    /// limit reached, Pm - Pm0 = -K dw times the step response of
    /// (1 + s T2)/((1 + s T1)(1 + s T3)) sum_j (K_2j+1 + K_2j+2) / prod_{i<=j} (1 + s T_i+4),
    /// at every step over 20 s; then the rate and gate limits.
    #[test]
    fn ieeeg1_step_response_matches_its_transfer_function() {
        let g = Ieeeg1 {
            k_pu: 20.0,
            t1_s: 0.5,
            t2_s: 0.1,
            t3_s: 0.15,
            uo_pu_s: 10.0,
            uc_pu_s: -10.0,
            pmax_pu: 5.0,
            pmin_pu: 0.0,
            t_s: [0.3, 7.0, 0.6, 0.05],
            k: [0.2, 0.1, 0.25, 0.05, 0.2, 0.1, 0.05, 0.05],
        };
        g.validate().unwrap();
        let (s0, pref) = g.init(0.6).unwrap();
        let mut s = s0;
        let mut d = [1.0; 6];
        g.derivatives(&s, pref, 0.0, &mut d);
        assert!(d.iter().all(|x| x.abs() < 1e-15) && (g.pm(&s, 0.0) - 0.6).abs() < 1e-15, "flat: {d:?}");
        let dw = -1e-3;
        let h = 1e-3;
        let mut worst = 0.0_f64;
        for step in 1..=20_000 {
            rk4(&mut s, h, 1, |x| {
                let mut d = [0.0; 6];
                g.derivatives(x, pref, dw, &mut d);
                d
            });
            let t = step as f64 * h;
            let mut want = 0.6;
            for j in 0..4 {
                let mut poles = vec![g.t1_s, g.t3_s];
                poles.extend_from_slice(&g.t_s[..=j]);
                let c = g.k[2 * j] + g.k[2 * j + 1];
                want += -g.k_pu * dw * c * step_response(|x| 1.0 + x * g.t2_s, &poles, t);
            }
            worst = worst.max((g.pm(&s, dw) - want).abs());
        }
        assert!(worst < 1e-9, "{worst}");
        // A large step: the gate opens at UO at most and stops at PMAX.
        let q = Ieeeg1 { uo_pu_s: 0.1, pmax_pu: 0.7, ..g };
        let (mut s, pref) = q.init(0.6).unwrap();
        let mut d = [0.0; 6];
        q.derivatives(&s, pref, -0.1, &mut d);
        assert_eq!(d[1], 0.1, "rate limit");
        rk4(&mut s, 1e-3, 5_000, |x| {
            let mut d = [0.0; 6];
            q.derivatives(x, pref, -0.1, &mut d);
            d
        });
        assert!((s[1] - 0.7).abs() < 1e-3, "gate at PMAX: {}", s[1]);
        // (A large overspeed, so that the lead-lag's memory of the
        // underspeed is outweighed.)
        q.derivatives(&s, pref, 1.0, &mut d);
        assert!(d[1] < 0.0, "non-windup: leaves PMAX at once");
        for bad in [Ieeeg1 { uc_pu_s: 0.1, ..g }, Ieeeg1 { t1_s: 0.0, ..g }, Ieeeg1 { k: [0.0; 8], ..g }] {
            assert!(bad.validate().is_err(), "{bad:?}");
        }
        assert!(g.init(6.0).is_err(), "an initial gate above PMAX is refused");
    }

    /// HYGOV linearised: for a small speed step dw (1e-5 pu) the change of
    /// Pm follows -(At/R) dw times the step response of
    /// (1 + s Tr)(1 - s (q0 - qNL) TW) / ((1 + s Ta)(1 + s Tb)(1 + s Tg)(1 + s TW q0/2)),
    /// where (1 + s Ta)(1 + s Tb) R = r Tr Tf s^2 + (r + R) Tr s + R is the
    /// governor loop (filter, PI, droop) and the last two factors the gate
    /// servo and the water column (with its non-minimum-phase zero); within
    /// 1e-3 of the response's size (the neglected second-order terms).
    #[test]
    fn hygov_small_step_matches_its_linearised_transfer_function() {
        let g = Hygov {
            r_pu: 0.04,
            r_temp_pu: 0.5,
            tr_s: 5.0,
            tf_s: 0.05,
            tg_s: 0.5,
            velm_pu_s: 0.2,
            gmax_pu: 1.0,
            gmin_pu: 0.0,
            tw_s: 1.5,
            at_pu: 1.2,
            dturb_pu: 0.0,
            qnl_pu: 0.08,
        };
        g.validate().unwrap();
        let pm0 = 0.7;
        let (s0, nref) = g.init(pm0).unwrap();
        let mut d = [1.0; 4];
        g.derivatives(&s0, nref, 0.0, &mut d);
        assert!(d.iter().all(|x| x.abs() < 1e-15) && (g.pm(&s0, 0.0) - pm0).abs() < 1e-15, "flat: {d:?}");
        let q0 = s0[3];
        let (a2, a1, a0) = (g.r_temp_pu * g.tr_s * g.tf_s, (g.r_temp_pu + g.r_pu) * g.tr_s, g.r_pu);
        let disc = (a1 * a1 - 4.0 * a2 * a0).sqrt();
        let (p1, p2) = ((-a1 + disc) / (2.0 * a2), (-a1 - disc) / (2.0 * a2));
        let poles = [-1.0 / p1, -1.0 / p2, g.tg_s, g.tw_s * q0 / 2.0];
        let a = q0 - g.qnl_pu;
        let dw = 1e-5;
        let mut s = s0;
        let (mut worst, mut size) = (0.0_f64, 0.0_f64);
        for step in 1..=20_000 {
            rk4(&mut s, 1e-3, 1, |x| {
                let mut d = [0.0; 4];
                g.derivatives(x, nref, dw, &mut d);
                d
            });
            let t = step as f64 * 1e-3;
            let want =
                -(g.at_pu / g.r_pu) * dw * step_response(|x| (1.0 + x * g.tr_s) * (1.0 - x * a * g.tw_s), &poles, t);
            let got = g.pm(&s, dw) - pm0;
            worst = worst.max((got - want).abs());
            size = size.max(want.abs());
        }
        assert!(worst < 1e-3 * size, "{worst} against a response of {size}");
        // The water column: opening the gate first lowers the power.
        let mut s = s0;
        rk4(&mut s, 1e-3, 200, |x| {
            let mut d = [0.0; 4];
            g.derivatives(x, nref, -0.01, &mut d);
            d
        });
        assert!(s[2] > s0[2] && g.pm(&s, -0.01) < pm0, "gate {} power {}", s[2], g.pm(&s, -0.01));
        // The gate servo's velocity limit.
        let mut d = [0.0; 4];
        g.derivatives(&[0.0, 1.0, 0.2, 0.2], nref, 0.0, &mut d);
        assert_eq!(d[2], 0.2);
        for bad in [Hygov { r_temp_pu: 0.0, ..g }, Hygov { gmin_pu: 2.0, ..g }, Hygov { qnl_pu: 1.0, ..g }] {
            assert!(bad.validate().is_err(), "{bad:?}");
        }
    }

    /// Drive exciter `e` from its flat start with Vref stepped by `dv`
    /// (terminal `t` held) for `steps` of `h`, returning Efd - Efd0 at
    /// every step.
    fn exciter_step(e: &Exciter, efd0: f64, t: &Terminal, dv: f64, h: f64, steps: usize) -> Vec<f64> {
        let (s0, vref) = e.init_at(efd0, t, 0.0).unwrap();
        let n = s0.len();
        let mut d = vec![1.0; n];
        e.derivatives_at(Saturation::default(), &s0, vref, t, 0.0, &mut d);
        assert!(d.iter().all(|x| x.abs() < 1e-12), "{}: flat start {d:?}", e.name());
        assert!((e.efd_at(&s0, vref, t, 0.0) - efd0).abs() < 1e-12, "{}: initial Efd", e.name());
        let mut x = s0;
        let f = |x: &[f64]| {
            let mut d = vec![0.0; n];
            e.derivatives_at(Saturation::default(), x, vref + dv, t, 0.0, &mut d);
            d
        };
        let mut out = Vec::with_capacity(steps);
        for _ in 0..steps {
            let k1 = f(&x);
            let y: Vec<f64> = (0..n).map(|i| x[i] + 0.5 * h * k1[i]).collect();
            let k2 = f(&y);
            let y: Vec<f64> = (0..n).map(|i| x[i] + 0.5 * h * k2[i]).collect();
            let k3 = f(&y);
            let y: Vec<f64> = (0..n).map(|i| x[i] + h * k3[i]).collect();
            let k4 = f(&y);
            for i in 0..n {
                x[i] += h / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i]);
            }
            out.push(e.efd_at(&x, vref + dv, t, 0.0) - efd0);
        }
        out
    }

    fn worst_against(got: &[f64], h: f64, want: impl Fn(f64) -> f64) -> f64 {
        got.iter().enumerate().fold(0.0_f64, |a, (k, g)| a.max((g - want((k + 1) as f64 * h)).abs()))
    }

    const EXST1: Exst1 = Exst1 {
        tr_s: 0.02,
        vimax_pu: 0.2,
        vimin_pu: -0.2,
        tc_s: 1.0,
        tb_s: 10.0,
        ka_pu: 80.0,
        ta_s: 0.05,
        vrmax_pu: 8.0,
        vrmin_pu: -6.0,
        kc_pu: 0.05,
        kf_pu: 0.0,
        tf_s: 1.0,
    };

    /// EXST1 against KA (1 + s TC)/((1 + s TB)(1 + s TA)) for a Vref step
    /// (KF = 0, Vt held, limits not reached); then its input limit, its
    /// output limits Vt VRMIN .. Vt VRMAX - KC Ifd, and refused data.
    #[test]
    fn exst1_step_response_and_limits() {
        let e = Exciter::Exst1(EXST1);
        e.validate().unwrap();
        let t = Terminal::at(1.02, 2.0);
        let (dv, h) = (0.01, 1e-3);
        let got = exciter_step(&e, 2.0, &t, dv, h, 5_000);
        let p = EXST1;
        let worst =
            worst_against(&got, h, |x| p.ka_pu * dv * step_response(|s| 1.0 + s * p.tc_s, &[p.tb_s, p.ta_s], x));
        assert!(worst < 1e-9, "{worst}");
        // A large step: the input limit VIMAX caps the drive, and the output
        // stops at Vt VRMAX - KC Ifd while VR goes on.
        let big = exciter_step(&e, 2.0, &t, 5.0, h, 20_000);
        let top = 1.02 * 8.0 - 0.05 * 2.0 - 2.0;
        assert!((big.last().unwrap() - top).abs() < 1e-12, "{} against {top}", big.last().unwrap());
        let small_vt = Terminal::at(0.2, 2.0);
        let (s, vref) = e.init_at(2.0, &t, 0.0).unwrap();
        assert!((e.efd_at(&s, vref, &small_vt, 0.0) - (0.2 * 8.0 - 0.1)).abs() < 1e-12, "the ceiling falls with Vt");
        for bad in [Exst1 { ta_s: 0.0, ..p }, Exst1 { vimin_pu: 0.5, ..p }, Exst1 { tb_s: 0.0, ..p }] {
            assert!(bad.validate().is_err(), "{bad:?}");
        }
        assert!(e.init_at(9.0, &t, 0.0).is_err(), "an initial Efd above the ceiling is refused");
    }

    /// ESST1A against KA (1 + s TC)(1 + s TC1)/((1 + s TB)(1 + s TB1)(1 + s TA))
    /// (KF = 0, no field current limit); the field current limiter lowers
    /// Efd by KLR (Ifd - ILR) above ILR, VOS = 2 adds Vs after the
    /// regulator at once, VAMAX holds the regulator.
    #[test]
    fn esst1a_step_response_and_limits() {
        let p = Esst1a {
            vs_after_regulator: false,
            tr_s: 0.0,
            vimax_pu: 0.3,
            vimin_pu: -0.3,
            tc_s: 1.0,
            tb_s: 8.0,
            tc1_s: 0.2,
            tb1_s: 0.05,
            ka_pu: 100.0,
            ta_s: 0.04,
            vamax_pu: 8.0,
            vamin_pu: -6.0,
            vrmax_pu: 7.0,
            vrmin_pu: -5.0,
            kc_pu: 0.04,
            kf_pu: 0.0,
            tf_s: 1.0,
            klr_pu: 2.0,
            ilr_pu: 4.0,
        };
        let e = Exciter::Esst1a(p);
        e.validate().unwrap();
        let t = Terminal::at(1.0, 2.5);
        let (dv, h) = (0.005, 1e-3);
        let got = exciter_step(&e, 2.5, &t, dv, h, 5_000);
        let want = |x: f64| {
            p.ka_pu * dv * step_response(|s| (1.0 + s * p.tc_s) * (1.0 + s * p.tc1_s), &[p.tb_s, p.tb1_s, p.ta_s], x)
        };
        let worst = worst_against(&got, h, want);
        assert!(worst < 1e-9, "{worst}");
        // Field current 4.5 > ILR: the limiter takes 2 (4.5 - 4) = 1 pu off.
        let (s, vref) = e.init_at(2.5, &t, 0.0).unwrap();
        let hot = Terminal::at(1.0, 4.5);
        assert!((e.efd_at(&s, vref, &hot, 0.0) - 1.5).abs() < 1e-12);
        // The flat start with the limiter acting (Ifd0 = Efd0 = 4.4).
        let t44 = Terminal::at(1.0, 4.4);
        let got = exciter_step(&e, 4.4, &t44, 0.0, h, 10);
        assert!(got.iter().all(|x| x.abs() < 1e-12));
        // VOS = 2: the stabilizer's signal reaches Efd directly.
        let q = Exciter::Esst1a(Esst1a { vs_after_regulator: true, ..p });
        let (s, vref) = q.init_at(2.5, &t, 0.0).unwrap();
        assert!((q.efd_at(&s, vref, &t, 0.05) - 2.55).abs() < 1e-12);
        // VAMAX: the regulator's state stops at its limit.
        let mut s = s;
        s[3] = 8.0;
        let mut d = [0.0; 5];
        q.derivatives_at(Saturation::default(), &s, vref + 1.0, &t, 0.0, &mut d);
        assert_eq!(d[3], 0.0, "non-windup at VAMAX");
        for bad in
            [Esst1a { tc1_s: 0.2, tb1_s: 0.0, ..p }, Esst1a { vamax_pu: -7.0, ..p }, Esst1a { klr_pu: -1.0, ..p }]
        {
            assert!(bad.validate().is_err(), "{bad:?}");
        }
    }

    /// ESST3A: VB from the phasors as |KP e^{j THETAP} V + j (KI + KP e^{j THETAP} XL) I|
    /// (computed here with complex numbers) times FEX; with Vt, It and Ifd
    /// held, a Vref step gives Efd = VB VM with VM/VR the inner loop
    /// KM/(1 + s TM + KM KG VB) (gain KM/(1 + KM KG VB), time constant
    /// TM/(1 + KM KG VB)) after KA (1 + s TC)/((1 + s TB)(1 + s TA)).
    #[test]
    fn esst3a_power_source_and_step_response() {
        use nalgebra::Complex;
        let p = Esst3a {
            tr_s: 0.0,
            vimax_pu: 0.2,
            vimin_pu: -0.2,
            km_pu: 8.0,
            tc_s: 1.0,
            tb_s: 5.0,
            ka_pu: 20.0,
            ta_s: 0.02,
            vrmax_pu: 10.0,
            vrmin_pu: -10.0,
            kg_pu: 1.0,
            kp_pu: 6.0,
            ki_pu: 0.3,
            vbmax_pu: 8.0,
            kc_pu: 0.2,
            xl_pu: 0.08,
            vgmax_pu: 6.0,
            thetap_deg: 10.0,
            tm_s: 0.4,
            vmmax_pu: 1.0,
            vmmin_pu: 0.0,
        };
        let e = Exciter::Esst3a(p);
        e.validate().unwrap();
        let (v, i) = (Complex::new(0.95, 0.3), Complex::new(0.7, -0.2));
        let t = Terminal { vt: v.norm(), v: (v.re, v.im), i: (i.re, i.im), xad_ifd: 2.4 };
        let kp = Complex::from_polar(p.kp_pu, p.thetap_deg.to_radians());
        let ve = (kp * v + Complex::new(0.0, 1.0) * (p.ki_pu + kp * p.xl_pu) * i).norm();
        let vb = ve * fex(p.kc_pu * 2.4 / ve);
        assert!((p.vb(&t) - vb).abs() < 1e-12, "{} against {vb}", p.vb(&t));
        assert!((fex(0.433) - (0.75f64 - 0.433 * 0.433).sqrt()).abs() < 1e-3 && fex(1.2) == 0.0 && fex(-1.0) == 1.0);
        let (dv, h) = (0.002, 1e-4);
        let got = exciter_step(&e, 2.4, &t, dv, h, 30_000);
        let loop_gain = 1.0 + p.km_pu * p.kg_pu * vb;
        let want = |x: f64| {
            vb * p.km_pu / loop_gain
                * p.ka_pu
                * dv
                * step_response(|s| 1.0 + s * p.tc_s, &[p.tb_s, p.ta_s, p.tm_s / loop_gain], x)
        };
        let worst = worst_against(&got, h, want);
        assert!(worst < 1e-9, "{worst}");
        assert!(e.init_at(20.0, &t, 0.0).is_err(), "VM above VMMAX at the start is refused");
    }

    /// Stabilizer inputs 2 and 6 through their filters: a bus angle
    /// turning at a constant frequency offset df (pu) reads df once the
    /// filters settle (the washout of a ramp is a constant), also while the
    /// measured angle wraps at +-pi; a voltage ramp reads its slope.
    #[test]
    fn bus_frequency_and_voltage_derivative_inputs() {
        let omega_s = 2.0 * std::f64::consts::PI * 60.0;
        let df = 0.02;
        let theta0 = 3.0;
        let mut s = input_filter_init(2, theta0, 1.0);
        assert_eq!(filtered_input(2, &s, theta0, 1.0, omega_s, None), 0.0, "0 at rest");
        let h = 1e-4;
        let mut t = 0.0;
        let mut last = 0.0;
        for _ in 0..20_000 {
            // Forward Euler is enough here: the check is the settled value.
            let measured = (theta0 + omega_s * df * t + std::f64::consts::PI).rem_euclid(std::f64::consts::TAU)
                - std::f64::consts::PI;
            let mut d = [0.0; 2];
            last = filtered_input(2, &s, measured, 1.0, omega_s, Some(&mut d));
            s[0] += h * d[0];
            s[1] += h * d[1];
            t += h;
        }
        assert!(omega_s * df * t > 2.0 * std::f64::consts::TAU, "the angle wrapped a few times");
        assert!((last - df).abs() < 1e-3 * df, "read {last}, offset {df}");
        let mut v = input_filter_init(6, 0.0, 1.0);
        let slope = -0.5;
        let mut out = 0.0;
        for k in 0..5_000 {
            let vt = 1.0 + slope * k as f64 * h;
            let mut d = [0.0; 1];
            out = filtered_input(6, &v, 0.0, vt, omega_s, Some(&mut d));
            v[0] += h * d[0];
        }
        assert!((out - slope).abs() < 1e-2 * slope.abs(), "read {out}, slope {slope}");
    }

    /// Integrate `f` (d = f(x)) with RK4 for `steps` of `h`.
    fn rk4<const N: usize>(x: &mut [f64; N], h: f64, steps: usize, f: impl Fn(&[f64; N]) -> [f64; N]) {
        for _ in 0..steps {
            let k1 = f(x);
            let mut y = *x;
            for i in 0..N {
                y[i] = x[i] + 0.5 * h * k1[i];
            }
            let k2 = f(&y);
            for i in 0..N {
                y[i] = x[i] + 0.5 * h * k2[i];
            }
            let k3 = f(&y);
            for i in 0..N {
                y[i] = x[i] + h * k3[i];
            }
            let k4 = f(&y);
            for i in 0..N {
                x[i] += h / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i]);
            }
        }
    }

    /// SEXS against its transfer function: a step dv of Vref (Vt held)
    /// gives Efd(t) = Efd0 + K dv (1 - cb e^{-t/TB} - ce e^{-t/TE}), the
    /// step response of K (1 + s TA)/((1 + s TB)(1 + s TE)) by partial
    /// fractions; checked at every step over 5 s.
    #[test]
    fn sexs_step_response_matches_its_transfer_function() {
        let e = Sexs { ta_tb: 0.1, tb_s: 10.0, k_pu: 100.0, te_s: 0.05, emin_pu: -50.0, emax_pu: 50.0 };
        e.validate().unwrap();
        let (s0, vref) = e.init(2.0, 1.0).unwrap();
        let mut s = s0;
        let dv = 0.001;
        let (ta, tb, te, k) = (e.ta_tb * e.tb_s, e.tb_s, e.te_s, e.k_pu);
        // Partial fractions of (1 + s TA) / (s (1 + s TB)(1 + s TE)).
        let cb = (tb - ta) / (tb - te);
        let ce = (te - ta) / (te - tb);
        let h = 1e-4;
        let mut worst = 0.0_f64;
        for step in 1..=50_000 {
            rk4(&mut s, h, 1, |x| {
                let mut d = [0.0; 2];
                e.derivatives(x, vref + dv, 1.0, 0.0, &mut d);
                d
            });
            let t = step as f64 * h;
            let want = 2.0 + k * dv * (1.0 - cb * (-t / tb).exp() - ce * (-t / te).exp());
            worst = worst.max((e.efd(&s, vref + dv, 1.0, 0.0) - want).abs());
        }
        assert!(worst < 1e-9, "{worst}");
        // Limits: a large step stops at EMAX, and the output leaves the
        // limit as soon as its input turns (non-windup: nothing to unwind).
        let mut s = s0;
        rk4(&mut s, h, 20_000, |x| {
            let mut d = [0.0; 2];
            e.derivatives(x, vref + 5.0, 1.0, 0.0, &mut d);
            d
        });
        assert_eq!(e.efd(&s, vref + 5.0, 1.0, 0.0), 50.0);
        let mut d = [0.0; 2];
        e.derivatives(&s, vref - 5.0, 1.0, 0.0, &mut d);
        assert!(d[1] < 0.0, "non-windup: leaves the limit at once");
    }

    /// IEEEST against its transfer function with the lead-lags and the
    /// washout (A = 0): the step response of
    /// KS s T5 (1 + s T1)(1 + s T3)/((1 + s T2)(1 + s T4)(1 + s T6)) by
    /// partial fractions, at every step over 3 s; then the output limits,
    /// the voltage cut-off and refused data.
    #[test]
    fn ieeest_step_response_matches_its_transfer_function() {
        let p = Ieeest {
            mode: 1,
            a: [0.0; 6],
            t_s: [0.5, 0.1, 0.3, 0.05, 2.0, 2.0],
            ks: 10.0,
            lsmax: 1e3,
            lsmin: -1e3,
            vcu: 0.0,
            vcl: 0.0,
        };
        p.validate().unwrap();
        let mut s = p.init(0.0);
        let du = 0.001;
        let [t1, t2, t3, t4, t5, t6] = p.t_s;
        // Y(s)/U(s) = KS T5 s (1+sT1)(1+sT3) / ((1+sT2)(1+sT4)(1+sT6)); step
        // response = KS T5 sum over poles p_i = -1/T_i of residues.
        let poles = [(t2, 1.0 / t2), (t4, 1.0 / t4), (t6, 1.0 / t6)];
        let num = |x: f64| p.ks * t5 * (1.0 + x * t1) * (1.0 + x * t3);
        let want = |t: f64| -> f64 {
            poles
                .iter()
                .map(|&(ti, ai)| {
                    let x = -ai;
                    let den: f64 = poles.iter().filter(|q| q.0 != ti).map(|&(tj, _)| 1.0 + x * tj).product();
                    num(x) / (den * ti) * (-ai * t).exp()
                })
                .sum::<f64>()
                * du
        };
        let h = 1e-4;
        let mut worst = 0.0_f64;
        for step in 1..=30_000 {
            rk4(&mut s, h, 1, |x| {
                let mut d = [0.0; 7];
                p.eval(x, du, 1.0, Some(&mut d));
                d
            });
            let t = step as f64 * h;
            worst = worst.max((p.eval(&s, du, 1.0, None) - want(t)).abs());
        }
        assert!(worst < 1e-9, "{worst}");
        // Limits and cut-off.
        let q = Ieeest { lsmax: 0.01, lsmin: -0.01, vcu: 1.2, vcl: 0.8, ..p };
        let s = q.init(0.0);
        assert_eq!(q.eval(&s, 1.0, 1.0, None), 0.01);
        assert_eq!(q.eval(&s, 1.0, 1.3, None), 0.0);
        assert_eq!(q.eval(&s, 1.0, 0.7, None), 0.0);
        for bad in
            [Ieeest { mode: 7, ..p }, Ieeest { t_s: [0.5, 0.0, 0.3, 0.05, 2.0, 2.0], ..p }, Ieeest { lsmin: 2e3, ..p }]
        {
            assert!(bad.validate().is_err(), "{bad:?}");
        }
    }

    /// ESDC1A with TB = TC (its lead-lag is 1) or TB = 0 (bypassed) is
    /// IEEET1 step for step; with a lag-lead it starts at the same flat
    /// point and moves more slowly after a Vref step.
    #[test]
    fn esdc1a_is_ieeet1_with_a_lead_lag() {
        let dc = ne39_ieeet1(34).unwrap();
        let t1 = Exciter::Ieeet1(dc);
        let step = |e: &Exciter| {
            let (mut s, vref) = e.init(2.0, 1.02, 0.0).unwrap();
            let n = s.len();
            let mut out = Vec::new();
            for _ in 0..2000 {
                let mut k1 = vec![0.0; n];
                e.derivatives(&s, vref + 0.01, 1.02, 0.0, &mut k1);
                for i in 0..n {
                    s[i] += 1e-3 * k1[i];
                }
                out.push(e.efd(&s, vref + 0.01, 1.02, 0.0, 0.0));
            }
            out
        };
        let base = step(&t1);
        for (tb, tc) in [(0.0, 0.0), (2.0, 2.0)] {
            let e = Exciter::Esdc1a(Esdc1a { dc, tb_s: tb, tc_s: tc, limits_times_vt: false });
            e.validate().unwrap();
            let got = step(&e);
            let worst = got.iter().zip(&base).fold(0.0_f64, |a, (x, y)| a.max((x - y).abs()));
            assert!(worst < 1e-12, "TB = {tb}, TC = {tc}: {worst}");
        }
        let lagged = step(&Exciter::Esdc1a(Esdc1a { dc, tb_s: 10.0, tc_s: 1.0, limits_times_vt: false }));
        assert!((lagged[0] - base[0]).abs() < 1e-3 && lagged[500] < base[500], "{} vs {}", lagged[500], base[500]);
        assert!(Esdc1a { dc, tb_s: 0.0, tc_s: 1.0, limits_times_vt: false }.validate().is_err());
        // ESDC2A: the limits scale with Vt (at Vt = 0.5 the regulator stops at VRMAX / 2).
        let tight = Ieeet1 { vrmax_pu: 2.0, vrmin_pu: -2.0, ..dc };
        let e2 = Esdc1a { dc: tight, tb_s: 0.0, tc_s: 0.0, limits_times_vt: true };
        let (mut s, vref) = e2.init(1.0, 1.0).unwrap();
        for _ in 0..20_000 {
            let mut d = [0.0; 5];
            e2.derivatives(&s, vref + 1.0, 0.5, 0.0, &mut d);
            for i in 0..5 {
                s[i] += 1e-4 * d[i];
            }
        }
        // An explicit step can carry the state past the limit by one
        // step's increment (the derivative stops only at the limit); what
        // acts is the limited value. Projecting the state back after each
        // step was tried and moved the ANDES comparisons further off
        // (8.0e-5 to 1.3e-4 rad), so it is not done.
        assert!((s[1].min(1.0) - 1.0).abs() < 1e-12 && s[1] >= 1.0, "VR {} at VRMAX Vt = 1.0", s[1]);
        let mut d = [0.0; 5];
        e2.derivatives(&s, vref + 1.0, 0.5, 0.0, &mut d);
        assert_eq!(d[1], 0.0, "held at the limit");
    }

    /// IEEET1 with the terminal voltage held (no machine), no saturation
    /// and wide limits: a step of Vref by dv moves Efd by KA dv / KE in
    /// steady state (the final-value theorem on KA / ((1 + s TA)(KE + s TE))
    /// with the rate feedback, which vanishes in steady state); checked
    /// after 20 s.
    #[test]
    fn ieeet1_step_settles_at_the_final_value() {
        let e = Ieeet1 {
            tr_s: 0.0,
            ka_pu: 5.0,
            ta_s: 0.06,
            vrmax_pu: 50.0,
            vrmin_pu: -50.0,
            ke_pu: 1.0,
            te_s: 0.5,
            kf_pu: 0.04,
            tf_s: 1.0,
            e1_pu: 1.0,
            se1: 0.0,
            e2_pu: 2.0,
            se2: 0.0,
        };
        let (mut s, vref) = e.init(1.5, 1.0).unwrap();
        let dv = 0.01;
        let h = 1e-4;
        for _ in 0..200_000 {
            let f = |x: &[f64; 4]| {
                let mut d = [0.0; 4];
                e.derivatives(x, vref + dv, 1.0, 0.0, &mut d);
                d
            };
            let k1 = f(&s);
            let mut x2 = s;
            let mut x3 = s;
            let mut x4 = s;
            for i in 0..4 {
                x2[i] = s[i] + 0.5 * h * k1[i];
            }
            let k2 = f(&x2);
            for i in 0..4 {
                x3[i] = s[i] + 0.5 * h * k2[i];
            }
            let k3 = f(&x3);
            for i in 0..4 {
                x4[i] = s[i] + h * k3[i];
            }
            let k4 = f(&x4);
            for i in 0..4 {
                s[i] += h / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i]);
            }
        }
        // Open terminal voltage (Vt fixed): Efd = KA dv / KE more than before
        // (the rate feedback vanishes in steady state).
        let want = 1.5 + e.ka_pu * dv / e.ke_pu;
        assert!((Ieeet1::efd(&s) - want).abs() < 1e-6, "{} vs {want}", Ieeet1::efd(&s));
    }
}
