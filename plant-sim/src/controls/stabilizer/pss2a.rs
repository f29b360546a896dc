//! PSS2A and PSS2B, the PSS/E dual-input (integral of accelerating power)
//! stabilizers: their data and equations (documented on the type).

use crate::controls::params::{Param, Rule, check, join, names, p};
use crate::controls::*;

/// PSS/E PSS2A (IEEE 421.5-2005 type PSS2A) and PSS2B: input 1 (ICS1, the
/// codes of IEEEST's MODE: 1 speed deviation, 2 bus frequency deviation, 3
/// electrical power on MBASE, 4 accelerating power, 5 terminal voltage, 6
/// its derivative) through washouts s TW1/(1 + s TW1), s TW2/(1 + s TW2)
/// and the lag 1/(1 + s T6): S1; input 2 (ICS2, 0 for none) through
/// s TW3/(1 + s TW3), s TW4/(1 + s TW4) and KS2/(1 + s T7): S2; the
/// ramp-tracking filter [(1 + s T8)/(1 + s T9)^M]^N on S1 + KS3 S2, minus
/// S2, times KS1; lead-lags (1 + s T1)/(1 + s T2), (1 + s T3)/(1 + s T4)
/// (and PSS2B's (1 + s T10)/(1 + s T11)); the output within VSTMIN..VSTMAX.
/// PSS2B also limits each input to VSI1MIN..VSI1MAX, VSI2MIN..VSI2MAX.
///
/// Zeros: TW2 = 0 or TW4 = 0 bypasses the second washout, T6 = 0 or T7 = 0
/// its lag, T8 = T9 = 0 or M = 0 or N = 0 the ramp-tracking filter,
/// T1 = T2 = 0 (and the other pairs) a lead-lag. TW1 = 0 (TW3 = 0 with an
/// input 2) would block the signal and is refused. Remote buses (REMBUS)
/// are not modelled.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Pss2a {
    /// ICS1, ICS2.
    pub modes: [u8; 2],
    /// The ramp-tracking filter's M and N.
    pub m: u8,
    pub n: u8,
    pub tw1_s: f64,
    pub tw2_s: f64,
    pub t6_s: f64,
    pub tw3_s: f64,
    pub tw4_s: f64,
    pub t7_s: f64,
    pub ks2: f64,
    pub ks3: f64,
    pub t8_s: f64,
    pub t9_s: f64,
    pub ks1: f64,
    /// Lead-lags (T1, T2), (T3, T4) and PSS2B's (T10, T11); (0, 0) for PSS2A's third.
    pub lead_lags_s: [(f64, f64); 3],
    /// PSS2B's input limits (VSI1MIN, VSI1MAX), (VSI2MIN, VSI2MAX); infinite for PSS2A.
    pub input_limits: [(f64, f64); 2],
    pub vstmax_pu: f64,
    pub vstmin_pu: f64,
    /// Read from a PSS2B record (its name in reports and messages).
    pub pss2b: bool,
}

const TW: &str = "the second washout";
const HEAD: [Param; 11] = [
    p("TW1", "s", Rule::Positive, "input 1 first washout time constant"),
    p("TW2", "s", Rule::Bypass(TW), "input 1 second washout time constant"),
    p("T6", "s", Rule::Bypass("the input 1 lag"), "input 1 lag time constant"),
    p("TW3", "s", Rule::NonNegative, "input 2 first washout time constant (> 0 with an input 2)"),
    p("TW4", "s", Rule::Bypass(TW), "input 2 second washout time constant"),
    p("T7", "s", Rule::Bypass("the input 2 lag"), "input 2 lag time constant"),
    p("KS2", "pu", Rule::Any, "input 2 gain"),
    p("KS3", "pu", Rule::Any, "input 2 gain into the ramp-tracking filter"),
    p("T8", "s", Rule::NonNegative, "ramp-tracking filter lead time constant"),
    p("T9", "s", Rule::Bypass("the ramp-tracking filter (with T8 = 0)"), "ramp-tracking filter lag time constant"),
    p("KS1", "pu", Rule::Any, "stabilizer gain"),
];
const LEAD: Rule = Rule::NonNegative;
const LAG: Rule = Rule::Bypass("its lead-lag (with the lead 0)");
const LEAD_LAGS: [Param; 4] = [
    p("T1", "s", LEAD, "first lead-lag lead"),
    p("T2", "s", LAG, "first lead-lag lag"),
    p("T3", "s", LEAD, "second lead-lag lead"),
    p("T4", "s", LAG, "second lead-lag lag"),
];
const OUTPUT: [Param; 2] =
    [p("VSTMAX", "pu", Rule::Any, "output maximum"), p("VSTMIN", "pu", Rule::Any, "output minimum")];
