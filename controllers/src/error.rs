//! Errors of the analysis and control layer; each names the element and why.

use std::fmt;

#[derive(Debug, Clone, PartialEq)]
pub enum AnalysisError {
    /// A communication link or graph refers to something that is not there
    /// or cannot be.
    Link { link: String, reason: String },
    /// A parameter is out of range.
    Config { setting: String, reason: String },
    /// The plant layer refused the case.
    Plant(plant_sim::PlantError),
}

impl fmt::Display for AnalysisError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            AnalysisError::Link { link, reason } => write!(f, "communication link {link}: {reason}"),
            AnalysisError::Config { setting, reason } => write!(f, "{setting}: {reason}"),
            AnalysisError::Plant(e) => write!(f, "{e}"),
        }
    }
}

impl std::error::Error for AnalysisError {}

impl From<plant_sim::PlantError> for AnalysisError {
    fn from(e: plant_sim::PlantError) -> Self {
        AnalysisError::Plant(e)
    }
}

pub type Result<T> = std::result::Result<T, AnalysisError>;

/// Why an area controller refused a message it was given (the error of
/// `AreaController::receive` in the agent module): the run stops and names it.
#[derive(Debug, Clone, PartialEq)]
pub enum ControllerError {
    /// A message reached a controller that has no use for it (a routing
    /// that does not fit the controller's part of the architecture).
    Misrouted { link: usize, what: String },
    /// The controller's own network model refused a status message.
    Model { whose: String, reason: String },
    /// Anything else, in the controller's own words.
    Other(String),
}

impl fmt::Display for ControllerError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            ControllerError::Misrouted { link, what } => write!(f, "link {link}: {what}"),
            ControllerError::Model { whose, reason } => write!(f, "{whose} network model: {reason}"),
            ControllerError::Other(m) => f.write_str(m),
        }
    }
}

impl std::error::Error for ControllerError {}

impl From<String> for ControllerError {
    fn from(m: String) -> Self {
        ControllerError::Other(m)
    }
}

impl From<&str> for ControllerError {
    fn from(m: &str) -> Self {
        ControllerError::Other(m.to_string())
    }
}

impl From<ControllerError> for String {
    fn from(e: ControllerError) -> String {
        e.to_string()
    }
}

/// Why a name does not pick one generator ("G3" or a bus number).
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum GeneratorLookupError {
    #[error("bus {bus} has no generator (agents are generators)")]
    NoGenerator { bus: u32 },
    #[error("bus {bus} has {n} generators: name one (G..)")]
    Several { bus: u32, n: usize },
    #[error("'{name}' is neither a generator name ({first}..{last}) nor a generator bus")]
    Unknown { name: String, first: String, last: String },
}
