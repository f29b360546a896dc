//! Results directories that appear whole or not at all: files are written
//! into a staging directory beside the target and moved in only when the
//! run is done, so a failed run leaves no half-written results behind.
//!
//! The program never deletes or overwrites what it did not write. Each
//! results directory holds a manifest (`.cosim-files`) naming the entries
//! this program put there; a directory holding anything else is refused
//! unless `--force` is given, and even then only the program's own entries
//! are replaced. Entries of an earlier run that the new run does not write
//! (say an `injections.csv` of a multi-process run beside a later
//! in-process run) are removed at commit, so a directory never mixes runs.

use std::collections::BTreeSet;
use std::fs;
use std::io::Write;
use std::path::{Path, PathBuf};

/// The manifest of the entries this program wrote into a results directory.
pub const MANIFEST: &str = ".cosim-files";

pub struct ResultsDir {
    target: PathBuf,
    staging: PathBuf,
    committed: bool,
}

/// The entries of `dir` listed in its manifest (none without one).
fn manifest_of(dir: &Path) -> BTreeSet<String> {
    fs::read_to_string(dir.join(MANIFEST))
        .map(|t| t.lines().map(str::trim).filter(|l| !l.is_empty() && !l.contains('/')).map(String::from).collect())
        .unwrap_or_default()
}

/// The entries of `dir` this program did not write.
fn foreign_entries(dir: &Path) -> Result<Vec<String>, String> {
    let ours = manifest_of(dir);
    let mut foreign: Vec<String> = fs::read_dir(dir)
        .map_err(|e| format!("--out {}: {e}", dir.display()))?
        .flatten()
        .map(|e| e.file_name().to_string_lossy().into_owned())
        .filter(|n| n != MANIFEST && !ours.contains(n))
        .collect();
    foreign.sort();
    Ok(foreign)
}

/// Whether a process with this id is running on this machine.
fn alive(pid: u32) -> bool {
    Path::new(&format!("/proc/{pid}")).exists()
}

/// The staging directory's name prefix for `target` (`.NAME.partial-`).
fn staging_prefix(target: &Path) -> String {
    let name = target.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_else(|| "out".into());
    format!(".{name}.partial-")
}

/// Staging directories of `target` whose writer is no longer running
/// (a run whose orchestrator was killed): `cosim recover` finishes them.
pub fn stranded_staging(target: &Path) -> Vec<PathBuf> {
    let prefix = staging_prefix(target);
    let parent = match target.parent() {
        Some(p) if !p.as_os_str().is_empty() => p.to_path_buf(),
        _ => PathBuf::from("."),
    };
    let mut found: Vec<PathBuf> = fs::read_dir(&parent)
        .into_iter()
        .flatten()
        .flatten()
        .filter_map(|e| {
            let name = e.file_name().to_string_lossy().into_owned();
            let pid: u32 = name.strip_prefix(&prefix)?.parse().ok()?;
            (!alive(pid) && e.path().is_dir()).then(|| e.path())
        })
        .collect();
    found.sort();
    found
}

/// `target` must be a directory or not exist, and hold nothing this
/// program did not write unless `force`.
fn check_target(target: &Path, force: bool) -> Result<(), String> {
    if target.exists() && !target.is_dir() {
        return Err(format!("--out {}: exists and is not a directory", target.display()));
    }
    if target.is_dir() && !force {
        let foreign = foreign_entries(target)?;
        if !foreign.is_empty() {
            let shown: Vec<&str> = foreign.iter().take(5).map(String::as_str).collect();
            let more = if foreign.len() > 5 { format!(" and {} more", foreign.len() - 5) } else { String::new() };
            return Err(format!(
                "--out {}: holds files this program did not write ({}{more}); choose a new or empty directory, or pass --force to write beside them (only this program's own files are ever replaced)",
                target.display(),
                shown.join(", ")
            ));
        }
    }
    Ok(())
}

