//! A request to stop (Ctrl-C, SIGTERM): set by the signal handler, read by
//! every loop at its next wait, which then writes its results so far and
//! ends with an error. Alone in its module so the runners can ask it
//! without depending on the multi-process layer.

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
