use crate::common::{cosim, repo_root, run_err, run_ok, scratch};

#[test]
fn simulate_writes_trajectory_summary_and_plot() {
    let dir = scratch("sim");
    let out = dir.join("r");
    run_ok(
        cosim()
            .args(["simulate", "--case", "ne39", "--fault-case", "2", "--model", "classical", "--t-end", "1"])
            .arg("--out")
            .arg(&out),
    );
    let csv = std::fs::read_to_string(out.join("trajectory.csv")).unwrap();
    let mut lines = csv.lines();
    let header: Vec<&str> = lines.next().unwrap().split(',').collect();
    assert_eq!(header.len(), 1 + 4 * 10);
    assert_eq!(header[0], "t_s");
    assert_eq!(header[1], "delta_rad_G1");
    assert_eq!(header[11], "omega_pu_G1");
    assert_eq!(header[21], "pe_pu_G1");
    assert_eq!(header[40], "u_pu_G10");
    assert_eq!(lines.count(), 1001);
    let s: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap();
    assert_eq!(s["case"], "ne39");
    assert_eq!(s["model"], "classical");
    assert_eq!(s["settings"]["fault"]["bus"], 11);
    assert_eq!(s["settings"]["fault"]["trip"], "10-11");
    assert_eq!(s["generators"][0]["bus"], 39);
    assert_eq!(s["generators"][9]["bus"], 30);
    assert!(s["power_flow"]["mismatch_pu"].as_f64().unwrap() < 1e-8);
    for plot in ["omega.png", "delta_coi.png"] {
        let png = std::fs::read(out.join(plot)).unwrap();
        assert_eq!(&png[1..4], b"PNG", "{plot}");
    }
    // No staging folder is left beside the results.
    let leftovers: Vec<_> = std::fs::read_dir(&dir)
        .unwrap()
        .filter_map(|e| e.ok())
        .filter(|e| e.file_name().to_string_lossy().contains("partial"))
        .collect();
    assert!(leftovers.is_empty());
}

#[test]
fn raw_case_maps_generators_to_buses() {
    let dir = scratch("raw");
    let data = repo_root().join("plant-sim/tests/data");
    let out = dir.join("r");
    let o = run_ok(
        cosim()
            .args([
                "simulate",
                "--model",
                "two-axis",
                "--fault-bus",
                "16",
                "--trip",
                "16-17",
                "--fault-at",
                "0.2",
                "--clear-at",
                "0.3",
                "--t-end",
                "0.5",
            ])
            .arg("--raw")
            .arg(data.join("ne39.raw"))
            .arg("--dyr")
            .arg(data.join("ne39_genrou.dyr"))
            .arg("--out")
            .arg(&out),
    );
    // --model two-axis leaves the file's subtransient data unused: said.
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(
        err.contains("warning: the 10 GENROU/GENSAL machine(s) of the DYR file run as the two-axis model"),
        "{err}"
    );
    let s: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap();
    assert_eq!(s["generators"][1]["name"], "G2");
    assert_eq!(s["generators"][1]["bus"], 31);
    assert_eq!(s["generators"][1]["machine_id"], "1");
    // One warning: the machines run otherwise than the file says.
    let w = s["warnings"].as_array().unwrap();
    assert_eq!(w.len(), 1, "{w:?}");
    assert!(w[0].as_str().unwrap().contains("--model dyr, the default with --dyr"), "{w:?}");
    assert_eq!(s["generators"][1]["model"], "two-axis");
}

/// `--model dyr --controls dyr` on the ANDES comparison case: GENROU
/// machines, the DYR's exciters and governors, efd/pm columns.
#[test]
fn dyr_models_and_controls_run_from_the_command_line() {
    let dir = scratch("raw-dyr");
    let data = repo_root().join("plant-sim/tests/data");
    let out = dir.join("r");
    run_ok(
        cosim()
            .args(["simulate", "--model", "dyr", "--controls", "dyr", "--t-end", "1"])
            .arg("--raw")
            .arg(data.join("ne39.raw"))
            .arg("--dyr")
            .arg(data.join("ne39_controls.dyr"))
            .arg("--out")
            .arg(&out),
    );
    let s: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap();
    assert_eq!(s["generators"][1]["model"], "genrou");
    assert_eq!(s["generators"][9]["model"], "classical");
    assert_eq!(s["controls"], "dyr");
    let header = std::fs::read_to_string(out.join("trajectory.csv")).unwrap().lines().next().unwrap().to_string();
    assert!(header.contains("efd_pu_G2") && header.contains("pm_pu_G10"), "{header}");
    // Without --model and --controls, the file's machines and controls
    // run (defaults follow the file): the same columns, no warning.
    let o = run_ok(
        cosim()
            .args(["simulate", "--no-fault", "--t-end", "0.1"])
            .arg("--raw")
            .arg(data.join("ne39.raw"))
            .arg("--dyr")
            .arg(data.join("ne39_controls.dyr"))
            .arg("--out")
            .arg(dir.join("d")),
    );
    assert!(!String::from_utf8_lossy(&o.stderr).contains("warning"), "{}", String::from_utf8_lossy(&o.stderr));
    let d: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("d/summary.json")).unwrap()).unwrap();
    assert_eq!((d["model"].as_str(), d["controls"].as_str()), (Some("dyr"), Some("dyr")));
    assert_eq!(d["generators"][1]["model"], "genrou");
    // The same records with --controls none: read, and a warning says how to use them.
    let o = run_ok(
        cosim()
            .args(["simulate", "--controls", "none", "--no-fault", "--t-end", "0.1"])
            .arg("--raw")
            .arg(data.join("ne39.raw"))
            .arg("--dyr")
            .arg(data.join("ne39_controls.dyr"))
            .arg("--out")
            .arg(dir.join("q")),
    );
    assert!(String::from_utf8_lossy(&o.stderr).contains("--controls dyr"));
}

