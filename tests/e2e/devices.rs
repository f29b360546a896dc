//! Devices that speak the grid's protocols (docs/devices.md): a PDC we did
//! not write (pyPMU, PyPI `synchrophasor`) reads the plant's C37.118.2
//! stream over TCP and over UDP, through the PMU link's emulated delay and
//! outages, and its values are the trajectory's; bad PMU input is refused
//! before anything runs.

use crate::common::*;
use std::path::Path;

fn python() -> String {
    std::env::var("COSIM_PYTHON").unwrap_or_else(|_| "python3".into())
}

fn csv(path: &Path) -> (Vec<String>, Vec<Vec<String>>) {
    let text = std::fs::read_to_string(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    let mut lines = text.lines();
    let header = lines.next().unwrap().split(',').map(str::to_string).collect();
    (header, lines.map(|l| l.split(',').map(str::to_string).collect()).collect())
}

fn at(header: &[String], name: &str) -> usize {
    header.iter().position(|h| h == name).unwrap_or_else(|| panic!("no column {name} in {header:?}"))
}

/// A frame's time from its SOC and FRACSEC's fraction (TIME_BASE 1e6).
fn frame_time(f: &serde_json::Value, epoch: f64) -> f64 {
    f["soc"].as_f64().unwrap() - epoch + f["frasec"][0].as_f64().unwrap() * 1e-6
}

#[test]
fn a_pdc_reads_the_stream_over_tcp_and_its_values_are_the_trajectorys() {
    let dir = scratch("pmu-tcp");
    let port = std::net::TcpListener::bind("127.0.0.1:0").unwrap().local_addr().unwrap().port();
    // Lockstep, held at tick 0 until the PDC sends start; a 3-cycle window
    // (50 ticks of 1 ms) so the estimate is a whole number of ticks.
    let body = format!(
        "name = \"pmu\"\nt_end_s = 2.0\n[output]\ncolumns = [\"voltage\", \"frequency\"]\n\
         [pmu]\nserve = \"tcp:127.0.0.1:{port}\"\nwait_for_start = true\nfloat_freq = \"deviation\"\n\
         window_cycles = 3.0\nbranches = [\"39-1\"]\n"
    );
    let sc = write_scenario(&dir, "pmu", &body);
    let out = dir.join("r");
    let run = cosim()
        .arg("run")
        .arg(&sc)
        .arg("--out")
        .arg(&out)
        .stdout(std::process::Stdio::null())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    let script = repo_root().join("tests/e2e/python/pmu_pdc.py");
    let o = std::process::Command::new(python()).arg(script).args(["tcp", &port.to_string()]).output().unwrap();
    let r = run.wait_with_output().unwrap();
    assert!(r.status.success(), "{}", String::from_utf8_lossy(&r.stderr));
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert!(v["header"].as_str().unwrap().contains("10 PMUs at 30 frames/s"), "{}", v["header"]);
    let cfg = &v["config"];
    assert_eq!(
        (cfg["id_code"].as_u64(), cfg["num_pmu"].as_u64(), cfg["data_rate"].as_i64()),
        (Some(1), Some(10), Some(30))
    );
    assert_eq!(cfg["time_base"].as_u64(), Some(1_000_000));
    let pmu: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(out.join("pmu.json")).unwrap()).unwrap();
    let epoch = pmu["epoch_soc"].as_f64().unwrap();
    // Every frame of 0..2 s at 30 frames/s reached the PDC, each 10 ms
    // (the PMU link's default delay) after its sample; the frame of 2.0 s
    // was still on its way when the run ended.
    let frames = v["frames"].as_array().unwrap();
    assert_eq!(frames.len(), 60, "{}", frames.len());
    let (ph, log) = csv(&out.join("pmu.csv"));
    let delivered: Vec<&Vec<String>> = log.iter().filter(|r| r[at(&ph, "fate")] == "delivered").collect();
    assert_eq!(delivered.len(), 60);
    assert_eq!(log.last().map(|r| (r[0].as_str(), r[at(&ph, "fate")].as_str())), Some(("60", "in_flight")));
    assert_eq!(pmu["link"]["in_flight"].as_u64(), Some(1), "{pmu}");
    for r in &delivered {
        let sent: u64 = r[at(&ph, "sent_tick")].parse().unwrap();
        let due: u64 = r[at(&ph, "delivered_tick")].parse().unwrap();
        assert_eq!((due - sent, r[at(&ph, "receivers")].as_str()), (10, "1"), "{r:?}");
    }
    assert_eq!(pmu["link"]["delivered"].as_u64(), Some(60), "{pmu}");
    // The refused commands are logged; the run went on.
    let events = std::fs::read_to_string(out.join("pmu_events.csv")).unwrap();
    assert!(events.lines().any(|l| l.contains(",refused,") && l.contains("CHK")), "{events}");
    assert!(events.lines().any(|l| l.contains(",refused,") && l.contains("SendCfg3")), "{events}");
    for c in ["SendHeader", "SendCfg2", "On"] {
        assert!(events.lines().any(|l| l.contains(",command,") && l.ends_with(&format!("\"{c}\""))), "{c}: {events}");
    }
    let (th, traj) = csv(&out.join("trajectory.csv"));
    let val = |k: usize, col: &str| -> f64 { traj[k][at(&th, col)].parse().unwrap() };
    let mut checked = 0;
    for (n, f) in frames.iter().enumerate() {
        let t = frame_time(f, epoch);
        assert!((t - n as f64 / 30.0).abs() < 1e-6, "frame {n} at {t}");
        if n % 3 != 0 {
            continue; // between ticks: interpolated (edge's own tests)
        }
        let k = (t * 1000.0).round() as usize;
        for (p, site) in pmu["pmus"].as_array().unwrap().iter().enumerate() {
            let bus = site["bus"].as_u64().unwrap() as u32;
            let v_base = site["v_base_v"].as_f64().unwrap();
            let (mag, _) = (f["phasors"][p][0][0].as_f64().unwrap(), f["phasors"][p][0][1].as_f64().unwrap());
            let want = val(k, &format!("v_pu_B{bus}"));
            assert!((mag / v_base - want).abs() < 1e-6 * want, "frame {n} B{bus}: |V| {} vs {want}", mag / v_base);
            let w = f["analog"][p][0].as_f64().unwrap();
            // The analog is named as the trajectory's speed column.
            let want = val(k, site["analogs"][0].as_str().unwrap());
            assert!((w - want).abs() < 1e-6, "frame {n} B{bus}: speed {w} vs {want}");
            // FREQ: the angle's rate over the last 50 ticks, the mean of the
            // trajectory's per-tick bus frequencies (f0 before tick 1);
            // DFREQ: that estimate's change over the window before it.
            let mean = |to: i64| -> f64 {
                (to - 49..=to)
                    .map(|j| if j >= 1 { val(j as usize, &format!("f_hz_B{bus}")) - 60.0 } else { 0.0 })
                    .sum::<f64>()
                    / 50.0
            };
            let (dev, rocof) = (mean(k as i64), (mean(k as i64) - mean(k as i64 - 50)) / 0.05);
            let got = f["freq"][p].as_f64().unwrap();
            assert!((got - dev).abs() < 1e-6, "frame {n} B{bus}: FREQ {got} vs {dev}");
            let got = f["dfreq"][p].as_f64().unwrap();
            assert!((got - rocof).abs() < 1e-4 + 1e-6 * rocof.abs(), "frame {n} B{bus}: DFREQ {got} vs {rocof}");
            checked += 1;
        }
    }
    assert_eq!(checked, 20 * 10);
    // Frame 0 is the power flow's steady state: the phasor angles and the
    // current of branch 1-39 at bus 39 against `cosim powerflow` of NE-39.
    let pf = dir.join("pf");
    run_ok(cosim().args(["powerflow", "--case", "ne39", "--out"]).arg(&pf));
    let (bh, buses) = csv(&pf.join("buses.csv"));
    let f0 = &frames[0];
    for (p, site) in pmu["pmus"].as_array().unwrap().iter().enumerate() {
        let bus = site["bus"].as_u64().unwrap().to_string();
        let row = buses.iter().find(|r| r[0] == bus).unwrap();
        let want: f64 = row[at(&bh, "angle_deg")].parse::<f64>().unwrap().to_radians();
        let got = f0["phasors"][p][0][1].as_f64().unwrap();
        assert!((got - want).abs() < 1e-5, "B{bus}: angle {got} vs the power flow's {want}");
    }
    let (brh, branches) = csv(&pf.join("branches.csv"));
    let b = branches.iter().find(|r| r[0] == "1" && r[1] == "39").expect("branch 1-39");
    let (p_mw, q_mvar): (f64, f64) =
        (b[at(&brh, "p_to_mw")].parse().unwrap(), b[at(&brh, "q_to_mvar")].parse().unwrap());
    let site = &pmu["pmus"][0];
    assert_eq!((site["bus"].as_u64(), site["phasors"][1].as_str()), (Some(39), Some("I_39-1")), "{site}");
    let (vm, va) = (f0["phasors"][0][0][0].as_f64().unwrap(), f0["phasors"][0][0][1].as_f64().unwrap());
    let (im, ia) = (f0["phasors"][0][1][0].as_f64().unwrap(), f0["phasors"][0][1][1].as_f64().unwrap());
    // S = 3 V conj(I), phase to neutral.
    let (p, q) = (3.0 * vm * im * (va - ia).cos() * 1e-6, 3.0 * vm * im * (va - ia).sin() * 1e-6);
    assert!(
        (p - p_mw).abs() < 0.05 && (q - q_mvar).abs() < 0.05,
        "S at 39 on 1-39: {p} MW {q} Mvar vs {p_mw} {q_mvar}"
    );
    // Every branch at bus 39 (1-39 and 9-39) is closed: no bit set.
    assert_eq!(f0["digital"][0][0].as_u64(), Some(0), "{}", f0["digital"]);
}

