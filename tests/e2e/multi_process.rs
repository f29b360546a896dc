//! `cosim run` across processes: the same results as --in-process, bit for
//! bit, and clean failure when a participant dies or hangs.

use crate::common::{cosim, repo_root, run_err, run_files_left, run_ok, same_files, scratch, summary, write_scenario};
use std::path::Path;
use std::time::{Duration, Instant};

/// No file of the run (named in its summary) is left in /dev/shm or in
/// iceoryx2's folder (/tmp/iceoryx2, node folders included).
fn assert_nothing_left(summary: &serde_json::Value) {
    let run = summary["runner"]["run_id"].as_str().unwrap();
    let left = crate::common::run_files_left(run);
    assert!(left.is_empty(), "files of run {run} left: {left:?}");
}

/// Determinism: every Table II fault, adaptive PFL with jittered, lossy
/// links, DiPFL scenario B (head references), the readings' relays between
/// scenario C heads, in-process and across processes.
#[test]
fn multi_process_equals_in_process_on_every_fault_case() {
    let dir = scratch("mp-determinism");
    let mut scenarios = Vec::new();
    for fc in 1..=4 {
        scenarios.push(write_scenario(
            &dir,
            &format!("adaptive{fc}"),
            &format!("name = \"a{fc}\"\nt_end_s = 1.5\nseed = {fc}\n[fault]\ncase = {fc}\n[links]\njitter = \"normal\"\njitter_ms = 20.0\nloss = 0.05\n"),
        ));
    }
    // Normal jitter can deliver a sample within its tick: the emulator
    // then takes the plant's frame first (the same-tick round); the others
    // have at least one tick of delay and the emulator works a tick ahead.
    let mut lookahead = vec![false; 4];
    for (name, body, ahead) in [
        ("dipfl-a", "[control]\nkind = \"distributed\"\nscenario = \"A\"\n[links]\nloss = 0.1\n", true),
        ("dipfl-b", "[control]\nkind = \"distributed\"\nscenario = \"B\"\n[links]\nloss = 0.1\n", true),
        ("dipfl-c", "[control]\nkind = \"distributed\"\nscenario = \"C\"\n", true),
        // The readings (docs/experiments.md): members silent; heads relaying
        // their areas' samples to each other, with the switching status.
        (
            "dipfl-b-heads",
            "[control]\nkind = \"distributed\"\nscenario = \"B\"\nb_actuators = \"heads\"\n[links]\nloss = 0.1\n",
            true,
        ),
        (
            "dipfl-c-communicated",
            "[control]\nkind = \"distributed\"\nscenario = \"C\"\nc_head_pa = \"communicated\"\ndipfl_law = \"feedback-linearized\"\n[links]\nloss = 0.1\n",
            true,
        ),
        ("uniform", "[links]\njitter = \"uniform\"\njitter_ms = 5.0\nactuation_delay_ms = 2.0\nloss = 0.05\n", true),
        ("zero-delay", "[control]\nkind = \"centralized\"\n[links]\nkind = \"constant\"\ndelay_ms = 0.0\n", false),
        ("controls", "controls = \"ne39\"\n[links]\nloss = 0.05\n", true),
    ] {
        scenarios.push(write_scenario(&dir, name, &format!("name = \"{name}\"\nt_end_s = 1.5\n{body}")));
        lookahead.push(ahead);
    }
    // A PSS/E case as PSS/E runs it: GENROU machines, exciters, governors
    // and stabilizers from its DYR file (no model or controls key: the
    // defaults follow the file); and the same with controls = "none" said,
    // which the participants must read back as said.
    let data = crate::common::repo_root().join("plant-sim/tests/data");
    let first_raw = scenarios.len();
    for (name, controls) in [("raw-dyr", ""), ("raw-none", "controls = \"none\"\n")] {
        let body = format!(
            "name = \"{name}\"\nt_end_s = 1.5\ncase = \"raw:{},{}\"\n{controls}[links]\nloss = 0.05\n",
            data.join("ne39.raw").display(),
            data.join("ne39_pss.dyr").display()
        );
        scenarios.push(write_scenario(&dir, name, &body));
        lookahead.push(true);
    }
    // Static exciters (EXST1, ESST1A, ESST3A) and IEEEG1/HYGOV governors;
    // and GENSAL (G10 of ne39_genrou.dyr) in the closed loop.
    for (name, dyr, controls) in [("raw-static", "ne39_static.dyr", "dyr"), ("raw-gensal", "ne39_genrou.dyr", "none")] {
        let body = format!(
            "name = \"{name}\"\nt_end_s = 1.5\ncase = \"raw:{},{}\"\nmodel = \"dyr\"\ncontrols = \"{controls}\"\n[links]\nloss = 0.05\n",
            data.join("ne39.raw").display(),
            data.join(dyr).display()
        );
        scenarios.push(write_scenario(&dir, name, &body));
        lookahead.push(true);
    }
    for (i, sc) in scenarios.iter().enumerate() {
        let a = dir.join(format!("in{i}"));
        let b = dir.join(format!("mp{i}"));
        run_ok(cosim().arg("run").arg("--in-process").arg(sc).arg("--out").arg(&a));
        // A generous deadline: the test suite loads both cores.
        run_ok(cosim().arg("run").arg(sc).arg("--out").arg(&b).args(["--timeout-ms", "10000"]));
        same_files(&a, &b);
        let s: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(b.join("summary.json")).unwrap()).unwrap();
        assert_eq!(s["runner"]["complete"], true);
        assert_eq!(s["runner"]["emulator_lookahead"], lookahead[i], "{}", sc.display());
        let t: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(a.join("summary.json")).unwrap()).unwrap();
        assert_eq!(s["mode_changes"], t["mode_changes"]);
        if i == first_raw || i == first_raw + 1 {
            let resolved = std::fs::read_to_string(b.join("scenario.toml")).unwrap();
            let header = std::fs::read_to_string(b.join("trajectory.csv")).unwrap();
            let header = header.lines().next().unwrap();
            assert!(resolved.contains("model = \"dyr\""), "{resolved}");
            if i == first_raw {
                assert!(resolved.contains("controls = \"dyr\"") && header.contains("efd_pu_G1"), "{resolved}");
            } else {
                assert!(resolved.contains("controls = \"none\"") && !header.contains("efd_pu_"), "{resolved}");
            }
        }
        // Nothing of the run is left in shared memory.
        assert_nothing_left(&s);
    }
}

/// Find the pid of a participant of the run writing into `out_marker`.
fn participant_pid(role_area: &[&str], out_marker: &str) -> Option<u32> {
    for e in std::fs::read_dir("/proc").ok()?.flatten() {
        let Ok(pid) = e.file_name().to_string_lossy().parse::<u32>() else { continue };
        let Ok(cmd) = std::fs::read(e.path().join("cmdline")) else { continue };
        let args: Vec<String> = cmd.split(|b| *b == 0).map(|a| String::from_utf8_lossy(a).into_owned()).collect();
        if args.iter().any(|a| a == "participant")
            && role_area.iter().all(|w| args.iter().any(|a| a == w))
            && args.iter().any(|a| a.contains(out_marker))
        {
            return Some(pid);
        }
    }
    None
}

fn signal(pid: u32, sig: &str) {
    let _ =
        std::process::Command::new("kill").args([sig, &pid.to_string()]).stderr(std::process::Stdio::null()).status();
}

