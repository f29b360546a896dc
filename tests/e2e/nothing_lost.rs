//! Results survive failures: a failed run never replaces a complete one,
//! one writer per results folder and per run id, a killed orchestrator's
//! results published by its participants, recovery that never reads a
//! file still being written, the emulator's files streamed, a refused
//! write that leaves nothing hidden, and no run file left anywhere.

use crate::common::{
    cosim, entries_with, pids_of_run, run_err, run_files_left, run_ok, scratch, summary, wait_until, write_scenario,
};
use std::process::Stdio;
use std::time::Duration;

/// A bound for a loaded machine, never a pause a test relies on.
const LIMIT: Duration = Duration::from_secs(60);

/// A failed run (its external controller does not exist and exits at
/// tick 0) keeps the complete results already in `--out`: its own,
/// incomplete, go into `NAME.incomplete-1` beside them, named on stderr.
#[test]
fn a_failed_run_never_replaces_complete_results() {
    let dir = scratch("keep-complete");
    let sc = write_scenario(&dir, "short", "t_end_s = 1.0\n");
    let keep = dir.join("keep");
    run_ok(cosim().arg("run").arg(&sc).arg("--out").arg(&keep));
    let before: Vec<(String, Vec<u8>)> = entries_with(&keep, "")
        .into_iter()
        .filter(|n| keep.join(n).is_file())
        .map(|n| (n.clone(), std::fs::read(keep.join(&n)).unwrap()))
        .collect();
    assert!(before.iter().any(|(n, _)| n == "trajectory.csv"));
    let e = run_err(cosim().arg("run").arg(&sc).arg("--out").arg(&keep).args([
        "--external-controller",
        "2",
        "--external-command",
        "python3 nosuch-law.py",
    ]));
    let beside = dir.join("keep.incomplete-1");
    assert!(e.contains(&beside.display().to_string()), "the message does not say where: {e}");
    for (n, bytes) in &before {
        assert!(std::fs::read(keep.join(n)).unwrap() == *bytes, "{n} of the complete run was changed");
    }
    assert_eq!(summary(&keep)["complete"], true);
    assert_eq!(summary(&beside)["complete"], false);
    assert!(entries_with(&dir, ".partial-").is_empty(), "{:?}", entries_with(&dir, ""));
    // An incomplete run may replace incomplete results (they hold nothing
    // a complete run would lose): a second failure goes into the same place.
    run_err(cosim().arg("run").arg(&sc).arg("--out").arg(&beside).args([
        "--external-controller",
        "2",
        "--external-command",
        "python3 nosuch-law.py",
    ]));
    assert_eq!(summary(&beside)["complete"], false);
    assert!(!dir.join("keep.incomplete-1.incomplete-1").exists());
}

/// Two commands writing into one `--out`: the second is refused while the
/// first runs, and the folder holds the first one's results. A kill -9 of
/// the first releases the folder (the kernel drops its lock).
#[test]
fn one_results_folder_has_one_writer() {
    let dir = scratch("one-writer");
    let long = write_scenario(&dir, "long", "t_end_s = 60.0\n");
    let short = write_scenario(&dir, "short", "t_end_s = 1.0\n");
    let out = dir.join("twin");
    let run = format!("twin{}", std::process::id());
    let mut first = cosim()
        .arg("run")
        .arg(&long)
        .args(["--realtime", "--run-id", &run, "--out"])
        .arg(&out)
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    wait_until("the first run's participants start", LIMIT, || pids_of_run(&run).len() == 6);
    let refused = format!("twinrefused{}", std::process::id());
    for cmd in [&["run", "--run-id", refused.as_str()][..], &["simulate", "--scenario"]] {
        let e = run_err(cosim().args(cmd).arg(&short).arg("--out").arg(&out));
        assert!(e.contains("another cosim command is writing its results into this folder"), "{cmd:?}: {e}");
        assert!(e.contains(&first.id().to_string()), "{cmd:?}: the holder is not named: {e}");
    }
    // The refused run leaves no file of its own (its run-id claim included).
    let left = run_files_left(&refused);
    assert!(left.is_empty(), "the refused run left {left:?}");
    assert!(!out.join("summary.json").exists(), "the refused command wrote into the folder");
    first.kill().unwrap();
    let _ = first.wait();
    wait_until("the participants exit", LIMIT, || pids_of_run(&run).is_empty());
    // Released: a new run may write (the killed one's results, published
    // by its participants, are incomplete, so they may be replaced).
    run_ok(cosim().arg("run").arg(&short).arg("--out").arg(&out));
    assert_eq!(summary(&out)["complete"], true);
    assert!(entries_with(&dir, ".partial-").is_empty(), "{:?}", entries_with(&dir, ""));
}

