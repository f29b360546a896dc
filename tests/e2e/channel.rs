//! The channel as netem models it, end to end (docs/netem.md): a flood on
//! one link's queue delays that link and no other and changes the closed
//! loop; every model on gives the same bytes in one process, across
//! processes and over zenoh; links.csv's counters and delays balance; bad
//! channel input is refused before anything runs, naming the key (and the
//! file and line of a table), leaving nothing behind.

use crate::common::*;
use std::path::Path;

/// netem's normal table as Debian's iproute2 installs it (the CI installs
/// iproute2 if it is missing).
const NORMAL_DIST: &str = "/usr/lib/x86_64-linux-gnu/tc/normal.dist";

fn rows(dir: &Path) -> Vec<Vec<String>> {
    std::fs::read_to_string(dir.join("links.csv"))
        .unwrap()
        .lines()
        .map(|l| l.split(',').map(str::to_string).collect())
        .collect()
}

fn row<'a>(rows: &'a [Vec<String>], link: &str) -> &'a [String] {
    rows.iter().find(|r| r[0] == link).unwrap_or_else(|| panic!("no link {link}"))
}

fn col(rows: &[Vec<String>], name: &str) -> usize {
    rows[0].iter().position(|c| c == name).unwrap_or_else(|| panic!("no column {name}"))
}

/// Each scenario body is refused by `cosim run` with an error holding its
/// words, before anything runs: no results folder, no staging folder, and
/// nothing in `dir` but the files the test put there.
fn refused_before_anything_runs(dir: &Path, cases: &[(String, String)]) {
    let others = || -> Vec<String> {
        entries_with(dir, "").into_iter().filter(|n| !(n.starts_with("bad") && n.ends_with(".toml"))).collect()
    };
    let before = others();
    for (i, (body, words)) in cases.iter().enumerate() {
        let sc = write_scenario(dir, &format!("bad{i}"), body);
        let out = dir.join(format!("out{i}"));
        let e = run_err(cosim().arg("run").arg(&sc).arg("--out").arg(&out));
        assert!(e.contains(words.as_str()), "case {i}: {e}");
        assert!(!out.exists(), "case {i}: {} was created", out.display());
        assert_eq!(others(), before, "case {i} left something in {}", dir.display());
    }
}

/// The centre's links: 10 Mbit/s with UDP/IPv4's 28 bytes per message.
const CONGESTED: &str = "name = \"flood\"\nt_end_s = 3.0\n\
[control]\nkind = \"centralized\"\n\
[links]\nrate_kbit = 10000.0\noverhead_bytes = 28\n";

