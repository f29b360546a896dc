//! `edge`: the grid's own protocols, for devices that are not ours to join
//! a run. Today the IEEE C37.118.2-2011 synchrophasor frame codec (data,
//! configuration 1 and 2, header and command frames, with the standard's
//! CRC-CCITT); a PMU stream server and Modbus TCP set-points build on it.
//! Transport-free, no I/O.

pub mod c37118;
pub mod modbus;
pub mod pmu;