/// kill -9 of the orchestrator of a real-time run, then at once `cosim
/// recover`, as a user would: whichever finishes the results (the last
/// participant, or recover waiting for it), they are at DIR, marked
/// incomplete, with no NUL byte or half line; no participant, staging
/// folder or run file is left; a later recover has nothing to do.
#[test]
fn killed_orchestrator_results_are_published_whole() {
    for trial in 0..3 {
        let dir = scratch(&format!("orch-kill-{trial}"));
        let sc = write_scenario(&dir, "long", "t_end_s = 60.0\n");
        let out = dir.join("r");
        let run = format!("orchkill{trial}x{}", std::process::id());
        let mut child = cosim()
            .arg("run")
            .arg(&sc)
            .args(["--realtime", "--run-id", &run, "--out"])
            .arg(&out)
            .stderr(Stdio::null())
            .spawn()
            .unwrap();
        wait_until("the participants start", LIMIT, || pids_of_run(&run).len() == 6);
        if trial == 0 {
            // A second run with the same id is refused and leaves the first alone.
            let e = run_err(cosim().arg("run").arg(&sc).args(["--run-id", &run, "--out"]).arg(dir.join("second")));
            assert!(e.contains("is running"), "{e}");
            assert!(!dir.join("second").exists());
            assert_eq!(pids_of_run(&run).len(), 6, "the first run was disturbed");
        }
        // Trials kill at different points of the run.
        wait_until("the plant writes its trajectory", LIMIT, || {
            entries_with(&dir, ".partial-").first().is_some_and(|s| {
                std::fs::read_to_string(dir.join(s).join("trajectory.csv"))
                    .is_ok_and(|t| t.lines().count() > 5 + 20 * trial)
            })
        });
        child.kill().unwrap();
        let _ = child.wait();
        let o = cosim().arg("recover").arg(&out).output().unwrap();
        let said = String::from_utf8_lossy(&o.stdout).into_owned() + &String::from_utf8_lossy(&o.stderr);
        assert!(
            o.status.success() && said.contains("marked incomplete")
                || said.contains("no stopped run's results to recover")
                || said.contains("published its results meanwhile"),
            "recover: {said}"
        );
        wait_until("the participants exit", LIMIT, || pids_of_run(&run).is_empty());
        let s = summary(&out);
        assert_eq!(s["complete"], false);
        assert!(s["stable"].is_null());
        let how = s["runner"]["error"].as_str().unwrap_or_default();
        assert!(how.contains("the last participant to stop") || how.contains("cosim recover"), "{how}");
        let traj = std::fs::read(out.join("trajectory.csv")).unwrap();
        assert!(!traj.contains(&0), "trajectory.csv holds NUL bytes");
        assert!(traj.ends_with(b"\n"), "trajectory.csv ends in half a line");
        assert!(traj.split(|b| *b == b'\n').count() > 5);
        for f in ["links.csv", "injections.csv", "scenario.toml", "run.json"] {
            assert!(out.join(f).is_file(), "{f} missing");
        }
        assert!(entries_with(&dir, ".partial-").is_empty(), "{:?}", entries_with(&dir, ""));
        let left = run_files_left(&run);
        assert!(left.is_empty(), "files of run {run} left: {left:?}");
        let e = run_err(cosim().arg("recover").arg(&out));
        assert!(e.contains("no stopped run's results to recover"), "{e}");
    }
}

