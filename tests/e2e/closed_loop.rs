//! The in-process closed loop through the library (cosim::runner).

use cosim::runner::{Mode, run_in_process, stability};
use cosim::scenario::Scenario;
use plant_sim::Case;

fn scenario(kind: &str, delay_ms: f64) -> Scenario {
    let mut s = Scenario::default();
    s.control.kind = kind.into();
    s.links.kind = "constant".into();
    s.links.delay_ms = delay_ms;
    s
}

fn coi_free_deviation(r: &cosim::runner::RunResult, g: usize, k: usize) -> f64 {
    r.omega_pu[g][k] - 1.0
}

/// With zero delay and no saturation, centralized PFL cancels the
/// accelerating power, so every speed deviation decays as
/// exp(-(alpha + D) t / 2H) = exp(-t / tau) (D = 0 here). The input is held
/// over each 1 ms tick while P_A moves, so the cancellation is not exact
/// within a tick; 2 % over one time constant covers that.
#[test]
fn zero_delay_centralized_pfl_decays_at_the_designed_rate() {
    let mut s = scenario("centralized", 0.0);
    s.control.ess_fraction_of_rating = 100.0; // no saturation
    s.t_end_s = 2.0;
    let r = run_in_process(&s, &Case::ne39()).unwrap();
    let k0 = 700; // activation at 0.7 s
    let k1 = k0 + (s.control.tau_s / 1e-3) as usize;
    for g in 0..10 {
        let (a, b) = (coi_free_deviation(&r, g, k0 + 1), coi_free_deviation(&r, g, k1 + 1));
        let ratio = b / a;
        assert!((ratio - (-1.0f64).exp()).abs() < 0.02, "G{}: ratio {ratio} vs e^-1 (from {a:.3e})", g + 1);
    }
}

/// Decentralized PFL cannot cancel the accelerating power: it settles
/// later than centralized PFL (zero delay, same gains), and in this plant
/// (constant Pm and Efd, no governors) it keeps the speed offset of a
/// proportional control (here inside the band), which centralized PFL
/// removes.
#[test]
fn decentralized_stabilizes_more_slowly_than_centralized() {
    let case = Case::ne39();
    let run = |kind: &str| {
        let mut s = scenario(kind, 0.0);
        s.t_end_s = 15.0;
        let r = run_in_process(&s, &case).unwrap();
        let st = stability(&r, &r.h_s, s.stability.criteria());
        let end_dev = (0..10).map(|g| (r.omega_pu[g].last().unwrap() - 1.0).abs()).fold(0.0, f64::max);
        (st, end_dev)
    };
    let (c, c_end) = run("centralized");
    let (d, d_end) = run("decentralized");
    assert!(c.stable && d.stable);
    assert!(d.average_s.unwrap() > c.average_s.unwrap(), "{:?} vs {:?}", d.average_s, c.average_s);
    assert!(d_end > 1e-4 && c_end < 1e-6, "end deviations {d_end} {c_end}");
}

/// The adaptive law uses the central commands while their data is younger
/// than t^max* - T_s and the local law otherwise (eq. 27).
#[test]
fn adaptive_switches_at_the_documented_threshold() {
    let case = Case::ne39();
    let modes = |delay_ms: f64| {
        let mut s = scenario("adaptive", delay_ms);
        s.t_end_s = 1.5;
        let r = run_in_process(&s, &case).unwrap();
        let threshold = r.t_max_star_s - s.control.safety_margin_s;
        let last: Vec<Mode> = (0..10).map(|g| r.mode_changes.iter().rev().find(|c| c.1 == g).unwrap().2).collect();
        (threshold, last)
    };
    let (threshold, _) = modes(0.0);
    let below = (threshold * 1e3 - 2.0).floor();
    let above = (threshold * 1e3 + 1.0).ceil();
    let (_, m) = modes(below);
    assert!(m.iter().all(|&x| x == Mode::Central), "{below} ms: {m:?}");
    let (_, m) = modes(above);
    assert!(m.iter().all(|&x| x == Mode::Local), "{above} ms: {m:?}");
}

