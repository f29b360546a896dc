//! Loading what a run needs, for every program that starts or joins one
//! (the `cosim` commands, and a participant of the user's own): a scenario
//! (a file or the built-in default, with `--set` overrides) and its case
//! (built in, this project's TOML format, or PSS/E RAW + DYR).

use crate::error::Error;
use crate::scenario::Scenario;
use plant_sim::Case;
use std::path::PathBuf;

/// A loaded case, with where it came from and any warnings of the reader.
pub struct LoadedCase {
    pub case: Case,
    pub source: String,
    pub warnings: Vec<String>,
}

pub fn load_case(name: &str, raw: Option<&PathBuf>, dyr: Option<&PathBuf>) -> Result<LoadedCase, Error> {
    load_case_with(name, raw, dyr, false)
}

pub fn load_case_with(
    name: &str,
    raw: Option<&PathBuf>,
    dyr: Option<&PathBuf>,
    strict: bool,
) -> Result<LoadedCase, Error> {
    let unmodelled = if strict { plant_sim::psse::Unmodelled::Refuse } else { plant_sim::psse::Unmodelled::Warn };
    let read = |p: &PathBuf| std::fs::read_to_string(p).map_err(|e| Error::Scenario(format!("{}: {e}", p.display())));
    if let (Some(raw), Some(dyr)) = (raw, dyr) {
        let (case, warnings) = plant_sim::psse::read_case_with(
            &read(raw)?,
            &raw.display().to_string(),
            &read(dyr)?,
            &dyr.display().to_string(),
            unmodelled,
        )?;
        return Ok(LoadedCase { case, source: format!("{} + {}", raw.display(), dyr.display()), warnings });
    }
    if name == "ne39" {
        return Ok(LoadedCase { case: Case::ne39(), source: "built-in ne39".into(), warnings: vec![] });
    }
    if let Some(n) = name.strip_prefix("ne39x").and_then(|n| n.parse::<usize>().ok()) {
        if n == 0 || n > 500 {
            return Err(Error::Scenario(format!("--case {name}: the number of NE-39 copies must be 1..500")));
        }
        let case = plant_sim::synthetic::ne39_tiled(n);
        return Ok(LoadedCase { case, source: format!("built-in {name} (NE-39 tiled {n} times)"), warnings: vec![] });
    }
    let p = PathBuf::from(name);
    if !p.exists() {
        return Err(Error::Scenario(format!("--case {name}: not a built-in case (ne39) and no such file")));
    }
    let case = Case::from_toml_str(&read(&p)?, &p.display().to_string())?;
    Ok(LoadedCase { case, source: p.display().to_string(), warnings: vec![] })
}

