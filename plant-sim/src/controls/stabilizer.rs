//! Power-system stabilizers, one file per model.

mod ieeest;
mod pss2a;
mod st2cut;
mod stab2a;

pub use ieeest::Ieeest;
pub use pss2a::Pss2a;
pub use st2cut::St2cut;
pub use stab2a::Stab2a;
