//! The one error type of the plant simulator. Every variant names the place
//! (file and line, element, tick) and the reason, so a user can fix the input.

use std::fmt;

#[derive(Debug, Clone, PartialEq)]
pub enum PlantError {
    /// A case or dynamic-data file could not be parsed.
    Parse { file: String, line: usize, reason: String },
    /// The case data is inconsistent or out of range (names the element).
    Case { element: String, reason: String },
    /// Newton-Raphson did not converge.
    PowerFlow { iterations: usize, mismatch_pu: f64, worst_bus: u32 },
    /// An event refers to something that does not exist or cannot happen.
    Event { event: String, reason: String },
    /// A simulation setting is invalid.
    Config { setting: String, reason: String },
    /// A state or output became NaN or infinite.
    NonFinite { tick: u64, generator: String, quantity: &'static str },
    /// Reading a file failed.
    Io { path: String, reason: String },
}

impl fmt::Display for PlantError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            PlantError::Parse { file, line, reason } => write!(f, "{file}:{line}: {reason}"),
            PlantError::Case { element, reason } => write!(f, "case data, {element}: {reason}"),
            PlantError::PowerFlow { iterations, mismatch_pu, worst_bus } => write!(
                f,
                "power flow did not converge after {iterations} Newton-Raphson iterations: \
                 largest mismatch {mismatch_pu:.3e} pu at bus {worst_bus}"
            ),
            PlantError::Event { event, reason } => write!(f, "event {event}: {reason}"),
            PlantError::Config { setting, reason } => write!(f, "setting {setting}: {reason}"),
            PlantError::NonFinite { tick, generator, quantity } => {
                write!(f, "{quantity} of generator {generator} is not finite at tick {tick}: the simulation diverged")
            }
            PlantError::Io { path, reason } => write!(f, "{path}: {reason}"),
        }
    }
}

impl std::error::Error for PlantError {}

pub type Result<T> = std::result::Result<T, PlantError>;

pub(crate) fn case_err(element: impl Into<String>, reason: impl Into<String>) -> PlantError {
    PlantError::Case { element: element.into(), reason: reason.into() }
}

/// Why a study event's text (`cosim simulate --event`, `[[event]]`) is refused.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error(
    "--event '{spec}': {why} (use T:fault:BUS[:R:X], T:clear:BUS, T:trip:FROM-TO[:CKT], T:close:FROM-TO[:CKT], T:trip-gen:Gi, T:load:BUS:FACTOR or T:shunt:BUS:MVAR)"
)]
pub struct EventSpecError {
    pub spec: String,
    pub why: String,
}

/// Why no single branch joins two buses.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum BranchLookupError {
    #[error("there is no branch between buses {a} and {b}")]
    NoBranch { a: u32, b: u32 },
    #[error("{n} parallel branches join buses {a} and {b}: name the circuit (FROM-TO:CKT)")]
    Parallel { n: usize, a: u32, b: u32 },
}

/// Why a controls preset does not fit a case.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ControlsError {
    #[error("controls = 'dyr': case {case} has no DYR file whose exciter, governor and stabilizer records could act")]
    NoDyr { case: String },
    #[error(
        "controls = '{preset}' is NE-39's data (generators at buses 30 to 39); case {case} has generators at other buses"
    )]
    NotNe39 { preset: String, case: String },
}
