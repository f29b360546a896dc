//! Results directories that appear whole or not at all: files are written
//! into a staging directory beside the target and moved in only when the
//! run is done, so a failed run leaves no half-written results behind.
//!
//! One writer at a time: the target folder itself is locked (flock) by the
//! command writing into it, from its start to its commit, so a second run
//! into the same folder is refused while the first runs; the kernel drops
//! the lock when its holder dies, so a crash never strands it.
//!
//! A run that did not complete never replaces a complete one: its results
//! go into a new folder beside the target, `NAME.incomplete-N`, and the
//! message says so.
//!
//! The program never deletes or overwrites what it did not write. Each
//! results directory holds a manifest (`.cosim-files`) naming the entries
//! this program put there; a directory holding anything else is refused
//! unless `--force` is given, and even then only the program's own entries
//! are replaced. Entries of an earlier run that the new run does not write
//! (say an `injections.csv` of a multi-process run beside a later
//! in-process run) are removed at commit, so a directory never mixes runs.

use crate::error::CliError;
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
    /// A staging folder taken over from a stopped run is never removed
    /// here: if its collection fails, what the participants wrote stays.
    adopted: bool,
    /// The target folder, open and locked while this lives.
    claim: Claim,
}

/// An exclusive lock on a results folder (the folder itself, created if
/// absent), held until dropped. A folder this claim created and nothing
/// was ever moved into is removed again when the claim goes.
pub struct Claim {
    lock: Option<fs::File>,
    dir: PathBuf,
    created: bool,
}

impl Claim {
    /// Claim `dir` for this process, or say who holds it.
    pub fn take(dir: &Path) -> Result<Claim, CliError> {
        if let Some(parent) = dir.parent()
            && !parent.as_os_str().is_empty()
        {
            fs::create_dir_all(parent).map_err(|e| {
                CliError::Output(format!("--out {}: cannot create {}: {e}", dir.display(), parent.display()))
            })?;
        }
        let created = match fs::create_dir(dir) {
            Ok(()) => true,
            Err(e) if e.kind() == std::io::ErrorKind::AlreadyExists => false,
            Err(e) => {
                return Err(CliError::Output(format!("--out {}: cannot create it: {e}", dir.display())));
            }
        };
        let f = fs::File::open(dir).map_err(|e| CliError::Output(format!("--out {}: {e}", dir.display())))?;
        match f.try_lock() {
            Ok(()) => Ok(Claim { lock: Some(f), dir: dir.to_path_buf(), created }),
            Err(fs::TryLockError::WouldBlock) => {
                let who = writers_of(dir);
                let who = if who.is_empty() {
                    String::new()
                } else {
                    format!(" (pid {})", who.iter().map(u32::to_string).collect::<Vec<_>>().join(", "))
                };
                Err(CliError::Output(format!(
                    "--out {}: another cosim command is writing its results into this folder{who}; wait for it to finish or choose another folder",
                    dir.display()
                )))
            }
            Err(fs::TryLockError::Error(e)) => {
                Err(CliError::Output(format!("--out {}: cannot lock it: {e}", dir.display())))
            }
        }
    }
}

impl Drop for Claim {
    fn drop(&mut self) {
        drop(self.lock.take());
        if self.created {
            // Only if still empty: remove_dir never removes contents.
            let _ = fs::remove_dir(&self.dir);
        }
    }
}

/// The processes whose staging folders beside `target` are live (the
/// writers of its next results).
fn writers_of(target: &Path) -> Vec<u32> {
    let prefix = staging_prefix(target);
    let mut pids: Vec<u32> = fs::read_dir(parent_of(target))
        .into_iter()
        .flatten()
        .flatten()
        .filter_map(|e| e.file_name().to_string_lossy().strip_prefix(&prefix)?.parse().ok())
        .filter(|&pid| alive(pid))
        .collect();
    pids.sort_unstable();
    pids
}

fn parent_of(target: &Path) -> PathBuf {
    match target.parent() {
        Some(p) if !p.as_os_str().is_empty() => p.to_path_buf(),
        _ => PathBuf::from("."),
    }
}

