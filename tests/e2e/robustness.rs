//! What a new user and a fault-injection campaign hit: no command deletes
//! what it did not write, sizes are bounded before work starts, Ctrl-C
//! keeps results marked incomplete (exit 130), hostile arguments get a
//! clean error (never a panic); a killed orchestrator: tests/e2e/nothing_lost.rs.

use crate::common::{cosim, run_err, run_ok, scratch, summary};
use std::path::Path;
use std::process::Stdio;
use std::time::{Duration, Instant};

fn hidden_partials(dir: &Path) -> Vec<String> {
    std::fs::read_dir(dir)
        .unwrap()
        .flatten()
        .map(|e| e.file_name().to_string_lossy().into_owned())
        .filter(|n| n.contains(".partial-"))
        .collect()
}

/// `cosim bench latency --out DIR` used to remove DIR whole.
#[test]
fn no_command_deletes_files_it_did_not_write() {
    let dir = scratch("no-data-loss");
    let out = dir.join("bench");
    std::fs::create_dir_all(&out).unwrap();
    std::fs::write(out.join("thesis.tex"), "mine").unwrap();
    let e = run_err(cosim().args(["bench", "latency", "--rounds", "50", "--out"]).arg(&out));
    assert!(e.contains("thesis.tex") && e.contains("--force"), "{e}");
    assert_eq!(std::fs::read_to_string(out.join("thesis.tex")).unwrap(), "mine");
    run_ok(cosim().args(["bench", "latency", "--rounds", "50", "--force", "--out"]).arg(&out));
    assert_eq!(std::fs::read_to_string(out.join("thesis.tex")).unwrap(), "mine");
    assert!(out.join("latency.png").exists() && out.join("run").join("trajectory.csv").exists());
    // Every command refuses a foreign directory the same way.
    for args in [
        vec!["simulate", "--t-end", "0.1", "--no-fault"],
        vec!["run", "--in-process"],
        vec!["analyze"],
        vec!["sweep", "table4", "--t-end", "1"],
    ] {
        let e = run_err(cosim().args(&args).arg("--out").arg(&out));
        assert!(e.contains("did not write"), "{args:?}: {e}");
    }
    assert!(hidden_partials(&dir).is_empty());
}

/// A later run into the same folder removes the earlier run's files it
/// does not write itself (injections.csv of a multi-process run).
#[test]
fn a_results_folder_never_mixes_two_runs() {
    let dir = scratch("stale-files");
    let sc = dir.join("short.toml");
    std::fs::write(&sc, "t_end_s = 1.0\n").unwrap();
    let out = dir.join("r");
    run_ok(cosim().arg("run").arg(&sc).arg("--out").arg(&out));
    assert!(out.join("injections.csv").exists());
    run_ok(cosim().arg("run").arg(&sc).arg("--in-process").arg("--out").arg(&out));
    assert!(!out.join("injections.csv").exists(), "a stale file of the earlier run survived");
    assert!(!out.join("run.json").exists());
    let s = summary(&out);
    assert_eq!(s["runner"]["mode"], "in-process");
    assert_eq!(s["complete"], true);
    assert_eq!(s["provenance"]["seed"], 1);
    assert!(s["provenance"]["git_commit"].is_string());
    // The resolved scenario is kept beside the results and runs again.
    let again = dir.join("again");
    run_ok(cosim().arg("run").arg(out.join("scenario.toml")).arg("--in-process").arg("--out").arg(&again));
    assert_eq!(
        std::fs::read(out.join("trajectory.csv")).unwrap(),
        std::fs::read(again.join("trajectory.csv")).unwrap()
    );
}

