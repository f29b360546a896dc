//! Physical coupling between generators (the Kron-reduced generator
//! network), the EM-wave delay bounds t_ij^max (Table III), and the
//! cyber-physical coupling graph G_cp of eq. (5).

use crate::em_wave::{EmParams, FIBRE_SPEED_M_PER_S, METRES_PER_MILE, associate, propagation_delay_s};
use crate::error::{AnalysisError, Result};
use nalgebra::DMatrix;
use num_complex::Complex64 as C64;
use plant_sim::Case;
use plant_sim::network::{NetworkModel, Topology};

/// Generators and how strongly the network couples them.
#[derive(Debug, Clone)]
pub struct PhysicalCoupling {
    pub names: Vec<String>,
    pub buses: Vec<u32>,
    /// Inertia on the system base, s.
    pub h_s: Vec<f64>,
    /// Kron-reduced admittance between internal nodes, pu.
    pub y_red: DMatrix<C64>,
}

impl PhysicalCoupling {
    /// Reduce `case`'s network (branches with r, x, charging and taps; no
    /// loads, no shunts) extended by an internal node behind j x'd for each
    /// generator onto those internal nodes (DESIGN section 4).
    pub fn of_case(case: &Case) -> Result<PhysicalCoupling> {
        let mut net_case = case.clone();
        net_case.shunt.clear();
        net_case.load.clear();
        let idx = net_case.bus_index();
        let gen_bus: Vec<usize> = case.generator.iter().map(|g| idx[&g.bus]).collect();
        let y_gen: Vec<C64> =
            case.generator.iter().map(|g| C64::new(0.0, -1.0 / g.on_system_base(case.base_mva).x_dp_pu)).collect();
        let model = NetworkModel::new(&net_case, vec![C64::new(0.0, 0.0); case.bus.len()], y_gen, gen_bus);
        let topo = Topology { in_service: vec![true; case.branch.len()], faults: vec![], added: vec![] };
        let red = model.factor(&net_case, &topo, true)?;
        Ok(PhysicalCoupling {
            names: case.generator.iter().map(|g| g.name.clone()).collect(),
            buses: case.generator.iter().map(|g| g.bus).collect(),
            h_s: case.generator.iter().map(|g| g.on_system_base(case.base_mva).h_s).collect(),
            y_red: red.y_red.expect("requested"),
        })
    }

    pub fn len(&self) -> usize {
        self.names.len()
    }

    pub fn is_empty(&self) -> bool {
        self.names.is_empty()
    }

    /// |Y_red[i, j]|, pu: the physical coupling (0 when no path). The
    /// mean of both orientations, so the graph is exactly undirected
    /// (Y_red is symmetric up to round-off without phase shifters).
    pub fn y_pu(&self, i: usize, j: usize) -> f64 {
        0.5 * (self.y_red[(i, j)].norm() + self.y_red[(j, i)].norm())
    }

    /// Z_ij = 1 / |Y_red[i, j]|, pu (infinite when no path).
    pub fn z_pu(&self, i: usize, j: usize) -> f64 {
        1.0 / self.y_pu(i, j)
    }

    /// Whether power can flow between i and j at all (eq. 5 needs it).
    pub fn connected(&self, i: usize, j: usize) -> bool {
        // Entries of a reduced connected network are far above round-off.
        self.y_pu(i, j) > 1e-9 * self.y_pu(i, i).max(self.y_pu(j, j))
    }

    /// The generator named `name` ("G3"), or the one at bus `name` ("32").
    pub fn find(&self, name: &str) -> std::result::Result<usize, crate::error::GeneratorLookupError> {
        if let Some(i) = self.names.iter().position(|n| n == name) {
            return Ok(i);
        }
        if let Ok(bus) = name.parse::<u32>() {
            let at: Vec<usize> = (0..self.len()).filter(|&i| self.buses[i] == bus).collect();
            return match at.len() {
                1 => Ok(at[0]),
                0 => Err(crate::error::GeneratorLookupError::NoGenerator { bus }),
                n => Err(crate::error::GeneratorLookupError::Several { bus, n }),
            };
        }
        Err(crate::error::GeneratorLookupError::Unknown {
            name: name.to_string(),
            first: self.names[0].clone(),
            last: self.names[self.len() - 1].clone(),
        })
    }
}

