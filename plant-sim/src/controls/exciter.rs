//! Excitation systems, one file per model.

mod esdc1a;
mod esst1a;
mod esst3a;
mod exst1;
mod ieeet1;
mod ieeet2;
mod scrx;
mod sexs;

pub use esdc1a::Esdc1a;
pub use esst1a::Esst1a;
pub use esst3a::Esst3a;
pub use exst1::Exst1;
pub use ieeet1::Ieeet1;
pub use ieeet2::Ieeet2;
pub use scrx::Scrx;
pub use sexs::Sexs;
