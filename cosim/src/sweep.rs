//! `cosim sweep`: families of in-process runs in parallel on all cores.
//! - fig5: centralized and adaptive PFL against measurement latency, for
//!   each Table II fault (the paper's Fig. 5);
//! - table4: DiPFL scenarios A, B, C for each Table II fault (Table IV).
//!
//! `--set KEY=VALUE` changes the base scenario; `--vary KEY=V1,V2,...` runs
//! the families once per value (every combination of several), each into
//! its own folder, with a combined table of the results.

use crate::output::ResultsDir;
use crate::plot;
use crate::run::{case_of, scenario_with_sets};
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
    after_help = "Examples:\n  cosim sweep fig5 --latencies-ms 0:300:50 --t-end 10\n  cosim sweep table4 --t-end 10\n  cosim sweep all\n  cosim sweep fig5 --vary control.tau_s=0.1,0.2,0.4\n  cosim sweep table4 --vary control.gamma_per_s=0.5,5 --vary controls=none,ne39\n  cosim sweep table4 --set control.b_actuators=heads"
)]
pub struct SweepArgs {
    /// Which family of scenarios.
    #[arg(value_enum, default_value = "all")]
    pub family: Family,
    /// Base scenario the families vary (default: the built-in one).
    #[arg(long)]
    pub base: Option<PathBuf>,
    /// Change a key of the base scenario (repeatable), as `cosim run --set`:
    /// dotted keys such as control.tau_s=0.4.
    #[arg(long = "set", value_name = "KEY=VALUE")]
    pub set: Vec<String>,
    /// Run the families once per value of a key (repeatable: every
    /// combination), e.g. control.tau_s=0.1,0.2,0.4 (values are split at
    /// commas). Each combination's tables go into a folder named after it;
    /// vary_fig5.csv and vary_table4.csv hold them all.
    #[arg(long = "vary", value_name = "KEY=V1,V2,...")]
    pub vary: Vec<String>,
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
    /// Which combination of the --vary values (0 without --vary).
    combo: usize,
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

/// The --vary options as (key, values), checked.
fn parse_vary(vary: &[String]) -> Result<Vec<(String, Vec<String>)>, String> {
    let mut out: Vec<(String, Vec<String>)> = Vec::new();
    for v in vary {
        let (key, values) = v.split_once('=').ok_or_else(|| format!("--vary '{v}': use KEY=V1,V2,..."))?;
        let key = key.trim().to_string();
        if key.is_empty() {
            return Err(format!("--vary '{v}': no key"));
        }
        if out.iter().any(|(k, _)| *k == key) {
            return Err(format!("--vary '{v}': {key} is varied twice"));
        }
        let values: Vec<String> = values.split(',').map(|x| x.trim().to_string()).collect();
        if values.iter().any(|x| x.is_empty()) {
            return Err(format!("--vary '{v}': an empty value"));
        }
        if values.len() > cosim::limits::MAX_SWEEP_POINTS {
            return Err(format!("--vary '{v}': {} values; at most {}", values.len(), cosim::limits::MAX_SWEEP_POINTS));
        }
        out.push((key, values));
    }
    Ok(out)
}

/// Every combination of the varied values, as --set options (one empty
/// combination without --vary).
fn combinations(vary: &[(String, Vec<String>)]) -> Result<Vec<Vec<(String, String)>>, String> {
    let mut combos: Vec<Vec<(String, String)>> = vec![vec![]];
    for (k, values) in vary {
        let n = combos.len().saturating_mul(values.len());
        if n > cosim::limits::MAX_SWEEP_POINTS {
            return Err(format!("--vary: {n} combinations; at most {}", cosim::limits::MAX_SWEEP_POINTS));
        }
        combos = combos
            .iter()
            .flat_map(|c| {
                values.iter().map(move |v| {
                    let mut c = c.clone();
                    c.push((k.clone(), v.clone()));
                    c
                })
            })
            .collect();
    }
    Ok(combos)
}

/// A combination's folder name: KEY=VALUE,KEY=VALUE (no path separators).
fn combo_label(c: &[(String, String)]) -> String {
    c.iter().map(|(k, v)| format!("{k}={v}").replace(['/', '\\'], "_")).collect::<Vec<_>>().join(",")
}

fn jobs_of(args: &SweepArgs, combo: usize, base: &Scenario) -> Result<Vec<Job>, String> {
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
                    jobs.push(Job {
                        combo,
                        family: "fig5",
                        fault_case: fc,
                        variant: kind.into(),
                        latency_ms: l,
                        scenario: s,
                    });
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
                jobs.push(Job {
                    combo,
                    family: "table4",
                    fault_case: fc,
                    variant: sc.into(),
                    latency_ms: l,
                    scenario: s,
                });
            }
        }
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
    let vary = parse_vary(&args.vary)?;
    let combos = combinations(&vary)?;
    let base = scenario_with_sets(args.base.as_ref(), &args.set)?;
    let mut jobs = Vec::new();
    let mut bases = Vec::new();
    let mut cases: Vec<plant_sim::Case> = Vec::new();
    let mut case_of_combo = Vec::new();
    let mut case_names: Vec<String> = Vec::new();
    for (i, c) in combos.iter().enumerate() {
        let mut sets = args.set.clone();
        sets.extend(c.iter().map(|(k, v)| format!("{k}={v}")));
        let b = scenario_with_sets(args.base.as_ref(), &sets)
            .map_err(|e| if c.is_empty() { e } else { format!("--vary {}: {e}", combo_label(c)) })?;
        // Each distinct case is read once.
        let ci = match case_names.iter().position(|n| *n == b.case) {
            Some(ci) => ci,
            None => {
                cases.push(case_of(&b)?);
                case_names.push(b.case.clone());
                cases.len() - 1
            }
        };
        case_of_combo.push(ci);
        let more = jobs_of(&args, i, &b)?;
        if jobs.len() + more.len() > cosim::limits::MAX_SWEEP_POINTS {
            return Err(format!(
                "{} runs or more; at most {} per sweep",
                jobs.len() + more.len(),
                cosim::limits::MAX_SWEEP_POINTS
            ));
        }
        jobs.extend(more);
        bases.push(b);
    }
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
                    let case = &cases[case_of_combo[jobs[i].combo]];
                    let out = run_in_process(s, case).map(|r| {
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

    let has = |f: &str| jobs.iter().any(|j| j.family == f);
    let mut vary_fig5 = String::new();
    let mut vary_t4 = String::new();
    if !vary.is_empty() {
        let keys: String = vary.iter().map(|(k, _)| format!("{k},")).collect();
        vary_fig5 = format!("{keys}fault_case,controller,largest_stable_latency_ms,first_unstable_latency_ms\n");
        vary_t4 =
            format!("{keys}fault_case,scenario,stable,average_stability_time_s,synchronized,average_sync_time_s\n");
    }
    for (ci, c) in combos.iter().enumerate() {
        let sub = if vary.is_empty() { String::new() } else { combo_label(c) };
        if !sub.is_empty() {
            std::fs::create_dir(dir.path(&sub))
                .map_err(|e| format!("cannot create {}: {e}", dir.path(&sub).display()))?;
            dir.write(&format!("{sub}/scenario.toml"), &bases[ci].to_toml()?)?;
            cosim::say!("{sub}:");
        }
        let picked: Vec<(&Job, &Outcome)> = jobs.iter().zip(&results).filter(|(j, _)| j.combo == ci).collect();
        let tables = write_tables(&dir, &sub, &picked)?;
        let values: String = c.iter().map(|(_, v)| format!("{v},")).collect();
        for (fc, kind, ok, bad) in &tables.fig5_limits {
            let _ = writeln!(vary_fig5, "{values}{fc},{kind},{},{}", opt_num(*ok), opt_num(*bad));
        }
        for line in &tables.table4_rows {
            let _ = writeln!(vary_t4, "{values}{line}");
        }
    }
    if !vary.is_empty() {
        if has("fig5") {
            dir.write("vary_fig5.csv", &vary_fig5)?;
        }
        if has("table4") {
            dir.write("vary_table4.csv", &vary_t4)?;
        }
        plot_vary_fig5(&dir, &vary, &combos, &jobs, &results)?;
    }
    let summary = serde_json::json!({
        "base_scenario_digest": base.digest(),
        "set": args.set,
        "vary": vary.iter().map(|(k, v)| serde_json::json!({"key": k, "values": v})).collect::<Vec<_>>(),
        "combinations": combos.iter().zip(&bases).map(|(c, b)| serde_json::json!({
            "folder": if vary.is_empty() { String::new() } else { combo_label(c) },
            "scenario_digest": b.digest(),
        })).collect::<Vec<_>>(),
        "runs": jobs.len(),
        "workers": workers,
        "wall_time_s": wall,
        "runs_per_s": jobs.len() as f64 / wall,
    });
    dir.write("summary.json", &(serde_json::to_string_pretty(&summary).map_err(|e| e.to_string())? + "\n"))?;
    let out = dir.commit()?;
    cosim::say!(
        "{} runs on {workers} threads in {wall:.1} s ({:.1} runs/s); results in {}",
        jobs.len(),
        jobs.len() as f64 / wall,
        out.display()
    );
    Ok(())
}

fn opt_num(v: Option<f64>) -> String {
    v.map(|x| format!("{x}")).unwrap_or_default()
}

/// What one combination's tables say, for the combined tables.
struct Tables {
    /// (fault case, controller, largest stable latency before the first
    /// failure, first unstable latency), ms.
    fig5_limits: Vec<(u32, &'static str, Option<f64>, Option<f64>)>,
    /// table4.csv's rows without its header.
    table4_rows: Vec<String>,
}

/// Fig. 5's limits for one fault and controller: the largest stable
/// latency before the first unstable one, and that first unstable one.
fn fig5_limit(picked: &[(&Job, &Outcome)], fc: u32, kind: &str) -> (Option<f64>, Option<f64>) {
    let pts = || picked.iter().filter(|(j, _)| j.family == "fig5" && j.fault_case == fc && j.variant == kind);
    let first_bad = pts().filter(|(_, o)| !o.stable).map(|(j, _)| j.latency_ms).fold(f64::INFINITY, f64::min);
    let ok =
        pts().filter(|(j, o)| o.stable && j.latency_ms < first_bad).map(|(j, _)| j.latency_ms).fold(f64::NAN, f64::max);
    (ok.is_finite().then_some(ok), first_bad.is_finite().then_some(first_bad))
}

/// One combination's fig5.csv, its plots and table4.csv, into `sub` of
/// the results (the top level without --vary), and the console report.
fn write_tables(dir: &ResultsDir, sub: &str, picked: &[(&Job, &Outcome)]) -> Result<Tables, String> {
    let at = |name: &str| if sub.is_empty() { name.to_string() } else { format!("{sub}/{name}") };
    let mut fig5 = String::from("fault_case,controller,latency_ms,stable,stability_time_s,synchronized,sync_time_s\n");
    let mut t4 = String::from("fault_case,scenario,stable,average_stability_time_s,synchronized,average_sync_time_s\n");
    let mut table4_rows = Vec::new();
    for (j, o) in picked {
        if j.family == "fig5" {
            let _ = writeln!(
                fig5,
                "{},{},{},{},{},{},{}",
                j.fault_case,
                j.variant,
                j.latency_ms,
                o.stable,
                opt_num(o.average_s),
                o.synchronized,
                opt_num(o.average_sync_s)
            );
        } else {
            let row = format!(
                "{},{},{},{},{},{}",
                j.fault_case,
                j.variant,
                o.stable,
                opt_num(o.average_s),
                o.synchronized,
                opt_num(o.average_sync_s)
            );
            let _ = writeln!(t4, "{row}");
            table4_rows.push(row);
        }
    }
    let has = |f: &str| picked.iter().any(|(j, _)| j.family == f);
    let mut fig5_limits = Vec::new();
    if has("fig5") {
        dir.write(&at("fig5.csv"), &fig5)?;
        for kind in ["centralized", "adaptive"] {
            let mut series = Vec::new();
            let mut xs = Vec::new();
            for fc in 1..=4 {
                let pts: Vec<(f64, f64)> = picked
                    .iter()
                    .filter(|(j, _)| j.family == "fig5" && j.fault_case == fc && j.variant == kind)
                    .map(|(j, o)| (j.latency_ms, o.average_s.unwrap_or(f64::NAN)))
                    .collect();
                xs = pts.iter().map(|p| p.0).collect();
                series.push((format!("fault case {fc}"), pts.iter().map(|p| p.1).collect::<Vec<_>>()));
            }
            plot::lines_png_with(
                &dir.path(&at(&format!("fig5_{kind}.png"))),
                &format!("{kind} PFL: average stability time (x at the foot: unstable)"),
                "measurement latency (ms)",
                "stability time (s)",
                &xs,
                &series,
                &plot::PlotOptions { points: true, ..Default::default() },
            )?;
        }
        cosim::say!("Fig. 5: largest latency with a stable run (ms), per fault case:");
        for kind in ["centralized", "adaptive"] {
            let mut line = format!("  {kind:<12}");
            for fc in 1..=4 {
                let (ok, bad) = fig5_limit(picked, fc, kind);
                fig5_limits.push((fc, kind, ok, bad));
                let _ = write!(
                    line,
                    "  case {fc}: {} (first unstable {})",
                    ok.unwrap_or(f64::NAN),
                    bad.map(|b| format!("{b}")).unwrap_or_else(|| "none".into())
                );
            }
            cosim::say!("{line}");
        }
    }
    if has("table4") {
        dir.write(&at("table4.csv"), &t4)?;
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
                let o = picked
                    .iter()
                    .find(|(j, _)| j.family == "table4" && j.fault_case == fc && j.variant == *sc)
                    .ok_or("a Table IV run is missing")?
                    .1;
                let v = o.average_s.map(|x| format!("{x:.3}")).unwrap_or_else(|| "unstable".into());
                let _ = write!(line, " {:>18}", format!("{v} [{:.2}]", paper[fc as usize - 1][k]));
            }
            cosim::say!("{line}");
        }
    }
    Ok(Tables { fig5_limits, table4_rows })
}