/// Sizes that used to wrap, abort or run for hours are refused at once,
/// naming the key.
#[test]
fn huge_run_sizes_are_refused_before_work_starts() {
    let dir = scratch("huge");
    for (body, key) in [
        ("t_end_s = 1e17\n", "t_end_s"),
        ("t_end_s = 1e308\n", "t_end_s"),
        ("tick_ms = 1e-9\nt_end_s = 1e12\n", "tick_ms"),
        ("substeps = 4000000000\n", "substeps"),
        ("[control]\nareas = 1000\n", "control.areas"),
        ("[fault]\nat_s = 20.0\nclear_s = 20.1\n", "fault.at_s"),
        ("[[outage]]\nlinks = []\nfrom_s = 1.0\nto_s = 2.0\n", "outage[0].links"),
        ("[[outage]]\nlinks = [\"all\"]\nfrom_s = 11.0\nto_s = 12.0\n", "outage[0].from_s"),
    ] {
        let sc = dir.join("s.toml");
        std::fs::write(&sc, body).unwrap();
        for mp in [true, false] {
            let started = Instant::now();
            let mut c = cosim();
            c.arg("run").arg(&sc).arg("--out").arg(dir.join("r"));
            if !mp {
                c.arg("--in-process");
            }
            let e = run_err(&mut c);
            assert!(e.contains(key), "{body}: {e}");
            assert!(started.elapsed() < Duration::from_secs(60), "{body}: refused only after {:?}", started.elapsed());
        }
    }
    for args in [
        vec!["--t-end", "1e17"],
        vec!["--dt-ms", "1e-9", "--t-end", "1e6"],
        vec!["--substeps", "4000000000"],
        vec!["--fault-bus", "16", "--fault-at", "20", "--clear-at", "20.1"],
    ] {
        let e = run_err(cosim().arg("simulate").args(&args).arg("--out").arg(dir.join("r")));
        assert!(e.starts_with("error: "), "{args:?}: {e}");
    }
    assert!(!dir.join("r").exists());
}

/// No argument panics (a panic exits with 101 and "panicked").
#[test]
fn hostile_arguments_get_a_clean_error() {
    let dir = scratch("hostile");
    let out = dir.join("r");
    let o = out.to_str().unwrap();
    let file = dir.join("a-file");
    std::fs::write(&file, "x").unwrap();
    let f = file.to_str().unwrap();
    let cases: Vec<Vec<&str>> = vec![
        vec!["sweep", "fig5", "--latencies-ms", "0:inf:1", "--out", o],
        vec!["sweep", "fig5", "--latencies-ms", "nan:10:5", "--out", o],
        vec!["sweep", "fig5", "--latencies-ms", "0:1e9:1", "--out", o],
        vec!["sweep", "fig5", "--latencies-ms", "5:1:1", "--out", o],
        vec!["bench", "latency", "--rounds", "0", "--out", o],
        vec!["bench", "latency", "--rounds", "18446744073709551615", "--out", o],
        vec!["simulate", "--t-end", "nan", "--out", o],
        vec!["simulate", "--t-end", "-1", "--out", o],
        vec!["simulate", "--dt-ms", "inf", "--out", o],
        vec!["simulate", "--fault-case", "9", "--out", o],
        vec!["simulate", "--fault-bus", "999999", "--out", o],
        vec!["simulate", "--t-end", "0.1", "--no-fault", "--out", f],
        vec!["run", "--in-process", "--out", f],
        vec!["run", "--realtime=0", "--out", o],
        vec!["run", "--external-controller", "9", "--out", o],
        vec!["run", "--run-id", "no/such", "--out", o],
        vec!["run", "/no/such/scenario.toml", "--out", o],
        vec!["analyze", "--case", "nosuchcase", "--out", o],
        vec!["analyze", "--links", "/no/such.csv", "--out", o],
        vec!["recover", o],
        vec!["participant", "--role", "plant", "--run", "x", "--timeout-ms", "0", "--out", o],
    ];
    // Numbers that once started unbounded work or were silently ignored:
    // each refused before work, naming the flag.
    let named: Vec<(Vec<&str>, &str)> = vec![
        (vec!["analyze", "--delay-step-ms", "1e-300", "--out", o], "--delay-step-ms"),
        (vec!["simulate", "--fault-at", "nan", "--out", o], "--fault-bus"),
        (vec!["simulate", "--clear-at=-1", "--out", o], "--fault-bus"),
        (vec!["simulate", "--fault-bus", "16", "--fault-at", "nan", "--out", o], "fault"),
        (vec!["sweep", "fig5", "--jobs", "100000", "--out", o], "--jobs"),
        (
            vec!["inject", "--run", "x", "--links", "all", "--dos", "start", "--extra-delay-ms", "1e308"],
            "--extra-delay-ms",
        ),
    ];
    let shard = dir.join("shard-dev-zero");
    std::fs::create_dir_all(&shard).unwrap();
    std::os::unix::fs::symlink("/dev/zero", shard.join("shard.json")).unwrap();
    let shard_arg = shard.to_str().unwrap();
    let named: Vec<(Vec<&str>, &str)> =
        named.into_iter().chain([(vec!["sweep", "merge", shard_arg, "--out", o], "not a regular file")]).collect();
    for (args, flag) in &named {
        let out = cosim().args(args).stdin(Stdio::null()).output().unwrap();
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(!out.status.success() && err.contains(flag), "{args:?}: {err}");
    }
    for args in cases {
        let out = cosim().args(&args).stdin(Stdio::null()).output().unwrap();
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(!out.status.success(), "{args:?} succeeded");
        assert!(!err.contains("panicked"), "{args:?} panicked: {err}");
        assert_ne!(out.status.code(), Some(101), "{args:?}: {err}");
        assert!(err.contains("error"), "{args:?}: no error message: {err}");
    }
    assert!(!out.exists(), "a refused command wrote results");
}

