//! netem distribution tables: the iproute2 `.dist` format (`#` comments,
//! whitespace-separated integers, each a standardized value times 8192,
//! NETEM_DIST_SCALE), as Debian's iproute2 installs them
//! (/usr/lib/x86_64-linux-gnu/tc/normal.dist, pareto.dist,
//! paretonormal.dist, experimental.dist) and netem's `maketable` makes them
//! from a trace.

/// netem's fixed-point scale of a table entry (sch_netem.c NETEM_DIST_SCALE).
pub const DIST_SCALE: f64 = 8192.0;
/// The most entries tc loads from a table (iproute2's MAX_DIST).
pub const MAX_ENTRIES: usize = 16 * 1024;

#[derive(Debug, Clone, PartialEq)]
pub struct DistTable {
    /// Where it came from (a path), for messages and summaries.
    pub source: String,
    pub entries: Vec<i16>,
}

/// Why a table is refused; names the file and the line.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum DistError {
    #[error("{file}:{line}: '{word}' is not a table entry (an integer in -32768..=32767)")]
    Entry { file: String, line: usize, word: String },
    #[error("{file}: holds no table entries (a netem .dist table lists integers, '#' starts a comment)")]
    Empty { file: String },
    #[error("{file}:{line}: more than {MAX_ENTRIES} entries (tc loads at most {MAX_ENTRIES})")]
    TooLong { file: String, line: usize },
}

impl DistTable {
    /// Parse a table; `file` names it in errors.
    pub fn parse(text: &str, file: &str) -> Result<DistTable, DistError> {
        let mut entries = Vec::new();
        for (i, line) in text.lines().enumerate() {
            let data = line.split('#').next().unwrap_or("");
            for word in data.split_whitespace() {
                let v: i16 =
                    word.parse().map_err(|_| DistError::Entry { file: file.into(), line: i + 1, word: word.into() })?;
                if entries.len() == MAX_ENTRIES {
                    return Err(DistError::TooLong { file: file.into(), line: i + 1 });
                }
                entries.push(v);
            }
        }
        if entries.is_empty() {
            return Err(DistError::Empty { file: file.into() });
        }
        Ok(DistTable { source: file.into(), entries })
    }

    /// The standardized value for a uniform u in (0, 1): netem's
    /// `table[rnd % size] / NETEM_DIST_SCALE` with rnd = floor(u 2^32), its
    /// 32-bit random number. Taking the remainder keeps only rnd's low
    /// bits, so a correlation of successive u has next to no effect on a
    /// table's draws, in netem as here.
    pub fn lookup(&self, u: f64) -> f64 {
        let rnd = (u * 4_294_967_296.0) as u64 as u32;
        let n = self.entries.len() as u32;
        // The remainder by a power of two (every shipped table has 4096
        // entries) is a mask: the same entry, without a division.
        let i = if n.is_power_of_two() { rnd & (n - 1) } else { rnd % n };
        self.entries[i as usize] as f64 / DIST_SCALE
    }

    /// The smallest standardized value the table holds.
    pub fn min_x(&self) -> f64 {
        self.entries.iter().copied().min().unwrap_or(0) as f64 / DIST_SCALE
    }

    /// Mean and standard deviation of the standardized values (every entry
    /// equally likely, as netem draws them).
    pub fn mean_sd(&self) -> (f64, f64) {
        let n = self.entries.len() as f64;
        let m = self.entries.iter().map(|&e| e as f64 / DIST_SCALE).sum::<f64>() / n;
        let v = self.entries.iter().map(|&e| (e as f64 / DIST_SCALE - m).powi(2)).sum::<f64>() / n;
        (m, v.sqrt())
    }
}