/// Bad input: a clear message naming the place, a non-zero exit, and no
/// results directory.
#[test]
fn bad_input_fails_cleanly_without_results() {
    let dir = scratch("bad");
    let data = repo_root().join("plant-sim/tests/data");
    let broken = dir.join("broken.raw");
    let raw = std::fs::read_to_string(data.join("ne39.raw")).unwrap();
    std::fs::write(&broken, raw.replacen("1,2,'1 ',", "1,99,'1 ',", 1)).unwrap();
    let out = dir.join("r");
    let cases: Vec<(Vec<String>, &str)> = vec![
        (vec!["--fault-bus".into(), "77".into()], "bus 77 is not in the case"),
        (vec!["--fault-bus".into(), "17".into(), "--trip".into(), "17-19".into()], "no branch between buses 17 and 19"),
        (vec!["--fault-case".into(), "9".into()], "not one of the paper's Table II cases"),
        (vec!["--dt-ms".into(), "-1".into()], "--dt-ms -1"),
        (
            vec!["--fault-bus".into(), "17".into(), "--fault-at".into(), "0.5004".into(), "--dt-ms".into(), "1".into()],
            "not a multiple",
        ),
        (
            vec![
                "--raw".into(),
                broken.display().to_string(),
                "--dyr".into(),
                data.join("ne39_gencls.dyr").display().to_string(),
            ],
            "broken.raw:78: ",
        ),
        (vec!["--case".into(), "nowhere.toml".into()], "no such file"),
    ];
    for (args, want) in cases {
        let e = run_err(cosim().arg("simulate").args(&args).arg("--out").arg(&out));
        assert!(e.contains(want), "{args:?}: {e}");
        assert!(!out.exists(), "{args:?} left results behind");
    }
    assert_eq!(std::fs::read_dir(&dir).unwrap().count(), 1, "only broken.raw should be there");
}

/// Optional bus columns: |V| of every bus equals the power-flow solution
/// before the fault (MATPOWER case39: bus 17 at 1.0342 pu, printed to 4
/// digits), the faulted bus collapses during the fault, and an undisturbed
/// run's bus frequencies stay at 60 Hz (1e-9 Hz: round-off).
#[test]
fn bus_voltage_and_frequency_columns() {
    let dir = scratch("bus-columns");
    let out = dir.join("r");
    run_ok(cosim().args(["simulate", "--t-end", "0.7", "--columns", "voltage,frequency", "--out"]).arg(&out));
    let csv = std::fs::read_to_string(out.join("trajectory.csv")).unwrap();
    let rows: Vec<Vec<&str>> = csv.lines().map(|l| l.split(',').collect()).collect();
    let col = |name: &str| rows[0].iter().position(|h| *h == name).unwrap();
    let v = |k: usize, c: usize| rows[k + 1][c].parse::<f64>().unwrap();
    assert_eq!(rows[0].len(), 1 + 4 * 10 + 2 * 39);
    let v17 = col("v_pu_B17");
    assert!((v(0, v17) - 1.0342).abs() < 1e-4, "{}", v(0, v17));
    assert!(v(550, v17) < 0.05, "faulted bus 17 at {}", v(550, v17));
    let flat = dir.join("flat");
    run_ok(cosim().args(["simulate", "--no-fault", "--t-end", "1", "--columns", "frequency", "--out"]).arg(&flat));
    let csv = std::fs::read_to_string(flat.join("trajectory.csv")).unwrap();
    for line in csv.lines().skip(1) {
        for f in line.split(',').skip(41) {
            assert!((f.parse::<f64>().unwrap() - 60.0).abs() < 1e-9, "{f}");
        }
    }
}

