//! The plant: machines on a reduced network, integrated with fixed-step RK4
//! at integer ticks. The co-simulation calls [`Plant::measurements`] and
//! [`Plant::step`] once per tick; events due at a tick are applied before
//! its measurements are taken (see docs/models.md, "step protocol").

use crate::case::{Case, MachinePu};
use crate::controls::{self, Controls, Exciter, Governor, Ieeest, Saturation, St2cut, Stab2a, Stabilizer, Terminal};
use crate::dense::{matvec, solve_dense_in_place};
use crate::error::{PlantError, Result};
use crate::events::{Event, EventKind};
use crate::network::{NetworkModel, Reduced, Topology};
use crate::powerflow::{self, PowerFlowOptions, PowerFlowSolution};
use num_complex::Complex64 as C64;

mod control_wiring;
use control_wiring::{control_outputs, init_controls};

/// Which machine model every generator with the data for it runs.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum MachineModel {
    /// E' behind x'd with constant |E'| and the swing equation (2 states).
    Classical,
    /// Two-axis (E'q, E'd, delta, omega; eqs. 15-22 of the paper), with
    /// saliency x'd != x'q. Generators without two-axis data stay classical.
    TwoAxis,
    /// Each machine as its data says: PSS/E's GENROU (subtransient circuits
    /// and saturation) where the case has its data (DYR GENROU records),
    /// else two-axis, else classical.
    Dyr,
}

impl MachineModel {
    pub fn name(self) -> &'static str {
        match self {
            MachineModel::Classical => "classical",
            MachineModel::TwoAxis => "two-axis",
            MachineModel::Dyr => "dyr",
        }
    }
}

/// Simulation settings.
#[derive(Debug, Clone)]
pub struct PlantConfig {
    pub model: MachineModel,
    /// The exchange quantum (one tick), s.
    pub tick_s: f64,
    /// RK4 steps inside one tick.
    pub substeps: u32,
    /// ESS capacity C_i per generator (eq. 24), system pu. `None`: 50 % of
    /// each machine's rating (see docs/models.md).
    pub ess_capacity_pu: Option<Vec<f64>>,
    /// ESS energy capacity per generator, pu x s on the system base
    /// (1 pu for 1 s). `None`: unlimited, as the paper's study assumes.
    pub ess_energy_pu_s: Option<Vec<f64>>,
    /// State of charge at t = 0, a fraction of the energy capacity.
    pub ess_initial_soc: f64,
    pub power_flow: PowerFlowOptions,
    /// Benchmark baseline only: factor the network again at every
    /// right-hand-side evaluation instead of once per topology.
    pub refactor_every_evaluation: bool,
    /// How machine currents are found (Auto: by cost).
    pub network_solve: NetworkSolve,
    /// Exciters and governors by generator (none: constant Efd and Pm,
    /// as the paper's study assumes).
    pub controls: Controls,
    /// How a DC exciter's VRMAX = 0 and KE = 0 are read (PSS/E's
    /// computation at the start by default).
    pub dc_zeros: controls::DcZeros,
}

/// The two ways to get machine currents (docs/models.md).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum NetworkSolve {
    /// Dense reduced matrix when m^2 is below the sparse solve's cost.
    #[default]
    Auto,
    /// Always the dense reduced matrix (direct saliency solve).
    Dense,
    /// Always sparse triangular solves (iterative saliency solve).
    Sparse,
}

impl Default for PlantConfig {
    fn default() -> Self {
        PlantConfig {
            model: MachineModel::Classical,
            tick_s: 1e-3,
            substeps: 1,
            ess_capacity_pu: None,
            ess_energy_pu_s: None,
            ess_initial_soc: 0.5,
            power_flow: PowerFlowOptions::default(),
            refactor_every_evaluation: false,
            network_solve: NetworkSolve::Auto,
            controls: Controls::default(),
            dc_zeros: controls::DcZeros::default(),
        }
    }
}

/// Fraction of a machine's MVA rating used as its default ESS capacity.
pub const DEFAULT_ESS_FRACTION_OF_RATING: f64 = 0.5;

/// One machine's constants on the system base.
#[derive(Debug, Clone, Copy)]
struct Machine {
    p: MachinePu,
    two_axis: bool,
    /// x'q used by the stator equations (= xq when T'q0 = 0).
    x_qp_pu: f64,
    /// Saliency term x'q - x'd (0 for classical machines).
    c_pu: f64,
    pm_pu: f64,
    efd_pu: f64,
    /// The reactance the machine's source sits behind in the network:
    /// x'd (classical, two-axis) or X'' (GENROU).
    x_src_pu: f64,
    genrou: Option<Genrou>,
}

/// PSS/E GENROU's constants on the system base, and where its two extra
/// states (E'q, E'd) sit. Its four slots hold delta, omega, E''q, E''d:
/// the source behind X'' the network sees (docs/models.md, "GENROU").
#[derive(Debug, Clone, Copy)]
struct Genrou {
    xd: f64,
    xq: f64,
    xdp: f64,
    xqp: f64,
    xl: f64,
    tdp: f64,
    tqp: f64,
    tdpp: f64,
    tqpp: f64,
    /// (X''d - Xl)/(X'd - Xl), (X''q - Xl)/(X'q - Xl), (X'd - X''d)/(X'd - Xl)^2,
    /// (X'q - X''q)/(X'q - Xl)^2, (Xq - Xl)/(Xd - Xl).
    gd1: f64,
    gq1: f64,
    gd2: f64,
    gq2: f64,
    gqd: f64,
    /// Quadratic saturation S(x) x = B (x - A)^2 above A, of |psi''|
    /// (GENROU) or of E'q (GENSAL).
    sat: Saturation,
    /// GENSAL: no q-axis transient circuit; E''d is the q-axis damper's
    /// state (T''qo, Xq - X''), saturation acts on the d axis only, as a
    /// function of E'q. The extra slot for E'd stays 0.
    salient: bool,
    at: usize,
}

impl Genrou {
    /// S(|psi''|), the saturation factor.
    fn se(&self, psi: f64) -> f64 {
        if psi > 0.0 { self.sat.voltage(psi) / psi } else { 0.0 }
    }

    /// The field current Xad Ifd from E'q, E''q, E''d and Id, with psi_kd
    /// and the saturation factor it needed.
    fn field_current(&self, ep_q: f64, epp_q: f64, epp_d: f64, id: f64) -> (f64, f64, f64) {
        let psi_kd = (epp_q - self.gd1 * ep_q) / (1.0 - self.gd1);
        let (se, saturation) = if self.salient {
            let se = self.se(ep_q);
            (se, se * ep_q)
        } else {
            let se = self.se(epp_d.hypot(epp_q));
            (se, se * epp_q)
        };
        (ep_q + (self.xd - self.xdp) * (self.gd1 * id + self.gd2 * (ep_q - psi_kd)) + saturation, psi_kd, se)
    }
}

