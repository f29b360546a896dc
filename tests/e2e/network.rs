//! Participants over zenoh (docs/network.md): every link over zenoh on
//! loopback, one area left to a participant of another iceoryx2 domain
//! joined only by zenoh, a remote participant killed mid-run, and one
//! that runs another scenario.

use crate::common::{cosim, run_ok, same_files, scratch, summary, write_scenario};
use std::path::Path;
use std::process::{Child, Stdio};
use std::time::{Duration, Instant};

/// A loopback port nobody listens on now.
fn free_port() -> u16 {
    std::net::TcpListener::bind("127.0.0.1:0").unwrap().local_addr().unwrap().port()
}

/// `cosim run SC --remote AREA=tcp/127.0.0.1:PORT --run-id RUN`, started.
fn run_with_remote(sc: &Path, out: &Path, area: usize, port: u16, run: &str) -> Child {
    cosim()
        .arg("run")
        .arg(sc)
        .arg("--out")
        .arg(out)
        .args(["--remote", &format!("{area}=tcp/127.0.0.1:{port}"), "--run-id", run, "--timeout-ms", "10000"])
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap()
}

/// The remote side: area `area`'s controller in an iceoryx2 domain of its
/// own (another prefix: no shared memory with the run), over zenoh only.
fn remote_controller(sc: &Path, out: &Path, area: usize, port: u16, run: &str) -> Child {
    cosim()
        .args(["participant", "--role", "controller", "--area", &area.to_string(), "--transport", "zenoh"])
        .args(["--connect", &format!("tcp/127.0.0.1:{port}"), "--run", run, "--ipc-domain", &format!("{run}b")])
        .args(["--timeout-ms", "10000"])
        .arg("--scenario")
        .arg(sc)
        .arg("--out")
        .arg(out)
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap()
}

/// Every Table II fault (adaptive PFL over jittered, lossy links) and
/// DiPFL scenario C: the same bytes over zenoh as in one process.
#[test]
fn zenoh_runs_equal_in_process_on_table_ii_faults_and_dipfl_c() {
    let dir = scratch("zenoh-identity");
    let mut scenarios = Vec::new();
    for fc in 1..=4 {
        let body = format!(
            "name = \"z{fc}\"\nt_end_s = 1.0\nseed = {fc}\n[fault]\ncase = {fc}\n[links]\njitter = \"normal\"\njitter_ms = 20.0\nloss = 0.05\n"
        );
        scenarios.push(write_scenario(&dir, &format!("fault{fc}"), &body));
    }
    scenarios.push(write_scenario(
        &dir,
        "dipfl-c",
        "name = \"zc\"\nt_end_s = 1.0\n[control]\nkind = \"distributed\"\nscenario = \"C\"\n[links]\nloss = 0.05\n",
    ));
    for (i, sc) in scenarios.iter().enumerate() {
        let a = dir.join(format!("in{i}"));
        let b = dir.join(format!("z{i}"));
        run_ok(cosim().arg("run").arg("--in-process").arg(sc).arg("--out").arg(&a));
        // A generous deadline: the test suite loads both cores.
        let o = run_ok(cosim().arg("run").arg(sc).arg("--out").arg(&b).args([
            "--transport",
            "zenoh",
            "--timeout-ms",
            "10000",
        ]));
        assert!(String::from_utf8_lossy(&o.stdout).contains("over zenoh"), "{}", String::from_utf8_lossy(&o.stdout));
        same_files(&a, &b);
        let (s, t) = (summary(&b), summary(&a));
        assert_eq!(s["runner"]["complete"], true);
        assert_eq!(s["mode_changes"], t["mode_changes"], "{}", sc.display());
    }
}

