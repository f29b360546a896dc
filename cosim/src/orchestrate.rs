//! `cosim run SCENARIO` across processes: spawn the plant, the emulator and
//! one controller per area, supervise them, and collect one results
//! directory, the same as the in-process runner's.

use crate::output::ResultsDir;
use crate::plot;
use crate::run::{RunArgs, case_of, load_scenario, summary_with};
use cosim::multi::{clean_dead_nodes, remove_run_files};
use cosim::results::{read_links_csv, read_modes_csv, read_trajectory, write_trajectory};
use cosim::runner::{PlantSide, RunResult, Setup};
use std::io::Read as _;
use std::os::unix::process::CommandExt as _;
use std::process::{Child, Command, Stdio};
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant, SystemTime, UNIX_EPOCH};

struct Proc {
    name: String,
    child: Child,
    status: Option<std::process::ExitStatus>,
}

/// A run id unique on this machine: the pid plus the clock's nanoseconds
/// (a wall-clock read in the command layer, never in simulation code).
#[allow(clippy::disallowed_methods)]
fn run_id() -> String {
    let nanos = SystemTime::now().duration_since(UNIX_EPOCH).map(|d| d.subsec_nanos()).unwrap_or(0);
    format!("r{:x}{:x}", std::process::id(), nanos)
}