/// Machine g's field current Xad Ifd (pu) at state `x`: GENROU's, or the
/// two-axis model's E'q + (Xd - X'd) Id.
fn xad_ifd(mc: &Machine, g: usize, x: &[f64], alg: &Algebraic) -> f64 {
    let id = alg.id[g];
    if let Some(k) = &mc.genrou {
        return k.field_current(x[k.at], x[NS * g + 2], x[NS * g + 3], id).0;
    }
    match mc.p.two_axis {
        Some(t) => x[NS * g + 2] + (t.x_d_pu - mc.p.x_dp_pu) * id,
        None => mc.efd_pu,
    }
}

/// A machine's controls with where their states start in the state vector
/// and their references (Vref, Pref on the machine base).
#[derive(Debug, Clone, Default)]
struct MachineControls {
    /// The exciter, where its states start, Vref, and its saturation curve
    /// (computed once, not per evaluation).
    exciter: Option<(Exciter, usize, f64, Saturation)>,
    governor: Option<(Governor, usize, f64)>,
    stabilizer: Option<(Stabilizer, usize)>,
    /// The load compensator whose VC the exciter senses instead of Vt.
    compensator: Option<controls::Ieeevc>,
    /// MBASE / SBASE: a governor's machine-base Pm to system base.
    to_system: f64,
}

/// Number of state slots per machine: delta, omega, E'q, E'd.
const NS: usize = 4;
/// The same, for users of [`Plant::electrical_power_pu`].
pub const STATE_SLOTS: usize = NS;

/// Measurements y(k) of every generator at one tick (after its events).
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Measurements {
    pub tick: u64,
    pub t_s: f64,
    /// Rotor angle in the synchronous frame (see docs/models.md).
    pub delta_rad: Vec<f64>,
    pub omega_pu: Vec<f64>,
    pub pe_pu: Vec<f64>,
    /// Accelerating power P_m - P_e.
    pub pa_pu: Vec<f64>,
    pub eqp_pu: Vec<f64>,
    pub edp_pu: Vec<f64>,
    /// Terminal voltage magnitude.
    pub vt_pu: Vec<f64>,
    /// Field voltage and mechanical power (constant without controls).
    pub efd_pu: Vec<f64>,
    pub pm_pu: Vec<f64>,
}

/// Counters of the work done, pinned by tests and reported by benchmarks.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct WorkCounters {
    pub rhs_calls: u64,
    pub network_reductions: u64,
    pub events_applied: u64,
    /// Iterations of the sparse saliency solve (sparse solves beyond two per evaluation).
    pub saliency_iterations: u64,
}

/// Per-machine algebraic outputs of one network solve.
#[derive(Debug, Clone, Default)]
struct Algebraic {
    e_src: Vec<C64>,
    i_net: Vec<C64>,
    id: Vec<f64>,
    iq: Vec<f64>,
    pe: Vec<f64>,
}

impl Algebraic {
    fn new(m: usize) -> Self {
        Algebraic {
            e_src: vec![C64::default(); m],
            i_net: vec![C64::default(); m],
            id: vec![0.0; m],
            iq: vec![0.0; m],
            pe: vec![0.0; m],
        }
    }
}

/// Buffers reused by every network solve, so stepping does not allocate.
#[derive(Debug, Clone)]
struct Scratch {
    rot: Vec<C64>,
    e: Vec<C64>,
    a: Vec<f64>,
    b: Vec<f64>,
    salient: Vec<usize>,
    v_bus: Vec<C64>,
    work: Vec<C64>,
    /// Rotations and saliency terms of the salient machines, in order.
    rot_s: Vec<C64>,
    c_s: Vec<f64>,
    /// Sparse saliency solve: the last solution (warm start), and buffers.
    iq: Vec<f64>,
    v: Vec<C64>,
    w: Vec<C64>,
    not_converged: bool,
}

pub struct Plant {
    case: Case,
    config: PlantConfig,
    machines: Vec<Machine>,
    capacity_pu: Vec<f64>,
    /// Energy capacity and energy stored per generator, pu x s (infinite
    /// capacity: no energy limit).
    energy_pu_s: Vec<f64>,
    stored_pu_s: Vec<f64>,
    net: NetworkModel,
    topo: Topology,
    /// Load steps so far, one per bus ((factor - 1) x its load admittance),
    /// and switched shunts, both in the topology's `added`.
    load_steps: Vec<(usize, C64)>,
    shunt_steps: Vec<(usize, C64)>,
    /// Generators in service (false once tripped: states held).
    gen_in_service: Vec<bool>,
    reduced: Reduced,
    /// Currents from the dense reduced matrix (else by sparse solves).
    use_reduced: bool,
    /// Whether each factorization also forms Y_red.
    with_y_red: bool,
    /// Row-major copy of Y_red restricted to the salient machines.
    y_rows: Vec<C64>,
    events: Vec<Event>,
    next_event: usize,
    /// The events applied at the current tick (for status messages).
    applied_now: Vec<EventKind>,
    x: Vec<f64>,
    ctl: Vec<MachineControls>,
    k: [Vec<f64>; 4],
    xs: Vec<f64>,
    alg: Algebraic,
    scratch: Scratch,
    tick: u64,
    u_applied_pu: Vec<f64>,
    omega_s: f64,
    pf: PowerFlowSolution,
    work: WorkCounters,
}