/// Ctrl-C in a long plant run: one line, exit 130, results so far kept and
/// marked incomplete (no verdict unless synchronism was already lost), no
/// hidden staging folder left.
#[test]
fn interrupted_simulate_keeps_results_marked_incomplete() {
    let dir = scratch("sigint");
    let out = dir.join("r");
    let child = cosim()
        .args(["simulate", "--t-end", "2000", "--model", "classical", "--no-fault", "--out"])
        .arg(&out)
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    // Wait until it is past its set-up (its staging folder exists).
    let start = Instant::now();
    while hidden_partials(&dir).is_empty() {
        assert!(start.elapsed() < Duration::from_secs(60), "simulate never started");
        std::thread::sleep(Duration::from_millis(20));
    }
    std::thread::sleep(Duration::from_millis(300));
    let _ = std::process::Command::new("kill").args(["-INT", &child.id().to_string()]).status();
    let o = child.wait_with_output().unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(130), "{err}");
    assert!(err.contains("interrupted: stopped at t ="), "{err}");
    let s = summary(&out);
    assert_eq!(s["complete"], false);
    assert!(s["interrupted_at_s"].as_f64().unwrap() > 0.0);
    // An undisturbed run cannot have lost synchronism yet: no verdict.
    assert!(s["stable"].is_null(), "{}", s["stable"]);
    assert!(std::fs::read_to_string(out.join("trajectory.csv")).unwrap().lines().count() > 2);
    assert!(hidden_partials(&dir).is_empty());
}

/// `cosim analyze --json | head -1`: the closed pipe ends it quietly.
#[test]
fn closed_stdout_pipe_is_not_a_panic() {
    let dir = scratch("pipe");
    let mut child = cosim()
        .args(["analyze", "--json", "--out"])
        .arg(dir.join("r"))
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    drop(child.stdout.take());
    let o = child.wait_with_output().unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(!err.contains("panicked"), "{err}");
    assert!(matches!(o.status.code(), Some(0) | Some(141)), "{:?}: {err}", o.status);
}

