use crate::matpower_case39::MATPOWER_CASE39_V;
use plant_sim::Case;
use plant_sim::powerflow::{self, PowerFlowOptions};

/// Reference: MATPOWER case39's VM/VA columns. They are printed to 8
/// significant digits (VM to ~5e-8 pu, VA to ~5e-7 deg at worst), and
/// MATPOWER solves to a 1e-8 pu mismatch, so 2e-7 pu and 2e-6 deg cover the
/// rounding; a wrong datum (e.g. 0.513 instead of 0.531 for b(25-26))
/// moves voltages by 1e-4 or more.
#[test]
fn ne39_matches_matpower_solution() {
    let case = Case::ne39();
    let pf = powerflow::solve(&case, PowerFlowOptions::default()).unwrap();
    assert!(pf.mismatch_pu < 1e-8, "mismatch {}", pf.mismatch_pu);
    assert!(pf.iterations >= 2 && pf.iterations <= 8, "iterations {}", pf.iterations);
    let idx = case.bus_index();
    for &(bus, vm, va_deg) in &MATPOWER_CASE39_V {
        let v = pf.v_pu[idx[&bus]];
        assert!((v.norm() - vm).abs() <= 2e-7, "bus {bus}: |V| {} vs {vm}", v.norm());
        assert!((v.arg().to_degrees() - va_deg).abs() <= 2e-6, "bus {bus}: angle {} vs {va_deg}", v.arg().to_degrees());
    }
    // Slack generation: MATPOWER lists Pg = 677.871 MW, Qg = 221.574 Mvar at bus 31.
    let g2 = case.generator.iter().position(|g| g.name == "G2").unwrap();
    assert!((pf.s_gen_pu[g2].re * 100.0 - 677.871).abs() < 2e-3);
    assert!((pf.s_gen_pu[g2].im * 100.0 - 221.574).abs() < 2e-3);
}

#[test]
fn non_convergent_power_flow_is_reported() {
    // Ten times the load cannot be served: Newton-Raphson must fail with
    // the iteration count and the worst bus, not return garbage.
    let mut case = Case::ne39();
    for l in &mut case.load {
        l.p_mw *= 10.0;
        l.q_mvar *= 10.0;
    }
    let err = powerflow::solve(&case, PowerFlowOptions::default()).unwrap_err();
    let msg = err.to_string();
    assert!(msg.contains("did not converge") && msg.contains("at bus"), "{msg}");
}

const RAW: &str = include_str!("data/ne39.raw");
const DYR: &str = include_str!("data/ne39_gencls.dyr");
const G10_RAW: &str = "30,'1 ',250.0000,0.0,9999.0,-9999.0,1.04990,0,1200.0,0.000000,0.372000,";

/// Bus 30's 1200 MVA unit split into a 700 MVA and a 500 MVA machine whose
/// QG split the solved bus reactive power 80/20 (not by MBASE): each keeps
/// its QG, and its internal angle is the one computed by hand from its own
/// P + jQ behind its x'd (the MBASE rule put them 0.4 rad off on a real case).
#[test]
fn machines_sharing_a_bus_keep_their_qg() {
    use plant_sim::psse::read_case;
    use plant_sim::{MachineModel, Plant, PlantConfig};
    let (one, _) = read_case(RAW, "ne39.raw", DYR, "d.dyr").unwrap();
    let pf = powerflow::solve(&one, PowerFlowOptions::default()).unwrap();
    let g10 = one.generator.iter().position(|g| g.bus == 30).unwrap();
    let q_mvar = pf.s_gen_pu[g10].im * 100.0;
    assert!(RAW.contains(G10_RAW));
    let (q1, q2) = (0.8 * q_mvar, 0.2 * q_mvar);
    let two_units = format!(
        "30,'1 ',150.0000,{q1:.6},9999.0,-9999.0,1.04990,0,700.0,0.000000,0.200000,0.0,0.0,1.0,1,100.0,9999.0,-9999.0,1,1.0\n\
         30,'2 ',100.0000,{q2:.6},9999.0,-9999.0,1.04990,0,500.0,0.000000,0.300000,"
    );
    let raw = RAW.replacen(G10_RAW, &two_units, 1);
    let dyr = format!("{DYR}30 'GENCLS' 2 2.0 0.0 /\n");
    let (case, _) = read_case(&raw, "two.raw", &dyr, "two.dyr").unwrap();
    let pf2 = powerflow::solve(&case, PowerFlowOptions::default()).unwrap();
    let units: Vec<usize> = (0..case.generator.len()).filter(|&g| case.generator[g].bus == 30).collect();
    assert_eq!(units.len(), 2);
    let idx = case.bus_index();
    let v = pf2.v_pu[idx[&30]];
    let plant =
        Plant::new(&case, PlantConfig { model: MachineModel::Classical, ..Default::default() }, vec![]).unwrap();
    let m = plant.measurements();
    for (&g, (q_given, p_mw, mbase, xdp)) in units.iter().zip([(q1, 150.0, 700.0, 0.2), (q2, 100.0, 500.0, 0.3)]) {
        let s = pf2.s_gen_pu[g];
        assert!(
            (s.im * 100.0 - q_given).abs() < 1e-5,
            "{}: Q {} Mvar, QG {q_given}",
            case.generator[g].name,
            s.im * 100.0
        );
        assert!((s.re * 100.0 - p_mw).abs() < 1e-9);
        // By hand: E = V + j x'd (system base) conj(S / V).
        let x = xdp * 100.0 / mbase;
        let e =
            v + num_complex::Complex64::new(0.0, x) * (num_complex::Complex64::new(p_mw, q_given) / 100.0 / v).conj();
        assert!(
            (m.delta_rad[g] - e.arg()).abs() < 1e-7,
            "{}: {} vs {}",
            case.generator[g].name,
            m.delta_rad[g],
            e.arg()
        );
    }
    // QG that do not add up to the solved total (an unsolved case): the
    // difference is shared by MBASE, and the bus total is kept.
    let raw_off = raw.replacen(&format!("{q1:.6}"), "0.000000", 1);
    let (case_off, _) = read_case(&raw_off, "off.raw", &dyr, "two.dyr").unwrap();
    let pf3 = powerflow::solve(&case_off, PowerFlowOptions::default()).unwrap();
    let total: f64 = units.iter().map(|&g| pf3.s_gen_pu[g].im).sum();
    assert!((total * 100.0 - q_mvar).abs() < 1e-5, "{total}");
    let missing = q1 / 100.0;
    assert!((pf3.s_gen_pu[units[0]].im - missing * 700.0 / 1200.0).abs() < 1e-7);
}

