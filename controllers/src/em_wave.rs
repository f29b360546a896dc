//! Electromechanical-wave propagation and the cyber equivalent of a delayed
//! link: eqs. (6)-(14) of the paper.
//!
//! Units follow the paper's mixed system (its footnote 2): inertia h in s
//! per mile, line impedance z in pu per mile, distances in miles for the
//! EM-wave model; delays in seconds; speeds of communication in m/s.

/// Metres per statute mile.
pub const METRES_PER_MILE: f64 = 1609.344;

/// Signal speed the paper uses for fibre in its example (section III-A-1):
/// the speed of light, 3e8 m/s. (Light in glass is nearer 2e8 m/s; the
/// analysis takes the speed as a parameter.)
pub const FIBRE_SPEED_M_PER_S: f64 = 3.0e8;

/// The constants of the EM-wave model (eq. 4, 7).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct EmParams {
    /// System angular frequency Omega_s, rad/s (2 pi 60 for NE-39).
    pub omega_rad_per_s: f64,
    /// Source voltage magnitude V, pu.
    pub v_pu: f64,
    /// Line impedance angle theta, rad (pi/2 for lossless HV lines).
    pub theta_rad: f64,
    /// Line impedance per mile |z|, pu/mile (the paper: 0.8 ohm/mile on a
    /// 100 ohm base = 0.008).
    pub z_pu_per_mile: f64,
}

impl EmParams {
    /// The paper's Table III constants: V = 1 pu, theta = pi/2, z = 0.008 pu/mile.
    pub fn paper(frequency_hz: f64) -> EmParams {
        EmParams {
            omega_rad_per_s: 2.0 * std::f64::consts::PI * frequency_hz,
            v_pu: 1.0,
            theta_rad: std::f64::consts::FRAC_PI_2,
            z_pu_per_mile: 0.008,
        }
    }

    fn k(&self) -> f64 {
        self.omega_rad_per_s * self.v_pu * self.v_pu * self.theta_rad.sin()
    }

    /// Eq. (7): v_EM = sqrt(omega V^2 sin(theta) / (2 h |z|)), miles/s, for
    /// inertia `h_s_per_mile` and impedance `z_pu_per_mile`.
    pub fn v_em_mile_per_s(&self, h_s_per_mile: f64, z_pu_per_mile: f64) -> f64 {
        (self.k() / (2.0 * h_s_per_mile * z_pu_per_mile)).sqrt()
    }

    /// Eq. (8): cyber equivalent impedance of a link of delay `t_s` over
    /// `d` (miles, or whatever length unit h is per), pu per that unit.
    pub fn z_hat(&self, t_s: f64, d: f64, h_s_per_unit: f64) -> f64 {
        t_s * t_s * self.k() / (2.0 * d * d * h_s_per_unit)
    }

    /// Eq. (10)-(11): the non-directional cyber admittance of a link of
    /// delay `t_s` over `d` miles between agents of inertia h1, h2 (s per
    /// mile): 2 d min(h1, h2) / (t^2 omega V^2 sin theta), pu.
    pub fn y_cyber_pu(&self, t_s: f64, d_miles: f64, h1: f64, h2: f64) -> f64 {
        2.0 * d_miles * h1.min(h2) / (t_s * t_s * self.k())
    }

    /// Eq. (13): t_max = d / v_EM(min h), s.
    pub fn t_max_s(&self, d_miles: f64, h1: f64, h2: f64) -> f64 {
        d_miles / self.v_em_mile_per_s(h1.min(h2), self.z_pu_per_mile)
    }

    /// The multi-machine form (DESIGN section 4): machines of inertia H_i,
    /// H_j (s, system base) coupled by an impedance Z_ij (pu) sit at the
    /// equivalent distance d = Z / z miles with inertia per mile h = H / d,
    /// so eq. (13) becomes t_max = sqrt(2 min(H_i, H_j) Z_ij / omega).
    pub fn equivalent_distance_miles(&self, z_ij_pu: f64) -> f64 {
        z_ij_pu / self.z_pu_per_mile
    }

    /// Eq. (13) for two machines coupled by `z_ij_pu`.
    pub fn t_max_between_s(&self, z_ij_pu: f64, h_i_s: f64, h_j_s: f64) -> f64 {
        let d = self.equivalent_distance_miles(z_ij_pu);
        self.t_max_s(d, h_i_s / d, h_j_s / d)
    }

    /// Eq. (10) for two machines coupled by `z_ij_pu` (the distance cancels:
    /// 2 min(H) / (t^2 omega V^2 sin theta)).
    pub fn y_cyber_between_pu(&self, t_s: f64, z_ij_pu: f64, h_i_s: f64, h_j_s: f64) -> f64 {
        let d = self.equivalent_distance_miles(z_ij_pu);
        self.y_cyber_pu(t_s, d, h_i_s / d, h_j_s / d)
    }
}

/// Eq. (6): propagation delay of a signal at `speed_m_per_s` over `d_m` metres.
pub fn propagation_delay_s(d_m: f64, speed_m_per_s: f64) -> f64 {
    d_m / speed_m_per_s
}

/// The association operator (eqs. 12, 14): a link faster than the EM wave
/// couples the agents through its cyber admittance; a slower one leaves the
/// physical coupling.
pub fn associate(y_physical_pu: f64, y_cyber_pu: f64, t_s: f64, t_max_s: f64) -> f64 {
    if t_s < t_max_s { y_cyber_pu } else { y_physical_pu }
}