fn fails_cleanly_when(sig: &str, marker: &str, expect: &[&str]) {
    fails_cleanly_role(sig, marker, &["controller", "2"], expect);
}

fn fails_cleanly_role(sig: &str, marker: &str, role: &[&str], expect: &[&str]) {
    let dir = scratch(marker);
    let sc = write_scenario(&dir, "long", "name = \"long\"\nt_end_s = 120.0\n");
    let out = dir.join(marker);
    let child = cosim()
        .arg("run")
        .arg(&sc)
        .arg("--out")
        .arg(&out)
        .arg("--timeout-ms")
        .arg("500")
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    let start = Instant::now();
    let pid = loop {
        if let Some(p) = participant_pid(role, marker) {
            break p;
        }
        assert!(start.elapsed() < Duration::from_secs(20), "{role:?} never started");
        std::thread::sleep(Duration::from_millis(20));
    };
    // The run is under way: the plant has written some of its trajectory
    // (a condition, not a pause: a loaded machine may take long to get here).
    crate::common::wait_until("the plant writes 20 rows", Duration::from_secs(60), || {
        crate::common::entries_with(&dir, ".partial-").first().is_some_and(|st| {
            std::fs::read_to_string(dir.join(st).join("trajectory.csv")).is_ok_and(|t| t.lines().count() > 20)
        })
    });
    signal(pid, sig);
    let t_kill = Instant::now();
    let o = child.wait_with_output().unwrap();
    let stopped_after = t_kill.elapsed();
    if sig == "-STOP" {
        signal(pid, "-KILL");
    }
    assert!(!o.status.success());
    let err = String::from_utf8_lossy(&o.stderr);
    for w in expect {
        assert!(err.contains(w), "stderr lacks '{w}': {err}");
    }
    assert!(stopped_after < Duration::from_secs(5), "stopped only after {stopped_after:?}");
    // Results so far are kept and marked incomplete; nothing is left behind.
    let s: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap();
    assert_eq!(s["runner"]["complete"], false);
    let traj = std::fs::read_to_string(out.join("trajectory.csv")).unwrap();
    assert!(traj.lines().count() > 10);
    // The emulator's files are on disk as the run goes: kept whoever died.
    for f in ["links.csv", "injections.csv"] {
        assert!(out.join(f).is_file(), "{f} missing");
    }
    // A killed participant says nothing: its peers name the tick, which
    // must be the run's (lockstep: every participant is within a tick of
    // the plant, whose last row is the last tick it finished).
    if sig == "-KILL" {
        let named = err
            .split("at tick ")
            .nth(1)
            .and_then(|r| r.split(|c: char| !c.is_ascii_digit()).next())
            .and_then(|n| n.parse::<i64>().ok())
            .unwrap_or_else(|| panic!("no tick named: {err}"));
        let last_row = traj.lines().count() as i64 - 2;
        assert!(
            (named - last_row).abs() <= 2,
            "named tick {named}, the trajectory's last row is tick {last_row}: {err}"
        );
    }
    // Each participant that stopped says why as data (its failure record),
    // not only in words: the followers of a kill say they followed, at the
    // tick they were at, and no record is left in the results.
    if sig == "-KILL" {
        let stops = s["runner"]["participant_stops"].as_array().unwrap();
        let followers: Vec<_> = stops.iter().filter(|x| x["followed_another"] == true).collect();
        assert!(!followers.is_empty(), "{stops:?}");
        for f in &followers {
            assert_eq!(f["from"], "its failure record", "{f}");
            assert!(["followed_stop", "peer_died"].contains(&f["kind"].as_str().unwrap()), "{f}");
            assert!(f["tick"].as_u64().is_some(), "{f}");
        }
        let killed: Vec<_> = stops.iter().filter(|x| x["followed_another"] == false).collect();
        assert_eq!(killed.len(), 1, "{stops:?}");
        assert_eq!(killed[0]["from"], "its error output", "a killed process writes no record: {}", killed[0]);
        assert!(
            std::fs::read_dir(out).unwrap().flatten().all(|e| !e.file_name().to_string_lossy().starts_with("failure_"))
        );
    }
    assert_nothing_left(&s);
    assert!(participant_pid(&["participant"], marker).is_none(), "a participant outlived the run");
}

#[test]
fn killed_participant_stops_the_run() {
    fails_cleanly_when("-KILL", "mp-kill", &["controller --area 2", "killed", "at tick"]);
}

/// A hung participant (stopped, alive) is found by the deadline of its peer,
/// which names it and the tick.
#[test]
fn hung_participant_is_reported_by_its_peer() {
    fails_cleanly_when("-STOP", "mp-hang", &["controller --area 2", "for tick", "hung"]);
}

#[test]
fn multi_process_bad_scenario_fails_before_spawning() {
    let dir = scratch("mp-bad");
    let sc = write_scenario(&dir, "bad", "[control]\nkind = \"telepathy\"\n");
    let e = run_err(cosim().arg("run").arg(&sc).arg("--out").arg(dir.join("r")));
    assert!(e.contains("control.kind = 'telepathy'"), "{e}");
    assert!(!dir.join("r").exists());
}

/// Real time: the run is paced, keeps going on a loaded machine (two busy
/// threads here), and reports its achieved real-time factor and late inputs.
/// Nothing is asserted about speed: the figures are reported, not judged.
#[test]
fn realtime_run_reports_its_pacing_under_load() {
    let dir = scratch("mp-realtime");
    let sc = write_scenario(&dir, "rt", "name = \"rt\"\nt_end_s = 2.0\n");
    let stop = std::sync::Arc::new(std::sync::atomic::AtomicBool::new(false));
    let hogs: Vec<_> = (0..2)
        .map(|_| {
            let stop = stop.clone();
            std::thread::spawn(move || {
                let mut x = 0u64;
                while !stop.load(std::sync::atomic::Ordering::Relaxed) {
                    x = x.wrapping_mul(6364136223846793005).wrapping_add(1);
                }
                x
            })
        })
        .collect();
    let out = dir.join("r");
    let o = run_ok(
        cosim().arg("run").arg(&sc).args(["--realtime=4"]).arg("--out").arg(&out).args(["--timeout-ms", "10000"]),
    );
    stop.store(true, std::sync::atomic::Ordering::Relaxed);
    for h in hogs {
        let _ = h.join();
    }
    let said = String::from_utf8_lossy(&o.stdout);
    assert!(said.contains("achieved real-time factor"));
    // Real time is paced by the clock, not lockstep: said so.
    assert!(said.contains("processes paced at real time x4") && !said.contains("lockstep"), "{said}");
    let s: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap();
    let rt = &s["runner"]["realtime"];
    assert_eq!(rt["speed_requested"], 4.0);
    assert!(rt["real_time_factor_achieved"].as_f64().unwrap() > 0.0);
    assert_eq!(rt["ticks"], 2000.0);
    assert!(rt["inputs_late"].as_u64().is_some());
    assert_eq!(s["runner"]["complete"], true);
    assert_eq!(s["latency"]["tick_start_lateness"]["count"], 2001);
    // Lockstep determinism is not promised in real time; the physics ran every tick.
    assert_eq!(std::fs::read_to_string(out.join("trajectory.csv")).unwrap().lines().count(), 2002);
}

