//! ST2CUT, the PSS/E power-system stabilizer model: its data and equations (documented on the type).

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

    pub fn validate(&self) -> Result<(), ControlError> {
        let p = self;
        for (field, mode) in [("MODE", p.modes[0]), ("MODE2", p.modes[1])] {
            need(mode <= 6, field, || format!("{mode} is not an ST2CUT input (0 to 6)"))?;
        }
        finite(&[("K1", p.k[0]), ("K2", p.k[1])])?;
        const T: [&str; 10] = ["T1", "T2", "T3", "T4", "T5", "T6", "T7", "T8", "T9", "T10"];
        for (i, &v) in p.t_s.iter().enumerate() {
            finite(&[(T[i], v)])?;
            need(v >= 0.0, T[i], || format!("{v} s must not be negative"))?;
        }
        need(p.t_s[3] > 0.0, "T4", || format!("{} s must be positive (the washout s T3/(1 + s T4))", p.t_s[3]))?;
        for (n, d) in [(4, 5), (6, 7), (8, 9)] {
            need(p.t_s[d] > 0.0 || p.t_s[n] == 0.0, T[n], || {
                format!("{} > 0 needs {} > 0 (the lead-lag would be improper)", T[n], T[d])
            })?;
        }
        finite(&[("LSMAX", p.lsmax), ("LSMIN", p.lsmin), ("VCU", p.vcu), ("VCL", p.vcl)])?;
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
