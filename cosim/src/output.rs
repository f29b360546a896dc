//! Results directories that appear whole or not at all: files are written
//! into a staging directory beside the target and moved in only when the
//! run succeeded, so a failed run leaves no partial results behind.

use std::fs;
use std::io::Write;
use std::path::{Path, PathBuf};

pub struct ResultsDir {
    target: PathBuf,
    staging: PathBuf,
    committed: bool,
}

impl ResultsDir {
    pub fn create(target: &Path) -> Result<ResultsDir, String> {
        if target.exists() && !target.is_dir() {
            return Err(format!("--out {}: exists and is not a directory", target.display()));
        }
        let name = target.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_else(|| "out".into());
        let staging = target.with_file_name(format!(".{name}.partial-{}", std::process::id()));
        fs::create_dir_all(&staging).map_err(|e| format!("cannot create {}: {e}", staging.display()))?;
        Ok(ResultsDir { target: target.to_path_buf(), staging, committed: false })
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

    /// Move every staged file into the target directory.
    pub fn commit(mut self) -> Result<PathBuf, String> {
        fs::create_dir_all(&self.target).map_err(|e| format!("cannot create {}: {e}", self.target.display()))?;
        let entries = fs::read_dir(&self.staging).map_err(|e| e.to_string())?;
        for entry in entries {
            let entry = entry.map_err(|e| e.to_string())?;
            let dest = self.target.join(entry.file_name());
            // A previous run's folder of the same name is replaced whole.
            if dest.is_dir() {
                fs::remove_dir_all(&dest).map_err(|e| format!("cannot replace {}: {e}", dest.display()))?;
            }
            fs::rename(entry.path(), &dest).map_err(|e| format!("cannot move result to {}: {e}", dest.display()))?;
        }
        let _ = fs::remove_dir(&self.staging);
        self.committed = true;
        Ok(self.target.clone())
    }
}

impl Drop for ResultsDir {
    fn drop(&mut self) {
        if !self.committed {
            let _ = fs::remove_dir_all(&self.staging);
        }
    }
}
