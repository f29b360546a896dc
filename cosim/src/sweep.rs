//! `cosim sweep`: families of in-process runs in parallel on all cores.
//! - fig5: centralized and adaptive PFL against measurement latency, for
//!   each Table II fault (the paper's Fig. 5);
//! - table4: DiPFL scenarios A, B, C for each Table II fault (Table IV).

use crate::output::ResultsDir;
use crate::plot;
use crate::run::{case_of, load_scenario};
use clap::{Args, ValueEnum};
use cosim::runner::{run_in_process, stability};
use cosim::scenario::Scenario;
use std::fmt::Write as _;
use std::io::Write as _;
use std::path::PathBuf;
use std::sync::Mutex;
use std::sync::atomic::{AtomicUsize, Ordering};
use std::time::Instant;

#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum Family {
    Fig5,
    Table4,
    All,
}

#[derive(Args, Debug)]
#[command(
    after_help = "Examples:\n  cosim sweep fig5 --latencies-ms 0:300:50 --t-end 10\n  cosim sweep table4 --t-end 10\n  cosim sweep all"
)]
pub struct SweepArgs {
    /// Which family of scenarios.
    #[arg(value_enum, default_value = "all")]
    pub family: Family,
    /// Base scenario the families vary (default: the built-in one).
    #[arg(long)]
    pub base: Option<PathBuf>,
    /// Fig. 5 latencies, ms: FROM:TO:STEP.
    #[arg(long, default_value = "0:400:10")]
    pub latencies_ms: String,
    /// Simulated time of each run, s.
    #[arg(long, default_value_t = 20.0)]
    pub t_end: f64,
    /// Worker threads (default: all cores).
    #[arg(long)]
    pub jobs: Option<usize>,
    /// Results directory.
    #[arg(long, default_value = "out/sweep")]
    pub out: PathBuf,
    /// Write into an --out directory that holds files this program did not
    /// write (they are left alone; only this program's own files are replaced).
    #[arg(long)]
    pub force: bool,
}

/// One run of a family and what came out.
struct Job {
    family: &'static str,
    fault_case: u32,
    variant: String,
    latency_ms: f64,
    scenario: Scenario,
}

struct Outcome {
    stable: bool,
    average_s: Option<f64>,
    synchronized: bool,
    average_sync_s: Option<f64>,
}

fn parse_range(s: &str) -> Result<Vec<f64>, String> {
    let p: Vec<f64> = s
        .split(':')
        .map(|x| x.trim().parse::<f64>().map_err(|_| format!("--latencies-ms '{s}': '{x}' is not a number")))
        .collect::<Result<_, _>>()?;
    if p.len() != 3 || !p.iter().all(|x| x.is_finite()) || p[2] <= 0.0 || p[1] < p[0] || p[0] < 0.0 {
        return Err(format!(
            "--latencies-ms '{s}': use FROM:TO:STEP, finite numbers with 0 <= FROM <= TO and STEP > 0"
        ));
    }
    let n = ((p[1] - p[0]) / p[2] + 1e-9).floor();
    let max = cosim::limits::MAX_SWEEP_POINTS;
    if n + 1.0 > max as f64 {
        return Err(format!("--latencies-ms '{s}': {} latencies; at most {max} points per sweep", n + 1.0));
    }
    Ok((0..=n as usize).map(|i| p[0] + i as f64 * p[2]).collect())
}

fn jobs_of(args: &SweepArgs, base: &Scenario) -> Result<Vec<Job>, String> {
    let mut jobs = Vec::new();
    if matches!(args.family, Family::Fig5 | Family::All) {
        for fc in 1..=4 {
            for kind in ["centralized", "adaptive"] {
                for &l in &parse_range(&args.latencies_ms)? {
                    let mut s = base.clone();
                    s.t_end_s = args.t_end;
                    s.fault.case = fc;
                    s.control.kind = kind.into();
                    s.links.kind = "constant".into();
                    s.links.delay_ms = l;
                    s.links.actuation_delay_ms = 0.0;
                    s.name = format!("fig5-case{fc}-{kind}-{l}ms");
                    jobs.push(Job { family: "fig5", fault_case: fc, variant: kind.into(), latency_ms: l, scenario: s });
                }
            }
        }
    }
    if matches!(args.family, Family::Table4 | Family::All) {
        for fc in 1..=4 {
            for sc in ["A", "B", "C"] {
                let mut s = base.clone();
                s.t_end_s = args.t_end;
                s.fault.case = fc;
                s.control.kind = "distributed".into();
                s.control.scenario = sc.into();
                s.name = format!("table4-case{fc}-{sc}");
                let l = s.links.delay_ms;
                jobs.push(Job { family: "table4", fault_case: fc, variant: sc.into(), latency_ms: l, scenario: s });
            }
        }
    }
    if jobs.len() > cosim::limits::MAX_SWEEP_POINTS {
        return Err(format!("{} runs; at most {} per sweep", jobs.len(), cosim::limits::MAX_SWEEP_POINTS));
    }
    for j in &jobs {
        j.scenario.validate().map_err(|e| format!("{}: {e}", j.scenario.name))?;
    }
    Ok(jobs)
}