/// `--controls ne39`: trajectory.csv gains Efd and Pm columns, efd.png and
/// pm.png are drawn, the governors hold the frequency that drifts without
/// them; wrong combinations are refused before anything is written.
#[test]
fn controls_add_columns_plots_and_hold_the_frequency() {
    let dir = scratch("sim-controls");
    let final_omega = |out: &std::path::Path| -> Vec<f64> {
        let csv = std::fs::read_to_string(out.join("trajectory.csv")).unwrap();
        let header: Vec<&str> = csv.lines().next().unwrap().split(',').collect();
        let last: Vec<&str> = csv.lines().last().unwrap().split(',').collect();
        header.iter().zip(&last).filter(|(h, _)| h.starts_with("omega_pu_")).map(|(_, v)| v.parse().unwrap()).collect()
    };
    let with = dir.join("with");
    run_ok(cosim().args(["simulate", "--controls", "ne39", "--t-end", "5", "--out"]).arg(&with));
    let csv = std::fs::read_to_string(with.join("trajectory.csv")).unwrap();
    let header: Vec<&str> = csv.lines().next().unwrap().split(',').collect();
    assert_eq!(header.len(), 1 + 6 * 10);
    assert_eq!(header[41], "efd_pu_G1");
    assert_eq!(header[60], "pm_pu_G10");
    for png in ["omega.png", "efd.png", "pm.png"] {
        assert_eq!(&std::fs::read(with.join(png)).unwrap()[1..4], b"PNG", "{png}");
    }
    let s: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(with.join("summary.json")).unwrap()).unwrap();
    assert_eq!(s["controls"], "ne39");
    let without = dir.join("without");
    run_ok(cosim().args(["simulate", "--t-end", "5", "--out"]).arg(&without));
    let dev = |w: Vec<f64>| w.iter().map(|x| (x - 1.0).abs()).fold(0.0, f64::max);
    let (d_with, d_without) = (dev(final_omega(&with)), dev(final_omega(&without)));
    assert!(d_with < 0.5 * d_without, "speed deviation at 5 s: {d_with} with controls, {d_without} without");
    // A closed-loop run with controls: Efd and Pm columns and plots too.
    let sc = dir.join("c.toml");
    std::fs::write(&sc, "name = \"c\"\ncontrols = \"ne39\"\nt_end_s = 1.0\n").unwrap();
    let run = dir.join("run");
    run_ok(cosim().arg("run").arg(&sc).args(["--in-process", "--out"]).arg(&run));
    let csv = std::fs::read_to_string(run.join("trajectory.csv")).unwrap();
    let header: Vec<&str> = csv.lines().next().unwrap().split(',').collect();
    assert_eq!((header.len(), header[41], header[60]), (61, "efd_pu_G1", "pm_pu_G10"));
    for png in ["efd.png", "pm.png", "delta_coi.png"] {
        assert_eq!(&std::fs::read(run.join(png)).unwrap()[1..4], b"PNG", "{png}");
    }
    // Refused: exciters on classical machines; a preset on another case.
    let e =
        run_err(cosim().args(["simulate", "--controls", "ne39", "--model", "classical", "--out"]).arg(dir.join("x")));
    assert!(e.contains("--controls ne39") && e.contains("two-axis"), "{e}");
    assert!(!dir.join("x").exists());
    let sc = dir.join("s.toml");
    std::fs::write(&sc, "controls = \"ieee\"\n").unwrap();
    let e = run_err(cosim().arg("run").arg(&sc).args(["--in-process", "--out"]).arg(dir.join("y")));
    assert!(e.contains("controls = 'ieee'") && e.contains("'ne39'"), "{e}");
    std::fs::write(&sc, "controls = \"dyr\"\n").unwrap();
    let e = run_err(cosim().arg("run").arg(&sc).args(["--in-process", "--out"]).arg(dir.join("y")));
    assert!(e.contains("has no DYR file"), "{e}");
    assert!(!dir.join("y").exists());
}

/// `simulate --set` (scenario keys) runs the same plant as the equivalent
/// options; keys simulate would not use are refused, not ignored.
#[test]
fn simulate_set_equals_the_options_and_refuses_unused_keys() {
    let dir = scratch("simulate-set");
    run_ok(
        cosim()
            .args(["simulate", "-q", "--controls", "ne39", "--fault-case", "3", "--t-end", "2", "--out"])
            .arg(dir.join("a")),
    );
    let scen = dir.join("s.toml");
    std::fs::write(&scen, "t_end_s = 2.0\n[fault]\ncase = 3\n[control]\nkind = \"centralized\"\n").unwrap();
    run_ok(
        cosim()
            .args(["simulate", "-q", "--scenario"])
            .arg(&scen)
            .args(["--set", "controls=ne39", "--out"])
            .arg(dir.join("b")),
    );
    let a = std::fs::read(dir.join("a/trajectory.csv")).unwrap();
    let b = std::fs::read(dir.join("b/trajectory.csv")).unwrap();
    assert!(a == b, "trajectories differ");
    let o = cosim().args(["simulate", "--set", "links.delay_ms=5", "--out"]).arg(dir.join("c")).output().unwrap();
    assert!(!o.status.success());
    let e = String::from_utf8_lossy(&o.stderr);
    assert!(e.contains("links.delay_ms") && e.contains("plant alone"), "{e}");
    assert!(!dir.join("c").exists());
}