/// The documented Table III interpretation of NE-39 (docs/coupling.md): the
/// built-in network with PST's line data where it differs from MATPOWER,
/// i.e. b(25-26) = 0.513 and the 6-31 step-up transformer at ratio 0.9 on
/// the bus-6 side. The paper does not state its data; with this
/// interpretation eq. (13) reproduces all 45 entries of Table III within 0.03 %.
pub fn ne39_table_iii_case() -> Case {
    let mut case = Case::ne39();
    let k = case.find_branch(25, 26, None).expect("NE-39 has 25-26");
    case.branch[k].b_pu = 0.513;
    let k = case.find_branch(6, 31, None).expect("NE-39 has 6-31");
    let br = &mut case.branch[k];
    (br.from, br.to, br.tap) = (6, 31, 0.9);
    case.name = "ne39-table-iii".into();
    case
}

/// One pair's EM-wave delay bound.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DelayBound {
    pub i: usize,
    pub j: usize,
    pub t_max_s: f64,
    pub z_pu: f64,
}

/// t_ij^max (eq. 13) for every generator pair i < j that the network connects.
pub fn delay_bounds(pc: &PhysicalCoupling, em: &EmParams) -> Vec<DelayBound> {
    let mut out = Vec::new();
    for i in 0..pc.len() {
        for j in i + 1..pc.len() {
            if pc.connected(i, j) {
                let z = pc.z_pu(i, j);
                out.push(DelayBound { i, j, t_max_s: em.t_max_between_s(z, pc.h_s[i], pc.h_s[j]), z_pu: z });
            }
        }
    }
    out
}

/// The smallest bound t^max* (the first such pair if several tie).
pub fn smallest_bound(bounds: &[DelayBound]) -> Option<DelayBound> {
    bounds.iter().copied().reduce(|a, b| if b.t_max_s < a.t_max_s { b } else { a })
}

/// A communication link between two agents with its measurement delay.
#[derive(Debug, Clone, PartialEq)]
pub struct CommLink {
    pub a: usize,
    pub b: usize,
    pub delay_s: f64,
}

/// Delay of a fibre link laid along the equivalent distance between i and
/// j, plus a fixed sensing/processing/transmission delay.
pub fn fibre_delay_s(pc: &PhysicalCoupling, em: &EmParams, i: usize, j: usize, extra_s: f64) -> f64 {
    let d_m = em.equivalent_distance_miles(pc.z_pu(i, j)) * METRES_PER_MILE;
    propagation_delay_s(d_m, FIBRE_SPEED_M_PER_S) + extra_s
}

/// Edge weights of G_cp (eq. 5) among the generators: the physical coupling
/// |Y_red| everywhere, and for each communication link the association of
/// eq. (14) of its cyber admittance (eq. 11) with the physical one.
pub fn coupling_weights(pc: &PhysicalCoupling, em: &EmParams, links: &[CommLink]) -> Result<DMatrix<f64>> {
    let n = pc.len();
    let mut w = DMatrix::from_fn(n, n, |i, j| if i == j || !pc.connected(i, j) { 0.0 } else { pc.y_pu(i, j) });
    for l in links {
        let name = |k: usize| pc.names.get(k).cloned().unwrap_or_else(|| format!("#{k}"));
        let label = format!("{}-{}", name(l.a), name(l.b));
        let err = |reason: String| AnalysisError::Link { link: label.clone(), reason };
        if l.a >= n || l.b >= n {
            return Err(err(format!("refers to an agent outside 1..{n}")));
        }
        if l.a == l.b {
            return Err(err("joins an agent to itself".into()));
        }
        if !(l.delay_s.is_finite() && l.delay_s > 0.0) {
            return Err(err(format!(
                "delay {} s must be a positive, finite number (eq. 14 is defined for t > 0)",
                l.delay_s
            )));
        }
        if !pc.connected(l.a, l.b) {
            return Err(err("the agents have no physical path between them; eq. (5) needs one".into()));
        }
        let (h_a, h_b, z) = (pc.h_s[l.a], pc.h_s[l.b], pc.z_pu(l.a, l.b));
        let y_cyber = em.y_cyber_between_pu(l.delay_s, z, h_a, h_b);
        let t_max = em.t_max_between_s(z, h_a, h_b);
        let y = associate(pc.y_pu(l.a, l.b), y_cyber, l.delay_s, t_max);
        w[(l.a, l.b)] = y;
        w[(l.b, l.a)] = y;
    }
    Ok(w)
}

