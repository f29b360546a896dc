//! Bad input gives an error that names the file and line (or the element)
//! and the reason.

use plant_sim::psse::read_case;
use plant_sim::{Case, Event, EventKind, FaultSpec, Plant, PlantConfig};

const RAW: &str = include_str!("data/ne39.raw");
const DYR: &str = include_str!("data/ne39_gencls.dyr");

fn raw_err(raw: &str, dyr: &str) -> String {
    read_case(raw, "case.raw", dyr, "case.dyr").unwrap_err().to_string()
}

/// The 1-based line of the first line of `raw` that starts with `prefix`.
fn line_of(raw: &str, prefix: &str) -> usize {
    raw.lines().position(|l| l.starts_with(prefix)).unwrap() + 1
}

#[test]
fn fixture_reads_cleanly() {
    let (case, warnings) = read_case(RAW, "ne39.raw", DYR, "ne39_gencls.dyr").unwrap();
    assert_eq!(case.generator.len(), 10);
    assert_eq!(case.bus.len(), 39);
    assert_eq!(case.branch.len(), 46);
    assert!(warnings.is_empty(), "{warnings:?}");
}

#[test]
fn truncated_raw_names_the_section() {
    let cut: String = RAW.lines().take(30).collect::<Vec<_>>().join("\n");
    let e = raw_err(&cut, DYR);
    assert!(e.starts_with("case.raw:30:") && e.contains("ends inside the bus data"), "{e}");
}

#[test]
fn malformed_number_names_line_and_field() {
    let raw = RAW.replacen("17,'BUS17   ', 345.0000,1", "17,'BUS17   ', 3x5.0,1", 1);
    let e = raw_err(&raw, DYR);
    let line = line_of(&raw, "17,'BUS17");
    assert!(e.starts_with(&format!("case.raw:{line}:")) && e.contains("BASKV") && e.contains("3x5.0"), "{e}");
}

#[test]
fn short_record_names_the_missing_field() {
    let raw = RAW.replacen(
        "1,2,'1 ',0.003500,0.041100,0.698700,0.0,0.0,0.0,0.0,0.0,0.0,0.0,1,1,0.0,1,1.0",
        "1,2,'1 ',0.003500",
        1,
    );
    let e = raw_err(&raw, DYR);
    let line = line_of(&raw, "1,2,'1 ',0.003500");
    assert!(e.starts_with(&format!("case.raw:{line}:")) && e.contains("record ends after 4 fields"), "{e}");
}

#[test]
fn branch_to_unknown_bus() {
    let raw = RAW.replacen("1,2,'1 ',", "1,99,'1 ',", 1);
    let e = raw_err(&raw, DYR);
    let line = line_of(&raw, "1,99,");
    assert!(e.starts_with(&format!("case.raw:{line}:")) && e.contains("bus 99"), "{e}");
}

#[test]
fn wrong_revision_is_refused() {
    for rev in ["31", "36", "33.5"] {
        let raw = RAW.replacen("0, 100.00, 33,", &format!("0, 100.00, {rev},"), 1);
        let e = raw_err(&raw, DYR);
        assert!(e.contains(&format!("REV = {rev}")) && e.contains("versions 32 to 35"), "{e}");
    }
}

#[test]
fn dyr_errors() {
    // Unterminated record.
    let e = raw_err(RAW, "39 'GENCLS' 1 10.0 0.0");
    assert!(e.starts_with("case.dyr:1:") && e.contains("not terminated"), "{e}");
    // Negative inertia.
    let dyr = DYR.replacen("39 'GENCLS' 1 10.0000", "39 'GENCLS' 1 -10.0", 1);
    let e = raw_err(RAW, &dyr);
    assert!(e.contains("case.dyr:1:") && e.contains("H = -10"), "{e}");
    // A record for a machine the RAW file does not have.
    let e = raw_err(RAW, &format!("{DYR}12 'GENCLS' 1 3.0 0.0 /\n"));
    assert!(e.contains("case.dyr:11:") && e.contains("bus 12"), "{e}");
    // A machine without dynamic data.
    let dyr: String = DYR.lines().skip(1).map(|l| format!("{l}\n")).collect();
    let e = raw_err(RAW, &dyr);
    assert!(e.contains("G1 at bus 39") && e.contains("has no GENCLS"), "{e}");
}

