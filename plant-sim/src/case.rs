//! The case data model: buses, loads, shunts, branches and generators with
//! their dynamic data, validated once, plus the machine-to-system base
//! conversion (done in one place, [`Generator::on_system_base`]).

use crate::error::{PlantError, Result, case_err};
use serde::Deserialize;
use std::collections::HashMap;

/// Bus type of the power flow.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum BusKind {
    Slack,
    Pv,
    Pq,
}

#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Bus {
    pub id: u32,
    pub kind: BusKind,
    #[serde(default = "default_kv")]
    pub base_kv: f64,
}

fn default_kv() -> f64 {
    1.0
}

/// A constant-power load of the power flow (constant impedance in dynamics).
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Load {
    pub bus: u32,
    pub p_mw: f64,
    pub q_mvar: f64,
}

/// A fixed shunt at a bus, given as MW and Mvar at 1 pu voltage.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Shunt {
    pub bus: u32,
    pub g_mw: f64,
    pub b_mvar: f64,
}

/// A line or two-winding transformer (pi model, system base).
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Branch {
    pub from: u32,
    pub to: u32,
    pub r_pu: f64,
    pub x_pu: f64,
    /// Total line charging susceptance.
    #[serde(default)]
    pub b_pu: f64,
    /// Off-nominal turns ratio on the from-bus side (1 = none).
    #[serde(default = "one")]
    pub tap: f64,
    #[serde(default)]
    pub shift_deg: f64,
    /// Circuit identifier, to tell parallel branches apart.
    #[serde(default = "default_ckt")]
    pub ckt: String,
}

fn one() -> f64 {
    1.0
}
fn default_ckt() -> String {
    "1".to_string()
}

/// A synchronous generator: power-flow set points and dynamic data on its
/// own machine base (`_pu_m`, `h_s` on `mbase_mva`).
#[derive(Debug, Clone, PartialEq, Deserialize, Default)]
#[serde(deny_unknown_fields)]
pub struct Generator {
    /// User-facing name (G1..Gn).
    pub name: String,
    pub bus: u32,
    /// Machine id within the bus (PSS/E's ID), "1" by default.
    #[serde(default = "default_ckt")]
    pub machine_id: String,
    /// Scheduled active power (the slack's value is an initial guess only).
    pub p_mw: f64,
    /// Voltage set point of the bus it controls.
    pub vset_pu: f64,
    pub mbase_mva: f64,
    pub h_s: f64,
    /// Damping, pu power per pu speed deviation, machine base.
    #[serde(default)]
    pub d_pu_m: f64,
    #[serde(default)]
    pub ra_pu_m: f64,
    pub x_dp_pu_m: f64,
    /// Two-axis data; absent for classical-only machines (GENCLS).
    #[serde(default)]
    pub x_d_pu_m: Option<f64>,
    #[serde(default)]
    pub x_q_pu_m: Option<f64>,
    #[serde(default)]
    pub x_qp_pu_m: Option<f64>,
    #[serde(default)]
    pub t_d0p_s: Option<f64>,
    #[serde(default)]
    pub t_q0p_s: Option<f64>,
    /// The case's reactive output QG (a solved case's value, kept when
    /// several machines share a bus; docs/psse.md).
    /// GENROU's and GENSAL's subtransient and saturation data (machine
    /// base): X''d = X''q, leakage Xl, T''do, T''qo, S(1.0), S(1.2); run
    /// with the `dyr` machine model (GENSAL: T'qo = 0).
    #[serde(default)]
    pub x_dpp_pu_m: Option<f64>,
    #[serde(default)]
    pub x_l_pu_m: Option<f64>,
    #[serde(default)]
    pub t_d0pp_s: Option<f64>,
    #[serde(default)]
    pub t_q0pp_s: Option<f64>,
    #[serde(default)]
    pub s10: Option<f64>,
    #[serde(default)]
    pub s12: Option<f64>,
    #[serde(default)]
    pub q_mvar: Option<f64>,
    /// Reactive limits QT, QB: with them the power flow turns the bus
    /// from PV to PQ at a limit (and back).
    #[serde(default)]
    pub q_max_mvar: Option<f64>,
    #[serde(default)]
    pub q_min_mvar: Option<f64>,
}