#[test]
fn a_flood_delays_its_link_only_and_changes_the_loop() {
    let dir = scratch("flood");
    let quiet = write_scenario(&dir, "quiet", CONGESTED);
    // 90 % of G3's sensor link, Poisson packets of 1000 bytes, 1.0-3.0 s.
    let flood = format!(
        "{CONGESTED}[[flood]]\nlinks = [\"meas:G3->centre\"]\nfrom_s = 1.0\nto_s = 3.0\nrate_kbit = 9000.0\npacket_bytes = 1000\n"
    );
    let loud = write_scenario(&dir, "loud", &flood);
    let (a, b) = (dir.join("quiet"), dir.join("loud"));
    run_ok(cosim().arg("run").arg("--in-process").arg(&quiet).arg("--out").arg(&a));
    run_ok(cosim().arg("run").arg("--in-process").arg(&loud).arg("--out").arg(&b));
    let (qa, qb) = (rows(&a), rows(&b));
    // Every other link's row is the same, byte for byte.
    for r in &qa[1..] {
        if r[0] != "meas:G3->centre" {
            assert_eq!(r.as_slice(), row(&qb, &r[0]), "{} changed", r[0]);
        }
    }
    // G3's: the messages' own load is 84 bytes a ms (6.7 %); with the flood
    // the queue is 97 % busy for 2 of the 3 s. M/D/1 with the flood's
    // 0.8 ms packets waits about rho S / (2 (1 - rho)) = 12 ms while it
    // lasts: the mean over the run rises by several ms, the p99 more.
    let (mean, p99) = (col(&qa, "delay_mean_ms"), col(&qa, "delay_p99_ms"));
    let f = |r: &[String], c: usize| r[c].parse::<f64>().unwrap();
    let (ga, gb) = (row(&qa, "meas:G3->centre"), row(&qb, "meas:G3->centre"));
    assert!(f(gb, mean) > f(ga, mean) + 3.0, "mean {} -> {}", f(ga, mean), f(gb, mean));
    assert!(f(gb, p99) > f(ga, p99) + 10.0, "p99 {} -> {}", f(ga, p99), f(gb, p99));
    // The loop: the same rows until the flood's first late sample can
    // reach the centre (1.0 s), then the centre acts on older samples of
    // G3 and the trajectory differs.
    let ta = std::fs::read_to_string(a.join("trajectory.csv")).unwrap();
    let tb = std::fs::read_to_string(b.join("trajectory.csv")).unwrap();
    let (la, lb): (Vec<&str>, Vec<&str>) = (ta.lines().collect(), tb.lines().collect());
    assert_eq!(la.len(), lb.len());
    let first_diff = la.iter().zip(&lb).position(|(x, y)| x != y).expect("the flood changes the trajectory");
    let t_s: f64 = la[first_diff].split(',').next().unwrap().parse().unwrap();
    assert!(t_s > 1.0, "the trajectory differs at {t_s} s, before the flood");
    // The resolved model is in summary.json.
    let s = summary(&b);
    let models = s["link_models"].as_array().unwrap();
    assert!(models.iter().all(|m| m["rate_kbit"] == 10000.0 && m["overhead_bytes"] == 28), "{models:?}");
}

/// Every model of the channel at once: a netem table, the 4-state loss,
/// duplication, corruption (dropped and delivered), reordering, a rate and
/// queue with a flood, Gilbert-Elliott on status, a replay and a scaling.
const EVERYTHING: &str = "name = \"everything\"\nt_end_s = 1.5\nseed = 7\n\
[control]\nkind = \"centralized\"\n\
[links]\njitter = \"dist:/usr/lib/x86_64-linux-gnu/tc/normal.dist\"\njitter_ms = 2.0\njitter_correlation = 0.25\n\
loss_state = [0.01, 0.3, 0.05, 0.2, 0.002]\nduplicate = 0.02\ncorrupt = 0.01\n\
rate_kbit = 2000.0\noverhead_bytes = 28\nlimit = 50\n\
[[link]]\nselect = \"kind:meas\"\nreorder = 0.05\nreorder_gap = 3\n\
[[link]]\nselect = \"kind:status\"\nge_p = 0.01\nge_r = 0.3\nge_loss_bad = 0.5\nloss_state = []\n\
[[link]]\nselect = \"G5\"\ncorrupt = 0.05\ncorrupt_deliver = true\n\
[[link]]\nselect = \"area:3\"\nbottleneck = \"wan3\"\n\
[[flood]]\nlinks = [\"G2\"]\nfrom_s = 0.8\nto_s = 1.2\nrate_kbit = 1900.0\npacket_bytes = 500\n\
[[attack]]\nlinks = [\"kind:meas\"]\nfrom_s = 0.9\nto_s = 1.1\nkind = \"replay\"\nlag_ms = 50.0\n\
[[attack]]\nlinks = [\"kind:cmd\"]\nfrom_s = 1.0\nto_s = 1.2\nkind = \"scale\"\nfactor = 0.5\n";

