//! The co-simulation layer: scenarios and runners that drive the plant,
//! the channel emulator and the controllers together.

pub mod latency;
pub mod multi;
pub mod results;
pub mod runner;
pub mod scenario;