impl Plant {
    /// Solve the power flow, initialize every machine at equilibrium, and
    /// apply the events due at tick 0.
    pub fn new(case: &Case, config: PlantConfig, mut events: Vec<Event>) -> Result<Plant> {
        case.validate()?;
        if !(config.tick_s.is_finite() && config.tick_s > 0.0) {
            return Err(PlantError::Config {
                setting: "tick".into(),
                reason: format!("{} s must be positive", config.tick_s),
            });
        }
        if config.substeps == 0 {
            return Err(PlantError::Config { setting: "substeps".into(), reason: "must be at least 1".into() });
        }
        let m = case.generator.len();
        let capacity_pu = match &config.ess_capacity_pu {
            Some(c) => {
                if c.len() != m {
                    return Err(PlantError::Config {
                        setting: "ess capacity".into(),
                        reason: format!("{} values given for {m} generators", c.len()),
                    });
                }
                for (g, &v) in case.generator.iter().zip(c) {
                    if !(v.is_finite() && v >= 0.0) {
                        return Err(PlantError::Config {
                            setting: format!("ess capacity of {}", g.name),
                            reason: format!("{v} pu must be finite and not negative"),
                        });
                    }
                }
                c.clone()
            }
            None => {
                case.generator.iter().map(|g| DEFAULT_ESS_FRACTION_OF_RATING * g.mbase_mva / case.base_mva).collect()
            }
        };
        let energy_pu_s = match &config.ess_energy_pu_s {
            Some(e) => {
                if e.len() != m {
                    return Err(PlantError::Config {
                        setting: "ess energy".into(),
                        reason: format!("{} values given for {m} generators", e.len()),
                    });
                }
                for (g, &v) in case.generator.iter().zip(e) {
                    if v.is_nan() || v < 0.0 {
                        return Err(PlantError::Config {
                            setting: format!("ess energy of {}", g.name),
                            reason: format!("{v} pu s must not be negative (infinite: no energy limit)"),
                        });
                    }
                }
                e.clone()
            }
            None => vec![f64::INFINITY; m],
        };
        if !(0.0..=1.0).contains(&config.ess_initial_soc) {
            return Err(PlantError::Config {
                setting: "ess initial state of charge".into(),
                reason: format!("{} must be in [0, 1]", config.ess_initial_soc),
            });
        }
        let stored_pu_s: Vec<f64> = energy_pu_s
            .iter()
            .map(|&e| if e.is_finite() { e * config.ess_initial_soc } else { f64::INFINITY })
            .collect();
        for ev in &events {
            check_event(case, ev)?;
        }
        // Same-tick events keep their given order (stable sort).
        events.sort_by_key(|e| e.tick);

        let pf = powerflow::solve(case, config.power_flow)?;
        let idx = case.bus_index();
        let gen_bus: Vec<usize> = case.generator.iter().map(|g| idx[&g.bus]).collect();
        let mut y_load_pu = vec![C64::default(); case.bus.len()];
        for l in &case.load {
            let i = idx[&l.bus];
            let v2 = pf.v_pu[i].norm_sqr();
            y_load_pu[i] += C64::new(l.p_mw, -l.q_mvar) / case.base_mva / v2;
        }
        let mut machines = Vec::with_capacity(m);
        let mut x = vec![0.0; NS * m];
        let mut extra: Vec<f64> = Vec::new();
        for (g, generator) in case.generator.iter().enumerate() {
            let p = generator.on_system_base(case.base_mva);
            let v = pf.v_pu[gen_bus[g]];
            let i = (pf.s_gen_pu[g] / v).conj();
            let zd = C64::new(p.ra_pu, p.x_dp_pu);
            let (mach, state) = match (config.model, p.two_axis, p.subtransient) {
                (MachineModel::Dyr, Some(t), Some(sub)) => {
                    let (a, b) = crate::controls::quadratic_saturation(1.0, sub.s10, 1.2, sub.s12).map_err(|e| {
                        PlantError::Case {
                            element: format!("generator {} (GENROU), {}", generator.name, e.field),
                            reason: e.reason,
                        }
                    })?;
                    let salient = t.t_q0p_s == 0.0;
                    let (xd, xq, xdp, xqp, xpp, xl) =
                        (t.x_d_pu, t.x_q_pu, p.x_dp_pu, t.x_qp_pu, sub.x_pp_pu, sub.x_l_pu);
                    let k = Genrou {
                        xd,
                        xq,
                        xdp,
                        xqp,
                        xl,
                        tdp: t.t_d0p_s,
                        tqp: t.t_q0p_s,
                        tdpp: sub.t_d0pp_s,
                        tqpp: sub.t_q0pp_s,
                        gd1: (xpp - xl) / (xdp - xl),
                        gq1: (xpp - xl) / (xqp - xl),
                        gd2: (xdp - xpp) / (xdp - xl).powi(2),
                        gq2: (xqp - xpp) / (xqp - xl).powi(2),
                        gqd: (xq - xl) / (xd - xl),
                        sat: Saturation { a, b },
                        salient,
                        at: NS * m + extra.len(),
                    };
                    // The source behind X'' from the power flow; the rotor's
                    // q axis is along k E'' + j (Xq - X'') I with k = 1 +
                    // S(|E''|) (Xq - Xl)/(Xd - Xl) (the steady state of the
                    // q-axis circuits with saturation).
                    let e_pp = v + C64::new(p.ra_pu, xpp) * i;
                    // GENSAL's q axis is unsaturated: along E'' + j (Xq - X'') I.
                    let se = if salient { 0.0 } else { k.se(e_pp.norm()) };
                    let q_axis = (1.0 + se * k.gqd) * e_pp + C64::new(0.0, xq - xpp) * i;
                    let delta = q_axis.arg();
                    let r = rotor(delta);
                    let idq = i * r.conj();
                    let edq = e_pp * r.conj();
                    let (epp_d, epp_q) = (edq.re, edq.im);
                    let ep_q = epp_q + (xdp - xpp) * idq.re;
                    let (ep_d, efd) = if salient {
                        (0.0, ep_q + (xd - xdp) * idq.re + k.sat.voltage(ep_q))
                    } else {
                        ((xq - xqp) * idq.im - se * k.gqd * epp_d, ep_q + (xd - xdp) * idq.re + se * epp_q)
                    };
                    let pm = (e_pp * i.conj()).re;
                    extra.extend_from_slice(&[ep_q, ep_d]);
                    (
                        Machine {
                            p,
                            two_axis: false,
                            x_qp_pu: xpp,
                            c_pu: 0.0,
                            pm_pu: pm,
                            efd_pu: efd,
                            x_src_pu: xpp,
                            genrou: Some(k),
                        },
                        [delta, 1.0, epp_q, epp_d],
                    )
                }
                (MachineModel::TwoAxis | MachineModel::Dyr, Some(t), _) => {
                    let x_qp = if t.t_q0p_s == 0.0 { t.x_q_pu } else { t.x_qp_pu };
                    let eq_axis = v + C64::new(p.ra_pu, t.x_q_pu) * i;
                    let delta = eq_axis.arg();
                    let r = rotor(delta);
                    let idq = i * r.conj();
                    let vdq = v * r.conj();
                    let edp = if t.t_q0p_s == 0.0 { 0.0 } else { vdq.re + p.ra_pu * idq.re - x_qp * idq.im };
                    let eqp = vdq.im + p.ra_pu * idq.im + p.x_dp_pu * idq.re;
                    let efd = eqp + (t.x_d_pu - p.x_dp_pu) * idq.re;
                    let c = x_qp - p.x_dp_pu;
                    let e_src = C64::new(edp + c * idq.im, eqp) * r;
                    let pm = (e_src * i.conj()).re;
                    (
                        Machine {
                            p,
                            two_axis: true,
                            x_qp_pu: x_qp,
                            c_pu: c,
                            pm_pu: pm,
                            efd_pu: efd,
                            x_src_pu: p.x_dp_pu,
                            genrou: None,
                        },
                        [delta, 1.0, eqp, edp],
                    )
                }
                _ => {
                    let e = v + zd * i;
                    let pm = (e * i.conj()).re;
                    (
                        Machine {
                            p,
                            two_axis: false,
                            x_qp_pu: p.x_dp_pu,
                            c_pu: 0.0,
                            pm_pu: pm,
                            efd_pu: 0.0,
                            x_src_pu: p.x_dp_pu,
                            genrou: None,
                        },
                        [e.arg(), 1.0, e.norm(), 0.0],
                    )
                }
            };
            machines.push(mach);
            x[NS * g..NS * g + NS].copy_from_slice(&state);
        }
        x.extend_from_slice(&extra);
        let ctl = init_controls(case, (&config.controls, config.dc_zeros), &machines, &pf, &gen_bus, &mut x)?;
        let y_gen_pu = machines.iter().map(|mc| C64::new(1.0, 0.0) / C64::new(mc.p.ra_pu, mc.x_src_pu)).collect();
        let net = NetworkModel::new(case, y_load_pu, y_gen_pu, gen_bus);
        let topo = Topology { in_service: vec![true; case.branch.len()], faults: Vec::new(), added: Vec::new() };
        let salient = (0..m).filter(|&g| machines[g].c_pu != 0.0).collect::<Vec<_>>();
        let ns = salient.len();
        // The dense reduced form when the saliency solve needs it or when it
        // is cheaper than two sparse triangular solves (m^2 vs nnz(LU)).
        let lu_nnz = 2 * net.symbolic.fill_nnz() + case.bus.len();
        let use_reduced = match config.network_solve {
            NetworkSolve::Auto => m * m <= 2 * lu_nnz,
            NetworkSolve::Dense => true,
            NetworkSolve::Sparse => false,
        };
        // The saliency solve needs Y_red: all of it (direct) or its diagonal (iterative).
        let with_y_red = use_reduced || ns > 0;
        let reduced = net.factor(case, &topo, with_y_red)?;
        let n_bus = case.bus.len();
        let mut plant = Plant {
            case: case.clone(),
            omega_s: case.omega_s_rad_per_s(),
            config,
            machines,
            capacity_pu,
            energy_pu_s,
            stored_pu_s,
            net,
            topo,
            load_steps: Vec::new(),
            shunt_steps: Vec::new(),
            gen_in_service: vec![true; m],
            reduced,
            events,
            next_event: 0,
            applied_now: Vec::new(),
            k: std::array::from_fn(|_| vec![0.0; x.len()]),
            xs: vec![0.0; x.len()],
            x,
            ctl,
            alg: Algebraic::new(m),
            scratch: Scratch {
                rot: vec![C64::default(); m],
                e: vec![C64::default(); m],
                a: vec![0.0; ns * ns],
                b: vec![0.0; ns],
                salient,
                v_bus: vec![C64::default(); n_bus],
                work: vec![C64::default(); n_bus],
                rot_s: vec![C64::default(); ns],
                c_s: Vec::new(),
                iq: vec![0.0; ns],
                v: vec![C64::default(); m],
                w: vec![C64::default(); m],
                not_converged: false,
            },
            use_reduced,
            with_y_red,
            y_rows: Vec::new(),
            tick: 0,
            u_applied_pu: vec![0.0; m],
            pf,
            work: WorkCounters { network_reductions: 1, ..Default::default() },
        };
        plant.scratch.c_s = plant.scratch.salient.iter().map(|&j| plant.machines[j].c_pu).collect();
        plant.refresh_salient_rows();
        plant.settle_input_filters();
        plant.apply_due_events()?;
        plant.refresh_algebraic();
        Ok(plant)
    }

