//! ST2CUT, the PSS/E power-system stabilizer model: its data and equations (documented on the type).

use crate::controls::params::{Param, Rule, check, join, names, p};
use crate::controls::*;

/// PSS/E ST2CUT, dual-input stabilizer: two inputs by MODE (0 none, 1 speed
/// deviation, 2 bus frequency deviation, 3 electrical power on MBASE, 4
/// accelerating power on MBASE, 5 terminal voltage, 6 its derivative), transducers K1/(1 + s T1) and K2/(1 + s T2),
/// summed into a washout s T3/(1 + s T4), lead-lags (1 + s T5)/(1 + s T6),
/// (1 + s T7)/(1 + s T8), (1 + s T9)/(1 + s T10), output limited to
/// LSMIN..LSMAX and cut to 0 when Vt leaves VCL..VCU (a bound of 0 is not
/// used).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct St2cut {
    pub modes: [u8; 2],
    pub k: [f64; 2],
    /// T1..T10.
    pub t_s: [f64; 10],
    pub lsmax: f64,
    pub lsmin: f64,
    pub vcu: f64,
    pub vcl: f64,
}

impl St2cut {
    pub const STATES: usize = 6;
    /// The codes ahead of the constants (MODE, MODE2 0..6; BUSR, BUSR2 0 or
    /// the machine's bus: checked by the reader).
    pub const ICONS: [&'static str; 4] = ["MODE", "BUSR", "MODE2", "BUSR2"];
    pub const PARAMS: [Param; 16] = [
        p("K1", "pu", Rule::Any, "input 1 gain"),
        p("K2", "pu", Rule::Any, "input 2 gain"),
        p("T1", "s", Rule::Bypass("input 1's transducer lag"), "input 1 transducer time constant"),
        p("T2", "s", Rule::Bypass("input 2's transducer lag"), "input 2 transducer time constant"),
        p("T3", "s", Rule::NonNegative, "washout numerator"),
        p("T4", "s", Rule::Positive, "washout denominator"),
        p("T5", "s", Rule::NonNegative, "first lead-lag lead"),
        p("T6", "s", Rule::Bypass("the first lead-lag (with T5 = 0)"), "first lead-lag lag"),
        p("T7", "s", Rule::NonNegative, "second lead-lag lead"),
        p("T8", "s", Rule::Bypass("the second lead-lag (with T7 = 0)"), "second lead-lag lag"),
        p("T9", "s", Rule::NonNegative, "third lead-lag lead"),
        p("T10", "s", Rule::Bypass("the third lead-lag (with T9 = 0)"), "third lead-lag lag"),
        p("LSMAX", "pu", Rule::Any, "output maximum"),
        p("LSMIN", "pu", Rule::Any, "output minimum"),
        p("VCU", "pu", Rule::Any, "terminal voltage above which the output is cut (0: not used)"),
        p("VCL", "pu", Rule::Any, "terminal voltage below which the output is cut (0: not used)"),
    ];
    pub const FIELDS: [&'static str; 16] = names(&Self::PARAMS);
    /// The record's fields after BUS 'ST2CUT' ID.
    pub const RECORD: [&'static str; 20] = join(&Self::ICONS, &Self::FIELDS);

    /// From the two input codes (checked by the reader) and the constants
    /// in [`St2cut::PARAMS`] order.
    pub fn from_constants(modes: [u8; 2], v: &[f64]) -> St2cut {
        let mut t_s = [0.0; 10];
        t_s.copy_from_slice(&v[2..12]);
        St2cut { modes, k: [v[0], v[1]], t_s, lsmax: v[12], lsmin: v[13], vcu: v[14], vcl: v[15] }
    }

    pub fn constants(&self) -> [f64; 16] {
        let mut v = [0.0; 16];
        v[..2].copy_from_slice(&self.k);
        v[2..12].copy_from_slice(&self.t_s);
        v[12..].copy_from_slice(&[self.lsmax, self.lsmin, self.vcu, self.vcl]);
        v
    }

    pub fn validate(&self) -> Result<(), ControlError> {
        let p = self;
        for (field, mode) in [("MODE", p.modes[0]), ("MODE2", p.modes[1])] {
            need(mode <= 6, field, || format!("{mode} is not an ST2CUT input (0 to 6)"))?;
        }
        check(&Self::PARAMS, &p.constants())?;
        const T: [&str; 10] = ["T1", "T2", "T3", "T4", "T5", "T6", "T7", "T8", "T9", "T10"];
        for (n, d) in [(4, 5), (6, 7), (8, 9)] {
            need(p.t_s[d] > 0.0 || p.t_s[n] == 0.0, T[n], || {
                format!("{} > 0 needs {} > 0 (the lead-lag would be improper)", T[n], T[d])
            })?;
        }
        need(p.lsmax > p.lsmin, "LSMAX", || format!("LSMAX {} must exceed LSMIN {}", p.lsmax, p.lsmin))?;
        Ok(())
    }

    /// States at steady state for inputs `u0` (the washout's output and so
    /// every later stage's is 0).
    pub fn init(&self, u0: [f64; 2]) -> [f64; 6] {
        let (y1, y2) = (self.k[0] * u0[0], self.k[1] * u0[1]);
        [y1, y2, y1 + y2, 0.0, 0.0, 0.0]
    }

    /// The output Vs for inputs `u` and terminal voltage `vt`, and (when
    /// `d` is given) the states' derivatives.
    pub fn eval(&self, s: &[f64], u: [f64; 2], vt: f64, d: Option<&mut [f64]>) -> f64 {
        let t = &self.t_s;
        let mut dd = [0.0; 6];
        let mut transducer = |i: usize| {
            let v = self.k[i] * u[i];
            if t[i] > 0.0 {
                dd[i] = (v - s[i]) / t[i];
                s[i]
            } else {
                v
            }
        };
        let sum = transducer(0) + transducer(1);
        dd[2] = (sum - s[2]) / t[3];
        let w = t[2] * dd[2];
        let y = lead_lag(s[3], w, t[4], t[5], &mut dd[3]);
        let y = lead_lag(s[4], y, t[6], t[7], &mut dd[4]);
        let y = lead_lag(s[5], y, t[8], t[9], &mut dd[5]);
        if let Some(d) = d {
            d[..6].copy_from_slice(&dd);
        }
        stabilizer_output(y, vt, (self.lsmin, self.lsmax), (self.vcl, self.vcu))
    }
}
