//! The network seen by the machines during the simulation: Ybus plus
//! constant-impedance loads, fault shunts and each machine's Norton
//! admittance 1/(ra + j x'd), factored sparsely once per topology (the
//! cached factorization, refreshed only when an event changes the network).
//!
//! Two ways to get machine currents from internal voltages E:
//! - reduced: the network Kron-reduced onto the machines' internal nodes,
//!   I = Y_red E, a dense m x m product (best for a few machines, and the
//!   form the saliency solve needs);
//! - sparse: V = D^-1 (y_g E_g at the terminals), I_g = y_g (E_g - V_t,g), two
//!   sparse triangular solves (best for many machines).

use crate::case::Case;
use crate::error::{PlantError, Result};
use crate::sparse::{SparseLu, Symbolic};
use crate::ybus::ybus_triplets;
use nalgebra::DMatrix;
use num_complex::Complex64 as C64;

/// What the network is made of at one moment.
#[derive(Debug, Clone, PartialEq)]
pub struct Topology {
    /// Branch k in service.
    pub in_service: Vec<bool>,
    /// Fault shunts to ground: (bus index, admittance pu).
    pub faults: Vec<(usize, C64)>,
    /// Load steps and switched shunts: admittance added at a bus (pu);
    /// a load step is (factor - 1) x the bus's power-flow load admittance.
    pub added: Vec<(usize, C64)>,
}

/// The parts that do not change with events.
#[derive(Debug, Clone)]
pub struct NetworkModel {
    /// Constant-impedance load admittance per bus (from the power flow).
    pub y_load_pu: Vec<C64>,
    /// Norton admittance of each machine, 1/(ra + j x'd), system base; 0
    /// for a tripped machine (it neither injects nor loads the network).
    pub y_gen_pu: Vec<C64>,
    /// The same with every machine in service.
    pub y_gen_in_service_pu: Vec<C64>,
    /// Bus index of each machine's terminal.
    pub gen_bus: Vec<usize>,
    /// Ordering and fill of the bus matrix with every branch in service
    /// (trips only remove values, faults only add to the diagonal).
    pub symbolic: Symbolic,
}

/// One topology's factorization, and the reduced matrix when wanted.
#[derive(Debug, Clone)]
pub struct Reduced {
    pub lu: SparseLu<C64>,
    /// Y_red (m x m), present when the reduced form is used.
    pub y_red: Option<DMatrix<C64>>,
}

impl NetworkModel {
    pub fn new(case: &Case, y_load_pu: Vec<C64>, y_gen_pu: Vec<C64>, gen_bus: Vec<usize>) -> NetworkModel {
        let idx = case.bus_index();
        let edges = case.branch.iter().map(|b| (idx[&b.from], idx[&b.to]));
        let symbolic = Symbolic::new(case.bus.len(), edges);
        NetworkModel { y_load_pu, y_gen_in_service_pu: y_gen_pu.clone(), y_gen_pu, gen_bus, symbolic }
    }

    /// Factor the network of `topo`, and Kron-reduce it onto the machine
    /// internal nodes if `with_reduced`.
    pub fn factor(&self, case: &Case, topo: &Topology, with_reduced: bool) -> Result<Reduced> {
        let n = case.bus.len();
        let m = self.y_gen_pu.len();
        let mut trip = ybus_triplets(case, &topo.in_service);
        for i in 0..n {
            trip.push((i, i, self.y_load_pu[i]));
        }
        for (g, &b) in self.gen_bus.iter().enumerate() {
            trip.push((b, b, self.y_gen_pu[g]));
        }
        for &(b, y) in topo.faults.iter().chain(&topo.added) {
            trip.push((b, b, y));
        }
        let lu = SparseLu::factor(&self.symbolic, &trip).map_err(|p| PlantError::Config {
            setting: "network".into(),
            reason: format!(
                "the network matrix is singular at bus {} (an island without a machine, load or shunt?)",
                case.bus[p.0].id
            ),
        })?;
        let y_red = with_reduced.then(|| {
            // Column k: bus voltages for E_k = 1, others 0; I_g = y_g (E_g - V_t,g).
            let mut y_red = DMatrix::from_element(m, m, C64::new(0.0, 0.0));
            let mut rhs = vec![C64::new(0.0, 0.0); n];
            let mut work = vec![C64::new(0.0, 0.0); n];
            for k in 0..m {
                rhs.iter_mut().for_each(|v| *v = C64::new(0.0, 0.0));
                rhs[self.gen_bus[k]] = self.y_gen_pu[k];
                lu.solve_in_place(&mut rhs, &mut work);
                for g in 0..m {
                    let e = if g == k { C64::new(1.0, 0.0) } else { C64::new(0.0, 0.0) };
                    y_red[(g, k)] = self.y_gen_pu[g] * (e - rhs[self.gen_bus[g]]);
                }
            }
            y_red
        });
        Ok(Reduced { lu, y_red })
    }

    /// Bus voltages (in `case.bus` order) for machine source voltages `e`:
    /// the machines' Norton injections through the factored network.
    pub fn bus_voltages(&self, red: &Reduced, e: &[C64], v: &mut [C64], work: &mut [C64]) {
        v.iter_mut().for_each(|x| *x = C64::new(0.0, 0.0));
        for (g, &b) in self.gen_bus.iter().enumerate() {
            v[b] += self.y_gen_pu[g] * e[g];
        }
        red.lu.solve_in_place(v, work);
    }

    /// Machine currents for internal voltages `e` by sparse solves;
    /// `v` (length n) and `work` are scratch.
    pub fn currents_sparse(&self, red: &Reduced, e: &[C64], i_out: &mut [C64], v: &mut [C64], work: &mut [C64]) {
        v.iter_mut().for_each(|x| *x = C64::new(0.0, 0.0));
        for (g, &b) in self.gen_bus.iter().enumerate() {
            v[b] += self.y_gen_pu[g] * e[g];
        }
        red.lu.solve_in_place(v, work);
        for (g, &b) in self.gen_bus.iter().enumerate() {
            i_out[g] = self.y_gen_pu[g] * (e[g] - v[b]);
        }
    }
}