#[test]
fn unmodelled_dyr_records_are_listed_in_one_warning() {
    let dyr = format!(
        "{DYR}30 'EXAC4' 1 0 0 0 0 0 0 0 0 0 0 0 0 /\n31 'PSS4B' 1 0.05 0.5 1.0 0.0 0.5 1.0 0.0 /\n32 'PSS4B' 1 /\n"
    );
    let (_, warnings) = read_case(RAW, "r.raw", &dyr, "d.dyr").unwrap();
    assert_eq!(warnings.len(), 1, "{warnings:?}");
    assert!(warnings[0].contains("1 EXAC4") && warnings[0].contains("2 PSS4B"), "{warnings:?}");
}

#[test]
fn nan_and_negative_case_parameters() {
    let text = plant_sim::case::NE39_TOML.replacen("h_s = 5.411", "h_s = nan", 1);
    let e = Case::from_toml_str(&text, "c.toml").unwrap_err().to_string();
    assert!(e.contains("generator G2 at bus 31") && e.contains("h_s = NaN"), "{e}");
    let text = plant_sim::case::NE39_TOML.replacen("r_pu = 0.0035", "r_pu = -0.0035", 1);
    let e = Case::from_toml_str(&text, "c.toml").unwrap_err().to_string();
    assert!(e.contains("branch 1-2:1") && e.contains("must not be negative"), "{e}");
    let text = plant_sim::case::NE39_TOML.replacen("{ from = 1, to = 2,", "{ from = 1, to = 92,", 1);
    let e = Case::from_toml_str(&text, "c.toml").unwrap_err().to_string();
    assert!(e.contains("branch 1-92:1") && e.contains("unknown bus 92"), "{e}");
    let text = plant_sim::case::NE39_TOML.replacen("base_mva = 100.0", "base_mva = 100.0\nbogus = 1", 1);
    let e = Case::from_toml_str(&text, "c.toml").unwrap_err().to_string();
    assert!(e.starts_with("c.toml:") && e.contains("bogus"), "{e}");
}

#[test]
fn bad_events() {
    let case = Case::ne39();
    let mut f = FaultSpec::table_ii(1).unwrap();
    f.bus = 77;
    let e = f.events(&case, 1e-3).unwrap_err().to_string();
    assert!(e.contains("bus 77 is not in the case"), "{e}");
    let mut f = FaultSpec::table_ii(1).unwrap();
    f.trip = Some((17, 19, None));
    let e = f.events(&case, 1e-3).unwrap_err().to_string();
    assert!(e.contains("no branch between buses 17 and 19"), "{e}");
    assert!(FaultSpec::table_ii(5).is_err());
    let ev = vec![Event { tick: 3, kind: EventKind::TripBranch { from: 1, to: 5, ckt: None } }];
    let e = Plant::new(&case, PlantConfig::default(), ev).err().unwrap().to_string();
    assert!(e.contains("trip branch 1-5") && e.contains("no branch"), "{e}");
    let mut f = FaultSpec::table_ii(1).unwrap();
    f.x_pu = -1.0;
    assert!(f.events(&case, 1e-3).unwrap_err().to_string().contains("fault impedance"));
}

/// Values that were accepted silently or reported in the program's own
/// terms are refused with the file, the line and the PSS/E field name.
#[test]
fn raw_and_dyr_values_are_checked_where_they_are_written() {
    // MBASE < 0 (was replaced by SBASE).
    let raw = RAW.replacen(
        "30,'1 ',250.0000,0.0,9999.0,-9999.0,1.04990,0,1200.0,",
        "30,'1 ',250.0000,0.0,9999.0,-9999.0,1.04990,0,-1200.0,",
        1,
    );
    let e = raw_err(&raw, DYR);
    assert!(e.starts_with("case.raw:76:") && e.contains("MBASE = -1200"), "{e}");
    // ZX = 0 (was "x_dp_pu_m" without a line).
    let raw = RAW.replacen("1200.0,0.000000,0.372000,", "1200.0,0.000000,0.0,", 1);
    let e = raw_err(&raw, DYR);
    assert!(e.starts_with("case.raw:76:") && e.contains("ZX = 0"), "{e}");
    // A zero-impedance branch (was "case data, branch 1-2:1").
    let raw = RAW.replacen("1,2,'1 ',0.003500,0.041100,", "1,2,'1 ',0.0,0.0,", 1);
    let e = raw_err(&raw, DYR);
    assert!(e.starts_with("case.raw:78:") && e.contains("R = 0 and X = 0"), "{e}");
    // H = 1e300.
    let dyr = DYR.replacen("39 'GENCLS' 1 10.0000", "39 'GENCLS' 1 1e300", 1);
    let e = raw_err(RAW, &dyr);
    assert!(e.starts_with("case.dyr:1:") && e.contains("H = 1e300") && e.contains("implausibly large"), "{e}");
    // An unterminated quote (was "dyr:0: ... has no GENCLS record").
    let dyr = DYR.replacen("31 'GENCLS' 1", "31 'GENCLS 1", 1);
    let e = raw_err(RAW, &dyr);
    assert!(e.starts_with("case.dyr:2:") && e.contains("quote"), "{e}");
    let raw = RAW.replacen("17,'BUS17   '", "17,'BUS17   ", 1);
    let e = raw_err(&raw, DYR);
    assert!(e.starts_with(&format!("case.raw:{}:", line_of(&raw, "17,'BUS17"))) && e.contains("quote"), "{e}");
}