/// Same scenario and seed, same trajectory and link counters, bit for bit;
/// counters balance on every link.
#[test]
fn same_seed_same_results_and_counters_balance() {
    let case = Case::ne39();
    let mut s = scenario("adaptive", 20.0);
    s.t_end_s = 2.0;
    s.links.jitter = "paretonormal".into();
    s.links.jitter_ms = 15.0;
    s.links.loss = 0.05;
    let a = run_in_process(&s, &case).unwrap();
    let b = run_in_process(&s, &case).unwrap();
    assert_eq!(a.omega_pu, b.omega_pu);
    assert_eq!(a.u_pu, b.u_pu);
    assert_eq!(a.link_counters, b.link_counters);
    assert!(a.link_counters.iter().all(|c| c.balanced()));
    assert!(a.link_counters.iter().map(|c| c.dropped_loss).sum::<u64>() > 0);
    s.seed = 2;
    let c = run_in_process(&s, &case).unwrap();
    assert_ne!(a.link_counters, c.link_counters);
}

#[test]
fn outage_of_a_generators_links_is_counted_and_forces_local_control() {
    let case = Case::ne39();
    let mut s = scenario("adaptive", 10.0);
    s.t_end_s = 3.0;
    s.outage.push(cosim::scenario::Outage { links: vec!["G3".into()], from_s: 1.0, to_s: 2.0 });
    let r = run_in_process(&s, &case).unwrap();
    let meas = r.link_names.iter().position(|n| n == "meas:G3->centre").unwrap();
    let cmd = r.link_names.iter().position(|n| n == "cmd:centre->G3").unwrap();
    // 1000 ticks of outage on both links; messages in flight at its start are lost too.
    assert!(r.link_counters[meas].dropped_outage >= 1000 && r.link_counters[meas].dropped_outage <= 1011);
    assert!(r.link_counters[cmd].dropped_outage >= 1000);
    // G3 falls back to local control during the outage (its commands stop);
    // every generator does, since the centre lacks G3's measurement.
    let g3_local = r.mode_changes.iter().any(|&(k, g, md)| g == 2 && md == Mode::Local && (1000..2200).contains(&k));
    assert!(g3_local, "{:?}", r.mode_changes);
}

#[test]
fn default_scenario_file_is_the_built_in_default() {
    let text = std::fs::read_to_string(crate::common::repo_root().join("cosim/scenarios/default.toml")).unwrap();
    assert_eq!(Scenario::from_toml(&text, "default.toml").unwrap(), Scenario::default());
}

#[test]
fn scenario_errors_name_the_key() {
    let e = Scenario::from_toml("[control]\nkind = \"adaptive\"\nalpha = 3\n", "s.toml").unwrap_err().to_string();
    assert!(e.starts_with("s.toml:3:") && e.contains("alpha"), "{e}");
    let e = Scenario::from_toml("[links]\ndelay_ms = -5\n", "s.toml").unwrap_err().to_string();
    assert!(e.contains("links.delay_ms = -5"), "{e}");
    let e = Scenario::from_toml("[control]\nkind = \"magic\"\n", "s.toml").unwrap_err().to_string();
    assert!(e.contains("control.kind = 'magic'"), "{e}");
    let e = Scenario::from_toml("[[outage]]\nlinks = [\"G3\"]\nfrom_s = 2.0\nto_s = 1.0\n", "s.toml")
        .unwrap_err()
        .to_string();
    assert!(e.contains("outage[0].to_s"), "{e}");
    let mut s = Scenario::default();
    s.outage.push(cosim::scenario::Outage { links: vec!["G42".into()], from_s: 1.0, to_s: 2.0 });
    let e = run_in_process(&s, &Case::ne39()).err().unwrap().to_string();
    assert!(e.contains("outage[0].links: 'G42' names no link"), "{e}");
}

#[test]
fn sweep_writes_fig5_and_table4() {
    use crate::common::{cosim, run_ok, scratch};
    let dir = scratch("sweep");
    let o = run_ok(
        cosim()
            .args(["sweep", "all", "--latencies-ms", "0:250:250", "--t-end", "3", "--jobs", "2"])
            .arg("--out")
            .arg(dir.join("s")),
    );
    let text = String::from_utf8_lossy(&o.stdout);
    assert!(text.contains("Table IV") && text.contains("Fig. 5"), "{text}");
    let fig5 = std::fs::read_to_string(dir.join("s/fig5.csv")).unwrap();
    assert_eq!(
        fig5.lines().next().unwrap(),
        "fault_case,controller,latency_ms,stable,stability_time_s,synchronized,sync_time_s"
    );
    assert_eq!(fig5.lines().count(), 1 + 4 * 2 * 2);
    let t4 = std::fs::read_to_string(dir.join("s/table4.csv")).unwrap();
    assert_eq!(t4.lines().count(), 1 + 12);
    for f in ["fig5_centralized.png", "fig5_adaptive.png", "summary.json"] {
        assert!(dir.join("s").join(f).exists(), "{f}");
    }
}

