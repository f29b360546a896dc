//! Multi-process lockstep speed next to the transport's floor, measured in
//! one run: a thin wrapper over `cosim bench lockstep` (which users run
//! without Cargo; see docs/performance.md).
//!
//!     cargo bench -p cosim --bench lockstep
//!
//! Not a test: nothing here passes or fails.

fn main() {
    if std::env::args().any(|a| a == "--list") {
        return;
    }
    let st = std::process::Command::new(env!("CARGO_BIN_EXE_cosim"))
        .args(["bench", "lockstep", "--spin-us", "50"])
        .status()
        .expect("cosim runs");
    std::process::exit(st.code().unwrap_or(1));
}