/// A scenario file (or the built-in default) with `--set KEY=VALUE`
/// overrides (dotted keys, values as TOML or else as text) applied, then
/// checked as a whole; every error names the key.
pub fn scenario_with_sets(path: Option<&PathBuf>, sets: &[String]) -> Result<Scenario, Error> {
    if sets.is_empty() {
        return load_scenario(path);
    }
    let (text, file) = match path {
        Some(p) => (
            std::fs::read_to_string(p).map_err(|e| Error::Scenario(format!("{}: {e}", p.display())))?,
            p.display().to_string(),
        ),
        None => (Scenario::default().to_toml()?, "the default scenario".to_string()),
    };
    let mut table: toml::Table =
        text.parse().map_err(|e: toml::de::Error| Error::Scenario(format!("{file}: {}", e.message())))?;
    if path.is_none() {
        // The default scenario's model is a default, not a choice: with
        // --set case=raw:... the file's model applies (as in a file without it).
        table.remove("model");
    }
    for kv in sets {
        let (key, value) = kv.split_once('=').ok_or_else(|| Error::Scenario(format!("--set '{kv}': use KEY=VALUE")))?;
        if key.trim().is_empty() || key.split('.').any(|p| p.trim().is_empty()) {
            return Err(Error::Scenario(format!(
                "--set '{kv}': '{key}' is not a key (use names such as control.tau_s)"
            )));
        }
        // The value as TOML (a number, a boolean, a quoted string), else as text.
        let value: toml::Value = format!("v = {value}")
            .parse::<toml::Table>()
            .ok()
            .and_then(|mut t| t.remove("v"))
            .unwrap_or_else(|| toml::Value::String(value.to_string()));
        let mut at = &mut table;
        let parts: Vec<&str> = key.trim().split('.').collect();
        for p in &parts[..parts.len() - 1] {
            at = at
                .entry(p.to_string())
                .or_insert_with(|| toml::Value::Table(toml::Table::new()))
                .as_table_mut()
                .ok_or_else(|| Error::Scenario(format!("--set '{kv}': '{p}' is not a table")))?;
        }
        at.insert(parts[parts.len() - 1].to_string(), value);
    }
    let text = toml::to_string(&table).map_err(|e| Error::Scenario(format!("{file} with --set: {e}")))?;
    // A type error or an unknown key points into the text built here, whose
    // line numbers mean nothing to the user: name the key, and the --set
    // that gave it.
    if let Err(e) = toml::from_str::<Scenario>(&text) {
        let key = e.span().map(|sp| key_at(&text, sp.start));
        let given = key
            .as_ref()
            .and_then(|k| sets.iter().find(|kv| kv.split_once('=').is_some_and(|(sk, _)| sk.trim() == k.as_str())));
        return Err(Error::Scenario(match (given, key) {
            (Some(kv), _) => format!("--set '{kv}': {}", e.message()),
            (None, Some(k)) if !k.is_empty() => format!("{file}: {k}: {}", e.message()),
            _ => format!("{file}: {}", e.message()),
        }));
    }
    Scenario::from_toml(&text, &format!("{file} with --set/--t-end/--seed"))
}

/// The dotted key whose line holds byte `at` of a TOML text written by
/// `toml::to_string` (`[table]` headers and `key = value` lines).
fn key_at(text: &str, at: usize) -> String {
    let mut table = String::new();
    let mut start = 0;
    for line in text.split_inclusive('\n') {
        let end = start + line.len();
        let t = line.trim();
        if t.starts_with('[') {
            table = t.trim_matches(|c| c == '[' || c == ']').trim().to_string();
        }
        if at < end {
            let key = t.split_once('=').map(|(k, _)| k.trim().trim_matches('"').to_string()).unwrap_or_default();
            return match (table.is_empty(), key.is_empty()) {
                (_, true) => table,
                (true, false) => key,
                (false, false) => format!("{table}.{key}"),
            };
        }
        start = end;
    }
    table
}

pub fn load_scenario(path: Option<&PathBuf>) -> Result<Scenario, Error> {
    match path {
        None => Ok(Scenario::default()),
        Some(p) => {
            let text = std::fs::read_to_string(p).map_err(|e| Error::Scenario(format!("{}: {e}", p.display())))?;
            Scenario::from_toml(&text, &p.display().to_string())
        }
    }
}

pub fn case_of(s: &Scenario) -> Result<plant_sim::Case, Error> {
    loaded_of(s).map(|l| l.case)
}

/// The scenario's case with where it came from and its reader's warnings.
pub fn loaded_of(s: &Scenario) -> Result<LoadedCase, Error> {
    if let Some(rest) = s.case.strip_prefix("raw:") {
        let (raw, dyr) = rest
            .split_once(',')
            .ok_or_else(|| Error::Scenario(format!("case = '{}': use raw:FILE.raw,FILE.dyr", s.case)))?;
        let (raw, dyr) = (PathBuf::from(raw.trim()), PathBuf::from(dyr.trim()));
        return load_case_with("", Some(&raw), Some(&dyr), s.strict);
    }
    load_case(&s.case, None, None).map_err(|e| Error::Scenario(format!("case: {e}")))
}
