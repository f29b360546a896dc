//! `cosim sweep`: families of in-process runs in parallel on all cores.
//! - fig5: centralized and adaptive PFL against measurement latency, for
//!   each Table II fault (the paper's Fig. 5);
//! - table4: DiPFL scenarios A, B, C for each Table II fault (Table IV).
//!
//! `--set KEY=VALUE` changes the base scenario; `--vary KEY=V1,V2,...` runs
//! the families once per value (every combination of several), each into
//! its own folder, with a combined table of the results.

use crate::error::CliError;
use crate::loading::{case_of, scenario_with_sets};
use crate::output::ResultsDir;
use crate::plot;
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

impl Family {
    fn name(self) -> &'static str {
        match self {
            Family::Fig5 => "fig5",
            Family::Table4 => "table4",
            Family::All => "all",
        }
    }
    fn of_name(s: &str) -> Option<Family> {
        [Family::Fig5, Family::Table4, Family::All].into_iter().find(|f| f.name() == s)
    }
}

/// The file a shard writes, and its format's name.
const SHARD_FILE: &str = "shard.json";
const SHARD_FORMAT: &str = "cosim-sweep-shard/1";

#[derive(Args, Debug)]
#[command(
    after_help = "Examples:\n  cosim sweep fig5 --latencies-ms 0:300:50 --t-end 10\n  cosim sweep table4 --t-end 10\n  cosim sweep all\n  cosim sweep fig5 --vary control.tau_s=0.1,0.2,0.4\n  cosim sweep table4 --vary control.gamma_per_s=0.5,5 --vary controls=none,ne39\n  cosim sweep table4 --set control.b_actuators=heads"
)]
#[command(args_conflicts_with_subcommands = true)]
pub struct SweepArgs {
    #[command(subcommand)]
    pub merge: Option<SweepCommand>,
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
    /// Simulated time of each run, s (default: the --base scenario's
    /// t_end_s, or 20 s for the built-in one).
    #[arg(long)]
    pub t_end: Option<f64>,
    /// Worker threads (default: all cores; at most 256).
    #[arg(long, value_parser = clap::value_parser!(u16).range(1..=256))]
    pub jobs: Option<u16>,
    /// Results directory.
    #[arg(long, default_value = "out/sweep")]
    pub out: PathBuf,
    /// Write into an --out directory that holds files this program did not
    /// write (they are left alone; only this program's own files are replaced).
    #[arg(long)]
    pub force: bool,
    /// Run only the I-th of N deterministic slices of the sweep (runs I,
    /// I + N, I + 2N, ... in the sweep's order, counting from 1) and write
    /// their outcomes to shard.json; `cosim sweep merge` joins the N folders.
    #[arg(long, value_name = "I/N")]
    pub shard: Option<String>,
}

#[derive(clap::Subcommand, Debug)]
pub enum SweepCommand {
    /// Join shard folders (written by `cosim sweep --shard I/N`) into the
    /// results the unsharded sweep writes.
    #[command(
        after_help = "Examples:\n  cosim sweep fig5 --shard 1/2 --out s1\n  cosim sweep fig5 --shard 2/2 --out s2\n  cosim sweep merge s1 s2 --out out/sweep"
    )]
    Merge(MergeArgs),
}

#[derive(Args, Debug)]
pub struct MergeArgs {
    /// The shard folders to join, each holding a shard.json.
    #[arg(value_name = "SHARD_DIR", required = true)]
    pub shard_dirs: Vec<PathBuf>,
    /// Results directory.
    #[arg(long, default_value = "out/sweep")]
    pub out: PathBuf,
    /// Write into an --out directory that holds files this program did not
    /// write (they are left alone; only this program's own files are replaced).
    #[arg(long)]
    pub force: bool,
}

/// What decides a sweep's list of runs besides its base scenarios.
#[derive(Debug, Clone, PartialEq)]
struct Spec {
    family: Family,
    latencies_ms: String,
    t_end: f64,
}

