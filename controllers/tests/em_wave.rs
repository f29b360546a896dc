//! The paper's two-agent example (section III-A-1), with the constants that
//! produce each number.

use controllers::em_wave::{EmParams, FIBRE_SPEED_M_PER_S, METRES_PER_MILE, propagation_delay_s};

fn example() -> EmParams {
    // 500 kV, 100 MVA base: Z_base = 2500 ohm; z = 0.8 ohm/mile = 3.2e-4 pu/mile;
    // V = 1 pu, theta = pi/2, omega = 2 pi 60 (DESIGN section 4).
    EmParams {
        omega_rad_per_s: 2.0 * std::f64::consts::PI * 60.0,
        v_pu: 1.0,
        theta_rad: std::f64::consts::FRAC_PI_2,
        z_pu_per_mile: 0.8 / 2500.0,
    }
}

#[test]
fn em_wave_speed_is_504_km_per_s() {
    // h = 6 s per mile. sqrt(376.99 / (2 * 6 * 3.2e-4)) = 313.3 mile/s = 504.3 km/s;
    // the paper rounds it to 500 km/s.
    let em = example();
    let v = em.v_em_mile_per_s(6.0, em.z_pu_per_mile);
    assert!((v - 313.33).abs() < 0.01, "{v} mile/s");
    let v_km_s = v * METRES_PER_MILE / 1e3;
    assert!((v_km_s - 504.25).abs() < 0.05, "{v_km_s} km/s");
}

#[test]
fn delays_over_125_km() {
    // EM wave at the paper's rounded 500 km/s: 125 km / 500 km/s = 250 ms.
    assert!((propagation_delay_s(125e3, 500e3) - 0.250).abs() < 1e-12);
    // At the unrounded 504.25 km/s it is 247.9 ms.
    let em = example();
    let v_m_s = em.v_em_mile_per_s(6.0, em.z_pu_per_mile) * METRES_PER_MILE;
    assert!((propagation_delay_s(125e3, v_m_s) - 0.24789).abs() < 1e-4);
    // Fibre at the paper's 3e8 m/s: 0.41667 ms.
    let t = propagation_delay_s(125e3, FIBRE_SPEED_M_PER_S);
    assert!((t - 0.41667e-3).abs() < 1e-8, "{t}");
}

/// Eq. (8) with t = 0.41667 ms, d = 125 (km), h = 6: t^2 omega / (2 d^2 h)
/// = 1.7361e-7 * 376.99 / 187500 = 3.4907e-10. The paper prints 3.4907e-6:
/// the same digits, 1e4 larger, which is what d = 1.25 (hundreds of km)
/// gives. The code follows the equation; docs/coupling.md explains.
#[test]
fn eq8_gives_3_4907e_minus_10_not_the_printed_e_minus_6() {
    let em = example();
    let t = 125e3 / FIBRE_SPEED_M_PER_S;
    let z = em.z_hat(t, 125.0, 6.0);
    assert!((z - 3.4907e-10).abs() < 5e-14, "{z:e}");
    let printed = 3.4907e-6;
    assert!((em.z_hat(t, 1.25, 6.0) - printed).abs() < 5e-10);
    assert!((printed / z - 1e4).abs() < 1.0);
}

#[test]
fn cyber_admittance_equals_physical_at_t_max() {
    // For any coupling Z and inertias, Y_cyber(t_max) = 1 / Z.
    let em = EmParams::paper(60.0);
    for (z, h1, h2) in [(0.05, 30.0, 500.0), (0.2, 24.3, 26.0), (1.3, 1.0, 2.0)] {
        let t = em.t_max_between_s(z, h1, h2);
        let y = em.y_cyber_between_pu(t, z, h1, h2);
        assert!((y * z - 1.0).abs() < 1e-12, "z {z}: y {y}");
        // Faster links couple harder.
        assert!(em.y_cyber_between_pu(0.5 * t, z, h1, h2) > 1.0 / z);
    }
}
