//! C37.118.2-2011 frames: the CRC's check value, a data frame and a
//! command frame against bytes written out by the standard's field list,
//! sizes and the time base, malformed frames refused by reason, and
//! pyPMU (PyPI `synchrophasor`, a PDC library this project did not
//! write) decoding our configuration and data frames to the values put in.

use edge::c37118::*;

#[test]
fn crc_is_ccitt_with_its_check_value() {
    // CRC-16/CCITT-FALSE's check value (poly 0x1021, init 0xFFFF).
    assert_eq!(crc_ccitt(b"123456789"), 0x29B1);
}

fn one_pmu(format: Format) -> Config {
    Config {
        float_freq: FloatFreq::Actual,
        idcode: 7,
        time_base: 1_000_000,
        pmus: vec![Pmu {
            station: "BUS 30".into(),
            idcode: 30,
            format,
            phasors: vec![("V30".into(), PhasorKind::Voltage, 915_527)],
            analogs: vec![("SPEED G1".into(), 1)],
            digitals: vec![(std::array::from_fn(|i| format!("BRK{i}")), 0, 0xFFFF)],
            fnom_hz: 60,
            cfgcnt: 1,
        }],
        data_rate: 30,
    }
}

/// Two PMUs in one stream: float polar, and int16 rectangular with a current.
fn two_pmus() -> Config {
    let mut cfg = one_pmu(Format { polar: true, phasor_float: true, analog_float: true, freq_float: true });
    let mut second = cfg.pmus[0].clone();
    second.station = "BUS 39".into();
    second.idcode = 39;
    second.format = Format::default();
    second.phasors.push(("I39-1".into(), PhasorKind::Current, 3_052));
    cfg.pmus.push(second);
    cfg.check().unwrap();
    cfg
}

/// A data frame written out field by field as the standard lists them.
/// Values for a second PMU of two phasors and one analog (as [`two_pmus`]'s), in the decoding tests.
fn second_pmu() -> PmuValues {
    PmuValues {
        stat: 0,
        phasors: vec![(2.0e5, -0.5), (500.0, 1.0)],
        freq_hz: 59.95,
        rocof_hz_per_s: 0.25,
        analogs: vec![-42.0],
        digitals: vec![0],
    }
}

#[test]
fn a_data_frame_is_the_standards_fields_in_order() {
    let format = Format { polar: true, phasor_float: true, analog_float: true, freq_float: true };
    let cfg = one_pmu(format);
    cfg.check().unwrap();
    let stamp = Stamp { soc: 1_700_000_000, fraction: 33_333, quality: 0 };
    let values = PmuValues {
        stat: 0,
        phasors: vec![(345_000.0, -0.25)],
        freq_hz: 59.98,
        rocof_hz_per_s: -0.125,
        analogs: vec![0.9995],
        digitals: vec![0b101],
    };
    let mut out = Vec::new();
    cfg.data_frame(stamp, &[values], &mut out);
    let mut want: Vec<u8> = vec![0xAA, 0x02];
    want.extend_from_slice(&(40u16).to_be_bytes()); // FRAMESIZE: 14 + STAT 2 + phasor 8 + FREQ, DFREQ 8 + ANALOG 4 + DIGITAL 2 + CHK 2
    want.extend_from_slice(&7u16.to_be_bytes()); // IDCODE
    want.extend_from_slice(&1_700_000_000u32.to_be_bytes()); // SOC
    want.extend_from_slice(&33_333u32.to_be_bytes()); // FRACSEC, quality 0
    want.extend_from_slice(&0u16.to_be_bytes()); // STAT
    want.extend_from_slice(&345_000f32.to_be_bytes()); // magnitude
    want.extend_from_slice(&(-0.25f32).to_be_bytes()); // angle
    want.extend_from_slice(&59.98f32.to_be_bytes()); // FREQ
    want.extend_from_slice(&(-0.125f32).to_be_bytes()); // DFREQ
    want.extend_from_slice(&0.9995f32.to_be_bytes()); // ANALOG
    want.extend_from_slice(&0b101u16.to_be_bytes()); // DIGITAL
    let crc = crc_ccitt(&want);
    want.extend_from_slice(&crc.to_be_bytes());
    assert_eq!(out, want);
    assert_eq!(out.len(), cfg.data_frame_size());
    assert_eq!(check_frame(&out), Ok((FrameType::Data as u8, 7)));
}

