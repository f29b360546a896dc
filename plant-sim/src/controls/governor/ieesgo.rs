//! PSS/E IEESGO, the IEEE standard turbine-governor (steam with reheat, or
//! a simple hydro unit): the speed deviation through K1/(1 + s T1) and the
//! lead-lag (1 + s T2)/(1 + s T3) subtracted from the load reference,
//! limited to PMIN..PMAX, then three lags in series, T4 (steam chest), T5
//! with gain K2 (reheater), T6 with gain K3 (crossover), and
//! Pm = (1 - K2) y4 + (1 - K3) y5 + y6: the fractions of the turbine's
//! power taken after each (they sum to the input at steady state).
//! Machine base. Each time constant may be 0 (its block bypassed; T3 = 0
//! bypasses the lead-lag, which then needs T2 = 0 too).

use crate::controls::params::{Param, Rule, check, names, p};
use crate::controls::{ControlError, lag, need, within_valve_limits};

#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Ieesgo {
    pub t1_s: f64,
    pub t2_s: f64,
    pub t3_s: f64,
    pub t4_s: f64,
    pub t5_s: f64,
    pub t6_s: f64,
    /// Regulation gain, 1/pu (the inverse of the droop).
    pub k1_pu: f64,
    /// Power fractions after the reheater and the crossover.
    pub k2: f64,
    pub k3: f64,
    pub pmax_pu: f64,
    pub pmin_pu: f64,
}