/// The shipped calibration of Table IV's time scale: every setting is in
/// its file (the sweep from the file and the sweep from the same keys
/// given on the command line write the same table, byte for byte), and
/// it holds its one calibrated number, the paper's scenario A fault 1
/// (4.4152 s), within the 10 ms its band was chosen to (docs/experiments.md).
#[test]
fn the_calibrated_table4_scenario_states_all_its_settings() {
    use crate::common::{cosim, repo_root, run_ok, scratch};
    let dir = scratch("table4-cal");
    let file = repo_root().join("cosim/scenarios/table4-calibrated.toml");
    run_ok(cosim().args(["sweep", "table4", "--base"]).arg(&file).arg("--out").arg(dir.join("file")));
    run_ok(
        cosim()
            .args(["sweep", "table4", "--t-end", "40", "--set", "controls=ne39", "--set", "control.kind=distributed"])
            .args(["--set", "control.dipfl_law=feedback-linearized", "--set", "control.b_actuators=heads"])
            .args(["--set", "stability.omega_band_pu=5e-5", "--out"])
            .arg(dir.join("flags")),
    );
    let (a, b) =
        (std::fs::read(dir.join("file/table4.csv")).unwrap(), std::fs::read(dir.join("flags/table4.csv")).unwrap());
    assert!(a == b, "the file and the flags give different tables");
    let t4 = String::from_utf8(a).unwrap();
    let a1: f64 = t4
        .lines()
        .find(|l| l.starts_with("1,A,"))
        .and_then(|l| l.split(',').nth(3))
        .and_then(|x| x.parse().ok())
        .unwrap_or_else(|| panic!("{t4}"));
    assert!((a1 - 4.4152).abs() < 0.01, "A fault 1: {a1} s against the paper's 4.4152 s");
}

/// Histograms: their counts equal the events recorded (every delivered
/// message, every tick), and the percentiles in summary.json are those of
/// the interval-log files, read here with the hdrhistogram crate itself.
#[test]
fn latency_histograms_count_every_event_and_match_their_files() {
    use crate::common::{cosim, run_ok, scratch};
    use hdrhistogram::serialization::Deserializer;
    use hdrhistogram::serialization::interval_log::{IntervalLogIterator, LogEntry};
    let dir = scratch("latency");
    let out = dir.join("r");
    let sc = dir.join("s.toml");
    std::fs::write(&sc, "name = \"lat\"\nt_end_s = 2.0\n").unwrap();
    run_ok(cosim().arg("run").arg("--in-process").arg(&sc).arg("--out").arg(&out));
    let s: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap();
    let delivered: u64 = std::fs::read_to_string(out.join("links.csv"))
        .unwrap()
        .lines()
        .skip(1)
        .map(|l| l.split(',').nth(2).unwrap().parse::<u64>().unwrap())
        .sum();
    assert_eq!(s["latency"]["emulator_residence"]["count"], delivered);
    assert_eq!(s["latency"]["loop_latency"]["count"], 2001);
    assert_eq!(s["latency"]["controller_compute"]["count"], 2001);
    for name in ["emulator_residence", "loop_latency", "age_at_use"] {
        let data = std::fs::read(out.join("latency").join(format!("{name}.hlog"))).unwrap();
        let mut h = None;
        for e in IntervalLogIterator::new(&data) {
            if let Ok(LogEntry::Interval(ih)) = e {
                let bytes = base64_standard(ih.encoded_histogram());
                h = Some(Deserializer::new().deserialize::<u64, _>(&mut std::io::Cursor::new(bytes)).unwrap());
            }
        }
        let h = h.expect("an interval histogram");
        let k = if name == "loop_latency" { 1e3 } else { 1.0 };
        // Simulated times read at the low end of their bucket, where the
        // recorded value is (12000 us, not the bucket's top 12007).
        let at = |v: u64| if name == "loop_latency" { v } else { h.lowest_equivalent(v) } as f64 / k;
        assert_eq!(s["latency"][name]["count"], h.len());
        assert_eq!(s["latency"][name]["p99"].as_f64().unwrap(), at(h.value_at_quantile(0.99)));
        assert_eq!(s["latency"][name]["max"].as_f64().unwrap(), at(h.max()));
        assert!(out.join("latency").join(format!("{name}.hgrm")).exists());
    }
    assert!(out.join("latency.png").exists());
}

