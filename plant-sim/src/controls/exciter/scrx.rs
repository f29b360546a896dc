//! SCRX, the PSS/E excitation system model: its data and equations (documented on the type).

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

    pub fn validate(&self) -> Result<(), ControlError> {
        self.sexs.validate()?;
        finite(&[("rc/rfd", self.rc_rfd)])?;
        need(self.rc_rfd >= 0.0, "rc/rfd", || format!("{} must not be negative", self.rc_rfd))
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
