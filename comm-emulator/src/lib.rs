//! `comm-emulator`: the channel between sensors, controllers and actuators,
//! in simulated time. Per directed link, netem's vocabulary and arithmetic
//! (tc-netem(8)): constant or fibre delay, jitter (uniform, normal, pareto,
//! paretonormal, or a netem `.dist` table) with correlation and an option
//! that forbids reordering; random loss with correlation, the 4-state and
//! Gilbert-Elliott loss models; duplication, corruption and reordering;
//! a rate with per-message overhead and a tail-drop queue, with floods of
//! attackers' traffic competing for it; scheduled outages and
//! denial-of-service windows; data-integrity attacks (bias, scaling,
//! replay, freezing); measured delay traces and Mahimahi bandwidth traces.
//! One seeded random stream per link; a
//! delivery queue ordered by (delivery tick, sequence); counters per link
//! that always balance and its delivered delays. No wall clock, no I/O.

pub mod attack;
mod calendar;
pub mod delay;
pub mod dist;
pub mod emulator;
pub mod envelope;
pub mod link;
pub mod loss;
pub mod mangle;
pub mod model;
pub mod queue;
pub mod rng;
pub mod stats;
pub mod trace;
pub mod window;

pub use dist::{DistError, DistTable};
pub use emulator::{Emulator, Envelope, LogEntry};
pub use link::{Counters, DropCause, Fate};
pub use model::{
    Attack, Chance, Corrupt, DelayModel, Dos, Flood, Jitter, LinkError, LinkSpec, Loss, Rate, Reorder, Tamper,
    Tampering, Window,
};
pub use queue::FloodCounters;
pub use stats::{DelayCounts, DelaySummary};
pub use trace::{DelayTrace, OpportunityTrace, TraceError};