fn base64_standard(s: &str) -> Vec<u8> {
    let table = b"ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789+/";
    let (mut out, mut acc, mut bits) = (Vec::new(), 0u32, 0);
    for c in s.bytes().filter(|&c| c != b'=') {
        acc = (acc << 6) | table.iter().position(|&t| t == c).unwrap() as u32;
        bits += 6;
        if bits >= 8 {
            bits -= 8;
            out.push((acc >> bits) as u8);
            acc &= (1 << bits) - 1;
        }
    }
    out
}

/// The controller interface: the paper's laws built one per area through
/// the factory equal the one-side run bit for bit (the same trait drives
/// both), and the example of a user's law runs.
#[test]
fn controller_factory_per_area_equals_the_built_in_run() {
    use cosim::runner::{Setup, paper_controller, run_in_process, run_in_process_with};
    let case = plant_sim::Case::ne39();
    for body in ["", "[control]\nkind = \"distributed\"\nscenario = \"B\"\n"] {
        let s = cosim::scenario::Scenario::from_toml(&format!("t_end_s = 2.0\n{body}"), "s.toml").unwrap();
        let setup = Setup::new(&s, &case).unwrap();
        let a = run_in_process(&s, &case).unwrap();
        let b = run_in_process_with(&s, &case, &|info| paper_controller(&setup, info)).unwrap();
        assert_eq!(a.omega_pu, b.omega_pu, "{body}");
        assert_eq!(a.u_pu, b.u_pu, "{body}");
        assert_eq!(a.mode_changes, b.mode_changes, "{body}");
        assert_eq!(a.link_counters, b.link_counters, "{body}");
    }
    crate::pi_deadband_example::main().unwrap();
}

/// `sweep --vary` gives the same numbers as separate runs with `--set`,
/// and writes one folder per value with the resolved scenario.
#[test]
fn sweep_vary_equals_separate_runs_with_set() {
    use crate::common::{cosim, run_ok, scratch};
    let dir = scratch("sweep-vary");
    let out = dir.join("v");
    run_ok(
        cosim()
            .args(["sweep", "table4", "--t-end", "3", "--jobs", "2", "-q"])
            .args(["--vary", "control.gamma_per_s=0.5,5", "--set", "control.b_actuators=heads"])
            .arg("--out")
            .arg(&out),
    );
    let t = std::fs::read_to_string(out.join("vary_table4.csv")).unwrap();
    let mut lines = t.lines();
    assert_eq!(
        lines.next().unwrap(),
        "control.gamma_per_s,fault_case,scenario,stable,average_stability_time_s,synchronized,average_sync_time_s,last_stability_time_s"
    );
    let rows: Vec<Vec<String>> = lines.map(|l| l.split(',').map(String::from).collect()).collect();
    assert_eq!(rows.len(), 2 * 12);
    for gamma in ["0.5", "5"] {
        let folder = out.join(format!("control.gamma_per_s={gamma}"));
        let resolved = std::fs::read_to_string(folder.join("scenario.toml")).unwrap();
        assert!(resolved.contains(&format!("gamma_per_s = {}", gamma.parse::<f64>().unwrap())), "{resolved}");
        assert!(resolved.contains("b_actuators = \"heads\""), "{resolved}");
        assert!(folder.join("table4.csv").exists());
    }
    let mut differ = false;
    for (gamma, fc, sc) in [("0.5", "1", "A"), ("5", "1", "A"), ("0.5", "3", "C"), ("5", "3", "C"), ("5", "2", "B")] {
        let row = rows.iter().find(|r| r[0] == gamma && r[1] == fc && r[2] == sc).unwrap();
        let run = dir.join(format!("run-{gamma}-{fc}-{sc}"));
        run_ok(
            cosim()
                .args(["run", "--in-process", "-q", "--t-end", "3"])
                .args(["--set", "control.kind=distributed", "--set", &format!("control.scenario={sc}")])
                .args(["--set", &format!("fault.case={fc}"), "--set", &format!("control.gamma_per_s={gamma}")])
                .args(["--set", "control.b_actuators=heads", "--out"])
                .arg(&run),
        );
        let s: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(run.join("summary.json")).unwrap()).unwrap();
        assert_eq!(row[3], s["stable"].as_bool().unwrap().to_string(), "{row:?}");
        let avg = s["stability_time_s"]["average"].as_f64();
        assert_eq!(row[4].parse::<f64>().ok(), avg, "{row:?}");
        // The other reading: the last generator's settling time (stable runs).
        let last = s["stability_time_s"]["per_generator"]
            .as_array()
            .unwrap()
            .iter()
            .filter_map(|g| g["settle_s"].as_f64())
            .fold(None, |m: Option<f64>, x| Some(m.map_or(x, |m| m.max(x))))
            .filter(|_| s["stable"] == true);
        assert_eq!(row[7].parse::<f64>().ok(), last, "{row:?}");
        differ |= rows.iter().any(|r| r[0] != gamma && r[1] == fc && r[2] == sc && r[4] != row[4]);
    }
    assert!(differ, "gamma changed no result: {t}");
}