/// "I/N" with 1 <= I <= N <= the sweep limit.
fn parse_shard(s: &str) -> Result<(usize, usize), CliError> {
    let bad = || CliError::Run(format!("--shard {s}: use I/N with 1 <= I <= N (for example 3/8)"));
    let (i, n) = s.split_once('/').ok_or_else(bad)?;
    let (i, n): (usize, usize) = (i.trim().parse().map_err(|_| bad())?, n.trim().parse().map_err(|_| bad())?);
    if i == 0 || n == 0 || i > n {
        return Err(bad());
    }
    if n > cosim::limits::MAX_SWEEP_POINTS {
        return Err(CliError::Run(format!("--shard {s}: at most {} shards", cosim::limits::MAX_SWEEP_POINTS)));
    }
    Ok((i, n))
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
    /// The last generator's settling time (the other reading of Table
    /// IV's "stability time": when the system, not the average machine,
    /// is settled), stable runs only.
    last_s: Option<f64>,
}

fn parse_range(s: &str) -> Result<Vec<f64>, CliError> {
    let p: Vec<f64> = s
        .split(':')
        .map(|x| {
            x.trim().parse::<f64>().map_err(|_| CliError::Run(format!("--latencies-ms '{s}': '{x}' is not a number")))
        })
        .collect::<Result<_, _>>()?;
    if p.len() != 3 || !p.iter().all(|x| x.is_finite()) || p[2] <= 0.0 || p[1] < p[0] || p[0] < 0.0 {
        return Err(CliError::Run(format!(
            "--latencies-ms '{s}': use FROM:TO:STEP, finite numbers with 0 <= FROM <= TO and STEP > 0"
        )));
    }
    let n = ((p[1] - p[0]) / p[2] + 1e-9).floor();
    let max = cosim::limits::MAX_SWEEP_POINTS;
    if n + 1.0 > max as f64 {
        return Err(CliError::Run(format!(
            "--latencies-ms '{s}': {} latencies; at most {max} points per sweep",
            n + 1.0
        )));
    }
    // The points at the decimals the user wrote (0:1:0.007 gives 0.511, not
    // 0.5109999999999999: the sum's rounding would show in the CSV and could
    // move a delay across a tick boundary).
    let decimals = s.split(':').map(|x| x.trim().split_once('.').map_or(0, |(_, f)| f.len())).max().unwrap_or(0);
    let scale = 10f64.powi(decimals.min(15) as i32);
    Ok((0..=n as usize).map(|i| ((p[0] + i as f64 * p[2]) * scale).round() / scale).collect())
}

/// The --vary options as (key, values), checked.
fn parse_vary(vary: &[String]) -> Result<Vec<(String, Vec<String>)>, CliError> {
    let mut out: Vec<(String, Vec<String>)> = Vec::new();
    for v in vary {
        let (key, values) =
            v.split_once('=').ok_or_else(|| CliError::Run(format!("--vary '{v}': use KEY=V1,V2,...")))?;
        let key = key.trim().to_string();
        if key.is_empty() {
            return Err(CliError::Run(format!("--vary '{v}': no key")));
        }
        if out.iter().any(|(k, _)| *k == key) {
            return Err(CliError::Run(format!("--vary '{v}': {key} is varied twice")));
        }
        let values: Vec<String> = values.split(',').map(|x| x.trim().to_string()).collect();
        if values.iter().any(|x| x.is_empty()) {
            return Err(CliError::Run(format!("--vary '{v}': an empty value")));
        }
        if values.len() > cosim::limits::MAX_SWEEP_POINTS {
            return Err(CliError::Run(format!(
                "--vary '{v}': {} values; at most {}",
                values.len(),
                cosim::limits::MAX_SWEEP_POINTS
            )));
        }
        out.push((key, values));
    }
    Ok(out)
}

