//! Newton-Raphson power flow in polar coordinates (slack, PV and PQ buses),
//! used to initialize the dynamic simulation.

use crate::case::{BusKind, Case};
use crate::error::{PlantError, Result};
use crate::sparse::{SparseLu, Symbolic};
use crate::ybus::{Csr, ybus_triplets};
use num_complex::Complex64 as C64;

/// Settings of the Newton-Raphson solve.
#[derive(Debug, Clone, Copy)]
pub struct PowerFlowOptions {
    /// Convergence when the largest |mismatch| (P and Q, pu) is below this.
    pub tolerance_pu: f64,
    pub max_iterations: usize,
    /// Turn a PV bus into PQ at its machines' summed reactive limit (QT,
    /// QB) and back when its voltage returns to the set point's side.
    /// Only machines with limits (RAW cases) are concerned.
    pub enforce_q_limits: bool,
}

impl Default for PowerFlowOptions {
    fn default() -> Self {
        PowerFlowOptions { tolerance_pu: 1e-10, max_iterations: 30, enforce_q_limits: true }
    }
}

/// A solved operating point.
#[derive(Debug, Clone)]
pub struct PowerFlowSolution {
    /// Bus voltages in `case.bus` order.
    pub v_pu: Vec<C64>,
    /// Net injections S = V conj(I) at each bus (generation minus load).
    pub s_inj_pu: Vec<C64>,
    /// Each generator's output, in `case.generator` order.
    pub s_gen_pu: Vec<C64>,
    /// Newton iterations, summed over the PV/PQ switching rounds.
    pub iterations: usize,
    /// Largest absolute P or Q mismatch at the solution, recomputed.
    pub mismatch_pu: f64,
    /// PV buses held at a reactive limit as PQ: (bus id, its total
    /// generator Q in Mvar, "QT" or "QB").
    pub at_q_limit: Vec<(u32, f64, &'static str)>,
}

/// Most PV/PQ switching rounds before the power flow gives up.
const MAX_SWITCH_ROUNDS: usize = 20;

/// Solve the power flow of `case` with all branches in service; with
/// `enforce_q_limits`, PV buses whose machines reach their summed QT or QB
/// are held there as PQ buses (and released when the voltage comes back).
pub fn solve(case: &Case, opts: PowerFlowOptions) -> Result<PowerFlowSolution> {
    let n = case.bus.len();
    let idx = case.bus_index();
    // Summed limits of each bus's machines (None: unlimited).
    let mut q_max = vec![0.0; n];
    let mut q_min = vec![0.0; n];
    let mut limited = vec![false; n];
    for g in &case.generator {
        let i = idx[&g.bus];
        if let (Some(hi), Some(lo)) = (g.q_max_mvar, g.q_min_mvar) {
            limited[i] = true;
            q_max[i] += hi / case.base_mva;
            q_min[i] += lo / case.base_mva;
        }
    }
    let mut kinds: Vec<BusKind> = case.bus.iter().map(|b| b.kind).collect();
    // Generator Q held at a limit (pu) for buses turned PQ.
    let mut held: Vec<Option<(f64, &'static str)>> = vec![None; n];
    let mut start: Option<(Vec<f64>, Vec<f64>)> = None;
    let mut iterations = 0;
    for _round in 0..MAX_SWITCH_ROUNDS {
        let (vm, va, its) = newton(case, opts, &kinds, &held, start.take())?;
        iterations += its;
        let sol = finish(case, &vm, &va, iterations, &held);
        if !opts.enforce_q_limits {
            return Ok(sol);
        }
        let mut changed = false;
        let mut load_q = vec![0.0; n];
        for l in &case.load {
            load_q[idx[&l.bus]] += l.q_mvar / case.base_mva;
        }
        for i in 0..n {
            if !limited[i] || case.bus[i].kind != BusKind::Pv {
                continue;
            }
            let q_gen = sol.s_inj_pu[i].im + load_q[i];
            match held[i] {
                None => {
                    // 1e-9 pu of slack so a machine exactly at its limit stays PV.
                    if q_gen > q_max[i] + 1e-9 {
                        held[i] = Some((q_max[i], "QT"));
                    } else if q_gen < q_min[i] - 1e-9 {
                        held[i] = Some((q_min[i], "QB"));
                    } else {
                        continue;
                    }
                    kinds[i] = BusKind::Pq;
                    changed = true;
                }
                Some((_, which)) => {
                    let vset =
                        case.generator.iter().find(|g| g.bus == case.bus[i].id).map(|g| g.vset_pu).unwrap_or(1.0);
                    // Back to PV when the voltage is on the side the limit no longer needs.
                    if (which == "QT" && vm[i] > vset) || (which == "QB" && vm[i] < vset) {
                        held[i] = None;
                        kinds[i] = BusKind::Pv;
                        changed = true;
                    }
                }
            }
        }
        if !changed {
            return Ok(sol);
        }
        start = Some((vm, va));
    }
    Err(PlantError::PowerFlow { iterations, mismatch_pu: f64::NAN, worst_bus: 0 })
}

/// Bus voltages to generator outputs. Each machine's P is as scheduled
/// (the slack's share of the slack bus's remainder by MBASE); its Q is the
/// case's QG (what a solved case says) plus a share, by MBASE, of the
/// difference between the bus's solved total and the sum of its machines'
/// QG (all of the total by MBASE when the case gives no QG).
fn finish(
    case: &Case,
    vm: &[f64],
    va: &[f64],
    iterations: usize,
    held: &[Option<(f64, &'static str)>],
) -> PowerFlowSolution {
    let n = case.bus.len();
    let idx = case.bus_index();
    let ybus = Csr::from_triplets(n, &ybus_triplets(case, &vec![true; case.branch.len()]));
    let v_pu: Vec<C64> = (0..n).map(|i| C64::from_polar(vm[i], va[i])).collect();
    let mut cur = vec![C64::new(0.0, 0.0); n];
    ybus.mul(&v_pu, &mut cur);
    let s: Vec<C64> = (0..n).map(|i| v_pu[i] * cur[i].conj()).collect();
    let mut load_pu = vec![C64::new(0.0, 0.0); n];
    for l in &case.load {
        load_pu[idx[&l.bus]] += C64::new(l.p_mw, l.q_mvar) / case.base_mva;
    }
    // The recomputed mismatch over the buses' own equations.
    let mut sch = vec![C64::new(0.0, 0.0); n];
    for g in &case.generator {
        sch[idx[&g.bus]].re += g.p_mw / case.base_mva;
    }
    let mut mismatch_pu = 0.0_f64;
    for i in 0..n {
        let kind = if held[i].is_some() { BusKind::Pq } else { case.bus[i].kind };
        if kind != BusKind::Slack {
            mismatch_pu = mismatch_pu.max((s[i].re - (sch[i].re - load_pu[i].re)).abs());
        }
        if kind == BusKind::Pq {
            let q_gen = held[i].map(|h| h.0).unwrap_or(0.0);
            mismatch_pu = mismatch_pu.max((s[i].im - (q_gen - load_pu[i].im)).abs());
        }
    }
    let mut s_gen_pu = Vec::with_capacity(case.generator.len());
    for g in &case.generator {
        let i = idx[&g.bus];
        let at_bus: Vec<_> = case.generator.iter().filter(|o| o.bus == g.bus).collect();
        let total = s[i] + load_pu[i];
        let mva: f64 = at_bus.iter().map(|o| o.mbase_mva).sum();
        let share = g.mbase_mva / mva;
        let p = if case.bus[i].kind == BusKind::Slack { total.re * share } else { g.p_mw / case.base_mva };
        let q = if at_bus.iter().all(|o| o.q_mvar.is_some()) {
            let given: f64 = at_bus.iter().map(|o| o.q_mvar.unwrap_or(0.0)).sum::<f64>() / case.base_mva;
            g.q_mvar.unwrap_or(0.0) / case.base_mva + (total.im - given) * share
        } else {
            total.im * share
        };
        s_gen_pu.push(C64::new(p, q));
    }
    let at_q_limit =
        (0..n).filter_map(|i| held[i].map(|(q, which)| (case.bus[i].id, q * case.base_mva, which))).collect();
    PowerFlowSolution { v_pu, s_inj_pu: s, s_gen_pu, iterations, mismatch_pu, at_q_limit }
}

/// Newton-Raphson with the given bus kinds; `held` generator Q (pu) at the
/// buses turned PQ. Returns magnitudes, angles and iterations.
fn newton(
    case: &Case,
    opts: PowerFlowOptions,
    kinds: &[BusKind],
    held: &[Option<(f64, &'static str)>],
    start: Option<(Vec<f64>, Vec<f64>)>,
) -> Result<(Vec<f64>, Vec<f64>, usize)> {
    let n = case.bus.len();
    let idx = case.bus_index();
    let ybus = Csr::from_triplets(n, &ybus_triplets(case, &vec![true; case.branch.len()]));
    // Scheduled injections and voltage set points.
    let mut p_sch = vec![0.0; n];
    let mut q_sch = vec![0.0; n];
    let mut vm = vec![1.0; n];
    let mut va = vec![0.0; n];
    for l in &case.load {
        let i = idx[&l.bus];
        p_sch[i] -= l.p_mw / case.base_mva;
        q_sch[i] -= l.q_mvar / case.base_mva;
    }
    for g in &case.generator {
        let i = idx[&g.bus];
        p_sch[i] += g.p_mw / case.base_mva;
        if kinds[i] != BusKind::Pq {
            vm[i] = g.vset_pu;
        }
    }
    for i in 0..n {
        if let Some((q, _)) = held[i] {
            q_sch[i] += q;
        }
    }
    if let Some((vm0, va0)) = start {
        // Warm start from the previous round; PV buses keep their set point.
        for i in 0..n {
            if kinds[i] == BusKind::Pq {
                vm[i] = vm0[i];
            }
            va[i] = va0[i];
        }
    }
    // Unknowns: angles of non-slack buses, magnitudes of PQ buses.
    let pvpq: Vec<usize> = (0..n).filter(|&i| kinds[i] != BusKind::Slack).collect();
    let pq: Vec<usize> = (0..n).filter(|&i| kinds[i] == BusKind::Pq).collect();
    let (na, nm) = (pvpq.len(), pq.len());
    let mut pos_a = vec![usize::MAX; n];
    let mut pos_m = vec![usize::MAX; n];
    for (k, &i) in pvpq.iter().enumerate() {
        pos_a[i] = k;
    }
    for (k, &i) in pq.iter().enumerate() {
        pos_m[i] = k;
    }

    let injections = |vm: &[f64], va: &[f64]| -> Vec<C64> {
        let v: Vec<C64> = (0..n).map(|i| C64::from_polar(vm[i], va[i])).collect();
        let mut cur = vec![C64::new(0.0, 0.0); n];
        ybus.mul(&v, &mut cur);
        (0..n).map(|i| v[i] * cur[i].conj()).collect()
    };
    let mismatch = |s: &[C64]| -> (Vec<f64>, f64, usize) {
        let mut f = vec![0.0; na + nm];
        let (mut worst, mut at) = (0.0_f64, 0);
        for &i in &pvpq {
            let d = s[i].re - p_sch[i];
            f[pos_a[i]] = d;
            if d.abs() > worst {
                (worst, at) = (d.abs(), i);
            }
        }
        for &i in &pq {
            let d = s[i].im - q_sch[i];
            f[na + pos_m[i]] = d;
            if d.abs() > worst {
                (worst, at) = (d.abs(), i);
            }
        }
        (f, worst, at)
    };

    // Jacobian pattern: every bus's unknowns couple to its own and to its
    // neighbours' unknowns (structurally symmetric: P pairs with angle, Q
    // with magnitude).
    let vars = |i: usize| [pos_a[i], if pos_m[i] == usize::MAX { usize::MAX } else { na + pos_m[i] }];
    let mut edges = Vec::new();
    for i in 0..n {
        for (j, _) in ybus.row(i).chain(std::iter::once((i, C64::new(0.0, 0.0)))) {
            for a in vars(i) {
                for b in vars(j) {
                    if a != usize::MAX && b != usize::MAX && a != b {
                        edges.push((a, b));
                    }
                }
            }
        }
    }
    let sym = Symbolic::new(na + nm, edges);
    let mut work = vec![0.0; na + nm];

    let mut iterations = 0;
    loop {
        let s = injections(&vm, &va);
        let (f, worst, at) = mismatch(&s);
        if !worst.is_finite() || iterations >= opts.max_iterations {
            return Err(PlantError::PowerFlow { iterations, mismatch_pu: worst, worst_bus: case.bus[at].id });
        }
        if worst < opts.tolerance_pu {
            break;
        }
        // Jacobian from the complex derivatives (dS/dVa, dS/dVm) of S = V conj(Y V).
        let v: Vec<C64> = (0..n).map(|i| C64::from_polar(vm[i], va[i])).collect();
        let mut ibus = vec![C64::new(0.0, 0.0); n];
        ybus.mul(&v, &mut ibus);
        let mut jac: Vec<(usize, usize, f64)> = Vec::with_capacity(4 * ybus.val.len());
        let mut put = |r: usize, c: usize, x: f64| {
            if r != usize::MAX && c != usize::MAX {
                jac.push((r, c, x));
            }
        };
        for &i in &pvpq {
            let [ra, rm] = vars(i);
            let entry = |j: usize, ds_da: C64, ds_dm: C64, put: &mut dyn FnMut(usize, usize, f64)| {
                let [ca, cm] = vars(j);
                put(ra, ca, ds_da.re);
                put(ra, cm, ds_dm.re);
                put(rm, ca, ds_da.im);
                put(rm, cm, ds_dm.im);
            };
            for (j, y) in ybus.row(i) {
                // dS_i/dVa_j and dS_i/dVm_j through the term Y_ij V_j.
                let ds_da = -C64::i() * v[i] * (y * v[j]).conj();
                let ds_dm = v[i] * (y * v[j] / vm[j]).conj();
                entry(j, ds_da, ds_dm, &mut put);
            }
            // Through V_i itself.
            entry(i, C64::i() * v[i] * ibus[i].conj(), v[i] / vm[i] * ibus[i].conj(), &mut put);
        }
        let lu = SparseLu::factor(&sym, &jac).map_err(|_| PlantError::PowerFlow {
            iterations,
            mismatch_pu: worst,
            worst_bus: case.bus[at].id,
        })?;
        let mut dx: Vec<f64> = f.iter().map(|x| -x).collect();
        lu.solve_in_place(&mut dx, &mut work);
        for &i in &pvpq {
            va[i] += dx[pos_a[i]];
        }
        for &i in &pq {
            vm[i] += dx[na + pos_m[i]];
        }
        iterations += 1;
    }

    Ok((vm, va, iterations))
}