impl ResultsDir {
    /// Check `target` before any work starts: it must be a directory (or
    /// not exist) and hold nothing this program did not write, unless
    /// `force`. Nothing is written into `target` before [`commit`].
    pub fn create(target: &Path, force: bool) -> Result<ResultsDir, String> {
        check_target(target, force)?;
        for s in stranded_staging(target) {
            eprintln!(
                "warning: {} holds the results of a run that was stopped before it could finish them; `cosim recover {}` moves them in",
                s.display(),
                target.display()
            );
        }
        let staging = target.with_file_name(format!("{}{}", staging_prefix(target), std::process::id()));
        if staging.exists() {
            fs::remove_dir_all(&staging).map_err(|e| format!("cannot clear {}: {e}", staging.display()))?;
        }
        fs::create_dir_all(&staging).map_err(|e| format!("cannot create {}: {e}", staging.display()))?;
        Ok(ResultsDir { target: target.to_path_buf(), staging, committed: false })
    }

    /// Take over a stranded staging directory of `target` (`cosim recover`).
    pub fn adopt(staging: &Path, target: &Path, force: bool) -> Result<ResultsDir, String> {
        check_target(target, force)?;
        Ok(ResultsDir { target: target.to_path_buf(), staging: staging.to_path_buf(), committed: false })
    }

    /// A writer for `name` inside the staging directory.
    pub fn file(&self, name: &str) -> Result<std::io::BufWriter<fs::File>, String> {
        let p = self.staging.join(name);
        let f = fs::File::create(&p).map_err(|e| format!("cannot create {}: {e}", p.display()))?;
        Ok(std::io::BufWriter::new(f))
    }

    pub fn path(&self, name: &str) -> PathBuf {
        self.staging.join(name)
    }

    pub fn write(&self, name: &str, text: &str) -> Result<(), String> {
        let mut f = self.file(name)?;
        f.write_all(text.as_bytes()).and_then(|_| f.flush()).map_err(|e| format!("writing {name}: {e}"))
    }

    /// Move every staged entry into the target directory.
    pub fn commit(mut self) -> Result<PathBuf, String> {
        // On an error the staged results are kept (the message names them).
        self.committed = true;
        commit_staging(&self.staging, &self.target)
    }
}

/// Move the entries of `staging` into `target`, replacing only this
/// program's own entries there and removing those of an earlier run that
/// the staged run does not have; then write the manifest and remove
/// `staging`. A foreign entry of the same name as a staged one is never
/// replaced: the commit stops with an error and the staged results stay.
pub fn commit_staging(staging: &Path, target: &Path) -> Result<PathBuf, String> {
    fs::create_dir_all(target).map_err(|e| format!("cannot create {}: {e}", target.display()))?;
    let old = manifest_of(target);
    let new: BTreeSet<String> = fs::read_dir(staging)
        .map_err(|e| format!("{}: {e}", staging.display()))?
        .flatten()
        .map(|e| e.file_name().to_string_lossy().into_owned())
        .filter(|n| n != MANIFEST)
        .collect();
    for n in &new {
        let dest = target.join(n);
        if dest.symlink_metadata().is_ok() && !old.contains(n) {
            return Err(format!(
                "{} was not written by this program and would be replaced; results left in {}",
                dest.display(),
                staging.display()
            ));
        }
    }
    let remove = |p: &Path| -> Result<(), String> {
        let r = if p.is_dir() && !p.is_symlink() { fs::remove_dir_all(p) } else { fs::remove_file(p) };
        match r {
            Err(e) if e.kind() != std::io::ErrorKind::NotFound => Err(format!("cannot replace {}: {e}", p.display())),
            _ => Ok(()),
        }
    };
    // An earlier run's entries that this run does not write: stale.
    for n in old.difference(&new) {
        remove(&target.join(n))?;
    }
    for n in &new {
        let dest = target.join(n);
        remove(&dest)?;
        fs::rename(staging.join(n), &dest).map_err(|e| format!("cannot move result to {}: {e}", dest.display()))?;
    }
    let text: String = new.iter().map(|n| format!("{n}\n")).collect();
    let tmp = target.join(format!("{MANIFEST}.tmp"));
    fs::write(&tmp, text)
        .and_then(|_| fs::rename(&tmp, target.join(MANIFEST)))
        .map_err(|e| format!("cannot write {}: {e}", target.join(MANIFEST).display()))?;
    let _ = fs::remove_dir(staging);
    cosim::detail!("wrote {}: {}", target.display(), new.iter().cloned().collect::<Vec<_>>().join(", "));
    Ok(target.to_path_buf())
}

impl Drop for ResultsDir {
    fn drop(&mut self) {
        if !self.committed {
            let _ = fs::remove_dir_all(&self.staging);
        }
    }
}
