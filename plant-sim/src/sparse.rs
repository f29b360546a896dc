//! Sparse LU without pivoting for structurally symmetric matrices (bus
//! admittance matrices, Newton-Raphson Jacobians), with a minimum-degree
//! ordering. Power-network matrices are strongly diagonal (every bus has
//! its lines' series admittances on the diagonal, plus shunts, loads and
//! machines), which is why power-system simulators factor them without
//! pivoting; a zero pivot is reported, not hidden.
//!
//! The symbolic part (ordering and fill pattern) depends only on the
//! structure and is reused across numeric factorizations; the solve walks
//! flat arrays and does not allocate.

use num_complex::Complex64 as C64;
use std::collections::BTreeSet;
use std::ops::{Add, Div, Mul, Neg, Sub};

/// The arithmetic the factorization needs (f64 and Complex64).
pub trait Scalar:
    Copy + Add<Output = Self> + Sub<Output = Self> + Mul<Output = Self> + Div<Output = Self> + Neg<Output = Self>
{
    fn zero() -> Self;
    fn magnitude(self) -> f64;
}

impl Scalar for f64 {
    fn zero() -> Self {
        0.0
    }
    fn magnitude(self) -> f64 {
        self.abs()
    }
}

impl Scalar for C64 {
    fn zero() -> Self {
        C64::new(0.0, 0.0)
    }
    fn magnitude(self) -> f64 {
        self.norm()
    }
}

/// Ordering and fill pattern of an n x n structurally symmetric matrix.
#[derive(Debug, Clone)]
pub struct Symbolic {
    n: usize,
    /// perm[k]: the original index eliminated k-th.
    perm: Vec<usize>,
    /// pos[i]: elimination position of original index i.
    pos: Vec<usize>,
    /// For pivot k, the later pivots it couples to (sorted): the pattern of
    /// column k of L and of row k of U.
    ptr: Vec<usize>,
    idx: Vec<usize>,
}

impl Symbolic {
    /// Order by minimum degree (ties: lowest index, so it is deterministic)
    /// and record the fill. `edges` are off-diagonal (i, j) pairs; either
    /// orientation, duplicates allowed.
    pub fn new(n: usize, edges: impl IntoIterator<Item = (usize, usize)>) -> Symbolic {
        let mut adj: Vec<BTreeSet<usize>> = vec![BTreeSet::new(); n];
        for (i, j) in edges {
            if i != j {
                adj[i].insert(j);
                adj[j].insert(i);
            }
        }
        let mut perm = Vec::with_capacity(n);
        let mut coupled: Vec<Vec<usize>> = vec![Vec::new(); n];
        // The nodes left, ordered by (degree, index): the next pivot is the
        // first, found in O(log n) instead of a scan (a scan made the
        // ordering quadratic: 28 s for 80,000 buses). Only the neighbours
        // of a pivot change degree, and only they are re-keyed, so the
        // order is the same as the scan's.
        let mut queue: BTreeSet<(usize, usize)> = (0..n).map(|i| (adj[i].len(), i)).collect();
        while let Some((_, v)) = queue.pop_first() {
            perm.push(v);
            let nb: Vec<usize> = adj[v].iter().copied().collect();
            for &a in &nb {
                queue.remove(&(adj[a].len(), a));
                adj[a].remove(&v);
                for &b in &nb {
                    if a != b {
                        adj[a].insert(b);
                    }
                }
                queue.insert((adj[a].len(), a));
            }
            coupled[v] = nb;
            adj[v].clear();
        }
        Self::from_order(n, perm, coupled)
    }

