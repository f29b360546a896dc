//! `plant-sim`: one participant of a multi-process run, for starting by hand in
//! its own terminal: the same as `cosim participant --role plant` (all its
//! options apply: --run ID, --scenario FILE, --out DIR, --timeout-ms).

fn main() -> std::process::ExitCode {
    cosim::forward_to_participant("plant")
}