/// Live injection: the shipped scripts run; every injection is logged with
/// its tick; an outage injected at tick k shows in the link counters from
/// then on (one drop per tick it lasted, plus what was in flight); the DoS
/// ramp makes the adaptive controller fall back to local control.
#[test]
fn live_injection_scripts_are_logged_and_take_effect() {
    let dir = scratch("mp-inject");
    let examples = crate::common::repo_root().join("cosim/scenarios/examples");
    let run_script = |name: &str, out: &Path| {
        let o = std::process::Command::new("bash")
            .arg(examples.join(name))
            .arg(out)
            .env("COSIM", env!("CARGO_BIN_EXE_cosim"))
            .output()
            .unwrap();
        assert!(o.status.success(), "{name}: {}", String::from_utf8_lossy(&o.stderr));
        let s: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap();
        s
    };
    let out = dir.join("outage");
    let s = run_script("periodic-outage.sh", &out);
    let inj = s["runner"]["injections"].as_array().unwrap();
    assert_eq!(inj.len(), 12, "{inj:?}");
    let tick = |i: usize| inj[i]["tick"].as_u64().unwrap();
    // G6's start and stop are the 1st and 3rd of each cycle of four.
    let down: u64 = (0..3).map(|c| tick(4 * c + 2) - tick(4 * c)).sum();
    let links = std::fs::read_to_string(out.join("links.csv")).unwrap();
    let g6 = links.lines().find(|l| l.starts_with("meas:G6->centre")).unwrap();
    let dropped: u64 = g6.split(',').nth(4).unwrap().parse().unwrap();
    assert!(dropped >= down && dropped <= down + 3 * 20, "dropped {dropped}, down for {down} ticks");
    let out = dir.join("dos");
    let s = run_script("live-dos-ramp.sh", &out);
    assert_eq!(s["runner"]["injections"].as_array().unwrap().len(), 6);
    let local_during_dos =
        s["mode_changes"].as_array().unwrap().iter().any(|m| m["gen"] == "G1" && m["mode"] == "local");
    assert!(local_during_dos, "{}", s["mode_changes"]);
}

/// The Python controller example (examples/python, iceoryx2 from PyPI)
/// replaces area 2's controller; the run equals the all-Rust one bit for
/// bit. Needs Python with iceoryx2 0.10 (COSIM_PYTHON, default python3);
/// .ci/run installs it (and fails when it cannot). Where it is missing the
/// build marks this test ignored, so `cargo test` says so in its listing.
#[test]
#[cfg_attr(no_python_iceoryx2, ignore = "python3 has no iceoryx2 module (pip install iceoryx2==0.10.0)")]
fn python_external_controller_equals_the_rust_one() {
    let python = std::env::var("COSIM_PYTHON").unwrap_or_else(|_| "python3".into());
    let have =
        std::process::Command::new(&python).args(["-c", "import iceoryx2"]).output().is_ok_and(|o| o.status.success());
    assert!(have, "{python} has no iceoryx2 module (pip install iceoryx2==0.10.0)");
    let dir = scratch("mp-python");
    let sc = write_scenario(
        &dir,
        "dec",
        "name = \"dec\"\nt_end_s = 1.5\n[control]\nkind = \"decentralized\"\n[links]\nloss = 0.1\n",
    );
    let info = run_ok(cosim().args(["external-info", "--area", "2"]).arg(&sc));
    let info_path = dir.join("info.json");
    std::fs::write(&info_path, &info.stdout).unwrap();
    let run_id = format!("py{}", std::process::id());
    let ext = dir.join("ext");
    let orchestrator = cosim()
        .arg("run")
        .arg(&sc)
        .args(["--external-controller", "2", "--run-id", &run_id, "--timeout-ms", "10000"])
        .arg("--out")
        .arg(&ext)
        .spawn()
        .unwrap();
    let py = std::process::Command::new(&python)
        .arg(crate::common::repo_root().join("examples/python/decentralized_controller.py"))
        .args(["--run", &run_id, "--info"])
        .arg(&info_path)
        .output()
        .unwrap();
    let o = orchestrator.wait_with_output().unwrap();
    assert!(py.status.success(), "python: {}", String::from_utf8_lossy(&py.stderr));
    assert!(o.status.success());
    let rust = dir.join("rust");
    run_ok(cosim().arg("run").arg(&sc).arg("--out").arg(&rust).args(["--timeout-ms", "10000"]));
    same_files(&ext, &rust);
}

#[test]
fn bad_multi_process_requests_fail_clearly() {
    let dir = scratch("mp-badreq");
    // (an earlier version left such a file; start without it)
    for e in std::fs::read_dir("/dev/shm").unwrap().flatten() {
        if e.file_name().to_string_lossy().starts_with("cosim_nosuchrun42_") {
            let _ = std::fs::remove_file(e.path());
        }
    }
    let e = run_err(cosim().args(["inject", "--run", "nosuchrun42", "--links", "all", "--outage", "start"]));
    assert!(e.contains("no run 'nosuchrun42' is running"), "{e}");
    assert!(
        !std::fs::read_dir("/dev/shm")
            .unwrap()
            .flatten()
            .any(|e| e.file_name().to_string_lossy().contains("nosuchrun42")),
        "an injection into an unknown run left a shared-memory file"
    );
    let e = run_err(cosim().args(["inject", "--run", "x", "--links", "all", "--dos", "start", "--loss", "2"]));
    assert!(e.contains("--loss 2"), "{e}");
    let e = run_err(cosim().args(["run", "--external-controller", "9"]).arg("--out").arg(dir.join("r")));
    assert!(e.contains("--external-controller 9"), "{e}");
    let e = run_err(cosim().args(["run", "--run-id", "bad id!"]).arg("--out").arg(dir.join("r")));
    assert!(e.contains("--run-id 'bad id!'"), "{e}");
    assert!(!dir.join("r").exists());
}

/// A controller factory that threads can share.
type SyncFactory<'f> = dyn Fn(
        &controllers::agent::AreaSetup,
    ) -> Result<Box<dyn controllers::agent::AreaController + Send>, cosim::error::Error>
    + Sync
    + 'f;

/// Run every participant as a thread of this process over iceoryx2's
/// `local` service, each area's controller from `factory`; the plant and
/// the emulator write their parts into `dir`.
fn run_local_threads(setup: &cosim::runner::Setup, dir: &Path, run_prefix: &str, factory: &SyncFactory<'_>) {
    use cosim::lockstep::{run_controller_with, run_emulator, run_plant};
    use cosim::multi::Ctx;
    use iceoryx2::prelude::local::Service as Local;
    let ctx = Ctx {
        run_id: format!("{run_prefix}{}", std::process::id()),
        timeout: std::time::Duration::from_secs(20),
        join: std::time::Duration::from_secs(30),
        out: dir.to_path_buf(),
        realtime: None,
        wait: cosim::multi::Wait::Block,
        net: Default::default(),
    };
    let areas = setup.areas.members.len();
    std::thread::scope(|sc| {
        let ctx = &ctx;
        let handles: Vec<_> =
            [sc.spawn(|| run_plant::<Local>(setup, ctx)), sc.spawn(|| run_emulator::<Local>(setup, ctx))]
                .into_iter()
                .chain((0..areas).map(|a| sc.spawn(move || run_controller_with::<Local>(setup, ctx, a, factory))))
                .collect();
        for h in handles {
            h.join().unwrap().unwrap();
        }
    });
    // What the orchestrator does after a run: the run's files go (the
    // emulator's links file included), and nothing of it is left.
    cosim::multi::remove_run_files(&ctx.run_id);
    let left = crate::common::run_files_left(&ctx.run_id);
    assert!(left.is_empty(), "left behind: {left:?}");
}

