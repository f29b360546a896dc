//! `cosim run --in-process [SCENARIO.toml]`: one closed-loop run, results
//! to a directory (trajectory.csv, links.csv, summary.json, omega.png).

use crate::cases::load_case;
use crate::output::ResultsDir;
use crate::plot;
use clap::Args;
use cosim::results::links_csv;
use cosim::runner::{RunResult, run_in_process, stability};
use cosim::scenario::Scenario;
use std::io::Write as _;
use std::path::PathBuf;
use std::time::Instant;

#[derive(Args, Debug)]
#[command(
    after_help = "Examples:\n  cosim run\n  cosim run my.toml --out out/mine\n  cosim run --in-process --set links.delay_ms=50 --set control.kind=decentralized\n  cosim run my.toml --realtime=2 --run-id demo\n  cosim run --print-default > my.toml"
)]
pub struct RunArgs {
    /// Scenario file (TOML); without one, the built-in default scenario
    /// (NE-39, fault case 1, adaptive PFL, fibre links).
    pub scenario: Option<PathBuf>,
    /// Run plant, emulator and controllers in this process (default: one
    /// process each, in lockstep over iceoryx2 shared memory).
    #[arg(long)]
    pub in_process: bool,
    /// Pace each tick to the wall clock (hardware-in-the-loop style), at
    /// real time or at the factor given as --realtime=FACTOR (2 = twice as
    /// fast). Inputs that miss their tick's deadline are applied late and
    /// counted.
    #[arg(long, num_args = 0..=1, require_equals = true, default_missing_value = "1.0", conflicts_with = "in_process")]
    pub realtime: Option<f64>,
    /// Override the scenario's t_end_s, s.
    #[arg(long)]
    pub t_end: Option<f64>,
    /// Override the scenario's seed (the channel emulator's random streams).
    #[arg(long)]
    pub seed: Option<u64>,
    /// Override any scenario key, KEY=VALUE with KEY as in the file
    /// (links.delay_ms=20, control.kind=decentralized; repeatable). The
    /// resolved scenario is kept in the results as scenario.toml.
    #[arg(long = "set", value_name = "KEY=VALUE")]
    pub set: Vec<String>,
    /// A study event, T:KIND:ARGS, added to the scenario's [[event]] list
    /// (repeatable; kinds as `cosim simulate --event`: fault, clear, trip, trip-gen,
    /// close, load, shunt). Kept in the resolved scenario.toml.
    #[arg(long = "event", value_name = "T:KIND:ARGS")]
    pub events: Vec<String>,
    /// Multi-process runs: do not start the controller of this area (1-based);
    /// wait for an external one instead (docs/protocol.md; repeatable).
    #[arg(long = "external-controller")]
    pub external_controllers: Vec<usize>,
    /// Start this command as the external controller of the
    /// --external-controller given at the same position, with {run},
    /// {area} and {scenario} (the resolved scenario file) replaced; it is
    /// supervised like the others (its death or hang stops the run, named).
    #[arg(long = "external-command")]
    pub external_commands: Vec<String>,
    /// Multi-process runs: how the participants reach each other: ipc
    /// (iceoryx2 shared memory, the default) or zenoh (every participant a
    /// local process talking over zenoh on loopback TCP, as a mesh of
    /// peers with no router; docs/network.md).
    #[arg(long, value_enum, default_value_t = crate::participant::Transport::Ipc, conflicts_with = "in_process")]
    pub transport: crate::participant::Transport,
    /// Leave area AREA's controller to a participant on another host that
    /// joins over zenoh at ENDPOINT (tcp/HOST:PORT, where this command's
    /// router listens); the rest stays on shared memory (repeatable).
    #[arg(long = "remote", value_name = "AREA=ENDPOINT", value_parser = parse_remote, conflicts_with = "in_process")]
    pub remote: Vec<(usize, String)>,
    /// Multi-process runs: the run id (letters and digits), for `cosim inject`.
    #[arg(long)]
    pub run_id: Option<String>,
    /// Multi-process runs: give up when a participant is silent this long, ms
    /// (once the run has started; joining has its own window).
    #[arg(long, default_value_t = 2000)]
    pub timeout_ms: u64,
    /// Multi-process runs: the join window, s: how long the run waits for
    /// every participant to connect (external controllers started before or
    /// after the run, by hand or by --external-command, remote ones over
    /// zenoh) before it names the one that never joined.
    #[arg(long, default_value_t = cosim::multi::JOIN_TIMEOUT_S)]
    pub join_timeout_s: f64,
    #[command(flatten)]
    pub tuning: crate::participant::TuningArgs,
    /// Write every Nth tick to trajectory.csv (the last tick always).
    #[arg(long, default_value_t = 1, value_parser = clap::value_parser!(u64).range(1..=1_000_000))]
    pub record_every: u64,
    /// Significant digits in trajectory.csv (default: exact shortest text).
    #[arg(long, value_parser = clap::value_parser!(u32).range(1..=17))]
    pub precision: Option<u32>,
    /// Print the built-in default scenario as TOML and exit.
    #[arg(long)]
    pub print_default: bool,
    /// Results directory.
    #[arg(long, default_value = "out/run")]
    pub out: PathBuf,
    /// Write into an --out directory that holds files this program did not
    /// write (they are left alone; only this program's own files are replaced).
    #[arg(long)]
    pub force: bool,
}

