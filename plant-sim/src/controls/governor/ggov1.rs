//! GGOV1, the PSS/E general governor-turbine model (GE): its data and
//! equations (documented on the type).

use crate::controls::params::{Param, Rule, check, join, names, p};
use crate::controls::*;

/// PSS/E GGOV1 (IEEE PES-TR1 2013's GGOV1, in OpenIPSL's block structure,
/// which OpenIPSL verified against PSS/E), machine base (or the turbine
/// rating TRATE when it is given):
///
/// - the droop signal by RSELECT: 1 the electrical power through
///   1/(1 + s TPELEC) (Pmeas), -1 the governor's output (requested
///   stroke), -2 the valve stroke, 0 none (isochronous);
/// - the speed error Pref + Psup - dw - R signal, through a deadband of
///   half-width DB and limited to MINERR..MAXERR, into the PID
///   KPGOV + KIGOV/s + KDGOV s/(1 + s TDGOV): FSRN; Psup is the
///   supervisory load controller KIMW/s (Pmwset - Pmeas), within +-1.1 R;
/// - the load (temperature) limiter: the exhaust temperature TEXM, the fuel
///   flow through (1 + s TSA)/(1 + s TSB) and 1/(1 + s TFLOAD), against
///   LDREF/KTURB + WFNL, through KPLOAD + KILOAD/s, at most 1: FSRT;
/// - the acceleration limiter: FSRA = FSR + KA DELT (ASET - a), a the
///   speed's rate through s/(1 + s TA), so that while it is the lowest the
///   fuel demand falls at KA (ASET - a) per second (PSS/E applies it once a
///   step of length DELT; here FSR is a state that tracks the selected
///   demand with time constant DELT = 0.01 s);
/// - FSR = min(FSRN, FSRT, FSRA) within VMIN..VMAX; the actuator
///   1/(1 + s TACT) with its rate within RCLOSE..ROPEN and its stroke within
///   VMIN..VMAX; the fuel flow is the stroke, times the speed when FLAG = 1;
/// - Pm = KTURB (flow - WFNL) through (1 + s TC)/(1 + s TB), minus DM dw.
///
/// The integrators of the two controllers that feed the low-value gate
/// stop while their output is above the gate's (they are not in control):
/// PSS/E's low-value-select anti-windup, and what keeps a flat start flat.
/// Not modelled, refused by name: the engine's transport delay TENG > 0
/// and DM < 0 (maximum power varying with speed). RUP and RDOWN, the load
/// limit's rates, act only when LDREF changes, which it does not here:
/// read and not used.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Ggov1 {
    /// RSELECT: 1, 0, -1 or -2.
    pub rselect: i8,
    /// FLAG = 1: fuel flow proportional to speed.
    pub flow_times_speed: bool,
    /// The 33 constants in [`Ggov1::PARAMS`] order.
    pub c: [f64; 33],
    /// MBASE / TRATE (1 when TRATE = 0): the turbine's power base to the machine's.
    pub trate_to_mbase: f64,
}

/// Indices of the constants.
mod k {
    pub const R: usize = 0;
    pub const TPELEC: usize = 1;
    pub const MAXERR: usize = 2;
    pub const MINERR: usize = 3;
    pub const KPGOV: usize = 4;
    pub const KIGOV: usize = 5;
    pub const KDGOV: usize = 6;
    pub const TDGOV: usize = 7;
    pub const VMAX: usize = 8;
    pub const VMIN: usize = 9;
    pub const TACT: usize = 10;
    pub const KTURB: usize = 11;
    pub const WFNL: usize = 12;
    pub const TB: usize = 13;
    pub const TC: usize = 14;
    pub const TENG: usize = 15;
    pub const TFLOAD: usize = 16;
    pub const KPLOAD: usize = 17;
    pub const KILOAD: usize = 18;
    pub const LDREF: usize = 19;
    pub const DM: usize = 20;
    pub const ROPEN: usize = 21;
    pub const RCLOSE: usize = 22;
    pub const KIMW: usize = 23;
    pub const ASET: usize = 24;
    pub const KA: usize = 25;
    pub const TA: usize = 26;
    pub const TRATE: usize = 27;
    pub const DB: usize = 28;
    pub const TSA: usize = 29;
    pub const TSB: usize = 30;
}