/// Start a real-time multi-process run of `t_end_s` that live injections
/// can reach; returns it once it lists its links (child, --out, run id, links).
fn start_live_run(dir: &Path, name: &str, t_end_s: f64) -> (std::process::Child, std::path::PathBuf, String, String) {
    let sc = dir.join("long.toml");
    std::fs::write(&sc, format!("t_end_s = {t_end_s}\n")).unwrap();
    let out = dir.join("r");
    let run = format!("{name}{}", std::process::id());
    let child = cosim()
        .arg("run")
        .arg(&sc)
        .args(["--realtime", "--run-id", &run, "--out"])
        .arg(&out)
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let start = Instant::now();
    let listed = loop {
        let o = cosim().args(["inject", "--run", &run, "--list"]).output().unwrap();
        if o.status.success() {
            break String::from_utf8_lossy(&o.stdout).into_owned();
        }
        assert!(start.elapsed() < Duration::from_secs(60), "the run never listed its links");
        std::thread::sleep(Duration::from_millis(100));
    };
    (child, out, run, listed)
}

/// A live run lists its links; an unknown selector fails before anything
/// is sent, naming the valid ones; Ctrl-C of `cosim run` exits 130 with
/// its results so far marked incomplete.
#[test]
fn live_injection_checks_selectors_and_ctrl_c_keeps_results() {
    let dir = scratch("inject-check");
    let (child, out, run, listed) = start_live_run(&dir, "injcheck", 60.0);
    assert!(listed.lines().any(|l| l == "meas:G6->centre"), "{listed}");
    let e = run_err(cosim().args(["inject", "--run", &run, "--links", "G33", "--outage", "start"]));
    assert!(e.contains("'G33' names no link") && e.contains("meas:G6->centre"), "{e}");
    run_ok(cosim().args(["inject", "--run", &run, "--links", "G6", "--outage", "start"]));
    let _ = std::process::Command::new("kill").args(["-INT", &child.id().to_string()]).status();
    let o = child.wait_with_output().unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(130), "{err}");
    let s = summary(&out);
    assert_eq!(s["complete"], false);
    assert!(s["stable"].is_null() || s["stable"] == false);
    // The stop time is recorded, as in one process: the plant's last row.
    let rows = std::fs::read_to_string(out.join("trajectory.csv")).unwrap().lines().count() - 1;
    let last_t: f64 = std::fs::read_to_string(out.join("trajectory.csv"))
        .unwrap()
        .lines()
        .last()
        .and_then(|l| l.split(',').next()?.parse().ok())
        .unwrap();
    assert!(
        rows > 1 && s["interrupted_at_s"].as_f64().is_some_and(|t| (t - last_t).abs() < 1e-9),
        "{}",
        s["interrupted_at_s"]
    );
    assert_eq!(s["runner"]["injections"].as_array().unwrap().len(), 1, "{}", s["runner"]["injections"]);
    assert!(hidden_partials(&dir).is_empty());
}

