//! A two-machine system (the single-machine-infinite-bus case with a finite
//! second machine): lossless line, no loads, classical machines. Linearized,
//! the angle difference obeys
//!   delta12'' + (D/2H) delta12' + omega_s K (1/2H1 + 1/2H2) delta12 = 0,
//! K = E1 E2 cos(delta12_0) / X, X = x'd1 + x_line + x'd2 (when D1/H1 = D2/H2).

use plant_sim::case::{Branch, Bus, BusKind, Case, Generator};
use plant_sim::{Plant, PlantConfig};

fn two_machine(d_pu_m: f64) -> Case {
    let gen_ = |name: &str, bus: u32, p_mw: f64, h_s: f64, x: f64, d: f64| Generator {
        name: name.into(),
        bus,
        machine_id: "1".into(),
        p_mw,
        vset_pu: 1.0,
        mbase_mva: 100.0,
        h_s,
        d_pu_m: d,
        ra_pu_m: 0.0,
        x_dp_pu_m: x,
        ..Default::default()
    };
    Case {
        name: "two-machine".into(),
        title: String::new(),
        base_mva: 100.0,
        frequency_hz: 60.0,
        bus: vec![Bus { id: 1, kind: BusKind::Pv, base_kv: 1.0 }, Bus { id: 2, kind: BusKind::Slack, base_kv: 1.0 }],
        load: vec![],
        shunt: vec![],
        branch: vec![Branch {
            from: 1,
            to: 2,
            r_pu: 0.0,
            x_pu: 0.3,
            b_pu: 0.0,
            tap: 1.0,
            shift_deg: 0.0,
            ckt: "1".into(),
        }],
        // Same D/H on both machines, so the relative motion decouples.
        generator: vec![gen_("G1", 1, 80.0, 5.0, 0.2, d_pu_m), gen_("G2", 2, 0.0, 50.0, 0.1, 10.0 * d_pu_m)],
        dyr_controls: Default::default(),
        dyr_file: None,
    }
}

struct Run {
    t_s: Vec<f64>,
    rel: Vec<f64>,
    omega_n: f64,
}

fn run(d_pu_m: f64) -> Run {
    let case = two_machine(d_pu_m);
    let mut plant = Plant::new(&case, PlantConfig::default(), vec![]).unwrap();
    let m0 = plant.measurements();
    let d0 = m0.delta_rad[0] - m0.delta_rad[1];
    // E' magnitudes are the E'q states of the classical machines.
    let (e1, e2) = (plant.state()[2], plant.state()[6]);
    let k = e1 * e2 * d0.cos() / (0.2 + 0.3 + 0.1);
    let omega_s = 2.0 * std::f64::consts::PI * 60.0;
    let omega_n = (omega_s * k * (1.0 / 10.0 + 1.0 / 100.0)).sqrt();
    // Kick: 0.01 pu on G1 for 10 ms, then free motion.
    let (mut t_s, mut rel) = (Vec::new(), Vec::new());
    for i in 0..8000 {
        let u = if i < 10 { [0.01, 0.0] } else { [0.0, 0.0] };
        plant.step(&u).unwrap();
        let m = plant.measurements();
        if i >= 10 {
            t_s.push(m.t_s);
            rel.push(m.delta_rad[0] - m.delta_rad[1] - d0);
        }
    }
    Run { t_s, rel, omega_n }
}

#[test]
fn small_signal_frequency_matches_analytic() {
    let r = run(0.0);
    // Upward zero crossings, linearly interpolated.
    let mut ups = Vec::new();
    for i in 1..r.rel.len() {
        if r.rel[i - 1] < 0.0 && r.rel[i] >= 0.0 {
            let f = r.rel[i - 1] / (r.rel[i - 1] - r.rel[i]);
            ups.push(r.t_s[i - 1] + f * (r.t_s[i] - r.t_s[i - 1]));
        }
    }
    assert!(ups.len() >= 5, "too few oscillations: {}", ups.len());
    let period = (ups[ups.len() - 1] - ups[0]) / (ups.len() - 1) as f64;
    let omega = 2.0 * std::f64::consts::PI / period;
    // Amplitude is ~5e-4 rad, so the nonlinear shift is ~1e-7 relative;
    // interpolating crossings on a 1 ms grid errs by < 1e-5 relative.
    let rel_err = (omega - r.omega_n).abs() / r.omega_n;
    assert!(rel_err < 1e-4, "omega {omega} rad/s vs analytic {} (rel. error {rel_err:.2e})", r.omega_n);
}

#[test]
fn damping_decays_at_analytic_rate() {
    // D = 2 pu on H = 5 s: sigma = D / (4 H) = 0.1 1/s.
    let r = run(2.0);
    let sigma = 2.0 / (4.0 * 5.0);
    let peaks: Vec<(f64, f64)> = (1..r.rel.len() - 1)
        .filter(|&i| r.rel[i] > r.rel[i - 1] && r.rel[i] >= r.rel[i + 1] && r.rel[i] > 0.0)
        .map(|i| (r.t_s[i], r.rel[i]))
        .collect();
    assert!(peaks.len() >= 4);
    let (t0, a0) = peaks[0];
    let (t1, a1) = peaks[peaks.len() - 1];
    let measured = (a0 / a1).ln() / (t1 - t0);
    // Peak sampling on a 1 ms grid: amplitude error ~ (omega_n dt)^2 / 8 ~ 1e-5.
    assert!((measured - sigma).abs() / sigma < 1e-3, "decay {measured} 1/s vs analytic {sigma}");
}
