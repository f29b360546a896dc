//! Excitation systems, one file per model.

mod esac1a;
mod esdc1a;
mod esst1a;
mod esst3a;
mod esst4b;
mod exst1;
mod ieeet1;
mod ieeet2;
mod scrx;
mod sexs;

pub use esac1a::Esac1a;
pub use esdc1a::Esdc1a;
pub use esst1a::Esst1a;
pub use esst3a::Esst3a;
pub use esst4b::Esst4b;
pub use exst1::Exst1;
pub use ieeet1::Ieeet1;
pub use ieeet2::Ieeet2;
pub use scrx::Scrx;
pub use sexs::Sexs;