/// Concurrent `cosim inject` commands: each is applied exactly once and
/// answered with its own tick (8 injectors toggling an outage on their own
/// generator's links; a lost or doubled one would make a later toggle be
/// refused); a stop of nothing is refused with a non-zero exit.
#[test]
fn concurrent_injections_are_each_applied_once() {
    let dir = scratch("inject-many");
    let (child, out, run, _) = start_live_run(&dir, "injmany", 120.0);
    let e = run_err(cosim().args(["inject", "--run", &run, "--links", "G2", "--outage", "stop"]));
    assert!(e.contains("no outage is in progress"), "{e}");
    let per = 6;
    std::thread::scope(|s| {
        for g in 2..=9 {
            let run = &run;
            s.spawn(move || {
                for i in 0..per {
                    let action = if i % 2 == 0 { "start" } else { "stop" };
                    let o = cosim()
                        .args(["inject", "--run", run, "--links", &format!("G{g}"), "--outage", action])
                        .output()
                        .unwrap();
                    let text = String::from_utf8_lossy(&o.stdout);
                    assert!(o.status.success(), "G{g} {action}: {}", String::from_utf8_lossy(&o.stderr));
                    assert!(text.contains("at tick"), "{text}");
                }
            });
        }
    });
    let _ = std::process::Command::new("kill").args(["-INT", &child.id().to_string()]).status();
    let o = child.wait_with_output().unwrap();
    assert_eq!(o.status.code(), Some(130), "{}", String::from_utf8_lossy(&o.stderr));
    let s = summary(&out);
    let inj = s["runner"]["injections"].as_array().unwrap();
    let applied = inj.iter().filter(|i| i["status"] == "applied").count();
    assert_eq!(applied, 8 * per, "{inj:?}");
    // The refused stop of nothing is logged as refused: what was asked in
    // its own columns, the reason in the last.
    assert_eq!(inj.len(), 8 * per + 1);
    let refused: Vec<_> = inj.iter().filter(|i| i["status"] == "rejected").collect();
    assert_eq!(refused.len(), 1, "{inj:?}");
    assert_eq!(
        (&refused[0]["kind"], &refused[0]["selector"], &refused[0]["n_links"]),
        (&"outage_stop".into(), &"G2".into(), &0.into())
    );
    assert!(refused[0]["reason"].as_str().unwrap().contains("no outage is in progress"), "{:?}", refused[0]);
    let csv = std::fs::read_to_string(out.join("injections.csv")).unwrap();
    let mut lines = csv.lines();
    assert_eq!(
        lines.next(),
        Some("tick,kind,selector,links,extra_delay_ms,loss,status,reason,value,fields,packet_bytes")
    );
    for l in lines {
        let f = cosim::multi::csv_fields(l);
        assert_eq!(f.len(), 11, "{l}");
        assert!(f[2] == "G2" || f[2].starts_with('G'), "selector column: {l}");
        assert!(f[6] == "applied" || f[6] == "rejected", "{l}");
    }
}

/// Overrides on the command line: --t-end, --seed, --set KEY=VALUE, kept
/// in the resolved scenario.toml; an unknown key is refused by name;
/// `--realtime SCENARIO` takes the file as the scenario (a factor needs
/// `--realtime=FACTOR`).
#[test]
fn command_line_overrides_reach_the_resolved_scenario() {
    let dir = scratch("overrides");
    let out = dir.join("r");
    run_ok(
        cosim()
            .args(["run", "--in-process", "--t-end", "1", "--seed", "5", "--set", "links.delay_ms=20", "--set"])
            .args(["control.kind=decentralized", "--out"])
            .arg(&out),
    );
    let s = cosim::scenario::Scenario::from_toml(&std::fs::read_to_string(out.join("scenario.toml")).unwrap(), "r")
        .unwrap();
    assert_eq!((s.t_end_s, s.seed, s.links.delay_ms, s.control.kind.as_str()), (1.0, 5, 20.0, "decentralized"));
    assert_eq!(summary(&out)["provenance"]["seed"], 5);
    let e = run_err(cosim().args(["run", "--in-process", "--set", "links.bogus=1", "--out"]).arg(dir.join("x")));
    assert!(e.contains("--set 'links.bogus=1': unknown field `bogus`"), "{e}");
    // A wrong key or type names the --set that gave it, not a line of a
    // file the user never saw (with other --set and --seed around it).
    for (kv, want) in [("control.tua_s=0.3", "unknown field `tua_s`"), ("control.tau_s=abc", "invalid type: string")] {
        let e = run_err(
            cosim()
                .args(["run", "--in-process", "--seed", "3", "--set", "links.delay_ms=5", "--set", kv, "--out"])
                .arg(dir.join("x")),
        );
        assert!(e.starts_with(&format!("error: --set '{kv}': {want}")), "{e}");
        assert!(!e.contains("--seed:"), "{e}");
    }
    assert!(!dir.join("x").exists());
    let e = run_err(cosim().args(["run", "--in-process", "--set", "nokey", "--out"]).arg(dir.join("x")));
    assert!(e.contains("KEY=VALUE"), "{e}");
    // The scenario path after a bare --realtime is the scenario, not a factor.
    let sc = dir.join("bad.toml");
    std::fs::write(&sc, "[control]\nkind = \"telepathy\"\n").unwrap();
    let e = run_err(cosim().arg("run").arg("--realtime").arg(&sc).arg("--out").arg(dir.join("x")));
    assert!(e.contains("telepathy"), "{e}");
}

