//! Devices that speak the grid's protocols (docs/devices.md): a PDC we did
//! not write (pyPMU, PyPI `synchrophasor`) reads the plant's C37.118.2
//! stream over TCP and over UDP, through the PMU link's emulated delay and
//! outages, and its values are the trajectory's; pymodbus writes storage
//! set-points that pass the device -> plant link and a watchdog; the
//! wide-area damping example closes the loop over both; bad device input
//! is refused before anything runs.

use crate::common::*;
use std::path::Path;

fn python() -> String {
    std::env::var("COSIM_PYTHON").unwrap_or_else(|_| "python3".into())
}

/// The UDP receiver of tests/e2e/python/pmu_pdc.py (pyPMU's frame
/// classes), started: the process, its output, and the port it listens on
/// (its first line).
fn udp_pdc() -> (std::process::Child, std::io::BufReader<std::process::ChildStdout>, u16) {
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
    (pdc, stdout, port)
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
#[cfg_attr(no_python_synchrophasor, ignore = "python3 has no synchrophasor (pip install synchrophasor)")]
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
    for c in ["SendHeader", "SendCfg2", "SendCfg3", "On"] {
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
    // CFG-3, which pyPMU cannot decode, through Wireshark's dissector:
    // 10 PMUs, their stations, CHK good, with frame 0 decoded by it.
    #[cfg(not(no_tshark))]
    {
        let hex = v["cfg3"].as_str().unwrap();
        let cfg3: Vec<u8> =
            (0..hex.len()).step_by(2).map(|i| u8::from_str_radix(&hex[i..i + 2], 16).unwrap()).collect();
        let pcap = dir.join("cfg3.pcap");
        std::fs::write(&pcap, edge::pcap::udp_capture(&[cfg3], 1_700_000_000)).unwrap();
        let o = std::process::Command::new("tshark")
            .arg("-r")
            .arg(&pcap)
            .args(["-d", "udp.port==4713,synphasor", "-T", "fields", "-E", "separator=|", "-E", "occurrence=a"])
            .args(["-e", "synphasor.frtype", "-e", "synphasor.checksum.status", "-e", "synphasor.conf.numpmu"])
            .args(["-e", "synphasor.station_name", "-e", "synphasor.conf.svc_class", "-e", "synphasor.conf.window"])
            .output()
            .unwrap();
        let text = String::from_utf8_lossy(&o.stdout);
        let f: Vec<&str> = text.trim().split('|').collect();
        assert_eq!(&f[..3], ["0x0005", "1", "10"], "{text}");
        assert!(f[3].starts_with("B39,B31,B32"), "{text}");
        // A 3-cycle window (50 ms at 60 Hz) is an M-class measurement
        // (which Wireshark calls "Monitoring").
        assert!(f[4].starts_with("Monitoring,") && f[5].starts_with("50000,"), "{text}");
    }
}

#[test]
#[cfg_attr(no_python_synchrophasor, ignore = "python3 has no synchrophasor (pip install synchrophasor)")]
fn a_udp_device_gets_the_stream_in_real_time_through_its_link_and_nothing_in_an_outage() {
    let dir = scratch("pmu-udp");
    let (mut pdc, mut stdout, port) = udp_pdc();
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
fn bad_device_input_is_refused_before_anything_runs() {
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
        (
            vec!["--pmu".into(), "tcp:127.0.0.1:65534".into(), "--set".into(), "pmu.streams=\"each\"".into()],
            "one stream per PMU takes ports 65534 to 65543 (past 65535)".into(),
        ),
        (
            vec!["--pmu".into(), "tcp:127.0.0.1:4712".into(), "--set".into(), "pmu.streams=\"many\"".into()],
            "pmu.streams = 'many'".into(),
        ),
        (vec!["--modbus".into(), "127.0.0.1:1502".into()], "give --realtime, or --device-deadline-ms".into()),
        (
            vec!["--realtime".into(), "--modbus".into(), "plant-pc:1502".into()],
            "modbus.serve = 'plant-pc:1502': give HOST:PORT with HOST an IP".into(),
        ),
        (
            vec!["--realtime".into(), "--modbus".into(), format!("127.0.0.1:{busy_port}")],
            format!("modbus.serve = 127.0.0.1:{busy_port}: Address already in use"),
        ),
        (
            vec![
                "--realtime".into(),
                "--modbus".into(),
                "127.0.0.1:1502".into(),
                "--device-deadline-ms".into(),
                "100".into(),
            ],
            "a real-time run waits for nobody".into(),
        ),
        (vec!["--device-deadline-ms".into(), "100".into()], "give --modbus HOST:PORT".into()),
        (
            vec!["--modbus".into(), "127.0.0.1:1502".into(), "--device-deadline-ms".into(), "100000".into()],
            "modbus.deadline_ms = 100000".into(),
        ),
        (
            vec!["--realtime".into(), "--modbus".into(), "127.0.0.1:1502".into(), "--modbus-watchdog-ms=-5".into()],
            "modbus.watchdog_ms = -5".into(),
        ),
        (
            vec![
                "--modbus".into(),
                "127.0.0.1:1502".into(),
                "--device-deadline-ms".into(),
                "100".into(),
                "--in-process".into(),
            ],
            "run without --in-process".into(),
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

/// A Modbus TCP device (pymodbus) sets G3's storage set-point in a
/// real-time run (8 s) with no built-in law: each write reaches the plant 30 ms
/// (the `modbus` link's delay) after it came in; u_pu_G3 is the set-point
/// from the later of the set-point's and the enable's arrival, until the
/// watchdog (500 ms without a write) gives the unit back to its law (0
/// here); a set-point beyond the storage limit is refused with exception
/// 3, logged, and changes nothing.
#[test]
#[cfg_attr(no_python_pymodbus, ignore = "python3 has no pymodbus (pip install pymodbus)")]
fn a_modbus_write_passes_its_link_and_a_silent_device_falls_back_to_its_law() {
    let dir = scratch("modbus-device");
    let port = std::net::TcpListener::bind("127.0.0.1:0").unwrap().local_addr().unwrap().port();
    let sc = write_scenario(
        &dir,
        "none",
        "name = \"modbus\"\nt_end_s = 8.0\n[control]\nkind = \"none\"\n[modbus.link]\ndelay_ms = 30.0\n",
    );
    let out = dir.join("r");
    let run = cosim()
        .arg("run")
        .arg(&sc)
        .args(["--realtime", "--modbus", &format!("127.0.0.1:{port}"), "--modbus-watchdog-ms", "500", "--out"])
        .arg(&out)
        .stdout(std::process::Stdio::null())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    let script = repo_root().join("tests/e2e/python/modbus_setpoint.py");
    let o = std::process::Command::new(python()).arg(script).arg(port.to_string()).output().unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!((v["write"].as_bool(), v["enable"].as_bool()), (Some(false), Some(false)), "{v}");
    assert_eq!(v["too_big"].as_u64(), Some(3), "{v}");
    assert!((v["read"].as_f64().unwrap() - 0.2).abs() < 1e-7, "{v}");
    let r = run.wait_with_output().unwrap();
    assert!(r.status.success(), "{}", String::from_utf8_lossy(&r.stderr));
    let (h, log) = csv(&out.join("modbus.csv"));
    let tick_of = |what: &str, reason: &str| -> u64 {
        let l = log
            .iter()
            .find(|l| l[1] == what && (reason.is_empty() || l[at(&h, "reason")] == reason))
            .unwrap_or_else(|| panic!("no {what} {reason} in {log:?}"));
        l[0].parse().unwrap()
    };
    let (set, on) = (tick_of("setpoint", ""), tick_of("enable", ""));
    assert_eq!(set, tick_of("received", "setpoint") + 30, "{log:?}");
    assert_eq!(on, tick_of("received", "enable") + 30, "{log:?}");
    let from = set.max(on);
    let dog = tick_of("watchdog", "");
    assert_eq!(dog, from + 500, "{log:?}");
    assert!(log.iter().any(|l| l[1] == "refused" && l[at(&h, "code")] == "3"), "{log:?}");
    let (th, traj) = csv(&out.join("trajectory.csv"));
    let c = at(&th, "u_pu_G3");
    for (k, row) in traj.iter().enumerate() {
        let u: f64 = row[c].parse().unwrap();
        let want = if (from..dog).contains(&(k as u64)) { 0.2f32 as f64 } else { 0.0 };
        assert!((u - want).abs() < 1e-6, "tick {k}: u_pu_G3 = {u}, want {want} (set from {from}, watchdog at {dog})");
    }
    let m: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("modbus.json")).unwrap()).unwrap();
    assert_eq!((m["link"]["sent"].as_u64(), m["link"]["delivered"].as_u64()), (Some(2), Some(2)), "{m}");
}

/// The example's README (examples/wide-area-damping) runs as written: the
/// controller answers every frame of the lockstep run, its set-points take
/// effect the two links' 20 ms after the sample they answer, and it damps
/// the machines' swings against each other; the real-time command holds
/// its clock with the device in the loop (10 s here, 60 s in the README).
#[test]
#[cfg_attr(no_python_synchrophasor, ignore = "python3 has no synchrophasor (pip install synchrophasor)")]
#[cfg_attr(no_python_pymodbus, ignore = "python3 has no pymodbus (pip install pymodbus)")]
fn the_wide_area_damping_example_damps_the_swings() {
    let dir = scratch("wams");
    let readme = std::fs::read_to_string(repo_root().join("examples/wide-area-damping/README.md")).unwrap();
    let mut blocks: Vec<Vec<String>> = Vec::new();
    let mut inside = false;
    for line in readme.lines() {
        if line.trim_start().starts_with("```") {
            inside = line.trim() == "```sh";
            if inside {
                blocks.push(Vec::new());
            }
            continue;
        }
        if inside {
            blocks.last_mut().unwrap().push(line.trim().to_string());
        }
    }
    assert_eq!(blocks.len(), 2, "{blocks:?}");
    // The project's README shows the first pair as it is here.
    let top = std::fs::read_to_string(repo_root().join("README.md")).unwrap();
    let at_damping = top.find("damping.py --pmu").expect("README.md shows the damping example");
    let start = top[..at_damping].rfind("```sh\n").unwrap() + 6;
    let end = start + top[start..].find("```").unwrap();
    let shown: Vec<String> = top[start..end].lines().map(|l| l.trim().to_string()).collect();
    assert_eq!(shown, blocks[0], "README.md's damping example differs from examples/wide-area-damping/README.md");
    // Each block: `cosim run ... &` and the controller; run with this
    // build's cosim and the test's Python, on free ports, results here.
    let free = || std::net::TcpListener::bind("127.0.0.1:0").unwrap().local_addr().unwrap().port().to_string();
    let run_block = |block: &[String], out: &Path, t_end: Option<&str>| -> String {
        let (pmu, modbus) = (free(), free());
        let words = |l: &str| -> Vec<String> {
            l.trim_end_matches('&')
                .replace("4712", &pmu)
                .replace("1502", &modbus)
                .split_whitespace()
                .map(str::to_string)
                .collect()
        };
        let run_words = words(&block[0]);
        assert_eq!(&run_words[..2], ["cosim", "run"], "{block:?}");
        let mut cmd = cosim();
        cmd.current_dir(repo_root());
        let mut it = run_words[1..].iter();
        while let Some(a) = it.next() {
            match a.as_str() {
                "--out" => {
                    it.next();
                    cmd.arg("--out").arg(out);
                }
                "--t-end" if t_end.is_some() => {
                    it.next();
                    cmd.args(["--t-end", t_end.unwrap()]);
                }
                _ => {
                    cmd.arg(a);
                }
            }
        }
        let run = cmd.stdout(std::process::Stdio::null()).stderr(std::process::Stdio::piped()).spawn().unwrap();
        let dev_words = words(&block[1]);
        assert!(dev_words[0].ends_with("python") && dev_words[1].ends_with("damping.py"), "{block:?}");
        let dev = std::process::Command::new(python()).current_dir(repo_root()).args(&dev_words[1..]).output().unwrap();
        let r = run.wait_with_output().unwrap();
        assert!(r.status.success(), "{}", String::from_utf8_lossy(&r.stderr));
        assert!(dev.status.success(), "{}", String::from_utf8_lossy(&dev.stderr));
        String::from_utf8_lossy(&dev.stderr).into_owned()
    };
    let out = dir.join("lockstep");
    let said = run_block(&blocks[0], &out, None);
    assert!(said.contains("damping: 300 frames answered for 10 units"), "{said}");
    let m: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("modbus.json")).unwrap()).unwrap();
    assert_eq!(m["missed_deadlines"].as_u64(), Some(0), "{m}");
    let e2e = std::fs::read_to_string(out.join("latency/setpoint_end_to_end.hgrm")).unwrap();
    assert!(e2e.contains("#[Max     =    20015.000"), "20 ms of the two links (HdrHistogram's 3 digits): {e2e}");
    // The same scenario without the device: the storage does nothing.
    let alone = dir.join("alone");
    run_ok(
        cosim()
            .current_dir(repo_root())
            .args([
                "run",
                "examples/wide-area-damping/scenario.toml",
                "--set",
                "pmu.serve=\"\"",
                "--set",
                "modbus.serve=\"\"",
                "--out",
            ])
            .arg(&alone),
    );
    // RMS of every speed's difference from the machines' mean, 1 to 10 s.
    let spread = |dir: &Path| -> f64 {
        let (h, rows) = csv(&dir.join("trajectory.csv"));
        let cols: Vec<usize> = (1..=10).map(|g| at(&h, &format!("omega_pu_G{g}"))).collect();
        let (mut sum, mut n) = (0.0, 0.0);
        for r in rows.iter().filter(|r| r[0].parse::<f64>().unwrap() >= 1.0) {
            let w: Vec<f64> = cols.iter().map(|&c| r[c].parse().unwrap()).collect();
            let mean = w.iter().sum::<f64>() / 10.0;
            sum += w.iter().map(|x| (x - mean).powi(2)).sum::<f64>();
            n += 10.0;
        }
        (sum / n).sqrt()
    };
    let (with, without) = (spread(&out), spread(&alone));
    assert!(with < 0.5 * without, "speed spread {with:.3e} pu with the controller, {without:.3e} without");
    // Real time, 10 s: the clock held (no slips), every frame out and its lateness summed up.
    let rt = dir.join("realtime");
    let said = run_block(&blocks[1], &rt, Some("10"));
    assert!(said.contains("frames answered"), "{said}");
    let pmu: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(rt.join("pmu.json")).unwrap()).unwrap();
    assert!(pmu["departure_lateness"]["frames"].as_u64().unwrap() >= 299, "{pmu}");
    assert!(rt.join("latency/device_response.hgrm").exists());
}

