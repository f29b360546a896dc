//! `cosim comtrade DIR`: a run's trajectories (trajectory.csv of `cosim
//! simulate` or `cosim run`) as an IEEE C37.111-1999 COMTRADE record in
//! ASCII (.cfg + .dat), the format fault-record tools read.

use crate::error::CliError;
use crate::output::ResultsDir;
use clap::Args;
use std::fmt::Write as _;
use std::path::PathBuf;

#[derive(Args, Debug)]
#[command(
    after_help = "Examples:\n  cosim comtrade out/run\n  cosim comtrade out/simulate --out out/simulate-comtrade"
)]
pub struct ComtradeArgs {
    /// A results folder with a trajectory.csv.
    pub dir: PathBuf,
    /// Where to write NAME.cfg and NAME.dat (default: DIR-comtrade).
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Write into an --out folder that holds files this program did not write.
    #[arg(long)]
    pub force: bool,
}

/// Analog channels: name, unit, samples.
type Channel = (String, &'static str, Vec<f64>);
/// Status (digital) channels: name, one 0/1 per sample.
type Status = (String, Vec<u8>);

/// The .cfg and .dat texts. Each channel is stored as integers x in
/// [-99999, 99999] with value = a x + b (C37.111-1999 ASCII).
/// When a record starts and where its trigger is: the first sample's
/// time and the trigger's, as C37.111 writes them (dd/mm/yyyy,hh:mm:ss.ffffff).
pub struct Stamps {
    pub first_sample: String,
    pub trigger: String,
}

/// A UTC start (seconds since 1970) plus an offset, as C37.111's date and time.
pub fn comtrade_time(start_unix_s: u64, offset_s: f64) -> String {
    let us_total = (offset_s.max(0.0) * 1e6).round() as u64;
    let secs = start_unix_s + us_total / 1_000_000;
    let us = us_total % 1_000_000;
    let t = cosim::provenance::utc_text(secs); // YYYY-MM-DDTHH:MM:SSZ
    format!("{}/{}/{},{}.{us:06}", &t[8..10], &t[5..7], &t[0..4], &t[11..19])
}

pub fn comtrade_text(
    station: &str,
    freq_hz: f64,
    t_s: &[f64],
    (channels, status): (&[Channel], &[Status]),
    stamps: &Stamps,
) -> (String, String) {
    let n = t_s.len();
    let scale: Vec<(f64, f64)> = channels
        .iter()
        .map(|(_, _, v)| {
            let (lo, hi) = v
                .iter()
                .filter(|x| x.is_finite())
                .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), &x| (a.min(x), b.max(x)));
            if !(lo.is_finite() && hi.is_finite()) || hi - lo <= 0.0 {
                let b = if lo.is_finite() { lo } else { 0.0 };
                (1e-6_f64.max(b.abs() * 1e-9), b)
            } else {
                ((hi - lo) / (2.0 * 99_999.0), (hi + lo) / 2.0)
            }
        })
        .collect();
    let mut cfg = String::new();
    let _ = writeln!(cfg, "{station},cosim,1999");
    let _ = writeln!(cfg, "{},{}A,{}D", channels.len() + status.len(), channels.len(), status.len());
    for (i, ((name, unit, _), (a, b))) in channels.iter().zip(&scale).enumerate() {
        let _ = writeln!(cfg, "{},{name},,,{unit},{a:e},{b:e},0,-99999,99999,1,1,P", i + 1);
    }
    // Status channels (C37.111-1999: Dn,ch_id,ph,ccbm,y; normal state 0).
    for (i, (name, _)) in status.iter().enumerate() {
        let _ = writeln!(cfg, "{},{name},,,0", i + 1);
    }
    let _ = writeln!(cfg, "{freq_hz}");
    let dt = if n > 1 { t_s[1] - t_s[0] } else { 1.0 };
    let _ = writeln!(cfg, "1");
    let _ = writeln!(cfg, "{},{}", 1.0 / dt, n);
    let _ = writeln!(cfg, "{}", stamps.first_sample);
    let _ = writeln!(cfg, "{}", stamps.trigger);
    let _ = writeln!(cfg, "ASCII");
    let _ = writeln!(cfg, "1");
    let mut dat = String::with_capacity(n * (16 + 8 * channels.len()));
    for k in 0..n {
        let _ = write!(dat, "{},{}", k + 1, (t_s[k] * 1e6).round() as i64);
        for ((_, _, v), (a, b)) in channels.iter().zip(&scale) {
            let x = if v[k].is_finite() { ((v[k] - b) / a).round().clamp(-99_999.0, 99_999.0) as i64 } else { 99_999 };
            let _ = write!(dat, ",{x}");
        }
        for (_, v) in status {
            let _ = write!(dat, ",{}", v[k]);
        }
        dat.push('\n');
    }
    (cfg, dat)
}