/// Shell completions, and a decimated, rounded trajectory for long runs.
#[test]
fn completions_and_output_size() {
    let o = run_ok(cosim().args(["completions", "bash"]));
    let text = String::from_utf8_lossy(&o.stdout);
    assert!(text.contains("_cosim") && text.contains("simulate"), "{}", &text[..200.min(text.len())]);
    let dir = scratch("output-size");
    let out = dir.join("r");
    run_ok(
        cosim()
            .args(["simulate", "--t-end", "1", "--model", "classical", "--record-every", "100", "--precision", "6"])
            .arg("--out")
            .arg(&out),
    );
    let csv = std::fs::read_to_string(out.join("trajectory.csv")).unwrap();
    let rows: Vec<&str> = csv.lines().skip(1).collect();
    assert_eq!(rows.len(), 11, "ticks 0, 100, ..., 1000");
    assert!(rows[10].starts_with("1.000000,"), "{}", rows[10]);
    // 6 significant digits: mantissa d.ddddd, a signed two-digit exponent
    // (printf's form, 1.00000e+00, which other tools read alike).
    let v = rows[5].split(',').nth(1).unwrap();
    assert!(v.trim_start_matches('-').split('e').next().unwrap().len() == 7, "{v}");
    let exp = v.split('e').nth(1).unwrap();
    assert!(exp.len() >= 3 && (exp.starts_with('+') || exp.starts_with('-')), "{v}");
    // --fault BUS is --fault-bus BUS.
    let a = dir.join("a");
    let b = dir.join("b");
    run_ok(cosim().args(["simulate", "--t-end", "0.7", "--fault", "16", "--out"]).arg(&a));
    run_ok(cosim().args(["simulate", "--t-end", "0.7", "--fault-bus", "16", "--out"]).arg(&b));
    assert_eq!(
        std::fs::read_to_string(a.join("trajectory.csv")).unwrap(),
        std::fs::read_to_string(b.join("trajectory.csv")).unwrap()
    );
    let e = run_err(cosim().args(["simulate", "--record-every", "0"]).arg("--out").arg(dir.join("x")));
    assert!(e.contains("--record-every"), "{e}");
}