#[test]
fn a_udp_device_gets_the_stream_in_real_time_through_its_link_and_nothing_in_an_outage() {
    let dir = scratch("pmu-udp");
    let mut pdc = std::process::Command::new(python())
        .arg(repo_root().join("tests/e2e/python/pmu_pdc.py"))
        .arg("udp")
        .stdin(std::process::Stdio::piped())
        .stdout(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    let mut stdout = std::io::BufReader::new(pdc.stdout.take().unwrap());
    let mut line = String::new();
    std::io::BufRead::read_line(&mut stdout, &mut line).unwrap();
    let port: u16 = line.trim().parse().unwrap();
    let body = "name = \"pmu-udp\"\nt_end_s = 2.0\n[pmu]\nfloat_freq = \"deviation\"\n\
                [pmu.link]\ndelay_ms = 20.0\n\
                [[outage]]\nlinks = [\"pmu\"]\nfrom_s = 1.0\nto_s = 1.5\n";
    let sc = write_scenario(&dir, "pmu", body);
    let out = dir.join("r");
    run_ok(
        cosim().arg("run").arg(&sc).args(["--realtime", "--pmu", &format!("udp:127.0.0.1:{port}"), "--out"]).arg(&out),
    );
    drop(pdc.stdin.take());
    let mut text = String::new();
    std::io::Read::read_to_string(&mut stdout, &mut text).unwrap();
    assert!(pdc.wait().unwrap().success());
    let v: serde_json::Value = serde_json::from_str(&text).unwrap();
    assert!(v["configs"].as_u64().unwrap() >= 1 && v["undecoded"].as_u64() == Some(0), "{v}");
    let pmu: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(out.join("pmu.json")).unwrap()).unwrap();
    let epoch = pmu["epoch_soc"].as_f64().unwrap();
    assert_eq!(pmu["time_quality"].as_u64(), Some(0x0A), "real time at factor 1: within 1 s of UTC");
    let got: Vec<u64> =
        v["frames"].as_array().unwrap().iter().map(|f| (frame_time(f, epoch) * 30.0).round() as u64).collect();
    // A frame is lost when sent or due (20 ms later) in the outage; the
    // one of 2.0 s is due after the run's end.
    let lost = |n: u64| {
        let t = n as f64 / 30.0;
        (1.0..1.5).contains(&t) || (1.0..1.5).contains(&(t + 0.02))
    };
    let want: Vec<u64> = (0..60).filter(|&n| !lost(n)).collect();
    assert_eq!(got, want, "the frames received");
    let (ph, log) = csv(&out.join("pmu.csv"));
    let fate = |n: u64| log.iter().find(|r| r[0] == n.to_string()).map(|r| r[at(&ph, "fate")].clone()).unwrap();
    for n in 0..=60 {
        let want = if n == 60 {
            "in_flight"
        } else if lost(n) {
            "dropped_outage"
        } else {
            "delivered"
        };
        assert_eq!(fate(n), want, "frame {n}");
    }
    assert_eq!(pmu["link"]["dropped_outage"].as_u64(), Some((0..=60).filter(|&n| lost(n)).count() as u64), "{pmu}");
    // Real time: each departure's lateness against its due time, summed up.
    let late = &pmu["departure_lateness"];
    assert_eq!(late["frames"].as_u64(), Some(want.len() as u64), "{pmu}");
    assert!(late["p50_ms"].as_f64().unwrap() <= late["p99_ms"].as_f64().unwrap(), "{late}");
    assert!(out.join("latency/pmu_departure_lateness.hgrm").exists());
    for r in log.iter().filter(|r| r[at(&ph, "fate")] == "delivered") {
        assert!(!r[at(&ph, "lateness_ms")].is_empty(), "{r:?}");
    }
}