/// The same participant code over iceoryx2's `local` service variant, each
/// participant a thread of this process: the protocol alone, without
/// processes, gives the in-process runner's results bit for bit.
#[test]
fn participants_over_the_local_service_equal_in_process() {
    use cosim::results::write_trajectory;
    use cosim::runner::{Setup, paper_controller, run_in_process};
    let dir = scratch("mp-local");
    let mut s = cosim::scenario::Scenario { t_end_s: 1.0, ..Default::default() };
    s.links.jitter = "uniform".into();
    s.links.jitter_ms = 5.0;
    let case = plant_sim::Case::ne39();
    let setup = Setup::new(&s, &case).unwrap();
    run_local_threads(&setup, &dir, "loc", &|a| paper_controller(&setup, a));
    let r = run_in_process(&s, &case).unwrap();
    let mut want = Vec::new();
    write_trajectory(&r, &mut want).unwrap();
    assert!(std::fs::read(dir.join("trajectory.csv")).unwrap() == want, "trajectory differs");
    let links = cosim::results::links_csv(&r.link_names, &r.link_counters, &r.link_delays);
    assert_eq!(std::fs::read_to_string(dir.join("links.csv")).unwrap(), links);
}

/// `cosim bench lockstep --json` reports every figure under its documented
/// key (the figures themselves are measurements, not judged here).
#[test]
fn bench_lockstep_reports_its_figures() {
    let o = run_ok(cosim().args(["bench", "lockstep", "--t-end", "1", "--repeat", "1", "--rounds", "200", "--json"]));
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    for key in [
        "in_process_steps_per_s",
        "multi_process_steps_per_s",
        "ping_pong_rtt_p50_us",
        "ipc_per_step_round_trips",
        "wakeups_per_tick",
        "loop_latency_p50_us",
        "loop_latency_p99_us",
    ] {
        assert!(v[key].as_f64().is_some_and(|x| x.is_finite() && x > 0.0), "{key}: {}", v[key]);
    }
    // Wake-ups per participant: the six processes, summing to the total.
    let by = v["wakeups_by_participant"].as_object().unwrap();
    let mut names: Vec<&str> = by.keys().map(String::as_str).collect();
    names.sort();
    assert_eq!(
        names,
        [
            "comm-emulator",
            "controller area 1",
            "controller area 2",
            "controller area 3",
            "controller area 4",
            "plant-sim"
        ],
        "{v}"
    );
    let sum: f64 = by.values().map(|x| x.as_f64().unwrap()).sum();
    let total = v["wakeups_per_tick"].as_f64().unwrap();
    assert!((sum - total).abs() < 1e-9 * total.max(1.0), "{sum} vs {total}");
    // And where each one's waits go, by phase.
    let by_phase = &v["blocking_waits_by_participant_and_phase"];
    assert!(by_phase["plant-sim"].as_str().unwrap().starts_with("INPUTS "), "{by_phase}");
    assert!(by_phase["comm-emulator"].as_str().unwrap().contains("PLANT_OUT "), "{by_phase}");
    // The same figures over zenoh, next to a bare zenoh ping-pong.
    for key in ["multi_process_steps_per_s", "ping_pong_rtt_p50_us", "loop_latency_p50_us", "loop_latency_p99_us"] {
        let x = &v["zenoh"][key];
        assert!(x.as_f64().is_some_and(|x| x.is_finite() && x > 0.0), "zenoh {key}: {x}");
    }
    let e = run_err(cosim().args(["bench", "lockstep", "--t-end", "1e9"]));
    assert!(e.contains("--t-end"), "{e}");
}

/// `cosim bench lockstep --helics`: HELICS's 3-federate loop measured in
/// the same invocation, printed beside ours (the ratios are ours over
/// it); a Python without helics is refused, saying how to get it.
#[test]
#[cfg_attr(no_python_helics, ignore = "python3 has no helics package (pip install helics)")]
fn bench_lockstep_runs_helics_beside_ours() {
    let python = std::env::var("COSIM_PYTHON").unwrap_or_else(|_| "python3".into());
    let o = run_ok(
        cosim()
            .args(["bench", "lockstep", "--t-end", "1", "--repeat", "1", "--rounds", "200", "--json"])
            .args(["--helics", "--python", &python]),
    );
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    let h = &v["helics"];
    let f = |x: &serde_json::Value| x.as_f64().filter(|x| x.is_finite() && *x > 0.0).unwrap_or_else(|| panic!("{h}"));
    let ours = f(&v["multi_process_steps_per_s"]);
    let three = f(&h["ours_3_processes_steps_per_s"]);
    // Both readings of HELICS's loop, each with its ratios.
    for shape in ["strict", "pipelined"] {
        let helics = f(&h[shape]["steps_per_s"]);
        assert!((f(&h[shape]["ours_6_processes_over_helics"]) - ours / helics).abs() < 1e-9 * ours / helics, "{h}");
        assert!((f(&h[shape]["ours_3_processes_over_helics"]) - three / helics).abs() < 1e-9 * three / helics, "{h}");
    }
    assert_eq!(h["core"], "ipc");
    // HELICS's ipc core leaves its queues in /dev/shm; the loop removes its own.
    let left: Vec<String> = std::fs::read_dir("/dev/shm")
        .unwrap()
        .flatten()
        .map(|e| e.file_name().to_string_lossy().into_owned())
        .filter(|n| n.starts_with("cosimbench") && n.contains("_core_"))
        .collect();
    assert!(left.is_empty(), "HELICS's queues left in /dev/shm: {left:?}");
    assert!(h["version"].as_str().unwrap().starts_with('3'), "{h}");
    let e = run_err(cosim().args(["bench", "lockstep", "--helics", "--python", "/nonexistent/python3"]));
    assert!(e.contains("cannot import helics") && e.contains("pip install helics"), "{e}");
}

/// Counted wake-ups: the plant sleeps once a tick, until the last of the
/// four controllers' inputs is in (each controller's frame used to wake
/// it: 1.4-1.6 times a tick); the results are those of one process.
#[test]
fn the_plant_is_woken_once_per_tick() {
    let dir = scratch("mp-fanin");
    let sc = write_scenario(&dir, "fanin", "name = \"fanin\"\nt_end_s = 2.0\n");
    let run = format!("fanin{}", std::process::id());
    let procs = dir.join("procs");
    run_ok(cosim().arg("run").arg(&sc).args(["--run-id", &run, "--timeout-ms", "20000", "--out"]).arg(&procs));
    let v = summary(&procs);
    let by = &v["runner"]["wakeups_by_participant"];
    let plant = by["plant-sim"]["blocking_waits_per_tick"].as_f64().unwrap();
    // At most one sleep a tick, but for a rare 100 ms wait slice on a loaded machine.
    assert!(plant <= 1.05, "the plant slept {plant} times a tick: {by}");
    // Where the waits go, by phase: the plant waits for inputs only.
    let phases = by["plant-sim"]["blocking_waits_per_tick_by_phase"].as_object().unwrap();
    assert_eq!(phases.keys().collect::<Vec<_>>(), ["INPUTS"], "{by}");
    assert!((phases["INPUTS"].as_f64().unwrap() - plant).abs() < 1e-12, "{by}");
    // A controller sleeps about once a tick for its deliveries and the
    // plant's frame together (the centre's, area 1, also for its round
    // with the emulator).
    for a in 1..=4 {
        let w = by[format!("controller area {a}")]["blocking_waits_per_tick"].as_f64().unwrap();
        assert!(w > 0.0 && (a == 1 || w <= 1.25), "area {a}: {by}");
    }
    assert!(run_files_left(&run).is_empty(), "{:?}", run_files_left(&run));
    let one = dir.join("one");
    run_ok(cosim().arg("run").arg(&sc).arg("--in-process").arg("--out").arg(&one));
    same_files(&procs, &one);
}