/// `AREA=tcp/HOST:PORT` for --remote.
fn parse_remote(s: &str) -> Result<(usize, String), String> {
    let (a, ep) =
        s.split_once('=').ok_or_else(|| format!("'{s}': use AREA=tcp/HOST:PORT (e.g. 3=tcp/0.0.0.0:7447)"))?;
    let a = a.trim().parse::<usize>().map_err(|_| format!("'{s}': the area '{a}' is not a number"))?;
    #[cfg(feature = "zenoh")]
    {
        cosim::zlink::check_endpoint(ep)?;
        Ok((a, ep.to_string()))
    }
    #[cfg(not(feature = "zenoh"))]
    {
        let _ = (a, ep);
        Err(format!("'{s}': this cosim was built without zenoh (cargo build --features zenoh)"))
    }
}

/// The run's scenario: the file (or the built-in default) with the
/// command line's overrides applied, checked as a whole.
pub fn resolve_scenario(args: &RunArgs) -> Result<Scenario, String> {
    let mut sets = args.set.clone();
    if let Some(t) = args.t_end {
        sets.push(format!("t_end_s={t}"));
    }
    if let Some(seed) = args.seed {
        sets.push(format!("seed={seed}"));
    }
    let mut s = scenario_with_sets(args.scenario.as_ref(), &sets)?;
    for e in &args.events {
        s.events.push(cosim::scenario::StudyEvent::from_spec(e)?);
    }
    Ok(s)
}

/// A scenario file (or the built-in default) with `--set KEY=VALUE`
/// overrides (dotted keys, values as TOML or else as text) applied, then
/// checked as a whole; every error names the key.
pub fn scenario_with_sets(path: Option<&PathBuf>, sets: &[String]) -> Result<Scenario, String> {
    if sets.is_empty() {
        return load_scenario(path);
    }
    let (text, file) = match path {
        Some(p) => (std::fs::read_to_string(p).map_err(|e| format!("{}: {e}", p.display()))?, p.display().to_string()),
        None => (Scenario::default().to_toml()?, "the default scenario".to_string()),
    };
    let mut table: toml::Table = text.parse().map_err(|e: toml::de::Error| format!("{file}: {}", e.message()))?;
    if path.is_none() {
        // The default scenario's model is a default, not a choice: with
        // --set case=raw:... the file's model applies (as in a file without it).
        table.remove("model");
    }
    for kv in sets {
        let (key, value) = kv.split_once('=').ok_or_else(|| format!("--set '{kv}': use KEY=VALUE"))?;
        if key.trim().is_empty() || key.split('.').any(|p| p.trim().is_empty()) {
            return Err(format!("--set '{kv}': '{key}' is not a key (use names such as control.tau_s)"));
        }
        // The value as TOML (a number, a boolean, a quoted string), else as text.
        let value: toml::Value = format!("v = {value}")
            .parse::<toml::Table>()
            .ok()
            .and_then(|mut t| t.remove("v"))
            .unwrap_or_else(|| toml::Value::String(value.to_string()));
        let mut at = &mut table;
        let parts: Vec<&str> = key.trim().split('.').collect();
        for p in &parts[..parts.len() - 1] {
            at = at
                .entry(p.to_string())
                .or_insert_with(|| toml::Value::Table(toml::Table::new()))
                .as_table_mut()
                .ok_or_else(|| format!("--set '{kv}': '{p}' is not a table"))?;
        }
        at.insert(parts[parts.len() - 1].to_string(), value);
    }
    let text = toml::to_string(&table).map_err(|e| e.to_string())?;
    Scenario::from_toml(&text, &format!("{file} with --set/--t-end/--seed"))
}

