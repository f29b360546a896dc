//! Latency measurement with HDR histograms: what each participant records,
//! and the files every run writes (docs/latency.md):
//! - `<name>.hlog`: the HdrHistogram interval-log format (one interval per
//!   run, compressed V2 encoding), readable by HdrHistogram's tools;
//! - `<name>.hgrm`: the percentile distribution in the text layout of
//!   HdrHistogram's `outputPercentileDistribution`, which its plotter reads.
//!
//! Values are recorded in nanoseconds (wall clock) or in microseconds of
//! simulated time, as each name's unit says.

use crate::error::Error;
use hdrhistogram::Histogram;
use hdrhistogram::serialization::interval_log::{IntervalLogIterator, IntervalLogWriterBuilder, LogEntry, Tag};
use hdrhistogram::serialization::{Deserializer, V2DeflateSerializer};
use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::path::Path;
use std::time::Duration;

/// One measured quantity.
pub struct Series {
    /// "ns" (wall clock) or "us_sim" (simulated time).
    pub unit: &'static str,
    pub hist: Histogram<u64>,
}

/// Histograms by name.
#[derive(Default)]
pub struct Recorder {
    pub series: BTreeMap<String, Series>,
}

impl Recorder {
    pub fn record(&mut self, name: &str, unit: &'static str, value: u64) {
        // Looked up by &str: the name is allocated once, at its first record
        // (a tick's records then allocate nothing).
        if let Some(s) = self.series.get_mut(name) {
            s.hist.saturating_record(value.max(1));
            return;
        }
        let mut hist = Histogram::new_with_bounds(1, 3_600_000_000_000, 3).expect("valid bounds");
        hist.saturating_record(value.max(1));
        self.series.insert(name.to_string(), Series { unit, hist });
    }

    /// Write `<name>.hlog` and `<name>.hgrm` for every series into `dir`.
    pub fn write(&self, dir: &Path) -> Result<(), Error> {
        std::fs::create_dir_all(dir).map_err(|e| Error::Results(format!("{}: {e}", dir.display())))?;
        for (name, s) in &self.series {
            let mut buf = Vec::new();
            let mut ser = V2DeflateSerializer::new();
            {
                let mut w = IntervalLogWriterBuilder::new()
                    .with_base_time(std::time::UNIX_EPOCH)
                    .with_max_value_divisor(if s.unit == "ns" { 1e3 } else { 1.0 })
                    .begin_log_with(&mut buf, &mut ser)
                    .map_err(|e| Error::Results(format!("{name}.hlog: {e:?}")))?;
                w.write_comment(&format!("cosim latency series {name}, values in {}", s.unit))
                    .map_err(|e| Error::Results(format!("{e:?}")))?;
                let tag =
                    Tag::new(name).ok_or_else(|| Error::Results(format!("{name}: not a valid interval-log tag")))?;
                w.write_histogram(&s.hist, Duration::ZERO, Duration::from_secs(1), Some(tag))
                    .map_err(|e| Error::Results(format!("{name}.hlog: {e:?}")))?;
            }
            std::fs::write(dir.join(format!("{name}.hlog")), &buf)
                .map_err(|e| Error::Results(format!("{name}.hlog: {e}")))?;
            std::fs::write(dir.join(format!("{name}.hgrm")), percentile_distribution(&s.hist, s.unit))
                .map_err(|e| Error::Results(format!("{name}.hgrm: {e}")))?;
        }
        Ok(())
    }
}

/// Scale of the printed values: ns are shown in microseconds.
fn scale(unit: &str) -> f64 {
    if unit == "ns" { 1e3 } else { 1.0 }
}

/// HdrHistogram's percentile-distribution text (values in us).
pub fn percentile_distribution(h: &Histogram<u64>, unit: &str) -> String {
    let k = scale(unit);
    let mut s = String::from("       Value     Percentile TotalCount 1/(1-Percentile)\n\n");
    for v in h.iter_quantiles(5) {
        let q = v.quantile_iterated_to();
        let inv = if q < 1.0 { format!("{:14.2}", 1.0 / (1.0 - q)) } else { String::new() };
        let _ = writeln!(
            s,
            "{:12.3} {:14.12} {:10} {inv}",
            v.value_iterated_to() as f64 / k,
            q,
            v.count_since_last_iteration()
        );
    }
    let _ = writeln!(s, "#[Mean    = {:12.3}, StdDeviation   = {:12.3}]", h.mean() / k, h.stdev() / k);
    let _ = writeln!(s, "#[Max     = {:12.3}, Total count    = {:12}]", h.max() as f64 / k, h.len());
    let _ = writeln!(s, "#[Buckets = {:12}, SubBuckets     = {:12}]", h.buckets(), h.distinct_values());
    s
}

