//! Network events at integer ticks, and the paper's Table II fault cases.

use crate::case::Case;
use crate::error::{PlantError, Result};

/// Default fault shunt: a near-bolted three-phase fault (0 + j1e-4 pu),
/// the same default as ANDES's `Fault` model.
pub const DEFAULT_FAULT_R_PU: f64 = 0.0;
pub const DEFAULT_FAULT_X_PU: f64 = 1e-4;

#[derive(Debug, Clone, PartialEq)]
pub enum EventKind {
    /// Three-phase fault at a bus: a shunt r + jx to ground.
    BusFault { bus: u32, r_pu: f64, x_pu: f64 },
    /// Remove the fault shunt at a bus.
    ClearFault { bus: u32 },
    /// Open a branch (both ends).
    TripBranch { from: u32, to: u32, ckt: Option<String> },
    /// Close a branch again.
    CloseBranch { from: u32, to: u32, ckt: Option<String> },
    /// The load at a bus becomes `factor` times its power-flow load (as a
    /// constant impedance): 0 trips it, 0.5 sheds half, 1.2 a 20 % step.
    LoadStep { bus: u32, factor: f64 },
    /// Switch a shunt of `mvar` at 1 pu (positive: capacitive) onto a bus;
    /// a negative one takes as much off (or adds a reactor).
    ShuntStep { bus: u32, mvar: f64 },
    /// Disconnect a generator (by name, G1..Gn): it no longer injects or
    /// loads the network, and its states (and its controls') hold where
    /// they were, as ANDES does for a machine with u = 0.
    TripGenerator { name: String },
}

impl std::fmt::Display for EventKind {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let ckt = |c: &Option<String>| c.as_ref().map(|c| format!(":{c}")).unwrap_or_default();
        match self {
            EventKind::BusFault { bus, r_pu, x_pu } => {
                write!(f, "fault at bus {bus} ({r_pu}+j{x_pu} pu)")
            }
            EventKind::ClearFault { bus } => write!(f, "clear fault at bus {bus}"),
            EventKind::TripBranch { from, to, ckt: c } => {
                write!(f, "trip branch {from}-{to}{}", ckt(c))
            }
            EventKind::CloseBranch { from, to, ckt: c } => {
                write!(f, "close branch {from}-{to}{}", ckt(c))
            }
            EventKind::LoadStep { bus, factor } => write!(f, "load at bus {bus} to {factor} x its power-flow load"),
            EventKind::ShuntStep { bus, mvar } => write!(f, "switch {mvar} Mvar of shunt at bus {bus}"),
            EventKind::TripGenerator { name } => write!(f, "trip generator {name}"),
        }
    }
}

/// An event at an integer tick. Events of the same tick apply in list order.
#[derive(Debug, Clone, PartialEq)]
pub struct Event {
    pub tick: u64,
    pub kind: EventKind,
}

/// Convert an event time in seconds to a tick; it must land on a tick
/// boundary (within 1e-9 of a tick), so that no event falls inside a step.
pub fn tick_of(t_s: f64, tick_s: f64, what: &str) -> Result<u64> {
    let err = |reason: String| PlantError::Event { event: what.to_string(), reason };
    if !t_s.is_finite() || t_s < 0.0 {
        return Err(err(format!("time {t_s} s must be a finite, non-negative number")));
    }
    let k = (t_s / tick_s).round();
    if (k * tick_s - t_s).abs() > 1e-9 * k.max(1.0) {
        return Err(err(format!("time {t_s} s is not a multiple of the {tick_s} s step")));
    }
    Ok(k as u64)
}

/// The paper's Table II: (faulted bus, tripped line).
pub const TABLE_II: [(u32, (u32, u32)); 4] = [(17, (17, 18)), (11, (10, 11)), (22, (21, 22)), (5, (5, 8))];