/// Two runs with one run id started at the same moment: one is refused
/// by name (never both failing on shared memory), and no file of the run
/// is left anywhere.
#[test]
fn one_run_id_has_one_run() {
    let dir = scratch("same-id");
    let sc = write_scenario(&dir, "short", "t_end_s = 2.0\n");
    let run = format!("sameid{}", std::process::id());
    let start = |name: &str| {
        cosim()
            .arg("run")
            .arg(&sc)
            .args(["--run-id", &run, "--out"])
            .arg(dir.join(name))
            .stderr(Stdio::piped())
            .spawn()
            .unwrap()
    };
    let (a, b) = (start("a"), start("b"));
    let (a, b) = (a.wait_with_output().unwrap(), b.wait_with_output().unwrap());
    let refused = |o: &std::process::Output| String::from_utf8_lossy(&o.stderr).contains("is running");
    let ok = [&a, &b].iter().filter(|o| o.status.success()).count();
    let no = [&a, &b].iter().filter(|o| !o.status.success() && refused(o)).count();
    // Either one was refused and the other ran, or they did not overlap
    // (the first had finished before the second started) and both ran.
    assert!(
        ok == 2 || (ok == 1 && no == 1),
        "a: {}\nb: {}",
        String::from_utf8_lossy(&a.stderr),
        String::from_utf8_lossy(&b.stderr)
    );
    let left = run_files_left(&run);
    assert!(left.is_empty(), "files of run {run} left: {left:?}");
}

/// `--force` into a folder holding a file of the user's with a result's
/// name: the user's file is left as it is, the results go into
/// `NAME.new-1` (named in the error), and no staging folder is left for
/// later runs to warn about.
#[test]
fn a_refused_forced_write_leaves_nothing_hidden() {
    let dir = scratch("force-collide");
    let out = dir.join("mine");
    std::fs::create_dir_all(&out).unwrap();
    std::fs::write(out.join("trajectory.csv"), "my own data\n").unwrap();
    let e = run_err(cosim().args(["simulate", "--t-end", "1"]).arg("--force").arg("--out").arg(&out));
    let beside = dir.join("mine.new-1");
    assert!(e.contains(&beside.display().to_string()), "{e}");
    assert_eq!(std::fs::read_to_string(out.join("trajectory.csv")).unwrap(), "my own data\n");
    assert!(beside.join("trajectory.csv").is_file() && beside.join("summary.json").is_file());
    assert!(entries_with(&dir, ".partial-").is_empty(), "{:?}", entries_with(&dir, ""));
    let o = run_ok(cosim().args(["simulate", "--t-end", "1"]).arg("--out").arg(dir.join("other")));
    assert!(!String::from_utf8_lossy(&o.stderr).contains("warning"), "{}", String::from_utf8_lossy(&o.stderr));
}

/// Storage commands beyond the power limit are applied at it and counted
/// per generator, in one process and across processes alike, with a note
/// on stderr; the summary states the limit and each unit's energy and peak.
#[test]
fn clamped_storage_inputs_are_counted_and_reported() {
    let dir = scratch("saturation");
    let sc = write_scenario(&dir, "small", "t_end_s = 1.5\n[control]\ness_fraction_of_rating = 0.002\n");
    let mut storage = Vec::new();
    for (name, extra) in [("in", &["--in-process"][..]), ("mp", &[][..])] {
        let out = dir.join(name);
        let o = run_ok(cosim().arg("run").arg(&sc).args(extra).arg("--out").arg(&out));
        let err = String::from_utf8_lossy(&o.stderr);
        assert!(err.contains("storage at its power limit (commands clamped)"), "{err}");
        let st = summary(&out)["storage"].clone();
        assert!(st["saturated_ticks_total"].as_u64().unwrap() > 0, "{st}");
        let g1 = &st["per_generator"][0];
        // The peak is the limit itself: the plant applied the clamped value.
        let (cap, peak) = (g1["capacity_pu"].as_f64().unwrap(), g1["peak_pu"].as_f64().unwrap());
        assert!(cap > 0.0 && (peak - cap).abs() <= 1e-12 * cap, "{g1}");
        storage.push(st);
    }
    assert_eq!(storage[0], storage[1], "the runners count differently");
    // The default limit is not reached in the default run's first 1.5 s.
    let sc = write_scenario(&dir, "default", "t_end_s = 1.5\n");
    let o = run_ok(cosim().arg("run").arg(&sc).arg("--in-process").arg("--out").arg(dir.join("d")));
    assert!(!String::from_utf8_lossy(&o.stderr).contains("power limit"));
    assert_eq!(summary(&dir.join("d"))["storage"]["saturated_ticks_total"], 0);
}