    /// The same ordering found by scanning every remaining node for the
    /// minimum at each step: O(n^2). Kept as the reference the queue is
    /// tested against and as the benchmark's baseline.
    pub fn new_by_scan(n: usize, edges: impl IntoIterator<Item = (usize, usize)>) -> Symbolic {
        let mut adj: Vec<BTreeSet<usize>> = vec![BTreeSet::new(); n];
        for (i, j) in edges {
            if i != j {
                adj[i].insert(j);
                adj[j].insert(i);
            }
        }
        let mut done = vec![false; n];
        let mut perm = Vec::with_capacity(n);
        let mut coupled: Vec<Vec<usize>> = vec![Vec::new(); n];
        for _ in 0..n {
            let v = (0..n).filter(|&i| !done[i]).min_by_key(|&i| (adj[i].len(), i)).expect("a node remains");
            done[v] = true;
            perm.push(v);
            let nb: Vec<usize> = adj[v].iter().copied().collect();
            for &a in &nb {
                adj[a].remove(&v);
                for &b in &nb {
                    if a != b {
                        adj[a].insert(b);
                    }
                }
            }
            coupled[v] = nb;
            adj[v].clear();
        }
        Self::from_order(n, perm, coupled)
    }

    fn from_order(n: usize, perm: Vec<usize>, coupled: Vec<Vec<usize>>) -> Symbolic {
        let mut pos = vec![0; n];
        for (k, &v) in perm.iter().enumerate() {
            pos[v] = k;
        }
        let mut ptr = Vec::with_capacity(n + 1);
        let mut idx = Vec::new();
        ptr.push(0);
        for &v in &perm {
            let mut later: Vec<usize> = coupled[v].iter().map(|&o| pos[o]).collect();
            later.sort_unstable();
            idx.extend(later);
            ptr.push(idx.len());
        }
        Symbolic { n, perm, pos, ptr, idx }
    }

    pub fn dim(&self) -> usize {
        self.n
    }

    /// Entries of L and U off the diagonal (each), after fill.
    pub fn fill_nnz(&self) -> usize {
        self.idx.len()
    }

    /// Slot of permuted entry (r, c), r != c, in the L or U value arrays.
    fn slot(&self, r: usize, c: usize) -> Option<(bool, usize)> {
        let (k, other, lower) = if r > c { (c, r, true) } else { (r, c, false) };
        let s = &self.idx[self.ptr[k]..self.ptr[k + 1]];
        s.binary_search(&other).ok().map(|t| (lower, self.ptr[k] + t))
    }
}

/// A numeric factorization A = L U (L unit lower) in the symbolic order.
#[derive(Debug, Clone)]
pub struct SparseLu<T> {
    sym: Symbolic,
    diag: Vec<T>,
    lower: Vec<T>,
    upper: Vec<T>,
}

/// A zero (or non-finite) pivot: the matrix is singular at this original index.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct ZeroPivot(pub usize);

impl<T: Scalar> SparseLu<T> {
    /// Factor the matrix given by `triplets` (original indices, duplicates
    /// summed). Every off-diagonal entry must be an edge of `sym`.
    pub fn factor(sym: &Symbolic, triplets: &[(usize, usize, T)]) -> Result<SparseLu<T>, ZeroPivot> {
        let n = sym.n;
        let mut diag = vec![T::zero(); n];
        let mut lower = vec![T::zero(); sym.idx.len()];
        let mut upper = vec![T::zero(); sym.idx.len()];
        for &(i, j, v) in triplets {
            let (r, c) = (sym.pos[i], sym.pos[j]);
            if r == c {
                diag[r] = diag[r] + v;
            } else {
                match sym.slot(r, c).expect("entry outside the symbolic pattern") {
                    (true, s) => lower[s] = lower[s] + v,
                    (false, s) => upper[s] = upper[s] + v,
                }
            }
        }
        // Right-looking elimination on the fixed pattern.
        for k in 0..n {
            let d = diag[k];
            let m = d.magnitude();
            if m == 0.0 || !m.is_finite() {
                return Err(ZeroPivot(sym.perm[k]));
            }
            let (a, b) = (sym.ptr[k], sym.ptr[k + 1]);
            for s in a..b {
                lower[s] = lower[s] / d;
            }
            for si in a..b {
                let i = sym.idx[si];
                let l_ik = lower[si];
                for sj in a..b {
                    let j = sym.idx[sj];
                    let delta = l_ik * upper[sj];
                    if i == j {
                        diag[i] = diag[i] - delta;
                    } else {
                        match sym.slot(i, j).expect("fill is closed under elimination") {
                            (true, s) => lower[s] = lower[s] - delta,
                            (false, s) => upper[s] = upper[s] - delta,
                        }
                    }
                }
            }
        }
        Ok(SparseLu { sym: sym.clone(), diag, lower, upper })
    }

