//! Bus admittance matrix (system per unit) from branches and shunts, kept
//! sparse (compressed rows) so that large cases stay cheap.

use crate::case::{Branch, Case};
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

/// Ybus entries as (row, column, value) triplets in `case.bus` order, for
/// the branches with `in_service[k]` and the case's fixed shunts.
/// Duplicates are to be summed.
pub fn ybus_triplets(case: &Case, in_service: &[bool]) -> Vec<(usize, usize, C64)> {
    let idx = case.bus_index();
    let mut t = Vec::with_capacity(4 * case.branch.len() + case.shunt.len());
    for (k, br) in case.branch.iter().enumerate() {
        if !in_service[k] {
            continue;
        }
        let (f, to) = (idx[&br.from], idx[&br.to]);
        let [yff, yft, ytf, ytt] = branch_admittances(br);
        t.extend([(f, f, yff), (f, to, yft), (to, f, ytf), (to, to, ytt)]);
    }
    for s in &case.shunt {
        let i = idx[&s.bus];
        t.push((i, i, C64::new(s.g_mw, s.b_mvar) / case.base_mva));
    }
    t
}

/// A square sparse matrix in compressed rows (duplicates summed).
#[derive(Debug, Clone)]
pub struct Csr {
    pub n: usize,
    pub row_ptr: Vec<usize>,
    pub col: Vec<usize>,
    pub val: Vec<C64>,
}

impl Csr {
    pub fn from_triplets(n: usize, trip: &[(usize, usize, C64)]) -> Csr {
        let mut rows: Vec<Vec<(usize, C64)>> = vec![Vec::new(); n];
        for &(i, j, v) in trip {
            rows[i].push((j, v));
        }
        let mut row_ptr = Vec::with_capacity(n + 1);
        let (mut col, mut val) = (Vec::new(), Vec::new());
        row_ptr.push(0);
        for r in &mut rows {
            r.sort_by_key(|e| e.0);
            for &(j, v) in r.iter() {
                if col.len() > *row_ptr.last().unwrap() && *col.last().unwrap() == j {
                    *val.last_mut().unwrap() += v;
                } else {
                    col.push(j);
                    val.push(v);
                }
            }
            row_ptr.push(col.len());
        }
        Csr { n, row_ptr, col, val }
    }

    /// Entries of row i as (column, value).
    pub fn row(&self, i: usize) -> impl Iterator<Item = (usize, C64)> + '_ {
        (self.row_ptr[i]..self.row_ptr[i + 1]).map(move |s| (self.col[s], self.val[s]))
    }

    /// out = self * v
    pub fn mul(&self, v: &[C64], out: &mut [C64]) {
        for (i, o) in out.iter_mut().enumerate() {
            *o = self.row(i).map(|(j, y)| y * v[j]).sum();
        }
    }
}