impl Ieesgo {
    pub const STATES: usize = 5;
    /// Its constants in DYR order.
    pub const PARAMS: [Param; 11] = [
        p("T1", "s", Rule::Bypass("the governor lag"), "governor lag time constant"),
        p("T2", "s", Rule::NonNegative, "governor lead time constant"),
        p("T3", "s", Rule::Bypass("the lead-lag (with T2 = 0)"), "governor lead-lag lag time constant"),
        p("T4", "s", Rule::Bypass("the steam chest lag"), "steam chest time constant"),
        p("T5", "s", Rule::Bypass("the reheater lag"), "reheater time constant"),
        p("T6", "s", Rule::Bypass("the crossover lag"), "crossover time constant"),
        p("K1", "pu", Rule::NonNegative, "governor gain (1/droop)"),
        p("K2", "", Rule::Any, "fraction after the reheater"),
        p("K3", "", Rule::Any, "fraction after the crossover"),
        p("PMAX", "pu", Rule::Any, "power maximum"),
        p("PMIN", "pu", Rule::Any, "power minimum"),
    ];
    pub const FIELDS: [&'static str; 11] = names(&Self::PARAMS);

    /// From the DYR record's constants, in [`Ieesgo::FIELDS`] order.
    pub fn from_constants(v: &[f64]) -> Ieesgo {
        Ieesgo {
            t1_s: v[0],
            t2_s: v[1],
            t3_s: v[2],
            t4_s: v[3],
            t5_s: v[4],
            t6_s: v[5],
            k1_pu: v[6],
            k2: v[7],
            k3: v[8],
            pmax_pu: v[9],
            pmin_pu: v[10],
        }
    }

    pub fn validate(&self) -> Result<(), ControlError> {
        let p = self;
        let v = [p.t1_s, p.t2_s, p.t3_s, p.t4_s, p.t5_s, p.t6_s, p.k1_pu, p.k2, p.k3, p.pmax_pu, p.pmin_pu];
        check(&Self::PARAMS, &v)?;
        need(p.t3_s > 0.0 || p.t2_s == 0.0, "T3", || {
            format!("0 bypasses the lead-lag, which then needs T2 = 0 (T2 = {} s)", p.t2_s)
        })?;
        need(p.pmax_pu > p.pmin_pu, "PMAX", || format!("PMAX {} must exceed PMIN {}", p.pmax_pu, p.pmin_pu))?;
        Ok(())
    }

    /// States [speed lag, lead-lag, steam chest, reheater, crossover] and
    /// Pref (machine base) for Pm0 (machine base).
    pub fn init(&self, pm0_pu_m: f64) -> Result<([f64; 5], f64), ControlError> {
        within_valve_limits(pm0_pu_m, self.pmin_pu, self.pmax_pu)?;
        let p0 = pm0_pu_m;
        Ok(([0.0, 0.0, p0, self.k2 * p0, self.k2 * self.k3 * p0], p0))
    }

    /// The chain at states `s`: Pm (machine base), the states' derivatives
    /// into `d`.
    fn chain(&self, s: &[f64], pref: f64, domega_pu: f64, d: &mut [f64; 5]) -> f64 {
        let y1 = lag(s[0], self.k1_pu * domega_pu, self.t1_s, &mut d[0]);
        let y2 = if self.t3_s > 0.0 {
            d[1] = (y1 - s[1]) / self.t3_s;
            s[1] + self.t2_s * d[1]
        } else {
            d[1] = 0.0;
            y1
        };
        let gate = (pref - y2).clamp(self.pmin_pu, self.pmax_pu);
        let y4 = lag(s[2], gate, self.t4_s, &mut d[2]);
        let y5 = lag(s[3], self.k2 * y4, self.t5_s, &mut d[3]);
        let y6 = lag(s[4], self.k3 * y5, self.t6_s, &mut d[4]);
        (1.0 - self.k2) * y4 + (1.0 - self.k3) * y5 + y6
    }

    /// Mechanical power, machine base (Pref as initialised: the gate's
    /// input needs it; the model's own, held in the caller).
    pub fn pm(&self, s: &[f64], pref: f64, domega_pu: f64) -> f64 {
        self.chain(s, pref, domega_pu, &mut [0.0; 5])
    }

    pub fn derivatives(&self, s: &[f64], pref: f64, domega_pu: f64, d: &mut [f64]) {
        let mut dd = [0.0; 5];
        self.chain(s, pref, domega_pu, &mut dd);
        d[..5].copy_from_slice(&dd);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const N44: Ieesgo = Ieesgo {
        t1_s: 0.01,
        t2_s: 0.0,
        t3_s: 0.15,
        t4_s: 0.3,
        t5_s: 8.0,
        t6_s: 0.4,
        k1_pu: 20.0,
        k2: 0.7,
        k3: 0.43,
        pmax_pu: 1.0,
        pmin_pu: 0.0,
    };

    #[test]
    fn starts_at_rest_and_gives_its_initial_power() {
        let (s, pref) = N44.init(0.6).unwrap();
        let mut d = [1.0; 5];
        N44.derivatives(&s, pref, 0.0, &mut d);
        assert!(d.iter().all(|x| x.abs() < 1e-15), "{d:?}");
        assert!((N44.pm(&s, pref, 0.0) - 0.6).abs() < 1e-15);
    }

    /// A held speed step: the steady state is Pref - K1 dw (within the
    /// limits), whatever the lags; and the limits hold.
    #[test]
    fn speed_step_settles_at_the_droop_and_within_limits() {
        let (mut s, pref) = N44.init(0.6).unwrap();
        let dt = 1e-3;
        let mut d = [0.0; 5];
        for _ in 0..200_000 {
            N44.derivatives(&s, pref, 0.01, &mut d);
            for (x, dx) in s.iter_mut().zip(&d) {
                *x += dt * dx;
            }
        }
        assert!((N44.pm(&s, pref, 0.01) - (0.6 - 20.0 * 0.01)).abs() < 1e-6);
        let (mut s, pref) = N44.init(0.6).unwrap();
        for _ in 0..200_000 {
            N44.derivatives(&s, pref, -0.1, &mut d);
            for (x, dx) in s.iter_mut().zip(&d) {
                *x += dt * dx;
            }
        }
        assert!((N44.pm(&s, pref, -0.1) - 1.0).abs() < 1e-6, "PMAX holds");
    }

    /// The first lag alone (others bypassed): after one T1 the output has
    /// gone 1 - 1/e of the way, as 1/(1 + s T1) does.
    #[test]
    fn first_lag_follows_its_transfer_function() {
        let g = Ieesgo { t1_s: 0.5, t3_s: 0.0, t4_s: 0.0, t5_s: 0.0, t6_s: 0.0, k2: 0.0, k3: 0.0, ..N44 };
        g.validate().unwrap();
        let (mut s, pref) = g.init(0.6).unwrap();
        let dt = 1e-5;
        let mut d = [0.0; 5];
        for _ in 0..50_000 {
            // Midpoint step: accurate to dt^2.
            g.derivatives(&s, pref, 0.01, &mut d);
            let mid: Vec<f64> = s.iter().zip(&d).map(|(x, dx)| x + 0.5 * dt * dx).collect();
            g.derivatives(&mid, pref, 0.01, &mut d);
            for (x, dx) in s.iter_mut().zip(&d) {
                *x += dt * dx;
            }
        }
        let want = 0.6 - 0.2 * (1.0 - (-1.0f64).exp());
        assert!((g.pm(&s, pref, 0.01) - want).abs() < 1e-8, "{}", g.pm(&s, pref, 0.01));
    }

    #[test]
    fn bad_data_is_named() {
        let e = Ieesgo { t3_s: 0.0, t2_s: 1.0, ..N44 }.validate().unwrap_err();
        assert_eq!(e.field, "T3");
        let e = Ieesgo { t5_s: -1.0, ..N44 }.validate().unwrap_err();
        assert_eq!(e.field, "T5");
        let e = N44.init(1.2).unwrap_err();
        assert_eq!(e.field, "VMAX/VMIN");
    }
}
