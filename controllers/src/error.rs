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
