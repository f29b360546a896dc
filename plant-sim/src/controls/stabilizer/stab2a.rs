//! PSS/E STAB2A, the power-sensitive stabilizing unit (ASEA): the
//! machine's electrical power (MBASE) through three washouts
//! -K2 s T2/(1 + s T2), K2 s T2/(1 + s T2), K2 s T2/(1 + s T2); that signal
//! through K3/(1 + s T3) plus K4 times itself; then twice K5/(1 + s T5);
//! the output limited to +-HLIM. T3 = 0 or T5 = 0 bypass their lags (a
//! zero washout time would block the signal: refused).

use crate::controls::params::{Param, Rule, check, names, p};
use crate::controls::{ControlError, lag};

#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Stab2a {
    pub k2: f64,
    pub t2_s: f64,
    pub k3: f64,
    pub t3_s: f64,
    pub k4: f64,
    pub k5: f64,
    pub t5_s: f64,
    pub hlim_pu: f64,
}

impl Stab2a {
    /// Three washouts, the K3 lag, the two K5 lags.
    pub const STATES: usize = 6;
    pub const PARAMS: [Param; 8] = [
        p("K2", "pu", Rule::Any, "washout gain"),
        p("T2", "s", Rule::Positive, "the three washouts' time constant"),
        p("K3", "pu", Rule::Any, "lag gain"),
        p("T3", "s", Rule::Bypass("the K3 lag"), "lag time constant"),
        p("K4", "pu", Rule::Any, "direct gain"),
        p("K5", "pu", Rule::Any, "output lags' gain"),
        p("T5", "s", Rule::Bypass("the output lags"), "output lags' time constant"),
        p("HLIM", "pu", Rule::Positive, "output limit (+-)"),
    ];
    pub const FIELDS: [&'static str; 8] = names(&Self::PARAMS);
    /// Its one input, as IEEEST's MODE codes it: electrical power on MBASE.
    pub const MODE: u8 = 3;

    /// From the DYR record's constants, in [`Stab2a::FIELDS`] order.
    pub fn from_constants(v: &[f64]) -> Stab2a {
        Stab2a { k2: v[0], t2_s: v[1], k3: v[2], t3_s: v[3], k4: v[4], k5: v[5], t5_s: v[6], hlim_pu: v[7] }
    }

    pub fn constants(&self) -> [f64; 8] {
        let p = self;
        [p.k2, p.t2_s, p.k3, p.t3_s, p.k4, p.k5, p.t5_s, p.hlim_pu]
    }

    pub fn validate(&self) -> Result<(), ControlError> {
        check(&Self::PARAMS, &self.constants())
    }

    /// States at steady state for input `u0`: the washouts pass nothing.
    pub fn init(&self, u0: f64) -> [f64; 6] {
        [u0, 0.0, 0.0, 0.0, 0.0, 0.0]
    }

    /// The output for input `u` (electrical power, MBASE) and, when `d` is
    /// given, the states' derivatives.
    pub fn eval(&self, s: &[f64], u: f64, d: Option<&mut [f64]>) -> f64 {
        let mut dd = [0.0; 6];
        // A washout K s T/(1 + s T) on state x: K (u - x), x' = (u - x)/T.
        let t2 = self.t2_s;
        dd[0] = (u - s[0]) / t2;
        let w1 = -self.k2 * (u - s[0]);
        dd[1] = (w1 - s[1]) / t2;
        let w2 = self.k2 * (w1 - s[1]);
        dd[2] = (w2 - s[2]) / t2;
        let w3 = self.k2 * (w2 - s[2]);
        let a = lag(s[3], self.k3 * w3, self.t3_s, &mut dd[3]);
        let c = a + self.k4 * w3;
        let y1 = lag(s[4], self.k5 * c, self.t5_s, &mut dd[4]);
        let y2 = lag(s[5], self.k5 * y1, self.t5_s, &mut dd[5]);
        if let Some(d) = d {
            d[..6].copy_from_slice(&dd);
        }
        y2.clamp(-self.hlim_pu, self.hlim_pu)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The public Nordic 44 case's first STAB2A record.
    const N44: Stab2a = Stab2a { k2: 1.0, t2_s: 2.0, k3: 0.0, t3_s: 2.0, k4: 0.55, k5: 1.0, t5_s: 0.01, hlim_pu: 0.03 };

    #[test]
    fn starts_at_rest_with_no_output() {
        let s = N44.init(0.8);
        let mut d = [1.0; 6];
        assert_eq!(N44.eval(&s, 0.8, Some(&mut d)), 0.0);
        assert!(d.iter().all(|x| *x == 0.0), "{d:?}");
    }

    /// The washouts and gains alone (T5 = 0, K3 = 0): for a step of size h
    /// in power, three washouts in series of one time constant T give
    /// -K2^3 K4 h e^{-t/T} (1 - 2 t/T + t^2/(2 T^2)), their step response
    /// (the inverse Laplace transform of h (sT)^3/(1 + sT)^3 / s).
    #[test]
    fn step_response_follows_the_transfer_function() {
        let p = Stab2a { t5_s: 0.0, hlim_pu: 10.0, ..N44 };
        let h = 0.01;
        let mut s = p.init(0.8);
        let (dt, mut t) = (1e-4, 0.0);
        let mut d = [0.0; 6];
        let mut worst = 0.0_f64;
        while t < 6.0 {
            // Midpoint steps, the input held at its stepped value.
            p.eval(&s, 0.8 + h, Some(&mut d));
            let mut mid = s;
            mid.iter_mut().zip(&d).for_each(|(x, dx)| *x += 0.5 * dt * dx);
            p.eval(&mid, 0.8 + h, Some(&mut d));
            s.iter_mut().zip(&d).for_each(|(x, dx)| *x += dt * dx);
            t += dt;
            let r = t / p.t2_s;
            let want = -p.k2.powi(3) * p.k4 * h * (-r).exp() * (1.0 - 2.0 * r + r * r / 2.0);
            worst = worst.max((p.eval(&s, 0.8 + h, None) - want).abs());
        }
        assert!(worst < 1e-9, "{worst}");
    }

    #[test]
    fn output_is_limited_and_bad_data_named() {
        // The output lags bypassed, so a step reaches the output at once.
        let p = Stab2a { t5_s: 0.0, ..N44 };
        let s = p.init(0.0);
        assert_eq!(p.eval(&s, -10.0, None), 0.03, "a large power drop is limited to +HLIM");
        assert_eq!(p.eval(&s, 10.0, None), -0.03);
        assert_eq!(Stab2a { t2_s: 0.0, ..N44 }.validate().unwrap_err().field, "T2");
        assert_eq!(Stab2a { hlim_pu: 0.0, ..N44 }.validate().unwrap_err().field, "HLIM");
    }
}
