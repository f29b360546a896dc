//! IEEEST, the PSS/E power-system stabilizer model: its data and equations (documented on the type).

use crate::controls::params::{Param, Rule, check, join, names, p};
use crate::controls::*;

/// PSS/E IEEEST stabilizer: input by MODE (1 speed deviation, 2 bus
/// frequency deviation, 3 electrical power on MBASE, 4 accelerating power
/// Pm - Pe on MBASE, 5 terminal voltage, 6 its derivative; 2 and 6 through
/// [`filtered_input`]), filter (1 + A5 s + A6 s^2)/((1 + A1 s + A2 s^2)(1 + A3 s + A4 s^2)),
/// lead-lags (1 + s T1)/(1 + s T2), (1 + s T3)/(1 + s T4), KS s T5/(1 + s T6)
/// (1/(1 + s T6) when T5 = 0), output limited to LSMIN..LSMAX and cut to 0
/// when Vt leaves VCL..VCU (a bound of 0 is not used).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Ieeest {
    pub mode: u8,
    pub a: [f64; 6],
    pub t_s: [f64; 6],
    pub ks: f64,
    pub lsmax: f64,
    pub lsmin: f64,
    pub vcu: f64,
    pub vcl: f64,
}

impl Ieeest {
    pub const STATES: usize = 7;
    /// The codes ahead of the constants (MODE 1..6; BUSR 0 or the machine's bus: checked by the reader).
    pub const ICONS: [&'static str; 2] = ["MODE", "BUSR"];
    pub const PARAMS: [Param; 17] = [
        p("A1", "s", Rule::NonNegative, "filter denominator, first factor, s coefficient"),
        p("A2", "s^2", Rule::NonNegative, "filter denominator, first factor, s^2 coefficient"),
        p("A3", "s", Rule::NonNegative, "filter denominator, second factor, s coefficient"),
        p("A4", "s^2", Rule::NonNegative, "filter denominator, second factor, s^2 coefficient"),
        p("A5", "s", Rule::NonNegative, "filter numerator, s coefficient"),
        p("A6", "s^2", Rule::NonNegative, "filter numerator, s^2 coefficient"),
        p("T1", "s", Rule::NonNegative, "first lead-lag lead"),
        p("T2", "s", Rule::Bypass("the first lead-lag (with T1 = 0)"), "first lead-lag lag"),
        p("T3", "s", Rule::NonNegative, "second lead-lag lead"),
        p("T4", "s", Rule::Bypass("the second lead-lag (with T3 = 0)"), "second lead-lag lag"),
        p("T5", "s", Rule::NonNegative, "washout numerator (0: a lag 1/(1 + s T6) instead)"),
        p("T6", "s", Rule::Bypass("the washout (with T5 = 0)"), "washout denominator"),
        p("KS", "pu", Rule::Any, "stabilizer gain"),
        p("LSMAX", "pu", Rule::Any, "output maximum"),
        p("LSMIN", "pu", Rule::Any, "output minimum"),
        p("VCU", "pu", Rule::Any, "terminal voltage above which the output is cut (0: not used)"),
        p("VCL", "pu", Rule::Any, "terminal voltage below which the output is cut (0: not used)"),
    ];
    pub const FIELDS: [&'static str; 17] = names(&Self::PARAMS);
    /// The record's fields after BUS 'IEEEST' ID.
    pub const RECORD: [&'static str; 19] = join(&Self::ICONS, &Self::FIELDS);

    /// From the MODE code (checked by the reader) and the constants in
    /// [`Ieeest::PARAMS`] order.
    pub fn from_constants(mode: u8, v: &[f64]) -> Ieeest {
        let mut a = [0.0; 6];
        a.copy_from_slice(&v[..6]);
        let mut t_s = [0.0; 6];
        t_s.copy_from_slice(&v[6..12]);
        Ieeest { mode, a, t_s, ks: v[12], lsmax: v[13], lsmin: v[14], vcu: v[15], vcl: v[16] }
    }

    pub fn constants(&self) -> [f64; 17] {
        let mut v = [0.0; 17];
        v[..6].copy_from_slice(&self.a);
        v[6..12].copy_from_slice(&self.t_s);
        v[12..].copy_from_slice(&[self.ks, self.lsmax, self.lsmin, self.vcu, self.vcl]);
        v
    }

    pub fn validate(&self) -> Result<(), ControlError> {
        let p = self;
        need((1..=6).contains(&p.mode), "MODE", || format!("{} is not an IEEEST input (1 to 6)", p.mode))?;
        check(&Self::PARAMS, &p.constants())?;
        let [a1, a2, a3, a4, a5, a6] = p.a;
        let [t1, t2, t3, t4, t5, t6] = p.t_s;
        need(a2 > 0.0 || a1 >= 0.0, "A1", String::new)?;
        need(a4 > 0.0 || a6 == 0.0, "A6", || "A6 > 0 needs A4 > 0 (the filter would be improper)".into())?;
        need(a3 > 0.0 || a4 > 0.0 || a5 == 0.0, "A5", || {
            "A5 > 0 needs A3 or A4 > 0 (the filter would be improper)".into()
        })?;
        need(t2 > 0.0 || t1 == 0.0, "T1", || "T1 > 0 needs T2 > 0 (the lead-lag would be improper)".into())?;
        need(t4 > 0.0 || t3 == 0.0, "T3", || "T3 > 0 needs T4 > 0 (the lead-lag would be improper)".into())?;
        need(t6 > 0.0 || t5 == 0.0, "T6", || "T6 must be positive when T5 > 0 (a pure derivative)".into())?;
        need(p.lsmax > p.lsmin, "LSMAX", || format!("LSMAX {} must exceed LSMIN {}", p.lsmax, p.lsmin))?;
        Ok(())
    }

    /// States at steady state for input `u0`.
    pub fn init(&self, u0: f64) -> [f64; 7] {
        [u0, 0.0, u0, 0.0, u0, u0, self.ks * u0]
    }

    /// The output Vs for input `u` and terminal voltage `vt`, and (when
    /// `d` is given) the states' derivatives.
    pub fn eval(&self, s: &[f64], u: f64, vt: f64, d: Option<&mut [f64]>) -> f64 {
        let [a1, a2, a3, a4, a5, a6] = self.a;
        let [t1, t2, t3, t4, t5, t6] = self.t_s;
        let mut dd = [0.0; 7];
        // 1 / (1 + A1 s + A2 s^2)
        let y1 = if a2 > 0.0 {
            dd[0] = s[1];
            dd[1] = (u - a1 * s[1] - s[0]) / a2;
            s[0]
        } else if a1 > 0.0 {
            dd[0] = (u - s[0]) / a1;
            s[0]
        } else {
            u
        };
        // (1 + A5 s + A6 s^2) / (1 + A3 s + A4 s^2)
        let y2 = if a4 > 0.0 {
            let zdd = (y1 - a3 * s[3] - s[2]) / a4;
            dd[2] = s[3];
            dd[3] = zdd;
            s[2] + a5 * s[3] + a6 * zdd
        } else if a3 > 0.0 {
            dd[2] = (y1 - s[2]) / a3;
            s[2] + a5 * dd[2]
        } else {
            y1
        };
        let y3 = lead_lag(s[4], y2, t1, t2, &mut dd[4]);
        let y4 = lead_lag(s[5], y3, t3, t4, &mut dd[5]);
        let v = self.ks * y4;
        let y5 = if t6 > 0.0 {
            dd[6] = (v - s[6]) / t6;
            if t5 > 0.0 { t5 * dd[6] } else { s[6] }
        } else {
            v
        };
        if let Some(d) = d {
            d[..7].copy_from_slice(&dd);
        }
        stabilizer_output(y5, vt, (self.lsmin, self.lsmax), (self.vcl, self.vcu))
    }
}