/// The same network in PSS/E RAW versions 32 (ANDES's shipped ieee14.raw),
/// 33 and 35 (GridCal's writer) and 34 (reference/raw_versions.py) gives
/// the same trajectory byte for byte through a fault and a trip; version
/// 31 and older, and 36, are refused by name.
#[test]
fn raw_versions_read_alike() {
    let data = crate::common::repo_root().join("plant-sim/tests/data");
    let dir = scratch("raw-versions");
    let dyr = data.join("ieee14_gencls.dyr");
    let mut first: Option<Vec<u8>> = None;
    for v in 32..=35 {
        let out = dir.join(format!("v{v}"));
        run_ok(
            cosim()
                .arg("simulate")
                .arg("--raw")
                .arg(data.join(format!("ieee14_v{v}.raw")))
                .arg("--dyr")
                .arg(&dyr)
                .args(["--fault-bus", "4", "--trip", "4-5", "--t-end", "1.5", "--out"])
                .arg(&out),
        );
        let t = std::fs::read(out.join("trajectory.csv")).unwrap();
        match &first {
            None => first = Some(t),
            Some(f) => assert!(*f == t, "version {v} differs from version 32"),
        }
    }
    let text = std::fs::read_to_string(data.join("ieee14_v33.raw")).unwrap();
    for old in ["31", "36"] {
        let p = dir.join(format!("v{old}.raw"));
        std::fs::write(&p, text.replacen("0,100.0,33,", &format!("0,100.0,{old},"), 1)).unwrap();
        let e = run_err(
            cosim().arg("simulate").arg("--raw").arg(&p).arg("--dyr").arg(&dyr).arg("--out").arg(dir.join("x")),
        );
        assert!(e.contains(&format!("REV = {old}")) && e.contains("versions 32 to 35"), "{e}");
    }
}

/// A three-winding transformer (ANDES's shipped wscc9_3wxfr.raw, as it
/// ships) is the star of three two-winding branches about a bus of its
/// own: the same network with the star written out by hand as bus 10 and
/// three two-winding records (Z1 = (Z12 + Z31 - Z23) / 2 and around; Z2 is
/// zero here, so PSS/E's 0.0001 pu threshold) gives the same power flow to
/// 1e-9 pu at every bus.
#[test]
fn three_winding_transformers_are_a_star() {
    let data = crate::common::repo_root().join("plant-sim/tests/data");
    let dir = scratch("three-winding");
    let dyr = data.join("wscc9_gencls.dyr");
    let text = std::fs::read_to_string(data.join("wscc9_3wxfr.raw")).unwrap();
    let three = text.lines().position(|l| l.contains("'3WINDXFR'")).unwrap();
    let lines: Vec<&str> = text.lines().collect();
    let star = [
        "    4,   10,    0,'1 ',1,1,1,  0.00000,  0.00000,2,'        ',1,   1,1.0000",
        " 0.01000, 0.10000, 100.00",
        "1.00000,  0.000,   0.000",
        "1.00000,  0.000",
        "    5,   10,    0,'1 ',1,1,1,  0.00000,  0.00000,2,'        ',1,   1,1.0000",
        " 0.00000, 0.00010, 100.00",
        "1.00000,  0.000,   0.000",
        "1.00000,  0.000",
        "    6,   10,    0,'1 ',1,1,1,  0.00000,  0.00000,2,'        ',1,   1,1.0000",
        " 0.02000, 0.20000, 100.00",
        "1.00000,  0.000,   0.000",
        "1.00000,  0.000",
    ];
    let bus9 = lines.iter().position(|l| l.trim_start().starts_with("9,'Bus 9")).unwrap();
    let mut explicit: Vec<&str> = Vec::new();
    explicit.extend(&lines[..=bus9]);
    explicit.push("   10,'Star        ',   1.0000,1,   1,   1,   1,1.00000,   0.0000");
    explicit.extend(&lines[bus9 + 1..three]);
    explicit.extend(star);
    explicit.extend(&lines[three + 5..]);
    let explicit_raw = dir.join("explicit.raw");
    std::fs::write(&explicit_raw, explicit.join("\n") + "\n").unwrap();
    let row0 = |raw: &std::path::Path, name: &str| -> Vec<f64> {
        let out = dir.join(name);
        run_ok(
            cosim()
                .arg("simulate")
                .arg("--raw")
                .arg(raw)
                .arg("--dyr")
                .arg(&dyr)
                .args(["--no-fault", "--t-end", "0.01", "--columns", "voltage", "--out"])
                .arg(&out),
        );
        let t = std::fs::read_to_string(out.join("trajectory.csv")).unwrap();
        let head: Vec<&str> = t.lines().next().unwrap().split(',').collect();
        let row: Vec<f64> = t.lines().nth(1).unwrap().split(',').map(|x| x.parse().unwrap()).collect();
        head.iter()
            .zip(row)
            .filter(|(h, _)| h.starts_with("v_pu_B") || h.starts_with("pe_pu"))
            .map(|(_, v)| v)
            .collect()
    };
    let (a, b) = (row0(&data.join("wscc9_3wxfr.raw"), "three"), row0(&explicit_raw, "explicit"));
    assert_eq!(a.len(), b.len());
    for (x, y) in a.iter().zip(&b) {
        assert!((x - y).abs() < 1e-9, "{a:?}\n{b:?}");
    }
}

