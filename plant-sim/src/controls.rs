//! Machine controls: excitation systems (field voltage Efd from the
//! terminal voltage) and turbine-governors (mechanical power Pm from the
//! speed), as PSS/E defines them (docs/models.md, "Controls").
//!
//! Each model is a few states appended to the plant's state vector after
//! the machines' own. It is initialised from the power-flow point (Efd0,
//! Vt0, Pm0), so a flat run stays flat: its reference (Vref, Pref) is
//! whatever makes every derivative zero there.

mod compensator;
mod exciter;
mod governor;
pub mod params;
mod stabilizer;
pub use compensator::Ieeevc;
pub use exciter::*;
pub use governor::*;
pub use stabilizer::*;

/// The models whose DYR constants are declared in one table each
/// ([`params::Param`]): the reader's field order, the validation messages
/// and docs/psse.md's tables come from these (a test keeps the page equal).
pub fn declared_models() -> Vec<(&'static str, &'static [params::Param])> {
    vec![
        ("IEEET1", &Ieeet1::PARAMS),
        ("IEEET2", &Ieeet2::PARAMS),
        ("ESDC1A", &Esdc1a::PARAMS),
        ("SEXS", &Sexs::PARAMS),
        ("SCRX", &Scrx::PARAMS),
        ("EXST1", &Exst1::PARAMS),
        ("ESST1A", &Esst1a::PARAMS),
        ("ESST3A", &Esst3a::PARAMS),
        ("TGOV1", &Tgov1::PARAMS),
        ("GAST", &Gast::PARAMS),
        ("IEEEG1", &Ieeeg1::PARAMS),
        ("HYGOV", &Hygov::PARAMS),
        ("IEESGO", &Ieesgo::PARAMS),
        ("GGOV1", &Ggov1::PARAMS),
        ("IEEEST", &Ieeest::PARAMS),
        ("ST2CUT", &St2cut::PARAMS),
        ("STAB2A", &Stab2a::PARAMS),
        ("ESAC1A", &Esac1a::PARAMS),
        ("EXAC1", &Esac1a::EXAC1_PARAMS),
        ("ESST4B", &Esst4b::PARAMS),
        ("PSS2A", &Pss2a::PARAMS),
        ("PSS2B", &Pss2a::PSS2B_PARAMS),
        ("IEEEVC", &Ieeevc::PARAMS),
    ]
}

/// How a DC exciter's VRMAX = 0 and KE = 0 (IEEET1, IEEET2, ESDC1A,
/// ESDC2A, EXDC2, IEEEX1) are read.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum DcZeros {
    /// Computed at the start, as PSS/E does (its PAGV2 section 15.2.4, as
    /// OpenIPSL's PSS/E-verified `calculate_dc_exciter_params` writes it):
    /// VRMAX = 0 becomes SE(E2) E2 when KE <= 0, SE(E2) + KE when KE > 0,
    /// with VRMIN = -VRMAX; then KE = 0 becomes VRMAX/(10 Efd0) - SE(Efd0),
    /// which starts the regulator at a tenth of its ceiling.
    #[default]
    Psse,
    /// As ANDES 2.0.0 reads them: KE = 0 is a zero gain, and VRMAX = 0
    /// means no upper limit (999 pu) for IEEET1, IEEET2 and ESDC2A (for
    /// ESDC1A, EXDC2 and IEEEX1 a limit of 0).
    Andes,
}

/// The VRMAX that stands for "no upper limit" (ANDES's value).
pub const VRMAX_NONE_PU: f64 = 999.0;

impl DcZeros {
    /// Apply the rule to a DC exciter's data at initial field voltage
    /// `efd0`; `andes_unlimited`: whether ANDES reads this model's VRMAX = 0
    /// as no limit.
    fn apply(self, dc: &mut Ieeet1, efd0: f64, andes_unlimited: bool) {
        match self {
            DcZeros::Psse => {
                let sat = dc.saturation();
                // SE(E) as a factor (SE(E) E is the saturation voltage).
                let se = |e: f64| if e > 0.0 { sat.voltage(e) / e } else { 0.0 };
                if dc.vrmax_pu == 0.0 {
                    let (e2, se2) = (dc.e2_pu, dc.se2);
                    dc.vrmax_pu = if dc.ke_pu <= 0.0 { se2 * e2 } else { se2 + dc.ke_pu };
                    dc.vrmin_pu = -dc.vrmax_pu;
                }
                if dc.ke_pu == 0.0 && efd0 > 0.0 {
                    dc.ke_pu = dc.vrmax_pu / (10.0 * efd0) - se(efd0);
                }
            }
            DcZeros::Andes => {
                if dc.vrmax_pu == 0.0 && andes_unlimited {
                    dc.vrmax_pu = VRMAX_NONE_PU;
                }
            }
        }
    }
}