pub fn run(args: ComtradeArgs) -> Result<(), CliError> {
    let csv_path = args.dir.join("trajectory.csv");
    let text =
        std::fs::read_to_string(&csv_path).map_err(|e| CliError::Usage(format!("{}: {e}", csv_path.display())))?;
    let mut lines = text.lines();
    let header: Vec<&str> =
        lines.next().ok_or_else(|| CliError::Usage(format!("{}: empty", csv_path.display())))?.split(',').collect();
    if header.first() != Some(&"t_s") || header.len() < 2 {
        return Err(CliError::Usage(format!(
            "{}: not a trajectory.csv of this program (header {:?})",
            csv_path.display(),
            header.first()
        )));
    }
    let mut cols: Vec<Vec<f64>> = vec![Vec::new(); header.len()];
    for (i, line) in lines.enumerate() {
        let f: Vec<&str> = line.split(',').collect();
        if f.len() != header.len() {
            return Err(CliError::Usage(format!(
                "{}:{}: {} fields, {} expected",
                csv_path.display(),
                i + 2,
                f.len(),
                header.len()
            )));
        }
        for (c, x) in f.iter().enumerate() {
            cols[c]
                .push(x.parse::<f64>().map_err(|_| {
                    CliError::Usage(format!("{}:{}: '{x}' is not a number", csv_path.display(), i + 2))
                })?);
        }
    }
    let summary: Option<serde_json::Value> = std::fs::read_to_string(args.dir.join("summary.json"))
        .ok()
        .and_then(|t| serde_json::from_str::<serde_json::Value>(&t).ok());
    let freq_hz = summary.as_ref().and_then(|v| v["frequency_hz"].as_f64()).unwrap_or(60.0);
    // The record starts when the run started (t = 0 at its start time, as
    // summary.json records it) and triggers at its first event (the fault).
    let start = summary
        .as_ref()
        .and_then(|v| v["provenance"]["started_utc"].as_str())
        .and_then(cosim::provenance::unix_of_utc_text);
    let first_event_s = summary
        .as_ref()
        .and_then(|v| v["events"].get(0).or_else(|| v["settings"]["events"].get(0)).and_then(|e| e["t_s"].as_f64()));
    let t0 = t_first(&cols[0]);
    let stamps = match start {
        Some(s) => {
            Stamps { first_sample: comtrade_time(s, t0), trigger: comtrade_time(s, first_event_s.unwrap_or(t0)) }
        }
        None => {
            cosim::note!(
                "note: {} has no start time (summary.json provenance.started_utc): the record is dated 01/01/2000",
                args.dir.display()
            );
            let epoch = 946_684_800; // 2000-01-01T00:00:00Z
            Stamps {
                first_sample: comtrade_time(epoch, t0),
                trigger: comtrade_time(epoch, first_event_s.unwrap_or(t0)),
            }
        }
    };
    let unit = |name: &str| -> &'static str {
        if name.starts_with("delta_rad") {
            "rad"
        } else if name.starts_with("f_hz_") {
            "Hz"
        } else if name.contains("_pu_") {
            "pu"
        } else {
            ""
        }
    };
    let t = cols.remove(0);
    let channels: Vec<Channel> = header[1..].iter().zip(cols).map(|(n, v)| (n.to_string(), unit(n), v)).collect();
    // One status channel per event of the run (summary.json's list): 0
    // before it, 1 from the sample at its time on.
    let events = summary
        .as_ref()
        .and_then(|v| v["events"].as_array().or_else(|| v["settings"]["events"].as_array()).cloned())
        .unwrap_or_default();
    let status: Vec<Status> = events
        .iter()
        .filter_map(|e| Some((e["event"].as_str()?.to_string(), e["t_s"].as_f64()?)))
        .map(|(what, at_s)| {
            let name = what.replace(',', ";");
            (name, t.iter().map(|&ts| u8::from(ts >= at_s - 1e-9)).collect())
        })
        .collect();
    let name = args.dir.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_else(|| "run".into());
    let (cfg, dat) = comtrade_text(&name, freq_hz, &t, (&channels, &status), &stamps);
    let out = args.out.clone().unwrap_or_else(|| args.dir.with_file_name(format!("{name}-comtrade")));
    let dir = ResultsDir::create(&out, args.force)?;
    dir.write(&format!("{name}.cfg"), &cfg)?;
    dir.write(&format!("{name}.dat"), &dat)?;
    let out = dir.commit()?;
    cosim::say!(
        "{} analog and {} status channels x {} samples as COMTRADE (C37.111-1999, ASCII) in {}",
        channels.len(),
        status.len(),
        t.len(),
        out.display()
    );
    Ok(())
}

fn t_first(t: &[f64]) -> f64 {
    t.first().copied().unwrap_or(0.0)
}

#[cfg(test)]
mod tests {
    /// Values come back within one quantum (a) of the scaling.
    #[test]
    fn values_survive_the_scaling() {
        let t = vec![0.0, 0.001, 0.002];
        let v = vec![1.0, 1.0123, 0.9876];
        let stamps =
            super::Stamps { first_sample: super::comtrade_time(0, 0.0), trigger: super::comtrade_time(0, 0.5) };
        let (cfg, dat) =
            super::comtrade_text("s", 60.0, &t, (&[("omega_pu_G1".into(), "pu", v.clone())], &[]), &stamps);
        assert!(cfg.contains("01/01/1970,00:00:00.000000\n01/01/1970,00:00:00.500000\n"), "{cfg}");
        let ch: Vec<&str> = cfg.lines().nth(2).unwrap().split(',').collect();
        let (a, b): (f64, f64) = (ch[5].parse().unwrap(), ch[6].parse().unwrap());
        for (line, want) in dat.lines().zip(&v) {
            let x: f64 = line.split(',').nth(2).unwrap().parse().unwrap();
            assert!((a * x + b - want).abs() <= a, "{line}");
        }
        assert!(cfg.contains("1000,3"), "{cfg}");
        assert_eq!(dat.lines().nth(1).unwrap().split(',').nth(1), Some("1000"));
    }
}