/// Two-axis data converted to the system base.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TwoAxisPu {
    pub x_d_pu: f64,
    pub x_q_pu: f64,
    pub x_qp_pu: f64,
    pub t_d0p_s: f64,
    /// 0 means no q-axis transient circuit.
    pub t_q0p_s: f64,
}

/// GENROU's subtransient data on the system base.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SubtransientPu {
    pub x_pp_pu: f64,
    pub x_l_pu: f64,
    pub t_d0pp_s: f64,
    pub t_q0pp_s: f64,
    pub s10: f64,
    pub s12: f64,
}

/// A generator's dynamic data on the system base.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MachinePu {
    pub h_s: f64,
    pub d_pu: f64,
    pub ra_pu: f64,
    pub x_dp_pu: f64,
    pub two_axis: Option<TwoAxisPu>,
    pub subtransient: Option<SubtransientPu>,
}

impl Generator {
    /// Machine base -> system base: inertia and damping scale with
    /// mbase/sbase, impedances with sbase/mbase. The only place this happens.
    pub fn on_system_base(&self, base_mva: f64) -> MachinePu {
        let k = self.mbase_mva / base_mva;
        let z = |x: f64| x / k;
        let two_axis = match (self.x_d_pu_m, self.x_q_pu_m, self.x_qp_pu_m, self.t_d0p_s, self.t_q0p_s) {
            (Some(xd), Some(xq), Some(xqp), Some(td), Some(tq)) => {
                Some(TwoAxisPu { x_d_pu: z(xd), x_q_pu: z(xq), x_qp_pu: z(xqp), t_d0p_s: td, t_q0p_s: tq })
            }
            _ => None,
        };
        let subtransient = match (self.x_dpp_pu_m, self.x_l_pu_m, self.t_d0pp_s, self.t_q0pp_s, self.s10, self.s12) {
            (Some(xpp), Some(xl), Some(td), Some(tq), Some(s10), Some(s12)) if two_axis.is_some() => {
                Some(SubtransientPu { x_pp_pu: z(xpp), x_l_pu: z(xl), t_d0pp_s: td, t_q0pp_s: tq, s10, s12 })
            }
            _ => None,
        };
        MachinePu {
            h_s: self.h_s * k,
            d_pu: self.d_pu_m * k,
            ra_pu: z(self.ra_pu_m),
            x_dp_pu: z(self.x_dp_pu_m),
            two_axis,
            subtransient,
        }
    }

    /// GENROU's and GENSAL's constraints: all of its fields or none, on top of
    /// two-axis data with T'qo > 0 (GENROU) or T'qo = 0 and X'q = Xq (GENSAL); 0 <= Xl < X'd, X'q and X'' < X'd, X'q;
    /// 0 < T''do < T'do, 0 < T''qo < T'qo; S(1.0) = S(1.2) = 0 or 0 <= S(1.0) < S(1.2).
    pub fn check_subtransient(&self) -> std::result::Result<(), String> {
        let f = [self.x_dpp_pu_m, self.x_l_pu_m, self.t_d0pp_s, self.t_q0pp_s, self.s10, self.s12];
        let given = f.iter().filter(|v| v.is_some()).count();
        if given == 0 {
            return Ok(());
        }
        let [Some(xpp), Some(xl), Some(tdpp), Some(tqpp), Some(s10), Some(s12)] = f else {
            return Err("subtransient data is incomplete: give all of x_dpp_pu_m, x_l_pu_m, t_d0pp_s, t_q0pp_s, s10, s12 or none".into());
        };
        let (Some(xqp), Some(tdp), Some(tqp)) = (self.x_qp_pu_m, self.t_d0p_s, self.t_q0p_s) else {
            return Err("subtransient data needs the two-axis data too".into());
        };
        for (k, v) in [("X''", xpp), ("Xl", xl), ("T''do", tdpp), ("T''qo", tqpp), ("S(1.0)", s10), ("S(1.2)", s12)] {
            if !v.is_finite() {
                return Err(format!("{k} = {v} is not a number"));
            }
        }
        let xdp = self.x_dp_pu_m;
        // GENSAL: no q-axis transient circuit (T'qo = 0, X'q = Xq), only the
        // subtransient one, whose time constant is then not bounded by T'qo.
        let salient = tqp == 0.0;
        // Xl above X'' is unusual but occurs in published data (NE-39's G2):
        // accepted, as PSS/E and ANDES do; only the constants' denominators
        // must stay positive.
        if !(xl >= 0.0 && xl < xdp && xl < xqp) {
            return Err(format!("Xl = {xl} must be at least 0 and below X'd = {xdp} and X'q = {xqp}"));
        }
        if !(xpp < xdp && xpp < xqp) {
            return Err(format!("X''d = {xpp} must be below X'd = {xdp} and X'q = {xqp}"));
        }
        if !(tdpp > 0.0 && tdpp < tdp) {
            return Err(format!("T''do = {tdpp} s must be positive and below T'do = {tdp} s"));
        }
        // (Every value is finite here: checked above.)
        if salient && tqpp <= 0.0 {
            return Err(format!("T''qo = {tqpp} s must be positive"));
        }
        if !salient && (tqpp <= 0.0 || tqpp >= tqp || tqp.is_nan()) {
            return Err(format!("T''qo = {tqpp} s must be positive and below T'qo = {tqp} s"));
        }
        if !((s10 == 0.0 && s12 == 0.0) || (s10 >= 0.0 && s12 > s10)) {
            return Err(format!("saturation S(1.0) = {s10}, S(1.2) = {s12}: need both 0, or 0 <= S(1.0) < S(1.2)"));
        }
        Ok(())
    }

