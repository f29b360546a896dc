//! NE-39 fault trajectories against ANDES 2.0.0 (an independent simulator,
//! implicit trapezoid at 0.1 ms), classical machines, constant-impedance
//! loads, Table II faults 1-4. How the reference was made, with every
//! setting: reference/README.md and reference/andes_ne39.py. The CSV files
//! are that script's output, committed; this test never reruns ANDES.
//!
//! Compared: rotor-angle differences delta_i - delta_G1 (absolute angles
//! drift with the centre-of-inertia speed, which does not return to 1 with
//! D = 0), every 10 ms over 5 s.

use plant_sim::psse::read_case;
use plant_sim::{Case, FaultSpec, MachineModel, Plant, PlantConfig};

/// Same data, same fault impedance, events on step boundaries: ANDES's own
/// step-convergence error is ~1e-6 rad and ours at 1 ms ~1e-9 rad, so
/// 1e-5 rad leaves margin for the 10 s-sampling and both tolerances.
const TOL_RAD: f64 = 1e-5;

fn andes(case_no: usize) -> (Vec<f64>, Vec<Vec<f64>>) {
    let path = format!("{}/tests/data/andes_ne39_case{case_no}.csv", env!("CARGO_MANIFEST_DIR"));
    let text = std::fs::read_to_string(&path).unwrap_or_else(|e| panic!("{path}: {e}"));
    let mut t = Vec::new();
    let mut d = Vec::new();
    for line in text.lines().skip(1) {
        let v: Vec<f64> = line.split(',').map(|x| x.parse().unwrap()).collect();
        t.push(v[0]);
        d.push(v[1..].to_vec());
    }
    (t, d)
}

/// Our angles at the reference's sample times (dt = 1 ms ticks).
fn ours(case: &Case, case_no: usize, times: &[f64]) -> Vec<Vec<f64>> {
    let tick_s = 1e-3;
    let events = FaultSpec::table_ii(case_no).unwrap().events(case, tick_s).unwrap();
    let cfg = PlantConfig { model: MachineModel::Classical, tick_s, ..Default::default() };
    let mut plant = Plant::new(case, cfg, events).unwrap();
    let u = vec![0.0; plant.n_generators()];
    let mut out = Vec::new();
    for &t in times {
        let k = (t / tick_s).round() as u64;
        while plant.tick() < k {
            plant.step(&u).unwrap();
        }
        out.push(plant.measurements().delta_rad);
    }
    out
}

fn worst_difference(a: &[Vec<f64>], b: &[Vec<f64>]) -> (f64, usize, usize) {
    let mut worst = (0.0, 0, 0);
    for (k, (ra, rb)) in a.iter().zip(b).enumerate() {
        for g in 1..ra.len() {
            let d = ((ra[g] - ra[0]) - (rb[g] - rb[0])).abs();
            if d > worst.0 {
                worst = (d, k, g);
            }
        }
    }
    worst
}

fn check(case: &Case, label: &str) {
    for n in 1..=4 {
        let (t, want) = andes(n);
        let got = ours(case, n, &t);
        let (d, k, g) = worst_difference(&got, &want);
        eprintln!("{label}, fault case {n}: largest angle-difference error {d:.2e} rad (G{} at t = {} s)", g + 1, t[k]);
        assert!(
            d < TOL_RAD,
            "{label}, fault case {n}: delta_G{} - delta_G1 off by {d:.3e} rad at t = {} s",
            g + 1,
            t[k]
        );
    }
}

#[test]
fn built_in_case_matches_andes() {
    check(&Case::ne39(), "built-in");
}

#[test]
fn raw_dyr_case_matches_andes() {
    let (case, _) =
        read_case(include_str!("data/ne39.raw"), "ne39.raw", include_str!("data/ne39_gencls.dyr"), "ne39_gencls.dyr")
            .unwrap();
    check(&case, "RAW/DYR");
}

/// Both input paths carry the same numbers, so the two-axis trajectories
/// agree too (to round-off: the RAW file lists branches in another order).
#[test]
fn raw_genrou_equals_built_in_two_axis() {
    let (raw_case, _) =
        read_case(include_str!("data/ne39.raw"), "ne39.raw", include_str!("data/ne39_genrou.dyr"), "ne39_genrou.dyr")
            .unwrap();
    let run = |case: &Case| {
        let events = FaultSpec::table_ii(3).unwrap().events(case, 1e-3).unwrap();
        let cfg = PlantConfig { model: MachineModel::TwoAxis, ..Default::default() };
        let mut plant = Plant::new(case, cfg, events).unwrap();
        for _ in 0..3000 {
            plant.step(&[0.0; 10]).unwrap();
        }
        plant.measurements()
    };
    let (a, b) = (run(&Case::ne39()), run(&raw_case));
    for g in 0..10 {
        assert!((a.delta_rad[g] - b.delta_rad[g]).abs() < 1e-9, "G{}", g + 1);
        assert!((a.eqp_pu[g] - b.eqp_pu[g]).abs() < 1e-9, "G{}", g + 1);
        assert!((a.edp_pu[g] - b.edp_pu[g]).abs() < 1e-9, "G{}", g + 1);
    }
}