#[test]
fn sixteen_bit_fields_follow_the_scales() {
    // Rectangular int16 phasors in PHUNIT x 10^-5 V per bit; FREQ in mHz
    // off nominal; DFREQ in 0.01 Hz/s; analogs by their scale.
    let cfg = one_pmu(Format::default());
    let v = PmuValues {
        stat: 0,
        phasors: vec![(1.0e5, 0.0)],
        freq_hz: 60.012,
        rocof_hz_per_s: 0.5,
        analogs: vec![123.0],
        digitals: vec![1],
    };
    let mut out = Vec::new();
    cfg.data_frame(Stamp { soc: 1, fraction: 0, quality: 0 }, &[v], &mut out);
    let be16 = |i: usize| i16::from_be_bytes([out[i], out[i + 1]]);
    assert_eq!(be16(16), (1.0e5 / 9.15527f64).round() as i16); // real part
    assert_eq!(be16(18), 0);
    assert_eq!(be16(20), 12); // 12 mHz
    assert_eq!(be16(22), 50); // 0.5 Hz/s x 100
    assert_eq!(be16(24), 123);
    assert_eq!(out.len(), cfg.data_frame_size());
}

#[test]
fn stamps_split_time_into_soc_and_fracsec() {
    let s = Stamp::at(1_700_000_000, 12.345_678_4, 1_000_000, 0x0A);
    assert_eq!((s.soc, s.fraction), (1_700_000_012, 345_678));
    assert_eq!(s.fracsec(), 0x0A00_0000 | 345_678);
    let s = Stamp::at(0, 0.999_999_9, 1_000_000, 0);
    assert_eq!((s.soc, s.fraction), (1, 0), "rounding carries into the second");
}

#[test]
fn command_frames_are_read_and_bad_ones_refused_by_reason() {
    let mut out = Vec::new();
    command_frame(7, Stamp { soc: 5, fraction: 0, quality: 0 }, 2, &mut out);
    // SYNC AA 42, FRAMESIZE 18, IDCODE, SOC, FRACSEC, CMD, CHK.
    assert_eq!(&out[..4], &[0xAA, 0x42, 0x00, 0x12]);
    assert_eq!(parse_command(&out), Ok((7, Command::On)));
    for (cmd, want) in [
        (1, Command::Off),
        (3, Command::SendHeader),
        (4, Command::SendCfg1),
        (5, Command::SendCfg2),
        (6, Command::SendCfg3),
    ] {
        command_frame(9, Stamp { soc: 5, fraction: 0, quality: 0 }, cmd, &mut out);
        assert_eq!(parse_command(&out), Ok((9, want)));
    }
    command_frame(7, Stamp { soc: 5, fraction: 0, quality: 0 }, 2, &mut out);
    let mut bad = out.clone();
    bad[15] ^= 1;
    assert!(matches!(parse_command(&bad), Err(C37Error::Crc { .. })));
    assert!(matches!(parse_command(&out[..10]), Err(C37Error::Short(10))));
    assert!(matches!(parse_command(&out[..17]), Err(C37Error::Size { said: 18, got: 17 })));
    let mut wrong = out.clone();
    wrong[0] = 0xAB;
    assert!(matches!(parse_command(&wrong), Err(C37Error::Sync(_))));
    command_frame(7, Stamp { soc: 5, fraction: 0, quality: 0 }, 9, &mut out);
    assert_eq!(parse_command(&out), Err(C37Error::UnknownCommand(9)));
    let cfg = one_pmu(Format::default());
    cfg.data_frame(Stamp { soc: 5, fraction: 0, quality: 0 }, &[PmuValues::default()], &mut out);
    assert_eq!(parse_command(&out), Err(C37Error::NotCommand(0)));
}