/// A hung plant (SIGSTOP) is named; the trajectory it had written so far
/// is kept (it goes to disk as the run goes).
#[test]
fn hung_plant_keeps_its_trajectory() {
    fails_cleanly_role("-STOP", "mp-stopped-plant", &["plant"], &["plant-sim", "hung"]);
}

/// A hung emulator is named as the hung one, not the controller that
/// waited for it.
#[test]
fn hung_emulator_is_named() {
    fails_cleanly_role("-STOP", "mp-stopped-emu", &["emulator"], &["comm-emulator", "hung"]);
}

/// A killed emulator is named at the tick the run reached, and its
/// links.csv and injections.csv (streamed) are kept.
#[test]
fn killed_emulator_keeps_its_files() {
    fails_cleanly_role("-KILL", "mp-killed-emu", &["emulator"], &["comm-emulator", "killed", "at tick"]);
}

/// A user's law (the PI example) through the controller interface gives
/// the same results in one process and as participants (threads over the
/// local service) in lockstep.
#[test]
fn a_users_law_runs_the_same_in_process_and_across_participants() {
    use crate::pi_deadband_example::PiDeadband;
    use cosim::results::write_trajectory;
    use cosim::runner::{Setup, run_in_process_with};
    let dir = scratch("mp-user-law");
    let s = cosim::scenario::Scenario { t_end_s: 1.0, ..Default::default() };
    let case = plant_sim::Case::ne39();
    let setup = Setup::new(&s, &case).unwrap();
    let factory =
        |a: &controllers::agent::AreaSetup| -> Result<Box<dyn controllers::agent::AreaController + Send>, cosim::error::Error> {
            Ok(Box::new(PiDeadband::new(a)))
        };
    run_local_threads(&setup, &dir, "usr", &factory);
    let r = run_in_process_with(&s, &case, &factory).unwrap();
    let mut want = Vec::new();
    write_trajectory(&r, &mut want).unwrap();
    assert!(std::fs::read(dir.join("trajectory.csv")).unwrap() == want, "trajectory differs");
    // The law acted: not the uncontrolled run.
    assert!(r.u_pu.iter().flatten().any(|&u| u != 0.0));
}

/// `--external-command` starts an area's controller from the user's
/// command and supervises it: here the Rust participant started as if it
/// were the user's program gives the all-Rust results, even when it first
/// writes far more to stderr than a pipe holds (it used to block there and
/// hang the run); a command that fails stops the run naming it and what
/// it said.
#[test]
fn external_command_runs_and_is_supervised() {
    let dir = scratch("mp-extcmd");
    let sc = write_scenario(&dir, "s", "name = \"s\"\nt_end_s = 1.0\n");
    let a = dir.join("all-rust");
    run_ok(cosim().arg("run").arg(&sc).arg("--out").arg(&a).args(["--timeout-ms", "10000"]));
    let b = dir.join("ext");
    let parts = dir.join("ext-parts");
    let cmd = format!(
        "sh -c 'yes noise | head -c 300000 >&2; exec {} participant --role controller --area {{area}} --run {{run}} --scenario {{scenario}} --timeout-ms 10000 --out {}'",
        env!("CARGO_BIN_EXE_cosim"),
        parts.display()
    );
    run_ok(
        cosim()
            .arg("run")
            .arg(&sc)
            .args(["--external-controller", "2", "--external-command", &cmd, "--timeout-ms", "10000", "--out"])
            .arg(&b),
    );
    for f in ["trajectory.csv", "links.csv"] {
        assert!(std::fs::read(a.join(f)).unwrap() == std::fs::read(b.join(f)).unwrap(), "{f} differs");
    }
    let e = run_err(
        cosim()
            .arg("run")
            .arg(&sc)
            .args(["--external-controller", "3", "--external-command", "sh -c 'echo my law broke >&2; exit 3'"])
            .arg("--out")
            .arg(dir.join("broken")),
    );
    assert!(e.contains("controller --area 3 (external)") && e.contains("my law broke"), "{e}");
    let e = run_err(cosim().arg("run").arg(&sc).args(["--external-command", "true"]).arg("--out").arg(dir.join("x")));
    assert!(e.contains("--external-command"), "{e}");
    // Its output is kept in the results, both streams, and it is given the
    // run's timeouts.
    let talk = "sh -c 'echo out $COSIM_TIMEOUT_MS $COSIM_JOIN_TIMEOUT_S; echo err-line >&2; exit 3'";
    let logged = dir.join("logged");
    run_err(
        cosim()
            .arg("run")
            .arg(&sc)
            .args(["--external-controller", "3", "--external-command", talk, "--timeout-ms", "700"])
            .args(["--join-timeout-s", "5", "--out"])
            .arg(&logged),
    );
    let log = |f: &str| std::fs::read_to_string(logged.join("logs").join(f)).unwrap();
    assert_eq!(log("controller_area3.stdout"), "out 700 5\n");
    assert_eq!(log("controller_area3.stderr"), "err-line\n");
}

/// The join window: an external controller that never joins is named,
/// after `--join-timeout-s` (not the per-tick timeout), and nothing of the
/// run is left; the window is bounded.
#[test]
fn a_controller_that_never_joins_is_named_after_the_join_window() {
    let dir = scratch("mp-nojoin");
    let sc = write_scenario(&dir, "s", "t_end_s = 1.0\n");
    let run = format!("nojoin{}", std::process::id());
    let t0 = Instant::now();
    let e = run_err(
        cosim()
            .arg("run")
            .arg(&sc)
            .args(["--external-controller", "2", "--run-id", &run, "--timeout-ms", "200", "--join-timeout-s", "2"])
            .arg("--out")
            .arg(dir.join("o")),
    );
    assert!(
        e.contains(&format!("controller --area 2 (external) never joined run {run}")) && e.contains("--join-timeout-s"),
        "{e}"
    );
    assert!(t0.elapsed() >= Duration::from_secs(2), "gave up before the join window");
    let left = crate::common::run_files_left(&run);
    assert!(left.is_empty(), "{left:?}");
    for bad in ["0", "-1", "nan", "1e9"] {
        let e =
            run_err(cosim().arg("run").arg(&sc).arg(format!("--join-timeout-s={bad}")).arg("--out").arg(dir.join("b")));
        assert!(e.contains("--join-timeout-s"), "{bad}: {e}");
    }
}

