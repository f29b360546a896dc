//! `cosim run SCENARIO` across processes: spawn the plant, the emulator and
//! one controller per area, supervise them, and collect one results
//! directory, the same as the in-process runner's.

use crate::error::CliError;
use crate::loading::{case_of, load_scenario};
use crate::output::ResultsDir;
use crate::report::summary_with;
use crate::run_args::RunArgs;
use cosim::multi::{clean_dead_nodes, remove_run_files};
use cosim::results::{read_links_csv, read_modes_csv, read_trajectory};
use cosim::runner::{PlantSide, RunResult, Setup};
use std::io::Read as _;
use std::os::unix::process::CommandExt as _;
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant, SystemTime, UNIX_EPOCH};

struct Proc {
    name: String,
    child: Child,
    status: Option<std::process::ExitStatus>,
    stderr: StderrTail,
}

/// A child's stderr, read as it comes (a participant that writes more than
/// a pipe holds, 64 KiB, would otherwise block mid-run and hang the
/// lockstep); the last `STDERR_KEEP` bytes are kept for its error message.
struct StderrTail(std::sync::Arc<(std::sync::Mutex<Vec<u8>>, std::sync::atomic::AtomicBool)>);

const STDERR_KEEP: usize = 64 * 1024;

/// The most of one stream of an external command kept in DIR/logs/.
const LOG_KEEP_BYTES: u64 = 4 << 20;

/// Copy `pipe` into `path`, the first `LOG_KEEP_BYTES` of it, then one
/// line saying how much more there was (the rest is read and dropped, so
/// the command never blocks on a full pipe).
fn keep_log(mut pipe: impl std::io::Read + Send + 'static, path: std::path::PathBuf) {
    std::thread::spawn(move || {
        let Ok(mut f) = std::fs::File::create(&path) else { return };
        let (mut kept, mut dropped) = (0u64, 0u64);
        let mut chunk = [0u8; 8192];
        while let Ok(n) = pipe.read(&mut chunk) {
            if n == 0 {
                break;
            }
            let room = LOG_KEEP_BYTES.saturating_sub(kept).min(n as u64) as usize;
            let _ = std::io::Write::write_all(&mut f, &chunk[..room]);
            kept += room as u64;
            dropped += (n - room) as u64;
        }
        if dropped > 0 {
            let _ = std::io::Write::write_all(
                &mut f,
                format!("\n[{dropped} bytes more not kept: logs keep the first {LOG_KEEP_BYTES} bytes]\n").as_bytes(),
            );
        }
    });
}

impl StderrTail {
    /// Keep the last 64 KiB of the child's stderr (for its failure
    /// message), and all of it up to `LOG_KEEP_BYTES` in `log` if given.
    fn start(child: &mut Child, log: Option<std::path::PathBuf>) -> StderrTail {
        let shared =
            std::sync::Arc::new((std::sync::Mutex::new(Vec::new()), std::sync::atomic::AtomicBool::new(false)));
        if let Some(mut pipe) = child.stderr.take() {
            let sink = shared.clone();
            std::thread::spawn(move || {
                let mut chunk = [0u8; 8192];
                let mut log = log.and_then(|p| std::fs::File::create(p).ok());
                let mut logged = 0u64;
                let mut dropped = 0u64;
                while let Ok(n) = pipe.read(&mut chunk) {
                    if n == 0 {
                        break;
                    }
                    if let Some(f) = log.as_mut() {
                        let room = LOG_KEEP_BYTES.saturating_sub(logged).min(n as u64) as usize;
                        let _ = std::io::Write::write_all(f, &chunk[..room]);
                        logged += room as u64;
                        dropped += (n - room) as u64;
                    }
                    let mut b = sink.0.lock().unwrap_or_else(|e| e.into_inner());
                    b.extend_from_slice(&chunk[..n]);
                    if b.len() > 2 * STDERR_KEEP {
                        let cut = b.len() - STDERR_KEEP;
                        b.drain(..cut);
                    }
                }
                if let Some(f) = log.as_mut()
                    && dropped > 0
                {
                    let _ = std::io::Write::write_all(
                        f,
                        format!("\n[{dropped} bytes more not kept: logs keep the first {LOG_KEEP_BYTES} bytes]\n")
                            .as_bytes(),
                    );
                }
                sink.1.store(true, std::sync::atomic::Ordering::Release);
            });
        } else {
            shared.1.store(true, std::sync::atomic::Ordering::Release);
        }
        StderrTail(shared)
    }

    /// What it wrote (after its exit: up to 0.5 s for the reader to reach
    /// the end, which a grandchild holding the pipe may delay).
    fn text(&self) -> String {
        let until = Instant::now() + Duration::from_millis(500);
        while !self.0.1.load(std::sync::atomic::Ordering::Acquire) && Instant::now() < until {
            std::thread::sleep(Duration::from_millis(5));
        }
        String::from_utf8_lossy(&self.0.0.lock().unwrap_or_else(|e| e.into_inner())).into_owned()
    }
}

/// A participant's name from its sender id (the waits files' suffix).
fn participant_name(id: &str) -> String {
    match id.parse::<u32>() {
        Ok(shared_types::SENDER_PLANT) => "plant-sim".into(),
        Ok(shared_types::SENDER_EMULATOR) => "comm-emulator".into(),
        Ok(n) if n >= shared_types::SENDER_CONTROLLER_BASE => {
            format!("controller area {}", n - shared_types::SENDER_CONTROLLER_BASE + 1)
        }
        _ => format!("participant {id}"),
    }
}

/// A run id unique on this machine: the pid plus the clock's nanoseconds
/// (a wall-clock read in the command layer, never in simulation code).
#[allow(clippy::disallowed_methods)]
fn run_id() -> String {
    let nanos = SystemTime::now().duration_since(UNIX_EPOCH).map(|d| d.subsec_nanos()).unwrap_or(0);
    format!("r{:x}{:x}", std::process::id(), nanos)
}