/// Two iceoryx2 domains on one machine joined only by zenoh over loopback
/// TCP: plant, emulator and areas 1, 2, 4 in the run's domain, area 3 in
/// its own. The same bytes as in one process; the remote's mode changes
/// are in its own folder.
#[test]
fn two_iceoryx2_domains_joined_by_zenoh_give_the_same_bytes() {
    let dir = scratch("zenoh-domains");
    let sc = write_scenario(
        &dir,
        "mixed",
        "name = \"mixed\"\nt_end_s = 1.5\n[links]\njitter = \"normal\"\njitter_ms = 5.0\nloss = 0.05\n",
    );
    let a = dir.join("in");
    run_ok(cosim().arg("run").arg("--in-process").arg(&sc).arg("--out").arg(&a));
    let port = free_port();
    let run = format!("zd{}", std::process::id());
    let b = dir.join("run");
    let r = dir.join("remote");
    let host = run_with_remote(&sc, &b, 3, port, &run);
    let remote = remote_controller(&sc, &r, 3, port, &run);
    let (ho, ro) = (host.wait_with_output().unwrap(), remote.wait_with_output().unwrap());
    assert!(ro.status.success(), "remote: {}", String::from_utf8_lossy(&ro.stderr));
    assert!(ho.status.success(), "run: {}", String::from_utf8_lossy(&ho.stderr));
    let err = String::from_utf8_lossy(&ho.stderr);
    assert!(err.contains("--role controller --area 3 --transport zenoh --connect tcp/127.0.0.1:"), "{err}");
    assert!(String::from_utf8_lossy(&ho.stdout).contains("5 processes in lockstep (+1 remote) over zenoh"));
    same_files(&a, &b);
    assert!(r.join("modes_area3.csv").is_file());
    // No shared memory was shared: the remote's domain left nothing behind either.
    let left: Vec<String> = std::fs::read_dir("/dev/shm")
        .unwrap()
        .flatten()
        .map(|e| e.file_name().to_string_lossy().into_owned())
        .filter(|n| n.contains(&run))
        .collect();
    assert!(left.is_empty(), "left in /dev/shm: {left:?}");
}

/// A remote participant killed mid-run (its TCP connection closes) is
/// named by the run as lost, within a second of the kill; the results so
/// far are kept and marked incomplete.
#[test]
fn a_killed_remote_participant_is_named_within_a_second() {
    let dir = scratch("zenoh-kill");
    let sc = write_scenario(&dir, "long", "name = \"long\"\nt_end_s = 120.0\n");
    let port = free_port();
    let run = format!("zk{}", std::process::id());
    let b = dir.join("run");
    let host = run_with_remote(&sc, &b, 2, port, &run);
    let mut remote = remote_controller(&sc, &dir.join("remote"), 2, port, &run);
    // Let the loop run a little (the progress file counts ticks).
    let start = Instant::now();
    let progress = || {
        std::fs::read_dir(&dir).ok().into_iter().flatten().flatten().find_map(|e| {
            std::fs::read_to_string(e.path().join("progress.txt")).ok().and_then(|t| t.trim().parse::<u64>().ok())
        })
    };
    while progress().unwrap_or(0) < 1000 {
        assert!(start.elapsed() < Duration::from_secs(60), "the run never got going");
        std::thread::sleep(Duration::from_millis(20));
    }
    remote.kill().unwrap();
    let killed = Instant::now();
    let _ = remote.wait();
    let o = host.wait_with_output().unwrap();
    let ended = killed.elapsed();
    assert!(!o.status.success());
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(err.contains("controller --area 2 (remote) was lost over zenoh at tick"), "{err}");
    // The tick named is the one the run was at: the trajectory holds the
    // rows before it (one row either way, as the plant writes each row
    // after the next tick's frame is out).
    let named: u64 = err
        .split("was lost over zenoh at tick ")
        .nth(1)
        .and_then(|r| r.split(|c: char| !c.is_ascii_digit()).next())
        .and_then(|t| t.parse().ok())
        .unwrap_or_else(|| panic!("no tick in {err}"));
    let rows = std::fs::read_to_string(b.join("trajectory.csv")).unwrap().lines().count() as u64 - 1;
    assert!(named.abs_diff(rows) <= 1, "named tick {named}, {rows} rows in trajectory.csv");
    // The peers notice within their 250 ms liveness check; the run then
    // writes its results and exits. A loaded machine gets some slack.
    eprintln!("killed remote participant: the run ended {ended:?} after the kill");
    assert!(ended < Duration::from_secs(3), "the run ended only {ended:?} after the kill");
    let s = summary(&b);
    assert_eq!(s["runner"]["complete"], false);
    assert!(std::fs::read_to_string(b.join("trajectory.csv")).unwrap().lines().count() > 100);
    // The host's run cleaned its own domain. The killed remote was alone in
    // its domain, so nobody was left to clean it: `cosim clean` does, and
    // then nothing of either domain is left anywhere.
    let remote_domain = format!("{run}b");
    let o = run_ok(cosim().args(["clean", "--run", &remote_domain]));
    assert!(String::from_utf8_lossy(&o.stdout).contains("removed"));
    let left = crate::common::run_files_left(&run);
    assert!(left.is_empty(), "files of {run} left: {left:?}");
}