pub fn run(args: SweepArgs) -> Result<(), String> {
    if !(args.t_end.is_finite() && args.t_end > 0.0) {
        return Err(format!("--t-end {}: must be positive", args.t_end));
    }
    let base = load_scenario(args.base.as_ref())?;
    let case = case_of(&base)?;
    let jobs = jobs_of(&args, &base)?;
    let dir = ResultsDir::create(&args.out, args.force)?;
    let workers =
        args.jobs.unwrap_or_else(|| std::thread::available_parallelism().map(|n| n.get()).unwrap_or(1)).max(1);
    let started = Instant::now();
    let next = AtomicUsize::new(0);
    let done = AtomicUsize::new(0);
    let results: Mutex<Vec<Option<Result<Outcome, String>>>> = Mutex::new((0..jobs.len()).map(|_| None).collect());
    std::thread::scope(|scope| {
        for _ in 0..workers {
            scope.spawn(|| {
                loop {
                    let i = next.fetch_add(1, Ordering::Relaxed);
                    if i >= jobs.len() || cosim::multi::stop_requested() {
                        break;
                    }
                    let s = &jobs[i].scenario;
                    let out = run_in_process(s, &case).map(|r| {
                        let st = stability(&r, &r.h_s, s.stability.omega_band_pu, s.stability.max_angle_difference_rad);
                        Outcome {
                            stable: st.stable,
                            average_s: st.average_s,
                            synchronized: st.synchronized,
                            average_sync_s: st.average_sync_s,
                        }
                    });
                    results.lock().unwrap()[i] = Some(out.map_err(|e| format!("{}: {e}", s.name)));
                    let d = done.fetch_add(1, Ordering::Relaxed) + 1;
                    let width = 30;
                    let filled = d * width / jobs.len();
                    if std::io::IsTerminal::is_terminal(&std::io::stderr()) && !cosim::ui::quiet() {
                        eprint!("\r[{}{}] {d}/{} runs", "#".repeat(filled), " ".repeat(width - filled), jobs.len());
                    }
                    let _ = std::io::stderr().flush();
                }
            });
        }
    });
    if std::io::IsTerminal::is_terminal(&std::io::stderr()) && !cosim::ui::quiet() {
        eprintln!();
    }
    let wall = started.elapsed().as_secs_f64();
    if cosim::multi::stop_requested() {
        return Err(format!(
            "stopped after {} of {} runs; a sweep writes its tables whole, so nothing was written to {}",
            done.load(Ordering::Relaxed),
            jobs.len(),
            args.out.display()
        ));
    }
    let results: Vec<Outcome> = results
        .into_inner()
        .map_err(|_| "a sweep worker failed".to_string())?
        .into_iter()
        .map(|r| r.unwrap_or_else(|| Err("a run did not start".into())))
        .collect::<Result<_, _>>()?;

    let opt = |v: Option<f64>| v.map(|x| format!("{x}")).unwrap_or_default();
    let mut fig5 = String::from("fault_case,controller,latency_ms,stable,stability_time_s,synchronized,sync_time_s\n");
    let mut t4 = String::from("fault_case,scenario,stable,average_stability_time_s,synchronized,average_sync_time_s\n");
    for (j, o) in jobs.iter().zip(&results) {
        if j.family == "fig5" {
            let _ = writeln!(
                fig5,
                "{},{},{},{},{},{},{}",
                j.fault_case,
                j.variant,
                j.latency_ms,
                o.stable,
                opt(o.average_s),
                o.synchronized,
                opt(o.average_sync_s)
            );
        } else {
            let _ = writeln!(
                t4,
                "{},{},{},{},{},{}",
                j.fault_case,
                j.variant,
                o.stable,
                opt(o.average_s),
                o.synchronized,
                opt(o.average_sync_s)
            );
        }
    }
    let has = |f: &str| jobs.iter().any(|j| j.family == f);
    if has("fig5") {
        dir.write("fig5.csv", &fig5)?;
        for kind in ["centralized", "adaptive"] {
            let mut series = Vec::new();
            let mut xs = Vec::new();
            for fc in 1..=4 {
                let pts: Vec<(f64, f64)> = jobs
                    .iter()
                    .zip(&results)
                    .filter(|(j, _)| j.family == "fig5" && j.fault_case == fc && j.variant == kind)
                    .map(|(j, o)| (j.latency_ms, o.average_s.unwrap_or(f64::NAN)))
                    .collect();
                xs = pts.iter().map(|p| p.0).collect();
                series.push((format!("fault case {fc}"), pts.iter().map(|p| p.1).collect::<Vec<_>>()));
            }
            plot::lines_png_with(
                &dir.path(&format!("fig5_{kind}.png")),
                &format!("{kind} PFL: average stability time (x at the foot: unstable)"),
                "measurement latency (ms)",
                "stability time (s)",
                &xs,
                &series,
                &plot::PlotOptions { points: true, ..Default::default() },
            )?;
        }
    }
    if has("table4") {
        dir.write("table4.csv", &t4)?;
    }
    let summary = serde_json::json!({
        "base_scenario_digest": base.digest(),
        "runs": jobs.len(),
        "workers": workers,
        "wall_time_s": wall,
        "runs_per_s": jobs.len() as f64 / wall,
    });
    dir.write("summary.json", &(serde_json::to_string_pretty(&summary).map_err(|e| e.to_string())? + "\n"))?;
    let out = dir.commit()?;
    if has("fig5") {
        cosim::say!("Fig. 5: largest latency with a stable run (ms), per fault case:");
        for kind in ["centralized", "adaptive"] {
            let mut line = format!("  {kind:<12}");
            for fc in 1..=4 {
                let ok: Vec<f64> = jobs
                    .iter()
                    .zip(&results)
                    .filter(|(j, o)| j.family == "fig5" && j.fault_case == fc && j.variant == kind && o.stable)
                    .map(|(j, _)| j.latency_ms)
                    .collect();
                let first_bad = jobs
                    .iter()
                    .zip(&results)
                    .filter(|(j, o)| j.family == "fig5" && j.fault_case == fc && j.variant == kind && !o.stable)
                    .map(|(j, _)| j.latency_ms)
                    .fold(f64::INFINITY, f64::min);
                let _ = write!(
                    line,
                    "  case {fc}: {} (first unstable {})",
                    ok.iter().copied().filter(|&l| l < first_bad).fold(f64::NAN, f64::max),
                    if first_bad.is_finite() { format!("{first_bad}") } else { "none".into() }
                );
            }
            cosim::say!("{line}");
        }
    }
    if has("table4") {
        cosim::say!("Table IV: DiPFL average stability time (s); paper values in brackets");
        let paper = [
            [4.4152, 17.8172, 8.9204],
            [4.4215, 19.3828, 7.0097],
            [4.2876, 18.6713, 6.5167],
            [4.2575, 19.1858, 7.3502],
        ];
        cosim::say!("  fault  {:>18} {:>18} {:>18}", "A", "B", "C");
        for fc in 1..=4u32 {
            let mut line = format!("  {fc:<5}");
            for (k, sc) in ["A", "B", "C"].iter().enumerate() {
                let o = jobs
                    .iter()
                    .zip(&results)
                    .find(|(j, _)| j.family == "table4" && j.fault_case == fc && j.variant == *sc)
                    .unwrap()
                    .1;
                let v = o.average_s.map(|x| format!("{x:.3}")).unwrap_or_else(|| "unstable".into());
                let _ = write!(line, " {:>18}", format!("{v} [{:.2}]", paper[fc as usize - 1][k]));
            }
            cosim::say!("{line}");
        }
    }
    cosim::say!(
        "{} runs on {workers} threads in {wall:.1} s ({:.1} runs/s); results in {}",
        jobs.len(),
        jobs.len() as f64 / wall,
        out.display()
    );
    Ok(())
}