/// The percentiles reported everywhere: p50, p90, p99, p99.9 and max, in us.
/// Simulated times (whole ticks, exact delays) are reported at the low end
/// of their histogram bucket, where the recorded value is: 13 ms reads
/// 13000 us, not the bucket's top 13007 us. Wall-clock times keep
/// HdrHistogram's usual (highest equivalent) reading.
pub fn percentiles_us(h: &Histogram<u64>, unit: &str) -> [f64; 5] {
    let k = scale(unit);
    let at = |v: u64| if unit == "ns" { v } else { h.lowest_equivalent(v) } as f64 / k;
    [
        at(h.value_at_quantile(0.5)),
        at(h.value_at_quantile(0.9)),
        at(h.value_at_quantile(0.99)),
        at(h.value_at_quantile(0.999)),
        at(h.max()),
    ]
}

/// Read the histogram back from an interval log written by [`Recorder::write`].
pub fn read_hlog(path: &Path) -> Result<Histogram<u64>, Error> {
    let data = std::fs::read(path).map_err(|e| Error::Results(format!("{}: {e}", path.display())))?;
    let mut de = Deserializer::new();
    for entry in IntervalLogIterator::new(&data) {
        if let Ok(LogEntry::Interval(ih)) = entry {
            let bytes =
                base64_decode(ih.encoded_histogram()).ok_or(Error::Results("bad base64 in interval log".into()))?;
            return de
                .deserialize(&mut std::io::Cursor::new(bytes))
                .map_err(|e| Error::Results(format!("{}: {e:?}", path.display())));
        }
    }
    Err(Error::Results(format!("{}: no interval histogram", path.display())))
}

fn base64_decode(s: &str) -> Option<Vec<u8>> {
    let mut out = Vec::with_capacity(s.len() * 3 / 4);
    let mut acc = 0u32;
    let mut bits = 0;
    for c in s.bytes() {
        let v = match c {
            b'A'..=b'Z' => c - b'A',
            b'a'..=b'z' => c - b'a' + 26,
            b'0'..=b'9' => c - b'0' + 52,
            b'+' => 62,
            b'/' => 63,
            b'=' => continue,
            _ => return None,
        } as u32;
        acc = (acc << 6) | v;
        bits += 6;
        if bits >= 8 {
            bits -= 8;
            out.push((acc >> bits) as u8);
            acc &= (1 << bits) - 1;
        }
    }
    Some(out)
}

/// The latency table of a results directory: every `latency/*.hlog`, read
/// back from the file (so what is printed is what the file holds).
pub fn summary_of_dir(dir: &Path) -> serde_json::Value {
    let mut out = serde_json::Map::new();
    let Ok(entries) = std::fs::read_dir(dir) else { return serde_json::Value::Object(out) };
    let mut names: Vec<_> =
        entries.flatten().map(|e| e.path()).filter(|p| p.extension().is_some_and(|x| x == "hlog")).collect();
    names.sort();
    for p in names {
        let name = p.file_stem().map(|s| s.to_string_lossy().into_owned()).unwrap_or_default();
        // The unit is in the log's comment line.
        let unit = std::fs::read_to_string(&p)
            .ok()
            .and_then(|t| {
                t.lines()
                    .find(|l| l.contains("values in"))
                    .map(|l| if l.contains("values in ns") { "ns" } else { "us_sim" })
            })
            .unwrap_or("ns");
        if let Ok(h) = read_hlog(&p) {
            let [p50, p90, p99, p999, max] = percentiles_us(&h, unit);
            out.insert(
                name,
                serde_json::json!({
                    "unit": if unit == "ns" { "us (wall clock)" } else { "us (simulated)" },
                    "count": h.len(), "p50": p50, "p90": p90, "p99": p99, "p99_9": p999, "max": max,
                }),
            );
        }
    }
    serde_json::Value::Object(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn simulated_times_read_as_recorded() {
        let mut r = Recorder::default();
        for _ in 0..10 {
            r.record("age", "us_sim", 13_000);
            r.record("wall", "ns", 13_000_000);
        }
        let sim = percentiles_us(&r.series["age"].hist, "us_sim");
        assert_eq!(sim, [13_000.0; 5]);
        let wall = percentiles_us(&r.series["wall"].hist, "ns");
        assert!(wall.iter().all(|v| (13_000.0..13_020.0).contains(v)), "{wall:?}");
    }
}