    fn has_two_axis_fields(&self) -> usize {
        [self.x_d_pu_m, self.x_q_pu_m, self.x_qp_pu_m, self.t_d0p_s, self.t_q0p_s]
            .iter()
            .filter(|v| v.is_some())
            .count()
    }
}

/// A complete, validated case.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Case {
    pub name: String,
    #[serde(default)]
    pub title: String,
    pub base_mva: f64,
    pub frequency_hz: f64,
    pub bus: Vec<Bus>,
    #[serde(default)]
    pub load: Vec<Load>,
    #[serde(default)]
    pub shunt: Vec<Shunt>,
    pub branch: Vec<Branch>,
    pub generator: Vec<Generator>,
    /// Exciters and governors read from a DYR file (used with
    /// `controls = "dyr"`); none from a TOML case.
    #[serde(skip)]
    pub dyr_controls: crate::controls::Controls,
    /// The DYR file the dynamic data came from (none for a TOML case).
    #[serde(skip)]
    pub dyr_file: Option<String>,
}

/// The built-in New England 39-bus case, in this project's case format.
pub const NE39_TOML: &str = include_str!("../cases/ne39.toml");

impl Case {
    /// The built-in NE-39 system (validated).
    pub fn ne39() -> Case {
        Case::from_toml_str(NE39_TOML, "built-in ne39").expect("the built-in NE-39 case is valid")
    }

    /// Parse and validate a case in this project's TOML format.
    pub fn from_toml_str(text: &str, file: &str) -> Result<Case> {
        let case: Case = toml::from_str(text).map_err(|e| {
            let line = e.span().map(|s| text[..s.start].matches('\n').count() + 1).unwrap_or(0);
            PlantError::Parse { file: file.to_string(), line, reason: e.message().to_string() }
        })?;
        case.validate()?;
        Ok(case)
    }

    /// Map from bus id to its index in `self.bus`.
    pub fn bus_index(&self) -> HashMap<u32, usize> {
        self.bus.iter().enumerate().map(|(i, b)| (b.id, i)).collect()
    }

    pub fn omega_s_rad_per_s(&self) -> f64 {
        2.0 * std::f64::consts::PI * self.frequency_hz
    }

    /// Index of the branch between `a` and `b` (either orientation). With
    /// parallel circuits, `ckt` must say which.
    pub fn find_branch(
        &self,
        a: u32,
        b: u32,
        ckt: Option<&str>,
    ) -> std::result::Result<usize, crate::BranchLookupError> {
        let hits: Vec<usize> = self
            .branch
            .iter()
            .enumerate()
            .filter(|(_, br)| (br.from == a && br.to == b) || (br.from == b && br.to == a))
            .filter(|(_, br)| ckt.is_none_or(|c| br.ckt == c))
            .map(|(i, _)| i)
            .collect();
        match hits.len() {
            0 => Err(crate::BranchLookupError::NoBranch { a, b }),
            1 => Ok(hits[0]),
            n => Err(crate::BranchLookupError::Parallel { n, a, b }),
        }
    }

