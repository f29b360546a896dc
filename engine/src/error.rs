//! The engine's one error type: what went wrong, by kind, in the user's
//! terms (each message names the key, file, participant, link or tick it
//! is about). A participant's stop is a [`Failure`] (who, kind, tick): the
//! orchestrator reads that record, never these messages' words.

use crate::failure::{Failure, FailureKind};

#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum Error {
    /// The scenario (a file, a `--set`, a value for one of its keys) or a
    /// run's settings are refused before anything runs.
    #[error("{0}")]
    Scenario(String),
    /// The case (built in, TOML or PSS/E) is refused, or the plant failed.
    #[error(transparent)]
    Plant(#[from] plant_sim::PlantError),
    /// A study event's text is refused.
    #[error(transparent)]
    Event(#[from] plant_sim::EventSpecError),
    /// A controls preset does not fit the case.
    #[error(transparent)]
    Controls(#[from] plant_sim::ControlsError),
    /// The coupling analysis refused the case.
    #[error(transparent)]
    Analysis(#[from] controllers::AnalysisError),
    /// A link model is out of range.
    #[error(transparent)]
    Link(#[from] comm_emulator::LinkError),
    /// A controller refused what it was given.
    #[error(transparent)]
    Controller(#[from] controllers::ControllerError),
    /// A frame or record received from another participant is refused
    /// (the message names the receiver, the sender and the tick).
    #[error("{0}")]
    Rejected(String),
    /// A live injection (`cosim inject`) is refused (its reason goes back
    /// to the sender and into injections.csv).
    #[error("{0}")]
    Injection(String),
    /// An injection's link selector is malformed.
    #[error(transparent)]
    Selector(#[from] shared_types::SelectorError),
    /// The shared-memory services could not be opened or used.
    #[error(transparent)]
    Service(#[from] shared_types::services::ServiceError),
    /// The network transport (zenoh) or the participants' placement failed.
    #[error("{0}")]
    Transport(String),
    /// A run's file could not be read or written, or holds what it should not.
    #[error("{0}")]
    Results(String),
    /// Real-time set-up (priority, CPU affinity, memory locking) failed.
    #[error("{0}")]
    Realtime(String),
    /// A participant stopped: who, at which tick, and why.
    #[error(transparent)]
    Participant(#[from] Failure),
}

pub type Result<T> = std::result::Result<T, Error>;

impl Error {
    /// This error as a participant's stop at `tick` (a stop it followed
    /// stays what it was).
    pub fn at_tick(self, tick: u64) -> Failure {
        match self {
            Error::Participant(f) => f,
            e => Failure::new(FailureKind::Other, Some(tick), e.to_string()),
        }
    }
}

/// Any error stops a participant as a failure of kind `Other` (a
/// participant's own stop keeps its kind and tick).
impl From<Error> for Failure {
    fn from(e: Error) -> Failure {
        match e {
            Error::Participant(f) => f,
            e => Failure::new(FailureKind::Other, None, e.to_string()),
        }
    }
}
