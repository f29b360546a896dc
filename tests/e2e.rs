//! End-to-end tests: the `cosim` binary run as a user runs it.
//! - readme:   every command in the README's examples runs and succeeds
//! - simulate: output files, their columns, and bad input on the command line
//! - analyze:  Table III, areas, Fig. 7 data, user links, bad input
//! - multi_process: cosim run across processes: equal to in-process, kill -9, hangs
//! - network: participants over zenoh: equal bytes, two domains, a killed remote, a wrong digest
//! - nothing_lost: failed, killed and concurrent runs keep every result, whole
//! - robustness: no data loss, bounded sizes, Ctrl-C, hostile arguments, a killed orchestrator
//! - readings: the paper's ambiguous points as scenario keys, each changing only what it should
//! - structure: no import cycle between the modules of any crate
//! - link_rules: per-link channel rules (`[[link]]`)
//! - channel: netem's models end to end (floods, every model in every runner, bad input)
//! - devices: C37.118 PMU streams read by a PDC we did not write (TCP, UDP, outages)
//! - closed_loop: the in-process runner: control laws against their
//!   linear solution, switching, determinism, outages, scenario errors

#[path = "e2e/analyze.rs"]
mod analyze;
#[path = "e2e/channel.rs"]
mod channel;
#[path = "e2e/closed_loop.rs"]
mod closed_loop;
#[path = "e2e/common.rs"]
mod common;
#[path = "e2e/devices.rs"]
mod devices;
#[path = "e2e/link_rules.rs"]
mod link_rules;
#[path = "e2e/multi_process.rs"]
mod multi_process;
#[path = "e2e/network.rs"]
mod network;
#[path = "e2e/nothing_lost.rs"]
mod nothing_lost;
#[path = "../examples/pi_deadband.rs"]
mod pi_deadband_example;
#[path = "e2e/readings.rs"]
mod readings;
#[path = "e2e/readme.rs"]
mod readme;
#[path = "e2e/robustness.rs"]
mod robustness;
#[path = "e2e/simulate.rs"]
mod simulate;
#[path = "e2e/structure.rs"]
mod structure;
