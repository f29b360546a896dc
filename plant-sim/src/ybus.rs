//! Bus admittance matrix (system per unit) from branches and shunts.

use crate::case::{Branch, Case};
use nalgebra::DMatrix;
use num_complex::Complex64 as C64;

/// The four pi-model admittances of a branch with an off-nominal tap on the
/// from side (MATPOWER / PSS/E convention): [y_ff, y_ft, y_tf, y_tt].
pub fn branch_admittances(br: &Branch) -> [C64; 4] {
    let y = C64::new(1.0, 0.0) / C64::new(br.r_pu, br.x_pu);
    let ysh = C64::new(0.0, br.b_pu / 2.0);
    let t = C64::from_polar(br.tap, br.shift_deg.to_radians());
    let yff = (y + ysh) / (br.tap * br.tap);
    let yft = -y / t.conj();
    let ytf = -y / t;
    let ytt = y + ysh;
    [yff, yft, ytf, ytt]
}

/// Dense Ybus of the in-service branches (`in_service[k]` for branch k) and
/// the case's fixed shunts. Rows and columns follow `case.bus` order.
pub fn build_ybus(case: &Case, in_service: &[bool]) -> DMatrix<C64> {
    let n = case.bus.len();
    let idx = case.bus_index();
    let mut y = DMatrix::from_element(n, n, C64::new(0.0, 0.0));
    for (k, br) in case.branch.iter().enumerate() {
        if !in_service[k] {
            continue;
        }
        let (f, t) = (idx[&br.from], idx[&br.to]);
        let [yff, yft, ytf, ytt] = branch_admittances(br);
        y[(f, f)] += yff;
        y[(f, t)] += yft;
        y[(t, f)] += ytf;
        y[(t, t)] += ytt;
    }
    for s in &case.shunt {
        let i = idx[&s.bus];
        y[(i, i)] += C64::new(s.g_mw, s.b_mvar) / case.base_mva;
    }
    y
}
