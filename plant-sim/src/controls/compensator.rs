//! PSS/E IEEEVC, the IEEE 421.5 load (current) compensator: the exciter
//! regulates VC = |VT + (RC + j XC) IT| instead of the terminal voltage,
//! IT the machine's terminal current on its base. It has no states: the
//! exciter's own transducer (TR) filters VC. RC = XC = 0 is the plain
//! terminal voltage; negative values (droop between units sharing a bus)
//! are allowed, as in PSS/E.

use crate::controls::ControlError;
use crate::controls::params::{Param, Rule, check, names, p};

#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Ieeevc {
    pub rc_pu: f64,
    pub xc_pu: f64,
}

impl Ieeevc {
    /// Its DYR constants.
    pub const PARAMS: [Param; 2] = [
        p("RC", "pu", Rule::Any, "compensating resistance (machine base)"),
        p("XC", "pu", Rule::Any, "compensating reactance (machine base)"),
    ];

    pub const FIELDS: [&'static str; 2] = names(&Self::PARAMS);

    pub fn from_constants(v: &[f64]) -> Ieeevc {
        Ieeevc { rc_pu: v[0], xc_pu: v[1] }
    }

    pub fn constants(&self) -> [f64; 2] {
        [self.rc_pu, self.xc_pu]
    }

    pub fn validate(&self) -> Result<(), ControlError> {
        check(&Self::PARAMS, &self.constants())
    }

    /// VC for terminal voltage `v` and current `i` (phasors in one frame,
    /// the current on the machine's base).
    pub fn compensated(&self, v: (f64, f64), i: (f64, f64)) -> f64 {
        // (RC + j XC) I
        let zi = (self.rc_pu * i.0 - self.xc_pu * i.1, self.rc_pu * i.1 + self.xc_pu * i.0);
        (v.0 + zi.0).hypot(v.1 + zi.1)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn compensates_by_the_impedance_drop() {
        // ANDES's ieee14_ieeevc.dyr: RC = 0, XC = 0.06 at bus 8.
        let c = Ieeevc { rc_pu: 0.0, xc_pu: 0.06 };
        // A unit exporting reactive power, V = 1, I = -j 0.5 (lagging, Q = 0.5):
        // VC = |1 + j 0.06 (-j 0.5)| = 1.03.
        assert!((c.compensated((1.0, 0.0), (0.0, -0.5)) - 1.03).abs() < 1e-15);
        // No current: the terminal voltage itself.
        assert_eq!(c.compensated((0.6, 0.8), (0.0, 0.0)), 1.0);
        assert_eq!(Ieeevc { rc_pu: f64::NAN, xc_pu: 0.0 }.validate().unwrap_err().field, "RC");
    }
}
