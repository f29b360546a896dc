//! IEEEG1, the PSS/E turbine-governor model: its data and equations (documented on the type).

use crate::controls::*;

/// PSS/E IEEEG1, IEEE type 1 speed-governing model (steam): the speed
/// deviation through K (1 + s T2)/(1 + s T1) subtracted from Pref and the
/// gate, over T3 into a rate limit UC..UO and an integrator with non-windup
/// limits PMIN..PMAX (the gate); four lags T4..T7 (bypassed when 0) with
/// power fractions K1..K8 taken after each. The machine gets the sum of
/// the high- and low-pressure outputs (JBUS = 0: one shaft; a cross-compound
/// second machine is refused when read). Machine base.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Ieeeg1 {
    pub k_pu: f64,
    pub t1_s: f64,
    pub t2_s: f64,
    pub t3_s: f64,
    /// Valve opening and closing rates, pu/s (UO > 0 > UC).
    pub uo_pu_s: f64,
    pub uc_pu_s: f64,
    pub pmax_pu: f64,
    pub pmin_pu: f64,
    /// T4..T7.
    pub t_s: [f64; 4],
    /// K1..K8: after lag j (0..3), K(2j+1) high pressure, K(2j+2) low.
    pub k: [f64; 8],
}

impl Ieeeg1 {
    pub const STATES: usize = 6;

    pub fn validate(&self) -> Result<(), ControlError> {
        let p = self;
        finite(&[
            ("K", p.k_pu),
            ("T1", p.t1_s),
            ("T2", p.t2_s),
            ("T3", p.t3_s),
            ("Uo", p.uo_pu_s),
            ("Uc", p.uc_pu_s),
            ("PMAX", p.pmax_pu),
            ("PMIN", p.pmin_pu),
        ])?;
        const T: [&str; 4] = ["T4", "T5", "T6", "T7"];
        const K: [&str; 8] = ["K1", "K2", "K3", "K4", "K5", "K6", "K7", "K8"];
        for (i, &t) in p.t_s.iter().enumerate() {
            finite(&[(T[i], t)])?;
            need(t >= 0.0, T[i], || format!("{t} s must not be negative"))?;
        }
        for (i, &k) in p.k.iter().enumerate() {
            finite(&[(K[i], k)])?;
            need(k >= 0.0, K[i], || format!("{k} must not be negative"))?;
        }
        need(p.k_pu >= 0.0, "K", || format!("{} must not be negative", p.k_pu))?;
        need(p.t1_s >= 0.0, "T1", || format!("{} s must not be negative", p.t1_s))?;
        need(p.t2_s >= 0.0, "T2", || format!("{} s must not be negative", p.t2_s))?;
        need(p.t1_s > 0.0 || p.t2_s == 0.0, "T2", || "T2 > 0 needs T1 > 0 (the lead-lag would be improper)".into())?;
        need(p.t3_s > 0.0, "T3", || format!("{} s must be positive", p.t3_s))?;
        need(p.uo_pu_s > 0.0, "Uo", || format!("{} pu/s must be positive (the opening rate)", p.uo_pu_s))?;
        need(p.uc_pu_s < 0.0, "Uc", || format!("{} pu/s must be negative (the closing rate)", p.uc_pu_s))?;
        need(p.pmax_pu > p.pmin_pu, "PMAX", || format!("PMAX {} must exceed PMIN {}", p.pmax_pu, p.pmin_pu))?;
        need(self.k_sum() > 0.0, "K1..K8", || "the power fractions sum to 0: the turbine gives no power".into())
    }

    pub(in crate::controls) fn k_sum(&self) -> f64 {
        self.k.iter().sum()
    }

    /// States [lead-lag, gate, lag 4..7] and Pref (machine base) for Pm0:
    /// the gate is Pm0 over the sum of the fractions.
    pub fn init(&self, pm0_pu_m: f64) -> Result<([f64; 6], f64), ControlError> {
        let gate = pm0_pu_m / self.k_sum();
        need((self.pmin_pu..=self.pmax_pu).contains(&gate), "PMAX/PMIN", || {
            format!(
                "the initial gate {gate:.4} pu (Pm0 {pm0_pu_m:.4} pu over K1 + ... + K8) is outside PMIN..PMAX = {}..{}",
                self.pmin_pu, self.pmax_pu
            )
        })?;
        Ok(([0.0, gate, gate, gate, gate, gate], gate))
    }

    /// The four lags' outputs from the gate (clamped) and their derivatives.
    pub(in crate::controls) fn stages(&self, s: &[f64], d: &mut [f64; 6]) -> [f64; 4] {
        let mut y = s[1].clamp(self.pmin_pu, self.pmax_pu);
        let mut out = [0.0; 4];
        for j in 0..4 {
            y = lag(s[2 + j], y, self.t_s[j], &mut d[2 + j]);
            out[j] = y;
        }
        out
    }

    /// Mechanical power, machine base (high plus low pressure).
    pub fn pm(&self, s: &[f64], _domega_pu: f64) -> f64 {
        let y = self.stages(s, &mut [0.0; 6]);
        (0..4).map(|j| (self.k[2 * j] + self.k[2 * j + 1]) * y[j]).sum()
    }

    pub fn derivatives(&self, s: &[f64], pref: f64, domega_pu: f64, d: &mut [f64]) {
        let mut dd = [0.0; 6];
        let signal = if self.t1_s > 0.0 {
            dd[0] = (domega_pu - s[0]) / self.t1_s;
            self.k_pu * (s[0] + self.t2_s * dd[0])
        } else {
            self.k_pu * domega_pu
        };
        let rate =
            ((pref - signal - s[1].clamp(self.pmin_pu, self.pmax_pu)) / self.t3_s).clamp(self.uc_pu_s, self.uo_pu_s);
        dd[1] = non_windup(s[1], rate, self.pmin_pu, self.pmax_pu);
        self.stages(s, &mut dd);
        d[..6].copy_from_slice(&dd);
    }
}