/// Which generator (index into `case.generator`) a control belongs to.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Controls {
    pub exciters: Vec<(usize, Exciter)>,
    pub governors: Vec<(usize, Governor)>,
    pub stabilizers: Vec<(usize, Stabilizer)>,
    /// Load compensators (IEEEVC): what the machine's exciter senses.
    pub compensators: Vec<(usize, Ieeevc)>,
}

impl Controls {
    pub fn is_empty(&self) -> bool {
        self.exciters.is_empty()
            && self.governors.is_empty()
            && self.stabilizers.is_empty()
            && self.compensators.is_empty()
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
    Esst4b(Esst4b),
    Esac1a(Esac1a),
    /// PSS/E EXAC1 (IEEE 1981 type AC1): ESAC1A with VA's limits equal to VR's.
    Exac1(Esac1a),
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

/// The exciter voltage VE behind a rectifier that delivers field voltage
/// `efd` at loading `kc_ifd` = KC Ifd: the inverse of Efd = VE FEX(KC Ifd/VE)
/// (AC exciters' initialisation), region by region of FEX; `None` where no
/// VE gives `efd` (the rectifier cannot supply it).
pub fn inverse_fex(efd: f64, kc_ifd: f64) -> Option<f64> {
    if kc_ifd <= 0.0 {
        return Some(efd);
    }
    let i = kc_ifd;
    // (VE for the region, the region's IN range)
    let candidates = [
        (efd + 0.577 * i, 0.0, 0.433),
        (((efd * efd + i * i) / 0.75).sqrt(), 0.433, 0.75),
        (efd / 1.732 + i, 0.75, 1.0),
    ];
    candidates.into_iter().find(|&(ve, lo, hi)| ve > 0.0 && i / ve > lo - 1e-12 && i / ve <= hi + 1e-12).map(|c| c.0)
}

/// A compound (potential and current) rectifier source (ESST3A, ESST4B):
/// VE = |KP e^{j THETAP} V + j (KI + KP e^{j THETAP} XL) I| at terminal `t`,
/// IN = KC Ifd/VE, VB = min(VE FEX(IN), VBMAX).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CompoundSource {
    pub kp_pu: f64,
    pub thetap_deg: f64,
    pub ki_pu: f64,
    pub xl_pu: f64,
    pub kc_pu: f64,
    pub vbmax_pu: f64,
}

impl CompoundSource {
    /// Its declared constants, shared by the two models' tables.
    pub const KI: params::Param = params::p("KI", "pu", params::Rule::NonNegative, "compound (current) circuit gain");
    pub const VBMAX: params::Param = params::p("VBMAX", "pu", params::Rule::Positive, "power source voltage maximum");
    pub const KC: params::Param =
        params::p("KC", "pu", params::Rule::NonNegative, "rectifier loading factor (commutating reactance)");
    pub const XL: params::Param =
        params::p("XL", "pu", params::Rule::NonNegative, "reactance of the potential source's feed");
    pub const THETAP: params::Param = params::p("THETAP", "deg", params::Rule::Any, "potential circuit phase angle");