/// A finite store (control.ess_energy_s): each unit's state of charge in
/// summary.json follows from its applied inputs in trajectory.csv, stays in
/// [0, 1], and is the same across processes; without it the summary says
/// there is no energy limit, and a run that ends with storage carrying the
/// load says so.
#[test]
fn storage_energy_and_state_of_charge_are_reported() {
    let dir = scratch("energy");
    let sc = write_scenario(&dir, "finite", "t_end_s = 4\n[control]\ness_energy_s = 2.0\ness_initial_soc = 0.7\n");
    let mut storage = Vec::new();
    for (name, extra) in [("in", &["--in-process"][..]), ("mp", &[][..])] {
        let out = dir.join(name);
        let o = run_ok(cosim().arg("run").arg(&sc).args(extra).arg("--out").arg(&out));
        let err = String::from_utf8_lossy(&o.stderr);
        let st = summary(&out)["storage"].clone();
        assert_eq!(st["energy_limited"], true);
        // Recompute each state of charge from the applied inputs.
        let text = std::fs::read_to_string(out.join("trajectory.csv")).unwrap();
        let mut lines = text.lines();
        let header: Vec<&str> = lines.next().unwrap().split(',').collect();
        let rows: Vec<Vec<f64>> = lines.map(|l| l.split(',').map(|v| v.parse().unwrap()).collect()).collect();
        let mut any_limited = false;
        for (g, unit) in st["per_generator"].as_array().unwrap().iter().enumerate() {
            let col = header.iter().position(|h| *h == format!("u_pu_G{}", g + 1)).unwrap();
            let cap = unit["capacity_pu"].as_f64().unwrap();
            let e = unit["energy_capacity_pu_s"].as_f64().unwrap();
            assert!((e - 2.0 * cap).abs() < 1e-12 * e, "{unit}");
            // Row k's u is applied over [t_k, t_k+1); the last row's is held, not applied.
            let mut stored = 0.7 * e;
            let (mut lo, mut hi) = (stored, stored);
            for r in &rows[..rows.len() - 1] {
                stored = (stored - r[col] * 1e-3).clamp(0.0, e);
                lo = lo.min(stored);
                hi = hi.max(stored);
            }
            let close = |key: &str, want: f64| {
                let got = unit[key].as_f64().unwrap();
                assert!((got - want).abs() < 1e-9, "G{} {key}: {got} vs {want}", g + 1);
                assert!((0.0..=1.0).contains(&got));
            };
            close("soc_final", stored / e);
            close("soc_min", lo / e);
            close("soc_max", hi / e);
            any_limited |= unit["empty_or_full_ticks"].as_u64().unwrap() > 0;
        }
        assert!(any_limited, "the test needs a store that runs empty or full: {st}");
        assert!(err.contains("storage empty or full (limited by energy)"), "{err}");
        storage.push(st);
    }
    assert_eq!(storage[0], storage[1], "the runners keep the store differently");
    // The paper's unlimited store: said so, and the ten-second default run
    // ends with storage carrying a large share of generation.
    let out = dir.join("default");
    let o = run_ok(cosim().args(["run", "--in-process", "--out"]).arg(&out));
    let st = summary(&out)["storage"].clone();
    assert_eq!(st["energy_limited"], false);
    assert!(st["definition"].as_str().unwrap().contains("no energy limit"));
    let share = st["share_of_generation_at_end"].as_f64().unwrap();
    assert!(share > 0.1 && st["carries_load_at_end"] == true, "{st}");
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(err.contains(&format!("storage carrying {:.0} % of generation", 100.0 * share)), "{err}");
    // Bounded before any work.
    for bad in ["control.ess_energy_s=0", "control.ess_energy_s=-3", "control.ess_initial_soc=1.5"] {
        let e = run_err(cosim().args(["run", "--in-process", "--set", bad, "--out"]).arg(dir.join("bad")));
        assert!(e.contains(bad.split('=').next().unwrap()), "{e}");
        assert!(!dir.join("bad").exists());
    }
}