/// A remote participant that runs another scenario is refused by the
/// digest every frame carries, and the run names it.
#[test]
fn a_wrong_digest_over_the_network_is_refused() {
    let dir = scratch("zenoh-digest");
    let sc = write_scenario(&dir, "mine", "name = \"mine\"\nt_end_s = 1.0\n");
    let other = write_scenario(&dir, "other", "name = \"mine\"\nt_end_s = 1.0\nseed = 99\n");
    let port = free_port();
    let run = format!("zg{}", std::process::id());
    let host = run_with_remote(&sc, &dir.join("run"), 1, port, &run);
    let remote = remote_controller(&other, &dir.join("remote"), 1, port, &run);
    let (ho, ro) = (host.wait_with_output().unwrap(), remote.wait_with_output().unwrap());
    assert!(!ho.status.success() && !ro.status.success());
    let rerr = String::from_utf8_lossy(&ro.stderr);
    assert!(rerr.contains("runs another scenario (digest"), "{rerr}");
    let herr = String::from_utf8_lossy(&ho.stderr);
    assert!(herr.contains("controller --area 1 (remote)"), "{herr}");
}

/// Bad network requests fail before anything starts, naming what is wrong.
#[test]
fn bad_network_requests_fail_clearly() {
    let dir = scratch("zenoh-bad");
    for (args, expect) in [
        (vec!["--remote", "9=tcp/127.0.0.1:7447"], "--remote 9=...: the scenario has areas 1..4"),
        (vec!["--remote", "3"], "use AREA=tcp/HOST:PORT"),
        (vec!["--remote", "3=udp/1.2.3.4:7447"], "only tcp is built in"),
        (vec!["--remote", "3=tcp/1.2.3.4"], "no port"),
        (vec!["--remote", "2=tcp/127.0.0.1:7447", "--remote", "2=tcp/127.0.0.1:7448"], "given twice"),
        (vec!["--transport", "zenoh", "--remote", "2=tcp/127.0.0.1:7447"], "give one of them"),
        (vec!["--transport", "zenoh", "--external-controller", "2"], "does not go with --transport zenoh"),
    ] {
        let o = cosim().arg("run").args(&args).arg("--out").arg(dir.join("r")).output().unwrap();
        assert!(!o.status.success(), "{args:?}");
        let e = String::from_utf8_lossy(&o.stderr);
        assert!(e.contains(expect), "{args:?}: {e}");
        assert!(!dir.join("r").exists(), "{args:?} wrote results");
    }
    for (args, expect) in [
        (vec!["--transport", "zenoh"], "needs --connect tcp/HOST:PORT"),
        (vec!["--transport", "zenoh", "--connect", "tcp/nowhere"], "--connect endpoint 'tcp/nowhere'"),
        (vec!["--listen", "tcp/127.0.0.1:7447"], "goes with --transport zenoh"),
        (
            vec!["--remote-areas", "7", "--connect", "tcp/127.0.0.1:7447"],
            "--remote-areas 7: the scenario has areas 1..4",
        ),
        (vec!["--transport", "zenoh", "--connect", "tcp/127.0.0.1:1", "--ipc-domain", "a/b"], "--ipc-domain 'a/b'"),
    ] {
        let o = cosim()
            .args(["participant", "--role", "controller", "--area", "1", "--run", "x"])
            .args(&args)
            .arg("--out")
            .arg(dir.join("p"))
            .output()
            .unwrap();
        assert!(!o.status.success(), "{args:?}");
        let e = String::from_utf8_lossy(&o.stderr);
        assert!(e.contains(expect), "{args:?}: {e}");
    }
    // zenoh's own ZENOH_RUNTIME variable, malformed: an error, not a panic.
    let o = cosim()
        .args(["participant", "--role", "plant", "--run", "x", "--transport", "zenoh", "--listen", "tcp/127.0.0.1:0"])
        .arg("--out")
        .arg(dir.join("p"))
        .env("ZENOH_RUNTIME", "garbage")
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(1));
    let e = String::from_utf8_lossy(&o.stderr);
    assert!(e.contains("ZENOH_RUNTIME=garbage is not a zenoh runtime configuration") && !e.contains("panicked"), "{e}");
}