/// `cosim powerflow --raw FILE` needs no DYR: its bus voltages are the ones
/// every simulation of that RAW starts from (simulate's t = 0 row, to
/// 1e-12 pu), generation equals load plus branch losses (to 1e-6 MW: no
/// shunt conductance in this case), and the flows at a branch's two ends
/// sum to its losses.
#[test]
fn powerflow_alone_is_the_simulations_operating_point() {
    let data = crate::common::repo_root().join("plant-sim/tests/data");
    let dir = scratch("powerflow");
    let raw = data.join("ieee14_v32.raw");
    let out = dir.join("pf");
    let o = run_ok(cosim().arg("powerflow").arg("--raw").arg(&raw).arg("--out").arg(&out));
    assert!(String::from_utf8_lossy(&o.stdout).contains("power flow in"), "{}", String::from_utf8_lossy(&o.stdout));
    let s = crate::common::summary(&out);
    let (g, l, loss) =
        (s["generation_mw"].as_f64().unwrap(), s["load_mw"].as_f64().unwrap(), s["branch_losses_mw"].as_f64().unwrap());
    assert!((g - l - loss).abs() < 1e-6, "generation {g}, load {l}, losses {loss}");
    let buses = std::fs::read_to_string(out.join("buses.csv")).unwrap();
    let v_pf: Vec<f64> = buses.lines().skip(1).map(|l| l.split(',').nth(3).unwrap().parse().unwrap()).collect();
    assert_eq!(v_pf.len(), 14);
    let sim = dir.join("sim");
    run_ok(
        cosim()
            .arg("simulate")
            .arg("--raw")
            .arg(&raw)
            .arg("--dyr")
            .arg(data.join("ieee14_gencls.dyr"))
            .args(["--no-fault", "--t-end", "0.01", "--columns", "voltage", "--out"])
            .arg(&sim),
    );
    let t = std::fs::read_to_string(sim.join("trajectory.csv")).unwrap();
    let head: Vec<&str> = t.lines().next().unwrap().split(',').collect();
    let row: Vec<f64> = t.lines().nth(1).unwrap().split(',').map(|x| x.parse().unwrap()).collect();
    let v_sim: Vec<f64> = head.iter().zip(&row).filter(|(h, _)| h.starts_with("v_pu_B")).map(|(_, v)| *v).collect();
    assert_eq!(v_sim.len(), 14);
    for (a, b) in v_pf.iter().zip(&v_sim) {
        assert!((a - b).abs() < 1e-12, "{v_pf:?}\n{v_sim:?}");
    }
    let branches = std::fs::read_to_string(out.join("branches.csv")).unwrap();
    for l in branches.lines().skip(1) {
        let f: Vec<f64> = l.split(',').skip(3).map(|x| x.parse().unwrap()).collect();
        assert!((f[0] + f[2] - f[4]).abs() < 1e-9, "{l}");
    }
    let e = run_err(cosim().arg("powerflow").arg("--raw").arg(dir.join("nosuch.raw")).arg("--out").arg(dir.join("x")));
    assert!(e.contains("nosuch.raw"), "{e}");
    assert!(!dir.join("x").join("summary.json").exists());
}

