//! `comm-emulator`: one participant of a multi-process run, for starting by hand in
//! its own terminal: the same as `cosim participant --role emulator` (all its
//! options apply: --run ID, --scenario FILE, --out DIR, --timeout-ms).

fn main() -> std::process::ExitCode {
    let cosim = std::env::current_exe().map(|p| p.with_file_name("cosim"));
    let status = cosim.and_then(|c| {
        std::process::Command::new(c)
            .args(["participant", "--role", "emulator"])
            .args(std::env::args_os().skip(1))
            .status()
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