    pub fn dim(&self) -> usize {
        self.sym.n
    }

    /// Off-diagonal entries of L plus U.
    pub fn nnz(&self) -> usize {
        2 * self.sym.idx.len() + self.sym.n
    }

    /// Solve A x = b in place; `work` is scratch of length n.
    pub fn solve_in_place(&self, b: &mut [T], work: &mut [T]) {
        let sym = &self.sym;
        for k in 0..sym.n {
            work[k] = b[sym.perm[k]];
        }
        for k in 0..sym.n {
            let y = work[k];
            for s in sym.ptr[k]..sym.ptr[k + 1] {
                let i = sym.idx[s];
                work[i] = work[i] - self.lower[s] * y;
            }
        }
        for k in (0..sym.n).rev() {
            let mut acc = work[k];
            for s in sym.ptr[k]..sym.ptr[k + 1] {
                acc = acc - self.upper[s] * work[sym.idx[s]];
            }
            work[k] = acc / self.diag[k];
        }
        for k in 0..sym.n {
            b[sym.perm[k]] = work[k];
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A 2-D grid Laplacian plus a diagonal shift, against a dense solve.
    #[test]
    fn grid_system_matches_dense_solution() {
        let (w, h) = (7, 5);
        let n = w * h;
        let id = |x: usize, y: usize| y * w + x;
        let mut edges = Vec::new();
        let mut trip = Vec::new();
        for y in 0..h {
            for x in 0..w {
                let i = id(x, y);
                trip.push((i, i, C64::new(4.5, 0.3 * x as f64)));
                for (dx, dy) in [(1, 0), (0, 1)] {
                    if x + dx < w && y + dy < h {
                        let j = id(x + dx, y + dy);
                        edges.push((i, j));
                        // Unsymmetric values on a symmetric pattern.
                        trip.push((i, j, C64::new(-1.0, 0.1)));
                        trip.push((j, i, C64::new(-0.9, -0.2)));
                    }
                }
            }
        }
        let sym = Symbolic::new(n, edges);
        let lu = SparseLu::factor(&sym, &trip).unwrap();
        let mut dense = nalgebra::DMatrix::from_element(n, n, C64::new(0.0, 0.0));
        for &(i, j, v) in &trip {
            dense[(i, j)] += v;
        }
        let b: Vec<C64> = (0..n).map(|i| C64::new(i as f64, 1.0)).collect();
        let want = dense.lu().solve(&nalgebra::DVector::from_vec(b.clone())).unwrap();
        let mut x = b;
        let mut work = vec![C64::new(0.0, 0.0); n];
        lu.solve_in_place(&mut x, &mut work);
        for i in 0..n {
            assert!((x[i] - want[i]).norm() < 1e-12, "{i}: {} vs {}", x[i], want[i]);
        }
    }

    #[test]
    fn zero_pivot_is_reported() {
        let sym = Symbolic::new(2, [(0, 1)]);
        let r = SparseLu::factor(&sym, &[(0, 0, 0.0), (0, 1, 1.0), (1, 0, 1.0), (1, 1, 0.0)]);
        assert!(r.is_err());
    }
}

#[cfg(test)]
mod ordering_tests {
    use super::*;

    /// The queue gives the scan's order (minimum degree, ties by lowest
    /// index) on a grid with fill.
    #[test]
    fn queue_ordering_equals_the_scan() {
        let w = 12;
        let mut edges = Vec::new();
        for r in 0..w {
            for c in 0..w {
                let i = r * w + c;
                if c + 1 < w {
                    edges.push((i, i + 1));
                }
                if r + 1 < w {
                    edges.push((i, i + w));
                }
            }
        }
        let fast = Symbolic::new(w * w, edges.iter().copied());
        let scan = Symbolic::new_by_scan(w * w, edges.iter().copied());
        assert_eq!(fast.perm, scan.perm);
        assert_eq!(fast.idx, scan.idx);
    }
}