/// G_cp on the paper's node set (its section II: "the node set V-bar = V
/// denotes ... the physical graph buses"): one node per bus, in case order.
/// Physical edges weigh |1 / (r + j x)| of each branch (parallel branches
/// summed; charging, taps and loads left out, as in the generator graph).
/// A communication link between generators a and b joins their buses with
/// the association of eq. (14): its cyber admittance (eq. 10, with the
/// generators' coupling impedance and inertias, as in the generator graph)
/// while its delay is below t_ab^max; beyond, the buses keep only the line
/// between them if there is one (eq. 5: no edge otherwise).
pub fn bus_coupling_weights(
    case: &Case,
    pc: &PhysicalCoupling,
    em: &EmParams,
    links: &[CommLink],
) -> Result<DMatrix<f64>> {
    let idx = case.bus_index();
    let n = case.bus.len();
    let mut w = DMatrix::<f64>::zeros(n, n);
    for br in &case.branch {
        let (i, j) = (idx[&br.from], idx[&br.to]);
        if i == j {
            continue;
        }
        let y = 1.0 / C64::new(br.r_pu, br.x_pu).norm();
        w[(i, j)] += y;
        w[(j, i)] += y;
    }
    let physical = w.clone();
    for l in links {
        let name = |k: usize| pc.names.get(k).cloned().unwrap_or_else(|| format!("#{k}"));
        let label = format!("{}-{}", name(l.a), name(l.b));
        let err = |reason: String| AnalysisError::Link { link: label.clone(), reason };
        if l.a >= pc.len() || l.b >= pc.len() {
            return Err(err(format!("refers to an agent outside 1..{}", pc.len())));
        }
        let (i, j) = (idx[&pc.buses[l.a]], idx[&pc.buses[l.b]]);
        if i == j {
            return Err(err(format!("both generators are at bus {}: the bus graph has no edge for it", pc.buses[l.a])));
        }
        if !(l.delay_s.is_finite() && l.delay_s > 0.0) {
            return Err(err(format!("delay {} s must be a positive, finite number", l.delay_s)));
        }
        if !pc.connected(l.a, l.b) {
            return Err(err("the agents have no physical path between them; eq. (5) needs one".into()));
        }
        let (h_a, h_b, z) = (pc.h_s[l.a], pc.h_s[l.b], pc.z_pu(l.a, l.b));
        let y = associate(
            physical[(i, j)],
            em.y_cyber_between_pu(l.delay_s, z, h_a, h_b),
            l.delay_s,
            em.t_max_between_s(z, h_a, h_b),
        );
        w[(i, j)] = y;
        w[(j, i)] = y;
    }
    Ok(w)
}

#[cfg(test)]
mod bus_graph_tests {
    use super::*;

    /// A fast link joins the two generator buses with its cyber admittance;
    /// beyond t_max the edge is gone (no line joins NE-39's generator buses),
    /// and every other weight is the line admittance.
    #[test]
    fn bus_graph_edges_follow_eq_5_and_14() {
        let case = Case::ne39();
        let pc = PhysicalCoupling::of_case(&case).unwrap();
        let em = EmParams::paper(case.frequency_hz);
        let idx = case.bus_index();
        let (a, b) = (5, 6); // G6, G7: t_max about 0.206 s
        let (i, j) = (idx[&pc.buses[a]], idx[&pc.buses[b]]);
        let phys = bus_coupling_weights(&case, &pc, &em, &[]).unwrap();
        assert_eq!(phys[(i, j)], 0.0);
        let t_max = em.t_max_between_s(pc.z_pu(a, b), pc.h_s[a], pc.h_s[b]);
        let fast = bus_coupling_weights(&case, &pc, &em, &[CommLink { a, b, delay_s: 0.5 * t_max }]).unwrap();
        let y = em.y_cyber_between_pu(0.5 * t_max, pc.z_pu(a, b), pc.h_s[a], pc.h_s[b]);
        assert_eq!(fast[(i, j)], y);
        assert_eq!(fast[(j, i)], y);
        let slow = bus_coupling_weights(&case, &pc, &em, &[CommLink { a, b, delay_s: 1.01 * t_max }]).unwrap();
        assert_eq!(slow, phys);
        let k = case.find_branch(16, 17, None).unwrap();
        let br = &case.branch[k];
        let y_line = 1.0 / (br.r_pu * br.r_pu + br.x_pu * br.x_pu).sqrt();
        assert!((fast[(idx[&16], idx[&17])] - y_line).abs() < 1e-12 * y_line);
    }
}
