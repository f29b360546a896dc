//! The result files every runner writes the same way: trajectory.csv
//! (shortest round-trip decimal form, so reading it back is exact) and
//! links.csv.

use crate::columns::{BusMeter, Columns, MachineName};
use crate::error::Error;
use crate::record::RunResult;
use comm_emulator::{Counters, DelaySummary};
use controllers::agent::Mode;
use std::fmt::Write as _;
use std::io::Write as _;

/// trajectory.csv written row by row as a run goes (the plant's process:
/// what it has done is on disk, at most `FLUSH_EVERY` rows behind, if it is
/// killed; its memory does not grow with the run). It is written in the
/// canonical form ([`crate::columns`]): the orchestrator writes the final one.
pub struct TrajectoryWriter {
    w: std::io::BufWriter<std::fs::File>,
    line: String,
    rows: u64,
    with_controls: bool,
    columns: Columns,
}

impl TrajectoryWriter {
    /// Rows between flushes to the file.
    pub const FLUSH_EVERY: u64 = 100;

    pub fn create(
        path: &std::path::Path,
        machines: &[MachineName],
        with_controls: bool,
        columns: Columns,
        bus_ids: &[u32],
    ) -> std::io::Result<TrajectoryWriter> {
        let columns = columns.canonical();
        let mut w = std::io::BufWriter::new(std::fs::File::create(path)?);
        writeln!(w, "{}", columns.header(machines, with_controls, bus_ids))?;
        w.flush()?;
        let line = String::with_capacity(64 * 6 * machines.len() + 48 * columns.bus_values(bus_ids.len()));
        Ok(TrajectoryWriter { w, line, rows: 0, with_controls, columns })
    }

    /// One row: the measurements at t, the inputs applied from t on, and
    /// the buses at t (the same text as [`write_trajectory`]).
    pub fn row(&mut self, m: &plant_sim::Measurements, u: &[f64], buses: &BusMeter) -> std::io::Result<()> {
        self.line.clear();
        let _ = write!(self.line, "{}", m.t_s);
        for v in m.delta_rad.iter().chain(&m.omega_pu).chain(&m.pe_pu).chain(u) {
            let _ = write!(self.line, ",{v}");
        }
        if self.with_controls {
            for v in m.efd_pu.iter().chain(&m.pm_pu) {
                let _ = write!(self.line, ",{v}");
            }
        }
        if self.columns.voltage {
            for v in &buses.v_pu {
                let _ = write!(self.line, ",{v}");
            }
        }
        if self.columns.frequency {
            for f in &buses.f_hz {
                let _ = write!(self.line, ",{f}");
            }
        }
        self.line.push('\n');
        self.w.write_all(self.line.as_bytes())?;
        self.rows += 1;
        if self.rows.is_multiple_of(Self::FLUSH_EVERY) {
            self.w.flush()?;
        }
        Ok(())
    }

    pub fn finish(mut self) -> std::io::Result<()> {
        self.w.flush()
    }
}

pub fn write_trajectory(r: &RunResult, w: impl std::io::Write) -> std::io::Result<()> {
    write_trajectory_with(r, w, 1, None)
}

/// trajectory.csv with every `every`-th row (the last always) and values
/// to `precision` significant digits (None: the shortest exact text).
pub fn write_trajectory_with(
    r: &RunResult,
    mut w: impl std::io::Write,
    every: u64,
    precision: Option<u32>,
) -> std::io::Result<()> {
    let c = r.columns;
    writeln!(w, "{}", c.header(&r.machines, r.with_controls(), &r.bus_ids))?;
    let mut line = String::new();
    let n = r.t_s.len();
    let f0 = r.frequency_hz;
    let put = |line: &mut String, x: f64| match precision {
        None => {
            let _ = write!(line, ",{x}");
        }
        Some(p) => {
            line.push(',');
            write_significant(line, x, p);
        }
    };
    for k in 0..n {
        if !(k as u64).is_multiple_of(every.max(1)) && k + 1 != n {
            continue;
        }
        line.clear();
        let _ = write!(line, "{}", r.t_s[k]);
        for g in &r.delta_rad {
            put(&mut line, g[k]);
        }
        for g in &r.omega_pu {
            put(&mut line, c.speed(g[k], f0));
        }
        for col in [&r.pe_pu, &r.u_pu, &r.efd_pu, &r.pm_pu, &r.bus_v_pu] {
            for g in col {
                put(&mut line, g[k]);
            }
        }
        for b in &r.bus_f_hz {
            put(&mut line, c.bus_frequency(b[k], f0));
        }
        writeln!(w, "{line}")?;
    }
    Ok(())
}