/// A generator whose QT (or QB) binds: its bus is held at the limit as a PQ
/// bus with the voltage below (above) the set point, reported; released
/// when the limit no longer binds; the plant starts flat from it.
#[test]
fn reactive_limits_turn_pv_buses_into_pq() {
    use plant_sim::psse::read_case;
    use plant_sim::{MachineModel, Plant, PlantConfig};
    let (one, _) = read_case(RAW, "ne39.raw", DYR, "d.dyr").unwrap();
    let pf = powerflow::solve(&one, PowerFlowOptions::default()).unwrap();
    assert!(pf.at_q_limit.is_empty());
    let g10 = one.generator.iter().position(|g| g.bus == 30).unwrap();
    let q = pf.s_gen_pu[g10].im * 100.0;
    let idx = one.bus_index();
    let (qt, qb) = (((q - 50.0) * 10.0).round() / 10.0, ((q + 50.0) * 10.0).round() / 10.0);
    for (limits, which) in [(format!("{qt:.1},-9999.0"), "QT"), (format!("9999.0,{qb:.1}"), "QB")] {
        let raw = RAW.replacen("250.0000,0.0,9999.0,-9999.0,1.04990", &format!("250.0000,0.0,{limits},1.04990"), 1);
        let (case, _) = read_case(&raw, "lim.raw", DYR, "d.dyr").unwrap();
        let sol = powerflow::solve(&case, PowerFlowOptions::default()).unwrap();
        assert_eq!(sol.at_q_limit.len(), 1, "{which}: {:?}", sol.at_q_limit);
        let (bus, q_at, w) = sol.at_q_limit[0];
        assert_eq!((bus, w), (30, which));
        let want = if which == "QT" { qt } else { qb };
        assert!((q_at - want).abs() < 1e-9 && (sol.s_gen_pu[g10].im * 100.0 - want).abs() < 1e-6);
        assert!(sol.mismatch_pu < 1e-8, "{}", sol.mismatch_pu);
        let vm = sol.v_pu[idx[&30]].norm();
        if which == "QT" {
            assert!(vm < 1.0499, "{vm}")
        } else {
            assert!(vm > 1.0499, "{vm}")
        }
        // Off: the limits are ignored, as before.
        let free = powerflow::solve(&case, PowerFlowOptions { enforce_q_limits: false, ..Default::default() }).unwrap();
        assert!(free.at_q_limit.is_empty() && (free.v_pu[idx[&30]].norm() - 1.0499).abs() < 1e-9);
        let mut plant =
            Plant::new(&case, PlantConfig { model: MachineModel::Classical, ..Default::default() }, vec![]).unwrap();
        let worst = plant.derivatives().iter().fold(0.0_f64, |a, v| a.max(v.abs()));
        assert!(worst < 1e-7, "{worst}");
    }
}