/// An external controller started well after the run (later than the
/// per-tick timeout) joins within the join window and the run equals the
/// all-Rust one; one started with a run id no run has says so and leaves
/// nothing behind.
#[test]
#[cfg_attr(no_python_iceoryx2, ignore = "python3 has no iceoryx2 module (pip install iceoryx2==0.10.0)")]
fn a_late_python_controller_joins_and_a_wrong_run_id_is_named() {
    let python = std::env::var("COSIM_PYTHON").unwrap_or_else(|_| "python3".into());
    let dir = scratch("mp-late");
    let sc = write_scenario(&dir, "dec", "t_end_s = 1.0\n[control]\nkind = \"decentralized\"\n");
    let info = run_ok(cosim().args(["external-info", "--area", "2"]).arg(&sc));
    let info_path = dir.join("info.json");
    std::fs::write(&info_path, &info.stdout).unwrap();
    let run = format!("late{}", std::process::id());
    let late = dir.join("late");
    let orchestrator = cosim()
        .arg("run")
        .arg(&sc)
        .args(["--external-controller", "2", "--run-id", &run, "--timeout-ms", "300"])
        .arg("--out")
        .arg(&late)
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    // The other controllers are waiting for tick 0 (their wait notes are
    // written after 100 ms), then the controller comes 5 timeouts later.
    crate::common::wait_until("the run waits", Duration::from_secs(60), || {
        std::fs::read_dir("/dev/shm")
            .unwrap()
            .flatten()
            .any(|e| e.file_name().to_string_lossy().starts_with(&format!("cosim_{run}_waiting_")))
    });
    std::thread::sleep(Duration::from_millis(1500));
    let py = std::process::Command::new(&python)
        .arg(crate::common::repo_root().join("examples/python/decentralized_controller.py"))
        .args(["--run", &run, "--info"])
        .arg(&info_path)
        .output()
        .unwrap();
    let o = orchestrator.wait_with_output().unwrap();
    assert!(py.status.success(), "python: {}", String::from_utf8_lossy(&py.stderr));
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let rust = dir.join("rust");
    run_ok(cosim().arg("run").arg(&sc).arg("--out").arg(&rust));
    same_files(&late, &rust);
    // A wrong run id: the SDK says no such run is running, and cleans up.
    let wrong = format!("wrong{}", std::process::id());
    let o = std::process::Command::new(&python)
        .arg(crate::common::repo_root().join("examples/python/pfl_controller.py"))
        .args(["--run", &wrong, "--join-s", "1", "--timeout-s", "0.2", "--info"])
        .arg(&info_path)
        .env("PYTHONPATH", crate::common::repo_root().join("python"))
        .output()
        .unwrap();
    let e = String::from_utf8_lossy(&o.stderr);
    assert!(!o.status.success() && e.contains(&format!("no run '{wrong}' is running")), "{e}");
    let left = crate::common::run_files_left(&wrong);
    assert!(left.is_empty(), "{left:?}");
}

/// The Python SDK (python/cosim_sdk) and examples/python/pfl_controller.py:
/// DiPFL scenarios A, B and C with lossy links, the Python laws as area 1
/// and as area 2, and the default adaptive scenario with the Python
/// central controller (area 1, through `cosim network-model`), give
/// trajectory.csv and links.csv byte-identical to the all-Rust run; the
/// Python compute times land in the run's latency histograms.
#[test]
#[cfg_attr(no_python_iceoryx2, ignore = "python3 has no iceoryx2 module (pip install iceoryx2==0.10.0)")]
fn python_sdk_laws_equal_the_rust_ones() {
    let python = std::env::var("COSIM_PYTHON").unwrap_or_else(|_| "python3".into());
    let root = crate::common::repo_root();
    let dir = scratch("mp-python-sdk");
    let mut cases: Vec<(String, String, Vec<&str>)> = ["A", "B", "C"]
        .iter()
        .map(|sc| {
            (
                format!("d{sc}"),
                format!(
                    "name = \"d{sc}\"\nt_end_s = 1.5\n[control]\nkind = \"distributed\"\nscenario = \"{sc}\"\n[links]\nloss = 0.1\n"
                ),
                vec!["1", "2"],
            )
        })
        .collect();
    cases.push(("adaptive".into(), "name = \"ad\"\nt_end_s = 1.5\n[links]\nloss = 0.1\n".into(), vec!["1"]));
    // The readings the example implements: the feedback-linearized first
    // level, and scenario B with only the heads acting.
    cases.push((
        "readings".into(),
        "name = \"rd\"\nt_end_s = 1.5\n[control]\nkind = \"distributed\"\nscenario = \"B\"\ndipfl_law = \"feedback-linearized\"\nb_actuators = \"heads\"\n[links]\nloss = 0.1\n".into(),
        vec!["1", "2"],
    ));
    for (name, text, areas) in cases {
        let scen = write_scenario(&dir, &name, &text);
        let rust = dir.join(format!("rust-{name}"));
        run_ok(cosim().arg("run").arg(&scen).args(["--timeout-ms", "10000", "--out"]).arg(&rust));
        for area in areas {
            let info = dir.join(format!("info-{name}-{area}.json"));
            let o = run_ok(cosim().args(["external-info", "--area", area]).arg(&scen));
            std::fs::write(&info, &o.stdout).unwrap();
            let py = dir.join(format!("py-{name}-{area}"));
            let cmd = format!(
                "{python} {} --run {{run}} --info {} --scenario {{scenario}}",
                root.join("examples/python/pfl_controller.py").display(),
                info.display()
            );
            run_ok(
                cosim()
                    .arg("run")
                    .arg(&scen)
                    .args(["--external-controller", area, "--external-command", &cmd, "--timeout-ms", "10000", "--out"])
                    .arg(&py)
                    .env("PYTHONPATH", root.join("python")),
            );
            same_files(&rust, &py);
            let sum: serde_json::Value =
                serde_json::from_str(&std::fs::read_to_string(py.join("summary.json")).unwrap()).unwrap();
            let n = &sum["latency"][format!("controller_compute_area{area}")]["count"];
            assert_eq!(n.as_u64(), Some(1501), "{name} area {area}: {n}");
        }
    }
}

/// An external controller that sends a wrong digest, a NaN, a generator
/// of another area, a header that miscounts its records, or nothing, stops
/// the run with a message naming it (tests/e2e/python/bad_controller.py).
#[test]
#[cfg_attr(no_python_iceoryx2, ignore = "python3 has no iceoryx2 module (pip install iceoryx2==0.10.0)")]
fn bad_external_frames_are_refused_by_name() {
    let python = std::env::var("COSIM_PYTHON").unwrap_or_else(|_| "python3".into());
    let root = crate::common::repo_root();
    let dir = scratch("mp-python-bad");
    let scen = write_scenario(&dir, "s", "name = \"s\"\nt_end_s = 1.0\n");
    let info = dir.join("info.json");
    std::fs::write(&info, run_ok(cosim().args(["external-info", "--area", "2"]).arg(&scen)).stdout).unwrap();
    for (mode, says) in [
        ("digest", "runs another scenario"),
        ("nan", "rejected"),
        ("generator", "generator: 999"),
        ("count", "says 3 records and holds 2"),
        ("silent", "silent"),
    ] {
        let cmd = format!(
            "{python} {} {mode} --run {{run}} --info {}",
            root.join("tests/e2e/python/bad_controller.py").display(),
            info.display()
        );
        let e = run_err(
            cosim()
                .arg("run")
                .arg(&scen)
                .args(["--external-controller", "2", "--external-command", &cmd, "--timeout-ms", "3000", "--out"])
                .arg(dir.join(mode))
                .env("PYTHONPATH", root.join("python")),
        );
        assert!(e.contains("controller --area 2") && e.contains(says), "{mode}: {e}");
    }
}