/// Fill `r`'s time series from a trajectory.csv in the canonical form a
/// participant writes ([`TrajectoryWriter`]).
pub fn read_trajectory(r: &mut RunResult, text: &str) -> Result<(), Error> {
    let m = r.gen_names.len();
    // A process killed while writing leaves a last line without its end:
    // it is not a row.
    let complete = match text.rfind('\n') {
        Some(i) => &text[..=i],
        None => "",
    };
    // Only the canonical form reads back exactly: a file already written in
    // another unit or naming (the final one) is not read as if it were.
    if let Some(header) = complete.lines().next() {
        let want = r.columns.canonical().header(&r.machines, r.with_controls(), &r.bus_ids);
        if header != want {
            return Err(Error::Results(format!(
                "trajectory.csv: its columns are not a participant's (the canonical form: speeds in pu, bus frequencies in Hz, G1..Gn): starts '{}'",
                header.chars().take(60).collect::<String>()
            )));
        }
    }
    for (i, line) in complete.lines().enumerate().skip(1) {
        let v: Vec<f64> = line
            .split(',')
            .map(|x| {
                x.parse::<f64>().map_err(|_| Error::Results(format!("trajectory.csv:{}: '{x}' is not a number", i + 1)))
            })
            .collect::<Result<_, _>>()?;
        let machine_cols = if r.with_controls() { 1 + 6 * m } else { 1 + 4 * m };
        let cols = machine_cols + r.bus_v_pu.len() + r.bus_f_hz.len();
        if v.len() != cols {
            return Err(Error::Results(format!("trajectory.csv:{}: {} columns, {cols} expected", i + 1, v.len())));
        }
        r.t_s.push(v[0]);
        for g in 0..m {
            r.delta_rad[g].push(v[1 + g]);
            r.omega_pu[g].push(v[1 + m + g]);
            r.pe_pu[g].push(v[1 + 2 * m + g]);
            r.u_pu[g].push(v[1 + 3 * m + g]);
        }
        if r.with_controls() {
            for g in 0..m {
                r.efd_pu[g].push(v[1 + 4 * m + g]);
                r.pm_pu[g].push(v[1 + 5 * m + g]);
            }
        }
        for (at, series) in (machine_cols..).zip(r.bus_v_pu.iter_mut().chain(r.bus_f_hz.iter_mut())) {
            series.push(v[at]);
        }
    }
    Ok(())
}

/// links.csv's header: each link's counters (comm_emulator::Counters),
/// then its delivered delays (mean, median, 99th percentile; empty
/// without deliveries).
pub const LINKS_CSV_HEADER: &str = "link,sent,delivered,dropped_loss,dropped_outage,in_flight,dropped_queue,dropped_corrupt,duplicated,corrupted,reordered,tampered,delay_mean_ms,delay_p50_ms,delay_p99_ms";

pub fn links_csv(names: &[String], counters: &[Counters], delays: &[DelaySummary]) -> String {
    let mut s = String::new();
    links_csv_into(&mut s, names, counters.iter().copied().zip(delays.iter().copied()));
    s
}

/// links.csv into `s` (cleared first; its capacity is reused).
pub fn links_csv_into(s: &mut String, names: &[String], rows: impl Iterator<Item = (Counters, DelaySummary)>) {
    s.clear();
    s.push_str(LINKS_CSV_HEADER);
    s.push('\n');
    let ms = |s: &mut String, v: Option<f64>| {
        s.push(',');
        if let Some(v) = v {
            let _ = write!(s, "{v:.6}");
        }
    };
    for (n, (c, d)) in names.iter().zip(rows) {
        let _ = write!(
            s,
            "{n},{},{},{},{},{},{},{},{},{},{},{}",
            c.sent,
            c.delivered,
            c.dropped_loss,
            c.dropped_outage,
            c.in_flight,
            c.dropped_queue,
            c.dropped_corrupt,
            c.duplicated,
            c.corrupted,
            c.reordered,
            c.tampered
        );
        ms(s, d.mean_ms);
        ms(s, d.p50_ms);
        ms(s, d.p99_ms);
        s.push('\n');
    }
}

/// links.csv back: every link's counters and delivered delays.
pub fn read_links_csv(text: &str) -> Result<(Vec<Counters>, Vec<DelaySummary>), Error> {
    let mut counters = vec![];
    let mut delays = vec![];
    for (i, l) in text.lines().skip(1).enumerate() {
        let f: Vec<&str> = l.split(',').collect();
        let bad = |j: usize| Error::Results(format!("links.csv:{}: bad field {}", i + 2, j + 1));
        let n = |j: usize| f.get(j).and_then(|x| x.parse::<u64>().ok()).ok_or_else(|| bad(j));
        let ms = |j: usize| match f.get(j) {
            Some(&"") => Ok(None),
            Some(x) => x.parse::<f64>().map(Some).map_err(|_| bad(j)),
            None => Err(bad(j)),
        };
        counters.push(Counters {
            sent: n(1)?,
            delivered: n(2)?,
            dropped_loss: n(3)?,
            dropped_outage: n(4)?,
            in_flight: n(5)?,
            dropped_queue: n(6)?,
            dropped_corrupt: n(7)?,
            duplicated: n(8)?,
            corrupted: n(9)?,
            reordered: n(10)?,
            tampered: n(11)?,
        });
        delays.push(DelaySummary { mean_ms: ms(12)?, p50_ms: ms(13)?, p99_ms: ms(14)? });
    }
    Ok((counters, delays))
}