#[test]
fn bad_pmu_input_is_refused_before_anything_runs() {
    let dir = scratch("pmu-bad");
    let busy = std::net::TcpListener::bind("127.0.0.1:0").unwrap();
    let busy_port = busy.local_addr().unwrap().port();
    let cases: Vec<(Vec<String>, String)> = vec![
        (vec!["--pmu".into(), "tcp:plant:4712".into()], "give tcp:HOST:PORT or udp:HOST:PORT".into()),
        (vec!["--pmu".into(), "udp:127.0.0.1:0".into()], "a UDP stream needs the device's port".into()),
        (vec!["--pmu".into(), "tcp:127.0.0.1:4712".into(), "--pmu-rate".into(), "500".into()], "rate_fps = 500".into()),
        (
            vec![
                "--pmu".into(),
                "tcp:127.0.0.1:4712".into(),
                "--pmu-rate".into(),
                "240".into(),
                "--set".into(),
                "tick_ms=10".into(),
            ],
            "the tick of 10 ms gives 100 at most".into(),
        ),
        (
            vec!["--pmu".into(), "tcp:127.0.0.1:4712".into(), "--pmu-buses".into(), "30,999".into()],
            "pmu.buses[1] = 999: the case has no bus 999".into(),
        ),
        (
            vec!["--pmu".into(), "tcp:127.0.0.1:4712".into(), "--pmu-buses".into(), "30,30".into()],
            "bus 30 is listed twice".into(),
        ),
        (
            vec!["--pmu".into(), "tcp:127.0.0.1:4712".into(), "--set".into(), "pmu.branches=[\"30-31\"]".into()],
            "the case has no branch 30-31".into(),
        ),
        (
            vec!["--pmu".into(), "tcp:127.0.0.1:4712".into(), "--set".into(), "pmu.branches=[\"16-19\"]".into()],
            "measured at bus 16, which has no PMU".into(),
        ),
        (
            vec!["--pmu".into(), "udp:127.0.0.1:4712".into(), "--set".into(), "pmu.wait_for_start=true".into()],
            "wait_for_start = true needs serve".into(),
        ),
        (
            vec!["--pmu".into(), "tcp:127.0.0.1:4712".into(), "--set".into(), "pmu.format=\"double\"".into()],
            "pmu.format = 'double'".into(),
        ),
        (
            vec!["--pmu".into(), "tcp:127.0.0.1:4712".into(), "--set".into(), "pmu.link.loss=2".into()],
            "pmu.link".into(),
        ),
        (vec!["--pmu-rate".into(), "60".into()], "give --pmu".into()),
        (vec!["--pmu".into(), "tcp:127.0.0.1:4712".into(), "--in-process".into()], "run without --in-process".into()),
        (
            vec!["--pmu".into(), format!("tcp:127.0.0.1:{busy_port}")],
            format!("pmu.serve = tcp:127.0.0.1:{busy_port}: Address already in use"),
        ),
    ];
    for (i, (args, words)) in cases.iter().enumerate() {
        let out = dir.join(format!("out{i}"));
        let run = format!("pmubad{i}x{}", std::process::id());
        let e = run_err(cosim().arg("run").args(args).args(["--t-end", "1", "--run-id", &run, "--out"]).arg(&out));
        assert!(e.contains(words.as_str()), "case {i} {args:?}: {e}");
        assert!(!out.exists(), "case {i}: {} was created", out.display());
        assert!(entries_with(&dir, "").is_empty(), "case {i} left {:?}", entries_with(&dir, ""));
        assert!(run_files_left(&run).is_empty(), "case {i}: {:?}", run_files_left(&run));
    }
}