/// `cosim inject` on the PMU link: the plant, which owns it, answers; an
/// outage started and stopped live drops exactly the frames sent between
/// the two ticks the answers name, the device receives none of
/// them, device_injections.csv logs both, and an attack (a device link
/// carries frames, not records) is refused with the reason.
#[test]
#[cfg_attr(no_python_synchrophasor, ignore = "python3 has no synchrophasor (pip install synchrophasor)")]
fn a_live_outage_on_the_pmu_link_through_cosim_inject() {
    use std::time::Duration;
    let dir = scratch("pmu-inject");
    let (mut pdc, mut stdout, port) = udp_pdc();
    let sc = write_scenario(&dir, "pmu", "name = \"pmu-inject\"\nt_end_s = 10.0\n[pmu]\nfloat_freq = \"deviation\"\n");
    let out = dir.join("r");
    let run = format!("pmuinj{}", std::process::id());
    let child = cosim()
        .arg("run")
        .arg(&sc)
        .args(["--realtime", "--pmu", &format!("udp:127.0.0.1:{port}"), "--run-id", &run, "--out"])
        .arg(&out)
        .stdout(std::process::Stdio::null())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    wait_until("the run lists its links", Duration::from_secs(60), || {
        cosim().args(["inject", "--run", &run, "--list"]).output().unwrap().status.success()
    });
    let listed = String::from_utf8(cosim().args(["inject", "--run", &run, "--list"]).output().unwrap().stdout).unwrap();
    assert!(listed.lines().any(|l| l == "pmu"), "{listed}");
    let tick_of = |o: &std::process::Output| -> u64 {
        let text = String::from_utf8_lossy(&o.stdout);
        text.trim().rsplit(' ').next().unwrap().parse().unwrap_or_else(|_| panic!("{text}"))
    };
    let start = tick_of(&run_ok(cosim().args(["inject", "--run", &run, "--links", "pmu", "--outage", "start"])));
    let e = run_err(cosim().args(["inject", "--run", &run, "--links", "pmu", "--attack", "bias", "--value", "1"]));
    assert!(e.contains("a device's link takes outages and DoS windows"), "{e}");
    // Half a second of outage, at least: wait for the plant's progress.
    let progress = || -> u64 {
        entries_with(&dir, ".partial")
            .iter()
            .find_map(|p| std::fs::read_to_string(dir.join(p).join("progress.txt")).ok())
            .and_then(|t| t.trim().parse().ok())
            .unwrap_or(0)
    };
    wait_until("the run to pass 1 s after the outage", Duration::from_secs(60), || progress() >= start + 1000);
    let stop = tick_of(&run_ok(cosim().args(["inject", "--run", &run, "--links", "pmu", "--outage", "stop"])));
    let r = child.wait_with_output().unwrap();
    assert!(r.status.success(), "{}", String::from_utf8_lossy(&r.stderr));
    drop(pdc.stdin.take());
    let mut text = String::new();
    std::io::Read::read_to_string(&mut stdout, &mut text).unwrap();
    assert!(pdc.wait().unwrap().success());
    let v: serde_json::Value = serde_json::from_str(&text).unwrap();
    let pmu: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(out.join("pmu.json")).unwrap()).unwrap();
    let epoch = pmu["epoch_soc"].as_f64().unwrap();
    let got: Vec<u64> =
        v["frames"].as_array().unwrap().iter().map(|f| (frame_time(f, epoch) * 30.0).round() as u64).collect();
    // Frame n is sampled and sent at tick ceil(n / 30 s). A live outage
    // drops what is sent from its tick to the stop's; what was already on
    // its way when it began arrives (as on every link, docs/netem.md).
    let sent = |n: u64| ((n as f64 / 30.0) * 1000.0 - 1e-9).ceil() as u64;
    let lost = |n: u64| (start..stop).contains(&sent(n));
    let want: Vec<u64> = (0..300).filter(|&n| !lost(n)).collect();
    assert!(want.len() < 300 - 25, "the outage covers {} frames", 300 - want.len());
    assert_eq!(got, want, "frames received (outage from tick {start} to {stop})");
    let (ph, log) = csv(&out.join("pmu.csv"));
    for r in &log {
        let n: u64 = r[0].parse().unwrap();
        if n < 300 {
            assert_eq!(r[at(&ph, "fate")], if lost(n) { "dropped_outage" } else { "delivered" }, "frame {n}: {r:?}");
        }
    }
    let (ih, inj) = csv(&out.join("device_injections.csv"));
    let rows: Vec<(String, String, String)> =
        inj.iter().map(|r| (r[0].clone(), r[at(&ih, "kind")].clone(), r[at(&ih, "status")].clone())).collect();
    assert_eq!(rows.len(), 3, "{rows:?}");
    assert_eq!((rows[0].0.parse::<u64>().unwrap(), rows[2].0.parse::<u64>().unwrap()), (start, stop), "{rows:?}");
    let emu = std::fs::read_to_string(out.join("injections.csv")).unwrap();
    assert_eq!(emu.lines().count(), 1, "the emulator's log holds none of the device link's: {emu}");
    wait_until("the run's iceoryx2 files to go", Duration::from_secs(30), || run_files_left(&run).is_empty());
}