#[test]
fn every_model_on_gives_the_same_bytes_in_every_runner() {
    assert!(Path::new(NORMAL_DIST).exists(), "{NORMAL_DIST} is missing: install iproute2");
    let dir = scratch("everything");
    let sc = write_scenario(&dir, "everything", EVERYTHING);
    let (a, b, z) = (dir.join("in"), dir.join("mp"), dir.join("z"));
    run_ok(cosim().arg("run").arg("--in-process").arg(&sc).arg("--out").arg(&a));
    run_ok(cosim().arg("run").arg(&sc).arg("--out").arg(&b).args(["--timeout-ms", "10000"]));
    run_ok(cosim().arg("run").arg(&sc).arg("--out").arg(&z).args(["--transport", "zenoh", "--timeout-ms", "10000"]));
    same_files(&a, &b);
    same_files(&a, &z);
    // Each model did something, and the counters balance.
    let r = rows(&a);
    let sum = |name: &str| r[1..].iter().map(|x| x[col(&r, name)].parse::<u64>().unwrap()).sum::<u64>();
    for c in ["dropped_loss", "dropped_queue", "dropped_corrupt", "duplicated", "corrupted", "reordered", "tampered"] {
        assert!(sum(c) > 0, "{c} is 0 everywhere");
    }
    for x in &r[1..] {
        let n = |c: &str| x[col(&r, c)].parse::<u64>().unwrap();
        let out = n("delivered")
            + n("dropped_loss")
            + n("dropped_outage")
            + n("dropped_queue")
            + n("dropped_corrupt")
            + n("in_flight");
        assert_eq!(n("sent") + n("duplicated"), out, "{} does not balance", x[0]);
    }
    // Only G5's links deliver corrupted messages (those whose flipped bit
    // leaves every value finite: the rest fail the receiver's frame
    // check); every other link's corrupted messages are dropped.
    for x in &r[1..] {
        let n = |c: &str| x[col(&r, c)].parse::<u64>().unwrap();
        let g5 = x[0].split([':', '-', '>']).any(|p| p == "G5");
        if g5 {
            assert!(n("dropped_corrupt") < n("corrupted"), "{}: {x:?}", x[0]);
        } else {
            assert_eq!(n("dropped_corrupt"), n("corrupted"), "{}", x[0]);
        }
    }
}

#[test]
fn bad_channel_input_is_refused_before_anything_runs() {
    let dir = scratch("bad-channel");
    let bad_table = dir.join("bad.dist");
    std::fs::write(&bad_table, "# a table\n 1 2 3\n 4 five 6\n").unwrap();
    let cases: Vec<(String, String)> = vec![
        ("[links]\njitter = \"dist:/nonexistent/x.dist\"\njitter_ms = 1.0\n".into(), "links.jitter = 'dist:/nonexistent/x.dist'".into()),
        (
            format!("[[link]]\nselect = \"kind:meas\"\njitter = \"dist:{}\"\njitter_ms = 1.0\n", bad_table.display()),
            format!("link[0].jitter: {}:3: 'five' is not a table entry", bad_table.display()),
        ),
        ("[links]\nrate_kbit = -5.0\n".into(), "links.rate_kbit = -5 must not be negative".into()),
        ("[links]\nlimit = 0\n".into(), "links.limit = 0 must be at least 1".into()),
        ("[[link]]\nselect = \"all\"\nduplicate = 1.5\n".into(), "link[0].duplicate = 1.5 must be a probability in [0, 1]".into()),
        ("[links]\nloss_state = [0.1, 0.2, 0.3, 0.4, 0.5, 0.6]\n".into(), "links.loss_state has 6 values".into()),
        ("[links]\nreorder = 0.1\nno_reorder = true\n".into(), "links.reorder = 0.1 and links.no_reorder = true contradict".into()),
        (
            "[[flood]]\nlinks = [\"G3\"]\nfrom_s = 1.0\nto_s = 2.0\nrate_kbit = 100.0\n".into(),
            "which has no rate_kbit for the flood to compete for".into(),
        ),
        (
            "[links]\nrate_kbit = 100.0\n[[flood]]\nlinks = [\"G3\"]\nfrom_s = 1.0\nto_s = 2.0\nrate_kbit = 100.0\npattern = \"bursty\"\n".into(),
            "flood[0].pattern".into(),
        ),
        ("[[link]]\nselect = \"kind:video\"\nloss = 0.1\n".into(), "kind 'video' is not one of".into()),
        ("[links]\nlimit_counts = \"all\"\n".into(), "links.limit_counts".into()),
        ("[[link]]\nselect = \"G3\"\nbottleneck = \"wan\"\n".into(), "link[0].bottleneck = 'wan' needs a rate_kbit or a bandwidth_trace".into()),
        (
            "[links]\nrate_kbit = 1000.0\nbottleneck = \"wan\"\n[[link]]\nselect = \"G3\"\nrate_kbit = 500.0\n".into(),
            "shares bottleneck 'wan' with".into(),
        ),
    ];
    refused_before_anything_runs(&dir, &cases);
}

