//! The co-simulation layer: scenarios and runners that drive the plant,
//! the channel emulator and the controllers together.

pub mod latency;
pub mod limits;
pub mod lockstep;
pub mod multi;
pub mod provenance;
pub mod results;
pub mod rt;
pub mod runner;
pub mod scenario;

/// The body of the thin `plant-sim`, `comm-emulator` and `controller`
/// programs: run `cosim participant --role ROLE` (the `cosim` next to this
/// program) with the same arguments, and return its exit code.
pub fn forward_to_participant(role: &str) -> std::process::ExitCode {
    let cosim = std::env::current_exe().map(|p| p.with_file_name("cosim"));
    let status = cosim.and_then(|c| {
        std::process::Command::new(c).args(["participant", "--role", role]).args(std::env::args_os().skip(1)).status()
    });
    match status {
        Ok(s) if s.success() => std::process::ExitCode::SUCCESS,
        Ok(s) => std::process::ExitCode::from(s.code().unwrap_or(1).clamp(1, 255) as u8),
        Err(e) => {
            eprintln!("error: cannot run cosim next to this program: {e}");
            std::process::ExitCode::from(1)
        }
    }
}