/// One stream per PMU (`streams = "each"`): the i-th PMU's stream at the
/// given port + i with IDCODE idcode + i, one PMU in its CFG-2; a PDC on
/// each (two at once) gets every frame of its own PMU, whose voltage is
/// the trajectory's.
#[test]
#[cfg_attr(no_python_synchrophasor, ignore = "python3 has no synchrophasor (pip install synchrophasor)")]
fn one_stream_per_pmu_each_read_by_its_own_pdc() {
    let dir = scratch("pmu-each");
    // Two free ports in a row.
    let port = (0..50)
        .find_map(|_| {
            let a = std::net::TcpListener::bind("127.0.0.1:0").ok()?;
            let p = a.local_addr().ok()?.port();
            std::net::TcpListener::bind(("127.0.0.1", p.checked_add(1)?)).ok().map(|_| p)
        })
        .expect("two free ports in a row");
    let body = format!(
        "name = \"each\"\nt_end_s = 1.0\n[output]\ncolumns = [\"voltage\"]\n\
         [pmu]\nserve = \"tcp:127.0.0.1:{port}\"\nstreams = \"each\"\nbuses = [30, 38]\nidcode = 7\n\
         wait_for_start = true\nfloat_freq = \"deviation\"\n"
    );
    let sc = write_scenario(&dir, "each", &body);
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
    let pdcs: Vec<_> = [(port, 7), (port + 1, 8)]
        .iter()
        .map(|(p, id)| {
            std::process::Command::new(python())
                .arg(&script)
                .args(["tcp", &p.to_string(), &id.to_string()])
                .stdout(std::process::Stdio::piped())
                .stderr(std::process::Stdio::piped())
                .spawn()
                .unwrap()
        })
        .collect();
    let outs: Vec<_> = pdcs.into_iter().map(|c| c.wait_with_output().unwrap()).collect();
    let r = run.wait_with_output().unwrap();
    assert!(r.status.success(), "{}", String::from_utf8_lossy(&r.stderr));
    let pmu: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(out.join("pmu.json")).unwrap()).unwrap();
    let epoch = pmu["epoch_soc"].as_f64().unwrap();
    let (th, traj) = csv(&out.join("trajectory.csv"));
    for (o, (id, bus)) in outs.iter().zip([(7, 30), (8, 38)]) {
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
        let cfg = &v["config"];
        assert_eq!((cfg["id_code"].as_u64(), cfg["num_pmu"].as_u64()), (Some(id), Some(1)), "{cfg}");
        assert_eq!(cfg["stations"].as_str().map(str::trim), Some(format!("B{bus}").as_str()), "{cfg}");
        let frames = v["frames"].as_array().unwrap();
        assert_eq!(frames.len(), 30, "0..1 s at 30 frames/s, the last still in the link");
        let v_base =
            pmu["pmus"].as_array().unwrap().iter().find(|p| p["bus"] == bus).unwrap()["v_base_v"].as_f64().unwrap();
        for (n, f) in frames.iter().enumerate().filter(|(n, _)| n % 3 == 0) {
            let k = (frame_time(f, epoch) * 1000.0).round() as usize;
            assert_eq!(k, n * 100 / 3);
            let want: f64 = traj[k][at(&th, &format!("v_pu_B{bus}"))].parse().unwrap();
            let got = f["phasors"][0][0].as_f64().unwrap() / v_base;
            assert!((got - want).abs() < 1e-6 * want, "B{bus} frame {n}: {got} vs {want}");
        }
    }
    let streams = pmu["streams"].as_array().unwrap();
    assert_eq!(streams.len(), 2, "{pmu}");
    assert_eq!(streams[1]["serve"].as_str(), Some(format!("tcp:127.0.0.1:{}", port + 1).as_str()));
    assert_eq!(pmu["link"]["delivered"].as_u64(), Some(60), "{pmu}");
    let (ph, log) = csv(&out.join("pmu.csv"));
    for id in ["7", "8"] {
        assert_eq!(log.iter().filter(|r| r[at(&ph, "stream")] == id && r[at(&ph, "fate")] == "delivered").count(), 30);
    }
}