/// The state slots.
mod st {
    pub const PMEAS: usize = 0;
    pub const PID_I: usize = 1;
    pub const PID_D: usize = 2;
    pub const SUP: usize = 3;
    pub const STROKE: usize = 4;
    pub const TURB: usize = 5;
    pub const TEMP_LL: usize = 6;
    pub const TEXM: usize = 7;
    pub const LOAD_I: usize = 8;
    pub const ACCEL: usize = 9;
    pub const FSR: usize = 10;
    /// The supervisory controller's set point Pmwset: the initial
    /// electrical power, held (a constant kept with the states).
    pub const PMWSET: usize = 11;
}

/// The acceleration limiter's step (PSS/E's DELT), s.
const DELT_S: f64 = 0.01;

impl Ggov1 {
    pub const STATES: usize = 12;
    pub const ICONS: [&'static str; 2] = ["RSELECT", "FLAG"];
    pub const PARAMS: [Param; 33] = [
        p("R", "pu", Rule::NonNegative, "permanent droop"),
        p("TPELEC", "s", Rule::Bypass("the electrical power transducer"), "electrical power transducer time constant"),
        p("MAXERR", "pu", Rule::Any, "speed error maximum"),
        p("MINERR", "pu", Rule::Any, "speed error minimum"),
        p("KPGOV", "pu", Rule::Any, "governor proportional gain"),
        p("KIGOV", "pu/s", Rule::NonNegative, "governor integral gain"),
        p("KDGOV", "pu s", Rule::Any, "governor derivative gain"),
        p("TDGOV", "s", Rule::NonNegative, "governor derivative time constant (> 0 with KDGOV)"),
        p("VMAX", "pu", Rule::Any, "valve maximum"),
        p("VMIN", "pu", Rule::Any, "valve minimum"),
        p("TACT", "s", Rule::Positive, "actuator time constant"),
        p("KTURB", "pu", Rule::Positive, "turbine gain"),
        p("WFNL", "pu", Rule::NonNegative, "no-load fuel flow"),
        p("TB", "s", Rule::Bypass("the turbine lead-lag (with TC = 0)"), "turbine lag time constant"),
        p("TC", "s", Rule::NonNegative, "turbine lead time constant"),
        p("TENG", "s", Rule::NonNegative, "engine transport delay (0: none; > 0 refused)"),
        p("TFLOAD", "s", Rule::Bypass("the load limiter lag"), "load limiter time constant"),
        p("KPLOAD", "pu", Rule::Any, "load limiter proportional gain"),
        p("KILOAD", "pu/s", Rule::NonNegative, "load limiter integral gain"),
        p("LDREF", "pu", Rule::Any, "load limiter reference"),
        p("DM", "pu", Rule::NonNegative, "speed damping (< 0 refused)"),
        p("ROPEN", "pu/s", Rule::Positive, "valve opening rate maximum"),
        p("RCLOSE", "pu/s", Rule::Any, "valve closing rate minimum (< 0)"),
        p("KIMW", "pu/s", Rule::NonNegative, "supervisory load controller gain (0: none)"),
        p("ASET", "pu/s", Rule::Any, "acceleration limiter set point"),
        p("KA", "pu", Rule::NonNegative, "acceleration limiter gain (0: none)"),
        p("TA", "s", Rule::Positive, "acceleration limiter time constant"),
        p("TRATE", "MW", Rule::NonNegative, "turbine rating (0: MBASE)"),
        p("DB", "pu", Rule::NonNegative, "speed governor deadband"),
        p("TSA", "s", Rule::NonNegative, "temperature detection lead time constant"),
        p("TSB", "s", Rule::Bypass("the temperature detection lead-lag (with TSA = 0)"), "temperature detection lag"),
        p("RUP", "pu/s", Rule::Any, "load limit rate maximum (read, not used)"),
        p("RDOWN", "pu/s", Rule::Any, "load limit rate minimum (read, not used)"),
    ];
    pub const FIELDS: [&'static str; 33] = names(&Self::PARAMS);
    pub const RECORD: [&'static str; 35] = join(&Self::ICONS, &Self::FIELDS);

    /// From the record's codes (checked by the reader), its constants and
    /// the machine's MBASE (for TRATE).
    pub fn from_constants(rselect: i8, flag: bool, v: &[f64], mbase_mw: f64) -> Ggov1 {
        let mut c = [0.0; 33];
        c.copy_from_slice(&v[..33]);
        let trate = c[k::TRATE];
        Ggov1 { rselect, flow_times_speed: flag, c, trate_to_mbase: if trate > 0.0 { trate / mbase_mw } else { 1.0 } }
    }

    pub fn validate(&self) -> Result<(), ControlError> {
        let c = &self.c;
        need(matches!(self.rselect, -2..=1), "RSELECT", || format!("{} must be 1, 0, -1 or -2", self.rselect))?;
        check(&Self::PARAMS, c)?;
        need(c[k::TENG] == 0.0, "TENG", || {
            format!("{} s: the engine's transport delay is not modelled (use 0)", c[k::TENG])
        })?;
        need(c[k::MAXERR] > c[k::MINERR], "MAXERR", || {
            format!("MAXERR {} must exceed MINERR {}", c[k::MAXERR], c[k::MINERR])
        })?;
        need(c[k::VMAX] > c[k::VMIN], "VMAX", || format!("VMAX {} must exceed VMIN {}", c[k::VMAX], c[k::VMIN]))?;
        need(c[k::RCLOSE] < 0.0, "RCLOSE", || format!("{} pu/s must be negative (the closing rate)", c[k::RCLOSE]))?;
        need(c[k::TDGOV] > 0.0 || c[k::KDGOV] == 0.0, "TDGOV", || "0 s with KDGOV != 0: a pure derivative".into())?;
        need(c[k::TB] > 0.0 || c[k::TC] == 0.0, "TC", || {
            "TC > 0 needs TB > 0 (the lead-lag would be improper)".into()
        })?;
        need(c[k::TSB] > 0.0 || c[k::TSA] == 0.0, "TSA", || {
            "TSA > 0 needs TSB > 0 (the lead-lag would be improper)".into()
        })?;
        need(c[k::KIGOV] > 0.0 || c[k::KPGOV] != 0.0, "KPGOV, KIGOV", || "the governor needs a gain".into())?;
        need(c[k::KA] == 0.0 || c[k::ASET] > 0.0, "ASET", || {
            format!("{} pu/s with KA > 0: the acceleration limiter would be in control at rest", c[k::ASET])
        })?;
        Ok(())
    }

    fn signal(&self, pmeas: f64, gov_out: f64, stroke: f64) -> f64 {
        match self.rselect {
            1 => pmeas,
            -1 => gov_out,
            -2 => stroke,
            _ => 0.0,
        }
    }

    fn stroke(&self, s: &[f64]) -> f64 {
        s[st::STROKE].clamp(self.c[k::VMIN], self.c[k::VMAX])
    }

    fn flow(&self, stroke: f64, dw: f64) -> f64 {
        if self.flow_times_speed { stroke * (1.0 + dw) } else { stroke }
    }

    /// The temperature detection's lead-lag output and TEXM.
    fn texm(&self, s: &[f64], dw: f64) -> (f64, f64) {
        let c = &self.c;
        let flow = self.flow(self.stroke(s), dw);
        let t1 = if c[k::TSB] > 0.0 { s[st::TEMP_LL] + c[k::TSA] / c[k::TSB] * (flow - s[st::TEMP_LL]) } else { flow };
        (t1, if c[k::TFLOAD] > 0.0 { s[st::TEXM] } else { t1 })
    }

    /// The three demands (FSRN, FSRT, FSRA), the gate's output FSR (within
    /// VMIN..VMAX), the speed error after its deadband and limits, and the
    /// temperature error; `pe_t` the electrical power on the turbine's base.
    fn demands(&self, s: &[f64], pref: f64, dw: f64, pe_t: f64) -> ([f64; 3], f64, f64, f64) {
        let c = &self.c;
        let pmeas = if c[k::TPELEC] > 0.0 { s[st::PMEAS] } else { pe_t };
        // The signal uses the previous gate output (the FSR state): the
        // droop on the requested stroke would otherwise close a loop at an instant.
        let fsr_prev = s[st::FSR].clamp(c[k::VMIN], c[k::VMAX]);
        let sig = self.signal(pmeas, fsr_prev, self.stroke(s));
        let raw = pref + s[st::SUP] - dw - c[k::R] * sig;
        let db = c[k::DB];
        let after_db = if raw > db {
            raw - db
        } else if raw < -db {
            raw + db
        } else {
            0.0
        };
        let err = after_db.clamp(c[k::MINERR], c[k::MAXERR]);
        let deriv = if c[k::KDGOV] != 0.0 { c[k::KDGOV] / c[k::TDGOV] * (err - s[st::PID_D]) } else { 0.0 };
        let fsrn = c[k::KPGOV] * err + s[st::PID_I] + deriv;
        let tlim = c[k::LDREF] / c[k::KTURB] + c[k::WFNL];
        let terr = tlim - self.texm(s, dw).1;
        let fsrt = (c[k::KPLOAD] * terr + s[st::LOAD_I]).min(1.0);
        let accel = (dw - s[st::ACCEL]) / c[k::TA];
        let fsra = s[st::FSR] + c[k::KA] * DELT_S * (c[k::ASET] - accel);
        let fsr = fsrn.min(fsrt).min(if c[k::KA] > 0.0 { fsra } else { f64::INFINITY });
        ([fsrn, fsrt, fsra], fsr.clamp(c[k::VMIN], c[k::VMAX]), err, terr)
    }

    /// States and Pref at mechanical power `pm0` (machine base) and
    /// electrical power `pe0` (= pm0 at the initial point).
    pub fn init(&self, pm0_pu_m: f64) -> Result<([f64; 12], f64), ControlError> {
        let c = &self.c;
        let pm0_t = pm0_pu_m / self.trate_to_mbase;
        let fsr0 = pm0_t / c[k::KTURB] + c[k::WFNL];
        initial_within(fsr0, (c[k::VMIN], c[k::VMAX]), "VMAX/VMIN", "fuel demand FSR", "VMIN..VMAX")?;
        let flow0 = self.flow(fsr0, 0.0);
        let mut s = [0.0; Ggov1::STATES];
        s[st::PMEAS] = pm0_t;
        s[st::PID_I] = fsr0;
        s[st::STROKE] = fsr0;
        s[st::TURB] = pm0_t;
        s[st::TEMP_LL] = flow0;
        s[st::TEXM] = flow0;
        s[st::FSR] = fsr0;
        s[st::PMWSET] = pm0_t;
        // The load limiter rests at its own demand; it must not be the lowest.
        let tlim = c[k::LDREF] / c[k::KTURB] + c[k::WFNL];
        s[st::LOAD_I] = flow0;
        let fsrt0 = (c[k::KPLOAD] * (tlim - flow0) + flow0).min(1.0);
        need(fsrt0 >= fsr0 - 1e-9, "LDREF", || {
            format!(
                "the load limiter's initial demand {fsrt0:.4} pu is below the fuel demand {fsr0:.4} pu: the unit would start at its load limit (raise LDREF)"
            )
        })?;
        let sig0 = match self.rselect {
            1 => pm0_t,
            -1 | -2 => fsr0,
            _ => 0.0,
        };
        Ok((s, c[k::R] * sig0))
    }

    /// Mechanical power, machine base.
    pub fn pm(&self, s: &[f64], dw: f64) -> f64 {
        let c = &self.c;
        let flow = self.flow(self.stroke(s), dw);
        let u = c[k::KTURB] * (flow - c[k::WFNL]);
        let y = if c[k::TB] > 0.0 { s[st::TURB] + c[k::TC] / c[k::TB] * (u - s[st::TURB]) } else { u };
        (y - c[k::DM] * dw) * self.trate_to_mbase
    }

    /// `pe_pu_m`: the machine's electrical power, machine base.
    pub fn derivatives(&self, s: &[f64], pref: f64, dw: f64, pe_pu_m: f64, d: &mut [f64]) {
        let c = &self.c;
        let pe_t = pe_pu_m / self.trate_to_mbase;
        let ([fsrn, fsrt, _], fsr, err, terr) = self.demands(s, pref, dw, pe_t);
        d[st::PMEAS] = if c[k::TPELEC] > 0.0 { (pe_t - s[st::PMEAS]) / c[k::TPELEC] } else { 0.0 };
        // A controller not in control (its demand above the gate's) stops integrating upward.
        let di = c[k::KIGOV] * err;
        d[st::PID_I] = if fsrn > fsr + 1e-12 && di > 0.0 { 0.0 } else { di };
        d[st::PID_D] = if c[k::KDGOV] != 0.0 { (err - s[st::PID_D]) / c[k::TDGOV] } else { 0.0 };
        let pmeas = if c[k::TPELEC] > 0.0 { s[st::PMEAS] } else { pe_t };
        let lim = 1.1 * c[k::R];
        d[st::SUP] = non_windup(s[st::SUP], c[k::KIMW] * (s[st::PMWSET] - pmeas), -lim, lim);
        let rate = ((fsr - self.stroke(s)) / c[k::TACT]).clamp(c[k::RCLOSE], c[k::ROPEN]);
        d[st::STROKE] = non_windup(s[st::STROKE], rate, c[k::VMIN], c[k::VMAX]);
        let flow = self.flow(self.stroke(s), dw);
        let u = c[k::KTURB] * (flow - c[k::WFNL]);
        d[st::TURB] = if c[k::TB] > 0.0 { (u - s[st::TURB]) / c[k::TB] } else { 0.0 };
        d[st::TEMP_LL] = if c[k::TSB] > 0.0 { (flow - s[st::TEMP_LL]) / c[k::TSB] } else { 0.0 };
        let (t1, _) = self.texm(s, dw);
        d[st::TEXM] = if c[k::TFLOAD] > 0.0 { (t1 - s[st::TEXM]) / c[k::TFLOAD] } else { 0.0 };
        let dl = c[k::KILOAD] * terr;
        d[st::LOAD_I] = if fsrt > fsr + 1e-12 && dl > 0.0 { 0.0 } else { dl };
        d[st::ACCEL] = (dw - s[st::ACCEL]) / c[k::TA];
        d[st::FSR] = (fsr - s[st::FSR]) / DELT_S;
        d[st::PMWSET] = 0.0;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// PSS/E's sample GGOV1 data (as OpenIPSL's defaults give them): R
    /// 0.04, TPELEC 1, MAXERR 0.05, MINERR -0.05, KPGOV 10, KIGOV 2, KDGOV
    /// 0, TDGOV 1, VMAX 1, VMIN 0.15, TACT 0.5, KTURB 1.5, WFNL 0.2, TB 0.1,
    /// TC 0, TENG 0, TFLOAD 3, KPLOAD 2, KILOAD 0.67, LDREF 1, DM 0, ROPEN
    /// 0.1, RCLOSE -0.1, KIMW 0, ASET 0.1, KA 10, TA 0.1, TRATE 0, DB 0, TSA
    /// 4, TSB 5, RUP 99, RDOWN -99.
    const SAMPLE: [f64; 33] = [
        0.04, 1.0, 0.05, -0.05, 10.0, 2.0, 0.0, 1.0, 1.0, 0.15, 0.5, 1.5, 0.2, 0.1, 0.0, 0.0, 3.0, 2.0, 0.67, 1.0, 0.0,
        0.1, -0.1, 0.0, 0.1, 10.0, 0.1, 0.0, 0.0, 4.0, 5.0, 99.0, -99.0,
    ];

    fn sample(rselect: i8, flag: bool) -> Ggov1 {
        Ggov1::from_constants(rselect, flag, &SAMPLE, 100.0)
    }

    #[test]
    fn starts_at_rest_for_every_droop_signal() {
        for rselect in [1, 0, -1, -2] {
            for flag in [false, true] {
                let g = sample(rselect, flag);
                g.validate().unwrap();
                let (s, pref) = g.init(0.6).unwrap();
                let mut d = [1.0; Ggov1::STATES];
                g.derivatives(&s, pref, 0.0, 0.6, &mut d);
                assert!(d.iter().all(|x| x.abs() < 1e-12), "RSELECT {rselect}, FLAG {flag}: {d:?}");
                assert!((g.pm(&s, 0.0) - 0.6).abs() < 1e-12);
            }
        }
    }

    /// Isochronous (RSELECT 0), no limiter acting (fast, unlimited valve;
    /// KA = 0; a high load limit), TB = TC = 0: a speed drop h gives the PI
    /// ramp KPGOV h + KIGOV h t through the actuator lag TACT, so
    /// Pm(t) = Pm0 + KTURB [A (1 - e^(-t/T)) + B (t - T (1 - e^(-t/T)))],
    /// A = KPGOV h, B = KIGOV h, T = TACT.
    #[test]
    fn step_response_follows_the_transfer_function() {
        let mut c = SAMPLE;
        c[k::ROPEN] = 100.0;
        c[k::RCLOSE] = -100.0;
        c[k::KA] = 0.0;
        c[k::TB] = 0.0;
        c[k::LDREF] = 5.0;
        let g = Ggov1::from_constants(0, false, &c, 100.0);
        g.validate().unwrap();
        let (mut s, pref) = g.init(0.6).unwrap();
        let h = 0.001;
        let (dt, mut t) = (1e-4, 0.0);
        let mut d = [0.0; Ggov1::STATES];
        let mut worst = 0.0_f64;
        while t < 3.0 {
            // Midpoint steps at the held speed drop.
            g.derivatives(&s, pref, -h, 0.6, &mut d);
            let mut mid = s;
            mid.iter_mut().zip(&d).for_each(|(x, dx)| *x += 0.5 * dt * dx);
            g.derivatives(&mid, pref, -h, 0.6, &mut d);
            s.iter_mut().zip(&d).for_each(|(x, dx)| *x += dt * dx);
            t += dt;
            let (a, b, tt) = (c[k::KPGOV] * h, c[k::KIGOV] * h, c[k::TACT]);
            let e = 1.0 - (-t / tt).exp();
            let want = 0.6 + c[k::KTURB] * (a * e + b * (t - tt * e));
            worst = worst.max((g.pm(&s, -h) - want).abs());
        }
        assert!(worst < 1e-7, "{worst}");
    }

    #[test]
    fn limits_act_and_bad_data_is_named() {
        // The valve opens at most at ROPEN: a large speed drop.
        let g = sample(1, false);
        let (s, pref) = g.init(0.6).unwrap();
        let mut d = [0.0; Ggov1::STATES];
        g.derivatives(&s, pref, -0.05, 0.6, &mut d);
        assert_eq!(d[st::STROKE], 0.1, "the opening rate is ROPEN");
        // The acceleration limiter takes over when the speed rises fast:
        // with a = (dw - x)/TA above ASET its demand falls below FSRN's.
        let mut s2 = s;
        s2[st::ACCEL] = -0.1; // a = (0 + 0.1)/0.1 = 1 pu/s > ASET
        let ([fsrn, _, fsra], fsr, _, _) = g.demands(&s2, pref, 0.0, 0.6);
        assert!(fsra < fsrn && fsr == fsra, "{fsra} {fsrn} {fsr}");
        // A load reference below the operating point is refused at the start.
        let mut c = SAMPLE;
        c[k::LDREF] = 0.3;
        assert_eq!(Ggov1::from_constants(1, false, &c, 100.0).init(0.6).unwrap_err().field, "LDREF");
        let bad = |i: usize, x: f64| {
            let mut c = SAMPLE;
            c[i] = x;
            Ggov1::from_constants(1, false, &c, 100.0).validate().unwrap_err().field
        };
        assert_eq!(bad(k::TENG, 0.1), "TENG");
        assert_eq!(bad(k::DM, -0.1), "DM");
        assert_eq!(bad(k::TACT, 0.0), "TACT");
        assert_eq!(bad(k::RCLOSE, 0.1), "RCLOSE");
        assert_eq!(Ggov1 { rselect: 2, ..sample(1, false) }.validate().unwrap_err().field, "RSELECT");
        // TRATE: the turbine's power on its own base, Pm on the machine's.
        let mut c = SAMPLE;
        c[k::TRATE] = 50.0;
        let g = Ggov1::from_constants(1, false, &c, 100.0);
        let (s, _) = g.init(0.3).unwrap();
        assert!((g.pm(&s, 0.0) - 0.3).abs() < 1e-12 && (s[st::PMEAS] - 0.6).abs() < 1e-12);
    }
}
