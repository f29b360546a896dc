//! `comm-emulator`: the channel between sensors, controllers and actuators,
//! in simulated time. Per directed link: constant or fibre delay, netem-style
//! jitter (uniform, normal, pareto, paretonormal, with correlation and an
//! option that forbids reordering), Bernoulli or Gilbert-Elliott loss,
//! scheduled outages and denial-of-service windows. One seeded random stream
//! per link; a delivery queue ordered by (delivery tick, sequence); counters
//! per link that always balance. No wall clock, no I/O.

pub mod emulator;
pub mod link;
pub mod model;
pub mod rng;

pub use emulator::{Emulator, Envelope, LogEntry};
pub use link::{Counters, DropCause};
pub use model::{DelayModel, Dos, Jitter, LinkError, LinkSpec, Loss, Window};
