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
    pub fn load(&self) -> Result<LoadedCase, String> {
        load_case(&self.case, self.raw.as_ref(), self.dyr.as_ref())
    }

    /// As [`CaseArgs::load`]; with `strict`, a RAW or DYR record of a kind
    /// the plant does not model is refused instead of listed in a warning.
    pub fn load_with(&self, strict: bool) -> Result<LoadedCase, String> {
        load_case_with(&self.case, self.raw.as_ref(), self.dyr.as_ref(), strict)
    }
}

/// A loaded case, with where it came from and any warnings of the reader.
pub struct LoadedCase {
    pub case: Case,
    pub source: String,
    pub warnings: Vec<String>,
}

pub fn load_case(name: &str, raw: Option<&PathBuf>, dyr: Option<&PathBuf>) -> Result<LoadedCase, String> {
    load_case_with(name, raw, dyr, false)
}

pub fn load_case_with(
    name: &str,
    raw: Option<&PathBuf>,
    dyr: Option<&PathBuf>,
    strict: bool,
) -> Result<LoadedCase, String> {
    let unmodelled = if strict { plant_sim::psse::Unmodelled::Refuse } else { plant_sim::psse::Unmodelled::Warn };
    let read = |p: &PathBuf| std::fs::read_to_string(p).map_err(|e| format!("{}: {e}", p.display()));
    if let (Some(raw), Some(dyr)) = (raw, dyr) {
        let (case, warnings) = plant_sim::psse::read_case_with(
            &read(raw)?,
            &raw.display().to_string(),
            &read(dyr)?,
            &dyr.display().to_string(),
            unmodelled,
        )
        .map_err(|e| e.to_string())?;
        return Ok(LoadedCase { case, source: format!("{} + {}", raw.display(), dyr.display()), warnings });
    }
    if name == "ne39" {
        return Ok(LoadedCase { case: Case::ne39(), source: "built-in ne39".into(), warnings: vec![] });
    }
    if let Some(n) = name.strip_prefix("ne39x").and_then(|n| n.parse::<usize>().ok()) {
        if n == 0 || n > 500 {
            return Err(format!("--case {name}: the number of NE-39 copies must be 1..500"));
        }
        let case = plant_sim::synthetic::ne39_tiled(n);
        return Ok(LoadedCase { case, source: format!("built-in {name} (NE-39 tiled {n} times)"), warnings: vec![] });
    }
    let p = PathBuf::from(name);
    if !p.exists() {
        return Err(format!("--case {name}: not a built-in case (ne39) and no such file"));
    }
    let case = Case::from_toml_str(&read(&p)?, &p.display().to_string()).map_err(|e| e.to_string())?;
    Ok(LoadedCase { case, source: p.display().to_string(), warnings: vec![] })
}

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