/// With one numeric --vary key: Fig. 5's first unstable latency of each
/// controller and fault against the key's value (fig5_vs_KEY.png).
fn plot_vary_fig5(
    dir: &ResultsDir,
    vary: &[(String, Vec<String>)],
    combos: &[Vec<(String, String)>],
    jobs: &[Job],
    results: &[Outcome],
) -> Result<(), String> {
    let [(key, values)] = vary else { return Ok(()) };
    let Ok(xs) = values.iter().map(|v| v.parse::<f64>()).collect::<Result<Vec<f64>, _>>() else { return Ok(()) };
    if !jobs.iter().any(|j| j.family == "fig5") {
        return Ok(());
    }
    let mut series = Vec::new();
    for kind in ["centralized", "adaptive"] {
        for fc in 1..=4 {
            let ys = (0..combos.len())
                .map(|ci| {
                    let picked: Vec<(&Job, &Outcome)> =
                        jobs.iter().zip(results).filter(|(j, _)| j.combo == ci).collect();
                    fig5_limit(&picked, fc, kind).1.unwrap_or(f64::NAN)
                })
                .collect();
            series.push((format!("{kind}, fault case {fc}"), ys));
        }
    }
    plot::lines_png_with(
        &dir.path(&format!("fig5_vs_{}.png", key.replace(['/', '\\'], "_"))),
        &format!("Fig. 5: first unstable latency against {key} (x at the foot: none in the sweep)"),
        key,
        "first unstable latency (ms)",
        &xs,
        &series,
        &plot::PlotOptions { points: true, ..Default::default() },
    )
}