/// `wait_for_start` with no device: the plant stops the run before tick 0
/// when the join window ends, named with its reason; the results folder is
/// marked incomplete (no trajectory, the PMU logs with their headers
/// only), no staging folder and no iceoryx2 files are left.
#[test]
fn a_stream_nobody_starts_stops_the_run_before_tick_0_named() {
    use std::time::Duration;
    let dir = scratch("pmu-nostart");
    let port = std::net::TcpListener::bind("127.0.0.1:0").unwrap().local_addr().unwrap().port();
    let out = dir.join("r");
    let run = format!("pmunostart{}", std::process::id());
    let e = run_err(
        cosim()
            .args(["run", "--pmu", &format!("tcp:127.0.0.1:{port}"), "--set", "pmu.wait_for_start=true"])
            .args(["--join-timeout-s", "2", "--t-end", "1", "--run-id", &run, "--out"])
            .arg(&out),
    );
    assert!(e.contains("pmu.wait_for_start: no device sent start to tcp:127.0.0.1:"), "{e}");
    let s = summary(&out);
    assert_eq!(s["runner"]["complete"], false, "{s}");
    let stops = s["runner"]["participant_stops"].as_array().unwrap();
    let plant = stops.iter().find(|x| x["participant"] == "plant-sim").unwrap();
    assert_eq!(
        (plant["followed_another"].as_bool(), plant["tick"].is_null()),
        (Some(false), true),
        "before tick 0: {plant}"
    );
    // The plant stopped before it opened its trajectory: no rows to keep.
    assert!(!out.join("trajectory.csv").exists(), "{:?}", entries_with(&out, ""));
    for (f, header) in [("pmu.csv", "frame,stream,"), ("pmu_events.csv", "tick,event,")] {
        let text = std::fs::read_to_string(out.join(f)).unwrap();
        assert!(text.starts_with(header) && text.lines().count() == 1, "{f}: {text}");
    }
    assert!(entries_with(&dir, ".partial").is_empty(), "{:?}", entries_with(&dir, ""));
    wait_until("the run's iceoryx2 files to go", Duration::from_secs(30), || run_files_left(&run).is_empty());
}