    /// Start the filters of stabilizer inputs 2 and 6 from the terminal
    /// voltage the network gives at the initial state (not the power
    /// flow's, which differs by its residual: divided by the filters' 20 ms,
    /// that would be a derivative of 1e-6 at a flat start).
    fn settle_input_filters(&mut self) {
        let uses_filters = self.ctl.iter().any(|c| {
            c.stabilizer.as_ref().is_some_and(|(p, _)| p.modes().iter().any(|&m| controls::input_filter_states(m) > 0))
        });
        if !uses_filters {
            return;
        }
        self.refresh_algebraic();
        for g in 0..self.machines.len() {
            let Some((p, at)) = &self.ctl[g].stabilizer else { continue };
            let mc = &self.machines[g];
            let v = self.alg.e_src[g] - C64::new(mc.p.ra_pu, mc.x_src_pu) * self.alg.i_net[g];
            let mut k = at + p.own_states();
            for &mode in p.modes() {
                let n = controls::input_filter_states(mode);
                self.x[k..k + n].copy_from_slice(&controls::input_filter_init(mode, v.arg(), v.norm())[..n]);
                k += n;
            }
        }
    }

    pub fn case(&self) -> &Case {
        &self.case
    }
    pub fn config(&self) -> &PlantConfig {
        &self.config
    }
    pub fn power_flow(&self) -> &PowerFlowSolution {
        &self.pf
    }
    pub fn tick(&self) -> u64 {
        self.tick
    }
    pub fn time_s(&self) -> f64 {
        self.tick as f64 * self.config.tick_s
    }
    pub fn work(&self) -> WorkCounters {
        self.work
    }
    pub fn n_generators(&self) -> usize {
        self.machines.len()
    }
    /// ESS capacity C_i of each generator, system pu.
    pub fn ess_capacity_pu(&self) -> &[f64] {
        &self.capacity_pu
    }
    /// ESS energy capacity of each generator, pu x s (infinite: no limit).
    pub fn ess_energy_pu_s(&self) -> &[f64] {
        &self.energy_pu_s
    }
    /// Energy stored in each generator's ESS now, pu x s (infinite: no limit).
    pub fn ess_stored_pu_s(&self) -> &[f64] {
        &self.stored_pu_s
    }
    /// The ESS inputs applied over the last step (after the limit of eq. 24).
    pub fn u_applied_pu(&self) -> &[f64] {
        &self.u_applied_pu
    }
    /// Mechanical power of each machine (constant), system pu.
    pub fn pm_pu(&self) -> Vec<f64> {
        self.machines.iter().map(|m| m.pm_pu).collect()
    }
    /// Whether generator g runs the two-axis model.
    pub fn is_two_axis(&self, g: usize) -> bool {
        self.machines[g].two_axis
    }