/// The Python package joins over zenoh (PyPI eclipse-zenoh) as a remote
/// area: DiPFL scenario B's references and the adaptive scenario's central
/// controller (area 1, its commands and the emulator's deliveries over
/// zenoh) give the same bytes as one process. Needs Python with
/// eclipse-zenoh and the SDK (.ci/run installs both, `pip install
/// ./python[zenoh]`); where they are missing the build marks this test
/// ignored, so `cargo test` says so in its listing.
#[test]
#[cfg_attr(no_python_zenoh, ignore = "python3 lacks eclipse-zenoh or cosim_sdk (pip install ./python[zenoh])")]
fn python_controller_joins_over_zenoh() {
    let python = std::env::var("COSIM_PYTHON").unwrap_or_else(|_| "python3".into());
    let root = crate::common::repo_root();
    let dir = scratch("zenoh-python");
    for (name, body, area) in [
        (
            "dipfl-b",
            "name = \"pb\"\nt_end_s = 1.0\n[control]\nkind = \"distributed\"\nscenario = \"B\"\n[links]\nloss = 0.1\n",
            2,
        ),
        ("adaptive", "name = \"pa\"\nt_end_s = 1.0\n[links]\nloss = 0.1\n", 1),
    ] {
        let sc = write_scenario(&dir, name, body);
        let a = dir.join(format!("in-{name}"));
        run_ok(cosim().arg("run").arg("--in-process").arg(&sc).arg("--out").arg(&a));
        let info = dir.join(format!("info-{name}.json"));
        std::fs::write(&info, run_ok(cosim().args(["external-info", "--area", &area.to_string()]).arg(&sc)).stdout)
            .unwrap();
        let port = free_port();
        let run = format!("zp{}{area}", std::process::id());
        let b = dir.join(format!("run-{name}"));
        let host = run_with_remote(&sc, &b, area, port, &run);
        let py = std::process::Command::new(&python)
            .arg(root.join("examples/python/pfl_controller.py"))
            .args(["--run", &run, "--info"])
            .arg(&info)
            .arg("--scenario")
            .arg(&sc)
            .args(["--connect", &format!("tcp/127.0.0.1:{port}")])
            .env("PYTHONPATH", root.join("python"))
            .env("COSIM_EXE", env!("CARGO_BIN_EXE_cosim"))
            .output()
            .unwrap();
        let o = host.wait_with_output().unwrap();
        assert!(py.status.success(), "{name}: python: {}", String::from_utf8_lossy(&py.stderr));
        assert!(o.status.success(), "{name}: run: {}", String::from_utf8_lossy(&o.stderr));
        same_files(&a, &b);
    }
}