/// GENROU machines with saturation, IEEET1 exciters and TGOV1 governors
/// (the case reference/andes_controls.py writes: ne39.raw +
/// ne39_controls.dyr, G10 classical) through Table II fault 1 for 10 s,
/// against ANDES 2.0.0 at 0.1 ms (andes_ne39_controls.csv). Measured:
/// 8.0e-5 rad and 6.4e-7 pu; ANDES's own step error is of that order (its
/// 0.25 ms run differs from its 0.1 ms run by 1.9e-4 rad, and ours by
/// 2.5e-4 rad from the 0.25 ms run), so 3e-4 rad and 5e-6 pu, well inside
/// the 1e-3 rad / 1e-4 pu asked for, leave room for that error alone.
/// Worst (angle-difference error, time, generator) and (speed error,
/// time, generator) of our GENROU + DYR-controls run of `dyr` (with
/// ne39.raw) through Table II fault 1 against ANDES's `csv`, 1 ms ticks of
/// `substeps` RK4 steps; `counts` = (exciters, governors, stabilizers)
/// expected in the DYR file.
fn against_andes(dyr: &str, csv: &str, counts: (usize, usize, usize), substeps: u32) -> (Worst, Worst) {
    use plant_sim::controls::Preset;
    let (case, _) = read_case(include_str!("data/ne39.raw"), "ne39.raw", dyr, "case.dyr").unwrap();
    let path = format!("{}/tests/data/{csv}", env!("CARGO_MANIFEST_DIR"));
    let text = std::fs::read_to_string(&path).unwrap_or_else(|e| panic!("{path}: {e}"));
    let tick_s = 1e-3;
    let events = FaultSpec::table_ii(1).unwrap().events(&case, tick_s).unwrap();
    let controls = Preset::Dyr.controls_checked(&case).unwrap();
    assert_eq!((controls.exciters.len(), controls.governors.len(), controls.stabilizers.len()), counts);
    let cfg = PlantConfig { model: MachineModel::Dyr, tick_s, substeps, controls, ..Default::default() };
    let mut plant = Plant::new(&case, cfg, events).unwrap();
    assert_eq!((0..10).filter(|&g| plant.model_of(g) == "genrou").count(), 9);
    worst_against(&mut plant, tick_s, &text, csv)
}

/// Step `plant` (no ESS input) along an ANDES CSV (t_s, delta_rad_G1..Gm,
/// omega_pu_G1..Gm) and return the worst rotor-angle-difference error
/// (delta_i - delta_G1) and speed error, each with its time and generator.
type Worst = (f64, f64, usize);
fn worst_against(plant: &mut Plant, tick_s: f64, text: &str, csv: &str) -> (Worst, Worst) {
    let m_gen = plant.n_generators();
    let u = vec![0.0; m_gen];
    let (mut worst_d, mut worst_w) = ((0.0_f64, 0.0, 0), (0.0_f64, 0.0, 0));
    for line in text.lines().skip(1) {
        let v: Vec<f64> = line.split(',').map(|x| x.parse().unwrap()).collect();
        let k = (v[0] / tick_s).round() as u64;
        while plant.tick() < k {
            plant.step(&u).unwrap();
        }
        let m = plant.measurements();
        for g in 1..m_gen {
            let d = ((m.delta_rad[g] - m.delta_rad[0]) - (v[1 + g] - v[1])).abs();
            if d > worst_d.0 {
                worst_d = (d, v[0], g);
            }
        }
        for g in 0..m_gen {
            let d = (m.omega_pu[g] - v[1 + m_gen + g]).abs();
            if d > worst_w.0 {
                worst_w = (d, v[0], g);
            }
        }
    }
    eprintln!(
        "{csv} vs ANDES: angle differences within {:.2e} rad (G{} at {} s), speeds within {:.2e} pu (G{} at {} s)",
        worst_d.0,
        worst_d.2 + 1,
        worst_d.1,
        worst_w.0,
        worst_w.2 + 1,
        worst_w.1,
    );
    (worst_d, worst_w)
}

#[test]
fn genrou_with_exciters_and_governors_matches_andes() {
    let (d, w) = against_andes(include_str!("data/ne39_controls.dyr"), "andes_ne39_controls.csv", (8, 10, 0), 1);
    assert!(d.0 < 3e-4, "angle difference off by {:.3e} rad (G{} at {} s)", d.0, d.2 + 1, d.1);
    assert!(w.0 < 5e-6, "speed off by {:.3e} pu (G{} at {} s)", w.0, w.2 + 1, w.1);
}

/// The same with SEXS exciters on G6..G9 and an IEEEST speed-input
/// stabilizer on G2..G9 (Hiskens' NE-39 PSS lead-lags): ne39_pss.dyr
/// against ANDES 2.0.0 at 0.1 ms (andes_ne39_pss.csv). The SEXS outputs
/// reach EMAX during the fault, and at a limit our 1 ms RK4 step errs by
/// 2.9e-4 rad (1 ms against 0.125 ms steps), ANDES's by 5e-5 (0.25 against
/// 0.1 ms): so this compares at 8 substeps, where we differ by 2.3e-5 rad
/// and 2.3e-7 pu (1 ms: 3.0e-4 rad, 2.5e-6 pu); 1e-4 rad and 1e-6 pu.
#[test]
fn genrou_with_stabilizers_matches_andes() {
    let (d, w) = against_andes(include_str!("data/ne39_pss.dyr"), "andes_ne39_pss.csv", (8, 10, 8), 8);
    assert!(d.0 < 1e-4, "angle difference off by {:.3e} rad (G{} at {} s)", d.0, d.2 + 1, d.1);
    assert!(w.0 < 1e-6, "speed off by {:.3e} pu (G{} at {} s)", w.0, w.2 + 1, w.1);
}

/// ESDC2A (IEEET1's DC1 data with a lag-lead TC = 1 s, TB = 10 s, limits
/// times Vt) in place of the IEEET1: ne39_esdc2a.dyr against ANDES 2.0.0
/// at 0.1 ms. Measured 1.9e-4 rad, 1.7e-6 pu, and the same at 8 substeps
/// (so not our step error; not traced further); tolerances as for IEEET1.
#[test]
fn genrou_with_esdc2a_matches_andes() {
    let (d, w) = against_andes(include_str!("data/ne39_esdc2a.dyr"), "andes_ne39_esdc2a.csv", (8, 10, 0), 1);
    assert!(d.0 < 3e-4, "angle difference off by {:.3e} rad (G{} at {} s)", d.0, d.2 + 1, d.1);
    assert!(w.0 < 5e-6, "speed off by {:.3e} pu (G{} at {} s)", w.0, w.2 + 1, w.1);
}