pub fn load_scenario(path: Option<&PathBuf>) -> Result<Scenario, String> {
    match path {
        None => Ok(Scenario::default()),
        Some(p) => {
            let text = std::fs::read_to_string(p).map_err(|e| format!("{}: {e}", p.display()))?;
            Scenario::from_toml(&text, &p.display().to_string())
        }
    }
}

pub fn case_of(s: &Scenario) -> Result<plant_sim::Case, String> {
    loaded_of(s).map(|l| l.case)
}

fn loaded_of(s: &Scenario) -> Result<crate::cases::LoadedCase, String> {
    if let Some(rest) = s.case.strip_prefix("raw:") {
        let (raw, dyr) =
            rest.split_once(',').ok_or_else(|| format!("case = '{}': use raw:FILE.raw,FILE.dyr", s.case))?;
        let (raw, dyr) = (PathBuf::from(raw.trim()), PathBuf::from(dyr.trim()));
        return crate::cases::load_case_with("", Some(&raw), Some(&dyr), s.strict);
    }
    load_case(&s.case, None, None).map_err(|e| format!("case: {e}"))
}

/// The scenario's case with its reader's warnings printed, and what of a
/// DYR file the scenario's model and controls leave unused (the commands
/// that start a run; participants load the case quietly).
pub fn case_announced(s: &Scenario) -> Result<plant_sim::Case, String> {
    let l = loaded_of(s)?;
    let mut notes = l.warnings;
    if s.case.starts_with("raw:") {
        let model = cosim::runner::model_of(s);
        notes.extend(crate::cases::unused_file_data(&l.case, model, &s.controls));
    }
    for w in &notes {
        eprintln!("warning: {w}");
    }
    Ok(l.case)
}

pub fn summary(s: &Scenario, r: &RunResult, wall_s: f64) -> serde_json::Value {
    summary_with(s, r, wall_s, r.interrupted_at.is_none(), serde_json::json!({"mode": "in-process"}))
}