/// Study events in a scenario (`[[event]]`) and on `cosim run --event`:
/// the same results in one process and across processes, the same as
/// each other, unchanged before the first event; the resolved
/// scenario.toml keeps them (and replays); a bad one is refused before any
/// process starts, naming it.
#[test]
fn study_events_run_alike_in_one_process_and_across_processes() {
    let dir = scratch("mp-events");
    let body = "t_end_s = 2.0\n\n[[event]]\nat_s = 1.2\nkind = \"close\"\nbranch = \"17-18\"\n\n[[event]]\nat_s = 1.5\nkind = \"load\"\nbus = 16\nfactor = 0.9\n\n[[event]]\nat_s = 1.7\nkind = \"trip-gen\"\ngenerator = \"G7\"\n";
    let sc = write_scenario(&dir, "events", body);
    let (a, b) = (dir.join("in"), dir.join("mp"));
    run_ok(cosim().arg("run").arg("--in-process").arg(&sc).arg("--out").arg(&a));
    run_ok(cosim().arg("run").arg(&sc).arg("--out").arg(&b));
    same_files(&a, &b);
    // summary.json lists every event with its time, and the tripped
    // generator; G7 leaves the verdict from 1.7 s (its settle time null).
    for d in [&a, &b] {
        let s = crate::common::summary(d);
        let ev: Vec<(f64, String)> = s["events"]
            .as_array()
            .unwrap()
            .iter()
            .map(|e| (e["t_s"].as_f64().unwrap(), e["event"].as_str().unwrap().to_string()))
            .collect();
        assert_eq!(ev.len(), 6, "{ev:?}");
        assert_eq!(ev[5], (1.7, "trip generator G7".to_string()), "{ev:?}");
        assert_eq!(s["tripped_generators"], serde_json::json!([{"gen": "G7", "t_s": 1.7}]));
        let per = &s["stability_time_s"]["per_generator"];
        assert!(per[6]["settle_s"].is_null() && per[0]["settle_s"].is_number(), "{per}");
    }
    let c = dir.join("cli");
    run_ok(
        cosim()
            .args(["run", "--in-process", "--t-end", "2", "--event", "1.2:close:17-18", "--event", "1.5:load:16:0.9"])
            .args(["--event", "1.7:trip-gen:G7"])
            .arg("--out")
            .arg(&c),
    );
    same_files(&a, &c);
    let plain = dir.join("plain");
    run_ok(cosim().args(["run", "--in-process", "--t-end", "2", "--out"]).arg(&plain));
    let (x, y) = (
        std::fs::read_to_string(plain.join("trajectory.csv")).unwrap(),
        std::fs::read_to_string(a.join("trajectory.csv")).unwrap(),
    );
    // Line k + 1 is tick k: every tick before the reclosing at tick 1200.
    assert!(x.lines().take(1201).eq(y.lines().take(1201)), "a tick before the first event changed");
    assert!(x != y, "the events changed nothing");
    let replay = dir.join("replay");
    run_ok(cosim().arg("run").arg("--in-process").arg(c.join("scenario.toml")).arg("--out").arg(&replay));
    same_files(&c, &replay);
    for (bad, want) in [
        ("[[event]]\nat_s = 0.7\nkind = \"trip\"\nbranch = \"17-18\"\n", "open already"),
        ("[[event]]\nat_s = 1.0\nkind = \"fault\"\nbus = 999\n", "bus 999"),
        ("[[event]]\nat_s = 1.0\nkind = \"trip\"\nbranch = \"1-2\"\nfactr = 2\n", "factr"),
        ("[[event]]\nat_s = 1.0\nkind = \"trip-gen\"\ngenerator = \"G12\"\n", "no generator G12"),
    ] {
        let p = write_scenario(&dir, "bad", &format!("t_end_s = 2.0\n{bad}"));
        let out = dir.join("bad-out");
        let e = run_err(cosim().arg("run").arg(&p).arg("--out").arg(&out));
        assert!(e.contains(want), "{bad}: {e}");
        assert!(!out.join("summary.json").exists());
    }
}

/// `cosim bench python` reports the loop latency of both runs, says
/// "same" for the shipped script (the built-in laws), and for a script
/// with another law says its trajectory differs by design, not as a defect.
#[test]
#[cfg_attr(no_python_iceoryx2, ignore = "python3 has no iceoryx2 module (pip install iceoryx2==0.10.0)")]
fn bench_python_reports_loop_latency_and_other_laws() {
    let python = std::env::var("COSIM_PYTHON").unwrap_or_else(|_| "python3".into());
    let dir = scratch("benchpy");
    let shipped = repo_root().join("examples/python/pfl_controller.py");
    let law = std::fs::read_to_string(&shipped).unwrap();
    let local = "u[g] = -self.alpha[g] * dw\n";
    assert!(law.contains(local), "the shipped script changed: update this test");
    let other = dir.join("half_gain.py");
    std::fs::write(&other, law.replacen(local, "u[g] = -0.5 * self.alpha[g] * dw\n", 1)).unwrap();
    let bench = |script: &std::path::Path, json: bool| {
        let mut c = cosim();
        c.current_dir(repo_root()).args(["bench", "python", "--areas", "3", "--t-end", "1.5", "--python", &python]);
        c.arg("--script").arg(script);
        if json {
            c.arg("--json");
        }
        run_ok(&mut c)
    };
    let j: serde_json::Value = serde_json::from_slice(&bench(&shipped, true).stdout).unwrap();
    assert_eq!(j["script_is_the_built_in_law"], true);
    assert_eq!(j["areas"][0]["identical_results"], true, "{j}");
    for key in ["p50", "p99"] {
        assert!(j["rust_loop_latency_us"][key].as_f64().unwrap() > 0.0, "{j}");
        assert!(j["areas"][0]["python_loop_latency_us"][key].as_f64().unwrap() > 0.0, "{j}");
    }
    let o = bench(&other, false);
    let text = String::from_utf8_lossy(&o.stdout);
    assert!(text.contains("loop p50") && text.contains("differs"), "{text}");
    assert!(text.contains("may differ from the built-in one by design") && !text.contains("DIFFERS"), "{text}");
}

