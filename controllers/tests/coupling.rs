use controllers::areas::{Scenario, spectral_areas};
use controllers::coupling::*;
use controllers::em_wave::EmParams;
use controllers::graph::algebraic_connectivity_normalized;
use plant_sim::Case;
use plant_sim::case::{Branch, Bus, BusKind, Generator};

/// A small deterministic generator of perturbation factors in [1-a, 1+a].
struct Lcg(u64);
impl Lcg {
    fn factor(&mut self, a: f64) -> f64 {
        self.0 = self.0.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
        let u = (self.0 >> 11) as f64 / (1u64 << 53) as f64;
        1.0 + a * (2.0 * u - 1.0)
    }
}

/// t_ij^2 omega / (2 min(H_i, H_j)) = Z_ij for any case: the bound is eq.
/// (13) with d = Z/z and h = min(H)/d, whatever the data. Checked on 20
/// randomly perturbed NE-39 cases (line reactances, inertias and x'd
/// scaled by up to +-50 %).
#[test]
fn t_max_identity_holds_on_perturbed_cases() {
    let em = EmParams::paper(60.0);
    let mut rng = Lcg(7);
    for _ in 0..20 {
        let mut case = Case::ne39();
        for br in &mut case.branch {
            br.x_pu *= rng.factor(0.5);
        }
        for g in &mut case.generator {
            g.h_s *= rng.factor(0.5);
            g.x_dp_pu_m *= rng.factor(0.5);
        }
        let pc = PhysicalCoupling::of_case(&case).unwrap();
        for b in delay_bounds(&pc, &em) {
            let lhs = b.t_max_s.powi(2) * em.omega_rad_per_s / (2.0 * pc.h_s[b.i].min(pc.h_s[b.j]));
            assert!((lhs - pc.z_pu(b.i, b.j)).abs() <= 1e-12 * lhs, "{lhs} vs {}", pc.z_pu(b.i, b.j));
        }
    }
}

fn ne39() -> PhysicalCoupling {
    PhysicalCoupling::of_case(&ne39_table_iii_case()).unwrap()
}

#[test]
fn at_t_max_the_cyber_link_weighs_what_the_line_does() {
    let pc = ne39();
    let em = EmParams::paper(60.0);
    let phys = coupling_weights(&pc, &em, &[]).unwrap();
    for b in delay_bounds(&pc, &em) {
        // Just faster than the EM wave: cyber admittance, slightly above the physical one.
        let fast =
            coupling_weights(&pc, &em, &[CommLink { a: b.i, b: b.j, delay_s: b.t_max_s * (1.0 - 1e-9) }]).unwrap();
        assert!(((fast[(b.i, b.j)] - phys[(b.i, b.j)]) / phys[(b.i, b.j)]).abs() < 1e-8);
        assert!(fast[(b.i, b.j)] > phys[(b.i, b.j)]);
        // At t_max (eq. 14's closed end) the physical coupling itself.
        let at = coupling_weights(&pc, &em, &[CommLink { a: b.i, b: b.j, delay_s: b.t_max_s }]).unwrap();
        assert_eq!(at[(b.i, b.j)], phys[(b.i, b.j)]);
    }
}

#[test]
fn slow_links_leave_the_physical_graph() {
    let pc = ne39();
    let em = EmParams::paper(60.0);
    let phys = coupling_weights(&pc, &em, &[]).unwrap();
    let w = pc.y_red.map(|y| y.norm());
    let areas = spectral_areas(&w.map_with_location(|i, j, v| if i == j { 0.0 } else { v }), &pc.h_s, 4).unwrap();
    let links: Vec<CommLink> =
        Scenario::C.links(&areas).into_iter().map(|(a, b)| CommLink { a, b, delay_s: 1.0 }).collect();
    // 1 s exceeds every t_max of NE-39 (largest 0.6828 s).
    let cp = coupling_weights(&pc, &em, &links).unwrap();
    assert_eq!(cp, phys);
    assert_eq!(algebraic_connectivity_normalized(&cp), algebraic_connectivity_normalized(&phys));
    // Fast links raise the coupling of their pairs.
    let fast: Vec<CommLink> = links.iter().map(|l| CommLink { delay_s: 1e-3, ..l.clone() }).collect();
    let cp = coupling_weights(&pc, &em, &fast).unwrap();
    for l in &fast {
        assert!(cp[(l.a, l.b)] > phys[(l.a, l.b)]);
    }
}

#[test]
fn bad_links_are_refused() {
    let pc = ne39();
    let em = EmParams::paper(60.0);
    for delay_s in [0.0, -0.1, f64::NAN] {
        let e = coupling_weights(&pc, &em, &[CommLink { a: 0, b: 1, delay_s }]).unwrap_err().to_string();
        assert!(e.contains("G1-G2") && e.contains("must be a positive"), "{e}");
    }
    assert!(coupling_weights(&pc, &em, &[CommLink { a: 0, b: 12, delay_s: 0.1 }]).is_err());
    assert_eq!(pc.find("G7"), Ok(6));
    assert_eq!(pc.find("36"), Ok(6));
    assert!(pc.find("G11").unwrap_err().to_string().contains("neither"));
    assert!(pc.find("17").unwrap_err().to_string().contains("bus 17 has no generator"));
}

/// Two islands: generators in different islands have no physical path.
#[test]
fn link_without_physical_path_is_refused() {
    let g = |name: &str, bus: u32| Generator {
        name: name.into(),
        bus,
        machine_id: "1".into(),
        p_mw: 0.0,
        vset_pu: 1.0,
        mbase_mva: 100.0,
        h_s: 5.0,
        d_pu_m: 0.0,
        ra_pu_m: 0.0,
        x_dp_pu_m: 0.2,
        ..Default::default()
    };
    let br = |f: u32, t: u32| Branch {
        from: f,
        to: t,
        r_pu: 0.0,
        x_pu: 0.1,
        b_pu: 0.0,
        tap: 1.0,
        shift_deg: 0.0,
        ckt: "1".into(),
    };
    let bus = |id: u32, kind: BusKind| Bus { id, kind, base_kv: 1.0 };
    let case = Case {
        name: "islands".into(),
        title: String::new(),
        base_mva: 100.0,
        frequency_hz: 60.0,
        bus: vec![bus(1, BusKind::Slack), bus(2, BusKind::Pv), bus(3, BusKind::Pv), bus(4, BusKind::Pv)],
        load: vec![],
        shunt: vec![],
        branch: vec![br(1, 2), br(3, 4)],
        generator: vec![g("G1", 1), g("G2", 2), g("G3", 3), g("G4", 4)],
        dyr_controls: Default::default(),
        dyr_file: None,
    };
    let pc = PhysicalCoupling::of_case(&case).unwrap();
    let em = EmParams::paper(60.0);
    assert!(coupling_weights(&pc, &em, &[CommLink { a: 0, b: 1, delay_s: 0.01 }]).is_ok());
    let e = coupling_weights(&pc, &em, &[CommLink { a: 1, b: 2, delay_s: 0.01 }]).unwrap_err().to_string();
    assert!(e.contains("G2-G3") && e.contains("no physical path"), "{e}");
    assert_eq!(delay_bounds(&pc, &em).len(), 2);
}