/// summary.json. An incomplete run (interrupted, or a participant failed)
/// has no verdict: `stable` and `synchronized` are null, unless it had
/// already lost synchronism or diverged, which no later tick can undo.
pub fn summary_with(
    s: &Scenario,
    r: &RunResult,
    wall_s: f64,
    complete: bool,
    runner: serde_json::Value,
) -> serde_json::Value {
    let st = stability(r, &r.h_s, s.stability.omega_band_pu, s.stability.max_angle_difference_rad);
    let names = &r.gen_names;
    let decided_unstable = st.lost_synchronism_at_s.is_some() || r.diverged.is_some();
    let verdict = |v: bool| if complete || decided_unstable { Some(v) } else { None };
    serde_json::json!({
        "provenance": cosim::provenance::provenance(Some(s.seed)),
        "complete": complete,
        "interrupted_at_s": r.interrupted_at.map(|k| k as f64 * r.tick_s),
        "scenario": s.name,
        "scenario_digest": s.digest(),
        "seed": s.seed,
        "case": s.case,
        "model": s.model,
        "controls": s.controls,
        "control": s.control.kind,
        "distributed_scenario": (s.control.kind == "distributed").then_some(&s.control.scenario),
        "stable": verdict(st.stable),
        "synchronized": verdict(st.synchronized),
        "lost_synchronism_at_s": st.lost_synchronism_at_s,
        "events": r.events.iter().map(|(t, e)| serde_json::json!({"t_s": t, "event": e})).collect::<Vec<_>>(),
        "tripped_generators": names.iter().zip(&r.tripped_at).filter(|(_, t)| t.is_some()).map(|(n, t)| serde_json::json!({"gen": n, "t_s": t.map(|k| k as f64 * r.tick_s)})).collect::<Vec<_>>(),
        "diverged": r.diverged.as_ref().map(|(k, why)| serde_json::json!({"t_s": *k as f64 * r.tick_s, "why": why})),
        "stability_time_s": {
            "definition": format!("time from the fault until |omega - 1| stays below {} pu to the end of the run; unstable if any generator never settles or any angle difference exceeds {} rad", s.stability.omega_band_pu, s.stability.max_angle_difference_rad),
            "average": st.average_s,
            "per_generator": names.iter().zip(&st.settle_s).map(|(n, v)| serde_json::json!({"gen": n, "settle_s": v})).collect::<Vec<_>>(),
        },
        "synchronization_time_s": {
            "definition": format!("time from the fault until |omega - omega_COI| stays below {} pu to the end of the run", s.stability.omega_band_pu),
            "average": st.average_sync_s,
            "per_generator": names.iter().zip(&st.sync_s).map(|(n, v)| serde_json::json!({"gen": n, "sync_s": v})).collect::<Vec<_>>(),
        },
        "t_max_star_s": r.t_max_star_s,
        "t_max_star_pair": [names[r.t_max_star_pair.0].clone(), names[r.t_max_star_pair.1].clone()],
        "adaptive_switch_at_age_s": r.t_max_star_s - s.control.safety_margin_s,
        "areas": r.areas.members.iter().zip(&r.areas.heads).map(|(m, &h)| serde_json::json!({
            "head": names[h], "members": m.iter().map(|&g| names[g].clone()).collect::<Vec<_>>()
        })).collect::<Vec<_>>(),
        "mode_changes": r.mode_changes.iter().map(|(k, g, md)| serde_json::json!({
            "t_s": *k as f64 * r.tick_s, "gen": names[*g], "mode": md.name()
        })).collect::<Vec<_>>(),
        "storage": storage_summary(s, r),
        "links": r.link_names.len(),
        "power_flow": { "iterations": r.power_flow_iterations, "mismatch_pu": r.power_flow_mismatch_pu },
        "wall_time_s": wall_s,
        "runner": runner,
    })
}

/// Each generator's storage: its power limit, the ticks its input sat at
/// the limit (commands clamped), the energy it delivered and its peak.
fn storage_summary(s: &Scenario, r: &RunResult) -> serde_json::Value {
    let use_ = r.storage_use();
    let saturated: u64 = use_.iter().map(|x| x.0).sum();
    serde_json::json!({
        "definition": format!(
            "each generator's energy storage: a power limit of {} x its rating (control.ess_fraction_of_rating), no energy limit (as the paper); commands beyond the limit are applied at it and counted in saturated_ticks; energy_pu_s is the integral of the applied input over the run (pu x s on the system base; negative: absorbed)",
            s.control.ess_fraction_of_rating
        ),
        "saturated_ticks_total": saturated,
        "per_generator": r.gen_names.iter().zip(&use_).enumerate().map(|(g, (n, (sat, e, peak)))| serde_json::json!({
            "gen": n,
            "capacity_pu": r.ess_capacity_pu.get(g),
            "saturated_ticks": sat,
            "energy_pu_s": e,
            "peak_pu": peak,
        })).collect::<Vec<_>>(),
    })
}

