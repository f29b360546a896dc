//! The network seen by the machines during the simulation: Ybus plus
//! constant-impedance loads, fault shunts and each machine's Norton
//! admittance 1/(ra + j x'd), Kron-reduced onto the machines' internal
//! nodes. The reduction is the cached "factorization" of a topology: it is
//! recomputed only when an event changes the network.

use crate::case::Case;
use crate::error::{PlantError, Result};
use crate::ybus::build_ybus;
use nalgebra::DMatrix;
use num_complex::Complex64 as C64;

/// What the network is made of at one moment.
#[derive(Debug, Clone, PartialEq)]
pub struct Topology {
    /// Branch k in service.
    pub in_service: Vec<bool>,
    /// Fault shunts to ground: (bus index, admittance pu).
    pub faults: Vec<(usize, C64)>,
}

/// The constant parts: base Ybus pieces that do not change with events.
#[derive(Debug, Clone)]
pub struct NetworkModel {
    /// Constant-impedance load admittance per bus (from the power flow).
    pub y_load_pu: Vec<C64>,
    /// Norton admittance of each machine, 1/(ra + j x'd), system base.
    pub y_gen_pu: Vec<C64>,
    /// Bus index of each machine's terminal.
    pub gen_bus: Vec<usize>,
}

/// A reduced network: internal-node currents I = Y_red E for internal
/// voltages E behind each machine's 1/y_gen.
#[derive(Debug, Clone)]
pub struct Reduced {
    pub y_red: DMatrix<C64>,
}

impl NetworkModel {
    /// Kron-reduce the network of `topo` onto the machine internal nodes.
    pub fn reduce(&self, case: &Case, topo: &Topology) -> Result<Reduced> {
        let n = case.bus.len();
        let m = self.y_gen_pu.len();
        let mut d = build_ybus(case, &topo.in_service);
        for i in 0..n {
            d[(i, i)] += self.y_load_pu[i];
        }
        for (g, &b) in self.gen_bus.iter().enumerate() {
            d[(b, b)] += self.y_gen_pu[g];
        }
        for &(b, y) in &topo.faults {
            d[(b, b)] += y;
        }
        // Bus voltages for unit internal voltages: D V = y_gen at the terminals.
        let mut rhs = DMatrix::from_element(n, m, C64::new(0.0, 0.0));
        for (g, &b) in self.gen_bus.iter().enumerate() {
            rhs[(b, g)] = self.y_gen_pu[g];
        }
        let x = d.lu().solve(&rhs).ok_or_else(|| PlantError::Config {
            setting: "network".into(),
            reason: "the network admittance matrix is singular (an island with no path to ground?)"
                .into(),
        })?;
        let mut y_red = DMatrix::from_element(m, m, C64::new(0.0, 0.0));
        for g in 0..m {
            let yg = self.y_gen_pu[g];
            for k in 0..m {
                let vt = x[(self.gen_bus[g], k)];
                // I_g = y_g (E_g - V_t,g)
                let e = if g == k {
                    C64::new(1.0, 0.0)
                } else {
                    C64::new(0.0, 0.0)
                };
                y_red[(g, k)] = yg * (e - vt);
            }
        }
        Ok(Reduced { y_red })
    }
}