/// GAST in place of TGOV1 on G3, G4, G7 and G10, with its temperature
/// limit 0.01-0.015 pu above their initial outputs (reached after the
/// fault): ne39_gast.dyr against ANDES 2.0.0 at 0.1 ms
/// (andes_ne39_gast.csv, reference/andes_controls.py gast). Measured
/// 7.4e-5 rad and 6.1e-7 pu, both worst on G7, whose GAST runs into its
/// temperature limit; tolerances as for TGOV1.
#[test]
fn genrou_with_gast_governors_matches_andes() {
    let (d, w) = against_andes(include_str!("data/ne39_gast.dyr"), "andes_ne39_gast.csv", (8, 10, 0), 1);
    assert!(d.0 < 3e-4, "angle difference off by {:.3e} rad (G{} at {} s)", d.0, d.2 + 1, d.1);
    assert!(w.0 < 5e-6, "speed off by {:.3e} pu (G{} at {} s)", w.0, w.2 + 1, w.1);
}

/// ST2CUT on G2..G9 (both inputs speed, K2 = KS / 2 through a slower
/// transducer, the NE-39 PSS lead-lags, LSMAX/LSMIN = +-0.2) with IEEET1
/// and TGOV1: ne39_st2cut.dyr against ANDES 2.0.0 at 0.1 ms
/// (andes_ne39_st2cut.csv, reference/andes_controls.py st2cut). Measured
/// 2.2e-4 rad and 1.5e-6 pu; at 8 substeps 3.1e-4 rad, so the difference
/// is not our step error but something in the models' definitions, not
/// traced yet; inside the 1e-3 rad / 1e-4 pu asked for, so 5e-4 rad and
/// 5e-6 pu here.
#[test]
fn genrou_with_st2cut_stabilizers_matches_andes() {
    let (d, w) = against_andes(include_str!("data/ne39_st2cut.dyr"), "andes_ne39_st2cut.csv", (8, 10, 8), 1);
    assert!(d.0 < 5e-4, "angle difference off by {:.3e} rad (G{} at {} s)", d.0, d.2 + 1, d.1);
    assert!(w.0 < 5e-6, "speed off by {:.3e} pu (G{} at {} s)", w.0, w.2 + 1, w.1);
}

/// A RAW case (with ne39.raw's neighbours' DYR) against ANDES 2.0.0's power
/// flow and GENCLS trajectories (reference/andes_pflow.py `case`): the
/// largest bus voltage magnitude and angle differences (angles relative to
/// the slack bus 31), the reactive outputs of the machines at `buses`, and
/// the largest angle-difference (to the machine at bus 39) and speed
/// differences over 5 s of Table II fault 1 at 1 ms.
fn pflow_case_against_andes(raw: &str, dyr: &str, case: &str, buses: &[u32]) -> (f64, f64, Vec<f64>, f64, f64) {
    use plant_sim::powerflow;
    let (c, _) = read_case(raw, &format!("ne39_{case}.raw"), dyr, "case.dyr").unwrap();
    let dir = env!("CARGO_MANIFEST_DIR");
    let pf_text = std::fs::read_to_string(format!("{dir}/tests/data/andes_ne39_{case}_pflow.csv")).unwrap();
    let pf = powerflow::solve(&c, Default::default()).unwrap();
    let idx = c.bus_index();
    let (mut dvm, mut dva) = (0.0_f64, 0.0_f64);
    let slack_angle = |v: &[f64]| v[idx[&31]];
    let ours_va: Vec<f64> = pf.v_pu.iter().map(|v| v.arg()).collect();
    let mut andes_va = vec![0.0; c.bus.len()];
    let mut andes_vm = vec![0.0; c.bus.len()];
    for line in pf_text.lines().skip(1) {
        let f: Vec<f64> = line.split(',').map(|x| x.parse().unwrap()).collect();
        let i = idx[&(f[0] as u32)];
        andes_vm[i] = f[1];
        andes_va[i] = f[2];
    }
    for i in 0..c.bus.len() {
        dvm = dvm.max((pf.v_pu[i].norm() - andes_vm[i]).abs());
        dva = dva.max(((ours_va[i] - slack_angle(&ours_va)) - (andes_va[i] - slack_angle(&andes_va))).abs());
    }
    let q_mvar: Vec<f64> = c
        .generator
        .iter()
        .enumerate()
        .filter(|(_, g)| buses.contains(&g.bus))
        .map(|(k, _)| pf.s_gen_pu[k].im * c.base_mva)
        .collect();
    // ANDES's columns are in its GENCLS (DYR) order, named bus_k: match
    // the j-th machine of a bus there to our j-th machine of that bus.
    let text = std::fs::read_to_string(format!("{dir}/tests/data/andes_ne39_{case}.csv")).unwrap();
    let header: Vec<&str> = text.lines().next().unwrap().split(',').collect();
    let m = (header.len() - 1) / 2;
    let mut col_of = vec![usize::MAX; c.generator.len()];
    let mut seen: std::collections::HashMap<u32, usize> = Default::default();
    for k in 0..m {
        let bus: u32 = header[1 + k].trim_start_matches("delta_rad_").split('_').next().unwrap().parse().unwrap();
        let j = seen.entry(bus).or_default();
        let g = (0..c.generator.len()).filter(|&g| c.generator[g].bus == bus).nth(*j).unwrap();
        *j += 1;
        col_of[g] = k;
    }
    assert!(col_of.iter().all(|&k| k != usize::MAX), "every machine has an ANDES column");
    let r = c.generator.iter().position(|g| g.bus == 39).unwrap();
    let tick_s = 1e-3;
    let events = FaultSpec::table_ii(1).unwrap().events(&c, tick_s).unwrap();
    let cfg = PlantConfig { model: MachineModel::Classical, tick_s, ..Default::default() };
    let mut plant = Plant::new(&c, cfg, events).unwrap();
    let u = vec![0.0; plant.n_generators()];
    let (mut wd, mut ww) = (0.0_f64, 0.0_f64);
    for line in text.lines().skip(1) {
        let v: Vec<f64> = line.split(',').map(|x| x.parse().unwrap()).collect();
        let k = (v[0] / tick_s).round() as u64;
        while plant.tick() < k {
            plant.step(&u).unwrap();
        }
        let me = plant.measurements();
        for g in 0..c.generator.len() {
            let (a, ar) = (v[1 + col_of[g]], v[1 + col_of[r]]);
            wd = wd.max(((me.delta_rad[g] - me.delta_rad[r]) - (a - ar)).abs());
            ww = ww.max((me.omega_pu[g] - v[1 + m + col_of[g]]).abs());
        }
    }
    eprintln!(
        "{case} vs ANDES: power flow |V| within {dvm:.1e} pu, angles {dva:.1e} rad; Q at {buses:?}: {q_mvar:.3?} Mvar; trajectories: angles {wd:.2e} rad, speeds {ww:.2e} pu"
    );
    (dvm, dva, q_mvar, wd, ww)
}

