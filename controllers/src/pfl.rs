//! The energy-storage feedback-linearization (PFL) control laws of the
//! paper, eqs. (25)-(29), as pure functions of what a controller knows.
//! Speeds are deviations from synchronous, `domega_pu = omega_pu - 1`.

/// Eq. (25), centralized PFL: cancel the accelerating power and add
/// damping, u = -P_A - alpha (omega - 1).
pub fn centralized_u(pa_pu: f64, domega_pu: f64, alpha_pu: f64) -> f64 {
    -pa_pu - alpha_pu * domega_pu
}

/// Eq. (26), decentralized PFL from the local speed only, u = -alpha (omega - 1).
pub fn decentralized_u(domega_pu: f64, alpha_pu: f64) -> f64 {
    -alpha_pu * domega_pu
}

/// Eq. (27): the adaptive law uses the centralized command while the age
/// of the remote measurements it was computed from is below
/// t^max* - T_s, else the local (decentralized) law.
pub fn adaptive_uses_central(age_s: f64, t_max_star_s: f64, safety_margin_s: f64) -> bool {
    age_s < t_max_star_s - safety_margin_s
}

/// Eq. (28), DiPFL first level: u = -alpha (omega - omega_hat).
pub fn dipfl_u(domega_pu: f64, omega_hat_pu: f64, alpha_pu: f64) -> f64 {
    -alpha_pu * (domega_pu - omega_hat_pu)
}

/// The feedback-linearized reading of the DiPFL first level (the text
/// before eq. 28: "frequency is controlled with a feedback linearization"):
/// u = -P_A - alpha (omega - omega_hat).
pub fn dipfl_feedback_linearized_u(pa_pu: f64, domega_pu: f64, omega_hat_pu: f64, alpha_pu: f64) -> f64 {
    -pa_pu - alpha_pu * (domega_pu - omega_hat_pu)
}

/// Eq. (29), DiPFL second level, one explicit Euler step of
/// d omega_hat / dt = gamma (omega_ref - mean over the area of omega),
/// with omega_ref = 0 (the normalized reference speed).
pub fn dipfl_reference_step(omega_hat_pu: f64, gamma_per_s: f64, area_mean_domega_pu: f64, dt_s: f64) -> f64 {
    omega_hat_pu + dt_s * gamma_per_s * (0.0 - area_mean_domega_pu)
}

/// alpha_i = 2 H_i / tau: with zero delay and no saturation, centralized
/// PFL turns each machine's swing equation into 2H d(domega)/dt =
/// -(alpha + D) domega, a decay with time constant 2H / (alpha + D), i.e.
/// tau when D = 0. One closed-loop time constant for every machine, so the
/// gains scale with inertia.
pub fn alpha_for_time_constant(h_s: &[f64], tau_s: f64) -> Vec<f64> {
    h_s.iter().map(|h| 2.0 * h / tau_s).collect()
}
