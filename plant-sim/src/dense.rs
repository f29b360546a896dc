//! Small dense kernels of the plant's network solve: the reduced matrix's
//! product with the machines' internal voltages, and the saliency system
//! (Gaussian elimination, pivoting only where the matrix is not
//! diagonally dominant).

use num_complex::Complex64 as C64;

pub(crate) fn matvec(y: &nalgebra::DMatrix<C64>, e: &[C64], out: &mut [C64]) {
    let m = e.len();
    out.iter_mut().for_each(|v| *v = C64::default());
    // Column-major storage: walk columns for contiguous access.
    for (j, ej) in e.iter().enumerate() {
        let col = y.column(j);
        for i in 0..m {
            out[i] += col[i] * ej;
        }
    }
}

/// Solve a x = b for a row-major n x n matrix; the solution replaces `b`.
/// The matrix is I - M with the saliency couplings M (see
/// `network_solve`), which is strictly diagonally dominant in practice:
/// then Gaussian elimination needs no pivoting (and is stable), else it
/// pivots by rows.
pub(crate) fn solve_dense_in_place(a: &mut [f64], b: &mut [f64], n: usize) {
    let dominant = a.chunks_exact(n).enumerate().all(|(r, row)| {
        let off: f64 = row.iter().enumerate().filter(|(c, _)| *c != r).map(|(_, v)| v.abs()).sum();
        row[r].abs() > off
    });
    if dominant {
        eliminate_without_pivoting(a, b, n);
    } else {
        eliminate_with_pivoting(a, b, n);
    }
}

fn eliminate_without_pivoting(a: &mut [f64], b: &mut [f64], n: usize) {
    for k in 0..n {
        let (head, tail) = a.split_at_mut((k + 1) * n);
        let pivot_row = &head[k * n..];
        let inv = 1.0 / pivot_row[k];
        let bk = b[k];
        for (r, row) in tail.chunks_exact_mut(n).enumerate() {
            let f = row[k] * inv;
            if f != 0.0 {
                for (x, p) in row[k..].iter_mut().zip(&pivot_row[k..]) {
                    *x -= f * p;
                }
                b[k + 1 + r] -= f * bk;
            }
        }
    }
    back_substitute(a, b, n);
}

fn back_substitute(a: &[f64], b: &mut [f64], n: usize) {
    for r in (0..n).rev() {
        let row = &a[r * n..(r + 1) * n];
        let s: f64 = row[r + 1..].iter().zip(&b[r + 1..]).map(|(x, y)| x * y).sum();
        b[r] = (b[r] - s) / row[r];
    }
}

/// Gaussian elimination with partial pivoting (the fallback).
fn eliminate_with_pivoting(a: &mut [f64], b: &mut [f64], n: usize) {
    for col in 0..n {
        let mut piv = col;
        for r in col + 1..n {
            if a[r * n + col].abs() > a[piv * n + col].abs() {
                piv = r;
            }
        }
        if piv != col {
            for c in 0..n {
                a.swap(col * n + c, piv * n + c);
            }
            b.swap(col, piv);
        }
        let d = a[col * n + col];
        for r in col + 1..n {
            let f = a[r * n + col] / d;
            if f != 0.0 {
                for c in col..n {
                    a[r * n + c] -= f * a[col * n + c];
                }
                b[r] -= f * b[col];
            }
        }
    }
    back_substitute(a, b, n);
}