/// A lockstep run whose Modbus device never writes: the plant waits the
/// deadline at every tick (no PMU stream), logs each miss with its tick and
/// goes on with the held values (the law's, here none): the run completes,
/// and modbus.json counts the misses.
#[test]
fn a_silent_device_in_lockstep_misses_every_deadline_logged() {
    let dir = scratch("modbus-deadline");
    let port = std::net::TcpListener::bind("127.0.0.1:0").unwrap().local_addr().unwrap().port();
    let out = dir.join("r");
    run_ok(
        cosim()
            .args(["run", "--modbus", &format!("127.0.0.1:{port}"), "--device-deadline-ms", "2"])
            .args(["--set", "control.kind=\"none\"", "--t-end", "0.6", "--out"])
            .arg(&out),
    );
    let (h, log) = csv(&out.join("modbus.csv"));
    let missed: Vec<u64> =
        log.iter().filter(|r| r[at(&h, "what")] == "missed_deadline").map(|r| r[0].parse().unwrap()).collect();
    let (_, traj) = csv(&out.join("trajectory.csv"));
    // Every tick of the trajectory waited and missed, in order.
    assert_eq!(missed, (0..traj.len() as u64).collect::<Vec<_>>(), "{} misses for {} rows", missed.len(), traj.len());
    let m: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("modbus.json")).unwrap()).unwrap();
    assert_eq!(m["missed_deadlines"].as_u64(), Some(missed.len() as u64), "{m}");
    assert_eq!(summary(&out)["runner"]["complete"], true);
}