pub fn modes_csv(changes: &[(u64, usize, Mode)]) -> String {
    let mut s = String::from("tick,generator,mode\n");
    for (k, g, m) in changes {
        let _ = writeln!(s, "{k},{g},{}", m.name());
    }
    s
}

pub fn read_modes_csv(text: &str) -> Result<Vec<(u64, usize, Mode)>, Error> {
    text.lines()
        .skip(1)
        .map(|l| {
            let f: Vec<&str> = l.split(',').collect();
            let mode = match f.get(2).copied() {
                Some("off") => Mode::Off,
                Some("central") => Mode::Central,
                Some("local") => Mode::Local,
                Some("distributed") => Mode::Distributed,
                other => return Err(Error::Results(format!("modes: unknown mode {other:?}"))),
            };
            Ok((
                f[0].parse().map_err(|_| Error::Results("modes: bad tick".into()))?,
                f[1].parse().map_err(|_| Error::Results("modes: bad generator".into()))?,
                mode,
            ))
        })
        .collect()
}

/// `v` with `digits` significant digits in the C/printf exponent form that
/// spreadsheets and other tools read alike: 1.00000e+00, -3.14159e-02
/// (Rust's own `{:e}` writes 1.00000e0). Non-finite values as Rust writes
/// them (NaN, inf). Appends to `out` without allocating.
pub fn write_significant(out: &mut String, v: f64, digits: u32) {
    use std::fmt::Write as _;
    if !v.is_finite() {
        let _ = write!(out, "{v}");
        return;
    }
    let start = out.len();
    let _ = write!(out, "{:.*e}", digits.saturating_sub(1) as usize, v);
    // Split off Rust's exponent ("e-2", "e0") and write it as e-02, e+00.
    let e_at = out[start..].rfind('e').map(|i| start + i).expect("an exponent");
    let exp: i32 = out[e_at + 1..].parse().expect("an integer exponent");
    out.truncate(e_at);
    let _ = write!(out, "e{}{:02}", if exp < 0 { '-' } else { '+' }, exp.unsigned_abs());
}

#[cfg(test)]
mod significant_tests {
    use super::write_significant;

    #[test]
    fn printf_exponent_form() {
        let w = |v: f64, d: u32| {
            let mut s = String::from("x");
            write_significant(&mut s, v, d);
            s
        };
        assert_eq!(w(1.0, 6), "x1.00000e+00");
        assert_eq!(w(-0.0314159265, 6), "x-3.14159e-02");
        assert_eq!(w(12345.678, 3), "x1.23e+04");
        assert_eq!(w(1e-120, 2), "x1.0e-120");
        assert_eq!(w(f64::NAN, 4), "xNaN");
    }
}

#[cfg(test)]
mod read_back_tests {
    use super::*;

    /// A run's trajectory, written in its final form with other units and
    /// names, is refused by the read-back (which only the canonical form
    /// survives exactly); the canonical form reads back to the same text.
    #[test]
    fn only_the_canonical_form_reads_back() {
        let mut s = crate::scenario::Scenario { t_end_s: 0.6, ..Default::default() };
        s.control.kind = "none".into();
        s.output.columns = vec!["voltage".into(), "frequency".into()];
        s.output.frequency_unit = "hz".into();
        s.output.column_names = "bus".into();
        let case = plant_sim::Case::ne39();
        let setup = crate::setup::Setup::new(&s, &case).unwrap();
        let mut r = crate::runner::run_in_process(&s, &case).unwrap();
        let mut final_form = Vec::new();
        write_trajectory(&r, &mut final_form).unwrap();
        let final_form = String::from_utf8(final_form).unwrap();
        let plant = crate::sides::PlantSide::new(&setup).unwrap();
        let mut back = crate::record::RunResult::new(&setup, &plant.plant);
        let err = read_trajectory(&mut back, &final_form).unwrap_err().to_string();
        assert!(err.contains("not a participant's"), "{err}");
        // The canonical form (as the plant writes it) reads back exactly.
        let asked = r.columns;
        r.columns = asked.canonical();
        let mut text = Vec::new();
        write_trajectory(&r, &mut text).unwrap();
        r.columns = asked;
        let text = String::from_utf8(text).unwrap();
        let mut back = crate::record::RunResult::new(&setup, &plant.plant);
        read_trajectory(&mut back, &text).unwrap();
        assert_eq!(back.bus_f_hz, r.bus_f_hz);
        assert_eq!(back.omega_pu, r.omega_pu);
    }
}