pub fn run(args: &RunArgs) -> Result<(), String> {
    let started = Instant::now();
    let s = load_scenario(args.scenario.as_ref())?;
    let case = case_of(&s)?;
    let setup = Setup::new(&s, &case)?;
    if setup.n_generators() > shared_types::MAX_GENERATORS {
        return Err(format!(
            "{} generators: a multi-process run carries at most {}",
            setup.n_generators(),
            shared_types::MAX_GENERATORS
        ));
    }
    let run = match &args.run_id {
        Some(r) if !r.is_empty() && r.len() <= 32 && r.chars().all(|c| c.is_ascii_alphanumeric()) => r.clone(),
        Some(r) => return Err(format!("--run-id '{r}': use 1 to 32 letters and digits")),
        None => run_id(),
    };
    eprintln!("run {run} (inject with: cosim inject --run {run} --links ... --outage start)");
    // Ctrl-C (or SIGTERM) reaches only this process (the participants run
    // in their own process group); it stops them and keeps the results so far.
    let interrupted = Arc::new(AtomicBool::new(false));
    {
        let flag = interrupted.clone();
        let _ = ctrlc::set_handler(move || flag.store(true, Ordering::SeqCst));
    }
    let dir = ResultsDir::create(&args.out)?;
    let staging = dir.path("");
    let exe = std::env::current_exe().map_err(|e| format!("cannot find the cosim executable: {e}"))?;
    let mut roles: Vec<(String, Vec<String>)> = vec![
        ("plant-sim".into(), vec!["--role".into(), "plant".into()]),
        ("comm-emulator".into(), vec!["--role".into(), "emulator".into()]),
    ];
    let n_areas = setup.areas.members.len();
    for &a in &args.external_controllers {
        if a == 0 || a > n_areas {
            return Err(format!("--external-controller {a}: the scenario has areas 1..{n_areas}"));
        }
        eprintln!(
            "waiting for an external controller of area {a} on run {run} (cosim external-info --area {a} describes its job)"
        );
    }
    for a in (1..=n_areas).filter(|a| !args.external_controllers.contains(a)) {
        roles.push((
            format!("controller --area {a}"),
            vec!["--role".into(), "controller".into(), "--area".into(), a.to_string()],
        ));
    }
    let mut procs = Vec::new();
    for (name, role_args) in roles {
        let mut cmd = Command::new(&exe);
        cmd.arg("participant").args(&role_args).args(["--run", &run]).arg("--out").arg(&staging);
        cmd.args(["--timeout-ms", &args.timeout_ms.to_string()]);
        if let Some(p) = &args.scenario {
            cmd.arg("--scenario").arg(p);
        }
        if let Some(f) = args.realtime
            && name == "plant-sim"
        {
            cmd.args(["--realtime", &f.to_string()]);
        }
        cmd.stdin(Stdio::null()).stdout(Stdio::null()).stderr(Stdio::piped()).process_group(0);
        let child = cmd.spawn().map_err(|e| format!("cannot start {name}: {e}"))?;
        procs.push(Proc { name, child, status: None });
    }
    // Supervise: the first failure stops everything.
    let mut failure: Option<String> = None;
    let mut failures: Vec<(bool, String)> = Vec::new();
    let mut failed_at: Option<Instant> = None;
    // After a failure the others get this long to notice (a dead peer is
    // seen within 250 ms, a silent one after the timeout), write their
    // results so far and exit; then they are killed.
    let grace = Duration::from_millis(2 * args.timeout_ms + 1000);
    loop {
        let mut running = 0;
        for p in procs.iter_mut() {
            if p.status.is_none() {
                match p.child.try_wait() {
                    Ok(Some(st)) => {
                        p.status = Some(st);
                        if !st.success() {
                            let mut err = String::new();
                            if let Some(e) = p.child.stderr.as_mut() {
                                let _ = e.read_to_string(&mut err);
                            }
                            let msg = err
                                .lines()
                                .find(|l| l.starts_with("error:"))
                                .unwrap_or("")
                                .trim_start_matches("error: ");
                            let text = match st.code() {
                                Some(c) => format!("{} failed (exit {c}): {msg}", p.name),
                                None => format!(
                                    "{} was killed by a signal{}",
                                    p.name,
                                    if msg.is_empty() { String::new() } else { format!(": {msg}") }
                                ),
                            };
                            // A participant that only followed a peer's stop is not the cause.
                            let secondary =
                                msg.contains("stopped the run") || msg.contains("on request") || msg.contains(" died");
                            failures.push((secondary, text));
                            if failure.is_none() {
                                failure = Some(String::new());
                            }
                        }
                    }
                    Ok(None) => running += 1,
                    Err(e) => failure = Some(format!("{}: {e}", p.name)),
                }
            }
        }
        if running == 0 {
            break;
        }
        if interrupted.load(Ordering::SeqCst) && failure.is_none() {
            // Ask every participant to stop (SIGTERM); they write what they
            // have and exit; stragglers are killed after the grace period.
            failure = Some("interrupted (Ctrl-C)".to_string());
            failed_at = Some(Instant::now());
            for p in procs.iter().filter(|p| p.status.is_none()) {
                let _ = Command::new("kill").args(["-TERM", &p.child.id().to_string()]).status();
            }
        }
        if failure.is_some() {
            let since = *failed_at.get_or_insert_with(Instant::now);
            if since.elapsed() > grace {
                for p in procs.iter_mut().filter(|p| p.status.is_none()) {
                    let _ = p.child.kill();
                    p.status = p.child.wait().ok();
                }
                break;
            }
        }
        std::thread::sleep(Duration::from_millis(2));
    }
    // The cause: the first failure that did not just follow another's stop.
    if let Some(f) = failure.as_mut()
        && f.is_empty()
    {
        let first = failures.iter().find(|x| !x.0).or(failures.first()).map(|x| x.1.clone()).unwrap_or_default();
        let others = failures.len().saturating_sub(1);
        *f = if others > 0 { format!("{first} ({others} other participant(s) stopped after it)") } else { first };
    }
    let cleaned = clean_dead_nodes::<iceoryx2::prelude::ipc::Service>(&run);
    let removed = remove_run_files(&run);

    // Collect what the participants wrote.
    let plant = PlantSide::new(&setup)?;
    let mut r = RunResult::new(&setup, &plant.plant);
    let read = |f: &str| std::fs::read_to_string(dir.path(f)).ok();
    if let Some(t) = read("trajectory.csv") {
        read_trajectory(&mut r, &t)?;
    }
    if let Some(l) = read("links.csv") {
        r.link_counters = read_links_csv(&l)?;
    }
    let mut modes = Vec::new();
    for a in 1..=setup.areas.members.len() {
        if let Some(m) = read(&format!("modes_area{a}.csv")) {
            modes.extend(read_modes_csv(&m)?);
        }
        let _ = std::fs::remove_file(dir.path(&format!("modes_area{a}.csv")));
    }
    modes.sort_by_key(|&(k, g, _)| (k, g));
    r.mode_changes = modes;
    let loop_s: Option<f64> = read("loop_time_s.txt").and_then(|t| t.trim().parse().ok());
    let realtime: Option<serde_json::Value> = read("realtime.json").and_then(|t| serde_json::from_str(&t).ok());
    let injections: Vec<serde_json::Value> = read("injections.csv")
        .map(|t| {
            t.lines()
                .skip(1)
                .map(|l| {
                    let f: Vec<&str> = l.splitn(6, ',').collect();
                    serde_json::json!({"tick": f.first().and_then(|x| x.parse::<u64>().ok()), "kind": f.get(1), "links": f.get(2),
                        "n_links": f.get(3), "extra_delay_ms": f.get(4), "loss": f.get(5)})
                })
                .collect()
        })
        .unwrap_or_default();
    let _ = std::fs::remove_file(dir.path("realtime.json"));
    let _ = std::fs::remove_file(dir.path("loop_time_s.txt"));
    let complete = failure.is_none() && r.t_s.len() as u64 == setup.n_ticks + 1;
    let wall = started.elapsed().as_secs_f64();
    let runner = serde_json::json!({
        "mode": "multi-process (iceoryx2)",
        "run_id": run,
        "participants": procs.iter().map(|p| p.name.clone()).collect::<Vec<_>>(),
        "complete": complete,
        "error": failure,
        "loop_wall_time_s": loop_s,
        "realtime": realtime,
        "injections": injections,
        "loop_steps_per_s": loop_s.map(|l| setup.n_ticks as f64 / l),
        "stale_nodes_cleaned": cleaned,
        "shared_memory_files_removed": removed,
    });
    if !r.t_s.is_empty() {
        let f = dir.file("trajectory.csv")?;
        write_trajectory(&r, f).map_err(|e| format!("trajectory.csv: {e}"))?;
        let mut sum = summary_with(&s, &r, wall, runner);
        sum["latency"] = cosim::latency::summary_of_dir(&dir.path("latency"));
        if dir.path("latency").exists() {
            crate::bench::run_latency_png(&dir.path("latency"), &dir.path("latency.png"))?;
        }
        dir.write("summary.json", &(serde_json::to_string_pretty(&sum).map_err(|e| e.to_string())? + "\n"))?;
        let series: Vec<(String, Vec<f64>)> = r.gen_names.iter().cloned().zip(r.omega_pu.iter().cloned()).collect();
        plot::lines_png(
            &dir.path("omega.png"),
            &format!("Rotor speeds, {} ({})", s.name, s.control.kind),
            "t (s)",
            "omega (pu)",
            &r.t_s,
            &series,
        )?;
    } else {
        dir.write(
            "summary.json",
            &(serde_json::to_string_pretty(&serde_json::json!({"runner": runner})).unwrap() + "\n"),
        )?;
    }
    let out = dir.commit()?;
    if let Some(f) = failure {
        return Err(format!("{f}; results so far (marked incomplete) in {}", out.display()));
    }
    if let Some(rt) = &realtime {
        println!(
            "real time x{}: achieved real-time factor {:.3}, {} of {} inputs late",
            rt["speed_requested"],
            rt["real_time_factor_achieved"].as_f64().unwrap_or(f64::NAN),
            rt["inputs_late"],
            rt["ticks"]
        );
    }
    println!(
        "{}: {} processes in lockstep, {} ticks in {:.3} s ({:.0} steps/s); results in {}",
        s.name,
        procs.len(),
        setup.n_ticks,
        wall,
        setup.n_ticks as f64 / wall,
        out.display()
    );
    Ok(())
}
