//! `plant-sim`: the physical half of the co-simulation. A transient-stability
//! simulator for power systems given in this project's case format or as
//! PSS/E RAW v33 + DYR files; Newton-Raphson initialization; classical and
//! two-axis machines; fault and line-trip events at integer ticks; ESS
//! inputs limited by their capacity; fixed-step RK4.
//!
//! Units: `_pu` is system per unit (base `Case::base_mva`), `_pu_m` machine
//! base, `_s` seconds, `_rad` radians, `omega_pu` = 1 at synchronous speed.

pub mod case;
pub mod controls;
mod dense;
pub mod error;
pub mod events;
pub mod network;
pub mod plant;
pub mod powerflow;
pub mod psse;
pub mod sparse;
pub mod synthetic;
pub mod ybus;

pub use case::Case;
pub use controls::Controls;
pub use error::{BranchLookupError, ControlsError, EventSpecError, PlantError, Result};
pub use events::{Event, EventKind, FaultSpec};
pub use plant::{MachineModel, Measurements, NetworkSolve, Plant, PlantConfig, STATE_SLOTS};