    /// Check every value once, so later code can trust the data.
    pub fn validate(&self) -> Result<()> {
        self.validate_with(true)
    }

    /// The same checks for a power flow alone: the machines' dynamic data
    /// (inertia, reactances) may be absent (a RAW file without its DYR).
    pub fn validate_network(&self) -> Result<()> {
        self.validate_with(false)
    }

    fn validate_with(&self, dynamics: bool) -> Result<()> {
        positive("case", "base_mva", self.base_mva)?;
        positive("case", "frequency_hz", self.frequency_hz)?;
        if self.bus.is_empty() {
            return Err(case_err("case", "has no buses"));
        }
        let mut idx = HashMap::new();
        for b in &self.bus {
            if idx.insert(b.id, b.kind).is_some() {
                return Err(case_err(format!("bus {}", b.id), "is defined twice"));
            }
            positive(&format!("bus {}", b.id), "base_kv", b.base_kv)?;
        }
        let known = |bus: u32, what: &str| -> Result<()> {
            if idx.contains_key(&bus) { Ok(()) } else { Err(case_err(what, format!("refers to unknown bus {bus}"))) }
        };
        let slack = self.bus.iter().filter(|b| b.kind == BusKind::Slack).count();
        if slack != 1 {
            return Err(case_err("case", format!("needs exactly one slack bus, has {slack}")));
        }
        for (i, l) in self.load.iter().enumerate() {
            let what = format!("load {} at bus {}", i + 1, l.bus);
            known(l.bus, &what)?;
            finite(&what, "p_mw", l.p_mw)?;
            finite(&what, "q_mvar", l.q_mvar)?;
        }
        for (i, s) in self.shunt.iter().enumerate() {
            let what = format!("shunt {} at bus {}", i + 1, s.bus);
            known(s.bus, &what)?;
            finite(&what, "g_mw", s.g_mw)?;
            finite(&what, "b_mvar", s.b_mvar)?;
        }
        for br in &self.branch {
            let what = format!("branch {}-{}:{}", br.from, br.to, br.ckt);
            known(br.from, &what)?;
            known(br.to, &what)?;
            if br.from == br.to {
                return Err(case_err(&what, "joins a bus to itself"));
            }
            non_negative(&what, "r_pu", br.r_pu)?;
            finite(&what, "x_pu", br.x_pu)?;
            finite(&what, "b_pu", br.b_pu)?;
            positive(&what, "tap", br.tap)?;
            finite(&what, "shift_deg", br.shift_deg)?;
            if br.r_pu == 0.0 && br.x_pu == 0.0 {
                return Err(case_err(&what, "has zero impedance"));
            }
        }
        if self.generator.is_empty() {
            return Err(case_err("case", "has no generators"));
        }
        // Every bus must reach the slack bus over branches: an island has
        // no angle reference and its power flow cannot converge.
        let pos: HashMap<u32, usize> = self.bus.iter().enumerate().map(|(i, b)| (b.id, i)).collect();
        let mut nbrs: Vec<Vec<usize>> = vec![Vec::new(); self.bus.len()];
        for br in &self.branch {
            let (a, b) = (pos[&br.from], pos[&br.to]);
            nbrs[a].push(b);
            nbrs[b].push(a);
        }
        let slack = self.bus.iter().position(|b| b.kind == BusKind::Slack).unwrap_or(0);
        let mut seen = vec![false; self.bus.len()];
        let mut stack = vec![slack];
        seen[slack] = true;
        while let Some(v) = stack.pop() {
            for &w in &nbrs[v] {
                if !seen[w] {
                    seen[w] = true;
                    stack.push(w);
                }
            }
        }
        let island: Vec<u32> = self.bus.iter().zip(&seen).filter(|(_, s)| !**s).map(|(b, _)| b.id).collect();
        if !island.is_empty() {
            let shown: Vec<String> = island.iter().take(10).map(|b| b.to_string()).collect();
            return Err(case_err(
                format!("bus {}", island[0]),
                format!(
                    "is not connected to the slack bus {} by any branch ({} bus(es) cut off: {}{})",
                    self.bus[slack].id,
                    island.len(),
                    shown.join(", "),
                    if island.len() > 10 { ", ..." } else { "" }
                ),
            ));
        }
        let mut names = HashMap::new();
        for g in &self.generator {
            let what = format!("generator {} at bus {}", g.name, g.bus);
            if names.insert(g.name.clone(), ()).is_some() {
                return Err(case_err(&what, "name is used twice"));
            }
            known(g.bus, &what)?;
            if idx.get(&g.bus) == Some(&BusKind::Pq) {
                return Err(case_err(&what, "sits on a PQ bus: a generator bus must be PV or slack"));
            }
            finite(&what, "p_mw", g.p_mw)?;
            positive(&what, "vset_pu", g.vset_pu)?;
            positive(&what, "mbase_mva", g.mbase_mva)?;
            for (k, v) in [("q_mvar", g.q_mvar), ("q_max_mvar", g.q_max_mvar), ("q_min_mvar", g.q_min_mvar)] {
                if let Some(v) = v {
                    finite(&what, k, v)?;
                }
            }
            if let (Some(hi), Some(lo)) = (g.q_max_mvar, g.q_min_mvar)
                && hi < lo
            {
                return Err(case_err(&what, format!("q_max_mvar = {hi} is below q_min_mvar = {lo}")));
            }
            if !dynamics {
                continue;
            }
            positive(&what, "h_s", g.h_s)?;
            non_negative(&what, "d_pu_m", g.d_pu_m)?;
            non_negative(&what, "ra_pu_m", g.ra_pu_m)?;
            positive(&what, "x_dp_pu_m", g.x_dp_pu_m)?;
            match g.has_two_axis_fields() {
                0 => {}
                5 => {
                    let (xd, xq, xqp) = (g.x_d_pu_m.unwrap(), g.x_q_pu_m.unwrap(), g.x_qp_pu_m.unwrap());
                    positive(&what, "x_d_pu_m", xd)?;
                    positive(&what, "x_q_pu_m", xq)?;
                    positive(&what, "x_qp_pu_m", xqp)?;
                    positive(&what, "t_d0p_s", g.t_d0p_s.unwrap())?;
                    non_negative(&what, "t_q0p_s", g.t_q0p_s.unwrap())?;
                    if g.x_dp_pu_m > xd {
                        return Err(case_err(&what, format!("x'd = {} exceeds xd = {xd}", g.x_dp_pu_m)));
                    }
                    if xqp > xq {
                        return Err(case_err(&what, format!("x'q = {xqp} exceeds xq = {xq}")));
                    }
                }
                _ => {
                    return Err(case_err(
                        &what,
                        "two-axis data is incomplete: give all of x_d_pu_m, x_q_pu_m, x_qp_pu_m, t_d0p_s, t_q0p_s or none",
                    ));
                }
            }
            g.check_subtransient().map_err(|reason| case_err(&what, reason))?;
        }
        for b in &self.bus {
            let gens = self.generator.iter().filter(|g| g.bus == b.id).count();
            if b.kind != BusKind::Pq && gens == 0 {
                return Err(case_err(format!("bus {}", b.id), format!("is a {:?} bus with no generator", b.kind)));
            }
        }
        Ok(())
    }
}

fn finite(what: &str, field: &str, v: f64) -> Result<()> {
    if v.is_finite() { Ok(()) } else { Err(case_err(what, format!("{field} = {v} is not a finite number"))) }
}
fn positive(what: &str, field: &str, v: f64) -> Result<()> {
    finite(what, field, v)?;
    if v > 0.0 { Ok(()) } else { Err(case_err(what, format!("{field} = {v} must be positive"))) }
}
fn non_negative(what: &str, field: &str, v: f64) -> Result<()> {
    finite(what, field, v)?;
    if v >= 0.0 { Ok(()) } else { Err(case_err(what, format!("{field} = {v} must not be negative"))) }
}