/// Bus 30's unit split into a 700 MVA and a 500 MVA machine whose QG are
/// 80 % and 20 % of the bus's solved reactive output (ne39_two_units.raw,
/// reference/andes_pflow.py two_units): against ANDES 2.0.0 the power
/// flow agrees as closely as on the unchanged case (there our and ANDES's
/// solutions of ne39.raw differ by 1.9e-7 pu and 3.9e-7 rad at most, both
/// converged below 1e-10 pu; not traced), so 1e-6; each machine keeps its QG, and the
/// trajectories through fault 1 agree as the single-machine classical
/// case does (1e-5 rad, TOL_RAD; speeds 1e-6 pu). The defect this guards
/// against started these machines 0.4 rad apart from ANDES.
#[test]
fn machines_sharing_a_bus_match_andes() {
    let (dvm, dva, q, wd, ww) = pflow_case_against_andes(
        include_str!("data/ne39_two_units.raw"),
        include_str!("data/ne39_two_units.dyr"),
        "two_units",
        &[30],
    );
    let raw = include_str!("data/ne39_two_units.raw");
    let qg: Vec<f64> = raw
        .lines()
        .filter(|l| l.starts_with("30,'1 ',") || l.starts_with("30,'2 ',"))
        .map(|l| l.split(',').nth(3).unwrap().parse().unwrap())
        .collect();
    assert!(dvm < 1e-6 && dva < 1e-6, "power flow: {dvm} pu, {dva} rad");
    assert_eq!(q.len(), 2);
    for (got, want) in q.iter().zip(&qg) {
        assert!((got - want).abs() < 1e-4, "Q {got} Mvar, QG {want}");
    }
    assert!(wd < TOL_RAD && ww < 1e-6, "trajectories: {wd} rad, {ww} pu");
}

/// QT binding at buses 32 and 35 and QB at bus 37 (ne39_qlimits.raw,
/// reference/andes_pflow.py qlimits; ANDES with PV-to-PQ switching): the
/// same buses end at their limits, the power flows agree, and so do the
/// trajectories through fault 1 (tolerances as above).
#[test]
fn reactive_limits_match_andes() {
    let (dvm, dva, q, wd, ww) = pflow_case_against_andes(
        include_str!("data/ne39_qlimits.raw"),
        include_str!("data/ne39_gencls.dyr"),
        "qlimits",
        &[32, 35, 37],
    );
    assert!(dvm < 1e-6 && dva < 1e-6, "power flow: {dvm} pu, {dva} rad");
    for (got, limit) in q.iter().zip([150.0, 180.0, 10.0]) {
        assert!((got - limit).abs() < 1e-6, "Q {got} Mvar, limit {limit}");
    }
    assert!(wd < TOL_RAD && ww < 1e-6, "trajectories: {wd} rad, {ww} pu");
}

/// ne39_static.dyr with the HYGOV and ESST3A records changed into what
/// ANDES 2.0.0 computes from them. ANDES runs both on the system base
/// (100 MVA) with only some of their data converted from the machine's
/// (k = MBASE / 100): HYGOV's water column is TW dq/dt = 1 - h in system
/// per unit and its PI integrates e without 1/(r Tr), so on the machine's
/// base it is PSS/E's HYGOV with TW' = k TW, r Tr' = k and Dturb' = k
/// Dturb; ESST3A's potential source multiplies the system-base current by
/// KI and XL as given, which on the machine's base is KI' = k KI,
/// XL' = k XL; IEEEG1's valve rates UO, UC are taken as system-base rates
/// (its gain and gate limits are converted), UO' = UO / k, UC' = UC / k.
/// With these, our PSS/E models reproduce ANDES's run: the
/// difference with the case as given is these base conversions, nothing
/// else (the test below).
fn static_case_as_andes_runs_it() -> String {
    as_andes_runs_it(
        (include_str!("data/ne39.raw"), "ne39.raw"),
        (include_str!("data/ne39_static.dyr"), "ne39_static.dyr"),
    )
}

