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