/// `sweep --shard I/N` on N invocations and `sweep merge` of their folders
/// (in any order) give the unsharded sweep's files byte for byte: every
/// CSV, PNG and scenario.toml, and summary.json but for the timing keys
/// (and the merge's `merged_from_shards`). A missing shard, a shard given
/// twice and a shard of another sweep are refused by name.
#[test]
fn sweep_shards_merge_to_the_unsharded_sweep() {
    use crate::common::{cosim, run_err, run_ok, scratch};
    let dir = scratch("sweep-shards");
    let common =
        ["--latencies-ms", "0:200:100", "--t-end", "2", "--jobs", "2", "-q", "--vary", "control.tau_s=0.1,0.2"];
    let full = dir.join("full");
    run_ok(cosim().args(["sweep", "all"]).args(common).arg("--out").arg(&full));
    let n = 3;
    let shard = |i: usize| dir.join(format!("shard{i}"));
    for i in 1..=n {
        run_ok(
            cosim()
                .args(["sweep", "all"])
                .args(common)
                .args(["--shard", &format!("{i}/{n}")])
                .arg("--out")
                .arg(shard(i)),
        );
        assert!(shard(i).join("shard.json").exists());
        assert!(!shard(i).join("table4.csv").exists(), "a shard writes no partial tables");
    }
    let merged = dir.join("merged");
    run_ok(cosim().args(["sweep", "merge", "-q"]).arg(shard(3)).arg(shard(1)).arg(shard(2)).arg("--out").arg(&merged));
    let mut files = Vec::new();
    let mut stack = vec![full.clone()];
    while let Some(d) = stack.pop() {
        for e in std::fs::read_dir(&d).unwrap() {
            let p = e.unwrap().path();
            if p.is_dir() { stack.push(p) } else { files.push(p.strip_prefix(&full).unwrap().to_path_buf()) }
        }
    }
    assert!(files.iter().any(|f| f.ends_with("fig5_centralized.png")) && files.len() > 10, "{files:?}");
    for f in &files {
        let (a, b) = (std::fs::read(full.join(f)).unwrap(), std::fs::read(merged.join(f)).unwrap());
        if f.file_name().unwrap() == "summary.json" {
            let strip = |bytes: &[u8]| {
                let mut v: serde_json::Value = serde_json::from_slice(bytes).unwrap();
                for k in ["wall_time_s", "runs_per_s", "workers", "merged_from_shards", "shard_builds"] {
                    v.as_object_mut().unwrap().remove(k);
                }
                v
            };
            assert_eq!(strip(&a), strip(&b), "summary.json");
        } else {
            assert!(a == b, "{} differs", f.display());
        }
    }
    let e = run_err(cosim().args(["sweep", "merge"]).arg(shard(1)).arg(shard(2)).arg("--out").arg(dir.join("m2")));
    assert!(e.contains("shards missing: 3/3"), "{e}");
    let e = run_err(cosim().args(["sweep", "merge"]).arg(shard(1)).arg(shard(1)).arg("--out").arg(dir.join("m3")));
    assert!(e.contains("given twice"), "{e}");
    let other = dir.join("other");
    run_ok(cosim().args(["sweep", "table4", "--t-end", "2", "-q", "--shard", "2/3"]).arg("--out").arg(&other));
    let e = run_err(cosim().args(["sweep", "merge"]).arg(shard(1)).arg(&other).arg("--out").arg(dir.join("m4")));
    assert!(e.contains("a shard of another sweep"), "{e}");
    assert!(
        !dir.join("m2").exists() && !dir.join("m3").exists() && !dir.join("m4").exists(),
        "no results from a refused merge"
    );
    let e = run_err(cosim().args(["sweep", "all", "--shard", "4/3"]).arg("--out").arg(dir.join("bad")));
    assert!(e.contains("--shard 4/3"), "{e}");
}