/// A DYR file with each HYGOV, ESST3A, ESST4B and IEEEG1 record's data changed
/// into what ANDES 2.0.0 computes from it on the RAW file's bases (see
/// [`static_case_as_andes_runs_it`]); records may span lines (each is
/// written back on one line); other records are kept as they are.
fn as_andes_runs_it((raw, raw_name): (&str, &str), (dyr, dyr_name): (&str, &str)) -> String {
    let (case, _) = read_case(raw, raw_name, dyr, dyr_name).unwrap();
    let k_of = |bus: u32| case.generator.iter().find(|g| g.bus == bus).unwrap().mbase_mva / case.base_mva;
    let mut out = String::new();
    for record in dyr.split_inclusive('/') {
        let f: Vec<&str> = record.trim_end_matches('/').split_whitespace().collect();
        if f.len() < 3 {
            out.push_str(record);
            continue;
        }
        let mut v: Vec<String> = f.iter().map(|x| x.to_string()).collect();
        let num = |i: usize| f[3 + i].parse::<f64>().unwrap();
        let k = || k_of(f[0].parse().unwrap());
        match f[1] {
            "'HYGOV'" => {
                v[3 + 2] = format!("{}", k() / num(1)); // Tr' = k / r
                v[3 + 8] = format!("{}", k() * num(8)); // TW' = k TW
                v[3 + 10] = format!("{}", k() * num(10)); // Dturb' = k Dturb
            }
            // ESST3A and ESST4B have KI and XL at the same places.
            "'ESST3A'" | "'ESST4B'" => {
                v[3 + 12] = format!("{}", k() * num(12)); // KI' = k KI
                v[3 + 15] = format!("{}", k() * num(15)); // XL' = k XL
            }
            "'IEEEG1'" => {
                v[3 + 6] = format!("{}", num(6) / k()); // UO' = UO / k
                v[3 + 7] = format!("{}", num(7) / k()); // UC' = UC / k
            }
            _ => {}
        }
        // The text before the record's first field (a newline, blanks) is kept.
        let lead = &record[..record.len() - record.trim_start().len()];
        out.push_str(lead);
        out.push_str(&v.join(" "));
        out.push_str(" /");
    }
    out
}

/// EXST1 on G2, G3, ESST1A on G4, G5 (G5's field current limiter acting
/// from the start), ESST3A on G6, G7, IEEET1 on G8, G9; IEEEG1 on G1..G5,
/// HYGOV on G6, G7, TGOV1 on G8..G10: ne39_static.dyr against ANDES 2.0.0
/// at 0.1 ms (andes_ne39_static.csv, reference/andes_controls.py static,
/// chosen where the two programs' definitions coincide: reference/README.md),
/// with the data ANDES's base conversions amount to
/// ([`static_case_as_andes_runs_it`]). Measured 5.3e-6 rad and 3.8e-8 pu:
/// the five models agree with ANDES's to its step error (as the classical
/// case does), so 5e-5 rad and 5e-7 pu. As given (PSS/E's machine-base
/// definitions) the case differs from ANDES's run by 0.16 rad.
#[test]
fn genrou_with_static_exciters_ieeeg1_and_hygov_matches_andes() {
    let (d, w) = against_andes(&static_case_as_andes_runs_it(), "andes_ne39_static.csv", (8, 10, 0), 1);
    assert!(d.0 < 5e-5, "angle difference off by {:.3e} rad (G{} at {} s)", d.0, d.2 + 1, d.1);
    assert!(w.0 < 5e-7, "speed off by {:.3e} pu (G{} at {} s)", w.0, w.2 + 1, w.1);
    // The case as given differs from ANDES's run by those base conversions.
    let (d0, _) = against_andes(include_str!("data/ne39_static.dyr"), "andes_ne39_static.csv", (8, 10, 0), 1);
    assert!(d0.0 > 10.0 * d.0, "as given: {:.3e} rad, as ANDES runs it: {:.3e} rad", d0.0, d.0);
}

/// ANDES's own shipped Kundur two-area case (RAW v32 + `dyr` as it
/// ships, or with records dropped) through a fault at bus 7 (1.0-1.1 s)
/// and the trip of branch 8-9 circuit 1 at 2.0 s (the file's own ANDES
/// event record, which plant-sim lists as not PSS/E: given here as an
/// event), 10 s, against ANDES 2.0.0 (reference/andes_public.py,
/// trapezoid at 0.25 ms): the worst angle-difference and speed errors.
fn kundur_against_andes(dyr: &str, csv: &str, counts: (usize, usize, usize)) -> (Worst, Worst) {
    kundur_with_events_against_andes(dyr, csv, counts, vec![])
}

fn kundur_with_events_against_andes(
    dyr: &str,
    csv: &str,
    counts: (usize, usize, usize),
    more: Vec<plant_sim::events::Event>,
) -> (Worst, Worst) {
    use plant_sim::controls::Preset;
    use plant_sim::events::{Event, EventKind};
    let (case, warnings) = read_case(include_str!("data/kundur.raw"), "kundur.raw", dyr, "kundur.dyr").unwrap();
    assert!(warnings.iter().any(|w| w.contains("not PSS/E DYR records") && w.contains("Toggle")), "{warnings:?}");
    let tick_s = 1e-3;
    let events = vec![
        Event { tick: 1000, kind: EventKind::BusFault { bus: 7, r_pu: 0.0, x_pu: 1e-4 } },
        Event { tick: 1100, kind: EventKind::ClearFault { bus: 7 } },
        Event { tick: 2000, kind: EventKind::TripBranch { from: 8, to: 9, ckt: Some("1".into()) } },
    ];
    let events: Vec<Event> = events.into_iter().chain(more).collect();
    let controls = Preset::Dyr.controls_checked(&case).unwrap();
    assert_eq!((controls.exciters.len(), controls.governors.len(), controls.stabilizers.len()), counts);
    let cfg = PlantConfig { model: MachineModel::Dyr, tick_s, substeps: 1, controls, ..Default::default() };
    let mut plant = Plant::new(&case, cfg, events).unwrap();
    let path = format!("{}/tests/data/{csv}", env!("CARGO_MANIFEST_DIR"));
    let text = std::fs::read_to_string(&path).unwrap_or_else(|e| panic!("{path}: {e}"));
    worst_against(&mut plant, tick_s, &text, csv)
}