/// Study events on the command line: Table II fault case 1 written as
/// three events gives its trajectory byte for byte; a reclosing leaves
/// every row before it unchanged and changes the ones after; a trip of an
/// open branch, an event after the end, an unknown bus and an unmodelled
/// kind are refused before any work, naming the event.
#[test]
fn event_lists_on_the_command_line() {
    let dir = scratch("events");
    let sim = |name: &str, extra: &[&str]| {
        let out = dir.join(name);
        run_ok(cosim().arg("simulate").args(["--t-end", "2"]).args(extra).arg("--out").arg(&out));
        std::fs::read_to_string(out.join("trajectory.csv")).unwrap()
    };
    let case1 = sim("case1", &["--fault-case", "1"]);
    let listed = sim(
        "listed",
        &["--no-fault", "--event", "0.5:fault:17", "--event", "0.6:clear:17", "--event", "0.6:trip:17-18"],
    );
    assert!(case1 == listed, "fault case 1 as an event list differs from the Table II shorthand");
    let reclosed = sim("reclosed", &["--fault-case", "1", "--event", "1.2:close:17-18"]);
    let (a, b): (Vec<&str>, Vec<&str>) = (case1.lines().collect(), reclosed.lines().collect());
    assert_eq!(a.len(), b.len());
    // Line k + 1 is tick k (1 ms): every tick before the reclosing (at tick
    // 1200, where Pe changes at once) is the same.
    assert!(a[..1201] == b[..1201], "the trajectory before the reclosing changed");
    assert!(a[1300] != b[1300], "the reclosing changed nothing");
    let s = crate::common::summary(&dir.join("reclosed"));
    let ev = s["settings"]["events"].as_array().unwrap();
    assert_eq!(ev.len(), 4, "{ev:?}");
    assert!(ev[3]["event"].as_str().unwrap().contains("close branch 17-18") && ev[3]["t_s"] == 1.2, "{ev:?}");
    // A load step (bus 16 to 1.2 x its load) and a capacitor (100 Mvar)
    // leave every tick before them alone; then the frequency falls (no
    // governors) and the capacitor raises its bus's voltage at once.
    let col = |t: &str, name: &str, row: usize| -> f64 {
        let head: Vec<&str> = t.lines().next().unwrap().split(',').collect();
        let i = head.iter().position(|h| *h == name).unwrap();
        t.lines().nth(row + 1).unwrap().split(',').nth(i).unwrap().parse().unwrap()
    };
    let v = ["--no-fault", "--columns", "voltage"];
    let calm = sim("calm", &v);
    let stepped = sim("load-step", &[&v[..], &["--event", "1.0:load:16:1.2"]].concat());
    let switched = sim("shunt", &[&v[..], &["--event", "1.0:shunt:16:100"]].concat());
    for t in [&stepped, &switched] {
        assert!(calm.lines().take(1001).eq(t.lines().take(1001)), "a tick before the event changed");
    }
    assert!(col(&stepped, "omega_pu_G1", 2000) < 1.0 - 1e-4, "the load step did not slow the machines");
    assert!(col(&switched, "v_pu_B16", 1000) > col(&calm, "v_pu_B16", 1000) + 0.01, "the capacitor did not raise V16");
    // A generator trip: from its tick G5's electrical power is 0 and its
    // angle and speed hold; the rest of the system slows (508 MW lost, no
    // governors) and the verdict leaves G5 out (no false loss of synchronism
    // from its held angle).
    let tripped = sim("trip-gen", &[&v[..], &["--event", "1.0:trip-gen:G5"]].concat());
    assert!(calm.lines().take(1000).eq(tripped.lines().take(1000)), "a tick before the trip changed");
    assert!(col(&calm, "pe_pu_G5", 999) > 5.0);
    for row in [1000, 1500, 2000] {
        assert_eq!(col(&tripped, "pe_pu_G5", row), 0.0, "row {row}");
        assert_eq!(col(&tripped, "delta_rad_G5", row), col(&tripped, "delta_rad_G5", 1000));
        assert_eq!(col(&tripped, "omega_pu_G5", row), col(&tripped, "omega_pu_G5", 1000));
        assert_eq!(col(&tripped, "u_pu_G5", row), 0.0);
    }
    assert!(col(&tripped, "omega_pu_G1", 2000) < 1.0 - 1e-4, "losing G5 did not slow the others");
    let s = crate::common::summary(&dir.join("trip-gen"));
    assert_eq!(s["settings"]["events"][0]["event"], "trip generator G5", "{s}");
    assert!(s["lost_synchronism_at_s"].is_null(), "{s}");
    for (args, want) in [
        (vec!["--no-fault", "--event", "1:load:2:0.5"], "bus 2 has no load"),
        (vec!["--fault-case", "1", "--event", "0.7:trip:17-18"], "is open already"),
        (vec!["--event", "5:trip:1-2"], "outside the run"),
        (vec!["--no-fault", "--event", "1:fault:999"], "bus 999 is not in the case"),
        (vec!["--event", "1:trip-gen:G11"], "no generator G11"),
        (vec!["--event", "1:trip-gen:G5", "--event", "1.5:trip-gen:G5"], "G5 is tripped already"),
        (vec!["--event", "1:trip-gen:5"], "a generator trip is Gi"),
        (vec!["--event", "1:load:16:-1"], "FACTOR"),
        (vec!["--event", "1:clear:16"], "no fault at bus 16"),
    ] {
        let out = dir.join("bad");
        let e = run_err(cosim().arg("simulate").args(["--t-end", "2"]).args(&args).arg("--out").arg(&out));
        assert!(e.contains(want), "{args:?}: {e}");
        assert!(!out.exists(), "{args:?} wrote results");
    }
}