/// A note when a storage unit's commands were clamped at its limit.
pub fn note_saturation(r: &RunResult) {
    let use_ = r.storage_use();
    let hit: Vec<String> =
        r.gen_names.iter().zip(&use_).filter(|(_, u)| u.0 > 0).map(|(n, u)| format!("{n} {} tick(s)", u.0)).collect();
    if !hit.is_empty() {
        cosim::note!(
            "note: storage at its power limit (commands clamped): {}; see summary.json storage",
            hit.join(", ")
        );
    }
}

pub fn run(args: RunArgs) -> Result<(), String> {
    if args.print_default {
        print!("{}", crate::default_scenario_toml());
        return Ok(());
    }
    if !args.in_process {
        return crate::orchestrate::run(&args);
    }
    let started = Instant::now();
    let s = resolve_scenario(&args)?;
    cosim::note!("scenario {} (digest {}), seed {}", s.name, s.digest(), s.seed);
    if s.fault.case == 0 && s.fault.bus == 0 {
        cosim::note!("note: no fault in this scenario (fault.case = 0 and fault.bus = 0): an undisturbed run");
    }
    let case = case_announced(&s)?;
    let dir = ResultsDir::create(&args.out, args.force)?;
    let r = run_in_process(&s, &case)?;
    let wall = started.elapsed().as_secs_f64();
    dir.write("scenario.toml", &s.to_toml()?)?;
    let mut f = dir.file("trajectory.csv")?;
    cosim::results::write_trajectory_with(&r, &mut f, args.record_every, args.precision)
        .map_err(|e| format!("trajectory.csv: {e}"))?;
    f.flush().map_err(|e| e.to_string())?;
    drop(f);
    dir.write("links.csv", &links_csv(&r.link_names, &r.link_counters))?;
    r.latency.write(&dir.path("latency"))?;
    crate::bench::run_latency_png(&dir.path("latency"), &dir.path("latency.png"))?;
    let mut sum = summary(&s, &r, wall);
    note_saturation(&r);
    sum["latency"] = cosim::latency::summary_of_dir(&dir.path("latency"));
    dir.write("summary.json", &(serde_json::to_string_pretty(&sum).map_err(|e| e.to_string())? + "\n"))?;
    run_plots(&dir, &s, &r)?;
    let out = dir.commit_as(r.interrupted_at.is_none())?;
    if let Some(k) = r.interrupted_at {
        return Err(format!(
            "stopped at t = {:.3} s (tick {k}); results so far (marked incomplete) in {}",
            k as f64 * r.tick_s,
            out.display()
        ));
    }
    cosim::say!(
        "{}: {} control, {} ticks, {} links; {}; {:.3} s wall; results in {}",
        s.name,
        s.control.kind,
        r.t_s.len() - 1,
        r.link_names.len(),
        verdict_text(&sum),
        wall,
        out.display()
    );
    Ok(())
}

/// Marked times of a run: the fault and its clearing, control's start,
/// outage and DoS windows, and the first mode switches.
pub fn markers(s: &Scenario, r: &RunResult) -> Vec<(f64, String)> {
    let mut m = Vec::new();
    if let Ok(Some(f)) = cosim::runner::fault_of(s) {
        m.push((f.fault_at_s, "fault".to_string()));
        m.push((f.clear_at_s, "cleared".to_string()));
    }
    if s.control.kind != "none" {
        m.push((s.control.activate_at_s, "control on".to_string()));
    }
    // Study events beyond the fault's, by kind (trip-gen with its generator).
    for e in &s.events {
        let label = if e.kind == "trip-gen" { format!("trip {}", e.generator) } else { e.kind.clone() };
        m.push((e.at_s, label));
    }
    for o in &s.outage {
        m.push((o.from_s, "outage".to_string()));
        m.push((o.to_s, "outage end".to_string()));
    }
    for d in &s.dos {
        m.push((d.from_s, "DoS".to_string()));
        m.push((d.to_s, "DoS end".to_string()));
    }
    let activate = (s.control.activate_at_s / r.tick_s).round() as u64;
    let mut switches: Vec<u64> = r.mode_changes.iter().map(|c| c.0).filter(|&k| k > activate).collect();
    switches.dedup();
    for k in switches.into_iter().take(3) {
        m.push((k as f64 * r.tick_s, "mode switch".to_string()));
    }
    m
}

