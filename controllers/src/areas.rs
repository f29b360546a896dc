//! Control areas by spectral clustering of the generator admittance graph,
//! their head generators, and the paper's communication scenarios A, B, C.

use crate::error::{AnalysisError, Result};
use crate::graph::normalized_laplacian;
use nalgebra::{DMatrix, SymmetricEigen};

/// A partition of the generators into areas.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Areas {
    /// Area of each generator, 0-based; areas are numbered in the order of
    /// their lowest-numbered generator, so the labelling is deterministic.
    pub area_of: Vec<usize>,
    /// Generators of each area, ascending.
    pub members: Vec<Vec<usize>>,
    /// Head of each area: its largest-inertia generator (the paper's rule;
    /// ties go to the lower index).
    pub heads: Vec<usize>,
}

/// Spectral clustering (Ng, Jordan, Weiss): the k eigenvectors of the
/// normalized Laplacian of `w` with the smallest eigenvalues, rows scaled to
/// unit length, then k-means with farthest-point seeding from generator 0.
/// Everything depends only on distances between the embedded rows, which
/// are the same for any sign or basis choice of the eigenvectors, so the
/// result is deterministic.
pub fn spectral_areas(w: &DMatrix<f64>, h_s: &[f64], k: usize) -> Result<Areas> {
    let n = w.nrows();
    if k == 0 || k > n {
        return Err(AnalysisError::Config {
            setting: "number of areas".into(),
            reason: format!("k = {k} must be between 1 and the number of generators, {n}"),
        });
    }
    let eig = SymmetricEigen::new(normalized_laplacian(w));
    let mut order: Vec<usize> = (0..n).collect();
    order.sort_by(|&a, &b| eig.eigenvalues[a].total_cmp(&eig.eigenvalues[b]));
    let mut x = DMatrix::from_fn(n, k, |i, c| eig.eigenvectors[(i, order[c])]);
    for i in 0..n {
        let norm = x.row(i).norm();
        if norm > 0.0 {
            x.row_mut(i).scale_mut(1.0 / norm);
        }
    }
    let dist2 = |a: usize, b: &[f64]| (0..k).map(|c| (x[(a, c)] - b[c]).powi(2)).sum::<f64>();
    // Farthest-point seeds.
    let mut seeds = vec![0usize];
    while seeds.len() < k {
        let far = (0..n)
            .filter(|i| !seeds.contains(i))
            .max_by(|&a, &b| {
                let da =
                    seeds.iter().map(|&s| dist2(a, x.row(s).clone_owned().as_slice())).fold(f64::INFINITY, f64::min);
                let db =
                    seeds.iter().map(|&s| dist2(b, x.row(s).clone_owned().as_slice())).fold(f64::INFINITY, f64::min);
                da.total_cmp(&db).then(b.cmp(&a))
            })
            .expect("k <= n");
        seeds.push(far);
    }
    let mut centres: Vec<Vec<f64>> = seeds.iter().map(|&s| x.row(s).iter().copied().collect()).collect();
    let mut label = vec![0usize; n];
    for _ in 0..100 {
        let new: Vec<usize> = (0..n)
            .map(|i| (0..k).min_by(|&a, &b| dist2(i, &centres[a]).total_cmp(&dist2(i, &centres[b]))).unwrap())
            .collect();
        let changed = new != label;
        label = new;
        for (c, centre) in centres.iter_mut().enumerate() {
            let pts: Vec<usize> = (0..n).filter(|&i| label[i] == c).collect();
            if !pts.is_empty() {
                for (d, v) in centre.iter_mut().enumerate() {
                    *v = pts.iter().map(|&i| x[(i, d)]).sum::<f64>() / pts.len() as f64;
                }
            }
        }
        if !changed {
            break;
        }
    }
    // Relabel by lowest member; drop empty clusters (cannot happen with
    // distinct seeds, but a label must never point at nothing).
    let mut map = vec![usize::MAX; k];
    let mut next = 0;
    for i in 0..n {
        if map[label[i]] == usize::MAX {
            map[label[i]] = next;
            next += 1;
        }
    }
    let area_of: Vec<usize> = label.iter().map(|&l| map[l]).collect();
    let members: Vec<Vec<usize>> = (0..next).map(|a| (0..n).filter(|&i| area_of[i] == a).collect()).collect();
    let heads = members
        .iter()
        .map(|m| *m.iter().reduce(|best, g| if h_s[*g] > h_s[*best] { g } else { best }).expect("non-empty"))
        .collect();
    Ok(Areas { area_of, members, heads })
}

/// The paper's distributed-control communication scenarios (section IV-B).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Scenario {
    /// All-to-all inside each area.
    A,
    /// The head of each area to each other member.
    B,
    /// A, plus links between every pair of heads.
    C,
}

impl Scenario {
    pub const ALL: [Scenario; 3] = [Scenario::A, Scenario::B, Scenario::C];

    pub fn name(self) -> &'static str {
        match self {
            Scenario::A => "A",
            Scenario::B => "B",
            Scenario::C => "C",
        }
    }

    /// The communication links (agent pairs, a < b) of this scenario.
    pub fn links(self, areas: &Areas) -> Vec<(usize, usize)> {
        let mut out = Vec::new();
        let pair = |a: usize, b: usize| (a.min(b), a.max(b));
        for (m, &head) in areas.members.iter().zip(&areas.heads) {
            match self {
                Scenario::A | Scenario::C => {
                    for (x, &a) in m.iter().enumerate() {
                        for &b in &m[x + 1..] {
                            out.push(pair(a, b));
                        }
                    }
                }
                Scenario::B => {
                    for &a in m.iter().filter(|&&a| a != head) {
                        out.push(pair(head, a));
                    }
                }
            }
        }
        if self == Scenario::C {
            for (x, &a) in areas.heads.iter().enumerate() {
                for &b in &areas.heads[x + 1..] {
                    out.push(pair(a, b));
                }
            }
        }
        out.sort_unstable();
        out
    }
}