    /// The model generator g runs: "classical", "two-axis", "genrou" or "gensal".
    pub fn model_of(&self, g: usize) -> &'static str {
        let mc = &self.machines[g];
        if let Some(k) = &mc.genrou {
            if k.salient { "gensal" } else { "genrou" }
        } else if mc.two_axis {
            "two-axis"
        } else {
            "classical"
        }
    }
    /// The full state vector, NS slots per machine (delta, omega, E'q, E'd).
    pub fn state(&self) -> &[f64] {
        &self.x
    }

    /// Time derivatives of the state at the current tick, for checks.
    pub fn derivatives(&mut self) -> Vec<f64> {
        let x = self.x.clone();
        let mut dx = vec![0.0; x.len()];
        let u = self.u_applied_pu.clone();
        self.rhs(&x, &u, &mut dx);
        dx
    }

    /// The scheduled events applied at the current tick, in order.
    pub fn events_this_tick(&self) -> &[EventKind] {
        &self.applied_now
    }

    /// Electrical power of every machine for the machine states `x`
    /// ([`STATE_SLOTS`] per machine: delta, omega, E'q, E'd) on the current
    /// network. A controller that keeps its own copy of the plant model uses
    /// this to estimate accelerating powers from (delayed) measured states.
    pub fn electrical_power_pu(&mut self, x: &[f64], out: &mut [f64]) {
        assert!(x.len() >= NS * self.machines.len(), "one state block per machine");
        let mut alg = std::mem::take(&mut self.alg);
        self.network_solve(x, &mut alg);
        out.copy_from_slice(&alg.pe);
        self.alg = alg;
        self.refresh_algebraic();
    }

    /// Set the network to its initial topology changed by `events` in order
    /// (one refactorization). A controller's own model uses it when it
    /// learns the plant's switching state: applying the whole list each
    /// time makes it immune to status messages lost or reordered.
    pub fn set_topology(&mut self, events: &[EventKind]) -> Result<()> {
        self.topo = Topology { in_service: vec![true; self.case.branch.len()], faults: Vec::new(), added: Vec::new() };
        self.load_steps.clear();
        self.shunt_steps.clear();
        self.gen_in_service.iter_mut().for_each(|s| *s = true);
        self.net.y_gen_pu.clone_from(&self.net.y_gen_in_service_pu);
        for kind in events {
            let ev = Event { tick: self.tick, kind: kind.clone() };
            check_event(&self.case, &ev)?;
            self.apply(&ev)?;
        }
        self.reduced = self.net.factor(&self.case, &self.topo, self.with_y_red)?;
        self.refresh_salient_rows();
        self.work.network_reductions += 1;
        self.refresh_algebraic();
        Ok(())
    }

    /// Write the measurements of the current tick into `out` (reusing its buffers).
    pub fn measure_into(&self, out: &mut Measurements) {
        let m = self.machines.len();
        let resize = |v: &mut Vec<f64>| v.resize(m, 0.0);
        for v in [
            &mut out.delta_rad,
            &mut out.omega_pu,
            &mut out.pe_pu,
            &mut out.pa_pu,
            &mut out.eqp_pu,
            &mut out.edp_pu,
            &mut out.vt_pu,
            &mut out.efd_pu,
            &mut out.pm_pu,
        ] {
            resize(v);
        }
        out.tick = self.tick;
        out.t_s = self.time_s();
        for g in 0..m {
            let mc = &self.machines[g];
            let s = &self.x[NS * g..NS * g + NS];
            out.delta_rad[g] = s[0];
            out.omega_pu[g] = s[1];
            out.pe_pu[g] = self.alg.pe[g];
            let (efd, pm) = self.efd_pm(g);
            out.efd_pu[g] = efd;
            out.pm_pu[g] = pm;
            out.pa_pu[g] = pm - self.alg.pe[g];
            out.eqp_pu[g] = s[2];
            out.edp_pu[g] = s[3];
            let vt = self.alg.e_src[g] - C64::new(mc.p.ra_pu, mc.x_src_pu) * self.alg.i_net[g];
            out.vt_pu[g] = vt.norm();
        }
    }

    /// Generator g's field voltage and mechanical power (system base) now.
    pub fn efd_pm(&self, g: usize) -> (f64, f64) {
        control_outputs(&self.machines[g], &self.ctl[g], g, &self.x, &self.alg, self.omega_s, None)
    }

    /// Whether any machine has an exciter, a governor or a stabilizer.
    pub fn has_controls(&self) -> bool {
        self.ctl.iter().any(|c| c.exciter.is_some() || c.governor.is_some() || c.stabilizer.is_some())
    }

    /// Every bus voltage at the current tick (complex, pu, `case.bus`
    /// order) into `v`; `work` is scratch. Both are resized once and then
    /// reused: nothing is allocated per call after the first.
    pub fn bus_voltages_into(&self, v: &mut Vec<C64>, work: &mut Vec<C64>) {
        let n = self.case.bus.len();
        v.resize(n, C64::default());
        work.resize(n, C64::default());
        self.net.bus_voltages(&self.reduced, &self.alg.e_src, v, work);
    }

    pub fn measurements(&self) -> Measurements {
        let mut m = Measurements::default();
        self.measure_into(&mut m);
        m
    }

    /// Advance one tick holding the ESS commands `u_cmd_pu` (one per
    /// generator, system pu) constant; each is first limited to its
    /// capacity by eq. 24. Then the events of the new tick are applied.
    pub fn step(&mut self, u_cmd_pu: &[f64]) -> Result<()> {
        let m = self.machines.len();
        if u_cmd_pu.len() != m {
            return Err(PlantError::Config {
                setting: "ESS input".into(),
                reason: format!("{} values given for {m} generators", u_cmd_pu.len()),
            });
        }
        for g in 0..m {
            let u = u_cmd_pu[g];
            if !u.is_finite() {
                return Err(PlantError::NonFinite {
                    tick: self.tick,
                    generator: self.case.generator[g].name.clone(),
                    quantity: "ESS command",
                });
            }
            let c = self.capacity_pu[g];
            // The energy limit: over one tick a unit delivers at most what
            // it holds and absorbs at most the room it has left (u > 0
            // delivers power to the machine's shaft, draining the store).
            let (deliver, absorb) = if self.energy_pu_s[g].is_finite() {
                let t = self.config.tick_s;
                (c.min(self.stored_pu_s[g] / t), c.min((self.energy_pu_s[g] - self.stored_pu_s[g]) / t))
            } else {
                (c, c)
            };
            // A tripped generator's storage is tripped with it.
            let applied = if self.gen_in_service[g] { u.clamp(-absorb, deliver) } else { 0.0 };
            self.u_applied_pu[g] = applied;
            if self.energy_pu_s[g].is_finite() {
                let e = self.energy_pu_s[g];
                self.stored_pu_s[g] = (self.stored_pu_s[g] - applied * self.config.tick_s).clamp(0.0, e);
            }
        }
        let h = self.config.tick_s / self.config.substeps as f64;
        let u = std::mem::take(&mut self.u_applied_pu);
        for _ in 0..self.config.substeps {
            self.rk4(h, &u);
        }
        self.u_applied_pu = u;
        self.tick += 1;
        if std::mem::take(&mut self.scratch.not_converged) {
            return Err(PlantError::Config {
                setting: "saliency solve".into(),
                reason: format!(
                    "the iterative saliency solve did not converge in step {} (use the dense network solve)",
                    self.tick
                ),
            });
        }
        self.check_finite()?;
        self.apply_due_events()?;
        self.refresh_algebraic();
        Ok(())
    }

    fn rk4(&mut self, h: f64, u: &[f64]) {
        let n = self.x.len();
        let mut k = std::mem::take(&mut self.k);
        let mut xs = std::mem::take(&mut self.xs);
        let x = std::mem::take(&mut self.x);
        self.rhs(&x, u, &mut k[0]);
        for i in 0..n {
            xs[i] = x[i] + 0.5 * h * k[0][i];
        }
        self.rhs(&xs, u, &mut k[1]);
        for i in 0..n {
            xs[i] = x[i] + 0.5 * h * k[1][i];
        }
        self.rhs(&xs, u, &mut k[2]);
        for i in 0..n {
            xs[i] = x[i] + h * k[2][i];
        }
        self.rhs(&xs, u, &mut k[3]);
        let mut x = x;
        for i in 0..n {
            x[i] += h / 6.0 * (k[0][i] + 2.0 * k[1][i] + 2.0 * k[2][i] + k[3][i]);
        }
        self.x = x;
        self.k = k;
        self.xs = xs;
    }

    /// State derivatives at `x` with ESS inputs `u` (eqs. 15, 16, 23).
    fn rhs(&mut self, x: &[f64], u: &[f64], dx: &mut [f64]) {
        self.work.rhs_calls += 1;
        if self.config.refactor_every_evaluation {
            self.reduced = self.net.factor(&self.case, &self.topo, self.with_y_red).expect("factored before");
            self.refresh_salient_rows();
            self.work.network_reductions += 1;
        }
        let mut alg = std::mem::take(&mut self.alg);
        self.network_solve(x, &mut alg);
        for (g, mc) in self.machines.iter().enumerate() {
            let s = &x[NS * g..NS * g + NS];
            let dw = s[1] - 1.0;
            let (efd, pm) = control_outputs(mc, &self.ctl[g], g, x, &alg, self.omega_s, Some(&mut *dx));
            let d = &mut dx[NS * g..NS * g + NS];
            d[0] = self.omega_s * dw;
            d[1] = (pm - alg.pe[g] - mc.p.d_pu * dw + u[g]) / (2.0 * mc.p.h_s);
            if let Some(k) = mc.genrou.as_ref().filter(|k| k.salient) {
                // GENSAL (PSS/E): states E''q, E''d here, E'q at k.at; the
                // d axis as GENROU's, the q axis one damper circuit.
                let (epp_q, epp_d) = (s[2], s[3]);
                let ep_q = x[k.at];
                let (id, iq) = (alg.id[g], alg.iq[g]);
                let (xad_ifd, psi_kd, _) = k.field_current(ep_q, epp_q, epp_d, id);
                let d_ep_q = (efd - xad_ifd) / k.tdp;
                let d_psi_kd = (ep_q - psi_kd - (k.xdp - k.xl) * id) / k.tdpp;
                d[2] = k.gd1 * d_ep_q + (1.0 - k.gd1) * d_psi_kd;
                d[3] = (-epp_d + (k.xq - mc.x_src_pu) * iq) / k.tqpp;
                dx[k.at] = d_ep_q;
                dx[k.at + 1] = 0.0;
                continue;
            }
            if let Some(k) = &mc.genrou {
                // GENROU (PSS/E): states E''q, E''d here, E'q, E'd at k.at;
                // psi_kd and psi_kq follow from them (gd1, gq1 < 1).
                let (epp_q, epp_d) = (s[2], s[3]);
                let (ep_q, ep_d) = (x[k.at], x[k.at + 1]);
                let (id, iq) = (alg.id[g], alg.iq[g]);
                let (xad_ifd, psi_kd, se) = k.field_current(ep_q, epp_q, epp_d, id);
                let psi_kq = (epp_d - k.gq1 * ep_d) / (1.0 - k.gq1);
                let xaq_i1q = ep_d + (k.xq - k.xqp) * (k.gq2 * (ep_d - psi_kq) - k.gq1 * iq) + se * k.gqd * epp_d;
                let d_ep_q = (efd - xad_ifd) / k.tdp;
                let d_ep_d = -xaq_i1q / k.tqp;
                let d_psi_kd = (ep_q - psi_kd - (k.xdp - k.xl) * id) / k.tdpp;
                let d_psi_kq = (ep_d - psi_kq + (k.xqp - k.xl) * iq) / k.tqpp;
                d[2] = k.gd1 * d_ep_q + (1.0 - k.gd1) * d_psi_kd;
                d[3] = k.gq1 * d_ep_d + (1.0 - k.gq1) * d_psi_kq;
                dx[k.at] = d_ep_q;
                dx[k.at + 1] = d_ep_d;
                continue;
            }
            match (mc.two_axis, mc.p.two_axis) {
                (true, Some(t)) => {
                    d[2] = (-s[2] - (t.x_d_pu - mc.p.x_dp_pu) * alg.id[g] + efd) / t.t_d0p_s;
                    d[3] =
                        if t.t_q0p_s > 0.0 { (-s[3] + (t.x_q_pu - mc.x_qp_pu) * alg.iq[g]) / t.t_q0p_s } else { 0.0 };
                }
                _ => {
                    d[2] = 0.0;
                    d[3] = 0.0;
                }
            }
        }
        for g in 0..self.machines.len() {
            if !self.gen_in_service[g] {
                self.hold_states(g, dx);
            }
        }
        self.alg = alg;
    }

    /// A tripped machine's states, and its controls', hold where they were.
    fn hold_states(&self, g: usize, dx: &mut [f64]) {
        dx[NS * g..NS * g + NS].iter_mut().for_each(|d| *d = 0.0);
        let mut zero = |at: usize, n: usize| dx[at..at + n].iter_mut().for_each(|d| *d = 0.0);
        if let Some(k) = &self.machines[g].genrou {
            zero(k.at, 2);
        }
        let c = &self.ctl[g];
        if let Some((e, at, _, _)) = &c.exciter {
            zero(*at, e.n_states());
        }
        if let Some((gov, at, _)) = &c.governor {
            zero(*at, gov.n_states());
        }
        if let Some((p, at)) = &c.stabilizer {
            zero(*at, p.n_states());
        }
    }

    /// Whether each of the case's branches is in service (`case.branch` order).
    pub fn branches_in_service(&self) -> &[bool] {
        &self.topo.in_service
    }

    /// Whether each generator is in service (false from its trip on).
    pub fn generators_in_service(&self) -> &[bool] {
        &self.gen_in_service
    }

    /// Machine currents for the state `x` on the current reduced network.
    ///
    /// Each machine is a source E_src behind ra + j x'd, where in its own
    /// (d + jq) frame E_src = (E'd + (x'q - x'd) Iq) + j E'q: the saliency
    /// term is a d-axis voltage proportional to the unknown Iq. With
    /// I = Y_red E_src this is linear in the Iq of the salient machines, so
    /// it is solved exactly by one small dense system per call.
    fn network_solve(&mut self, x: &[f64], alg: &mut Algebraic) {
        let m = self.machines.len();
        let sc = &mut self.scratch;
        for g in 0..m {
            let s = &x[NS * g..NS * g + NS];
            sc.rot[g] = rotor(s[0]);
            sc.e[g] = C64::new(s[3], s[2]) * sc.rot[g];
        }
        let ns = sc.salient.len();
        for (r, &j) in sc.salient.iter().enumerate() {
            sc.rot_s[r] = sc.rot[j];
        }
        if !self.use_reduced {
            self.net.currents_sparse(&self.reduced, &sc.e, &mut alg.i_net, &mut sc.v_bus, &mut sc.work);
        } else {
            let y = self.reduced.y_red.as_ref().expect("reduced form present");
            matvec(y, &sc.e, &mut alg.i_net);
        }
        if ns > 0 && !self.use_reduced {
            // Sparse path: (I - M) iq = b by Jacobi iteration on the exact
            // splitting M = D + (M - D), D_ii = c_i Im(Y_red,ii) (the machine's
            // own saliency, which dominates), each product M iq being one pair
            // of sparse triangular solves; warm-started from the last solution
            // and iterated to round-off, so it equals the direct solve.
            let y = self.reduced.y_red.as_ref().expect("the saliency solve uses Y_red's diagonal");
            let mut b_max = 0.0_f64;
            for (r, &i) in sc.salient.iter().enumerate() {
                sc.b[r] = (sc.rot[i].conj() * alg.i_net[i]).im;
                b_max = b_max.max(sc.b[r].abs());
            }
            let mut converged = false;
            for _ in 0..200 {
                sc.v.iter_mut().for_each(|v| *v = C64::default());
                for (r, &j) in sc.salient.iter().enumerate() {
                    sc.v[j] = self.machines[j].c_pu * sc.iq[r] * sc.rot[j];
                }
                self.net.currents_sparse(&self.reduced, &sc.v, &mut sc.w, &mut sc.v_bus, &mut sc.work);
                self.work.saliency_iterations += 1;
                let mut change = 0.0_f64;
                for (r, &i) in sc.salient.iter().enumerate() {
                    let d = self.machines[i].c_pu * y[(i, i)].im;
                    let mq = (sc.rot[i].conj() * sc.w[i]).im;
                    let next = (sc.b[r] + mq - d * sc.iq[r]) / (1.0 - d);
                    change = change.max((next - sc.iq[r]).abs());
                    sc.iq[r] = next;
                }
                if change <= 1e-14 * (1.0 + b_max) {
                    converged = true;
                    break;
                }
            }
            sc.not_converged |= !converged;
            sc.v.iter_mut().for_each(|v| *v = C64::default());
            for (r, &j) in sc.salient.iter().enumerate() {
                sc.v[j] = self.machines[j].c_pu * sc.iq[r] * sc.rot[j];
            }
            self.net.currents_sparse(&self.reduced, &sc.v, &mut sc.w, &mut sc.v_bus, &mut sc.work);
            for g in 0..m {
                alg.i_net[g] += sc.w[g];
                sc.e[g] += sc.v[g];
            }
        } else if ns > 0 {
            let y = self.reduced.y_red.as_ref().expect("the saliency solve uses the reduced form");
            // (I - M) iq = b over the salient machines, with
            // M_rc = c_j Im(conj(r_i) Y_ij r_j) (i, j the r-th, c-th salient
            // machine). Columns outer: Y is column-major.
            for (r, &i) in sc.salient.iter().enumerate() {
                sc.b[r] = (sc.rot[i].conj() * alg.i_net[i]).im;
            }
            // Row by row over a row-major copy of Y_red's salient block
            // (`y_rows`, refreshed with each factorization): contiguous slices.
            for (r, &i) in sc.salient.iter().enumerate() {
                let ri = sc.rot[i];
                let yrow = &self.y_rows[r * ns..(r + 1) * ns];
                let arow = &mut sc.a[r * ns..(r + 1) * ns];
                for (((a, y), rj), cj) in arow.iter_mut().zip(yrow).zip(&sc.rot_s).zip(&sc.c_s) {
                    let w = y * rj;
                    *a = -cj * (ri.re * w.im - ri.im * w.re);
                }
                arow[r] += 1.0;
            }
            solve_dense_in_place(&mut sc.a, &mut sc.b, ns);
            for (r, &j) in sc.salient.iter().enumerate() {
                let corr = self.machines[j].c_pu * sc.b[r] * sc.rot[j];
                sc.e[j] += corr;
                for i in 0..m {
                    alg.i_net[i] += y[(i, j)] * corr;
                }
            }
        }
        for g in 0..m {
            let idq = alg.i_net[g] * sc.rot[g].conj();
            alg.id[g] = idq.re;
            alg.iq[g] = idq.im;
            alg.e_src[g] = sc.e[g];
            alg.pe[g] = (sc.e[g] * alg.i_net[g].conj()).re;
        }
    }

    /// Copy Y_red's salient block row-major (for the direct saliency solve).
    fn refresh_salient_rows(&mut self) {
        let sal = &self.scratch.salient;
        self.y_rows.clear();
        if let (Some(y), true) = (self.reduced.y_red.as_ref(), self.use_reduced) {
            for &i in sal {
                for &j in sal {
                    self.y_rows.push(y[(i, j)]);
                }
            }
        }
    }

    fn refresh_algebraic(&mut self) {
        let x = std::mem::take(&mut self.x);
        let mut alg = std::mem::take(&mut self.alg);
        self.network_solve(&x, &mut alg);
        self.alg = alg;
        self.x = x;
    }

    fn check_finite(&self) -> Result<()> {
        const NAMES: [&str; NS] = ["rotor angle", "rotor speed", "E'q", "E'd"];
        let nm = NS * self.machines.len();
        for (i, v) in self.x.iter().enumerate() {
            if !v.is_finite() {
                let (g, quantity) = if i < nm {
                    (i / NS, NAMES[i % NS])
                } else if let Some(g) =
                    self.machines.iter().position(|mc| mc.genrou.is_some_and(|k| (k.at..k.at + 2).contains(&i)))
                {
                    (g, "GENROU/GENSAL E'q or E'd")
                } else {
                    let g = self.ctl.iter().position(|c| c.owns(i)).unwrap_or(0);
                    (g, "a control state")
                };
                return Err(PlantError::NonFinite {
                    tick: self.tick,
                    generator: self.case.generator[g].name.clone(),
                    quantity,
                });
            }
        }
        Ok(())
    }

    /// Apply every event due at the current tick, then re-reduce the network once.
    fn apply_due_events(&mut self) -> Result<()> {
        let mut changed = false;
        self.applied_now.clear();
        while self.next_event < self.events.len() && self.events[self.next_event].tick <= self.tick {
            let ev = self.events[self.next_event].clone();
            self.next_event += 1;
            self.apply(&ev)?;
            self.work.events_applied += 1;
            self.applied_now.push(ev.kind);
            changed = true;
        }
        if changed {
            self.reduced = self.net.factor(&self.case, &self.topo, self.with_y_red)?;
            self.refresh_salient_rows();
            self.work.network_reductions += 1;
        }
        Ok(())
    }

    fn apply(&mut self, ev: &Event) -> Result<()> {
        let idx = self.case.bus_index();
        let err = |reason: String| PlantError::Event { event: format!("{} at tick {}", ev.kind, ev.tick), reason };
        match &ev.kind {
            EventKind::BusFault { bus, r_pu, x_pu } => {
                let b = idx[bus];
                self.topo.faults.push((b, C64::new(1.0, 0.0) / C64::new(*r_pu, *x_pu)));
            }
            EventKind::ClearFault { bus } => {
                let b = idx[bus];
                let before = self.topo.faults.len();
                self.topo.faults.retain(|(fb, _)| *fb != b);
                if self.topo.faults.len() == before {
                    return Err(err(format!("there is no fault at bus {bus} to clear")));
                }
            }
            EventKind::TripBranch { from, to, ckt } | EventKind::CloseBranch { from, to, ckt } => {
                let k = self.case.find_branch(*from, *to, ckt.as_deref()).map_err(|e| err(e.to_string()))?;
                let close = matches!(ev.kind, EventKind::CloseBranch { .. });
                if self.topo.in_service[k] == close {
                    return Err(err(format!("branch is already {}", if close { "closed" } else { "open" })));
                }
                self.topo.in_service[k] = close;
            }
            EventKind::LoadStep { bus, factor } => {
                // The factor is of the power-flow load: an earlier step at
                // this bus is replaced, not compounded.
                let b = idx[bus];
                let y = self.net.y_load_pu[b] * (*factor - 1.0);
                self.load_steps.retain(|x| x.0 != b);
                self.load_steps.push((b, y));
                self.topo.added = self.load_steps.iter().chain(&self.shunt_steps).copied().collect();
            }
            EventKind::ShuntStep { bus, mvar } => {
                let b = idx[bus];
                self.shunt_steps.push((b, C64::new(0.0, *mvar / self.case.base_mva)));
                self.topo.added = self.load_steps.iter().chain(&self.shunt_steps).copied().collect();
            }
            EventKind::TripGenerator { name } => {
                let g = self
                    .case
                    .generator
                    .iter()
                    .position(|g| g.name == *name)
                    .ok_or_else(|| err(format!("the case has no generator {name}")))?;
                if !self.gen_in_service[g] {
                    return Err(err(format!("{name} is tripped already")));
                }
                self.gen_in_service[g] = false;
                self.net.y_gen_pu[g] = C64::new(0.0, 0.0);
            }
        }
        Ok(())
    }
}

