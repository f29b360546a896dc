//! Power-system stabilizers, one file per model.

mod ieeest;
mod st2cut;
mod stab2a;

pub use ieeest::Ieeest;
pub use st2cut::St2cut;
pub use stab2a::Stab2a;
