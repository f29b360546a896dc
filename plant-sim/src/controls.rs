//! Machine controls: excitation systems (field voltage Efd from the
//! terminal voltage) and turbine-governors (mechanical power Pm from the
//! speed), as PSS/E defines them (docs/models.md, "Controls").
//!
//! Each model is a few states appended to the plant's state vector after
//! the machines' own. It is initialised from the power-flow point (Efd0,
//! Vt0, Pm0), so a flat run stays flat: its reference (Vref, Pref) is
//! whatever makes every derivative zero there.

/// Which generator (index into `case.generator`) a control belongs to.
#[derive(Debug, Clone, PartialEq)]
pub struct Controls {
    pub exciters: Vec<(usize, Exciter)>,
    pub governors: Vec<(usize, Governor)>,
}

impl Default for Controls {
    fn default() -> Self {
        Controls { exciters: Vec::new(), governors: Vec::new() }
    }
}

impl Controls {
    pub fn is_empty(&self) -> bool {
        self.exciters.is_empty() && self.governors.is_empty()
    }
}

/// An excitation system.
#[derive(Debug, Clone, PartialEq)]
pub enum Exciter {
    Ieeet1(Ieeet1),
}

/// A turbine-governor.
#[derive(Debug, Clone, PartialEq)]
pub enum Governor {
    Tgov1(Tgov1),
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
    if se1 == 0.0 && se2 == 0.0 {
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

impl Ieeet1 {
    pub const STATES: usize = 4;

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
        need(p.ta_s > 0.0, "TA", || format!("{} s must be positive", p.ta_s))?;
        need(p.te_s > 0.0, "TE", || format!("{} s must be positive", p.te_s))?;
        need(p.tf_s > 0.0, "TF", || format!("{} s must be positive", p.tf_s))?;
        need(p.kf_pu >= 0.0, "KF", || format!("{} must not be negative", p.kf_pu))?;
        need(p.vrmax_pu > p.vrmin_pu, "VRMAX", || format!("VRMAX {} must exceed VRMIN {}", p.vrmax_pu, p.vrmin_pu))?;
        quadratic_saturation(p.e1_pu, p.se1, p.e2_pu, p.se2)?;
        Ok(())
    }

    /// SE(Efd) Efd, the saturation voltage.
    fn saturation(&self, efd: f64) -> f64 {
        let (a, b) = quadratic_saturation(self.e1_pu, self.se1, self.e2_pu, self.se2).unwrap_or((0.0, 0.0));
        if b > 0.0 && efd > a { b * (efd - a).powi(2) } else { 0.0 }
    }

    /// States [Vc, VR, Efd, xf] and Vref at the initial point.
    pub fn init(&self, efd0: f64, vt0: f64) -> Result<([f64; 4], f64), ControlError> {
        let vr0 = self.ke_pu * efd0 + self.saturation(efd0);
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
        let (vc, vr, efd, xf) = (s[0], s[1], s[2], s[3]);
        // With TR = 0 the transducer is algebraic: Vc follows Vt (its state is kept equal).
        let vc_now = if self.tr_s > 0.0 { vc } else { vt };
        d[0] = if self.tr_s > 0.0 { (vt - vc) / self.tr_s } else { 0.0 };
        let vf = self.kf_pu / self.tf_s * (efd - xf);
        let dvr = (self.ka_pu * (vref - vc_now + vs - vf) - vr) / self.ta_s;
        d[1] = non_windup(vr, dvr, self.vrmin_pu, self.vrmax_pu);
        d[2] = (vr.clamp(self.vrmin_pu, self.vrmax_pu) - self.ke_pu * efd - self.saturation(efd)) / self.te_s;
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
        need((self.vmin_pu..=self.vmax_pu).contains(&pm0_pu_m), "VMAX/VMIN", || {
            format!(
                "the initial mechanical power {pm0_pu_m:.4} pu (machine base) is outside VMIN..VMAX = {}..{}",
                self.vmin_pu, self.vmax_pu
            )
        })?;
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

/// A non-windup (anti-windup) limiter on an integrating state: at a limit
/// the state stops moving outward.
fn non_windup(x: f64, dx: f64, lo: f64, hi: f64) -> f64 {
    if (x >= hi && dx > 0.0) || (x <= lo && dx < 0.0) { 0.0 } else { dx }
}

impl Exciter {
    pub fn name(&self) -> &'static str {
        match self {
            Exciter::Ieeet1(_) => "IEEET1",
        }
    }
    pub fn n_states(&self) -> usize {
        match self {
            Exciter::Ieeet1(_) => Ieeet1::STATES,
        }
    }
    pub fn validate(&self) -> Result<(), ControlError> {
        match self {
            Exciter::Ieeet1(p) => p.validate(),
        }
    }
}

impl Governor {
    pub fn name(&self) -> &'static str {
        match self {
            Governor::Tgov1(_) => "TGOV1",
        }
    }
    pub fn n_states(&self) -> usize {
        match self {
            Governor::Tgov1(_) => Tgov1::STATES,
        }
    }
    pub fn validate(&self) -> Result<(), ControlError> {
        match self {
            Governor::Tgov1(p) => p.validate(),
        }
    }
}

/// The IEEE type DC1 exciters of the NE-39 data set (Athay, Podmore and
/// Virmani 1979 / Pai 1989, as PST v3.0's datane.m lists them; the
/// generator at bus 39, the rest of the interconnection, has none): by
/// generator bus. KE as published there (signs as in that file).
pub fn ne39_ieeet1(bus: usize) -> Option<Ieeet1> {
    // bus, KA, TA, VRMAX, VRMIN, KE, TE, E1, SE(E1), E2, SE(E2), KF, TF
    const T: [(usize, f64, f64, f64, f64, f64, f64, f64, f64, f64, f64, f64, f64); 9] = [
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
            if case.dyr_controls.is_empty() {
                return Err(format!(
                    "controls = 'dyr': case {} has no exciter or governor records (IEEET1, TGOV1) in a DYR file",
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
