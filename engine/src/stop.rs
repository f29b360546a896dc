//! A request to stop (Ctrl-C, SIGTERM): set by the signal handler, read by
//! every loop at its next wait, which then writes its results so far and
//! ends with an error; and the run's stop file, through which the first
//! participant that stops (or the orchestrator) tells every other one.
//! Alone in its module so the runners and the transport can ask it without
//! depending on the multi-process layer.

static STOP_REQUESTED: std::sync::atomic::AtomicBool = std::sync::atomic::AtomicBool::new(false);

/// Ask this process's participant to stop at its next wait (SIGINT/SIGTERM
/// handler): it then writes its results so far and exits with an error.
pub fn request_stop() {
    STOP_REQUESTED.store(true, std::sync::atomic::Ordering::SeqCst);
}

/// Whether Ctrl-C or SIGTERM asked this process to stop.
pub fn stop_requested() -> bool {
    STOP_REQUESTED.load(std::sync::atomic::Ordering::SeqCst)
}

/// Written by the first participant that stops the run ("NAME TICK"), or
/// by the orchestrator ("cosim-run": it has no tick of its own); every
/// wait looks for it, so a stop reaches participants no STOP frame reaches.
pub fn stop_file(run: &str) -> std::path::PathBuf {
    std::path::PathBuf::from(format!("/dev/shm/cosim_{run}_stopped"))
}

/// What the stop file says, as an error of the participant `me` that was
/// at tick `my_tick` (None: still connecting). A stop with no tick of its
/// own (the orchestrator's) is named at this participant's tick, so the
/// tick a failure report names is always one a participant really saw.
pub(crate) fn stop_file_message(me: &str, text: &str, my_tick: Option<u64>) -> String {
    let text = text.trim();
    let (who, at) = match text.rsplit_once(' ') {
        Some((who, at)) if at.parse::<u64>().is_ok() => (who, Some(at)),
        _ => (text, None),
    };
    match (at, my_tick) {
        (Some(at), Some(mine)) => format!("{me}: {who} stopped the run at tick {at} (I was at tick {mine})"),
        (Some(at), None) => format!("{me}: {who} stopped the run at tick {at} while I was connecting"),
        (None, Some(mine)) => format!("{me}: at tick {mine}: {who} stopped the run"),
        (None, None) => format!("{me}: {who} stopped the run while I was connecting"),
    }
}
