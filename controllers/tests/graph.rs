use controllers::graph::*;
use nalgebra::DMatrix;

fn path(n: usize) -> DMatrix<f64> {
    DMatrix::from_fn(n, n, |i, j| if i.abs_diff(j) == 1 { 1.0 } else { 0.0 })
}

fn complete(n: usize) -> DMatrix<f64> {
    DMatrix::from_fn(n, n, |i, j| if i != j { 1.0 } else { 0.0 })
}

#[test]
fn known_spectra() {
    // Path P_n: normalized eigenvalues 1 - cos(pi k / (n - 1)); combinatorial
    // 2 - 2 cos(pi k / n). Complete K_n: normalized n/(n-1), combinatorial n.
    for n in [2, 3, 5, 10] {
        let pi = std::f64::consts::PI;
        let l2n = algebraic_connectivity_normalized(&path(n));
        assert!((l2n - (1.0 - (pi / (n as f64 - 1.0)).cos())).abs() < 1e-12, "P{n}: {l2n}");
        let l2 = algebraic_connectivity(&path(n));
        assert!((l2 - (2.0 - 2.0 * (pi / n as f64).cos())).abs() < 1e-12, "P{n}: {l2}");
        let k = n as f64;
        assert!((algebraic_connectivity_normalized(&complete(n)) - k / (k - 1.0)).abs() < 1e-12);
        assert!((algebraic_connectivity(&complete(n)) - k).abs() < 1e-12);
    }
}

#[test]
fn disconnected_graph_has_zero_connectivity() {
    let mut w = path(6);
    w[(2, 3)] = 0.0;
    w[(3, 2)] = 0.0;
    assert!(algebraic_connectivity_normalized(&w).abs() < 1e-12);
    assert!(algebraic_connectivity(&w).abs() < 1e-12);
}

/// The Fiedler value of the combinatorial Laplacian never decreases when
/// edge weight is added (L grows by a positive semidefinite term).
#[test]
fn combinatorial_connectivity_is_monotone_in_added_weight() {
    let mut w = path(7);
    let mut last = algebraic_connectivity(&w);
    for (i, j, add) in [(0, 6, 0.3), (1, 4, 2.0), (2, 5, 0.01), (0, 3, 5.0), (0, 1, 10.0)] {
        w[(i, j)] += add;
        w[(j, i)] += add;
        let now = algebraic_connectivity(&w);
        assert!(now >= last - 1e-12, "adding {add} to {i}-{j}: {last} -> {now}");
        last = now;
    }
}

/// The normalized one is not monotone in general (so a comparison of
/// scenarios by normalized lambda_2, as in Fig. 7, is a comparison of
/// graphs, not an ordering by total weight): making one edge of a path
/// heavy lowers it.
#[test]
fn normalized_connectivity_is_not_monotone_in_general() {
    let mut w = path(4);
    let before = algebraic_connectivity_normalized(&w);
    w[(0, 1)] = 100.0;
    w[(1, 0)] = 100.0;
    let after = algebraic_connectivity_normalized(&w);
    assert!(after < before, "{before} -> {after}");
}