pub fn run(args: &RunArgs) -> Result<(), CliError> {
    let started = Instant::now();
    let s = crate::run_args::resolve_scenario(args)?;
    cosim::note!("scenario {} (digest {}), seed {}", s.name, s.digest(), s.seed);
    if s.fault.case == 0 && s.fault.bus == 0 {
        cosim::note!("note: no fault in this scenario (fault.case = 0 and fault.bus = 0): an undisturbed run");
    }
    let case = crate::loading::case_announced(&s)?;
    let setup = Setup::new(&s, &case)?;
    if setup.n_generators() > shared_types::MAX_GENERATORS {
        return Err(CliError::Run(format!(
            "{} generators: a multi-process run carries at most {}",
            setup.n_generators(),
            shared_types::MAX_GENERATORS
        )));
    }
    let run = match &args.run_id {
        Some(r) if !r.is_empty() && r.len() <= 32 && r.chars().all(|c| c.is_ascii_alphanumeric()) => r.clone(),
        Some(r) => return Err(CliError::Run(format!("--run-id '{r}': use 1 to 32 letters and digits"))),
        None => run_id(),
    };
    let n_areas = setup.areas.members.len();
    for (i, &a) in args.external_controllers.iter().enumerate() {
        if a == 0 || a > n_areas {
            return Err(CliError::Run(format!("--external-controller {a}: the scenario has areas 1..{n_areas}")));
        }
        if args.external_controllers[..i].contains(&a) {
            return Err(CliError::Run(format!("--external-controller {a} is given twice")));
        }
        if i >= args.external_commands.len() {
            eprintln!(
                "waiting for an external controller of area {a} on run {run} (cosim external-info --area {a} describes its job)"
            );
        }
    }
    let remote_areas: Vec<usize> = args.remote.iter().map(|r| r.0).collect();
    for (i, &a) in remote_areas.iter().enumerate() {
        if a == 0 || a > n_areas {
            return Err(CliError::Run(format!("--remote {a}=...: the scenario has areas 1..{n_areas}")));
        }
        if remote_areas[..i].contains(&a) {
            return Err(CliError::Run(format!("--remote {a}=... is given twice")));
        }
        if args.external_controllers.contains(&a) {
            return Err(CliError::Run(format!("area {a} is given to both --remote and --external-controller")));
        }
    }
    let zenoh_run = args.transport == crate::run_args::Transport::Zenoh;
    if zenoh_run && !remote_areas.is_empty() {
        return Err(CliError::Run(
            "--remote leaves areas to other hosts over zenoh and keeps the rest on shared memory; \
                    --transport zenoh puts every link on zenoh: give one of them"
                .into(),
        ));
    }
    if zenoh_run && !args.external_controllers.is_empty() {
        return Err(CliError::Run(
            "--external-controller joins over shared memory: it does not go with --transport zenoh".into(),
        ));
    }
    if args.external_commands.len() > args.external_controllers.len() {
        return Err(CliError::Run(format!(
            "{} --external-command but {} --external-controller: each command runs the area given at the same position",
            args.external_commands.len(),
            args.external_controllers.len()
        )));
    }
    // A device has no tick: a lockstep run waits for its writes, or the
    // run is paced to the wall clock.
    if s.modbus.is_on() && args.realtime.is_none() && s.modbus.deadline_ms == 0.0 {
        return Err(CliError::Run(format!(
            "modbus.serve = {}: a device has no tick to keep; give --realtime, or --device-deadline-ms MS for a lockstep run that waits for its writes",
            s.modbus.serve
        )));
    }
    if s.modbus.is_on() && args.realtime.is_some() && s.modbus.deadline_ms > 0.0 {
        return Err(CliError::Run(
            "--device-deadline-ms holds a lockstep run for the device; a real-time run waits for nobody: give one of them".into(),
        ));
    }
    // A port in use is refused before anything starts or is written (the
    // plant binds it again when it starts, and says so if it lost it since).
    if s.modbus.is_on()
        && let Err(e) = std::net::TcpListener::bind(s.modbus.serve.as_str())
    {
        return Err(CliError::Run(format!("modbus.serve = {}: {e}", s.modbus.serve)));
    }
    // A PMU stream's TCP port in use is refused here too, before anything
    // starts or is written.
    for st in setup.pmu.iter().flat_map(|p| &p.streams) {
        if let edge::stream::Serve::Tcp(a) = st.serve
            && let Err(e) = std::net::TcpListener::bind(a)
        {
            return Err(CliError::Run(format!("pmu.serve = tcp:{a}: {e}")));
        }
    }
    if let Some(f) = args.realtime
        && !(f.is_finite() && f > 0.0 && f <= 1000.0)
    {
        return Err(CliError::Run(format!("--realtime {f}: the speed factor must be above 0 and at most 1000")));
    }
    if !(1..=cosim::limits::MAX_TIMEOUT_MS).contains(&args.timeout_ms) {
        return Err(CliError::Run(format!(
            "--timeout-ms {}: use 1 to {} ms",
            args.timeout_ms,
            cosim::limits::MAX_TIMEOUT_MS
        )));
    }
    cosim::multi::join_window(args.join_timeout_s)?;
    // A run id in use is refused: the running one is never disturbed. The
    // claim is atomic (two runs started at once with one id: one is
    // refused), and held until this process ends.
    let _claim = claim_run_id(&run)?;
    let live = cosim::multi::live_nodes::<iceoryx2::prelude::ipc::Service>(&run);
    if !live.is_empty() {
        return Err(CliError::Run(format!(
            "--run-id {run}: a run with this id is running ({}); choose another id or let it finish",
            live.join(", ")
        )));
    }
    // The wake-up counters a crashed run with this id left name senders and
    // receivers that are gone (no live node holds them: they are the old
    // run's); stale, they would only cost wake-ups, never lose one.
    for p in shared_types::fanin::slot_files(&run) {
        let _ = std::fs::remove_file(p);
    }
    cosim::note!("run {run} (inject with: cosim inject --run {run} --links ... --outage start)");
    // Ctrl-C (or SIGTERM) reaches only this process (the participants run
    // in their own process group); it stops them and keeps the results so far.
    let dir = ResultsDir::create(&args.out, args.force)?;
    let staging = dir.path("");
    // The resolved scenario: provenance in the results, the one file every
    // participant reads, and what `cosim recover` rebuilds a stopped run from.
    dir.write("scenario.toml", &s.to_toml()?)?;
    dir.write(
        "run.json",
        &(serde_json::to_string_pretty(
            &serde_json::json!({"run_id": run, "orchestrator_pid": std::process::id(), "force": args.force}),
        )
        .unwrap_or_default()
            + "\n"),
    )?;
    let exe = std::env::current_exe().map_err(|e| CliError::Run(format!("cannot find the cosim executable: {e}")))?;
    let mut roles: Vec<(String, Vec<String>)> = vec![
        ("plant-sim".into(), vec!["--role".into(), "plant".into()]),
        ("comm-emulator".into(), vec!["--role".into(), "emulator".into()]),
    ];
    for a in (1..=n_areas).filter(|a| !args.external_controllers.contains(a) && !remote_areas.contains(a)) {
        roles.push((
            format!("controller --area {a}"),
            vec!["--role".into(), "controller".into(), "--area".into(), a.to_string()],
        ));
    }
    // A run with remote areas has its zenoh router here, for as long as
    // the run lasts; a run all over zenoh, a mesh of peers on loopback.
    let (_router, net_args) =
        start_router(args, &run, &remote_areas, zenoh_run, args.out.join("scenario.toml"), roles.len())?;
    let mut procs = Vec::new();
    for (i, (name, role_args)) in roles.into_iter().enumerate() {
        let mut cmd = Command::new(&exe);
        cmd.arg("participant").args(&role_args).args(["--run", &run]).arg("--out").arg(&staging);
        cmd.args(["--timeout-ms", &args.timeout_ms.to_string()]);
        cmd.args(["--join-timeout-s", &args.join_timeout_s.to_string()]);
        cmd.args(["--orchestrator-pid", &std::process::id().to_string()]);
        cmd.args(args.tuning.to_args());
        cmd.args(&net_args[i]);
        cmd.arg("--scenario").arg(dir.path("scenario.toml"));
        if let Some(f) = args.realtime
            && name == "plant-sim"
        {
            cmd.args(["--realtime", &f.to_string()]);
        }
        cmd.stdin(Stdio::null()).stdout(Stdio::null()).stderr(Stdio::piped()).process_group(0);
        cosim::detail!("starting {name}: {cmd:?}");
        let mut child = cmd.spawn().map_err(|e| CliError::Run(format!("cannot start {name}: {e}")))?;
        let stderr = StderrTail::start(&mut child, None);
        procs.push(Proc { name, child, status: None, stderr });
    }
    // External controllers the user gave a command for: started and
    // supervised like the others.
    for (cmd_text, &a) in args.external_commands.iter().zip(&args.external_controllers) {
        let scen = dir.path("scenario.toml");
        let text = cmd_text
            .replace("{run}", &run)
            .replace("{area}", &a.to_string())
            .replace("{scenario}", &scen.display().to_string());
        let name = format!("controller --area {a} (external)");
        let mut cmd = Command::new("sh");
        cmd.arg("-c").arg(format!("exec {text}"));
        // The SDK finds this program (its network model) through COSIM_EXE
        // and writes its compute times under COSIM_OUT.
        if let Ok(exe) = std::env::current_exe() {
            cmd.env("COSIM_EXE", exe);
        }
        cmd.env("COSIM_OUT", dir.path(""));
        // The run's timeouts, so the SDK waits as long as the run does.
        cmd.env("COSIM_TIMEOUT_MS", args.timeout_ms.to_string());
        cmd.env("COSIM_JOIN_TIMEOUT_S", args.join_timeout_s.to_string());
        cmd.stdin(Stdio::null()).stdout(Stdio::piped()).stderr(Stdio::piped()).process_group(0);
        let mut child = cmd.spawn().map_err(|e| CliError::Run(format!("cannot start {name} ({text}): {e}")))?;
        // Its output, kept in the results (logs/controller_areaN.stdout, .stderr).
        let logs = dir.path("logs");
        std::fs::create_dir_all(&logs).map_err(|e| CliError::Run(format!("{}: {e}", logs.display())))?;
        if let Some(out) = child.stdout.take() {
            keep_log(out, logs.join(format!("controller_area{a}.stdout")));
        }
        let stderr = StderrTail::start(&mut child, Some(logs.join(format!("controller_area{a}.stderr"))));
        procs.push(Proc { name, child, status: None, stderr });
    }
    // Supervise: the first failure stops everything.
    let mut failure: Option<String> = None;
    // (followed another's stop, who, what it said, the tick it was at).
    let mut failures: Vec<Stopped> = Vec::new();
    // Each failed participant's stop as its record says (summary.json).
    let mut stops: Vec<serde_json::Value> = Vec::new();
    let mut failed_at: Option<Instant> = None;
    // After a failure the others get this long to notice (a dead peer is
    // seen within 250 ms, a silent one after the timeout), write their
    // results so far and exit; then they are killed.
    let grace = Duration::from_millis(2 * args.timeout_ms + 1000);
    let show_progress = std::io::IsTerminal::is_terminal(&std::io::stderr()) && !cosim::ui::quiet();
    let mut last_progress = Instant::now();
    let mut printed_progress = false;
    loop {
        if show_progress && failure.is_none() && last_progress.elapsed() > Duration::from_millis(500) {
            last_progress = Instant::now();
            if let Some(k) =
                std::fs::read_to_string(dir.path("progress.txt")).ok().and_then(|t| t.trim().parse::<u64>().ok())
            {
                eprint!(
                    "\rrunning: t = {:.1} s of {:.1} s ({:.0} %)",
                    k as f64 * setup.tick_s,
                    setup.n_ticks as f64 * setup.tick_s,
                    100.0 * k as f64 / setup.n_ticks.max(1) as f64
                );
                printed_progress = true;
            }
        }
        let mut running = 0;
        for p in procs.iter_mut() {
            if p.status.is_none() {
                match p.child.try_wait() {
                    Ok(Some(st)) => {
                        p.status = Some(st);
                        if !st.success() {
                            let err = p.stderr.text();
                            // A participant says "error: ..."; a user's program
                            // says what it says: its last line.
                            let msg = err
                                .lines()
                                .find(|l| l.starts_with("error:"))
                                .or_else(|| err.lines().rev().find(|l| !l.trim().is_empty()))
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
                            // A participant that only followed a peer's stop is not the
                            // cause: its failure record says so. A program not of this
                            // project writes none; for it, only its words can tell.
                            let record = failure_record(&dir.path(""), &p.name);
                            let secondary = match &record {
                                Some(f) => f.followed(),
                                None => {
                                    msg.contains("stopped the run")
                                        || msg.contains("on request")
                                        || msg.contains(" died")
                                }
                            };
                            let own_tick = record.as_ref().and_then(|f| f.tick).or_else(|| own_tick_in(msg));
                            stops.push(serde_json::json!({
                                "participant": p.name,
                                "kind": record.as_ref().map(|f| f.kind),
                                "tick": own_tick,
                                "followed_another": secondary,
                                "from": if record.is_some() { "its failure record" } else { "its error output" },
                            }));
                            failures.push(Stopped {
                                followed: secondary,
                                who: p.name.clone(),
                                text,
                                tick: own_tick,
                                record,
                            });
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
        if cosim::multi::stop_requested() && failure.is_none() {
            // Ask every participant to stop (SIGTERM); they write what they
            // have and exit; stragglers are killed after the grace period.
            failure = Some("interrupted (Ctrl-C)".to_string());
            failed_at = Some(Instant::now());
            for p in procs.iter().filter(|p| p.status.is_none()) {
                let _ = Command::new("kill").args(["-TERM", &p.child.id().to_string()]).status();
            }
        }
        if failure.is_some() {
            if failed_at.is_none() {
                // Tell every participant at once, even those a killed one
                // left waiting without a STOP frame (e.g. in the barrier).
                let _ = std::fs::write(cosim::lockstep::stop_file(&run), "cosim-run\n");
            }
            let since = *failed_at.get_or_insert_with(Instant::now);
            // Those left are stopped (SIGSTOP, state T) and cannot exit by
            // themselves: no need to wait out the grace period for them.
            let only_stopped = procs.iter().filter(|p| p.status.is_none()).all(|p| stopped(p.child.id()));
            if since.elapsed() > grace || (only_stopped && since.elapsed() > Duration::from_millis(100)) {
                for p in procs.iter_mut().filter(|p| p.status.is_none()) {
                    let _ = p.child.kill();
                    p.status = p.child.wait().ok();
                }
                break;
            }
        }
        std::thread::sleep(Duration::from_millis(2));
    }
    if printed_progress {
        eprintln!();
    }
    // The cause: the first failure that did not just follow another's stop.
    if let Some(f) = failure.as_mut()
        && f.is_empty()
    {
        let mut first =
            failures.iter().find(|x| !x.followed).or(failures.first()).map(|x| x.text.clone()).unwrap_or_default();
        // A remote participant's own error stays on its host: name it as the cause.
        // Its peers' failure records name it (by id) as the one whose STOP
        // they followed, or as the one zenoh lost; a program that writes no
        // record is read by its words.
        use cosim::failure::FailureKind;
        let about = |a: usize, lost: bool| {
            let id = shared_types::SENDER_CONTROLLER_BASE + (a - 1) as u32;
            let who = format!("controller --area {a}");
            move |x: &Stopped| match &x.record {
                Some(f) if lost => f.kind == FailureKind::PeerLost && f.peer == Some(id),
                Some(f) => matches!(f.kind, FailureKind::FollowedStop | FailureKind::PeerLost) && f.peer == Some(id),
                None if lost => x.text.contains(&format!("{who} (lost over zenoh)")),
                None => {
                    x.text.contains(&format!("{who} stopped the run"))
                        || x.text.contains(&format!("{who} (lost over zenoh)"))
                }
            }
        };
        if failures.iter().all(|x| x.followed)
            && let Some(&a) = remote_areas.iter().find(|&&a| failures.iter().any(about(a, false)))
        {
            let lost = failures.iter().any(about(a, true));
            let tick = failures
                .iter()
                .filter(|x| about(a, false)(x))
                .find_map(|x| x.record.as_ref().and_then(|f| f.peer_tick).or_else(|| tick_in(&x.text)))
                .map(|t| format!(" at tick {t}"))
                .unwrap_or_default();
            first = if lost {
                format!(
                    "controller --area {a} (remote) was lost over zenoh{tick}: it died, or its host or the network went away"
                )
            } else {
                format!(
                    "controller --area {a} (remote) stopped the run{tick}; its own error output, on its host, says why"
                )
            };
        }
        // A killed participant says nothing: the tick comes from those that
        // saw it go, each at the tick it was at (the earliest is the first
        // tick the killed one did not take part in).
        if first.ends_with("was killed by a signal") {
            let seen: Vec<(&str, u64)> =
                failures.iter().filter(|x| x.followed).filter_map(|x| Some((x.who.as_str(), x.tick?))).collect();
            if let Some(t) = seen.iter().map(|x| x.1).min() {
                let each: Vec<String> = seen.iter().map(|(who, k)| format!("{who} at tick {k}")).collect();
                first = format!("{first} at tick {t} (its peers last saw: {})", each.join(", "));
            }
        }
        // Nobody connected: name the external controllers nobody started.
        let waited: Vec<String> = args.external_controllers[args.external_commands.len()..]
            .iter()
            .map(|a| format!("controller --area {a} (external)"))
            .collect();
        let remote: Vec<String> = remote_areas.iter().map(|a| format!("controller --area {a} (remote)")).collect();
        let window = format!("within the join window ({} s, --join-timeout-s)", args.join_timeout_s);
        // Nobody connected: the cause's record says so (its words, for a
        // program that writes none).
        let never_joined = failures
            .iter()
            .find(|x| !x.followed)
            .or(failures.first())
            .map(|x| match &x.record {
                Some(f) => f.kind == FailureKind::NeverJoined,
                None => x.text.contains("nobody connected"),
            })
            .unwrap_or(false);
        if never_joined && !waited.is_empty() {
            first = format!(
                "{} never joined run {run} {window}: start it with --run {run} (cosim external-info describes its job); {first}",
                waited.join(" and ")
            );
        } else if never_joined && !remote.is_empty() {
            first = format!("{} never joined run {run} {window}: {first}", remote.join(" and "));
        }
        let others = failures.len().saturating_sub(1);
        *f = if others > 0 { format!("{first} ({others} other participant(s) stopped after it)") } else { first };
    }
    let cleaned = clean_dead_nodes::<iceoryx2::prelude::ipc::Service>(&run);
    let removed = remove_run_files(&run);

    let wall = started.elapsed().as_secs_f64();
    let names: Vec<String> = procs.iter().map(|p| p.name.clone()).collect();
    let Collected { verdict, complete, realtime } = collect(
        &dir,
        &s,
        &setup,
        &run,
        names,
        &failure,
        serde_json::Value::Array(stops),
        wall,
        (cleaned, removed),
        (args.record_every, args.precision),
    )?;
    let out = dir.commit_as(complete)?;
    if let Some(f) = failure {
        return Err(CliError::Run(format!("{f}; results so far (marked incomplete) in {}", out.display())));
    }
    if let Some(rt) = &realtime {
        cosim::say!(
            "real time x{}: achieved real-time factor {:.3}, {} of {} input frames late, {} slip(s)",
            rt["speed_requested"],
            rt["real_time_factor_achieved"].as_f64().unwrap_or(f64::NAN),
            rt["inputs_late"],
            rt["input_frames"],
            rt["slips"]
        );
    }
    // In real time the plant keeps the wall clock and never waits for a late
    // input (it applies the last one it has): that is not lockstep.
    let pacing = match &realtime {
        Some(rt) => format!("paced at real time x{}", rt["speed_requested"]),
        None => "in lockstep".to_string(),
    };
    cosim::say!(
        "{}: {} processes {pacing}{}{}, {} ticks in {:.3} s ({:.0} steps/s); {verdict}; results in {}",
        s.name,
        procs.len(),
        if remote_areas.is_empty() { String::new() } else { format!(" (+{} remote)", remote_areas.len()) },
        if zenoh_run || !remote_areas.is_empty() { " over zenoh" } else { "" },
        setup.n_ticks,
        wall,
        setup.n_ticks as f64 / wall,
        out.display()
    );
    Ok(())
}

#[cfg(feature = "zenoh")]
type Router = cosim::zlink::Router;
#[cfg(not(feature = "zenoh"))]
type Router = ();

/// For a run with remote areas, its zenoh router (listening at the
/// endpoints given and on loopback); and for each of the `n` participants
/// started here, the arguments that tell it how to reach its peers. For
/// --remote, what to start on each remote host is printed. A run all over
/// zenoh (on this host) needs no router: its participants are peers, each
/// listening on a loopback port of its own and connecting to those
/// started before it, so every link is direct.
fn start_router(
    args: &RunArgs,
    run: &str,
    remote_areas: &[usize],
    zenoh_run: bool,
    scenario: std::path::PathBuf,
    n: usize,
) -> Result<(Option<Router>, Vec<Vec<String>>), CliError> {
    if !zenoh_run && remote_areas.is_empty() {
        return Ok((None, vec![vec![]; n]));
    }
    #[cfg(not(feature = "zenoh"))]
    {
        let _ = (args, run, scenario);
        Err(CliError::Run("this cosim was built without zenoh (cargo build --features zenoh)".into()))
    }
    #[cfg(feature = "zenoh")]
    {
        if zenoh_run {
            let per = cosim::transport::mesh_args(n)?;
            cosim::detail!("zenoh peers of run {run}: {per:?}");
            return Ok((None, per));
        }
        let mut listen: Vec<String> = vec![];
        for (_, ep) in &args.remote {
            if !listen.contains(ep) {
                listen.push(ep.clone());
            }
        }
        let router = cosim::zlink::Router::open(&listen)?;
        let lo = router.loopback().to_string();
        cosim::detail!("zenoh router of run {run} at {}", router.locators().join(", "));
        let areas = remote_areas.iter().map(|x| x.to_string()).collect::<Vec<_>>().join(",");
        let a = vec!["--connect".to_string(), lo, "--remote-areas".into(), areas];
        for (area, ep) in &args.remote {
            // A wildcard address is where this host listens, not where to connect.
            let to = ep.replace("0.0.0.0", "THIS-HOST").replace("[::]", "THIS-HOST");
            eprintln!(
                "waiting for controller --area {area} over zenoh at {ep}; on its host run (with a copy of {}):\n  cosim participant --role controller --area {area} --transport zenoh --connect {to} --run {run} --scenario scenario.toml --out DIR",
                scenario.display()
            );
        }
        Ok((Some(router), vec![a; n]))
    }
}

/// Claim run id `run` on this machine: an exclusive lock on
/// `/dev/shm/cosim_<run>_claim` (the run's prefix, so it goes with the
/// run's other files), released by the kernel if this process dies. A
/// claim file removed and made anew by another run between our open and
/// our lock is caught by comparing it with what the path names now.
/// A claimed run id: the locked claim file, removed when the claim ends
/// (also when the run is refused after claiming, so a refused command
/// leaves nothing behind), while the lock is still held and only if the
/// path still names this claim's file.
struct RunClaim {
    file: std::fs::File,
    path: std::path::PathBuf,
}

impl Drop for RunClaim {
    fn drop(&mut self) {
        use std::os::unix::fs::MetadataExt as _;
        if let (Ok(mine), Ok(now)) = (self.file.metadata(), std::fs::metadata(&self.path))
            && mine.ino() == now.ino()
            && mine.dev() == now.dev()
        {
            let _ = std::fs::remove_file(&self.path);
        }
    }
}

fn claim_run_id(run: &str) -> Result<RunClaim, CliError> {
    use std::os::unix::fs::MetadataExt as _;
    let path = std::path::PathBuf::from(format!("/dev/shm/cosim_{run}_claim"));
    for _ in 0..100 {
        let f = std::fs::OpenOptions::new()
            .create(true)
            .truncate(false)
            .write(true)
            .open(&path)
            .map_err(|e| CliError::Run(format!("--run-id {run}: cannot claim it ({}: {e})", path.display())))?;
        match f.try_lock() {
            Ok(()) => {}
            Err(std::fs::TryLockError::WouldBlock) => {
                return Err(CliError::Run(format!(
                    "--run-id {run}: a run with this id is running (it holds {}); choose another id or let it finish",
                    path.display()
                )));
            }
            Err(std::fs::TryLockError::Error(e)) => {
                return Err(CliError::Run(format!("--run-id {run}: cannot claim it: {e}")));
            }
        }
        let mine = f.metadata()?;
        match std::fs::metadata(&path) {
            Ok(now) if now.ino() == mine.ino() && now.dev() == mine.dev() => return Ok(RunClaim { file: f, path }),
            _ => continue,
        }
    }
    Err(CliError::Run(format!("--run-id {run}: cannot claim it: {} keeps changing", path.display())))
}

/// Whether process `pid` is stopped (state T or t in /proc/PID/stat).
fn stopped(pid: u32) -> bool {
    std::fs::read_to_string(format!("/proc/{pid}/stat"))
        .ok()
        .and_then(|s| s.rsplit_once(") ").map(|(_, rest)| rest.starts_with('T') || rest.starts_with('t')))
        .unwrap_or(false)
}

/// The failure record participant `name` left in the staging folder (and
/// removed from it: the summary carries what it says).
/// A participant that stopped with a failure: whether it only followed
/// another's stop, who, what it said, the tick it was at, and its failure
/// record (None: a program that writes none, or was killed).
struct Stopped {
    followed: bool,
    who: String,
    text: String,
    tick: Option<u64>,
    record: Option<cosim::failure::Failure>,
}

fn failure_record(staging: &std::path::Path, name: &str) -> Option<cosim::failure::Failure> {
    let tag = match name {
        "plant-sim" => "plant".to_string(),
        "comm-emulator" => "emulator".to_string(),
        other => {
            let area = other.strip_prefix("controller --area ")?.split(' ').next()?;
            format!("controller{area}")
        }
    };
    let path = staging.join(cosim::failure::Failure::file_name(&tag));
    let text = std::fs::read_to_string(&path).ok()?;
    let _ = std::fs::remove_file(&path);
    serde_json::from_str(&text).ok()
}

/// The tick a participant was at when it stopped, from its message: "(I
/// was at tick N)" where it names another's stop, else its first "tick N".
fn own_tick_in(msg: &str) -> Option<u64> {
    match msg.split_once("(I was at tick ") {
        Some((_, rest)) => tick_in(&format!("tick {rest}")),
        None => tick_in(msg),
    }
}

/// The first "tick N" in a participant's message.
fn tick_in(msg: &str) -> Option<u64> {
    msg.split("tick ").skip(1).find_map(|rest| {
        let digits: String = rest.chars().take_while(|c| c.is_ascii_digit()).collect();
        digits.parse().ok()
    })
}

/// What a finished (or stopped) multi-process run's collection says.
pub struct Collected {
    pub verdict: String,
    /// Every tick ran and nothing failed.
    pub complete: bool,
    pub realtime: Option<serde_json::Value>,
}

/// Gather what the participants wrote into `dir` (trajectory, links,
/// modes, latency, real-time report, injections) into the same results
/// as the in-process runner's, marked incomplete after a failure.
#[allow(clippy::too_many_arguments)]
pub fn collect(
    dir: &ResultsDir,
    s: &cosim::scenario::Scenario,
    setup: &Setup,
    run: &str,
    participants: Vec<String>,
    failure: &Option<String>,
    stops: serde_json::Value,
    wall: f64,
    (cleaned, removed): (usize, usize),
    output: (u64, Option<u32>),
) -> Result<Collected, CliError> {
    // Collect what the participants wrote.
    let plant = PlantSide::new(setup)?;
    let mut r = RunResult::new(setup, &plant.plant);
    let read = |f: &str| std::fs::read_to_string(dir.path(f)).ok();
    if let Some(t) = read("trajectory.csv") {
        read_trajectory(&mut r, &t)?;
    }
    if let Some(l) = read("links.csv") {
        (r.link_counters, r.link_delays) = read_links_csv(&l)?;
    }
    let mut modes = Vec::new();
    for a in 1..=setup.areas.members.len() {
        if let Some(m) = read(&format!("modes_area{a}.csv")) {
            modes.extend(read_modes_csv(&m)?);
        }
        let _ = std::fs::remove_file(dir.path(&format!("modes_area{a}.csv")));
    }
    // External controllers' own compute times (cosim_sdk writes one ns
    // value per tick): the same histogram series a Rust controller writes.
    for a in 1..=setup.areas.members.len() {
        let name = format!("external_compute_ns_area{a}.txt");
        if let Some(t) = read(&name) {
            let mut rec = cosim::latency::Recorder::default();
            for (i, line) in t.lines().enumerate() {
                match line.trim().parse::<u64>() {
                    Ok(ns) => rec.record(&format!("controller_compute_area{a}"), "ns", ns),
                    Err(_) => {
                        cosim::note!("{name}:{}: not a compute time in ns ({line:?}); series left out", i + 1);
                        rec = Default::default();
                        break;
                    }
                }
            }
            rec.write(&dir.path("latency"))?;
            let _ = std::fs::remove_file(dir.path(&name));
        }
    }
    modes.sort_by_key(|&(k, g, _)| (k, g));
    r.mode_changes = modes;
    // Ctrl-C (or SIGTERM) of the orchestrator: the run ended at the
    // plant's last row, as an interrupted in-process run records it.
    if cosim::multi::stop_requested() && !r.t_s.is_empty() {
        r.interrupted_at = Some(r.t_s.len() as u64 - 1);
    }
    let loop_s: Option<f64> = read("loop_time_s.txt").and_then(|t| t.trim().parse().ok());
    let realtime: Option<serde_json::Value> = read("realtime.json").and_then(|t| serde_json::from_str(&t).ok());
    let injections: Vec<serde_json::Value> = read("injections.csv")
        .map(|t| {
            t.lines()
                .skip(1)
                .map(|l| {
                    let f = cosim::multi::csv_fields(l);
                    let num = |i: usize| f.get(i).and_then(|x| x.parse::<f64>().ok());
                    serde_json::json!({"tick": f.first().and_then(|x| x.parse::<u64>().ok()), "kind": f.get(1), "selector": f.get(2),
                        "n_links": f.get(3).and_then(|x| x.parse::<u64>().ok()), "extra_delay_ms": num(4), "loss": num(5),
                        "status": f.get(6), "reason": f.get(7).filter(|r| !r.is_empty()),
                        "value": num(8), "fields": f.get(9).filter(|r| !r.is_empty()),
                        "packet_bytes": f.get(10).and_then(|x| x.parse::<u64>().ok())})
                })
                .collect()
        })
        .unwrap_or_default();
    // Wake-ups: blocking waits and voluntary context switches (each one a
    // sleep and a wake-up) of every participant, per tick.
    let (mut blocked, mut voluntary, mut involuntary) = (0u64, 0u64, 0u64);
    // Per participant too (by its name), so a reader sees where each
    // wake-up of a tick goes.
    let mut by_participant: Vec<(String, u64, u64, serde_json::Map<String, serde_json::Value>)> = Vec::new();
    let ticks_run = r.t_s.len().max(1) as f64;
    if let Ok(entries) = std::fs::read_dir(dir.path("")) {
        for e in entries.flatten() {
            let name = e.file_name().to_string_lossy().into_owned();
            if let Some(id) = name.strip_prefix("waits_").and_then(|n| n.strip_suffix(".txt")) {
                let text = std::fs::read_to_string(e.path()).unwrap_or_default();
                let mut lines = text.lines();
                let v: Vec<u64> =
                    lines.next().unwrap_or_default().split_whitespace().filter_map(|x| x.parse().ok()).collect();
                // The second line: blocked waits by phase, "PLANT_OUT=n ...".
                let by_phase: serde_json::Map<String, serde_json::Value> = lines
                    .next()
                    .unwrap_or_default()
                    .split_whitespace()
                    .filter_map(|kv| kv.split_once('='))
                    .filter_map(|(k, n)| Some((k.to_string(), serde_json::json!(n.parse::<f64>().ok()? / ticks_run))))
                    .collect();
                if let [b, vol, inv] = v[..] {
                    blocked += b;
                    voluntary += vol;
                    involuntary += inv;
                    by_participant.push((participant_name(id), vol, b, by_phase));
                }
                let _ = std::fs::remove_file(e.path());
            }
        }
    }
    by_participant.sort_by(|a, b| a.0.cmp(&b.0));
    let wakeups_by_participant: serde_json::Map<String, serde_json::Value> = by_participant
        .iter()
        .map(|(who, vol, b, by_phase)| {
            (
                who.clone(),
                serde_json::json!({
                    "wakeups_per_tick": *vol as f64 / ticks_run,
                    "blocking_waits_per_tick": *b as f64 / ticks_run,
                    "blocking_waits_per_tick_by_phase": by_phase,
                }),
            )
        })
        .collect();
    // What each participant's real-time settings came to.
    let mut rt_setup = serde_json::Map::new();
    if let Ok(entries) = std::fs::read_dir(dir.path("")) {
        for e in entries.flatten() {
            let name = e.file_name().to_string_lossy().into_owned();
            if let Some(who) = name.strip_prefix("rtsetup_").and_then(|n| n.strip_suffix(".txt")) {
                let lines: Vec<String> =
                    std::fs::read_to_string(e.path()).unwrap_or_default().lines().map(String::from).collect();
                rt_setup.insert(who.to_string(), serde_json::json!(lines));
                let _ = std::fs::remove_file(e.path());
            }
        }
    }
    let _ = std::fs::remove_file(dir.path("realtime.json"));
    let _ = std::fs::remove_file(dir.path("progress.txt"));
    let _ = std::fs::remove_file(dir.path("loop_time_s.txt"));
    let _ = std::fs::remove_file(dir.path("links.csv.new"));
    let complete = failure.is_none() && r.t_s.len() as u64 == setup.n_ticks + 1;
    let runner = serde_json::json!({
        "mode": "multi-process (iceoryx2)",
        "run_id": run,
        "participants": participants,
        "complete": complete,
        "error": failure,
        "participant_stops": stops,
        "loop_wall_time_s": loop_s,
        "realtime": realtime,
        "injections": injections,
        "loop_steps_per_s": loop_s.map(|l| setup.n_ticks as f64 / l),
        "protocol": shared_types::PROTOCOL_VERSION,
        "participant_settings": rt_setup,
        "emulator_lookahead": setup.plant_links_have_lookahead(),
        "blocking_waits_per_tick": blocked as f64 / ticks_run,
        "wakeups_per_tick": voluntary as f64 / ticks_run,
        "wakeups_by_participant": wakeups_by_participant,
        "preemptions_per_tick": involuntary as f64 / ticks_run,
        "stale_nodes_cleaned": cleaned,
        "shared_memory_files_removed": removed,
    });
    let mut verdict = "incomplete run: no stability verdict".to_string();
    if !r.t_s.is_empty() {
        // Written beside and moved over the plant's file: a writer that
        // were still running would write into the old file, never into
        // this one.
        let mut f = dir.file("trajectory.csv.new")?;
        cosim::results::write_trajectory_with(&r, &mut f, output.0, output.1)
            .and_then(|_| std::io::Write::flush(&mut f))
            .map_err(|e| CliError::Run(format!("trajectory.csv: {e}")))?;
        drop(f);
        std::fs::rename(dir.path("trajectory.csv.new"), dir.path("trajectory.csv"))
            .map_err(|e| CliError::Run(format!("trajectory.csv: {e}")))?;
        let mut sum = summary_with(s, &r, wall, complete, runner);
        crate::report::note_saturation(&r);
        sum["latency"] = cosim::latency::summary_of_dir(&dir.path("latency"));
        if dir.path("latency").exists() {
            crate::bench::run_latency_png(&dir.path("latency"), &dir.path("latency.png"))?;
        }
        dir.write("summary.json", &(serde_json::to_string_pretty(&sum)? + "\n"))?;
        verdict = crate::report::verdict_text(&sum);
        crate::report::run_plots(dir, s, &r)?;
    } else {
        dir.write(
            "summary.json",
            &(serde_json::to_string_pretty(&serde_json::json!({"complete": false, "stable": null, "runner": runner}))
                .unwrap_or_default()
                + "\n"),
        )?;
    }
    Ok(Collected { verdict, complete, realtime })
}

/// How long `cosim recover` waits for the participants of a stopped run
/// to finish writing (they notice a dead orchestrator within 0.1 s and
/// write their parts; a hung one is killed by nobody, so the wait is bounded).
const RECOVER_WAIT: Duration = Duration::from_secs(30);

/// `cosim recover DIR`: finish the results of a multi-process run whose
/// orchestrator died and whose participants could not publish them (they
/// are in DIR's hidden staging folder): the same collection as at the end
/// of a run, marked incomplete, moved into DIR (or beside it, when DIR
/// holds a complete run's results). It waits for every participant still
/// writing, and refuses if one still writes after 30 s.
pub fn recover(args: &crate::RecoverArgs) -> Result<(), CliError> {
    let stranded: Vec<_> =
        crate::output::stranded_staging(&args.dir).into_iter().filter(|s| crate::output::recoverable(s)).collect();
    let Some(staging) = stranded.last() else {
        return Err(CliError::Run(format!("{}: no stopped run's results to recover next to it", args.dir.display())));
    };
    for other in &stranded[..stranded.len() - 1] {
        eprintln!("note: {} is older; run `cosim recover` again for it", other.display());
    }
    // The last participant may publish the results while we wait: then
    // the folder is gone (or emptied) when our turn comes.
    let published = || {
        CliError::Output(format!(
            "{}: the run's participants published its results meanwhile (marked incomplete); see {}",
            staging.display(),
            args.dir.display()
        ))
    };
    let Some(writers) = crate::output::wait_for_writers(staging, RECOVER_WAIT)? else {
        return Err(published());
    };
    if !crate::output::recoverable(staging) {
        return Err(published());
    }
    let (out, verdict, run) = publish(staging, &args.dir, args.force, "recovered by cosim recover", writers)?;
    cosim::say!("recovered run {run}: {verdict}; results (marked incomplete) in {}", out.display());
    Ok(())
}

/// A participant whose orchestrator died: the last one to finish writing
/// publishes the run's results, marked incomplete, as `cosim recover`
/// would (the others find the staging folder still held and leave it to
/// that one). Anything in the way (a new run writing into the folder)
/// leaves them for `cosim recover`, which the warning of every later run
/// into that folder names.
pub fn publish_orphaned(staging: &std::path::Path, me: &str) {
    let Some((target, _)) = crate::output::target_of_staging(staging) else { return };
    let writers = match crate::output::wait_for_writers(staging, Duration::ZERO) {
        Ok(Some(w)) => w,
        _ => return,
    };
    if !crate::output::recoverable(staging) {
        return;
    }
    let force = std::fs::read_to_string(staging.join("run.json"))
        .ok()
        .and_then(|t| serde_json::from_str::<serde_json::Value>(&t).ok())
        .and_then(|v| v["force"].as_bool())
        .unwrap_or(false);
    let how = format!("published by {me}, the last participant to stop");
    match publish(staging, &target, force, &how, writers) {
        Ok((out, _, run)) => eprintln!("{me}: run {run}'s results (marked incomplete) in {}", out.display()),
        Err(e) => eprintln!("{me}: could not publish the results ({e}); `cosim recover {}` does", target.display()),
    }
}

/// Collect a stopped run's staging folder into results marked incomplete
/// and move them in; `writers` is the exclusive hold on the staging folder
/// (no participant writes into it any more). Returns where they went, the
/// verdict and the run id.
fn publish(
    staging: &std::path::Path,
    target: &std::path::Path,
    force: bool,
    how: &str,
    writers: std::fs::File,
) -> Result<(std::path::PathBuf, String, String), CliError> {
    let scen = staging.join("scenario.toml");
    let s = load_scenario(Some(&scen)).map_err(|e| CliError::Run(format!("{}: {e}", staging.display())))?;
    let case = case_of(&s)?;
    let setup = Setup::new(&s, &case)?;
    let run: String = std::fs::read_to_string(staging.join("run.json"))
        .ok()
        .and_then(|t| serde_json::from_str::<serde_json::Value>(&t).ok())
        .and_then(|v| v["run_id"].as_str().map(String::from))
        .unwrap_or_default();
    let dir = ResultsDir::adopt(staging, target, force)?;
    let (mut cleaned, mut removed) = (0, 0);
    if !run.is_empty() {
        cleaned = clean_dead_nodes::<iceoryx2::prelude::ipc::Service>(&run);
        // An external controller may still be connected: its files stay
        // until it has gone (a later run with this id cleans them).
        if cosim::multi::live_nodes::<iceoryx2::prelude::ipc::Service>(&run).is_empty() {
            removed = remove_run_files(&run);
        }
    }
    let failure = Some(format!("the orchestrator (cosim run) stopped before it could finish the results; {how}"));
    let c = collect(
        &dir,
        &s,
        &setup,
        &run,
        vec![],
        &failure,
        serde_json::json!([]),
        f64::NAN,
        (cleaned, removed),
        (1, None),
    )?;
    let out = dir.commit_incomplete()?;
    drop(writers);
    Ok((out, c.verdict, run))
}