/// A fault at `bus` at `fault_at_s`, cleared at `clear_at_s` by removing the
/// fault and (optionally) tripping a branch at the same tick.
#[derive(Debug, Clone, PartialEq)]
pub struct FaultSpec {
    pub bus: u32,
    pub trip: Option<(u32, u32, Option<String>)>,
    pub fault_at_s: f64,
    pub clear_at_s: f64,
    pub r_pu: f64,
    pub x_pu: f64,
}

impl FaultSpec {
    /// Table II case `n` (1..=4): fault at 0.5 s, cleared at 0.6 s by the trip.
    pub fn table_ii(n: usize) -> Result<FaultSpec> {
        let (bus, (f, t)) = *TABLE_II.get(n.wrapping_sub(1)).ok_or_else(|| PlantError::Config {
            setting: "fault case".into(),
            reason: format!("{n} is not one of the paper's Table II cases 1..4"),
        })?;
        Ok(FaultSpec {
            bus,
            trip: Some((f, t, None)),
            fault_at_s: 0.5,
            clear_at_s: 0.6,
            r_pu: DEFAULT_FAULT_R_PU,
            x_pu: DEFAULT_FAULT_X_PU,
        })
    }

    /// The events of this fault, checked against the case.
    pub fn events(&self, case: &Case, tick_s: f64) -> Result<Vec<Event>> {
        let name = format!("fault at bus {}", self.bus);
        if !case.bus.iter().any(|b| b.id == self.bus) {
            return Err(PlantError::Event { event: name, reason: format!("bus {} is not in the case", self.bus) });
        }
        if !(self.r_pu.is_finite() && self.x_pu.is_finite() && self.r_pu >= 0.0 && self.x_pu >= 0.0)
            || (self.r_pu == 0.0 && self.x_pu == 0.0)
        {
            return Err(PlantError::Event {
                event: name,
                reason: format!(
                    "fault impedance {}+j{} pu must be finite, non-negative and not zero",
                    self.r_pu, self.x_pu
                ),
            });
        }
        let on = tick_of(self.fault_at_s, tick_s, "fault time")?;
        let off = tick_of(self.clear_at_s, tick_s, "clearing time")?;
        if off <= on {
            return Err(PlantError::Event {
                event: name,
                reason: format!(
                    "clearing time {} s is not after the fault time {} s",
                    self.clear_at_s, self.fault_at_s
                ),
            });
        }
        let mut ev = vec![
            Event { tick: on, kind: EventKind::BusFault { bus: self.bus, r_pu: self.r_pu, x_pu: self.x_pu } },
            Event { tick: off, kind: EventKind::ClearFault { bus: self.bus } },
        ];
        if let Some((f, t, ckt)) = &self.trip {
            case.find_branch(*f, *t, ckt.as_deref())
                .map_err(|reason| PlantError::Event { event: format!("trip {f}-{t}"), reason: reason.to_string() })?;
            ev.push(Event { tick: off, kind: EventKind::TripBranch { from: *f, to: *t, ckt: ckt.clone() } });
        }
        Ok(ev)
    }
}

