//! The co-simulation engine: scenarios and the set-up every participant
//! derives from them, the tick's schedule, the plant, emulator and
//! controller roles, and the two drivers that run them (in one process,
//! and in lockstep across processes over iceoryx2 or zenoh), with the
//! results files they write. No command line and no printing: the `cosim`
//! program is built on it, and so can a user's own participant
//! (`external`; docs/architecture.md).

pub mod columns;
pub mod devices;
pub mod drive;
pub mod endpoint;
pub mod error;
pub mod external;
pub mod failure;
pub mod latency;
pub mod limits;
pub mod load;
pub mod lockstep;
pub mod multi;
pub mod peers;
pub mod provenance;
pub mod record;
pub mod results;
pub mod roles;
pub mod rt;
pub mod runner;
pub mod scenario;
pub mod schedule;
pub mod setup;
pub mod sides;
pub mod stability;
pub mod stop;
pub mod transport;
#[cfg(feature = "zenoh")]
pub mod zlink;