/// The machines, governors, network (RAW v32) and events of ANDES's
/// Kundur case agree with ANDES to 1.8e-6 rad and 1.1e-8 pu over 10 s with
/// the exciters left out of both (kundur_no_exciters.dyr: kundur_full.dyr
/// without its EXDC2 records); the bound 2e-5 rad / 1e-6 pu is ANDES's own
/// step error at 0.25 ms (~1e-6) with margin.
///
/// With the file whole (EXDC2 exciters, E1 = 0) the two differ by 4.2e-2
/// rad and 9e-4 pu, all of it from the exciters: ANDES 2.0.0's EXDC2
/// multiplies its output by the rotor speed (vout = omega vp), PSS/E's (as
/// here) has no speed factor; saturation is off in both (E1 = 0) and the
/// regulator limits are not reached in this run (scaling them by Vt or not
/// changes nothing), which leaves the speed factor as the one difference
/// found by reading ANDES's source. It is bounded here at its measured
/// size, so a change on either side is seen (docs/psse.md).
#[test]
fn public_kundur_case_matches_andes() {
    let (d, w) =
        kundur_against_andes(include_str!("data/kundur_no_exciters.dyr"), "andes_kundur_no_exciters.csv", (0, 4, 0));
    assert!(d.0 < 2e-5, "angle difference off by {:.3e} rad (G{} at {} s)", d.0, d.2 + 1, d.1);
    assert!(w.0 < 1e-6, "speed off by {:.3e} pu (G{} at {} s)", w.0, w.2 + 1, w.1);
    let (d, w) = kundur_against_andes(include_str!("data/kundur_full.dyr"), "andes_kundur.csv", (4, 4, 0));
    assert!(d.0 < 5e-2 && w.0 < 1.2e-3, "EXDC2's difference of definitions grew: {d:?}, {w:?}");
}

/// A reclosing and a generator trip against ANDES 2.0.0 on its Kundur case
/// (no exciters, as above): the file's branch 8-9 trip at 2.0 s reclosed at
/// 4.0 s, and the generator at bus 4 (G4) tripped at 6.0 s (ANDES: Toggle
/// records; its GENROU with u = 0 holds its states and injects nothing, as
/// here). Measured: 6.7e-5 rad and 1.4e-7 pu. The speeds' bound is the
/// one above; the angles' is wider because the angle difference to the
/// held G4 grows with the system's own speed (1.014 pu at 10 s, 5 rad/s),
/// so the speed's step error integrates into it: 1.4e-7 pu x 377 rad/s x
/// 4 s ~ 2e-4 rad. Both are far inside the 5e-3 rad / 1e-4 pu asked of
/// public cases.
#[test]
fn reclosing_and_generator_trip_match_andes() {
    use plant_sim::events::{Event, EventKind};
    let more = vec![
        Event { tick: 4000, kind: EventKind::CloseBranch { from: 8, to: 9, ckt: Some("1".into()) } },
        Event { tick: 6000, kind: EventKind::TripGenerator { name: "G4".into() } },
    ];
    let (d, w) = kundur_with_events_against_andes(
        include_str!("data/kundur_no_exciters.dyr"),
        "andes_kundur_events.csv",
        (0, 4, 0),
        more,
    );
    assert!(d.0 < 2e-4, "angle difference off by {:.3e} rad (G{} at {} s)", d.0, d.2 + 1, d.1);
    assert!(w.0 < 1e-6, "speed off by {:.3e} pu (G{} at {} s)", w.0, w.2 + 1, w.1);
}

/// A shipped PSS/E case as it ships (RAW and DYR unedited), its DYR
/// controls acting, with `events`, against ANDES 2.0.0 on the same data
/// and events (reference/andes_public.py public).
fn public_case_against_andes(
    raw: (&str, &str),
    dyr: (&str, &str),
    csv: &str,
    counts: (usize, usize, usize),
    events: Vec<plant_sim::events::Event>,
) -> (Worst, Worst) {
    use plant_sim::controls::Preset;
    let (case, _) = read_case(raw.1, raw.0, dyr.1, dyr.0).unwrap();
    let controls = Preset::Dyr.controls_checked(&case).unwrap();
    assert_eq!((controls.exciters.len(), controls.governors.len(), controls.stabilizers.len()), counts, "{}", dyr.0);
    let tick_s = 1e-3;
    // ANDES's power flow holds PV buses whatever their reactive power
    // (its pv2pq is off by default): so does this one here.
    let power_flow = plant_sim::powerflow::PowerFlowOptions { enforce_q_limits: false, ..Default::default() };
    // VRMAX = 0 and KE = 0 (wecc's ESDC2A) as ANDES reads them.
    let dc_zeros = plant_sim::controls::DcZeros::Andes;
    let cfg = PlantConfig {
        model: MachineModel::Dyr,
        tick_s,
        substeps: 1,
        controls,
        power_flow,
        dc_zeros,
        ..Default::default()
    };
    let mut plant = Plant::new(&case, cfg, events).unwrap();
    let path = format!("{}/tests/data/{csv}", env!("CARGO_MANIFEST_DIR"));
    let text = std::fs::read_to_string(&path).unwrap_or_else(|e| panic!("{path}: {e}"));
    worst_against(&mut plant, tick_s, &text, csv)
}

/// ANDES's ieee14 as it ships: its DYR's own Toggle records open branch
/// 1-2 at 1.0 s and close it at 1.1 s (read here as events, the records
/// being ANDES's, not PSS/E's), then a fault at bus 4 from 2.0 s to 2.1 s;
/// GENROU, ESST3A, EXST1, TGOV1, IEEEG1, IEEEST and ST2CUT all acting,
/// switched shunts at BINIT, reactive limits off in both power flows.
/// Measured: 9.7e-5 rad and 3.6e-6 pu over 10 s. Bounded at 5e-4 rad and
/// 2e-5 pu: ANDES's own step error (trapezoid, 0.25 ms) and its event
/// timing here (its default switch times: the first step after an event
/// uses the derivatives before it, about 0.1 ms of delay), with margin;
/// the bound for public cases is 5e-3 rad and 1e-4 pu.
#[test]
fn public_ieee14_matches_andes() {
    use plant_sim::events::{Event, EventKind};
    let events = vec![
        Event { tick: 1000, kind: EventKind::TripBranch { from: 1, to: 2, ckt: Some("1".into()) } },
        Event { tick: 1100, kind: EventKind::CloseBranch { from: 1, to: 2, ckt: Some("1".into()) } },
        Event { tick: 2000, kind: EventKind::BusFault { bus: 4, r_pu: 0.0, x_pu: 1e-4 } },
        Event { tick: 2100, kind: EventKind::ClearFault { bus: 4 } },
    ];
    let (d, w) = public_case_against_andes(
        ("ieee14.raw", include_str!("data/ieee14.raw")),
        ("ieee14.dyr", include_str!("data/ieee14.dyr")),
        "andes_ieee14.csv",
        (5, 5, 3),
        events,
    );
    assert!(d.0 < 5e-4, "angle difference off by {:.3e} rad (G{} at {} s)", d.0, d.2 + 1, d.1);
    assert!(w.0 < 2e-5, "speed off by {:.3e} pu (G{} at {} s)", w.0, w.2 + 1, w.1);
}

