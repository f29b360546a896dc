//! Turbine-governors, one file per model.

mod gast;
mod ggov1;
mod hygov;
mod ieeeg1;
mod ieesgo;
mod tgov1;

pub use gast::Gast;
pub use ggov1::Ggov1;
pub use hygov::Hygov;
pub use ieeeg1::Ieeeg1;
pub use ieesgo::Ieesgo;
pub use tgov1::Tgov1;
