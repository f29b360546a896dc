//! `edge`: the grid's own protocols, for devices that are not ours to join
//! a run. Today the IEEE C37.118.2-2011 synchrophasor frame codec (data,
//! configuration 1 and 2, header and command frames, with the standard's
//! CRC-CCITT), what a PMU reports from the plant's bus voltages, a PMU
//! stream's server (TCP) or sender (UDP), and Modbus TCP set-points. The
//! codecs are transport-free; `stream` and `modbus::Server` move their
//! bytes over non-blocking sockets polled once per tick.

pub mod c37118;
pub mod modbus;
pub mod pcap;
pub mod pmu;
pub mod stream;
