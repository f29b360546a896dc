//! `cosim clean`: remove the shared-memory files of runs whose processes
//! are all gone. A run cleans up after itself, and so do participants that
//! outlive their orchestrator; what nobody can clean is a process killed
//! with SIGKILL that was alone in its iceoryx2 domain (a participant on a
//! host of its own, say). Its files (in /dev/shm and /tmp/iceoryx2, named
//! with the run's prefix) stay until a later run with the same id, or this
//! command, removes them.

use crate::error::CliError;
use clap::Args;
use iceoryx2::prelude::ipc::Service as Ipc;
use std::collections::BTreeSet;

#[derive(Args, Debug)]
#[command(after_help = "Examples:\n  cosim clean\n  cosim clean --dry-run\n  cosim clean --run demo")]
pub struct CleanArgs {
    /// Only this run id (or a participant's --ipc-domain); default: every
    /// run with files on this machine.
    #[arg(long)]
    pub run: Option<String>,
    /// Say what would be removed, remove nothing.
    #[arg(long)]
    pub dry_run: bool,
}

/// The run ids (iceoryx2 domains) named by files in /dev/shm and
/// /tmp/iceoryx2: `cosim_<id>_...` with an id of letters and digits.
fn ids_on_disk() -> BTreeSet<String> {
    let mut ids = BTreeSet::new();
    let mut add = |name: &str| {
        if let Some(rest) = name.strip_prefix("cosim_")
            && let Some((id, _)) = rest.split_once('_')
            && !id.is_empty()
            && id.len() <= 33
            && id.chars().all(|c| c.is_ascii_alphanumeric())
        {
            ids.insert(id.to_string());
        }
    };
    for dir in ["/dev/shm", "/tmp/iceoryx2", "/tmp/iceoryx2/services"] {
        for e in std::fs::read_dir(dir).into_iter().flatten().flatten() {
            add(&e.file_name().to_string_lossy());
        }
    }
    for node in std::fs::read_dir("/tmp/iceoryx2/nodes").into_iter().flatten().flatten() {
        for e in std::fs::read_dir(node.path()).into_iter().flatten().flatten() {
            add(&e.file_name().to_string_lossy());
        }
    }
    ids
}

/// Whether a run holds its run-id claim (it is starting or running).
fn claimed(id: &str) -> bool {
    let path = format!("/dev/shm/cosim_{id}_claim");
    match std::fs::OpenOptions::new().write(true).open(&path) {
        Ok(f) => matches!(f.try_lock(), Err(std::fs::TryLockError::WouldBlock)),
        Err(_) => false,
    }
}

pub fn run(args: CleanArgs) -> Result<(), CliError> {
    if let Some(r) = &args.run
        && (r.is_empty() || r.len() > 33 || !r.chars().all(|c| c.is_ascii_alphanumeric()))
    {
        return Err(CliError::Usage(format!("--run '{r}': a run id is 1 to 32 letters and digits")));
    }
    let ids: Vec<String> = match &args.run {
        Some(r) => vec![r.clone()],
        None => ids_on_disk().into_iter().collect(),
    };
    let (mut runs, mut files) = (0usize, 0usize);
    for id in &ids {
        if claimed(id) {
            cosim::note!("run {id}: running (it holds its claim), left alone");
            continue;
        }
        let live = cosim::multi::live_nodes::<Ipc>(id);
        if !live.is_empty() {
            cosim::note!("run {id}: {} still alive ({}), left alone", live.len(), live.join(", "));
            continue;
        }
        if args.dry_run {
            cosim::say!("run {id}: every process gone; its files would be removed");
            runs += 1;
            continue;
        }
        cosim::multi::clean_dead_nodes::<Ipc>(id);
        let n = cosim::multi::remove_run_files(id);
        if n > 0 {
            runs += 1;
            files += n;
            cosim::detail!("run {id}: {n} file(s) removed");
        }
    }
    if args.dry_run {
        cosim::say!("{runs} run(s) with every process gone; nothing removed (--dry-run)");
    } else {
        cosim::say!("{files} file(s) of {runs} run(s) whose processes are all gone removed");
    }
    Ok(())
}
