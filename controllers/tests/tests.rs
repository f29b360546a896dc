//! Tests of the coupling analysis (one test binary):
//! - em_wave:  the paper's two-agent example, eqs. (7), (8), (13)
//! - table3:   Table III of the paper, all 45 entries
//! - graph:    Laplacian eigenvalues of known graphs, monotonicity
//! - coupling: G_cp, the t_max identity, reduction to the physical graph, bad links
//! - areas:    spectral clustering and scenarios

mod areas;
mod coupling;
mod em_wave;
mod graph;
mod table3;