const TAIL_2A: [Param; 6] = join(&LEAD_LAGS, &OUTPUT);
const TAIL_2B: [Param; 12] = join(
    &join::<Param, 4, 6, 10>(
        &LEAD_LAGS,
        &[
            p("T10", "s", LEAD, "third lead-lag lead"),
            p("T11", "s", LAG, "third lead-lag lag"),
            p("VS1MAX", "pu", Rule::Any, "input 1 maximum"),
            p("VS1MIN", "pu", Rule::Any, "input 1 minimum"),
            p("VS2MAX", "pu", Rule::Any, "input 2 maximum"),
            p("VS2MIN", "pu", Rule::Any, "input 2 minimum"),
        ],
    ),
    &OUTPUT,
);

impl Pss2a {
    /// The integer codes ahead of the constants: ICS1 REMBUS1 ICS2 REMBUS2 M N.
    pub const ICONS: [&'static str; 6] = ["ICS1", "REMBUS1", "ICS2", "REMBUS2", "M", "N"];
    pub const PARAMS: [Param; 17] = join(&HEAD, &TAIL_2A);
    pub const FIELDS: [&'static str; 17] = names(&Self::PARAMS);
    pub const PSS2B_PARAMS: [Param; 23] = join(&HEAD, &TAIL_2B);
    pub const PSS2B_FIELDS: [&'static str; 23] = names(&Self::PSS2B_PARAMS);
    /// A PSS2A record's fields after BUS 'PSS2A' ID: the codes, then the constants.
    pub const RECORD: [&'static str; 23] = join(&Self::ICONS, &Self::FIELDS);
    /// The same for PSS2B.
    pub const PSS2B_RECORD: [&'static str; 29] = join(&Self::ICONS, &Self::PSS2B_FIELDS);
    /// The ramp-tracking filter's largest M N (PSS/E's limit).
    pub const MAX_RAMP_STATES: usize = 8;
    /// States besides the ramp-tracking filter's M N.
    const FIXED_STATES: usize = 9;

    /// From the record's codes (ICS1, ICS2, M, N: checked by the reader)
    /// and PSS2A's constants in [`Pss2a::PARAMS`] order.
    pub fn from_constants(modes: [u8; 2], m: u8, n: u8, v: &[f64]) -> Pss2a {
        Pss2a {
            modes,
            m,
            n,
            tw1_s: v[0],
            tw2_s: v[1],
            t6_s: v[2],
            tw3_s: v[3],
            tw4_s: v[4],
            t7_s: v[5],
            ks2: v[6],
            ks3: v[7],
            t8_s: v[8],
            t9_s: v[9],
            ks1: v[10],
            lead_lags_s: [(v[11], v[12]), (v[13], v[14]), (0.0, 0.0)],
            input_limits: [(f64::NEG_INFINITY, f64::INFINITY); 2],
            vstmax_pu: v[15],
            vstmin_pu: v[16],
            pss2b: false,
        }
    }

    /// The same from PSS2B's constants ([`Pss2a::PSS2B_PARAMS`] order).
    pub fn from_pss2b_constants(modes: [u8; 2], m: u8, n: u8, v: &[f64]) -> Pss2a {
        let mut a = Pss2a::from_constants(modes, m, n, &[&v[..15], &v[21..23]].concat());
        a.lead_lags_s[2] = (v[15], v[16]);
        a.input_limits = [(v[18], v[17]), (v[20], v[19])];
        a.pss2b = true;
        a
    }

    pub fn name(&self) -> &'static str {
        if self.pss2b { "PSS2B" } else { "PSS2A" }
    }

    pub fn validate(&self) -> Result<(), ControlError> {
        let p = self;
        need((1..=6).contains(&p.modes[0]), "ICS1", || format!("{} is not an input code (1 to 6)", p.modes[0]))?;
        need(p.modes[1] <= 6, "ICS2", || format!("{} is not an input code (0 to 6)", p.modes[1]))?;
        need((p.m as usize) * (p.n as usize) <= Self::MAX_RAMP_STATES, "M, N", || {
            format!(
                "M N = {} exceeds {} (the ramp-tracking filter's order)",
                p.m as usize * p.n as usize,
                Self::MAX_RAMP_STATES
            )
        })?;
        let [(t1, t2), (t3, t4), (t10, t11)] = p.lead_lags_s;
        let head = [p.tw1_s, p.tw2_s, p.t6_s, p.tw3_s, p.tw4_s, p.t7_s, p.ks2, p.ks3, p.t8_s, p.t9_s, p.ks1];
        if p.pss2b {
            let [(l1, h1), (l2, h2)] = p.input_limits;
            let tail = [t1, t2, t3, t4, t10, t11, h1, l1, h2, l2, p.vstmax_pu, p.vstmin_pu];
            check(&Self::PSS2B_PARAMS, &[&head[..], &tail[..]].concat())?;
            need(h1 > l1, "VS1MAX", || format!("VS1MAX {h1} must exceed VS1MIN {l1}"))?;
            need(h2 > l2, "VS2MAX", || format!("VS2MAX {h2} must exceed VS2MIN {l2}"))?;
        } else {
            check(&Self::PARAMS, &[&head[..], &[t1, t2, t3, t4, p.vstmax_pu, p.vstmin_pu][..]].concat())?;
        }
        need(p.modes[1] == 0 || p.tw3_s > 0.0, "TW3", || {
            format!("{} s with input 2 in use: the washout would block its signal", p.tw3_s)
        })?;
        need(p.t9_s > 0.0 || p.t8_s == 0.0 || p.m == 0 || p.n == 0, "T8", || {
            "T8 > 0 needs T9 > 0 (the ramp-tracking filter would be improper)".into()
        })?;
        for (i, (lead, lag)) in p.lead_lags_s.iter().enumerate() {
            let name = ["T1", "T3", "T10"][i];
            need(*lag > 0.0 || *lead == 0.0, name, || {
                format!("{name} > 0 needs its lag > 0 (the lead-lag would be improper)")
            })?;
        }
        need(p.vstmax_pu > p.vstmin_pu, "VSTMAX", || {
            format!("VSTMAX {} must exceed VSTMIN {}", p.vstmax_pu, p.vstmin_pu)
        })?;
        Ok(())
    }

    fn ramp_states(&self) -> usize {
        if self.t9_s > 0.0 { self.m as usize * self.n as usize } else { 0 }
    }

    /// Its own states: two washouts and a lag per input, the filter's M N, three lead-lags.
    pub fn n_states(&self) -> usize {
        Self::FIXED_STATES + self.ramp_states()
    }

    /// States at steady state for inputs `u0`: every washout passes nothing,
    /// so every later stage rests at 0.
    pub fn init(&self, u0: [f64; 2]) -> Vec<f64> {
        let mut s = vec![0.0; self.n_states()];
        s[0] = self.limited(0, u0[0]);
        s[3] = self.limited(1, u0[1]);
        s
    }

    fn limited(&self, input: usize, u: f64) -> f64 {
        let (lo, hi) = self.input_limits[input];
        u.clamp(lo, hi)
    }

    /// The output Vs for inputs `u`, and (when `d` is given) the states'
    /// derivatives.
    pub fn eval(&self, s: &[f64], u: [f64; 2], d: Option<&mut [f64]>) -> f64 {
        let mut dd = [0.0; Self::FIXED_STATES + Self::MAX_RAMP_STATES];
        // A washout s T/(1 + s T) on state x: u - x, x' = (u - x)/T; T = 0
        // passes the signal (the second washouts).
        fn washout(x: f64, u: f64, t: f64, dx: &mut f64) -> f64 {
            if t > 0.0 {
                *dx = (u - x) / t;
                u - x
            } else {
                u
            }
        }
        let u1 = self.limited(0, u[0]);
        let a = washout(s[0], u1, self.tw1_s, &mut dd[0]);
        let b = washout(s[1], a, self.tw2_s, &mut dd[1]);
        let s1 = lag(s[2], b, self.t6_s, &mut dd[2]);
        let s2 = if self.modes[1] == 0 {
            0.0
        } else {
            let u2 = self.limited(1, u[1]);
            let a = washout(s[3], u2, self.tw3_s, &mut dd[3]);
            let b = washout(s[4], a, self.tw4_s, &mut dd[4]);
            lag(s[5], self.ks2 * b, self.t7_s, &mut dd[5])
        };
        let mut x = s1 + self.ks3 * s2;
        let mut k = 6;
        if self.ramp_states() > 0 {
            for _ in 0..self.n {
                x = lead_lag(s[k], x, self.t8_s, self.t9_s, &mut dd[k]);
                k += 1;
                for _ in 1..self.m {
                    x = lag(s[k], x, self.t9_s, &mut dd[k]);
                    k += 1;
                }
            }
        }
        let mut y = self.ks1 * (x - s2);
        for (lead, lag_s) in self.lead_lags_s {
            y = if lag_s > 0.0 { lead_lag(s[k], y, lead, lag_s, &mut dd[k]) } else { y };
            k += 1;
        }
        if let Some(d) = d {
            d[..k].copy_from_slice(&dd[..k]);
        }
        y.clamp(self.vstmin_pu, self.vstmax_pu)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// IEEE 421.5-2005's sample PSS2A data: speed and electrical power,
    /// M = 5, N = 1.
    fn sample() -> Pss2a {
        let v = [10.0, 10.0, 0.0, 10.0, 0.0, 10.0, 1.13, 1.0, 0.3, 0.15, 20.0, 0.16, 0.02, 0.16, 0.02, 0.2, -0.066];
        Pss2a::from_constants([1, 3], 5, 1, &v)
    }

    #[test]
    fn starts_at_rest_with_no_output() {
        let p = sample();
        p.validate().unwrap();
        assert_eq!(p.n_states(), 9 + 5);
        let s = p.init([0.0, 0.8]);
        let mut d = vec![1.0; p.n_states()];
        assert_eq!(p.eval(&s, [0.0, 0.8], Some(&mut d)), 0.0);
        assert!(d.iter().all(|x| *x == 0.0), "{d:?}");
    }

    /// Input 1 alone, one washout, no filter, no lead-lags: a step h gives
    /// KS1 h e^{-t/TW1} (the washout's step response).
    #[test]
    fn step_response_follows_the_transfer_function() {
        let v = [2.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 5.0, 0.0, 0.0, 0.0, 0.0, 10.0, -10.0];
        let p = Pss2a::from_constants([1, 0], 0, 0, &v);
        p.validate().unwrap();
        let h = 0.01;
        let mut s = p.init([0.0, 0.0]);
        let (dt, mut t) = (1e-4, 0.0);
        let mut d = vec![0.0; p.n_states()];
        let mut worst = 0.0_f64;
        while t < 4.0 {
            p.eval(&s, [h, 0.0], Some(&mut d));
            let mut mid = s.clone();
            mid.iter_mut().zip(&d).for_each(|(x, dx)| *x += 0.5 * dt * dx);
            p.eval(&mid, [h, 0.0], Some(&mut d));
            s.iter_mut().zip(&d).for_each(|(x, dx)| *x += dt * dx);
            t += dt;
            let want = p.ks1 * h * (-t / p.tw1_s).exp();
            worst = worst.max((p.eval(&s, [h, 0.0], None) - want).abs());
        }
        assert!(worst < 1e-9, "{worst}");
    }

    #[test]
    fn output_is_limited_and_bad_data_named() {
        // Without the ramp-tracking filter's lags a speed step reaches the
        // output at once through the washouts and lead-lags: limited.
        let p = Pss2a { m: 0, ..sample() };
        let s = p.init([0.0, 0.0]);
        assert_eq!(p.eval(&s, [1.0, 0.0], None), 0.2);
        assert_eq!(p.eval(&s, [-1.0, 0.0], None), -0.066);
        let bad = |f: fn(&mut Pss2a)| {
            let mut q = sample();
            f(&mut q);
            q.validate().unwrap_err().field
        };
        assert_eq!(bad(|q| q.tw1_s = 0.0), "TW1");
        assert_eq!(bad(|q| q.tw3_s = 0.0), "TW3");
        assert_eq!(bad(|q| q.modes[0] = 0), "ICS1");
        assert_eq!(bad(|q| q.m = 9), "M, N");
        assert_eq!(bad(|q| q.t9_s = 0.0), "T8");
        assert_eq!(bad(|q| q.lead_lags_s[0].1 = 0.0), "T1");
    }

    #[test]
    fn pss2b_reads_its_third_lead_lag_and_input_limits() {
        let mut v = vec![10.0, 10.0, 0.0, 10.0, 0.0, 10.0, 1.13, 1.0, 0.3, 0.15, 20.0, 0.16, 0.02, 0.16, 0.02];
        v.extend([0.5, 0.05, 0.1, -0.1, 1.25, -1.25, 0.2, -0.066]);
        let p = Pss2a::from_pss2b_constants([1, 3], 5, 1, &v);
        p.validate().unwrap();
        assert_eq!(p.lead_lags_s[2], (0.5, 0.05));
        assert_eq!(p.input_limits, [(-0.1, 0.1), (-1.25, 1.25)]);
        // The input limit clamps a large speed step before the washouts
        // (filter and lead-lags taken out, KS1 = 1, so the output is the
        // washed-out input itself at the step).
        let q = Pss2a { m: 0, ks1: 1.0, lead_lags_s: [(0.0, 0.0); 3], ..p };
        let s = q.init([0.0, 0.0]);
        assert_eq!(q.eval(&s, [1.0, 0.0], None), 0.1);
        assert_eq!(q.eval(&s, [0.05, 0.0], None), 0.05);
        assert_eq!(q.name(), "PSS2B");
    }
}