/// The README's congested-area example does what its comments say.
#[test]
fn the_congested_area_example_drops_area_2_to_local_control() {
    let dir = scratch("congested-example");
    let sc = repo_root().join("cosim/scenarios/examples/congested-area.toml");
    let out = dir.join("out");
    run_ok(cosim().arg("run").arg("--in-process").arg(&sc).arg("--out").arg(&out));
    let r = rows(&out);
    for x in &r[1..] {
        let area2 = x[0].split([':', '-', '>']).any(|p| p == "G4" || p == "G5");
        let dropped: u64 = x[col(&r, "dropped_queue")].parse().unwrap();
        assert_eq!(dropped > 0, area2, "{}: dropped_queue {dropped}", x[0]);
    }
    let s = summary(&out);
    let local_in_flood = |g: &str| {
        s["mode_changes"].as_array().unwrap().iter().any(|m| {
            let t = m["t_s"].as_f64().unwrap();
            m["gen"] == g && m["mode"] == "local" && t > 0.8 && t < 4.0
        })
    };
    assert!(local_in_flood("G4") && local_in_flood("G5"), "{}", s["mode_changes"]);
    // Both back under central control after it.
    for g in ["G4", "G5"] {
        let last = s["mode_changes"].as_array().unwrap().iter().rev().find(|m| m["gen"] == g).unwrap();
        assert!(last["mode"] == "central" && last["t_s"].as_f64().unwrap() > 4.0, "{g}: {last}");
    }
}

/// The README's replay example does what its comments say; an honest
/// delay of the same 300 ms does not.
#[test]
fn the_replay_example_fools_the_adaptive_controller() {
    let dir = scratch("replay-example");
    let sc = repo_root().join("cosim/scenarios/examples/replay-attack.toml");
    let (a, plain, dos) = (dir.join("replay"), dir.join("plain"), dir.join("dos"));
    run_ok(cosim().arg("run").arg("--in-process").arg(&sc).arg("--out").arg(&a));
    run_ok(cosim().args(["run", "--in-process", "--t-end", "8"]).arg("--out").arg(&plain));
    let honest = write_scenario(
        &dir,
        "dos",
        "name = \"dos-300\"\nt_end_s = 8.0\n[[dos]]\nlinks = [\"all\"]\nfrom_s = 0.7\nto_s = 3.0\nextra_delay_ms = 300.0\n",
    );
    run_ok(cosim().arg("run").arg("--in-process").arg(&honest).arg("--out").arg(&dos));
    let s = summary(&a);
    assert_eq!(s["stable"], false, "{}", s["synchronism"]);
    let lost = s["lost_synchronism_at_s"].as_f64().unwrap();
    assert!(lost > 3.0 && lost < 4.0, "lost synchronism at {lost} s");
    // Each generator's mode at 1 s (its last change at or before it).
    let modes_at_1s = |s: &serde_json::Value| -> Vec<String> {
        (1..=10)
            .map(|g| {
                let name = format!("G{g}");
                let changes = s["mode_changes"].as_array().unwrap();
                let last = changes.iter().rfind(|m| m["gen"] == name.as_str() && m["t_s"].as_f64().unwrap() <= 1.0);
                last.unwrap()["mode"].as_str().unwrap().to_string()
            })
            .collect()
    };
    // Fooled: every generator under central control during the attack.
    assert!(modes_at_1s(&s).iter().all(|m| m == "central"), "{}", s["mode_changes"]);
    // The honest delay: every one falls back, and the grid survives.
    let d = summary(&dos);
    assert!(modes_at_1s(&d).iter().all(|m| m == "local") && d["stable"] == true, "{}", d["mode_changes"]);
    // Every sensor link carried 2300 replayed samples (0.7 s to 3 s); the
    // channel itself did the same as without the attack.
    let (r, p) = (rows(&a), rows(&plain));
    for x in &r[1..] {
        let tampered: u64 = x[col(&r, "tampered")].parse().unwrap();
        assert_eq!(tampered, if x[0].starts_with("meas:") { 2300 } else { 0 }, "{}", x[0]);
        let y = row(&p, &x[0]);
        assert_eq!(x[1..col(&r, "tampered")], y[1..col(&p, "tampered")], "{}: the channel changed", x[0]);
    }
    // The plant's trajectory is the same bytes until the first replayed
    // sample can act: sent at 0.7 s, delivered 10 ms later at the
    // earliest (links.delay_ms), and acted on in that tick's row.
    let (ta, tp) = (
        std::fs::read_to_string(a.join("trajectory.csv")).unwrap(),
        std::fs::read_to_string(plain.join("trajectory.csv")).unwrap(),
    );
    let first_diff = ta.lines().zip(tp.lines()).position(|(x, y)| x != y).expect("the attack changes the run");
    let t_s: f64 = ta.lines().nth(first_diff).unwrap().split(',').next().unwrap().parse().unwrap();
    assert!(t_s > 0.71 - 1e-9, "the trajectory differs at {t_s} s");
    let attacks = s["attacks"].as_array().unwrap();
    assert_eq!((attacks[0]["from_tick"].as_u64(), attacks[0]["to_tick"].as_u64()), (Some(700), Some(3000)));
    assert_eq!(attacks[0]["links"].as_array().unwrap().len(), 10);
}