/// A DYR record of a model the plant does not run: by default one warning
/// names it with what stands in; `--strict` refuses it naming file, line
/// and record, before any result is written. On public files as ANDES
/// 2.0.0 ships them (unedited) and on one with a record appended.
#[test]
fn strict_refuses_unmodelled_records_by_file_and_line() {
    let dir = scratch("strict");
    let data = repo_root().join("plant-sim/tests/data");
    let args = |out: &str, raw: &str, dyr: &std::path::Path| {
        let mut c = cosim();
        c.args(["simulate", "--no-fault", "--t-end", "0.01", "--out"])
            .arg(dir.join(out))
            .arg("--raw")
            .arg(data.join(raw))
            .arg("--dyr")
            .arg(dyr);
        c
    };
    // ANDES's wecc_full.dyr with one record of a model this plant does not
    // run (REXS, a general rotating exciter) appended: its line is named.
    let shipped = std::fs::read_to_string(data.join("wecc_full.dyr")).unwrap();
    let line_no = shipped.lines().count() + 1;
    let rexs = "      14 'REXS' 1 0.02 1.0 0.0 1.0 0.0 0.0 0.0 0.0 0.0 1.0 0.0 0.0 0.0 0.0 0.0 0.0 0.0 0.0 /";
    let with_rexs = dir.join("wecc_rexs.dyr");
    std::fs::write(&with_rexs, format!("{shipped}{rexs}\n")).unwrap();
    let err = run_err(args("s", "wecc.raw", &with_rexs).arg("--strict"));
    assert!(err.contains(&format!("wecc_rexs.dyr:{line_no}: REXS at bus 14 id '1'")), "{err}");
    assert!(err.contains("constant field voltage Efd stands in"), "{err}");
    assert!(!dir.join("s").exists(), "no results for refused input");
    // A foreign (ANDES event) record in a file as ANDES ships it, refused the same way.
    let err = run_err(args("k", "kundur.raw", &data.join("kundur_full.dyr")).arg("--strict"));
    assert!(err.contains("kundur_full.dyr:37: 'Line Toggle Line_8': not a PSS/E DYR record"), "{err}");
    assert!(!dir.join("k").exists(), "no results for refused input");
    // Without --strict: runs, one warning naming each model and its stand-in.
    let o = run_ok(&mut args("w", "wecc.raw", &with_rexs));
    let err = String::from_utf8_lossy(&o.stderr);
    let line: Vec<&str> = err.lines().filter(|l| l.contains("not modelled")).collect();
    assert_eq!(line.len(), 1, "{err}");
    assert!(line[0].contains("1 REXS (constant field voltage Efd)"), "{err}");
    assert!(dir.join("w/trajectory.csv").exists());
    // ANDES's ieee14_ieeevc.dyr: its IEEEVC (line 14) is modelled, so
    // --strict stops only at the first of its ANDES event records (line 70).
    let err = run_err(args("vc", "ieee14.raw", &data.join("ieee14_ieeevc.dyr")).arg("--strict"));
    assert!(err.contains("ieee14_ieeevc.dyr:70: 'Line Toggle Line_1'") && !err.contains("IEEEVC"), "{err}");
}

/// One verdict for simulate and run: the same trajectory gets the same
/// verdict keys and the same words, synchronism and frequency each stated,
/// and the frequency part agrees with the trajectory's last row.
#[test]
fn simulate_and_run_give_one_verdict() {
    let dir = scratch("verdict");
    let (sim, run) = (dir.join("sim"), dir.join("run"));
    let sim_out = run_ok(cosim().args(["simulate", "--fault-case", "1", "--t-end", "6", "--out"]).arg(&sim));
    let run_out =
        run_ok(cosim().args(["run", "--in-process", "--set", "control.kind=none", "--t-end", "6", "--out"]).arg(&run));
    let column = |dir: &std::path::Path, prefix: &str| -> Vec<Vec<f64>> {
        let text = std::fs::read_to_string(dir.join("trajectory.csv")).unwrap();
        let mut lines = text.lines();
        let header: Vec<&str> = lines.next().unwrap().split(',').collect();
        let cols: Vec<usize> = (0..header.len()).filter(|&i| header[i].starts_with(prefix)).collect();
        lines
            .map(|l| {
                let v: Vec<&str> = l.split(',').collect();
                cols.iter().map(|&i| v[i].parse().unwrap()).collect()
            })
            .collect()
    };
    let w_sim = column(&sim, "omega_pu_");
    assert_eq!(w_sim, column(&run, "omega_pu_"), "the two commands ran different speed trajectories");
    let (a, b) = (crate::common::summary(&sim), crate::common::summary(&run));
    for key in ["stable", "synchronized", "synchronism", "frequency", "stability_time_s", "settle_margin"] {
        assert_eq!(a[key], b[key], "summary key {key}");
    }
    // No control: the machines keep synchronism but end off nominal.
    assert_eq!(a["stable"], false);
    assert_eq!(a["synchronism"]["kept"], true);
    assert_eq!(a["frequency"]["settled"], false);
    let last = w_sim.last().unwrap();
    let worst = last.iter().map(|w| (w - 1.0).abs()).fold(0.0, f64::max);
    assert!(worst > 1e-3, "the test needs a run that ends off nominal ({worst})");
    assert_eq!(a["frequency"]["final_largest_deviation_pu"].as_f64().unwrap(), worst);
    let verdict = |o: &std::process::Output| {
        let s = String::from_utf8_lossy(&o.stdout).to_string();
        let start = s.find("unstable: ").unwrap_or_else(|| panic!("no verdict in {s}"));
        s[start..].split("; results in").next().unwrap().split("; ").next().unwrap().to_string()
    };
    let (vs, vr) = (verdict(&sim_out), verdict(&run_out));
    assert_eq!(vs, vr);
    assert!(vs.contains("synchronism kept") && vs.contains("speeds not back within"), "{vs}");
}