/// One study event on the command line, `T:KIND:ARGS` (`cosim simulate
/// --event`): `T:fault:BUS[:R:X]` (a three-phase fault, R + jX pu, by
/// default 0 + j1e-4), `T:clear:BUS`, `T:trip:FROM-TO[:CKT]`,
/// `T:close:FROM-TO[:CKT]`, `T:trip-gen:Gi`, `T:load:BUS:FACTOR`,
/// `T:shunt:BUS:MVAR`; T in seconds.
pub fn parse_event(spec: &str) -> std::result::Result<(f64, EventKind), crate::EventSpecError> {
    let bad = |why: &str| crate::EventSpecError { spec: spec.to_string(), why: why.to_string() };
    let parts: Vec<&str> = spec.split(':').map(str::trim).collect();
    if parts.len() < 3 {
        return Err(bad("needs a time, a kind and its arguments"));
    }
    let t: f64 = parts[0].parse().map_err(|_| bad(&format!("'{}' is not a time in seconds", parts[0])))?;
    if !t.is_finite() || t < 0.0 {
        return Err(bad(&format!("the time {t} s must be finite and not negative")));
    }
    let bus =
        |s: &str| s.parse::<u32>().ok().filter(|b| *b > 0).ok_or_else(|| bad(&format!("'{s}' is not a bus number")));
    let num = |s: &str, what: &str| {
        s.parse::<f64>()
            .ok()
            .filter(|v| v.is_finite() && *v >= 0.0)
            .ok_or_else(|| bad(&format!("{what} '{s}' is not a non-negative number")))
    };
    let branch = |rest: &[&str]| -> std::result::Result<(u32, u32, Option<String>), crate::EventSpecError> {
        let (f, t) = rest[0].split_once('-').ok_or_else(|| bad(&format!("'{}' is not FROM-TO", rest[0])))?;
        match rest.len() {
            1 => Ok((bus(f)?, bus(t)?, None)),
            2 => Ok((bus(f)?, bus(t)?, Some(rest[1].to_string()))),
            _ => Err(bad("a branch is FROM-TO or FROM-TO:CKT")),
        }
    };
    let kind = match (parts[1], &parts[2..]) {
        ("fault", [b]) => EventKind::BusFault { bus: bus(b)?, r_pu: DEFAULT_FAULT_R_PU, x_pu: DEFAULT_FAULT_X_PU },
        ("fault", [b, r, x]) => EventKind::BusFault { bus: bus(b)?, r_pu: num(r, "R")?, x_pu: num(x, "X")? },
        ("fault", _) => return Err(bad("a fault is BUS or BUS:R:X")),
        ("clear", [b]) => EventKind::ClearFault { bus: bus(b)? },
        ("clear", _) => return Err(bad("a clearing is BUS")),
        ("trip", rest) => {
            let (from, to, ckt) = branch(rest)?;
            EventKind::TripBranch { from, to, ckt }
        }
        ("close", rest) => {
            let (from, to, ckt) = branch(rest)?;
            EventKind::CloseBranch { from, to, ckt }
        }
        ("load", [b, f]) => EventKind::LoadStep { bus: bus(b)?, factor: num(f, "FACTOR")? },
        ("load", _) => return Err(bad("a load step is BUS:FACTOR")),
        ("shunt", [b, q]) => {
            let mvar = q
                .parse::<f64>()
                .ok()
                .filter(|v| v.is_finite())
                .ok_or_else(|| bad(&format!("MVAR '{q}' is not a number")))?;
            EventKind::ShuntStep { bus: bus(b)?, mvar }
        }
        ("shunt", _) => return Err(bad("a shunt switching is BUS:MVAR")),
        ("trip-gen", [g]) if g.len() > 1 && g.starts_with('G') && g[1..].parse::<u32>().is_ok_and(|n| n > 0) => {
            EventKind::TripGenerator { name: g.to_string() }
        }
        ("trip-gen", _) => return Err(bad("a generator trip is Gi (G1, G2, ..., as in trajectory.csv)")),
        (k, _) => return Err(bad(&format!("'{k}' is not an event kind this plant models"))),
    };
    Ok((t, kind))
}