/// examples/rust-participant, a program of its own (its own crate, built
/// against the cosim library as a user's would be), joins a run as area
/// 3's controller: with the paper's laws the results are the all-Rust
/// run's byte for byte; with its own law each of its generators' inputs
/// follow that law from the trajectory; bad arguments are named.
#[test]
#[cfg_attr(
    no_rust_participant,
    ignore = "examples/rust-participant is not built (cargo build --release --manifest-path examples/rust-participant/Cargo.toml --target-dir target)"
)]
fn a_rust_participant_of_ones_own_joins_a_run() {
    let exe = repo_root().join("target/release/rust-participant");
    let dir = scratch("mp-rust-participant");
    let sc = write_scenario(&dir, "s", "name = \"s\"\nt_end_s = 1.5\n");
    let (rust, paper, own) = (dir.join("rust"), dir.join("paper"), dir.join("own"));
    run_ok(cosim().arg("run").arg(&sc).arg("--out").arg(&rust));
    let with = |mode: &str, out: &Path| {
        let cmd = format!("{} {mode} --run {{run}} --scenario {{scenario}} --area {{area}}", exe.display());
        run_ok(
            cosim()
                .arg("run")
                .arg(&sc)
                .args(["--external-controller", "3", "--external-command", &cmd, "--out"])
                .arg(out),
        )
    };
    with("--paper", &paper);
    same_files(&rust, &paper);
    with("", &own);
    let info: serde_json::Value =
        serde_json::from_slice(&run_ok(cosim().args(["external-info", "--area", "3"]).arg(&sc)).stdout).unwrap();
    let text = std::fs::read_to_string(own.join("trajectory.csv")).unwrap();
    let mut lines = text.lines();
    let header: Vec<&str> = lines.next().unwrap().split(',').collect();
    let rows: Vec<Vec<f64>> = lines.map(|l| l.split(',').map(|v| v.parse().unwrap()).collect()).collect();
    let activate = info["activate_tick"].as_u64().unwrap() as usize;
    let gens = info["generators"].as_array().unwrap();
    assert!(!gens.is_empty());
    let mut acted = false;
    for g in gens {
        let name = g["name"].as_str().unwrap();
        let (alpha, cap) = (g["alpha_pu"].as_f64().unwrap(), g["ess_capacity_pu"].as_f64().unwrap());
        let col = |p: &str| header.iter().position(|h| *h == format!("{p}_{name}")).unwrap();
        let (w, u) = (col("omega_pu"), col("u_pu"));
        for (k, r) in rows[..rows.len() - 1].iter().enumerate() {
            let dev = r[w] - 1.0;
            let e = if dev.abs() <= 1e-4 { 0.0 } else { dev - 1e-4 * dev.signum() };
            let want = if k < activate { 0.0 } else { (-alpha * e).clamp(-cap, cap) };
            assert!(
                (r[u] - want).abs() <= 1e-9 * want.abs().max(1.0),
                "{name} row {k}: u {} vs the law's {want}",
                r[u]
            );
            acted |= want != 0.0;
        }
    }
    assert!(acted, "the law never acted: the test proves nothing");
    assert_eq!(crate::common::summary(&own)["complete"], true);
    // Bad arguments: named, non-zero exit.
    for (args, says) in
        [(&["--run", "x", "--area", "3"][..], "--scenario FILE"), (&["--bogus"][..], "--bogus: unknown option")]
    {
        let o = std::process::Command::new(&exe).args(args).output().unwrap();
        assert!(!o.status.success());
        assert!(String::from_utf8_lossy(&o.stderr).contains(says), "{}", String::from_utf8_lossy(&o.stderr));
    }
}

/// Bus voltage and frequency columns in `run`, in one process and across
/// processes byte for byte, named and in the units asked: `--columns
/// voltage,frequency --frequency-unit hz --column-names bus` (or the
/// scenario's `[output]`) gives `f_hz_B39_1` = omega x 60, `v_pu_B<bus>`
/// and `f_hz_B<bus>` (60 Hz at tick 0); the bus voltages equal `simulate`'s
/// for the same plant; a bad `[output]` value is refused by key.
#[test]
fn run_writes_bus_voltage_and_frequency_columns_in_the_units_asked() {
    let dir = scratch("mp-columns");
    let opts = ["--columns", "voltage,frequency", "--frequency-unit", "hz", "--column-names", "bus"];
    let base = ["run", "--t-end", "1", "--set", "control.kind=none"];
    let (a, b) = (dir.join("in"), dir.join("mp"));
    run_ok(cosim().args(base).arg("--in-process").args(opts).arg("--out").arg(&a));
    run_ok(cosim().args(base).args(opts).arg("--out").arg(&b));
    same_files(&a, &b);
    let text = std::fs::read_to_string(a.join("trajectory.csv")).unwrap();
    let header: Vec<&str> = text.lines().next().unwrap().split(',').collect();
    let col = |name: &str| header.iter().position(|h| *h == name).unwrap_or_else(|| panic!("no {name} in {header:?}"));
    // NE-39's G1 is the unit at bus 39, machine id 1.
    let (f_g1, v30, f30) = (col("f_hz_B39_1"), col("v_pu_B30"), col("f_hz_B30"));
    assert!(!header.iter().any(|h| h.starts_with("omega_pu")), "{header:?}");
    assert_eq!(header.iter().filter(|h| h.starts_with("v_pu_B")).count(), 39);
    let rows: Vec<Vec<f64>> =
        text.lines().skip(1).map(|l| l.split(',').map(|x| x.parse().unwrap()).collect()).collect();
    assert_eq!(rows[0][f30], 60.0, "a bus's frequency at tick 0 is nominal");
    // The fault at 0.5 s moves bus 30's frequency away from 60 Hz.
    assert!(rows.iter().any(|r| (r[f30] - 60.0).abs() > 0.05));
    // The same run in pu: f_hz_B39_1 is its speed times 60.
    let pu = dir.join("pu");
    run_ok(cosim().args(base).arg("--in-process").args(["--columns", "voltage"]).arg("--out").arg(&pu));
    let text_pu = std::fs::read_to_string(pu.join("trajectory.csv")).unwrap();
    let h_pu: Vec<&str> = text_pu.lines().next().unwrap().split(',').collect();
    let w_g1 = h_pu.iter().position(|h| *h == "omega_pu_G1").unwrap();
    let v30_pu = h_pu.iter().position(|h| *h == "v_pu_B30").unwrap();
    for (r, l) in rows.iter().zip(text_pu.lines().skip(1)) {
        let q: Vec<f64> = l.split(',').map(|x| x.parse().unwrap()).collect();
        assert_eq!(r[f_g1], q[w_g1] * 60.0);
        assert_eq!(r[v30], q[v30_pu]);
    }
    // simulate's bus voltages for the same plant, the same numbers.
    let sim = dir.join("sim");
    run_ok(cosim().args(["simulate", "--t-end", "1", "--columns", "voltage", "--out"]).arg(&sim));
    let text_sim = std::fs::read_to_string(sim.join("trajectory.csv")).unwrap();
    let h_sim: Vec<&str> = text_sim.lines().next().unwrap().split(',').collect();
    let v30_sim = h_sim.iter().position(|h| *h == "v_pu_B30").unwrap();
    for (r, l) in rows.iter().zip(text_sim.lines().skip(1)) {
        let q: Vec<f64> = l.split(',').map(|x| x.parse().unwrap()).collect();
        assert_eq!(r[v30], q[v30_sim]);
    }
    // The scenario's [output] gives the same file; a bad value names its key.
    let sc = write_scenario(
        &dir,
        "out",
        "t_end_s = 1.0\n[control]\nkind = \"none\"\n[output]\ncolumns = [\"voltage\", \"frequency\"]\nfrequency_unit = \"hz\"\ncolumn_names = \"bus\"\n",
    );
    let c = dir.join("scenario");
    run_ok(cosim().arg("run").arg("--in-process").arg(&sc).arg("--out").arg(&c));
    assert_eq!(std::fs::read_to_string(c.join("trajectory.csv")).unwrap(), text);
    let bad = write_scenario(&dir, "bad", "[output]\nfrequency_unit = \"rad/s\"\n");
    let err = run_err(cosim().arg("run").arg("--in-process").arg(&bad).arg("--out").arg(dir.join("bad")));
    assert!(err.contains("output.frequency_unit = 'rad/s'"), "{err}");
    assert!(!dir.join("bad").exists());
}
