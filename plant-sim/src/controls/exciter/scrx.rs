//! SCRX, the PSS/E excitation system model: its data and equations (documented on the type).

use crate::controls::params::{Param, Rule, check, names, p};
use crate::controls::*;

/// PSS/E SCRX, bus- or solid-fed SCR excitation system: SEXS's lead-lag
/// and K/(1 + s TE) stage with EMIN..EMAX, times the terminal voltage when
/// bus fed (CSWITCH = 0; solid fed, CSWITCH = 1, not); when the field
/// current would be negative the bridge blocks it and Efd = -rc/rfd
/// times the field current (Xad Ifd), 0 for rc/rfd = 0.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Scrx {
    pub sexs: Sexs,
    /// CSWITCH = 0: the bridge is fed from the machine's terminals.
    pub bus_fed: bool,
    /// rc/rfd: crowbar over field resistance.
    pub rc_rfd: f64,
}

impl Scrx {
    pub const STATES: usize = Sexs::STATES;
    /// SEXS's constants, then CSWITCH and rc/rfd.
    pub const PARAMS: [Param; 8] = [
        Sexs::PARAMS[0],
        Sexs::PARAMS[1],
        Sexs::PARAMS[2],
        Sexs::PARAMS[3],
        Sexs::PARAMS[4],
        Sexs::PARAMS[5],
        p("CSWITCH", "", Rule::NonNegative, "0: bus fed, 1: solid fed"),
        p("rc/rfd", "", Rule::NonNegative, "crowbar over field resistance (0: none)"),
    ];
    pub const FIELDS: [&'static str; 8] = names(&Self::PARAMS);

    /// From the DYR constants; CSWITCH is checked by the reader (0 or 1).
    pub fn from_constants(v: &[f64]) -> Scrx {
        Scrx { sexs: Sexs::from_constants(&v[..6]), bus_fed: v[6] == 0.0, rc_rfd: v[7] }
    }

    pub fn validate(&self) -> Result<(), ControlError> {
        let mut v = [0.0; 8];
        v[..6].copy_from_slice(&self.sexs.constants());
        v[6] = if self.bus_fed { 0.0 } else { 1.0 };
        v[7] = self.rc_rfd;
        check(&Self::PARAMS, &v)?;
        self.sexs.validate()
    }

    /// States and Vref for Efd0, Vt0 (the field current at the initial
    /// point is Efd0 in Xad Ifd units, so it is positive when Efd0 is).
    pub fn init(&self, efd0: f64, vt0: f64) -> Result<([f64; 2], f64), ControlError> {
        need(efd0 > 0.0, "rc/rfd", || {
            format!(
                "the initial field voltage {efd0:.4} pu is not positive: the bridge cannot start in its negative-current mode"
            )
        })?;
        self.sexs.init(if self.bus_fed { efd0 / vt0 } else { efd0 }, vt0)
    }

    /// Field voltage; `xad_ifd` is the machine's field current (Xad Ifd, pu).
    pub fn efd(&self, s: &[f64], vref: f64, vt: f64, vs: f64, xad_ifd: f64) -> f64 {
        if xad_ifd < 0.0 {
            return -self.rc_rfd * xad_ifd;
        }
        let e = self.sexs.efd(s, vref, vt, vs);
        if self.bus_fed { e * vt } else { e }
    }
}
