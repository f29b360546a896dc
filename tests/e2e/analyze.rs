use crate::common::{cosim, repo_root, run_err, run_ok, scratch};

#[test]
fn analyze_prints_table_iii_and_writes_results() {
    let dir = scratch("analyze");
    let out = dir.join("a");
    let o = run_ok(cosim().args(["analyze", "--case", "ne39"]).arg("--out").arg(&out));
    let text = String::from_utf8_lossy(&o.stdout);
    assert!(text.contains("t^max* = 0.2063 s between G6 and G7"), "{text}");
    assert!(text.contains("G10    0.2112  0.3771"), "{text}");
    let tmax = std::fs::read_to_string(out.join("tmax.csv")).unwrap();
    assert_eq!(tmax.lines().next().unwrap(), "gen_i,gen_j,tmax_s,z_pu");
    assert_eq!(tmax.lines().count(), 46);
    let areas = std::fs::read_to_string(out.join("areas.csv")).unwrap();
    assert_eq!(areas.lines().count(), 11);
    let sweep = std::fs::read_to_string(out.join("lambda2_vs_delay.csv")).unwrap();
    assert!(sweep.starts_with("added_delay_s,lambda2_physical,lambda2_A,lambda2_B,lambda2_C,"));
    assert_eq!(sweep.lines().count(), 1 + 161);
    assert_eq!(&std::fs::read(out.join("lambda2_vs_delay.png")).unwrap()[1..4], b"PNG");
    // Fig. 7 on the paper's node set, the 39 buses, with the A-B gap.
    let bus = std::fs::read_to_string(out.join("lambda2_bus_vs_delay.csv")).unwrap();
    assert_eq!(bus.lines().next(), sweep.lines().next());
    assert_eq!(bus.lines().count(), 1 + 161);
    assert_eq!(&std::fs::read(out.join("lambda2_bus_vs_delay.png")).unwrap()[1..4], b"PNG");
    assert!(text.contains("lambda_2 (normalized) on the 39 buses"), "{text}");
    assert_eq!(text.matches("A - B, ").count(), 4, "{text}");
    let s: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap();
    assert_eq!(s["bus_graph"]["buses"], 39);
    assert_eq!(s["a_minus_b"].as_array().unwrap().len(), 4);
    // Far beyond every t_max the links add nothing: both graphs reduce to
    // their physical coupling (the paper's remark on Fig. 7).
    let last: Vec<f64> = bus.lines().last().unwrap().split(',').map(|x| x.parse().unwrap()).collect();
    assert!((last[2] - last[1]).abs() < 1e-12 && (last[3] - last[1]).abs() < 1e-12, "{last:?}");
}

#[test]
fn analyze_json_and_user_links() {
    let dir = scratch("analyze-json");
    let links = dir.join("links.csv");
    std::fs::write(&links, "a,b,delay_s\nG6,G7,0.05\n35,G4,0.5\n").unwrap();
    let o = run_ok(
        cosim().args(["analyze", "--json", "--k", "3"]).arg("--links").arg(&links).arg("--out").arg(dir.join("a")),
    );
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(v["t_max_min"]["gen_i"], "G6");
    assert_eq!(v["areas"].as_array().unwrap().len(), 3);
    assert_eq!(v["links"]["count"], 2);
    let c = std::fs::read_to_string(dir.join("a/coupling.csv")).unwrap();
    let rows: Vec<Vec<&str>> = c.lines().skip(1).map(|l| l.split(',').collect()).collect();
    // 50 ms < t_max(G6-G7) = 0.2063 s: cyber coupling, stronger than the line's.
    assert!(rows[0][4].parse::<f64>().unwrap() > rows[0][3].parse::<f64>().unwrap());
    // 0.5 s > t_max(G4-G6) = 0.2883 s: the physical coupling.
    assert_eq!(rows[1][4], rows[1][3]);
}

#[test]
fn analyze_raw_case() {
    let dir = scratch("analyze-raw");
    let data = repo_root().join("plant-sim/tests/data");
    let o = run_ok(
        cosim()
            .arg("analyze")
            .arg("--raw")
            .arg(data.join("ne39.raw"))
            .arg("--dyr")
            .arg(data.join("ne39_gencls.dyr"))
            .arg("--out")
            .arg(dir.join("a")),
    );
    assert!(String::from_utf8_lossy(&o.stdout).contains("as given"));
}

#[test]
fn analyze_bad_input() {
    let dir = scratch("analyze-bad");
    let out = dir.join("a");
    let bad = |body: &str, want: &str| {
        let links = dir.join("links.csv");
        std::fs::write(&links, body).unwrap();
        let e = run_err(cosim().arg("analyze").arg("--links").arg(&links).arg("--out").arg(&out));
        assert!(e.contains(want), "{body:?}: {e}");
        assert!(!out.exists());
    };
    bad("a,b,delay_s\nG6,G11,0.1\n", "links.csv:2: 'G11' is neither");
    bad("a,b,delay_s\nG6,17,0.1\n", "links.csv:2: bus 17 has no generator");
    bad("a,b,delay_s\nG6,G7,-0.1\n", "links.csv:2: delay_s = -0.1 must be a positive");
    bad("a,b,delay_s\nG6,G7,0\n", "must be a positive");
    bad("from,to\nG6,G7\n", "header must be a,b,delay_s");
    let e = run_err(cosim().args(["analyze", "--k", "11"]).arg("--out").arg(&out));
    assert!(e.contains("k = 11"), "{e}");
    assert!(!out.exists());
}

/// The two t^max* values are one explained difference: `cosim analyze`
/// reads NE-39 as Table III does and also gives the network-as-given
/// value, which is what `cosim run` uses and reports (and what
/// `analyze --as-given` gives).
#[test]
fn the_two_t_max_star_values_are_explained() {
    let dir = scratch("tmax-two");
    let json = |extra: &[&str]| -> serde_json::Value {
        let o = run_ok(
            cosim().arg("analyze").args(extra).arg("--json").arg("--out").arg(dir.join(extra.len().to_string())),
        );
        serde_json::from_slice(&o.stdout).unwrap()
    };
    let table_iii = json(&[]);
    let given = json(&["--as-given"]);
    run_ok(cosim().args(["run", "--in-process", "--t-end", "1", "--out"]).arg(dir.join("run")));
    let run = crate::common::summary(&dir.join("run"));
    let run_t = run["t_max_star_s"].as_f64().unwrap();
    assert_eq!(given["t_max_star_s"].as_f64().unwrap(), run_t);
    assert_eq!(table_iii["t_max_star_as_given"]["tmax_s"].as_f64().unwrap(), run_t);
    let t3 = table_iii["t_max_star_s"].as_f64().unwrap();
    assert!((t3 - run_t).abs() > 1e-4, "the readings no longer differ: {t3} vs {run_t}");
    assert!(given["t_max_star_as_given"].is_null());
    let note = run["t_max_star_network"].as_str().unwrap();
    assert!(note.contains(&format!("{t3:.4} s")) && note.contains("as given"), "{note}");
    let o = run_ok(cosim().arg("analyze").arg("--out").arg(dir.join("text")));
    let text = String::from_utf8_lossy(&o.stdout);
    assert!(text.contains(&format!("{run_t:.5} s between")), "{text}");
}