/// ANDES's npcc as it ships (RAW v32 + npcc_full.dyr, unedited: GENROU
/// and GENCLS machines, IEEEX1 exciters, TGOV1 governors) through a fault
/// at bus 4 from 1.0 s to 1.1 s and branch 4-5 opened at clearing, 10 s,
/// against ANDES 2.0.0 (reference/andes_public.py public; reactive limits
/// off in both power flows, as for ieee14). Measured: 5.4e-4 rad and
/// 7.5e-6 pu. Bound: the 5e-3 rad and 1e-4 pu asked of public cases.
#[test]
fn public_npcc_matches_andes() {
    use plant_sim::events::{Event, EventKind};
    let fault_and_trip = |(bus, to): (u32, u32)| {
        vec![
            Event { tick: 1000, kind: EventKind::BusFault { bus, r_pu: 0.0, x_pu: 1e-4 } },
            Event { tick: 1100, kind: EventKind::ClearFault { bus } },
            Event { tick: 1100, kind: EventKind::TripBranch { from: bus, to, ckt: None } },
        ]
    };
    let csv = "andes_npcc.csv";
    let (d, w) = public_case_against_andes(
        ("npcc.raw", include_str!("data/npcc.raw")),
        ("npcc_full.dyr", include_str!("data/npcc_full.dyr")),
        csv,
        (24, 29, 0),
        fault_and_trip((4, 5)),
    );
    assert!(d.0 < 5e-3, "{csv}: angle difference off by {:.3e} rad (G{} at {} s)", d.0, d.2 + 1, d.1);
    assert!(w.0 < 1e-4, "{csv}: speed off by {:.3e} pu (G{} at {} s)", w.0, w.2 + 1, w.1);
}

/// ANDES's wecc as it ships (RAW v32 + wecc_full.dyr, unedited: 29 GENROU
/// machines, ESDC2A with VRMAX = 0, ESST3A with TA = 0, EXST1, IEEEG1,
/// IEEEST, ST2CUT) through a fault at bus 18 of 0.05 pu reactance from
/// 1.0 s to 1.1 s with the series capacitor 18-24 opened at clearing, 10 s,
/// against ANDES 2.0.0 (reference/andes_public.py public wecc; reactive
/// limits off in both). As given the two differ by 1.3e-2 rad and 1.7e-4
/// pu; with the data changed into what ANDES computes from it
/// ([`as_andes_runs_it`]: its ESST3A takes KI and XL, its IEEEG1 UO and UC,
/// on the system base, and wecc's machine bases are 2.2 to 200 times it)
/// they agree to 6.0e-4 rad and 7.2e-6 pu, inside the 5e-3 rad and 1e-4 pu
/// asked of public cases: the difference as given is those definitions.
/// A bolted fault there is no comparison: ANDES never clears it for G6 (its
/// speed follows the same curve whether the fault clears at 1.03 s or
/// 1.1 s, and it slips poles; docs/psse.md).
#[test]
fn public_wecc_matches_andes() {
    use plant_sim::events::{Event, EventKind};
    let events = vec![
        Event { tick: 1000, kind: EventKind::BusFault { bus: 18, r_pu: 0.0, x_pu: 0.05 } },
        Event { tick: 1100, kind: EventKind::ClearFault { bus: 18 } },
        Event { tick: 1100, kind: EventKind::TripBranch { from: 18, to: 24, ckt: None } },
    ];
    let csv = "andes_wecc.csv";
    let raw = ("wecc.raw", include_str!("data/wecc.raw"));
    let shipped = include_str!("data/wecc_full.dyr");
    let as_andes = as_andes_runs_it((raw.1, raw.0), (shipped, "wecc_full.dyr"));
    let (d, w) = public_case_against_andes(raw, ("wecc_full.dyr", &as_andes), csv, (29, 29, 29), events.clone());
    assert!(d.0 < 5e-3, "{csv}: angle difference off by {:.3e} rad (G{} at {} s)", d.0, d.2 + 1, d.1);
    assert!(w.0 < 1e-4, "{csv}: speed off by {:.3e} pu (G{} at {} s)", w.0, w.2 + 1, w.1);
    // As given, the base conversions are the difference.
    let (d0, _) = public_case_against_andes(raw, ("wecc_full.dyr", shipped), csv, (29, 29, 29), events);
    assert!(d0.0 > 10.0 * d.0, "as given: {:.3e} rad, as ANDES runs it: {:.3e} rad", d0.0, d.0);
}