/// A bias on one generator's speed sample: only that link's messages
/// change, by exactly the offset, and every runner gives the same bytes.
#[test]
fn a_bias_changes_one_value_of_one_link_the_same_in_every_runner() {
    let dir = scratch("bias");
    let body = "name = \"bias\"\nt_end_s = 2.0\n\
        [[attack]]\nlinks = [\"meas:G3->centre\"]\nfrom_s = 1.0\nto_s = 1.5\nkind = \"bias\"\noffset = 0.01\nfields = [\"omega_pu\"]\n\
        [[attack]]\nlinks = [\"cmd:centre->G7\"]\nfrom_s = 1.2\nto_s = 1.4\nkind = \"freeze\"\n";
    let sc = write_scenario(&dir, "bias", body);
    let (a, b) = (dir.join("in"), dir.join("mp"));
    run_ok(cosim().arg("run").arg("--in-process").arg(&sc).arg("--out").arg(&a));
    run_ok(cosim().arg("run").arg(&sc).arg("--out").arg(&b).args(["--timeout-ms", "10000"]));
    same_files(&a, &b);
    let r = rows(&a);
    for x in &r[1..] {
        let tampered: u64 = x[col(&r, "tampered")].parse().unwrap();
        let want = match x[0].as_str() {
            "meas:G3->centre" => 500,
            "cmd:centre->G7" => 200,
            _ => 0,
        };
        assert_eq!(tampered, want, "{}", x[0]);
    }
}