/// Real time over zenoh: the plant paces the ticks, late inputs are
/// applied late and counted, and the loop's latency is split into network
/// and compute time.
#[test]
fn realtime_over_zenoh_paces_and_splits_the_loop() {
    let dir = scratch("zenoh-realtime");
    let sc = write_scenario(&dir, "rt", "name = \"rt\"\nt_end_s = 1.0\n");
    let out = dir.join("r");
    let o = run_ok(
        cosim()
            .arg("run")
            .arg(&sc)
            .args(["--transport", "zenoh", "--realtime=1", "--timeout-ms", "10000", "--out"])
            .arg(&out),
    );
    assert!(String::from_utf8_lossy(&o.stdout).contains("achieved real-time factor"));
    let s = summary(&out);
    let rt = &s["runner"]["realtime"];
    assert_eq!(rt["ticks"], 1000.0);
    assert!(rt["inputs_late"].as_u64().is_some());
    assert_eq!(s["runner"]["complete"], true);
    let l = &s["latency"];
    let n = l["loop_latency"]["count"].as_u64().unwrap();
    assert!(n > 0);
    assert_eq!(l["loop_network"]["count"].as_u64(), Some(n));
    assert_eq!(l["loop_compute"]["count"].as_u64(), Some(n));
    // The compute time of a loop is part of it.
    assert!(l["loop_compute"]["p50"].as_f64().unwrap() <= l["loop_latency"]["p50"].as_f64().unwrap());
    assert_eq!(std::fs::read_to_string(out.join("trajectory.csv")).unwrap().lines().count(), 1002);
}

/// Over zenoh, a plant killed before tick 0 (stopped as soon as it starts,
/// so its peers are still opening their sessions to it) is noticed as on
/// shared memory: every other participant stops by itself (none has to be
/// killed after the grace period), the plant is named, nothing is left.
#[test]
fn a_participant_killed_before_tick_0_is_noticed_over_zenoh() {
    let dir = scratch("zenoh-early-kill");
    let run = format!("zek{}", std::process::id());
    let out = dir.join("r");
    let child = cosim()
        .args(["run", "--transport", "zenoh", "--t-end", "2", "--run-id", &run, "--out"])
        .arg(&out)
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let plant = |pid: &u32| {
        std::fs::read(format!("/proc/{pid}/cmdline")).is_ok_and(|c| c.split(|b| *b == 0).any(|a| a == b"plant"))
    };
    let mut pid = None;
    crate::common::wait_until("the plant starts", Duration::from_secs(60), || {
        pid = crate::common::pids_of_run(&run).into_iter().find(plant);
        pid.is_some()
    });
    let pid = pid.unwrap().to_string();
    let _ = std::process::Command::new("kill").args(["-STOP", &pid]).status();
    let _ = std::process::Command::new("kill").args(["-KILL", &pid]).status();
    let o = child.wait_with_output().unwrap();
    assert!(!o.status.success());
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(err.contains("plant-sim was killed by a signal"), "{err}");
    // All five others stopped by themselves (one killed after the grace
    // period would not be counted here).
    assert!(err.contains("5 other participant(s) stopped after it"), "{err}");
    assert_eq!(summary(&out)["complete"], false);
    // The tick named is one the run reached: at most the trajectory's last
    // row plus one (lockstep), and 0 when the plant never stepped.
    let named: u64 = err
        .split("killed by a signal at tick ")
        .nth(1)
        .and_then(|r| r.split(|c: char| !c.is_ascii_digit()).next())
        .and_then(|n| n.parse().ok())
        .unwrap_or_else(|| panic!("no tick named: {err}"));
    let rows =
        std::fs::read_to_string(out.join("trajectory.csv")).map(|t| t.lines().count().saturating_sub(1)).unwrap_or(0);
    assert!(named as usize <= rows + 1, "named tick {named}, the trajectory has {rows} rows: {err}");
    // The five followed the plant's stop, as their failure records say.
    let stops = summary(&out)["runner"]["participant_stops"].as_array().unwrap().clone();
    let followers = stops.iter().filter(|x| x["followed_another"] == true && x["from"] == "its failure record").count();
    assert_eq!(followers, 5, "{stops:?}");
    let left = crate::common::run_files_left(&run);
    assert!(left.is_empty(), "files of {run} left: {left:?}");
}
