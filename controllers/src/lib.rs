//! `controllers`: the cyber half of the co-simulation.
//!
//! Today: the cyber-physical coupling analysis of sections II-III of the
//! paper: EM-wave delay bounds (eq. 13, Table III), equivalent admittances
//! of delayed links (eqs. 8-11) and their association with the physical
//! coupling (eqs. 12, 14), the coupling graph G_cp (eq. 5) and its
//! algebraic connectivity, control areas by spectral clustering and the
//! communication scenarios A, B, C; and the PFL control laws, eqs. (25)-(29).

pub mod agent;
pub mod areas;
pub mod assign;
pub mod coupling;
pub mod em_wave;
pub mod error;
pub mod graph;
pub mod pfl;

pub use error::{AnalysisError, ControllerError, Result};