/// Whether `dir` holds results of this program from a run that completed
/// (or from a command with no notion of completion, e.g. `analyze`): an
/// incomplete run must not replace them. Results whose summary.json says
/// `"complete": false` may be replaced.
pub fn holds_complete_results(dir: &Path) -> bool {
    if manifest_of(dir).is_empty() {
        return false;
    }
    let complete = fs::read_to_string(dir.join("summary.json"))
        .ok()
        .and_then(|t| serde_json::from_str::<serde_json::Value>(&t).ok())
        .map(|v| v["complete"] != serde_json::Value::Bool(false));
    complete.unwrap_or(true)
}

/// A new folder beside `target`, `NAME.TAG-N` with the first N free,
/// claimed by creating it (two processes never get the same one).
fn new_sibling(target: &Path, tag: &str) -> Result<PathBuf, CliError> {
    let name = target.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_else(|| "out".into());
    for n in 1..=10_000u32 {
        let p = target.with_file_name(format!("{name}.{tag}-{n}"));
        match fs::create_dir(&p) {
            Ok(()) => return Ok(p),
            Err(e) if e.kind() == std::io::ErrorKind::AlreadyExists => continue,
            Err(e) => return Err(CliError::Output(format!("cannot create {}: {e}", p.display()))),
        }
    }
    Err(CliError::Output(format!("{}: 10,000 folders {name}.{tag}-N exist beside it already", target.display())))
}

/// The entries of `dir` listed in its manifest (none without one).
fn manifest_of(dir: &Path) -> BTreeSet<String> {
    fs::read_to_string(dir.join(MANIFEST))
        .map(|t| t.lines().map(str::trim).filter(|l| !l.is_empty() && !l.contains('/')).map(String::from).collect())
        .unwrap_or_default()
}