/// The classical variants ANDES 2.0.0 ships for its PSS/E cases, as they
/// ship: kundur_gencls.dyr (its own Toggle trips branch 8-9 at 2.0 s, given
/// here as an event, after a fault at bus 7 from 1.0 s to 1.1 s) and
/// wecc_gencls.dyr (wecc's fault: bus 18 through 0.05 pu, 18-24 opened at
/// clearing), 10 s (reference/andes_public.py public kundur_gencls
/// wecc_gencls). Measured 4.4e-6 rad, 3.5e-8 pu (kundur) and 1.7e-5 rad,
/// 4.8e-7 pu (wecc). Bound: the 5e-3 rad and 1e-4 pu asked of public cases.
#[test]
fn public_classical_variants_match_andes() {
    use plant_sim::events::{Event, EventKind};
    let kundur = vec![
        Event { tick: 1000, kind: EventKind::BusFault { bus: 7, r_pu: 0.0, x_pu: 1e-4 } },
        Event { tick: 1100, kind: EventKind::ClearFault { bus: 7 } },
        Event { tick: 2000, kind: EventKind::TripBranch { from: 8, to: 9, ckt: Some("1".into()) } },
    ];
    let wecc = vec![
        Event { tick: 1000, kind: EventKind::BusFault { bus: 18, r_pu: 0.0, x_pu: 0.05 } },
        Event { tick: 1100, kind: EventKind::ClearFault { bus: 18 } },
        Event { tick: 1100, kind: EventKind::TripBranch { from: 18, to: 24, ckt: None } },
    ];
    for (raw, dyr, csv, events) in [
        (
            ("kundur.raw", include_str!("data/kundur.raw")),
            ("kundur_gencls.dyr", include_str!("data/kundur_gencls.dyr")),
            "andes_kundur_gencls.csv",
            kundur,
        ),
        (
            ("wecc.raw", include_str!("data/wecc.raw")),
            ("wecc_gencls.dyr", include_str!("data/wecc_gencls.dyr")),
            "andes_wecc_gencls.csv",
            wecc,
        ),
    ] {
        let (d, w) = public_case_against_andes(raw, dyr, csv, (0, 0, 0), events);
        assert!(d.0 < 5e-3, "{csv}: angle difference off by {:.3e} rad (G{} at {} s)", d.0, d.2 + 1, d.1);
        assert!(w.0 < 1e-4, "{csv}: speed off by {:.3e} pu (G{} at {} s)", w.0, w.2 + 1, w.1);
    }
}

/// NE-39 with EXAC1 on G2, G3, ESAC1A on G4, G5, ESST4B on G6, G7 and
/// IEEET1 on G8, G9 (ne39_ac.dyr, reference/andes_controls.py ac: data
/// chosen where the two programs' definitions coincide, ESAC1A written for
/// ANDES in its own field order) through Table II's fault 1, against ANDES
/// 2.0.0 at 0.1 ms. They do NOT agree to ANDES's step error: 2.8e-2 rad and
/// 1.4e-4 pu over 10 s. Run one model at a time (the others IEEET1, ANDES
/// at 1 ms, 5 s) the differences are 8.9e-3 rad with EXAC1, 3.8e-3 rad with
/// ESAC1A and 2.9e-2 rad with ESST4B. Traced in part (the test below): with
/// the limits out of reach and ESST4B's KI and XL as ANDES takes them the
/// three agree; ESST4B's outer regulator reaches VRMAX here, where ANDES's
/// PI tracks its limit back (gain 2) while PSS/E's (and ours) stops
/// integrating; the field voltages stay above 1.1 pu, so the rectifier's
/// limit VE at or above 0, which ANDES lacks, does not act. The bound is
/// the measured size with a quarter's margin, so that a change on either
/// side is seen (docs/psse.md).
#[test]
fn ac_exciters_and_esst4b_against_andes() {
    let (d, w) = against_andes(include_str!("data/ne39_ac.dyr"), "andes_ne39_ac.csv", (8, 10, 0), 1);
    assert!(d.0 < 3.5e-2, "angle difference off by {:.3e} rad (G{} at {} s)", d.0, d.2 + 1, d.1);
    assert!(w.0 < 1.7e-4, "speed off by {:.3e} pu (G{} at {} s)", w.0, w.2 + 1, w.1);
}

/// The same three models where their limits do not bind (ne39_acwide.dyr,
/// reference/andes_controls.py acwide: EXAC1's VR within +-50 pu, ESAC1A's
/// VA within +-40, ESST4B's VR within +-50), ANDES 2.0.0 at 1 ms for 5 s,
/// with the data changed into what ANDES computes from it
/// ([`as_andes_runs_it`]: its ESST4B, like its ESST3A, multiplies the
/// system-base current by KI and XL, and NE-39's machine bases are 5.4 to 50
/// times the system's): measured 2.4e-4 rad and 2.0e-6 pu, ANDES's step
/// error at 1 ms (one model at a time, the others IEEET1: 1.0e-3 rad with
/// ESAC1A, 3.2e-4 with EXAC1, 6.3e-5 with ESST4B), bounded at 2e-3 rad and
/// 2e-5 pu. So the difference with binding limits (the test above) is in
/// how the limits act: ESST4B's is ANDES's PI tracking its limit back,
/// where PSS/E's stops integrating; EXAC1's and ESAC1A's regulator limits
/// are non-windup in both and their remaining part is not traced.
#[test]
fn ac_exciters_and_esst4b_match_andes_where_their_limits_do_not_bind() {
    let raw = (include_str!("data/ne39.raw"), "ne39.raw");
    let wide = include_str!("data/ne39_acwide.dyr");
    let (d, w) =
        against_andes(&as_andes_runs_it(raw, (wide, "ne39_acwide.dyr")), "andes_ne39_acwide.csv", (8, 10, 0), 1);
    assert!(d.0 < 2e-3, "angle difference off by {:.3e} rad (G{} at {} s)", d.0, d.2 + 1, d.1);
    assert!(w.0 < 2e-5, "speed off by {:.3e} pu (G{} at {} s)", w.0, w.2 + 1, w.1);
    // As given, ESST4B's base conversion is part of the difference.
    let (d0, _) = against_andes(wide, "andes_ne39_acwide.csv", (8, 10, 0), 1);
    assert!(d0.0 > 5.0 * d.0, "as given: {:.3e} rad, as ANDES runs it: {:.3e} rad", d0.0, d.0);
}
