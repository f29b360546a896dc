//! Graph Laplacians of weighted undirected graphs (symmetric weight
//! matrices with a zero diagonal) and algebraic connectivity.

use nalgebra::{DMatrix, SymmetricEigen};

/// Combinatorial Laplacian L = D - W.
pub fn laplacian(w: &DMatrix<f64>) -> DMatrix<f64> {
    let n = w.nrows();
    let mut l = -w.clone();
    for i in 0..n {
        l[(i, i)] = w.row(i).iter().enumerate().filter(|(j, _)| *j != i).map(|(_, v)| v).sum();
    }
    l
}

/// Normalized Laplacian L = I - D^-1/2 W D^-1/2 (an isolated node gets a 0 row).
pub fn normalized_laplacian(w: &DMatrix<f64>) -> DMatrix<f64> {
    let n = w.nrows();
    let d: Vec<f64> = (0..n).map(|i| (0..n).filter(|&j| j != i).map(|j| w[(i, j)]).sum()).collect();
    let s: Vec<f64> = d.iter().map(|&x| if x > 0.0 { 1.0 / x.sqrt() } else { 0.0 }).collect();
    DMatrix::from_fn(n, n, |i, j| if i == j { if d[i] > 0.0 { 1.0 } else { 0.0 } } else { -s[i] * w[(i, j)] * s[j] })
}

/// Eigenvalues in ascending order.
pub fn eigenvalues(m: &DMatrix<f64>) -> Vec<f64> {
    let mut ev: Vec<f64> = SymmetricEigen::new(m.clone()).eigenvalues.iter().copied().collect();
    ev.sort_by(|a, b| a.total_cmp(b));
    ev
}

/// Second-smallest eigenvalue of the normalized Laplacian (what the paper's
/// Fig. 7 plots); 0 for a disconnected graph.
pub fn algebraic_connectivity_normalized(w: &DMatrix<f64>) -> f64 {
    eigenvalues(&normalized_laplacian(w))[1]
}

/// Second-smallest eigenvalue of the combinatorial Laplacian (Fiedler value).
pub fn algebraic_connectivity(w: &DMatrix<f64>) -> f64 {
    eigenvalues(&laplacian(w))[1]
}
