//! Loading what a run needs: the scenario (a file or the built-in default,
//! with `--set` overrides) and its case, for every command that starts or
//! joins a run.

use crate::cases::load_case;
use cosim::scenario::Scenario;
use std::path::PathBuf;

/// A scenario file (or the built-in default) with `--set KEY=VALUE`
/// overrides (dotted keys, values as TOML or else as text) applied, then
/// checked as a whole; every error names the key.
pub fn scenario_with_sets(path: Option<&PathBuf>, sets: &[String]) -> Result<Scenario, String> {
    if sets.is_empty() {
        return load_scenario(path);
    }
    let (text, file) = match path {
        Some(p) => (std::fs::read_to_string(p).map_err(|e| format!("{}: {e}", p.display()))?, p.display().to_string()),
        None => (Scenario::default().to_toml()?, "the default scenario".to_string()),
    };
    let mut table: toml::Table = text.parse().map_err(|e: toml::de::Error| format!("{file}: {}", e.message()))?;
    if path.is_none() {
        // The default scenario's model is a default, not a choice: with
        // --set case=raw:... the file's model applies (as in a file without it).
        table.remove("model");
    }
    for kv in sets {
        let (key, value) = kv.split_once('=').ok_or_else(|| format!("--set '{kv}': use KEY=VALUE"))?;
        if key.trim().is_empty() || key.split('.').any(|p| p.trim().is_empty()) {
            return Err(format!("--set '{kv}': '{key}' is not a key (use names such as control.tau_s)"));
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
                .ok_or_else(|| format!("--set '{kv}': '{p}' is not a table"))?;
        }
        at.insert(parts[parts.len() - 1].to_string(), value);
    }
    let text = toml::to_string(&table).map_err(|e| e.to_string())?;
    // A type error or an unknown key points into the text built here, whose
    // line numbers mean nothing to the user: name the key, and the --set
    // that gave it.
    if let Err(e) = toml::from_str::<Scenario>(&text) {
        let key = e.span().map(|sp| key_at(&text, sp.start));
        let given = key
            .as_ref()
            .and_then(|k| sets.iter().find(|kv| kv.split_once('=').is_some_and(|(sk, _)| sk.trim() == k.as_str())));
        return Err(match (given, key) {
            (Some(kv), _) => format!("--set '{kv}': {}", e.message()),
            (None, Some(k)) if !k.is_empty() => format!("{file}: {k}: {}", e.message()),
            _ => format!("{file}: {}", e.message()),
        });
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

pub fn load_scenario(path: Option<&PathBuf>) -> Result<Scenario, String> {
    match path {
        None => Ok(Scenario::default()),
        Some(p) => {
            let text = std::fs::read_to_string(p).map_err(|e| format!("{}: {e}", p.display()))?;
            Scenario::from_toml(&text, &p.display().to_string())
        }
    }
}

pub fn case_of(s: &Scenario) -> Result<plant_sim::Case, String> {
    loaded_of(s).map(|l| l.case)
}

fn loaded_of(s: &Scenario) -> Result<crate::cases::LoadedCase, String> {
    if let Some(rest) = s.case.strip_prefix("raw:") {
        let (raw, dyr) =
            rest.split_once(',').ok_or_else(|| format!("case = '{}': use raw:FILE.raw,FILE.dyr", s.case))?;
        let (raw, dyr) = (PathBuf::from(raw.trim()), PathBuf::from(dyr.trim()));
        return crate::cases::load_case_with("", Some(&raw), Some(&dyr), s.strict);
    }
    load_case(&s.case, None, None).map_err(|e| format!("case: {e}"))
}

/// The scenario's case with its reader's warnings printed, and what of a
/// DYR file the scenario's model and controls leave unused (the commands
/// that start a run; participants load the case quietly).
pub fn case_announced(s: &Scenario) -> Result<plant_sim::Case, String> {
    let l = loaded_of(s)?;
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