/// The entries of `dir` this program did not write.
fn foreign_entries(dir: &Path) -> Result<Vec<String>, CliError> {
    let ours = manifest_of(dir);
    let mut foreign: Vec<String> = fs::read_dir(dir)
        .map_err(|e| CliError::Output(format!("--out {}: {e}", dir.display())))?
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
    let mut found: Vec<PathBuf> = fs::read_dir(parent_of(target))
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

/// Whether a stranded staging folder is a multi-process run's, which
/// `cosim recover` can finish (it holds the run's run.json and scenario).
pub fn recoverable(staging: &Path) -> bool {
    staging.join("run.json").is_file() && staging.join("scenario.toml").is_file()
}

/// `target` must be a directory or not exist, and hold nothing this
/// program did not write unless `force`.
fn check_target(target: &Path, force: bool) -> Result<(), CliError> {
    if target.exists() && !target.is_dir() {
        return Err(CliError::Output(format!("--out {}: exists and is not a directory", target.display())));
    }
    if target.is_dir() && !force {
        let foreign = foreign_entries(target)?;
        if !foreign.is_empty() {
            let shown: Vec<&str> = foreign.iter().take(5).map(String::as_str).collect();
            let more = if foreign.len() > 5 { format!(" and {} more", foreign.len() - 5) } else { String::new() };
            return Err(CliError::Output(format!(
                "--out {}: holds files this program did not write ({}{more}); choose a new or empty directory, or pass --force to write beside them (only this program's own files are ever replaced)",
                target.display(),
                shown.join(", ")
            )));
        }
    }
    Ok(())
}

impl ResultsDir {
    /// Check `target` before any work starts: it must be a directory (or
    /// not exist) and hold nothing this program did not write, unless
    /// `force`. Nothing is written into `target` before [`commit`].
    pub fn create(target: &Path, force: bool) -> Result<ResultsDir, CliError> {
        check_target(target, force)?;
        let claim = Claim::take(target)?;
        for s in stranded_staging(target) {
            if recoverable(&s) {
                eprintln!(
                    "warning: {} holds the results of a run that was stopped before it could finish them; `cosim recover {}` moves them in",
                    s.display(),
                    target.display()
                );
            } else {
                eprintln!(
                    "warning: {} holds the partial output of a command that was killed before it finished (nothing `cosim recover` can rebuild); remove it when you no longer need it",
                    s.display()
                );
            }
        }
        let staging = target.with_file_name(format!("{}{}", staging_prefix(target), std::process::id()));
        if staging.exists() {
            // Left by an earlier process that had this pid: never take
            // results `cosim recover` could still rebuild.
            if recoverable(&staging) {
                return Err(CliError::Output(format!(
                    "{} holds the results of a stopped run (left by an earlier process with this id); `cosim recover {}` moves them in first",
                    staging.display(),
                    target.display()
                )));
            }
            fs::remove_dir_all(&staging)
                .map_err(|e| CliError::Output(format!("cannot clear {}: {e}", staging.display())))?;
        }
        fs::create_dir_all(&staging)
            .map_err(|e| CliError::Output(format!("cannot create {}: {e}", staging.display())))?;
        Ok(ResultsDir { target: target.to_path_buf(), staging, committed: false, adopted: false, claim })
    }

    /// Take over a stranded staging directory of `target` (`cosim recover`).
    pub fn adopt(staging: &Path, target: &Path, force: bool) -> Result<ResultsDir, CliError> {
        check_target(target, force)?;
        let claim = Claim::take(target)?;
        Ok(ResultsDir {
            target: target.to_path_buf(),
            staging: staging.to_path_buf(),
            committed: false,
            adopted: true,
            claim,
        })
    }

    /// A writer for `name` inside the staging directory.
    pub fn file(&self, name: &str) -> Result<std::io::BufWriter<fs::File>, CliError> {
        let p = self.staging.join(name);
        let f = fs::File::create(&p).map_err(|e| CliError::Output(format!("cannot create {}: {e}", p.display())))?;
        Ok(std::io::BufWriter::new(f))
    }

    pub fn path(&self, name: &str) -> PathBuf {
        self.staging.join(name)
    }

    pub fn write(&self, name: &str, text: &str) -> Result<(), CliError> {
        let mut f = self.file(name)?;
        f.write_all(text.as_bytes())
            .and_then(|_| f.flush())
            .map_err(|e| CliError::Output(format!("writing {name}: {e}")))
    }

    /// Move every staged entry into the target directory.
    pub fn commit(mut self) -> Result<PathBuf, CliError> {
        // On an error the staged results are kept (the message names them).
        self.committed = true;
        let out = commit_staging(&self.staging, &self.target);
        if out.is_ok() {
            self.claim.created = false;
        }
        out
    }

    /// Move the staged results of a run that did not complete: into the
    /// target, unless it holds a complete run's results, which they must
    /// never replace; then into a new folder beside it
    /// (`NAME.incomplete-N`), whose path is returned.
    pub fn commit_incomplete(mut self) -> Result<PathBuf, CliError> {
        self.committed = true;
        let target = if holds_complete_results(&self.target) {
            let beside = new_sibling(&self.target, "incomplete")?;
            eprintln!(
                "note: {} holds a complete run's results, which an incomplete run does not replace: this run's results are in {}",
                self.target.display(),
                beside.display()
            );
            beside
        } else {
            self.target.clone()
        };
        let out = commit_staging(&self.staging, &target);
        if out.is_ok() && target == self.target {
            self.claim.created = false;
        }
        out
    }

    /// Commit complete results (`complete`) or incomplete ones.
    pub fn commit_as(self, complete: bool) -> Result<PathBuf, CliError> {
        if complete { self.commit() } else { self.commit_incomplete() }
    }
}

/// Move the entries of `staging` into `target`, replacing only this
/// program's own entries there and removing those of an earlier run that
/// the staged run does not have; then write the manifest and remove
/// `staging`. A foreign entry of the same name as a staged one is never
/// replaced: the commit stops with an error and the staged results stay.
pub fn commit_staging(staging: &Path, target: &Path) -> Result<PathBuf, CliError> {
    fs::create_dir_all(target).map_err(|e| CliError::Output(format!("cannot create {}: {e}", target.display())))?;
    let old = manifest_of(target);
    let new: BTreeSet<String> = fs::read_dir(staging)
        .map_err(|e| CliError::Output(format!("{}: {e}", staging.display())))?
        .flatten()
        .map(|e| e.file_name().to_string_lossy().into_owned())
        .filter(|n| n != MANIFEST)
        .collect();
    for n in &new {
        let dest = target.join(n);
        if dest.symlink_metadata().is_ok() && !old.contains(n) {
            // Never replaced, and the results are not left hidden: they go
            // into a new folder beside it, named in the error.
            let beside = new_sibling(target, "new")?;
            commit_staging(staging, &beside)?;
            return Err(CliError::Output(format!(
                "{} was not written by this program and is left as it is; this run's results are in {}",
                dest.display(),
                beside.display()
            )));
        }
    }
    let remove = |p: &Path| -> Result<(), CliError> {
        let r = if p.is_dir() && !p.is_symlink() { fs::remove_dir_all(p) } else { fs::remove_file(p) };
        match r {
            Err(e) if e.kind() != std::io::ErrorKind::NotFound => {
                Err(CliError::Output(format!("cannot replace {}: {e}", p.display())))
            }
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
        fs::rename(staging.join(n), &dest)
            .map_err(|e| CliError::Output(format!("cannot move result to {}: {e}", dest.display())))?;
    }
    let text: String = new.iter().map(|n| format!("{n}\n")).collect();
    let tmp = target.join(format!("{MANIFEST}.tmp"));
    fs::write(&tmp, text)
        .and_then(|_| fs::rename(&tmp, target.join(MANIFEST)))
        .map_err(|e| CliError::Output(format!("cannot write {}: {e}", target.join(MANIFEST).display())))?;
    let _ = fs::remove_dir(staging);
    cosim::detail!("wrote {}: {}", target.display(), new.iter().cloned().collect::<Vec<_>>().join(", "));
    Ok(target.to_path_buf())
}

impl Drop for ResultsDir {
    fn drop(&mut self) {
        if !self.committed && !self.adopted {
            let _ = fs::remove_dir_all(&self.staging);
        }
    }
}

/// A participant's hold on its run's staging folder while it writes into
/// it: a shared lock, so recovery (which takes it exclusively) never reads
/// or moves a file that is still being written. None if the folder is
/// being recovered already (the participant then writes nothing there).
pub fn hold_as_writer(staging: &Path) -> Result<fs::File, CliError> {
    let f = fs::File::open(staging).map_err(|e| CliError::Output(format!("--out {}: {e}", staging.display())))?;
    match f.try_lock_shared() {
        Ok(()) => Ok(f),
        Err(fs::TryLockError::WouldBlock) => Err(CliError::Output(format!(
            "--out {}: the results of this run are being recovered; nothing more can be written into them",
            staging.display()
        ))),
        Err(fs::TryLockError::Error(e)) => {
            Err(CliError::Output(format!("--out {}: cannot lock it: {e}", staging.display())))
        }
    }
}

/// An exclusive hold on a staging folder once every writer has let go of
/// it, waiting up to `within` (zero: one try). The error names the
/// processes still writing.
pub fn wait_for_writers(staging: &Path, within: std::time::Duration) -> Result<Option<fs::File>, CliError> {
    let f = match fs::File::open(staging) {
        Ok(f) => f,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(None),
        Err(e) => return Err(CliError::Output(format!("{}: {e}", staging.display()))),
    };
    let start = std::time::Instant::now();
    loop {
        match f.try_lock() {
            Ok(()) => return Ok(Some(f)),
            Err(fs::TryLockError::WouldBlock) if start.elapsed() < within => {
                std::thread::sleep(std::time::Duration::from_millis(20))
            }
            Err(fs::TryLockError::WouldBlock) => {
                return Err(CliError::Output(format!(
                    "{}: participants of the run are still writing into it after {:.0} s; try again when they have exited",
                    staging.display(),
                    within.as_secs_f64()
                )));
            }
            Err(fs::TryLockError::Error(e)) => {
                return Err(CliError::Output(format!("{}: cannot lock it: {e}", staging.display())));
            }
        }
    }
}

/// The results folder a staging folder `.NAME.partial-PID` is for, and PID.
pub fn target_of_staging(staging: &Path) -> Option<(PathBuf, u32)> {
    let name = staging.file_name()?.to_string_lossy().into_owned();
    let (name, pid) = name.strip_prefix('.')?.rsplit_once(".partial-")?;
    Some((staging.with_file_name(name), pid.parse().ok()?))
}