/// Events given in seconds, as ticks, in time order (events of one tick
/// keep the order given), each checked against the case and against the
/// events before it: within the run, on a tick, no second fault at a
/// faulted bus, no clearing where there is no fault, no trip of an open
/// branch or closing of a closed one. All before any work.
pub fn schedule(case: &Case, given: &[(f64, EventKind)], tick_s: f64, t_end_s: f64) -> Result<Vec<Event>> {
    let mut ev = Vec::with_capacity(given.len());
    for (t, kind) in given {
        if !(t.is_finite() && (0.0..=t_end_s).contains(t)) {
            return Err(PlantError::Event {
                event: kind.to_string(),
                reason: format!("its time {t} s is outside the run (0 to {t_end_s} s)"),
            });
        }
        ev.push(Event { tick: tick_of(*t, tick_s, "event time")?, kind: kind.clone() });
    }
    ev.sort_by_key(|e| e.tick);
    let mut faulted: Vec<u32> = Vec::new();
    let mut open: Vec<usize> = Vec::new();
    let mut tripped: Vec<usize> = Vec::new();
    let known = |b: &u32| case.bus.iter().any(|x| x.id == *b);
    for e in &ev {
        // The tick's time, rounded to the nanosecond for the message.
        let t_s = (e.tick as f64 * tick_s * 1e9).round() / 1e9;
        let err = |reason: String| PlantError::Event { event: format!("{} at {t_s} s", e.kind), reason };
        match &e.kind {
            EventKind::BusFault { bus, r_pu, x_pu } => {
                if !known(bus) {
                    return Err(err(format!("bus {bus} is not in the case")));
                }
                if *r_pu == 0.0 && *x_pu == 0.0 {
                    return Err(err("the fault impedance must not be zero".into()));
                }
                if faulted.contains(bus) {
                    return Err(err(format!("bus {bus} is faulted already")));
                }
                faulted.push(*bus);
            }
            EventKind::ClearFault { bus } => {
                if !faulted.contains(bus) {
                    return Err(err(format!("there is no fault at bus {bus} to clear")));
                }
                faulted.retain(|b| b != bus);
            }
            EventKind::LoadStep { bus, factor } => {
                if !known(bus) {
                    return Err(err(format!("bus {bus} is not in the case")));
                }
                if !case.load.iter().any(|l| l.bus == *bus) {
                    return Err(err(format!("bus {bus} has no load")));
                }
                if !(factor.is_finite() && *factor >= 0.0 && *factor <= 100.0) {
                    return Err(err(format!("the factor {factor} must be between 0 and 100")));
                }
            }
            EventKind::ShuntStep { bus, mvar } => {
                if !known(bus) {
                    return Err(err(format!("bus {bus} is not in the case")));
                }
                if !(mvar.is_finite() && mvar.abs() <= 1e6) {
                    return Err(err(format!("{mvar} Mvar must be finite and at most 1e6 in size")));
                }
            }
            EventKind::TripGenerator { name } => {
                let g = case.generator.iter().position(|g| g.name == *name).ok_or_else(|| {
                    err(format!("the case has no generator {name} (it has G1..G{})", case.generator.len()))
                })?;
                if tripped.contains(&g) {
                    return Err(err(format!("{name} is tripped already")));
                }
                tripped.push(g);
                if tripped.len() == case.generator.len() {
                    return Err(err("it would trip the last generator in service".into()));
                }
            }
            EventKind::TripBranch { from, to, ckt } | EventKind::CloseBranch { from, to, ckt } => {
                let k = case.find_branch(*from, *to, ckt.as_deref()).map_err(|e| err(e.to_string()))?;
                let close = matches!(e.kind, EventKind::CloseBranch { .. });
                if open.contains(&k) != close {
                    return Err(err(format!("the branch is {} already", if close { "closed" } else { "open" })));
                }
                if close {
                    open.retain(|x| *x != k);
                } else {
                    open.push(k);
                }
            }
        }
    }
    Ok(ev)
}

/// For each generator of `case`, the tick from which `events` have it
/// tripped (None: in service to the end).
pub fn generator_trips(case: &Case, events: &[Event]) -> Vec<Option<u64>> {
    let mut out = vec![None; case.generator.len()];
    for e in events {
        if let EventKind::TripGenerator { name } = &e.kind
            && let Some(g) = case.generator.iter().position(|g| g.name == *name)
        {
            out[g].get_or_insert(e.tick);
        }
    }
    out
}
