//! Loading what a run needs: the scenario (a file or the built-in default,
//! with `--set` overrides) and its case, for every command that starts or
//! joins a run.

use cosim::scenario::Scenario;

pub use cosim::load::{case_of, load_scenario, scenario_with_sets};

/// The scenario's case with its reader's warnings printed, and what of a
/// DYR file the scenario's model and controls leave unused (the commands
/// that start a run; participants load the case quietly).
pub fn case_announced(s: &Scenario) -> Result<plant_sim::Case, crate::error::CliError> {
    let l = cosim::load::loaded_of(s)?;
    let mut notes = l.warnings;
    if s.case.starts_with("raw:") {
        let model = cosim::runner::model_of(s);
        notes.extend(crate::cases::unused_file_data(&l.case, model, &s.controls));
    }
    for w in &notes {
        eprintln!("warning: {w}");
    }
    Ok(l.case)
}