/// Every command's --help ends with examples; -q says nothing on success,
/// -v names what was written.
#[test]
fn help_examples_and_verbosity() {
    for cmd in [
        vec!["simulate"],
        vec!["analyze"],
        vec!["run"],
        vec!["sweep"],
        vec!["sweep", "merge"],
        vec!["inject"],
        vec!["clean"],
        vec!["bench"],
        vec!["bench", "latency"],
        vec!["bench", "lockstep"],
        vec!["completions"],
        vec!["powerflow"],
        vec!["external-info"],
        vec!["recover"],
        vec!["comtrade"],
    ] {
        let o = run_ok(cosim().args(&cmd).arg("--help"));
        let text = String::from_utf8_lossy(&o.stdout);
        assert!(text.contains("Examples:\n  cosim "), "{cmd:?}: {text}");
    }
    // `sweep merge` has its own help, not the sweep's.
    let o = run_ok(cosim().args(["sweep", "merge", "--help"]));
    let text = String::from_utf8_lossy(&o.stdout);
    assert!(text.contains("Usage: cosim sweep merge") && text.contains("SHARD_DIR"), "{text}");
    assert!(!text.contains("--latencies-ms") && !text.contains("FAMILY"), "{text}");
    // Every option says what it is.
    for cmd in [vec!["participant"], vec!["bench", "latency"]] {
        let o = run_ok(cosim().args(&cmd).arg("--help"));
        let text = String::from_utf8_lossy(&o.stdout);
        let lines: Vec<&str> = text.lines().collect();
        for flag in ["--role", "--out"] {
            let Some(i) = lines.iter().position(|l| l.trim_start().starts_with(flag)) else { continue };
            // The description: after the flag on its line, or on the lines
            // below it up to the next option.
            let mut words = lines[i].trim_start().split_once("  ").map(|x| x.1.to_string()).unwrap_or_default();
            for l in &lines[i + 1..] {
                if l.trim_start().starts_with('-') || l.trim().is_empty() {
                    break;
                }
                words.push_str(l);
            }
            assert!(words.split_whitespace().count() >= 3, "{cmd:?}: {flag} has no description");
        }
    }
    let dir = scratch("verbosity");
    let o = run_ok(cosim().args(["-q", "run", "--in-process", "--t-end", "1", "--out"]).arg(dir.join("q")));
    assert!(o.stdout.is_empty() && o.stderr.is_empty(), "{}", String::from_utf8_lossy(&o.stderr));
    let o = run_ok(cosim().args(["-v", "run", "--in-process", "--t-end", "1", "--out"]).arg(dir.join("v")));
    assert!(String::from_utf8_lossy(&o.stderr).contains("trajectory.csv"));
}

/// `cosim comtrade DIR`: the trajectories as a C37.111-1999 ASCII record
/// whose samples read back to the CSV's values within one quantum.
#[test]
fn comtrade_export_reads_back() {
    let dir = scratch("comtrade");
    let sim = dir.join("sim");
    run_ok(cosim().args(["simulate", "--t-end", "1", "--model", "classical", "--out"]).arg(&sim));
    run_ok(cosim().arg("comtrade").arg(&sim));
    let out = dir.join("sim-comtrade");
    let cfg = std::fs::read_to_string(out.join("sim.cfg")).unwrap();
    let dat = std::fs::read_to_string(out.join("sim.dat")).unwrap();
    let lines: Vec<&str> = cfg.lines().collect();
    assert_eq!(lines[0], "sim,cosim,1999");
    // 40 analog channels and one status channel per event (fault case 1:
    // the fault, its clearing, the trip of 17-18).
    let sum = summary(&sim);
    let events = sum["settings"]["events"].as_array().unwrap().clone();
    assert_eq!(events.len(), 3);
    assert_eq!(lines[1], "43,40A,3D");
    for (i, e) in events.iter().enumerate() {
        assert_eq!(lines[42 + i], format!("{},{},,,0", i + 1, e["event"].as_str().unwrap()));
    }
    let lines: Vec<&str> = lines[..42].iter().chain(&lines[45..]).copied().collect();
    assert_eq!(lines[42], "60");
    assert_eq!(lines[44], "1000,1001");
    assert_eq!(lines[lines.len() - 2], "ASCII");
    // Dated by the run's start; the trigger at its first event (the fault).
    let start = sum["provenance"]["started_utc"].as_str().unwrap(); // YYYY-MM-DDTHH:MM:SSZ
    let fault_s = sum["settings"]["events"][0]["t_s"].as_f64().unwrap();
    assert!(fault_s > 0.0 && fault_s < 1.0);
    let date = format!("{}/{}/{}", &start[8..10], &start[5..7], &start[0..4]);
    assert_eq!(lines[45], format!("{date},{}.000000", &start[11..19]));
    let (h, m, sec): (u64, u64, u64) =
        (start[11..13].parse().unwrap(), start[14..16].parse().unwrap(), start[17..19].parse().unwrap());
    let us = ((h * 3600 + m * 60 + sec) as f64 * 1e6 + fault_s * 1e6).round() as u64;
    if us < 86_400_000_000 {
        let (s_of_day, frac) = (us / 1_000_000, us % 1_000_000);
        let want = format!("{date},{:02}:{:02}:{:02}.{frac:06}", s_of_day / 3600, s_of_day % 3600 / 60, s_of_day % 60);
        assert_eq!(lines[46], want);
    }
    // Channel 11 is omega_pu_G1: compare sample 500 with the CSV.
    let ch: Vec<&str> = lines[2 + 10].split(',').collect();
    assert_eq!(ch[1], "omega_pu_G1");
    let (a, b): (f64, f64) = (ch[5].parse().unwrap(), ch[6].parse().unwrap());
    let row: Vec<&str> = dat.lines().nth(500).unwrap().split(',').collect();
    let x: f64 = row[2 + 10].parse().unwrap();
    let csv = std::fs::read_to_string(sim.join("trajectory.csv")).unwrap();
    let want: f64 = csv.lines().nth(501).unwrap().split(',').nth(11).unwrap().parse().unwrap();
    assert!((a * x + b - want).abs() <= a, "{} vs {want}", a * x + b);
    // Each status channel turns 1 at its event's sample and stays there.
    for (i, e) in events.iter().enumerate() {
        let at = (e["t_s"].as_f64().unwrap() * 1000.0).round() as usize;
        let bits: Vec<&str> = dat.lines().map(|l| l.split(',').nth(2 + 40 + i).unwrap()).collect();
        assert!(bits[..at].iter().all(|b| *b == "0") && bits[at..].iter().all(|b| *b == "1"), "{}", e["event"]);
    }
    let e = run_err(cosim().arg("comtrade").arg(dir.join("nothing")));
    assert!(e.contains("trajectory.csv"), "{e}");
}

