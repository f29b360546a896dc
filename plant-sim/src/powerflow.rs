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
}

impl Default for PowerFlowOptions {
    fn default() -> Self {
        PowerFlowOptions { tolerance_pu: 1e-10, max_iterations: 30 }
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
    pub iterations: usize,
    /// Largest absolute P or Q mismatch at the solution, recomputed.
    pub mismatch_pu: f64,
}

/// Solve the power flow of `case` with all branches in service.
pub fn solve(case: &Case, opts: PowerFlowOptions) -> Result<PowerFlowSolution> {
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
        if case.bus[i].kind != BusKind::Pq {
            vm[i] = g.vset_pu;
        }
    }
    // Unknowns: angles of non-slack buses, magnitudes of PQ buses.
    let pvpq: Vec<usize> = (0..n).filter(|&i| case.bus[i].kind != BusKind::Slack).collect();
    let pq: Vec<usize> = (0..n).filter(|&i| case.bus[i].kind == BusKind::Pq).collect();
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

    let s = injections(&vm, &va);
    let (_, mismatch_pu, _) = mismatch(&s);
    let v_pu: Vec<C64> = (0..n).map(|i| C64::from_polar(vm[i], va[i])).collect();
    // Generator outputs: bus injection plus the bus's load; reactive power
    // shared among a bus's machines in proportion to their ratings, active
    // power as scheduled except at the slack, which takes the remainder.
    let mut load_pu = vec![C64::new(0.0, 0.0); n];
    for l in &case.load {
        load_pu[idx[&l.bus]] += C64::new(l.p_mw, l.q_mvar) / case.base_mva;
    }
    let mut s_gen_pu = Vec::with_capacity(case.generator.len());
    for g in &case.generator {
        let i = idx[&g.bus];
        let at_bus: Vec<_> = case.generator.iter().filter(|o| o.bus == g.bus).collect();
        let total = s[i] + load_pu[i];
        let mva: f64 = at_bus.iter().map(|o| o.mbase_mva).sum();
        let share = g.mbase_mva / mva;
        let p = if case.bus[i].kind == BusKind::Slack { total.re * share } else { g.p_mw / case.base_mva };
        s_gen_pu.push(C64::new(p, total.im * share));
    }
    Ok(PowerFlowSolution { v_pu, s_inj_pu: s, s_gen_pu, iterations, mismatch_pu })
}
