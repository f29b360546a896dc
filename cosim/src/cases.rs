//! Loading a case by name (built-in), from this project's TOML format, or
//! from PSS/E RAW + DYR files.

use clap::Args;
use plant_sim::Case;
use std::path::PathBuf;

/// Where the case comes from (shared by every command).
#[derive(Args, Debug)]
pub struct CaseArgs {
    /// Built-in case (ne39, or ne39xN: N copies of NE-39 tied by lines) or a case file in this project's TOML format.
    #[arg(long, default_value = "ne39", conflicts_with = "raw")]
    pub case: String,
    /// PSS/E RAW network file, versions 32 to 35 (use with --dyr).
    #[arg(long, requires = "dyr")]
    pub raw: Option<PathBuf>,
    /// PSS/E DYR dynamic-data file (GENCLS, GENROU, GENSAL).
    #[arg(long, requires = "raw")]
    pub dyr: Option<PathBuf>,
}

impl CaseArgs {
    pub fn load(&self) -> Result<LoadedCase, crate::error::CliError> {
        Ok(load_case(&self.case, self.raw.as_ref(), self.dyr.as_ref())?)
    }

    /// As [`CaseArgs::load`]; with `strict`, a RAW or DYR record of a kind
    /// the plant does not model is refused instead of listed in a warning.
    pub fn load_with(&self, strict: bool) -> Result<LoadedCase, crate::error::CliError> {
        Ok(load_case_with(&self.case, self.raw.as_ref(), self.dyr.as_ref(), strict)?)
    }
}

pub use cosim::load::{LoadedCase, load_case, load_case_with};

/// Notes for a DYR case run otherwise than its file says: the machines'
/// subtransient data or the file's controls left unused by the chosen
/// `--model` / `--controls` (both follow the file by default).
pub fn unused_file_data(case: &Case, model: plant_sim::MachineModel, controls: &str) -> Vec<String> {
    let mut notes = Vec::new();
    let sub = case.generator.iter().filter(|g| g.x_dpp_pu_m.is_some()).count();
    if sub > 0 && model != plant_sim::MachineModel::Dyr {
        notes.push(format!(
            "the {sub} GENROU/GENSAL machine(s) of the DYR file run as the {} model, without their subtransient circuits and saturation (--model dyr, the default with --dyr, runs them as the file says)",
            model.name()
        ));
    }
    let c = &case.dyr_controls;
    if !c.is_empty() && controls != "dyr" {
        notes.push(format!(
            "the DYR file's {} exciter(s), {} governor(s) and {} stabilizer(s) do not act with controls '{controls}' (--controls dyr, the default with --dyr, runs them)",
            c.exciters.len(),
            c.governors.len(),
            c.stabilizers.len()
        ));
    }
    notes
}
