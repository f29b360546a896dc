//! `cosim bench latency`: a fixed latency benchmark. The default scenario
//! runs across processes (NE-39 two-axis, 5 s at 1 ms, adaptive PFL, six
//! processes); its HDR histograms are printed as percentiles side by side
//! with a bare iceoryx2 ping-pong between two processes measured in the
//! same run. Histograms go to `--out` (interval logs, percentile
//! distributions, and a PNG of the distributions).

use crate::output::ResultsDir;
use crate::plot;
use clap::{Args, Subcommand};
use cosim::latency::{percentiles_us, read_hlog};
use std::path::PathBuf;
use std::process::Command;

#[derive(Subcommand, Debug)]
pub enum BenchCommand {
    /// Controller and loop latency percentiles next to a bare IPC ping-pong.
    Latency(LatencyArgs),
}

#[derive(Args, Debug)]
pub struct LatencyArgs {
    /// Ping-pong round trips for the floor.
    #[arg(long, default_value_t = 20000)]
    pub rounds: u64,
    #[arg(long, default_value = "out/bench-latency")]
    pub out: PathBuf,
    /// Write into an --out directory that holds files this program did not
    /// write (they are left alone; only this program's own files are replaced).
    #[arg(long)]
    pub force: bool,
}

pub fn run(cmd: BenchCommand) -> Result<(), String> {
    let BenchCommand::Latency(args) = cmd;
    if !(1..=cosim::limits::MAX_PING_PONG_ROUNDS).contains(&args.rounds) {
        return Err(format!("--rounds {}: use 1 to {} round trips", args.rounds, cosim::limits::MAX_PING_PONG_ROUNDS));
    }
    let exe = std::env::current_exe().map_err(|e| e.to_string())?;
    // Everything goes into a staging directory and is moved into --out at
    // the end, replacing only this program's own files there.
    let dir = ResultsDir::create(&args.out, args.force)?;
    let scenario = dir.path("scenario.toml");
    std::fs::write(&scenario, "name = \"bench-latency\"\nt_end_s = 5.0\n").map_err(|e| e.to_string())?;
    let run_dir = dir.path("run");
    let st =
        Command::new(&exe).arg("run").arg(&scenario).arg("--out").arg(&run_dir).output().map_err(|e| e.to_string())?;
    if !st.status.success() {
        return Err(format!("the benchmark run failed: {}", String::from_utf8_lossy(&st.stderr)));
    }
    // The floor, in the same run.
    let run = format!("bl{}", std::process::id());
    let pp_dir = dir.path("pingpong");
    let rounds = args.rounds.to_string();
    let mut pong = Command::new(&exe)
        .args(["participant", "--role", "pong", "--run", &run, "--rounds", &rounds, "--out"])
        .arg(&pp_dir)
        .spawn()
        .map_err(|e| e.to_string())?;
    let ping = Command::new(&exe)
        .args(["participant", "--role", "ping", "--run", &run, "--rounds", &rounds, "--out"])
        .arg(&pp_dir)
        .output()
        .map_err(|e| e.to_string())?;
    let _ = pong.wait();
    let _ = cosim::multi::remove_run_files(&run);
    if !ping.status.success() {
        return Err(format!("ping-pong failed: {}", String::from_utf8_lossy(&ping.stderr)));
    }
    let lat = run_dir.join("latency");
    println!("latency, default scenario across 6 processes, 5 s at 1 ms (us; wall clock unless marked simulated):");
    println!("  {:<32} {:>9} {:>9} {:>9} {:>9} {:>10} {:>8}", "series", "p50", "p90", "p99", "p99.9", "max", "count");
    let mut shown = Vec::new();
    for name in [
        "loop_latency",
        "controller_compute_area1",
        "controller_compute_area2",
        "age_at_use_area1",
        "emulator_residence",
    ] {
        let p = lat.join(format!("{name}.hlog"));
        let h = read_hlog(&p)?;
        let unit = if name.starts_with("age") || name.starts_with("emulator") { "us_sim" } else { "ns" };
        let q = percentiles_us(&h, unit);
        let label = if unit == "us_sim" { format!("{name} (simulated)") } else { name.to_string() };
        println!("  {label:<32} {:>9.1} {:>9.1} {:>9.1} {:>9.1} {:>10.1} {:>8}", q[0], q[1], q[2], q[3], q[4], h.len());
        if unit == "ns" {
            shown.push((name.to_string(), h));
        }
    }
    let pp = read_hlog(&pp_dir.join("latency").join("ping_pong_round_trip.hlog"))?;
    let q = percentiles_us(&pp, "ns");
    println!(
        "  {:<32} {:>9.1} {:>9.1} {:>9.1} {:>9.1} {:>10.1} {:>8}",
        "bare ping-pong round trip",
        q[0],
        q[1],
        q[2],
        q[3],
        q[4],
        pp.len()
    );
    shown.push(("ping_pong_round_trip".into(), pp));
    latency_png(&shown, &dir.path("latency.png"))?;
    let out = dir.commit()?;
    println!("histograms (.hlog interval logs, .hgrm percentile distributions) and latency.png in {}", out.display());
    Ok(())
}

/// Draw wall-clock latency distributions: value against "nines"
/// (log10 of 1/(1 - percentile)), as HdrHistogram's plots do.
pub fn latency_png(series: &[(String, hdrhistogram::Histogram<u64>)], path: &std::path::Path) -> Result<(), String> {
    let xs: Vec<f64> = (0..=60).map(|i| i as f64 * 0.05).collect();
    let lines: Vec<(String, Vec<f64>)> = series
        .iter()
        .map(|(n, h)| (n.clone(), xs.iter().map(|x| h.value_at_quantile(1.0 - 10f64.powf(-x)) as f64 / 1e3).collect()))
        .collect();
    plot::lines_png(
        path,
        "Latency distribution (us)",
        "percentile as nines: log10(1 / (1 - p))   (1 = 90 %, 2 = 99 %, 3 = 99.9 %)",
        "latency (us)",
        &xs,
        &lines,
    )
}

/// The PNG every run writes: its wall-clock series from `latency/*.hlog`.
pub fn run_latency_png(latency_dir: &std::path::Path, path: &std::path::Path) -> Result<(), String> {
    let mut shown = Vec::new();
    let mut files: Vec<_> =
        std::fs::read_dir(latency_dir).map_err(|e| e.to_string())?.flatten().map(|e| e.path()).collect();
    files.sort();
    for f in files {
        let name = f.file_stem().map(|s| s.to_string_lossy().into_owned()).unwrap_or_default();
        if f.extension().is_some_and(|x| x == "hlog") && (name.starts_with("loop") || name.starts_with("controller")) {
            shown.push((name, read_hlog(&f)?));
        }
    }
    latency_png(&shown, path)
}