/// A bus cut off from the slack bus is named (the power flow said "did
/// not converge after 0 iterations").
#[test]
fn an_island_is_named() {
    let mut case = Case::ne39();
    // Bus 30 hangs on one branch (2-30, G10's transformer): without it G10's bus is an island.
    case.branch.retain(|b| !(b.from.min(b.to) == 2 && b.from.max(b.to) == 30));
    let e = case.validate().unwrap_err().to_string();
    assert!(e.contains("bus 30") && e.contains("not connected to the slack bus"), "{e}");
}

/// IEEET1 and TGOV1 records in PSS/E's field order, written from the NE-39
/// preset: read back, they are the preset's controls, and a run with them
/// equals a run with the preset on the same case.
#[test]
fn dyr_controls_read_in_psse_field_order() {
    use plant_sim::controls::{Exciter, Governor, Preset};
    let (case, _) = read_case(RAW, "ne39.raw", include_str!("data/ne39_genrou.dyr"), "g.dyr").unwrap();
    let preset = Preset::Ne39.controls(&case);
    let mut dyr = String::from(include_str!("data/ne39_genrou.dyr"));
    for (g, e) in &preset.exciters {
        let Exciter::Ieeet1(e) = e else { panic!("the NE-39 preset has IEEET1 exciters") };
        dyr.push_str(&format!(
            "{} 'IEEET1' 1 {:?} {:?} {:?} {:?} {:?} {:?} {:?} {:?} {:?} 0 {:?} {:?} {:?} {:?} /\n",
            case.generator[*g].bus,
            e.tr_s,
            e.ka_pu,
            e.ta_s,
            e.vrmax_pu,
            e.vrmin_pu,
            e.ke_pu,
            e.te_s,
            e.kf_pu,
            e.tf_s,
            e.e1_pu,
            e.se1,
            e.e2_pu,
            e.se2
        ));
    }
    for (g, t) in &preset.governors {
        let Governor::Tgov1(t) = t else { panic!("the NE-39 preset has TGOV1 governors") };
        dyr.push_str(&format!(
            "{} 'TGOV1' 1 {:?} {:?} {:?} {:?} {:?} {:?} {:?} /\n",
            case.generator[*g].bus, t.r_pu, t.t1_s, t.vmax_pu, t.vmin_pu, t.t2_s, t.t3_s, t.dt_pu
        ));
    }
    let (with, warnings) = read_case(RAW, "ne39.raw", &dyr, "c.dyr").unwrap();
    assert_eq!(with.dyr_controls, preset);
    assert!(warnings.is_empty(), "{warnings:?}");
    assert_eq!(Preset::Dyr.controls_checked(&with).unwrap(), preset);
    // A DYR file without control records: "as the file says" is none.
    assert!(Preset::Dyr.controls_checked(&case).unwrap().is_empty());
    assert!(Preset::Dyr.controls_checked(&Case::ne39()).unwrap_err().to_string().contains("has no DYR file"));

    // Bad records name file, line and field.
    let line = dyr.lines().count() + 1;
    let bad = |rec: &str| raw_err(RAW, &format!("{dyr}{rec}\n"));
    let e = bad("30 'TGOV1' 2 0.05 0.5 1.5 0.0 1.0 5.0 0.0 /");
    assert!(e.starts_with(&format!("case.dyr:{line}:")) && e.contains("no in-service generator"), "{e}");
    let e = bad("30 'TGOV1' 1 0.05 0.5 1.5 0.0 1.0 5.0 0.0 /");
    assert!(e.contains(&format!("case.dyr:{line}:")) && e.contains("already has a governor"), "{e}");
    let base = dyr.replace("30 'TGOV1' 1", "30 'XGOV' 1");
    let e = raw_err(RAW, &format!("{base}30 'TGOV1' 1 0.05 -0.5 1.5 0.0 1.0 5.0 0.0 /\n"));
    assert!(e.contains(&format!("case.dyr:{line}:")) && e.contains("T1") && e.contains("must be positive"), "{e}");
    let e = raw_err(RAW, &format!("{base}30 'TGOV1' 1 0.05 0.5 0.0 1.5 1.0 5.0 0.0 /\n"));
    assert!(e.contains("VMAX") && e.contains("must exceed VMIN"), "{e}");
    let e = raw_err(RAW, &format!("{base}30 'TGOV1' 1 0.05 0.5 1.5 0.0 /\n"));
    assert!(e.contains("TGOV1 at bus 30: 7 fields, 10 expected"), "{e}");
    // GAST: a time constant that must be positive, limits the wrong way
    // round, too few fields, and an initial output at the temperature limit.
    let e = raw_err(RAW, &format!("{base}30 'GAST' 1 0.05 0.4 -0.1 3.0 0.9 2.0 1.0 -0.05 0.0 /\n"));
    assert!(e.contains(&format!("case.dyr:{line}:")) && e.contains("T2") && e.contains("must be positive"), "{e}");
    let e = raw_err(RAW, &format!("{base}30 'GAST' 1 0.05 0.4 0.1 3.0 0.9 2.0 -0.05 1.0 0.0 /\n"));
    assert!(e.contains("VMAX") && e.contains("must exceed VMIN"), "{e}");
    let e = raw_err(RAW, &format!("{base}30 'GAST' 1 0.05 0.4 0.1 3.0 0.9 2.0 1.0 /\n"));
    assert!(e.contains("GAST at bus 30: 10 fields, 12 expected"), "{e}");
    let (low_at, _) =
        read_case(RAW, "r.raw", &format!("{base}30 'GAST' 1 0.05 0.4 0.1 3.0 0.1 2.0 1.0 -0.05 0.0 /\n"), "c.dyr")
            .unwrap();
    let cfg = plant_sim::PlantConfig {
        model: plant_sim::MachineModel::Dyr,
        controls: Preset::Dyr.controls_checked(&low_at).unwrap(),
        ..Default::default()
    };
    let e = plant_sim::Plant::new(&low_at, cfg, vec![]).err().unwrap().to_string();
    assert!(e.contains("GAST") && e.contains("AT") && e.contains("temperature load limit"), "{e}");
    let base = dyr.replace("31 'IEEET1' 1", "31 'XEXC' 1");
    let st2 = |modes: &str, t4: &str| {
        format!("{dyr}31 'ST2CUT' 1 {modes} 0.5 0.25 0.02 0.05 10.0 {t4} 5.0 0.4 1.0 0.1 0 0 0.2 -0.2 0 0 /\n")
    };
    let e = raw_err(RAW, &st2("1 0 7 0", "10.0"));
    assert!(
        e.contains(&format!("case.dyr:{line}:")) && e.contains("MODE2") && e.contains("not an ST2CUT input"),
        "{e}"
    );
    let e = raw_err(RAW, &st2("1 0 1 5", "10.0"));
    assert!(e.contains(&format!("case.dyr:{line}:")) && e.contains("BUSR2 = 5"), "{e}");
    let e = raw_err(RAW, &st2("1 0 1 0", "0.0"));
    assert!(e.contains(&format!("case.dyr:{line}:")) && e.contains("T4") && e.contains("must be positive"), "{e}");
    let e = raw_err(RAW, &format!("{base}31 'SCRX' 1 0.1 10.0 100.0 0.05 -5.0 6.0 2 10.0 /\n"));
    assert!(e.contains(&format!("case.dyr:{line}:")) && e.contains("CSWITCH = 2"), "{e}");
    let e = raw_err(RAW, &format!("{base}31 'SCRX' 1 0.1 10.0 100.0 0.05 -5.0 6.0 0 -1.0 /\n"));
    assert!(
        e.contains(&format!("case.dyr:{line}:")) && e.contains("rc/rfd") && e.contains("must not be negative"),
        "{e}"
    );
    let e = raw_err(RAW, &format!("{base}31 'IEEET1' 1 0 6.2 0.05 -5 5 0.63 0.41 0.06 0.5 0 3 0.66 4 0.88 /\n"));
    assert!(e.contains(&format!("case.dyr:{line}:")) && e.contains("VRMAX") && e.contains("must exceed VRMIN"), "{e}");
    // EXST1, ESST1A, ESST3A: a time constant that must be positive, a
    // limit pair the wrong way round, a code out of range, too few fields.
    let at_line = |e: &str| e.contains(&format!("case.dyr:{line}:"));
    let e = raw_err(RAW, &format!("{base}31 'EXST1' 1 0.02 0.2 -0.2 1.0 10.0 80.0 0.0 8.0 -6.0 0.05 0.02 1.0 /\n"));
    assert!(at_line(&e) && e.contains("EXST1 at bus 31: TA") && e.contains("must be positive"), "{e}");
    let esst1a = |uel_vos: &str, vamax: &str| {
        format!(
            "{base}31 'ESST1A' 1 {uel_vos} 0.02 0.3 -0.3 1.0 8.0 0 0 100 0.04 {vamax} -6 7 -5 0.04 0.01 1.0 2.0 4.0 /\n"
        )
    };
    let e = raw_err(RAW, &esst1a("1 3", "8"));
    assert!(at_line(&e) && e.contains("VOS = 3"), "{e}");
    let e = raw_err(RAW, &esst1a("0 1", "8"));
    assert!(at_line(&e) && e.contains("UEL = 0"), "{e}");
    let e = raw_err(RAW, &esst1a("1 1", "-8"));
    assert!(at_line(&e) && e.contains("VAMAX") && e.contains("must exceed VAMIN"), "{e}");
    let e = raw_err(RAW, &format!("{base}31 'ESST3A' 1 0.02 0.2 -0.2 8.0 1.0 5.0 20.0 0.02 10.0 -10.0 1.0 /\n"));
    assert!(at_line(&e) && e.contains("ESST3A at bus 31: 14 fields, 24 expected"), "{e}");
    let e = raw_err(
        RAW,
        &format!(
            "{base}31 'ESST3A' 1 0.02 0.2 -0.2 8.0 1.0 5.0 20.0 0.02 10.0 -10.0 1.0 6.0 0.0 8.0 0.2 0.08 6.0 10.0 -0.4 1.0 0.0 /\n"
        ),
    );
    assert!(at_line(&e) && e.contains("TM") && e.contains("must be positive"), "{e}");
    // IEEEG1 (a cross-compound unit, rates the wrong way round) and HYGOV
    // (a negative water time constant, a no-load flow of 1).
    let base = dyr.replace("30 'TGOV1' 1", "30 'XGOV' 1");
    let g1 = |head: &str, uc: &str| {
        format!("{base}30 'IEEEG1' 1 {head} 20 0 0 0.1 0.5 {uc} 1.5 0 0.3 0.3 0 7 0.4 0 0.6 0.3 0 0.05 0 0 /\n")
    };
    let e = raw_err(RAW, &g1("39 1", "-0.5"));
    assert!(at_line(&e) && e.contains("JBUS = 39") && e.contains("cross-compound"), "{e}");
    let e = raw_err(RAW, &g1("0 0", "0.5"));
    assert!(at_line(&e) && e.contains("Uc") && e.contains("must be negative"), "{e}");
    let e = raw_err(RAW, &format!("{base}30 'HYGOV' 1 0.05 0.5 2.0 0.05 0.5 10.0 1.5 0.0 -1.0 1.2 0.5 0.08 /\n"));
    assert!(at_line(&e) && e.contains("HYGOV at bus 30: TW") && e.contains("must be positive"), "{e}");
    let e = raw_err(RAW, &format!("{base}30 'HYGOV' 1 0.05 0.5 2.0 0.05 0.5 10.0 1.5 0.0 1.0 1.2 0.5 1.0 /\n"));
    assert!(at_line(&e) && e.contains("qNL"), "{e}");
}

/// A generator regulating a remote bus (IREG) is refused with its line.
#[test]
fn remote_regulation_is_refused_by_line() {
    let raw = RAW.replacen("250.0000,0.0,9999.0,-9999.0,1.04990,0,", "250.0000,0.0,9999.0,-9999.0,1.04990,2,", 1);
    let e = raw_err(&raw, DYR);
    assert!(e.starts_with("case.raw:76:") && e.contains("remote bus 2 (IREG)"), "{e}");
}