#[test]
fn configurations_a_frame_cannot_carry_are_refused() {
    let mut c = one_pmu(Format::default());
    c.pmus[0].station = "A STATION NAME TOO LONG".into();
    assert!(c.check().unwrap_err().to_string().contains("at most 16 ASCII bytes"));
    let mut c = one_pmu(Format::default());
    c.pmus[0].fnom_hz = 55;
    assert!(c.check().unwrap_err().to_string().contains("must be 50 or 60"));
    let mut c = one_pmu(Format::default());
    c.time_base = 1 << 24;
    assert!(c.check().unwrap_err().to_string().contains("TIME_BASE"));
}

/// pyPMU reads our CFG-2 and data frames (two PMUs in one stream, one of
/// each number format) and finds the values we wrote, within the format's
/// resolution.
#[test]
#[cfg_attr(no_python_synchrophasor, ignore = "python3 has no synchrophasor module (pip install synchrophasor)")]
fn pypmu_decodes_our_configuration_and_data_frames() {
    let dir = std::env::temp_dir().join(format!("edge-pypmu-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let mut cfg = two_pmus();
    let mut bytes = Vec::new();
    cfg.config_frame(FrameType::Cfg2, Stamp { soc: 1_700_000_000, fraction: 0, quality: 0 }, &mut bytes);
    std::fs::write(dir.join("cfg2.bin"), &bytes).unwrap();
    let frames: Vec<(Stamp, Vec<PmuValues>)> = (0..3u32)
        .map(|i| {
            let t = i as f64 / 30.0;
            let a = PmuValues {
                stat: 0,
                phasors: vec![(345_000.0 + i as f64, 0.1 * i as f64)],
                freq_hz: 60.0 - 0.01 * i as f64,
                rocof_hz_per_s: -0.3,
                analogs: vec![1.0 + 1e-4 * i as f64],
                digitals: vec![0b11],
            };
            let b = second_pmu();
            (Stamp::at(1_700_000_000, t, cfg.time_base, 0), vec![a, b])
        })
        .collect();
    let mut paths = vec![];
    for (i, (stamp, v)) in frames.iter().enumerate() {
        cfg.data_frame(*stamp, v, &mut bytes);
        let p = dir.join(format!("data{i}.bin"));
        std::fs::write(&p, &bytes).unwrap();
        paths.push(p);
    }
    let python = std::env::var("COSIM_PYTHON").unwrap_or_else(|_| "python3".into());
    let script = concat!(env!("CARGO_MANIFEST_DIR"), "/tests/pypmu_decode.py");
    let decode = |paths: &[std::path::PathBuf]| {
        std::process::Command::new(&python).arg(script).arg(dir.join("cfg2.bin")).args(paths).output().unwrap()
    };
    // pyPMU reads a float FREQ as the deviation from nominal: with the
    // standard's reading (the actual frequency, 59.98 Hz) it refuses the
    // frame; with the deviation reading it takes it.
    let o = decode(&paths[..1]);
    assert!(!o.status.success() && String::from_utf8_lossy(&o.stderr).contains("FREQ must be in range"));
    cfg.float_freq = FloatFreq::Deviation;
    for (i, (stamp, v)) in frames.iter().enumerate() {
        cfg.data_frame(*stamp, v, &mut bytes);
        std::fs::write(&paths[i], &bytes).unwrap();
    }
    let o = decode(&paths);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(v["type"], "ConfigFrame2");
    assert_eq!(
        (v["id_code"].as_u64(), v["time_base"].as_u64(), v["num_pmu"].as_u64()),
        (Some(7), Some(1_000_000), Some(2))
    );
    assert_eq!(v["stations"][0].as_str().unwrap().trim(), "BUS 30");
    assert_eq!(v["stations"][1].as_str().unwrap().trim(), "BUS 39");
    assert_eq!(v["data_rate"].as_i64(), Some(30));
    assert_eq!(v["fnom"][0].as_u64(), Some(60));
    let names: Vec<&str> =
        v["channel_names"][1].as_array().unwrap().iter().map(|n| n.as_str().unwrap().trim()).collect();
    assert_eq!(&names[..3], &["V30", "I39-1", "SPEED G1"]);
    for (i, (stamp, vals)) in frames.iter().enumerate() {
        let d = &v["data"][i];
        assert_eq!(d["soc"].as_u64(), Some(stamp.soc as u64));
        assert_eq!(d["frasec"][0].as_u64(), Some(stamp.fraction as u64));
        // PMU 1, floats: equal to f32 precision.
        let f32_close =
            |got: &serde_json::Value, want: f64| (got.as_f64().unwrap() - want).abs() <= want.abs() * 1e-6 + 1e-6;
        assert!(f32_close(&d["phasors"][0][0][0], vals[0].phasors[0].0));
        assert!(f32_close(&d["phasors"][0][0][1], vals[0].phasors[0].1));
        assert!(f32_close(&d["freq"][0], vals[0].freq_hz - 60.0));
        assert!(f32_close(&d["dfreq"][0], vals[0].rocof_hz_per_s));
        assert!(f32_close(&d["analog"][0][0], vals[0].analogs[0]));
        // PMU 2, int16 rectangular: within half a unit of the scale.
        for (k, &(mag, ang)) in vals[1].phasors.iter().enumerate() {
            let unit = cfg.pmus[1].phasors[k].2 as f64 * 1e-5;
            let re = d["phasors"][1][k][0].as_f64().unwrap() * unit;
            let im = d["phasors"][1][k][1].as_f64().unwrap() * unit;
            assert!((re - mag * ang.cos()).abs() <= unit / 2.0 + 1e-9, "phasor {k}: {re} vs {}", mag * ang.cos());
            assert!((im - mag * ang.sin()).abs() <= unit / 2.0 + 1e-9);
        }
        assert_eq!(d["freq"][1].as_i64(), Some(-50)); // 59.95 Hz: -50 mHz
        assert_eq!(d["dfreq"][1].as_i64(), Some(25));
        assert_eq!(d["analog"][1][0].as_i64(), Some(-42));
    }
    let _ = std::fs::remove_dir_all(&dir);
}

mod pmu {
    use edge::pmu::*;
    use std::f64::consts::PI;

    /// A bus voltage of magnitude 1.02 whose angle is `theta(t)`.
    fn feed(e: &mut Estimator, tick_s: f64, until_s: f64, theta: impl Fn(f64) -> f64) {
        let n = (until_s / tick_s).round() as u64;
        for k in 0..=n {
            let t = k as f64 * tick_s;
            e.push(t, &[(1.02 * theta(t).cos(), 1.02 * theta(t).sin())]);
        }
    }

    #[test]
    fn an_off_nominal_frequency_is_read_exactly_between_ticks() {
        // 60.2 Hz on a 60 Hz system: the phasor turns at 0.2 rev/s.
        let tick_s = 1e-3;
        let mut e = Estimator::new(1, tick_s, 60.0, 2.0).unwrap();
        // Frame 29 (0.96667 s) falls between ticks 966 and 967: estimated
        // once tick 967 is in, as a stream reports it.
        feed(&mut e, tick_s, 0.967, |t| 2.0 * PI * 0.2 * t + 3.0);
        let clock = FrameClock::new(30, tick_s).unwrap();
        let t = clock.time_s(29);
        let r = e.estimate(t, 0).unwrap();
        let want = (2.0 * PI * 0.2 * t + 3.0 + PI).rem_euclid(2.0 * PI) - PI;
        assert!((r.magnitude - 1.02).abs() < 1e-12);
        assert!((r.angle_rad - want).abs() < 1e-9, "{} vs {want}", r.angle_rad);
        assert!((r.freq_hz - 60.2).abs() < 1e-9, "{}", r.freq_hz);
        assert!(r.rocof_hz_per_s.abs() < 1e-6, "{}", r.rocof_hz_per_s);
    }

    #[test]
    fn a_ramp_gives_its_rocof_and_a_frequency_lagging_half_a_window() {
        // f(t) = 60 + 0.5 t: theta = 2 pi (0.25 t^2).
        let tick_s = 1e-3;
        let mut e = Estimator::new(1, tick_s, 60.0, 2.0).unwrap();
        feed(&mut e, tick_s, 2.0, |t| 2.0 * PI * 0.25 * t * t);
        let w = 2.0 / 60.0;
        let t = 2.0;
        let r = e.estimate(t, 0).unwrap();
        // Linear interpolation between ticks errs by at most theta'' h^2 / 8
        // = 2 pi 0.5 (1 ms)^2 / 8 = 3.9e-7 rad at t - W and t - 2W: at most
        // 3.8e-6 Hz in a frequency and 2.3e-4 Hz/s in the ROCOF.
        assert!((r.rocof_hz_per_s - 0.5).abs() < 2.3e-4, "{}", r.rocof_hz_per_s);
        assert!((r.freq_hz - (60.0 + 0.5 * (t - w / 2.0))).abs() < 3.8e-6, "{}", r.freq_hz);
    }

    #[test]
    fn frames_fall_at_n_over_fps_and_rates_are_bounded() {
        let clock = FrameClock::new(30, 1e-3).unwrap();
        let all: Vec<u64> = clock.frames(-1.0, 1.0).collect();
        assert_eq!(all.len(), 31, "frames 0 to 30 in the first second");
        // Tick by tick, every frame comes out once.
        let mut seen = vec![];
        for k in 1..=1000u64 {
            seen.extend(clock.frames((k - 1) as f64 * 1e-3, k as f64 * 1e-3));
        }
        assert_eq!(seen, (1..=30).collect::<Vec<_>>());
        assert_eq!(FrameClock::new(5, 1e-3), Err(PmuError::Rate(5)));
        assert_eq!(FrameClock::new(300, 1e-3), Err(PmuError::Rate(300)));
        let e = FrameClock::new(240, 10e-3).unwrap_err().to_string();
        assert!(e.contains("the tick of 10 ms gives 100 at most"), "{e}");
        assert!(Estimator::new(1, 0.1, 60.0, 2.0).is_err(), "a window of 33 ms under a 100 ms tick");
        // No estimate before two windows of samples.
        let mut e = Estimator::new(1, 1e-3, 60.0, 2.0).unwrap();
        feed(&mut e, 1e-3, 0.05, |_| 0.0);
        assert!(e.estimate(0.05, 0).is_none());
    }
}

/// Wireshark's dissector (tshark), which this project did not write,
/// reads our CFG-3 (C37.118.2-2011's extended configuration: names by
/// length, PHSCALE with the phasor type, ANSCALE, location, service class,
/// window, group delay) and decodes a data frame of two PMUs with it: float
/// polar and int16 rectangular, the latter through CFG-3's scale factors.
#[test]
#[cfg_attr(no_tshark, ignore = "no tshark (apt-get install tshark)")]
fn wireshark_reads_our_cfg3_and_decodes_data_with_it() {
    let dir = std::env::temp_dir().join(format!("edge-tshark-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let cfg = two_pmus();
    let info = Cfg3Info { service_class: b'P', window_us: 33_333, group_delay_us: 0 };
    let mut c3 = Vec::new();
    cfg.config3_frame(Stamp { soc: 1_700_000_000, fraction: 0, quality: 0 }, &info, &mut c3);
    let a = PmuValues {
        stat: 0,
        phasors: vec![(345_000.0, 0.1)],
        freq_hz: 60.02,
        rocof_hz_per_s: -0.3,
        analogs: vec![1.0005],
        digitals: vec![0b11],
    };
    let b = second_pmu();
    let mut d = Vec::new();
    cfg.data_frame(Stamp { soc: 1_700_000_000, fraction: 33_333, quality: 0 }, &[a, b], &mut d);
    let pcap = dir.join("cfg3.pcap");
    std::fs::write(&pcap, edge::pcap::udp_capture(&[c3, d], 1_700_000_000)).unwrap();
    let tshark = |args: &[&str]| -> String {
        let o = std::process::Command::new("tshark")
            .arg("-r")
            .arg(&pcap)
            .args(["-d", "udp.port==4713,synphasor"])
            .args(args)
            .output()
            .unwrap();
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        String::from_utf8(o.stdout).unwrap()
    };
    let fields = [
        "synphasor.frtype",
        "synphasor.checksum.status",
        "synphasor.conf.contindx",
        "synphasor.conf.timebase",
        "synphasor.conf.numpmu",
        "synphasor.station_name",
        "synphasor.idcode_data_source",
        "synphasor.conf.phasor_type",
        "synphasor.conf.phasor_component",
        "synphasor.conf.phasor_scale_factor",
        "synphasor.conf.svc_class",
        "synphasor.conf.window",
        "synphasor.conf.grp_dly",
        "synphasor.conf.pmu_latitude",
        "synphasor.rate_of_transmission",
        "synphasor.data.conf_frame",
    ];
    let mut args = vec!["-T", "fields", "-E", "separator=|", "-E", "occurrence=a"];
    for f in &fields {
        args.extend(["-e", f]);
    }
    let out = tshark(&args);
    let rows: Vec<Vec<&str>> = out.lines().map(|l| l.split('|').collect()).collect();
    assert_eq!(rows.len(), 2, "{out}");
    let cfg3 = &rows[0];
    let want = [
        "0x0005",
        "1",
        "0",
        "1000000",
        "2",
        "BUS 30,BUS 39",
        "30,39",
        "0,0,1",
        "0x01,0x01,0x01",
        "9.15527,9.15527,0.03052",
        "Protection,Protection",
        "33333,33333",
        "0,0",
        "inf,inf",
        "30",
        "",
    ];
    for (i, w) in want.iter().enumerate() {
        assert_eq!(cfg3[i], *w, "{}: {out}", fields[i]);
    }
    // The data frame: decoded with the configuration of frame 1, CHK good.
    assert_eq!((rows[1][0], rows[1][1], rows[1][15]), ("0x0000", "1", "1"), "{out}");
    let text = tshark(&["-V"]);
    let phasor = |name: &str, nth: usize| -> (f64, f64) {
        let line = text
            .lines()
            .filter(|l| l.contains(&format!(": \"{name}\", ")))
            .nth(nth)
            .unwrap_or_else(|| panic!("no phasor {name} in {text}"));
        let after = line.split(&format!("\"{name}\", ")).nth(1).unwrap();
        let mag: f64 = after.trim_start().split(|c: char| c.is_ascii_alphabetic()).next().unwrap().parse().unwrap();
        let deg: f64 =
            after.split('\u{2220}').nth(1).unwrap().trim_start().split('\u{b0}').next().unwrap().parse().unwrap();
        (mag, deg.to_radians())
    };
    let close = |got: (f64, f64), want: (f64, f64), unit: f64| {
        assert!(
            (got.0 - want.0).abs() <= unit && (got.1 - want.1).abs() < 1e-4,
            "{got:?} vs {want:?} (within {unit} and 1e-4 rad)"
        );
    };
    // Float: the dissector prints 3 decimals; int16: one unit of the scale.
    close(phasor("V30", 0), (345_000.0, 0.1), 1e-3);
    close(phasor("V30", 1), (2.0e5, -0.5), 9.15527);
    close(phasor("I39-1", 0), (500.0, 1.0), 0.03052);
    assert!(text.contains("Actual frequency value: 60.02"), "{text}");
    assert!(text.contains("Frequency deviation from nominal: -50mHz"), "{text}");
    assert!(text.contains("Analog value #1: \"SPEED G1\", -42.000"), "{text}");
    assert!(text.contains("Digital status word #1: 0x0003"), "{text}");
}