/// Every combination of the varied values, as --set options (one empty
/// combination without --vary).
fn combinations(vary: &[(String, Vec<String>)]) -> Result<Vec<Vec<(String, String)>>, CliError> {
    let mut combos: Vec<Vec<(String, String)>> = vec![vec![]];
    for (k, values) in vary {
        let n = combos.len().saturating_mul(values.len());
        if n > cosim::limits::MAX_SWEEP_POINTS {
            return Err(CliError::Run(format!(
                "--vary: {n} combinations; at most {}",
                cosim::limits::MAX_SWEEP_POINTS
            )));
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

fn jobs_of(args: &Spec, combo: usize, base: &Scenario) -> Result<Vec<Job>, CliError> {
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
        j.scenario.validate().map_err(|e| CliError::Run(format!("{}: {e}", j.scenario.name)))?;
    }
    Ok(jobs)
}

/// Everything a sweep runs, in its fixed order: the --vary combinations,
/// each one's base scenario, and every run.
struct Plan {
    spec: Spec,
    set: Vec<String>,
    vary: Vec<(String, Vec<String>)>,
    combos: Vec<Vec<(String, String)>>,
    /// The base scenario with --set (its digest is the summary's).
    base_digest: String,
    bases: Vec<Scenario>,
    jobs: Vec<Job>,
}

impl Plan {
    /// The runs of `bases` (one per combination), bounded by the sweep limit.
    fn new(
        spec: Spec,
        set: Vec<String>,
        vary: Vec<(String, Vec<String>)>,
        base_digest: String,
        bases: Vec<Scenario>,
    ) -> Result<Plan, CliError> {
        let combos = combinations(&vary)?;
        if combos.len() != bases.len() {
            return Err(CliError::Run(format!("{} combinations but {} base scenarios", combos.len(), bases.len())));
        }
        let mut jobs = Vec::new();
        for (i, b) in bases.iter().enumerate() {
            let more = jobs_of(&spec, i, b)?;
            if jobs.len() + more.len() > cosim::limits::MAX_SWEEP_POINTS {
                return Err(CliError::Run(format!(
                    "{} runs or more; at most {} per sweep",
                    jobs.len() + more.len(),
                    cosim::limits::MAX_SWEEP_POINTS
                )));
            }
            jobs.extend(more);
        }
        Ok(Plan { spec, set, vary, combos, base_digest, bases, jobs })
    }

    /// What a shard records so that a merge can rebuild this plan without
    /// the base file, and check that all its shards belong to one sweep.
    fn record(&self) -> Result<serde_json::Value, CliError> {
        let bases = self.bases.iter().map(|b| b.to_toml()).collect::<Result<Vec<_>, _>>()?;
        Ok(serde_json::json!({
            "family": self.spec.family.name(),
            "latencies_ms": self.spec.latencies_ms,
            // As text (Rust's shortest exact form): JSON number parsing
            // may lose the last bit, and the record's digest must hold.
            "t_end_s": format!("{:?}", self.spec.t_end),
            "set": self.set,
            "vary": self.vary.iter().map(|(k, v)| serde_json::json!({"key": k, "values": v})).collect::<Vec<_>>(),
            "base_scenario_digest": self.base_digest,
            "bases": bases,
            "runs": self.jobs.len(),
        }))
    }

    fn from_record(r: &serde_json::Value, file: &str) -> Result<Plan, CliError> {
        let bad = |what: &str| CliError::Run(format!("{file}: {what} missing or malformed"));
        let family = r["family"].as_str().and_then(Family::of_name).ok_or_else(|| bad("family"))?;
        let spec = Spec {
            family,
            latencies_ms: r["latencies_ms"].as_str().ok_or_else(|| bad("latencies_ms"))?.to_string(),
            t_end: r["t_end_s"].as_str().and_then(|t| t.parse().ok()).ok_or_else(|| bad("t_end_s"))?,
        };
        // A JSON array of strings.
        let strings = |v: &serde_json::Value, what: &str| {
            v.as_array()
                .ok_or_else(|| bad(what))?
                .iter()
                .map(|x| x.as_str().map(str::to_string).ok_or_else(|| bad(what)))
                .collect::<Result<Vec<_>, _>>()
        };
        let set = strings(&r["set"], "set")?;
        let mut vary = Vec::new();
        for v in r["vary"].as_array().ok_or_else(|| bad("vary"))? {
            let key = v["key"].as_str().ok_or_else(|| bad("vary"))?.to_string();
            vary.push((key, strings(&v["values"], "vary")?));
        }
        let bases = r["bases"]
            .as_array()
            .ok_or_else(|| bad("bases"))?
            .iter()
            .enumerate()
            .map(|(i, t)| {
                Ok::<_, CliError>(Scenario::from_toml(
                    t.as_str().ok_or_else(|| bad("bases"))?,
                    &format!("{file}, base scenario {}", i + 1),
                )?)
            })
            .collect::<Result<Vec<_>, _>>()?;
        let digest = r["base_scenario_digest"].as_str().ok_or_else(|| bad("base_scenario_digest"))?.to_string();
        let plan = Plan::new(spec, set, vary, digest, bases).map_err(|e| CliError::Run(format!("{file}: {e}")))?;
        if r["runs"].as_u64() != Some(plan.jobs.len() as u64) {
            return Err(CliError::Run(format!(
                "{file}: the recorded sweep has {} runs, its plan {}",
                r["runs"],
                plan.jobs.len()
            )));
        }
        Ok(plan)
    }
}

pub fn run(args: SweepArgs) -> Result<(), CliError> {
    if let Some(SweepCommand::Merge(m)) = &args.merge {
        return merge(m);
    }
    if let Some(t) = args.t_end
        && !(t.is_finite() && t > 0.0)
    {
        return Err(CliError::Run(format!("--t-end {t}: must be positive")));
    }
    let shard = args.shard.as_deref().map(parse_shard).transpose()?;
    let vary = parse_vary(&args.vary)?;
    let combos = combinations(&vary)?;
    let base = scenario_with_sets(args.base.as_ref(), &args.set)?;
    let mut bases = Vec::new();
    for c in &combos {
        let mut sets = args.set.clone();
        sets.extend(c.iter().map(|(k, v)| format!("{k}={v}")));
        let b = scenario_with_sets(args.base.as_ref(), &sets).map_err(|e| {
            if c.is_empty() { CliError::from(e) } else { CliError::Usage(format!("--vary {}: {e}", combo_label(c))) }
        })?;
        bases.push(b);
    }
    // A base scenario's own run length holds unless --t-end is given (its
    // settings, run length included, are then all in its file).
    let t_end = args.t_end.unwrap_or(if args.base.is_some() { base.t_end_s } else { 20.0 });
    let spec = Spec { family: args.family, latencies_ms: args.latencies_ms.clone(), t_end };
    let plan = Plan::new(spec, args.set.clone(), vary, base.digest(), bases)?;
    // Each distinct case is read once.
    let mut cases: Vec<plant_sim::Case> = Vec::new();
    let mut case_of_combo = Vec::new();
    let mut case_names: Vec<String> = Vec::new();
    for b in &plan.bases {
        let ci = match case_names.iter().position(|n| *n == b.case) {
            Some(ci) => ci,
            None => {
                cases.push(case_of(b)?);
                case_names.push(b.case.clone());
                cases.len() - 1
            }
        };
        case_of_combo.push(ci);
    }
    // The runs this invocation does: all, or one shard's slice.
    let mine: Vec<usize> = match shard {
        None => (0..plan.jobs.len()).collect(),
        Some((i, n)) => (i - 1..plan.jobs.len()).step_by(n).collect(),
    };
    let jobs = &plan.jobs;
    let dir = ResultsDir::create(&args.out, args.force)?;
    let workers = args
        .jobs
        .map(usize::from)
        .unwrap_or_else(|| std::thread::available_parallelism().map(|n| n.get()).unwrap_or(1))
        .max(1);
    let started = Instant::now();
    let next = AtomicUsize::new(0);
    let done = AtomicUsize::new(0);
    let results: Mutex<Vec<Option<Result<Outcome, CliError>>>> = Mutex::new((0..mine.len()).map(|_| None).collect());
    std::thread::scope(|scope| {
        for _ in 0..workers {
            scope.spawn(|| {
                loop {
                    let k = next.fetch_add(1, Ordering::Relaxed);
                    if k >= mine.len() || cosim::multi::stop_requested() {
                        break;
                    }
                    let i = mine[k];
                    let s = &jobs[i].scenario;
                    let case = &cases[case_of_combo[jobs[i].combo]];
                    let out = run_in_process(s, case).map(|r| {
                        let st = stability(&r, &r.h_s, s.stability.criteria());
                        Outcome {
                            stable: st.stable,
                            average_s: st.average_s,
                            synchronized: st.synchronized,
                            average_sync_s: st.average_sync_s,
                            last_s: st.last_settled().map(|(_, t)| t).filter(|_| st.stable),
                        }
                    });
                    results.lock().unwrap()[k] = Some(out.map_err(|e| CliError::Run(format!("{}: {e}", s.name))));
                    let d = done.fetch_add(1, Ordering::Relaxed) + 1;
                    let width = 30;
                    let filled = d * width / mine.len();
                    if std::io::IsTerminal::is_terminal(&std::io::stderr()) && !cosim::ui::quiet() {
                        eprint!("\r[{}{}] {d}/{} runs", "#".repeat(filled), " ".repeat(width - filled), mine.len());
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
        return Err(CliError::Run(format!(
            "stopped after {} of {} runs; a sweep writes its tables whole, so nothing was written to {}",
            done.load(Ordering::Relaxed),
            mine.len(),
            args.out.display()
        )));
    }
    let results: Vec<Outcome> = results
        .into_inner()
        .map_err(|_| CliError::Run("a sweep worker failed".into()))?
        .into_iter()
        .map(|r| r.unwrap_or_else(|| Err(CliError::Run("a run did not start".into()))))
        .collect::<Result<_, _>>()?;
    if let Some((i, n)) = shard {
        let rows: Vec<serde_json::Value> = mine
            .iter()
            .zip(&results)
            .map(|(&k, o)| {
                serde_json::json!({
                    "run": k,
                    "name": plan.jobs[k].scenario.name,
                    // Times as text (Rust's shortest exact form), so that
                    // the merge reads back the very same numbers.
                    "stable": o.stable,
                    "average_s": o.average_s.map(|x| format!("{x:?}")),
                    "synchronized": o.synchronized,
                    "average_sync_s": o.average_sync_s.map(|x| format!("{x:?}")),
                    "last_s": o.last_s.map(|x| format!("{x:?}")),
                })
            })
            .collect();
        let record = plan.record()?;
        let shard_json = serde_json::json!({
            "format": SHARD_FORMAT,
            "shard": i,
            "of": n,
            "sweep": record,
            "sweep_digest": cosim::provenance::digest_text(&record.to_string()),
            "outcomes": rows,
            "workers": workers,
            "wall_time_s": wall,
            "provenance": cosim::provenance::provenance(None),
        });
        dir.write(SHARD_FILE, &(serde_json::to_string_pretty(&shard_json)? + "\n"))?;
        let out = dir.commit()?;
        cosim::say!(
            "shard {i}/{n}: {} of {} runs on {workers} threads in {wall:.1} s; merge the {n} folders with `cosim sweep merge`; this one is {}",
            mine.len(),
            plan.jobs.len(),
            out.display()
        );
        return Ok(());
    }
    write_results(dir, &plan, &results, workers, wall, None)
}

/// `cosim sweep merge DIR...`: the shards' outcomes, checked to come from
/// one sweep and to cover it exactly once, written as the unsharded sweep
/// writes them.
fn merge(args: &MergeArgs) -> Result<(), CliError> {
    let mut plan: Option<(Plan, String, usize)> = None;
    let mut seen: Vec<Option<PathBuf>> = Vec::new();
    let mut outcomes: Vec<Option<Outcome>> = Vec::new();
    let (mut wall, mut workers) = (0.0_f64, 0_usize);
    let mut builds: Vec<String> = Vec::new();
    for d in &args.shard_dirs {
        let file = d.join(SHARD_FILE);
        let name = file.display().to_string();
        // A regular file of bounded size, checked before it is read (a
        // link to a device would be read until memory runs out).
        let meta =
            std::fs::metadata(&file).map_err(|e| CliError::Run(format!("{name}: {e} (is this a shard folder?)")))?;
        if !meta.is_file() {
            return Err(CliError::Run(format!("{name}: not a regular file, not a shard file")));
        }
        if meta.len() > 256 << 20 {
            return Err(CliError::Run(format!("{name}: larger than 256 MiB, not a shard file")));
        }
        let text = std::fs::read_to_string(&file)
            .map_err(|e| CliError::Run(format!("{name}: {e} (is this a shard folder?)")))?;
        let v: serde_json::Value = serde_json::from_str(&text).map_err(|e| CliError::Run(format!("{name}: {e}")))?;
        if v["format"] != SHARD_FORMAT {
            return Err(CliError::Run(format!("{name}: not a shard file of this program (format {})", v["format"])));
        }
        let digest = v["sweep_digest"]
            .as_str()
            .ok_or_else(|| CliError::Run(format!("{name}: sweep_digest missing")))?
            .to_string();
        let (i, n) = match (v["shard"].as_u64(), v["of"].as_u64()) {
            (Some(i), Some(n)) if i >= 1 && i <= n && n as usize <= cosim::limits::MAX_SWEEP_POINTS => {
                (i as usize, n as usize)
            }
            _ => {
                return Err(CliError::Run(format!(
                    "{name}: shard {} of {} is not a shard number",
                    v["shard"], v["of"]
                )));
            }
        };
        match &plan {
            None => {
                if cosim::provenance::digest_text(&v["sweep"].to_string()) != digest {
                    return Err(CliError::Run(format!("{name}: its sweep record does not match its digest (edited?)")));
                }
                let p = Plan::from_record(&v["sweep"], &name)?;
                outcomes = (0..p.jobs.len()).map(|_| None).collect();
                seen = vec![None; n];
                plan = Some((p, digest, n));
            }
            Some((_, d0, n0)) => {
                if digest != *d0 {
                    return Err(CliError::Run(format!(
                        "{name}: a shard of another sweep (its digest {digest}, the first folder's {d0})"
                    )));
                }
                if n != *n0 {
                    return Err(CliError::Run(format!(
                        "{name}: shard {i} of {n}, the first folder's shards are of {n0}"
                    )));
                }
            }
        }
        if let Some(prev) = &seen[i - 1] {
            return Err(CliError::Run(format!("{name}: shard {i}/{n} given twice (also in {})", prev.display())));
        }
        seen[i - 1] = Some(d.clone());
        let p = &plan.as_ref().expect("set above").0;
        let rows = v["outcomes"].as_array().ok_or_else(|| CliError::Run(format!("{name}: outcomes missing")))?;
        let expected = (i - 1..p.jobs.len()).step_by(n).count();
        if rows.len() != expected {
            return Err(CliError::Run(format!(
                "{name}: {} outcomes, shard {i}/{n} of {} runs has {expected}",
                rows.len(),
                p.jobs.len()
            )));
        }
        for r in rows {
            let k = r["run"].as_u64().map(|k| k as usize).filter(|&k| k < p.jobs.len() && k % n == i - 1);
            let k =
                k.ok_or_else(|| CliError::Run(format!("{name}: run {} is not one of shard {i}/{n}'s", r["run"])))?;
            if r["name"] != p.jobs[k].scenario.name.as_str() {
                return Err(CliError::Run(format!(
                    "{name}: run {k} is {}, the sweep's run {k} is {}",
                    r["name"], p.jobs[k].scenario.name
                )));
            }
            let num = |key: &str| -> Result<Option<f64>, CliError> {
                match &r[key] {
                    serde_json::Value::Null => Ok(None),
                    x => x
                        .as_str()
                        .and_then(|t| t.parse::<f64>().ok())
                        .filter(|v| v.is_finite() && *v >= 0.0)
                        .map(Some)
                        .ok_or_else(|| {
                            CliError::Run(format!(
                                "{name}: run {k}: {key} = {x} is not a time (a number of seconds, 0 or more)"
                            ))
                        }),
                }
            };
            let flag =
                |key: &str| r[key].as_bool().ok_or_else(|| CliError::Run(format!("{name}: run {k}: {key} missing")));
            if outcomes[k].is_some() {
                return Err(CliError::Run(format!("{name}: run {k} given twice")));
            }
            outcomes[k] = Some(Outcome {
                stable: flag("stable")?,
                average_s: num("average_s")?,
                synchronized: flag("synchronized")?,
                average_sync_s: num("average_sync_s")?,
                last_s: num("last_s")?,
            });
        }
        let build = v["provenance"]["git_commit"].as_str().unwrap_or("unknown").to_string();
        if !builds.contains(&build) {
            builds.push(build);
        }
        wall += v["wall_time_s"].as_f64().unwrap_or(0.0);
        workers = workers.max(v["workers"].as_u64().unwrap_or(0) as usize);
    }
    let (plan, _, n) = plan.expect("at least one folder");
    let missing: Vec<String> =
        seen.iter().enumerate().filter(|(_, s)| s.is_none()).map(|(i, _)| format!("{}/{n}", i + 1)).collect();
    if !missing.is_empty() {
        return Err(CliError::Run(format!(
            "shards missing: {} (give every one of the {n} folders)",
            missing.join(", ")
        )));
    }
    let results: Vec<Outcome> = outcomes.into_iter().map(|o| o.expect("every shard's runs are present")).collect();
    if builds.len() > 1 {
        // Not refused (a cluster may have rebuilt), but said: the shards'
        // numbers come from different builds of the simulator.
        eprintln!("warning: the shards were run by different builds of cosim (commits {})", builds.join(", "));
    }
    let dir = ResultsDir::create(&args.out, args.force)?;
    write_results(dir, &plan, &results, workers, wall, Some((n, builds)))
}

/// The tables, plots and summary of a whole sweep (run here, or merged
/// from `shards` shards, whose wall times are summed).
fn write_results(
    dir: ResultsDir,
    plan: &Plan,
    results: &[Outcome],
    workers: usize,
    wall: f64,
    shards: Option<(usize, Vec<String>)>,
) -> Result<(), CliError> {
    let (jobs, vary, combos, bases) = (&plan.jobs, &plan.vary, &plan.combos, &plan.bases);
    let has = |f: &str| jobs.iter().any(|j| j.family == f);
    let mut vary_fig5 = String::new();
    let mut vary_t4 = String::new();
    if !vary.is_empty() {
        let keys: String = vary.iter().map(|(k, _)| format!("{k},")).collect();
        vary_fig5 = format!("{keys}fault_case,controller,largest_stable_latency_ms,first_unstable_latency_ms\n");
        vary_t4 = format!(
            "{keys}fault_case,scenario,stable,average_stability_time_s,synchronized,average_sync_time_s,last_stability_time_s\n"
        );
    }
    for (ci, c) in combos.iter().enumerate() {
        let sub = if vary.is_empty() { String::new() } else { combo_label(c) };
        if !sub.is_empty() {
            std::fs::create_dir(dir.path(&sub))
                .map_err(|e| CliError::Run(format!("cannot create {}: {e}", dir.path(&sub).display())))?;
            dir.write(&format!("{sub}/scenario.toml"), &bases[ci].to_toml()?)?;
            cosim::say!("{sub}:");
        }
        let picked: Vec<(&Job, &Outcome)> = jobs.iter().zip(results).filter(|(j, _)| j.combo == ci).collect();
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
        plot_vary_fig5(&dir, vary, combos, jobs, results)?;
    }
    let mut summary = serde_json::json!({
        "base_scenario_digest": plan.base_digest,
        "set": plan.set,
        "vary": vary.iter().map(|(k, v)| serde_json::json!({"key": k, "values": v})).collect::<Vec<_>>(),
        "combinations": combos.iter().zip(bases.iter()).map(|(c, b)| serde_json::json!({
            "folder": if vary.is_empty() { String::new() } else { combo_label(c) },
            "scenario_digest": b.digest(),
        })).collect::<Vec<_>>(),
        "runs": jobs.len(),
        "workers": workers,
        "wall_time_s": wall,
        "runs_per_s": jobs.len() as f64 / wall,
    });
    if let Some((n, builds)) = shards {
        // Merged: the workers are the most any shard had, the wall time
        // the sum of the shards' (their compute, not the elapsed time).
        summary["merged_from_shards"] = serde_json::json!(n);
        summary["shard_builds"] = serde_json::json!(builds);
    }
    dir.write("summary.json", &(serde_json::to_string_pretty(&summary)? + "\n"))?;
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
fn write_tables(dir: &ResultsDir, sub: &str, picked: &[(&Job, &Outcome)]) -> Result<Tables, CliError> {
    let at = |name: &str| if sub.is_empty() { name.to_string() } else { format!("{sub}/{name}") };
    let mut fig5 = String::from("fault_case,controller,latency_ms,stable,stability_time_s,synchronized,sync_time_s\n");
    let mut t4 = String::from(
        "fault_case,scenario,stable,average_stability_time_s,synchronized,average_sync_time_s,last_stability_time_s\n",
    );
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
                "{},{},{},{},{},{},{}",
                j.fault_case,
                j.variant,
                o.stable,
                opt_num(o.average_s),
                o.synchronized,
                opt_num(o.average_sync_s),
                opt_num(o.last_s)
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
                &format!("{kind} PFL: average stability time (x in the bottom band: unstable)"),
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
                    .ok_or(CliError::Run("a Table IV run is missing".into()))?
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
) -> Result<(), CliError> {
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
        &format!("Fig. 5: first unstable latency against {key} (x in the bottom band: none in the sweep)"),
        key,
        "first unstable latency (ms)",
        &xs,
        &series,
        &plot::PlotOptions { points: true, missing_means: Some("none in the sweep".into()), ..Default::default() },
    )
}

#[cfg(test)]
mod tests {
    use super::parse_range;

    /// The points print as the user would write them (no 0.5109999999999999).
    #[test]
    fn range_points_at_the_given_decimals() {
        let v = parse_range("0:1:0.007").unwrap();
        assert_eq!(v.len(), 143);
        assert_eq!(v[73], 0.511);
        assert!(v.iter().all(|x| format!("{x}").len() <= 5), "{v:?}");
        assert_eq!(parse_range("10:50:10").unwrap(), [10.0, 20.0, 30.0, 40.0, 50.0]);
    }
}