#[test]
fn bad_attacks_are_refused_before_anything_runs() {
    let dir = scratch("bad-attack");
    let cases = [
        (
            "[[attack]]\nlinks = [\"kind:meas\"]\nfrom_s = 1.0\nto_s = 2.0\nkind = \"replay\"\n",
            "attack[0].kind = \"replay\" needs attack[0].lag_ms",
        ),
        ("[[attack]]\nlinks = [\"kind:meas\"]\nfrom_s = 1.0\nto_s = 2.0\nkind = \"spoof\"\n", "attack[0].kind"),
        (
            "[[attack]]\nlinks = [\"kind:status\"]\nfrom_s = 1.0\nto_s = 2.0\nkind = \"freeze\"\n",
            "a status link carries no values to attack",
        ),
        (
            "[[attack]]\nlinks = [\"kind:cmd\"]\nfrom_s = 1.0\nto_s = 2.0\nkind = \"bias\"\noffset = 0.1\nfields = [\"omega_pu\"]\n",
            "its records have no field 'omega_pu' (they have u_pu)",
        ),
        (
            "[[attack]]\nlinks = [\"G3\"]\nfrom_s = 1.0\nto_s = 2.0\nkind = \"bias\"\nfactor = 2.0\n",
            "attack[0].kind = \"bias\" needs attack[0].offset",
        ),
        (
            "[[attack]]\nlinks = [\"kind:meas\"]\nfrom_s = 2.0\nto_s = 1.0\nkind = \"freeze\"\n",
            "attack[0].to_s = 1 must be after from_s = 2",
        ),
        (
            "[[attack]]\nlinks = [\"meas:G3->centre\"]\nfrom_s = 1.0\nto_s = 2.0\nkind = \"replay\"\nlag_ms = 0.2\n",
            "attack[0].lag_ms = 0.2 is less than half a tick",
        ),
    ];
    let cases: Vec<(String, String)> = cases.iter().map(|(b, w)| (b.to_string(), w.to_string())).collect();
    refused_before_anything_runs(&dir, &cases);
}

/// The shipped traces on links: a delay trace on G3's sensor link gives
/// exactly the trace's delays and losses, a Mahimahi trace on area 2's
/// links queues them, and both runners give the same bytes.
#[test]
fn traced_links_follow_their_traces_the_same_in_every_runner() {
    let dir = scratch("traces");
    let traces = repo_root().join("cosim/scenarios/traces");
    let wan = traces.join("wan-congested.csv");
    let cell = traces.join("cell-uplink.mahimahi");
    let body = format!(
        "name = \"traced\"\nt_end_s = 3.0\n[control]\nkind = \"centralized\"\n\
         [[link]]\nselect = \"meas:G3->centre\"\ndelay_trace = \"{}\"\n\
         [[link]]\nselect = \"area:2\"\nbandwidth_trace = \"{}\"\noverhead_bytes = 28\n",
        wan.display(),
        cell.display()
    );
    let sc = write_scenario(&dir, "traced", &body);
    let (a, b) = (dir.join("in"), dir.join("mp"));
    run_ok(cosim().arg("run").arg("--in-process").arg(&sc).arg("--out").arg(&a));
    run_ok(cosim().arg("run").arg(&sc).arg("--out").arg(&b).args(["--timeout-ms", "10000"]));
    same_files(&a, &b);
    // What the trace says of every tick 0..=3000 (steps of 10 ms).
    let text = std::fs::read_to_string(&wan).unwrap();
    let steps: Vec<Option<f64>> = text
        .lines()
        .filter(|l| !l.starts_with('#'))
        .skip(1)
        .map(|l| l.split(',').nth(1).unwrap().parse::<f64>().ok())
        .collect();
    // Every tick's sample: lost, or delivered (by the last tick, 3000)
    // at the first tick at or after its delay.
    let (mut lost, mut ticks, mut n) = (0u64, 0u64, 0u64);
    for k in 0..=3000usize {
        match steps[k / 10] {
            None => lost += 1,
            Some(ms) => {
                let dt = (ms - 1e-9).ceil() as u64;
                if k as u64 + dt <= 3000 {
                    ticks += dt;
                    n += 1;
                }
            }
        }
    }
    let r = rows(&a);
    let g3 = row(&r, "meas:G3->centre");
    assert_eq!(g3[col(&r, "dropped_loss")].parse::<u64>().unwrap(), lost);
    assert_eq!(g3[col(&r, "delivered")].parse::<u64>().unwrap(), n);
    let mean: f64 = g3[col(&r, "delay_mean_ms")].parse().unwrap();
    let want = ticks as f64 / n as f64;
    // links.csv writes 6 decimals.
    assert!((mean - want).abs() < 1e-6, "mean {mean} ms vs the trace's {want} ms");
    // Area 2's links queue behind the cellular uplink (1.4 Mbit/s on
    // average, 0.5 at its worst, against 672 kbit/s of samples).
    for x in &r[1..] {
        let area2 = x[0].split([':', '-', '>']).any(|p| p == "G4" || p == "G5");
        let p99: f64 = x[col(&r, "delay_p99_ms")].parse().unwrap();
        if area2 && x[0].starts_with("meas:") {
            assert!(p99 > 12.0, "{}: p99 {p99} ms", x[0]);
        }
    }
}