/// A stable run whose last generator settled less than the margin before
/// the end says so; with a zero margin it does not.
#[test]
fn a_short_stable_run_says_it_settled_near_the_end() {
    let dir = scratch("margin");
    let (short, bare) = (dir.join("short"), dir.join("bare"));
    let out = run_ok(cosim().args(["run", "--in-process", "--t-end", "2", "--out"]).arg(&short));
    let s = crate::common::summary(&short);
    assert_eq!(s["stable"], true);
    let t0 = s["events"][0]["t_s"].as_f64().unwrap();
    let last = s["stability_time_s"]["per_generator"]
        .as_array()
        .unwrap()
        .iter()
        .map(|g| g["settle_s"].as_f64().unwrap())
        .fold(0.0, f64::max);
    let left = 2.0 - (t0 + last);
    assert!(left < 2.0);
    assert!((s["settle_margin"]["settled_before_end_s"].as_f64().unwrap() - left).abs() < 1e-9);
    assert_eq!(s["settle_margin"]["within_margin"], true);
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(text.contains("a longer run may still lose synchronism"), "{text}");
    let out = run_ok(
        cosim()
            .args(["run", "--in-process", "--t-end", "2", "--set", "stability.settle_margin_s=0", "--out"])
            .arg(&bare),
    );
    assert_eq!(crate::common::summary(&bare)["settle_margin"]["within_margin"], false);
    assert!(!String::from_utf8_lossy(&out.stdout).contains("a longer run"));
}

/// `--dyr-zeros`: wecc's ESDC2A records (VRMAX = 0, KE = 0) computed at the
/// start as PSS/E does (the default) or read as ANDES does; the two readings
/// answer a fault with different field voltages, and a word that is neither
/// is refused by key before any work (`run --set dyr_zeros=...`).
#[test]
fn dc_exciter_zeros_read_either_way() {
    let dir = scratch("dyr-zeros");
    let data = repo_root().join("plant-sim/tests/data");
    let sim = |out: &str, extra: &[&str]| {
        let mut c = cosim();
        c.args(["simulate", "--t-end", "1.5", "--no-fault", "--event", "1.0:fault:18", "--event", "1.1:clear:18"])
            .arg("--raw")
            .arg(data.join("wecc.raw"))
            .arg("--dyr")
            .arg(data.join("wecc_full.dyr"))
            .args(extra)
            .arg("--out")
            .arg(dir.join(out));
        run_ok(&mut c);
        std::fs::read_to_string(dir.join(out).join("trajectory.csv")).unwrap()
    };
    let (psse, andes, default) =
        (sim("psse", &["--dyr-zeros", "psse"]), sim("andes", &["--dyr-zeros", "andes"]), sim("default", &[]));
    assert_eq!(psse, default, "the PSS/E reading is the default");
    let header: Vec<&str> = psse.lines().next().unwrap().split(',').collect();
    // G7 is the unit at bus 17, one of the eight ESDC2A.
    let col = header.iter().position(|h| *h == "efd_pu_G7").unwrap();
    let efd =
        |t: &str| -> Vec<f64> { t.lines().skip(1).map(|l| l.split(',').nth(col).unwrap().parse().unwrap()).collect() };
    let (a, b) = (efd(&psse), efd(&andes));
    assert_eq!(a[0], b[0], "both start from the power flow's field voltage");
    assert!(a.iter().zip(&b).any(|(x, y)| (x - y).abs() > 1e-3), "the readings should answer the fault differently");
    let err = run_err(cosim().args(["run", "--in-process", "--set", "dyr_zeros=maybe", "--out"]).arg(dir.join("bad")));
    assert!(err.contains("dyr_zeros = 'maybe' must be 'psse' or 'andes'"), "{err}");
}