    /// VB at terminal `t`.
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
}

/// The sensing lag's output (Vt itself when TR = 0) and derivative.
fn sensed(s0: f64, vt: f64, tr: f64) -> (f64, f64) {
    if tr > 0.0 { (s0, (vt - s0) / tr) } else { (vt, 0.0) }
}

/// A power system stabilizer (its output Vs enters the exciter's summing point).
#[derive(Debug, Clone, PartialEq)]
pub enum Stabilizer {
    Ieeest(Ieeest),
    St2cut(St2cut),
    Stab2a(Stab2a),
    /// PSS2A, or PSS2B (its `pss2b` flag).
    Pss2a(Pss2a),
}

/// A turbine-governor.
#[derive(Debug, Clone, PartialEq)]
pub enum Governor {
    Tgov1(Tgov1),
    Gast(Gast),
    Ieeeg1(Ieeeg1),
    Hygov(Hygov),
    Ieesgo(Ieesgo),
    Ggov1(Ggov1),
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

/// The quadratic saturation through two points, SE(E) E = B (E - A)^2 for
/// E > A (PSS/E's convention): (A, B), or (0, 0) for none.
pub fn quadratic_saturation(e1: f64, se1: f64, e2: f64, se2: f64) -> Result<(f64, f64), ControlError> {
    // No saturation: SE(E1) = SE(E2) = 0, or a point at E = 0 (PSS/E and
    // ANDES data disable saturation so: ANDES's ExcQuadSat gives A = B = 0
    // for E1 = 0 or E2 = 0; docs/psse.md).
    if (se1 == 0.0 && se2 == 0.0) || e1 == 0.0 || e2 == 0.0 {
        return Ok((0.0, 0.0));
    }
    // Points given high one first (IEEE 421.5's sample AC1A data lists
    // E1 = 4.18 before E2 = 3.14) define the same curve.
    let (e1, se1, e2, se2) = if e1 > e2 { (e2, se2, e1, se1) } else { (e1, se1, e2, se2) };
    need(e1 > 0.0 && e2 > e1, "E1, E2", || format!("need two different positive points (E1 = {e1}, E2 = {e2})"))?;
    need(se1 >= 0.0 && se2 > se1, "SE(E1), SE(E2)", || {
        format!("the saturation factor must grow with the voltage (SE = {se1} at {e1} pu, {se2} at {e2} pu)")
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
    /// A DC exciter's VRMAX = 0 and KE = 0 resolved by `rule` at initial
    /// field voltage `efd0` (other models are left as they are).
    pub fn resolve_zeros(&mut self, rule: DcZeros, efd0: f64) {
        match self {
            Exciter::Ieeet1(p) => rule.apply(p, efd0, true),
            Exciter::Ieeet2(p) => rule.apply(&mut p.t1, efd0, true),
            Exciter::Esdc1a(p) => {
                let unlimited = p.limits_times_vt;
                rule.apply(&mut p.dc, efd0, unlimited)
            }
            Exciter::Exdc2(p) | Exciter::Ieeex1(p) => rule.apply(&mut p.dc, efd0, false),
            _ => {}
        }
    }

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
            Exciter::Esst4b(_) => "ESST4B",
            Exciter::Esac1a(_) => "ESAC1A",
            Exciter::Exac1(_) => "EXAC1",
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
            Exciter::Esst4b(_) => Esst4b::STATES,
            Exciter::Esac1a(_) | Exciter::Exac1(_) => Esac1a::STATES,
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
            Exciter::Esst4b(p) => p.validate(),
            Exciter::Esac1a(p) | Exciter::Exac1(p) => p.validate(),
        }
    }
    /// Whether its output depends on the machine's field current.
    pub fn needs_field_current(&self) -> bool {
        matches!(
            self,
            Exciter::Scrx(_)
                | Exciter::Exst1(_)
                | Exciter::Esst1a(_)
                | Exciter::Esst3a(_)
                | Exciter::Esst4b(_)
                | Exciter::Esac1a(_)
                | Exciter::Exac1(_)
        )
    }
    /// Whether it uses the terminal voltage and current phasors (not only |Vt|).
    pub fn needs_phasors(&self) -> bool {
        matches!(self, Exciter::Esst3a(_) | Exciter::Esst4b(_))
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
            Exciter::Esst4b(p) => p.init(efd0, t).map(|(s, vref)| (s.to_vec(), vref - vs0)),
            Exciter::Esac1a(p) | Exciter::Exac1(p) => p.init(efd0, t).map(|(s, vref)| (s.to_vec(), vref - vs0)),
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
            Exciter::Esst4b(p) => p.efd(s, vref, t, vs),
            Exciter::Esac1a(p) | Exciter::Exac1(p) => p.efd(s, t),
        }
    }
    /// Its saturation curve (none for SEXS), for [`derivatives_with`](Self::derivatives_with).
    pub fn saturation(&self) -> Saturation {
        match self {
            Exciter::Ieeet1(p) => p.saturation(),
            Exciter::Esdc1a(p) | Exciter::Exdc2(p) | Exciter::Ieeex1(p) => p.dc.saturation(),
            Exciter::Ieeet2(p) => p.saturation(),
            Exciter::Esac1a(p) | Exciter::Exac1(p) => p.saturation(),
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
            Exciter::Esst4b(p) => p.derivatives(s, vref, t, vs, d),
            Exciter::Esac1a(p) | Exciter::Exac1(p) => p.derivatives(sat, s, vref, t, vs, d),
        }
    }
}

impl Stabilizer {
    pub fn name(&self) -> &'static str {
        match self {
            Stabilizer::Ieeest(_) => "IEEEST",
            Stabilizer::St2cut(_) => "ST2CUT",
            Stabilizer::Stab2a(_) => "STAB2A",
            Stabilizer::Pss2a(p) => p.name(),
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
            Stabilizer::Pss2a(p) => p.n_states(),
        }
    }
    /// Its input codes (IEEEST's one, ST2CUT's two).
    pub fn modes(&self) -> &[u8] {
        match self {
            Stabilizer::Ieeest(p) => std::slice::from_ref(&p.mode),
            Stabilizer::St2cut(p) => &p.modes,
            Stabilizer::Stab2a(_) => &[Stab2a::MODE],
            Stabilizer::Pss2a(p) => {
                if p.modes[1] == 0 {
                    &p.modes[..1]
                } else {
                    &p.modes
                }
            }
        }
    }
    pub fn validate(&self) -> Result<(), ControlError> {
        match self {
            Stabilizer::Ieeest(p) => p.validate(),
            Stabilizer::St2cut(p) => p.validate(),
            Stabilizer::Stab2a(p) => p.validate(),
            Stabilizer::Pss2a(p) => p.validate(),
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

impl Governor {
    pub fn name(&self) -> &'static str {
        match self {
            Governor::Tgov1(_) => "TGOV1",
            Governor::Gast(_) => "GAST",
            Governor::Ieeeg1(_) => "IEEEG1",
            Governor::Hygov(_) => "HYGOV",
            Governor::Ieesgo(_) => "IEESGO",
            Governor::Ggov1(_) => "GGOV1",
        }
    }
    pub fn n_states(&self) -> usize {
        match self {
            Governor::Tgov1(_) => Tgov1::STATES,
            Governor::Gast(_) => Gast::STATES,
            Governor::Ieeeg1(_) => Ieeeg1::STATES,
            Governor::Hygov(_) => Hygov::STATES,
            Governor::Ieesgo(_) => Ieesgo::STATES,
            Governor::Ggov1(_) => Ggov1::STATES,
        }
    }
    pub fn validate(&self) -> Result<(), ControlError> {
        match self {
            Governor::Tgov1(p) => p.validate(),
            Governor::Gast(p) => p.validate(),
            Governor::Ieeeg1(p) => p.validate(),
            Governor::Hygov(p) => p.validate(),
            Governor::Ieesgo(p) => p.validate(),
            Governor::Ggov1(p) => p.validate(),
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
            Governor::Ggov1(p) => p.init(pm0_pu_m).map(|(s, pref)| (s.to_vec(), pref)),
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
            Governor::Ggov1(p) => p.pm(s, domega_pu),
        }
    }
    /// `pe_pu_m`: the machine's electrical power, machine base (GGOV1's
    /// droop and load controller use it).
    pub fn derivatives(&self, s: &[f64], pref: f64, domega_pu: f64, pe_pu_m: f64, d: &mut [f64]) {
        match self {
            Governor::Tgov1(p) => p.derivatives(s, pref, domega_pu, d),
            Governor::Gast(p) => p.derivatives(s, pref, domega_pu, d),
            Governor::Ieeeg1(p) => p.derivatives(s, pref, domega_pu, d),
            Governor::Hygov(p) => p.derivatives(s, pref, domega_pu, d),
            Governor::Ieesgo(p) => p.derivatives(s, pref, domega_pu, d),
            Governor::Ggov1(p) => p.derivatives(s, pref, domega_pu, pe_pu_m, d),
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
    pub fn controls_checked(self, case: &crate::Case) -> Result<Controls, crate::ControlsError> {
        if self == Preset::Dyr {
            // A DYR file without control records says "constant Efd and
            // Pm": that is what "dyr" (as the file says) runs. Without a
            // DYR file there is nothing to follow.
            if case.dyr_file.is_none() {
                return Err(crate::ControlsError::NoDyr { case: case.name.clone() });
            }
            return Ok(case.dyr_controls.clone());
        }
        if self != Preset::None {
            let mut buses: Vec<u32> = case.generator.iter().map(|g| g.bus).collect();
            buses.sort_unstable();
            if buses != (30..=39).collect::<Vec<u32>>() {
                return Err(crate::ControlsError::NotNe39 { preset: self.name().to_string(), case: case.name.clone() });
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
mod tests;
