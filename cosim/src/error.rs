//! The program's error type: the engine's errors, and what the commands
//! themselves refuse or fail at, by kind. `main` prints it and maps it to
//! the exit code; a run's failure report is the participants' records.

use cosim::failure::Failure;

#[derive(Debug, thiserror::Error)]
pub enum CliError {
    /// From the engine: the scenario, the case, a participant, a transport.
    #[error(transparent)]
    Engine(#[from] cosim::error::Error),
    /// A command-line value, or a file given to a command, is refused.
    #[error("{0}")]
    Usage(String),
    /// A results folder could not be claimed, written, committed or recovered.
    #[error("{0}")]
    Output(String),
    /// The participants of a run could not be started, or the run failed
    /// (the message names who, and at which tick).
    #[error("{0}")]
    Run(String),
    /// A benchmark could not run.
    #[error("{0}")]
    Bench(String),
    /// Reading or writing a file, or starting a program, failed (the
    /// caller's message names which where it is not obvious).
    #[error(transparent)]
    Io(#[from] std::io::Error),
    /// A JSON file (a summary, a participant's report) could not be read or written.
    #[error(transparent)]
    Json(#[from] serde_json::Error),
}

impl From<Failure> for CliError {
    fn from(f: Failure) -> CliError {
        CliError::Engine(cosim::error::Error::Participant(f))
    }
}

macro_rules! engine_from {
    ($($t:ty),*) => {$(
        impl From<$t> for CliError {
            fn from(e: $t) -> CliError {
                CliError::Engine(e.into())
            }
        }
    )*};
}
engine_from!(
    plant_sim::PlantError,
    plant_sim::EventSpecError,
    plant_sim::ControlsError,
    controllers::AnalysisError,
    shared_types::services::ServiceError,
    shared_types::SelectorError
);