/// omega.png, delta_coi.png (rotor angles relative to the centre of
/// inertia), pe.png and u.png of a closed-loop run, with its events marked.
pub fn run_plots(dir: &ResultsDir, s: &Scenario, r: &RunResult) -> Result<(), String> {
    let every = (r.t_s.len() / 2000).max(1);
    let thin = |v: &[f64]| v.iter().step_by(every).copied().collect::<Vec<f64>>();
    let t = thin(&r.t_s);
    let opts = plot::PlotOptions { markers: markers(s, r), ..Default::default() };
    let named = |cols: &[Vec<f64>]| -> Vec<(String, Vec<f64>)> {
        r.gen_names.iter().cloned().zip(cols.iter().map(|v| thin(v))).collect()
    };
    let h_total: f64 = r.h_s.iter().sum();
    let coi: Vec<f64> = (0..r.t_s.len())
        .map(|k| r.h_s.iter().zip(&r.delta_rad).map(|(h, d)| h * d[k]).sum::<f64>() / h_total)
        .collect();
    let rel: Vec<Vec<f64>> = r.delta_rad.iter().map(|d| d.iter().zip(&coi).map(|(a, c)| a - c).collect()).collect();
    let what = format!("{} ({})", s.name, s.control.kind);
    for (file, title, y, cols) in [
        ("omega.png", format!("Rotor speeds, {what}"), "omega (pu)", &r.omega_pu),
        (
            "delta_coi.png",
            format!("Rotor angles relative to the centre of inertia, {what}"),
            "delta - delta_COI (rad)",
            &rel,
        ),
        ("pe.png", format!("Electrical power, {what}"), "Pe (pu, system base)", &r.pe_pu),
        ("u.png", format!("ESS inputs applied, {what}"), "u (pu, system base)", &r.u_pu),
    ] {
        plot::lines_png_with(&dir.path(file), &title, "t (s)", y, &t, &named(cols), &opts)?;
    }
    if r.with_controls() {
        let t_efd = format!("Field voltage, {what}");
        plot::lines_png_with(&dir.path("efd.png"), &t_efd, "t (s)", "Efd (pu)", &t, &named(&r.efd_pu), &opts)?;
        let t_pm = format!("Mechanical power, {what}");
        plot::lines_png_with(&dir.path("pm.png"), &t_pm, "t (s)", "Pm (pu, system base)", &t, &named(&r.pm_pu), &opts)?;
    }
    Ok(())
}

/// The stability verdict of a summary.json, in words.
pub fn verdict_text(sum: &serde_json::Value) -> String {
    let lost = sum["lost_synchronism_at_s"].as_f64();
    match (sum["stable"].as_bool(), sum["synchronized"].as_bool()) {
        (None, _) => "incomplete run: no stability verdict".to_string(),
        (Some(true), _) => format!(
            "stable, average stability time {:.3} s",
            sum["stability_time_s"]["average"].as_f64().unwrap_or(f64::NAN)
        ),
        (Some(false), Some(true)) => format!(
            "unstable (speeds not back to synchronous), synchronized after {:.3} s on average",
            sum["synchronization_time_s"]["average"].as_f64().unwrap_or(f64::NAN)
        ),
        (Some(false), _) => match (lost, sum["diverged"]["t_s"].as_f64()) {
            (Some(t), _) => format!("unstable: lost synchronism at {t:.3} s"),
            (None, Some(t)) => format!("unstable: diverged at {t:.3} s"),
            _ => "unstable: speeds never settled".to_string(),
        },
    }
}
