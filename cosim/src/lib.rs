//! The `cosim` program's library side: the engine (`cosim_engine`, re-exported
//! whole, so `cosim::runner`, `cosim::lockstep` and the rest name its
//! modules), the thin participant programs' entry, and the command line's
//! verbosity.

pub use cosim_engine::*;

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

/// How much the command line says: -q (errors and results files only),
/// default, -v (also what it starts and writes).
pub mod ui {
    use std::sync::atomic::{AtomicI8, Ordering};
    static LEVEL: AtomicI8 = AtomicI8::new(0);

    pub fn set_level(level: i8) {
        LEVEL.store(level, Ordering::Relaxed);
    }
    pub fn quiet() -> bool {
        LEVEL.load(Ordering::Relaxed) < 0
    }
    pub fn verbose() -> bool {
        LEVEL.load(Ordering::Relaxed) > 0
    }
}

/// An informational line on stdout (silenced by -q).
#[macro_export]
macro_rules! say {
    ($($t:tt)*) => {
        if !$crate::ui::quiet() {
            println!($($t)*);
        }
    };
}

/// An informational line on stderr (silenced by -q).
#[macro_export]
macro_rules! note {
    ($($t:tt)*) => {
        if !$crate::ui::quiet() {
            eprintln!($($t)*);
        }
    };
}

/// A detail on stderr, only with -v.
#[macro_export]
macro_rules! detail {
    ($($t:tt)*) => {
        if $crate::ui::verbose() {
            eprintln!($($t)*);
        }
    };
}
