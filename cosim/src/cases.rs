//! Loading a case by name (built-in), from this project's TOML format, or
//! from PSS/E RAW + DYR files.

use plant_sim::Case;
use std::path::PathBuf;

/// A loaded case, with where it came from and any warnings of the reader.
pub struct LoadedCase {
    pub case: Case,
    pub source: String,
    pub warnings: Vec<String>,
}

pub fn load_case(name: &str, raw: Option<&PathBuf>, dyr: Option<&PathBuf>) -> Result<LoadedCase, String> {
    let read = |p: &PathBuf| std::fs::read_to_string(p).map_err(|e| format!("{}: {e}", p.display()));
    if let (Some(raw), Some(dyr)) = (raw, dyr) {
        let (case, warnings) = plant_sim::psse::read_case(
            &read(raw)?,
            &raw.display().to_string(),
            &read(dyr)?,
            &dyr.display().to_string(),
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