/// `cosim run --record-every N`, in one process and across processes
/// (the same rows), the verdict still from every tick.
#[test]
fn run_record_every() {
    let dir = scratch("run-record-every");
    let (a, b) = (dir.join("a"), dir.join("b"));
    run_ok(cosim().args(["run", "--in-process", "--t-end", "1", "--record-every", "10", "--out"]).arg(&a));
    run_ok(cosim().args(["run", "--t-end", "1", "--record-every", "10", "--out"]).arg(&b));
    let ta = std::fs::read_to_string(a.join("trajectory.csv")).unwrap();
    assert_eq!(ta.lines().count(), 1 + 101);
    assert_eq!(ta, std::fs::read_to_string(b.join("trajectory.csv")).unwrap());
    assert_eq!(summary(&a)["stable"], summary(&b)["stable"]);
}

/// `cosim clean` leaves a live run alone (its files and its processes),
/// and after the run has ended there is nothing of it to clean.
#[test]
fn clean_leaves_live_runs_alone() {
    let dir = scratch("clean-live");
    let (child, out, run, _) = start_live_run(&dir, "cleanlive", 120.0);
    let before = crate::common::run_files_left(&run);
    assert!(!before.is_empty());
    let o = run_ok(cosim().args(["clean"]));
    let said = String::from_utf8_lossy(&o.stderr);
    assert!(said.contains(&format!("run {run}: running")), "{said}");
    let o = run_ok(cosim().args(["clean", "--run", &run]));
    assert!(String::from_utf8_lossy(&o.stderr).contains("left alone"));
    // Still running and listing its links.
    assert!(run_ok(cosim().args(["inject", "--run", &run, "--list"])).status.success());
    for f in &before {
        assert!(f.exists(), "clean removed {} of a live run", f.display());
    }
    let _ = std::process::Command::new("kill").args(["-INT", &child.id().to_string()]).status();
    let o = child.wait_with_output().unwrap();
    assert_eq!(o.status.code(), Some(130));
    assert!(out.join("summary.json").is_file());
    let left = crate::common::run_files_left(&run);
    assert!(left.is_empty(), "the run left {left:?}");
    let e = run_err(cosim().args(["clean", "--run", "bad-id"]));
    assert!(e.contains("letters and digits"), "{e}");
}