#[test]
fn bad_traces_are_refused_before_anything_runs() {
    let dir = scratch("bad-traces");
    let short = dir.join("short.csv");
    std::fs::write(&short, "time_s,delay_ms\n0,10\n0.5,12\n").unwrap();
    let bad = dir.join("bad.csv");
    std::fs::write(&bad, "time_s,delay_ms\n0,10\n0.5,soon\n").unwrap();
    let cases = [
        (
            format!("[links]\ndelay_trace = \"{}\"\n", short.display()),
            "covers 1 s and the run lasts 10 s: set delay_trace_loop = true".to_string(),
        ),
        (
            format!("[[link]]\nselect = \"G3\"\ndelay_trace = \"{}\"\n", bad.display()),
            format!("link[0].delay_trace: {}:3: delay 'soon'", bad.display()),
        ),
        (
            "[links]\nbandwidth_trace = \"/nonexistent/up.mahi\"\n".to_string(),
            "links.bandwidth_trace = '/nonexistent/up.mahi'".to_string(),
        ),
        (
            format!("[links]\ndelay_trace = \"{}\"\njitter = \"uniform\"\n", short.display()),
            "contradict: the trace's delays replace the delay model".to_string(),
        ),
        (
            "[links]\nbandwidth_trace = \"x.mahi\"\nrate_kbit = 100.0\n".to_string(),
            "contradict: the trace's delivery opportunities".to_string(),
        ),
    ];
    refused_before_anything_runs(&dir, &cases);
}