/// Static check of an event against the case (so a bad event fails before
/// any result is written).
fn check_event(case: &Case, ev: &Event) -> Result<()> {
    let err = |reason: String| PlantError::Event { event: ev.kind.to_string(), reason };
    let known = |b: &u32| case.bus.iter().any(|x| x.id == *b);
    match &ev.kind {
        EventKind::BusFault { bus, r_pu, x_pu } => {
            if !known(bus) {
                return Err(err(format!("bus {bus} is not in the case")));
            }
            if !(r_pu.is_finite() && x_pu.is_finite()) || *r_pu < 0.0 || *x_pu < 0.0 || (*r_pu == 0.0 && *x_pu == 0.0) {
                return Err(err("the fault impedance must be finite, non-negative and not zero".into()));
            }
        }
        EventKind::ClearFault { bus } => {
            if !known(bus) {
                return Err(err(format!("bus {bus} is not in the case")));
            }
        }
        EventKind::LoadStep { bus, factor } => {
            if !known(bus) {
                return Err(err(format!("bus {bus} is not in the case")));
            }
            if !(factor.is_finite() && *factor >= 0.0) {
                return Err(err(format!("the load factor {factor} must be finite and not negative")));
            }
        }
        EventKind::ShuntStep { bus, mvar } => {
            if !known(bus) {
                return Err(err(format!("bus {bus} is not in the case")));
            }
            if !mvar.is_finite() {
                return Err(err(format!("{mvar} Mvar is not finite")));
            }
        }
        EventKind::TripGenerator { name } => {
            if !case.generator.iter().any(|g| g.name == *name) {
                return Err(err(format!("the case has no generator {name}")));
            }
        }
        EventKind::TripBranch { from, to, ckt } | EventKind::CloseBranch { from, to, ckt } => {
            for b in [from, to] {
                if !known(b) {
                    return Err(err(format!("bus {b} is not in the case")));
                }
            }
            case.find_branch(*from, *to, ckt.as_deref()).map_err(|e| err(e.to_string()))?;
        }
    }
    Ok(())
}

/// e^{j(delta - pi/2)}: maps a machine's (d + jq) frame to the network frame.
fn rotor(delta: f64) -> C64 {
    let (s, c) = delta.sin_cos();
    C64::new(s, -c)
}