/// Attacks and floods started and stopped live with `cosim inject`: each
/// applied one is logged in injections.csv with its tick and takes effect
/// (links.csv's tampered count grows); one a link cannot take is refused
/// with the reason, logged, and changes nothing.
#[test]
fn live_attacks_and_floods_through_cosim_inject() {
    use std::process::Stdio;
    use std::time::Duration;
    let dir = scratch("live-attacks");
    let sc = write_scenario(&dir, "live", "t_end_s = 60.0\n[links]\nrate_kbit = 2000.0\noverhead_bytes = 28\n");
    let out = dir.join("r");
    let run = format!("liveatk{}", std::process::id());
    let child = cosim()
        .arg("run")
        .arg(&sc)
        .args(["--realtime", "--run-id", &run, "--out"])
        .arg(&out)
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    wait_until("the run lists its links", Duration::from_secs(60), || {
        cosim().args(["inject", "--run", &run, "--list"]).output().unwrap().status.success()
    });
    let inject = |args: &[&str]| {
        let mut c = cosim();
        c.args(["inject", "--run", &run]).args(args);
        c
    };
    let o = run_ok(&mut inject(&[
        "--links",
        "meas:G3->centre",
        "--attack",
        "bias",
        "--value",
        "0.01",
        "--fields",
        "omega_pu",
    ]));
    assert!(
        String::from_utf8_lossy(&o.stdout).contains("bias attack started"),
        "{}",
        String::from_utf8_lossy(&o.stdout)
    );
    run_ok(&mut inject(&["--links", "meas:G4->centre", "--attack", "replay", "--value", "50"]));
    run_ok(&mut inject(&[
        "--links",
        "meas:G5->centre",
        "--flood",
        "start",
        "--value",
        "1500",
        "--packet-bytes",
        "500",
    ]));
    // Refused: a command carries no omega_pu; a status link no values; no
    // attack is in progress on G9's links.
    let e = run_err(&mut inject(&[
        "--links",
        "cmd:centre->G3",
        "--attack",
        "scale",
        "--value",
        "2",
        "--fields",
        "omega_pu",
    ]));
    assert!(e.contains("cmd:centre->G3: its records have no field 'omega_pu' (they have u_pu)"), "{e}");
    let e = run_err(&mut inject(&["--links", "status:plant->centre", "--attack", "freeze"]));
    assert!(e.contains("a status link carries no values to attack"), "{e}");
    let e = run_err(&mut inject(&["--links", "G9", "--attack", "stop"]));
    assert!(e.contains("no attack is in progress on 'G9'"), "{e}");
    let e = run_err(&mut inject(&["--links", "G9", "--attack", "bias"]));
    assert!(e.contains("--value"), "{e}");
    // The bias and the replay act: links.csv (written every 100 ticks)
    // counts tampered messages on both links.
    // links.csv is in the run's staging folder (".r.partial-PID") until it ends.
    let staging_links = || -> Option<String> {
        let staging = entries_with(&dir, ".r.partial").into_iter().next()?;
        std::fs::read_to_string(dir.join(staging).join("links.csv")).ok()
    };
    let count = |text: &str, link: &str| -> u64 {
        let rows: Vec<Vec<&str>> = text.lines().map(|l| l.split(',').collect()).collect();
        let c = rows[0].iter().position(|h| *h == "tampered").unwrap();
        rows.iter().find(|r| r[0] == link).map_or(0, |r| r[c].parse().unwrap_or(0))
    };
    wait_until("the attacks to tamper with messages", Duration::from_secs(60), || {
        staging_links().is_some_and(|t| count(&t, "meas:G3->centre") > 0 && count(&t, "meas:G4->centre") > 0)
    });
    run_ok(&mut inject(&["--links", "G3", "--attack", "stop"]));
    run_ok(&mut inject(&["--links", "meas:G5->centre", "--flood", "stop"]));
    let _ = std::process::Command::new("kill").args(["-INT", &child.id().to_string()]).status();
    let o = child.wait_with_output().unwrap();
    assert_eq!(o.status.code(), Some(130), "{}", String::from_utf8_lossy(&o.stderr));
    let log = std::fs::read_to_string(out.join("injections.csv")).unwrap();
    let lines: Vec<&str> = log.lines().collect();
    assert_eq!(lines[0], "tick,kind,selector,links,extra_delay_ms,loss,status,reason,value,fields,packet_bytes");
    let kinds: Vec<(&str, &str)> = lines[1..]
        .iter()
        .map(|l| {
            let f: Vec<&str> = l.split(',').collect();
            (f[1], f[6])
        })
        .collect();
    for (kind, status) in [
        ("bias_start", "applied"),
        ("replay_start", "applied"),
        ("flood_start", "applied"),
        ("scale_start", "rejected"),
        ("freeze_start", "rejected"),
        ("attack_stop", "rejected"),
        ("attack_stop", "applied"),
        ("flood_stop", "applied"),
    ] {
        assert!(kinds.contains(&(kind, status)), "{kind} {status} missing from {log}");
    }
    let bias = lines.iter().find(|l| l.contains(",bias_start,")).unwrap();
    assert!(bias.ends_with(",0.01,omega_pu,"), "{bias}");
    let flood = lines.iter().find(|l| l.contains(",flood_start,")).unwrap();
    assert!(flood.ends_with(",1500,poisson,500"), "{flood}");
    let s = summary(&out);
    let inj = s["runner"]["injections"].as_array().unwrap();
    assert!(
        inj.iter().any(|i| i["kind"] == "flood_start" && i["value"] == 1500.0 && i["packet_bytes"] == 500),
        "{inj:?}"
    );
    let links = std::fs::read_to_string(out.join("links.csv")).unwrap();
    assert!(count(&links, "meas:G3->centre") > 0 && count(&links, "meas:G7->centre") == 0, "{links}");
    // Nothing of the run is left: no staging folder, no shared memory or node files.
    assert!(entries_with(&dir, ".r.partial").is_empty(), "{:?}", entries_with(&dir, ""));
    wait_until("the run's iceoryx2 files to go", Duration::from_secs(30), || run_files_left(&run).is_empty());
}
