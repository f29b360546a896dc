//! PSS/E RAW versions 32 to 35 (buses, loads, fixed shunts, generators, branches,
//! two-winding transformers) and DYR (GENCLS, GENROU, GENSAL) readers.
//!
//! What is modelled, and how (see docs/psse.md):
//! - GENCLS: x'd and ra from the generator's ZSORCE (ZR + j ZX) on MBASE,
//!   H and D from the DYR record on MBASE, as PSS/E does.
//! - GENROU and GENSAL run as PSS/E defines them with the `dyr` machine
//!   model (subtransient circuits, saturation), as the two-axis model with
//!   `two-axis` (subtransient data and saturation unused). GENSAL has no
//!   q-axis transient circuit (T'q0 = 0, x'q = xq).
//! - Loads: constant power in the power flow (constant-current parts are
//!   added to it, constant-admittance parts become shunts), constant
//!   impedance in the simulation.
//! - Records of other sections and other DYR models are listed in one
//!   warning; area, zone and owner records carry no physics and are skipped.

use crate::case::{Branch, Bus, BusKind, Case, Generator, Load, Shunt};
use crate::error::{PlantError, Result};
use std::collections::{BTreeMap, HashMap};

/// One data record: its fields and the (1-based) line it starts on.
#[derive(Debug, Clone)]
struct Record {
    line: usize,
    fields: Vec<String>,
}

struct Reader<'a> {
    file: &'a str,
}

impl Reader<'_> {
    fn err(&self, line: usize, reason: impl Into<String>) -> PlantError {
        PlantError::Parse { file: self.file.to_string(), line, reason: reason.into() }
    }

    fn num(&self, r: &Record, i: usize, name: &str) -> Result<f64> {
        let s = r.fields.get(i).ok_or_else(|| {
            self.err(
                r.line,
                format!("record ends after {} fields; field {} ({name}) is missing", r.fields.len(), i + 1),
            )
        })?;
        let v: f64 =
            s.parse().map_err(|_| self.err(r.line, format!("field {} ({name}) = '{s}' is not a number", i + 1)))?;
        if !v.is_finite() {
            return Err(self.err(r.line, format!("field {} ({name}) = '{s}' is not a finite number", i + 1)));
        }
        Ok(v)
    }

    fn num_or(&self, r: &Record, i: usize, name: &str, default: f64) -> Result<f64> {
        if r.fields.get(i).is_none_or(|s| s.is_empty()) { Ok(default) } else { self.num(r, i, name) }
    }

    fn int(&self, r: &Record, i: usize, name: &str) -> Result<i64> {
        let v = self.num(r, i, name)?;
        if v.fract() != 0.0 {
            return Err(self.err(r.line, format!("field {} ({name}) = {v} is not an integer", i + 1)));
        }
        Ok(v as i64)
    }

    fn bus_no(&self, r: &Record, i: usize, name: &str) -> Result<u32> {
        let v = self.int(r, i, name)?.unsigned_abs();
        u32::try_from(v)
            .ok()
            .filter(|&b| b > 0)
            .ok_or_else(|| self.err(r.line, format!("{name} {v} is not a valid bus number")))
    }

    fn text(&self, r: &Record, i: usize) -> String {
        r.fields.get(i).map(|s| s.trim().to_string()).unwrap_or_default()
    }
}

/// Whether a quote opened on this line (before any '/' comment) is not
/// closed on it: PSS/E strings never span lines.
fn unclosed_quote(line: &str) -> bool {
    let mut q: Option<char> = None;
    for c in line.chars() {
        match (q, c) {
            (None, '/') => return false,
            (None, '\'' | '"') => q = Some(c),
            (Some(open), c) if c == open => q = None,
            _ => {}
        }
    }
    q.is_some()
}

/// Largest machine constant accepted from a DYR record (H in s, D, time
/// constants in s, reactances in pu).
const MAX_MACHINE_PARAMETER: f64 = 1e4;

/// Split one line into fields: commas or blanks separate, single quotes
/// enclose strings, '/' outside quotes starts a comment.
fn split_fields(line: &str) -> Vec<String> {
    let mut out = Vec::new();
    let mut cur = String::new();
    let mut in_quote = false;
    let mut had_comma = false;
    let mut chars = line.chars().peekable();
    while let Some(c) = chars.next() {
        match c {
            '\'' | '"' => in_quote = !in_quote,
            '/' if !in_quote => break,
            ',' if !in_quote => {
                out.push(std::mem::take(&mut cur).trim().to_string());
                had_comma = true;
            }
            ' ' | '\t' if !in_quote => {
                if !cur.trim().is_empty() {
                    // A blank ends a field only if no comma follows.
                    let mut rest = chars.clone();
                    while rest.peek().is_some_and(|c| *c == ' ' || *c == '\t') {
                        rest.next();
                    }
                    if rest.peek() != Some(&',') {
                        out.push(std::mem::take(&mut cur).trim().to_string());
                        had_comma = false;
                    }
                }
            }
            _ => cur.push(c),
        }
    }
    if !cur.trim().is_empty() || had_comma {
        out.push(cur.trim().to_string());
    }
    out
}

/// The data sections of a RAW file of version `rev`, in file order, each
/// ended by a line "0 / END OF ... DATA". Version 33 added induction
/// machines, 34 substations (and the system-wide data before the buses,
/// read apart), 35 system switching devices after the branches.
fn sections_of(rev: u32) -> Vec<&'static str> {
    let mut v = vec!["bus", "load", "fixed shunt", "generator", "branch"];
    if rev >= 35 {
        v.push("system switching device");
    }
    v.extend([
        "transformer",
        "area",
        "two-terminal dc",
        "vsc dc line",
        "impedance correction",
        "multi-terminal dc",
        "multi-section line",
        "zone",
        "inter-area transfer",
        "owner",
        "facts device",
        "switched shunt",
        "gne device",
    ]);
    if rev >= 33 {
        v.push("induction machine");
    }
    if rev >= 34 {
        v.push("substation");
    }
    v
}

/// Where a record's fields are in RAW version `rev` (0-based): version 34
/// put NREG after IREG in generator records, and a branch NAME and twelve
/// ratings (RATE1..RATE12 for RATEA..RATEC) in branch records.
struct Layout {
    gen_mbase: usize,
    gen_zr: usize,
    gen_zx: usize,
    gen_stat: usize,
    branch_gi: usize,
    branch_st: usize,
    /// Switched shunts: status and BINIT (version 34 added an ID after I
    /// and NREG after SWREG).
    swsh_stat: usize,
    swsh_binit: usize,
}

impl Layout {
    fn of(rev: u32) -> Layout {
        if rev >= 34 {
            Layout {
                gen_mbase: 9,
                gen_zr: 10,
                gen_zx: 11,
                gen_stat: 15,
                branch_gi: 19,
                branch_st: 23,
                swsh_stat: 4,
                swsh_binit: 11,
            }
        } else {
            Layout {
                gen_mbase: 8,
                gen_zr: 9,
                gen_zx: 10,
                gen_stat: 14,
                branch_gi: 9,
                branch_st: 13,
                swsh_stat: 3,
                swsh_binit: 9,
            }
        }
    }
}

/// PSS/E's zero-impedance line threshold (THRSHZ's default), pu: the
/// reactance a closed switching device with X = 0 is given.
const ZERO_IMPEDANCE_PU: f64 = 1e-4;

/// The RAW versions this reader reads.
pub const RAW_VERSIONS: std::ops::RangeInclusive<u32> = 32..=35;

/// Read a RAW v33 network and its DYR dynamic data into a validated case.
/// Returns the case and the reader's warnings (one per kind of omission).
pub fn read_case(raw: &str, raw_file: &str, dyr: &str, dyr_file: &str) -> Result<(Case, Vec<String>)> {
    read(raw, raw_file, Some((dyr, dyr_file)), Unmodelled::Warn)
}

/// As [`read_case`], choosing what a record this plant does not model
/// does: listed in one warning with what stands in for it, or refused
/// (`--strict`) naming its file and line.
pub fn read_case_with(
    raw: &str,
    raw_file: &str,
    dyr: &str,
    dyr_file: &str,
    unmodelled: Unmodelled,
) -> Result<(Case, Vec<String>)> {
    read(raw, raw_file, Some((dyr, dyr_file)), unmodelled)
}

/// Read a RAW network alone, for a power flow: its machines carry no
/// dynamic data (the case is checked with [`Case::validate_network`]).
pub fn read_network(raw: &str, raw_file: &str) -> Result<(Case, Vec<String>)> {
    read(raw, raw_file, None, Unmodelled::Warn)
}

/// As [`read_network`], choosing what an unmodelled record does.
pub fn read_network_with(raw: &str, raw_file: &str, unmodelled: Unmodelled) -> Result<(Case, Vec<String>)> {
    read(raw, raw_file, None, unmodelled)
}

/// What a record of a kind this plant does not model does.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Unmodelled {
    /// Ignored, listed in one warning per file with what stands in.
    #[default]
    Warn,
    /// Refused: an error naming the file, the line and the record.
    Refuse,
}

/// What stands in for a dynamic model this plant does not run, by the
/// PSS/E model's family (its name's usual prefixes).
pub fn stand_in(model: &str) -> &'static str {
    const EXCITERS: [&str; 14] = [
        "AC", "BBSEX", "DC", "ESAC", "ESDC", "ESST", "EXAC", "EXBAS", "EXDC", "EXPIC", "EXST", "IEEET", "IEEEX", "REXS",
    ];
    const GOVERNORS: [&str; 11] =
        ["DEGOV", "GAST", "GGOV", "HYGOV", "IEEEG", "IEESGO", "PIDGOV", "TGOV", "WEHGOV", "WESGOV", "WSHYG"];
    const STABILIZERS: [&str; 4] = ["IEEEST", "PSS", "STAB", "ST2CUT"];
    let m = model.to_ascii_uppercase();
    if matches!(m.as_str(), "COMP" | "COMPCC" | "REMCMP") {
        "the exciter senses the uncompensated terminal voltage"
    } else if STABILIZERS.iter().any(|p| m.starts_with(p)) {
        "no stabilizing signal"
    } else if GOVERNORS.iter().any(|p| m.starts_with(p)) {
        "constant mechanical power Pm"
    } else if EXCITERS.iter().any(|p| m.starts_with(p)) || matches!(m.as_str(), "SCRX" | "SEXS" | "URST5T" | "CELIN") {
        "constant field voltage Efd"
    } else {
        "not represented"
    }
}

fn read(raw: &str, raw_file: &str, dyr: Option<(&str, &str)>, unmodelled: Unmodelled) -> Result<(Case, Vec<String>)> {
    let rd = Reader { file: raw_file };
    // Each line with its 1-based number; "@!" lines (versions 34 and 35
    // name the fields of the next records in them) are comments.
    let lines: Vec<(usize, &str)> =
        raw.lines().enumerate().map(|(i, l)| (i + 1, l)).filter(|(_, l)| !l.trim_start().starts_with("@!")).collect();
    if lines.len() < 3 {
        return Err(rd.err(raw.lines().count().max(1), "file ends before the three header lines"));
    }
    let head = Record { line: lines[0].0, fields: split_fields(lines[0].1) };
    let ic = rd.int(&head, 0, "IC")?;
    if ic != 0 {
        return Err(rd.err(1, format!("IC = {ic}: only a base case (IC = 0) can be read, not a change case")));
    }
    let sbase = rd.num(&head, 1, "SBASE")?;
    if sbase <= 0.0 {
        return Err(rd.err(1, format!("SBASE = {sbase} must be positive")));
    }
    // A missing REV is the version this reader was first written for.
    let rev = rd.num_or(&head, 2, "REV", 33.0)?;
    if rev.fract() != 0.0 || !(*RAW_VERSIONS.start() as f64..=*RAW_VERSIONS.end() as f64).contains(&rev) {
        return Err(rd.err(
            head.line,
            format!(
                "REV = {rev}: PSS/E RAW versions {} to {} are read (convert older files with PSS/E's rawd or a newer writer)",
                RAW_VERSIONS.start(),
                RAW_VERSIONS.end()
            ),
        ));
    }
    let rev = rev as u32;
    let layout = Layout::of(rev);
    let freq = rd.num_or(&head, 5, "BASFRQ", 60.0)?;
    let freq = if freq > 0.0 { freq } else { 60.0 };
    let title = lines[1].1.trim().to_string();
    let names = sections_of(rev);
    let at = |name: &str| names.iter().position(|n| *n == name).expect("a section of every version");

    // Group records by section; a line starting with 0 ends a section, Q the data.
    let mut sections: Vec<Vec<Record>> = vec![Vec::new(); names.len()];
    let mut s = 0;
    let mut ended = false;
    let mut body = lines[3..].iter().peekable();
    // Versions 34 and 35: system-wide data (solution options, rating
    // names: keyword records such as GENERAL, GAUSS, RATING) before the
    // buses, up to its own "0" line. It carries no network data.
    if rev >= 34 {
        let first =
            body.clone().map(|(_, l)| split_fields(l)).find(|f| !f.is_empty() && !f.iter().all(|x| x.is_empty()));
        if let Some(f) = first
            && ((f[0] == "0" && f.len() == 1) || f[0].parse::<f64>().is_err())
        {
            for (_, line) in body.by_ref() {
                let f = split_fields(line);
                if f.first().is_some_and(|x| x == "0") && f.len() == 1 {
                    break;
                }
            }
        }
    }
    for &(n, line) in body {
        if unclosed_quote(line) {
            return Err(rd.err(n, "a quote opened on this line is not closed on it"));
        }
        let f = split_fields(line);
        if f.is_empty() || f.iter().all(|x| x.is_empty()) {
            continue;
        }
        if f[0].eq_ignore_ascii_case("q") {
            ended = true;
            break;
        }
        if f[0] == "0" && f.len() == 1 {
            s += 1;
            if s >= names.len() {
                ended = true;
                break;
            }
            continue;
        }
        sections[s].push(Record { line: n, fields: f });
    }
    if !ended && s <= at("transformer") {
        return Err(rd.err(
            raw.lines().count(),
            format!("file ends inside the {} data section (no '0 / END OF ...' line)", names[s]),
        ));
    }

    let mut warnings = Vec::new();
    let mut skipped: BTreeMap<&str, usize> = BTreeMap::new();

    // Buses.
    let mut buses = Vec::new();
    let mut base_kv = HashMap::new();
    let mut isolated = Vec::new();
    for r in &sections[at("bus")] {
        let id = rd.bus_no(r, 0, "bus number I")?;
        let kv = rd.num_or(r, 2, "BASKV", 1.0)?;
        let ide = rd.int(r, 3, "IDE")?;
        let kind = match ide {
            1 => BusKind::Pq,
            2 => BusKind::Pv,
            3 => BusKind::Slack,
            4 => {
                isolated.push(id);
                continue;
            }
            _ => return Err(rd.err(r.line, format!("bus {id}: IDE = {ide} is not 1, 2, 3 or 4"))),
        };
        if base_kv.insert(id, if kv > 0.0 { kv } else { 1.0 }).is_some() {
            return Err(rd.err(r.line, format!("bus {id} is defined twice")));
        }
        buses.push(Bus { id, kind, base_kv: if kv > 0.0 { kv } else { 1.0 } });
    }
    if !isolated.is_empty() {
        skipped.insert("isolated bus (IDE = 4)", isolated.len());
    }
    let known = |r: &Record, b: u32, what: &str| -> Result<()> {
        if base_kv.contains_key(&b) {
            Ok(())
        } else {
            Err(rd.err(r.line, format!("{what} refers to bus {b}, which is not an in-service bus of the file")))
        }
    };

    // Loads.
    let mut loads = Vec::new();
    let mut shunts = Vec::new();
    let mut const_current = 0;
    for r in &sections[at("load")] {
        let bus = rd.bus_no(r, 0, "load bus I")?;
        known(r, bus, "load")?;
        if rd.int(r, 2, "STATUS")? == 0 {
            *skipped.entry("out-of-service load").or_default() += 1;
            continue;
        }
        let (pl, ql) = (rd.num(r, 5, "PL")?, rd.num(r, 6, "QL")?);
        let (ip, iq) = (rd.num_or(r, 7, "IP", 0.0)?, rd.num_or(r, 8, "IQ", 0.0)?);
        let (yp, yq) = (rd.num_or(r, 9, "YP", 0.0)?, rd.num_or(r, 10, "YQ", 0.0)?);
        if ip != 0.0 || iq != 0.0 {
            const_current += 1;
        }
        loads.push(Load { bus, p_mw: pl + ip, q_mvar: ql + iq });
        if yp != 0.0 || yq != 0.0 {
            // YQ is the reactive power drawn at 1 pu (inductive positive).
            shunts.push(Shunt { bus, g_mw: yp, b_mvar: -yq });
        }
    }
    if const_current > 0 {
        warnings.push(format!(
            "{raw_file}: {const_current} load(s) have constant-current parts (IP, IQ); they are added to the constant-power part in the power flow"
        ));
    }

    // Fixed shunts.
    for r in &sections[at("fixed shunt")] {
        let bus = rd.bus_no(r, 0, "shunt bus I")?;
        known(r, bus, "fixed shunt")?;
        if rd.int(r, 2, "STATUS")? == 0 {
            *skipped.entry("out-of-service fixed shunt").or_default() += 1;
            continue;
        }
        shunts.push(Shunt { bus, g_mw: rd.num(r, 3, "GL")?, b_mvar: rd.num(r, 4, "BL")? });
    }

    // Switched shunts: held at their initial susceptance BINIT (Mvar at
    // 1 pu), as ANDES reads them; PSS/E's power flow switches their blocks
    // to hold a voltage band, which this reader does not.
    let mut switched = 0;
    for r in &sections[at("switched shunt")] {
        let bus = rd.bus_no(r, 0, "switched shunt bus I")?;
        known(r, bus, "switched shunt")?;
        if rd.int(r, layout.swsh_stat, "STAT")? == 0 {
            *skipped.entry("out-of-service switched shunt").or_default() += 1;
            continue;
        }
        shunts.push(Shunt { bus, g_mw: 0.0, b_mvar: rd.num(r, layout.swsh_binit, "BINIT")? });
        switched += 1;
    }
    if switched > 0 {
        warnings.push(format!(
            "{raw_file}: {switched} switched shunt(s) held at their initial susceptance BINIT (not switched to hold a voltage band)"
        ));
    }

    // Generators (G1..Gn in record order of the in-service ones).
    let mut gens: Vec<(Generator, usize)> = Vec::new();
    let l = &layout;
    for r in &sections[at("generator")] {
        let bus = rd.bus_no(r, 0, "generator bus I")?;
        known(r, bus, "generator")?;
        let id = rd.text(r, 1);
        let stat = rd.int(r, l.gen_stat, "STAT")?;
        if stat == 0 {
            *skipped.entry("out-of-service generator").or_default() += 1;
            continue;
        }
        let mbase = rd.num(r, l.gen_mbase, "MBASE")?;
        if mbase < 0.0 {
            return Err(
                rd.err(r.line, format!("generator at bus {bus} id '{id}': MBASE = {mbase} MVA must not be negative"))
            );
        }
        // PSS/E: MBASE 0 (or blank) means the system base SBASE.
        let mbase = if mbase > 0.0 { mbase } else { sbase };
        let zx = rd.num(r, l.gen_zx, "ZX")?;
        if zx <= 0.0 {
            return Err(rd.err(
                r.line,
                format!(
                    "generator at bus {bus} id '{id}': ZX = {zx} pu must be positive (the machine's source reactance)"
                ),
            ));
        }
        if rd.num(r, l.gen_zr, "ZR")? < 0.0 {
            return Err(rd.err(r.line, format!("generator at bus {bus} id '{id}': ZR must not be negative")));
        }
        let ireg = rd.int(r, 7, "IREG")?;
        if ireg != 0 && ireg != bus as i64 {
            return Err(rd.err(
                r.line,
                format!(
                    "generator at bus {bus} id '{id}' regulates remote bus {ireg} (IREG); remote voltage regulation is not modelled: set IREG = 0 to regulate its own terminal"
                ),
            ));
        }
        let name = format!("G{}", gens.len() + 1);
        gens.push((
            Generator {
                name,
                bus,
                machine_id: if id.is_empty() { "1".into() } else { id },
                p_mw: rd.num(r, 2, "PG")?,
                vset_pu: rd.num(r, 6, "VS")?,
                mbase_mva: mbase,
                h_s: 0.0,
                d_pu_m: 0.0,
                ra_pu_m: rd.num(r, l.gen_zr, "ZR")?,
                x_dp_pu_m: rd.num(r, l.gen_zx, "ZX")?,
                q_mvar: Some(rd.num(r, 3, "QG")?),
                q_max_mvar: Some(rd.num(r, 4, "QT")?),
                q_min_mvar: Some(rd.num(r, 5, "QB")?),
                // Machine data from the DYR records.
                ..Default::default()
            },
            r.line,
        ));
    }

    // Branches.
    let mut branches = Vec::new();
    for r in &sections[at("branch")] {
        let from = rd.bus_no(r, 0, "branch bus I")?;
        let to = rd.bus_no(r, 1, "branch bus J")?;
        let ckt = rd.text(r, 2);
        let what = format!("branch {from}-{to}");
        known(r, from, &what)?;
        known(r, to, &what)?;
        if rd.int(r, l.branch_st, "ST")? == 0 {
            *skipped.entry("out-of-service branch").or_default() += 1;
            continue;
        }
        let g0 = l.branch_gi;
        let (gi, bi, gj, bj) = (
            rd.num_or(r, g0, "GI", 0.0)?,
            rd.num_or(r, g0 + 1, "BI", 0.0)?,
            rd.num_or(r, g0 + 2, "GJ", 0.0)?,
            rd.num_or(r, g0 + 3, "BJ", 0.0)?,
        );
        for (b, g, bb) in [(from, gi, bi), (to, gj, bj)] {
            if g != 0.0 || bb != 0.0 {
                shunts.push(Shunt { bus: b, g_mw: g * sbase, b_mvar: bb * sbase });
            }
        }
        let (br, bx) = (rd.num(r, 3, "R")?, rd.num(r, 4, "X")?);
        if br == 0.0 && bx == 0.0 {
            return Err(rd.err(r.line, format!("branch {from}-{to}: R = 0 and X = 0 (a branch needs an impedance)")));
        }
        if br < 0.0 {
            return Err(rd.err(r.line, format!("branch {from}-{to}: R = {br} must not be negative")));
        }
        if from == to {
            return Err(rd.err(r.line, format!("branch {from}-{to}: joins a bus to itself")));
        }
        branches.push(Branch {
            from,
            to,
            r_pu: br,
            x_pu: bx,
            b_pu: rd.num(r, 5, "B")?,
            tap: 1.0,
            shift_deg: 0.0,
            ckt: if ckt.is_empty() { "1".into() } else { ckt },
        });
    }

    // Version 35's system switching devices (breakers, switches): a closed
    // one joins its buses as a branch of its reactance X, or of PSS/E's
    // zero-impedance threshold (THRSHZ, 0.0001 pu) when X is 0.
    if rev >= 35 {
        for r in &sections[at("system switching device")] {
            let from = rd.bus_no(r, 0, "switching device bus I")?;
            let to = rd.bus_no(r, 1, "switching device bus J")?;
            let what = format!("switching device {from}-{to}");
            known(r, from, &what)?;
            known(r, to, &what)?;
            if rd.int(r, 16, "STATUS")? == 0 {
                *skipped.entry("open system switching device").or_default() += 1;
                continue;
            }
            let x = rd.num_or(r, 3, "X", 0.0)?;
            branches.push(Branch {
                from,
                to,
                r_pu: 0.0,
                x_pu: if x.abs() > ZERO_IMPEDANCE_PU { x } else { ZERO_IMPEDANCE_PU },
                b_pu: 0.0,
                tap: 1.0,
                shift_deg: 0.0,
                ckt: {
                    let c = rd.text(r, 2);
                    if c.is_empty() { "1".into() } else { c }
                },
            });
        }
    }

    // Two- and three-winding transformers: four or five lines per record.
    let xf = &sections[at("transformer")];
    // Star-point buses of three-winding transformers: numbered after the
    // file's largest bus number.
    let mut next_star_id =
        buses.iter().map(|b| b.id).max().unwrap_or(0).max(isolated.iter().copied().max().unwrap_or(0)) + 1;
    let mut star_buses: Vec<Bus> = Vec::new();
    let mut three_winding = 0;
    let mut k = 0;
    while k < xf.len() {
        let r1 = &xf[k];
        let from = rd.bus_no(r1, 0, "transformer bus I")?;
        let to = rd.bus_no(r1, 1, "transformer bus J")?;
        let k3 = rd.int(r1, 2, "K")?;
        if k3 != 0 {
            // Three windings, five lines: a star of three two-winding
            // branches about a star-point bus of the program's own.
            let third =
                u32::try_from(k3.unsigned_abs()).map_err(|_| rd.err(r1.line, format!("K = {k3} is not a bus")))?;
            if k + 4 >= xf.len() {
                return Err(rd.err(
                    r1.line,
                    format!(
                        "transformer {from}-{to}-{third}: a three-winding record needs 5 lines, the section ends first"
                    ),
                ));
            }
            let lines5 = [r1, &xf[k + 1], &xf[k + 2], &xf[k + 3], &xf[k + 4]];
            k += 5;
            let what = format!("transformer {from}-{to}-{third}");
            for b in [from, to, third] {
                known(r1, b, &what)?;
            }
            let (cw, cz, cm) = (rd.int(r1, 4, "CW")?, rd.int(r1, 5, "CZ")?, rd.int(r1, 6, "CM")?);
            let stat = rd.int(r1, 11, "STAT")?;
            if stat == 0 {
                *skipped.entry("out-of-service transformer").or_default() += 1;
                continue;
            }
            if cm != 1 {
                return Err(rd.err(r1.line, format!("{what}: CM = {cm} is not supported (use 1)")));
            }
            let l2 = lines5[1];
            // Winding-pair impedances on the system base.
            let mut z = [(0.0, 0.0); 3];
            for (p, name) in [(0usize, "1-2"), (1, "2-3"), (2, "3-1")] {
                let (r, x) = (rd.num(l2, 3 * p, &format!("R{name}"))?, rd.num(l2, 3 * p + 1, &format!("X{name}"))?);
                z[p] = match cz {
                    1 => (r, x),
                    2 => {
                        let sb = rd.num(l2, 3 * p + 2, &format!("SBASE{name}"))?;
                        if sb <= 0.0 {
                            return Err(
                                rd.err(l2.line, format!("{what}: SBASE{name} = {sb} must be positive with CZ = 2"))
                            );
                        }
                        (r * sbase / sb, x * sbase / sb)
                    }
                    _ => return Err(rd.err(r1.line, format!("{what}: CZ = {cz} is not supported (use 1 or 2)"))),
                };
            }
            // The star: Z1 = (Z12 + Z31 - Z23) / 2, and around.
            let half = |a: (f64, f64), b: (f64, f64), c: (f64, f64)| ((a.0 + b.0 - c.0) / 2.0, (a.1 + b.1 - c.1) / 2.0);
            let zs = [half(z[0], z[2], z[1]), half(z[0], z[1], z[2]), half(z[1], z[2], z[0])];
            let star = next_star_id;
            next_star_id += 1;
            star_buses.push(Bus { id: star, kind: BusKind::Pq, base_kv: 1.0 });
            let (mag1, mag2) = (rd.num_or(r1, 7, "MAG1", 0.0)?, rd.num_or(r1, 8, "MAG2", 0.0)?);
            if mag1 != 0.0 || mag2 != 0.0 {
                shunts.push(Shunt { bus: from, g_mw: mag1 * sbase, b_mvar: mag2 * sbase });
            }
            let ckt = rd.text(r1, 3);
            // STAT 2, 3, 4: winding 2, 3, 1 out of service.
            let out = match stat {
                2 => Some(1),
                3 => Some(2),
                4 => Some(0),
                _ => None,
            };
            for (w, bus) in [from, to, third].into_iter().enumerate() {
                if out == Some(w) {
                    continue;
                }
                let lw = lines5[2 + w];
                let (wv, ang) =
                    (rd.num(lw, 0, &format!("WINDV{}", w + 1))?, rd.num_or(lw, 2, &format!("ANG{}", w + 1), 0.0)?);
                let t = match cw {
                    1 => wv,
                    2 => wv / base_kv[&bus],
                    3 => {
                        let nom = rd.num_or(lw, 1, &format!("NOMV{}", w + 1), 0.0)?;
                        wv * if nom > 0.0 { nom / base_kv[&bus] } else { 1.0 }
                    }
                    _ => return Err(rd.err(r1.line, format!("{what}: CW = {cw} is not 1, 2 or 3"))),
                };
                if t.is_nan() || t <= 0.0 {
                    return Err(rd.err(lw.line, format!("{what}: winding {} ratio {t} must be positive", w + 1)));
                }
                // A star impedance of (about) zero is PSS/E's zero-impedance
                // line: the threshold reactance stands in.
                let (r, x) = if zs[w].0.hypot(zs[w].1) < ZERO_IMPEDANCE_PU { (0.0, ZERO_IMPEDANCE_PU) } else { zs[w] };
                branches.push(Branch {
                    from: bus,
                    to: star,
                    r_pu: r,
                    x_pu: x,
                    b_pu: 0.0,
                    tap: t,
                    shift_deg: ang,
                    ckt: if ckt.is_empty() { "1".into() } else { ckt.clone() },
                });
            }
            three_winding += 1;
            continue;
        }
        if k + 3 >= xf.len() {
            return Err(
                rd.err(r1.line, format!("transformer {from}-{to}: record needs 4 lines, the section ends first"))
            );
        }
        let (r2, r3, r4) = (&xf[k + 1], &xf[k + 2], &xf[k + 3]);
        k += 4;
        let what = format!("transformer {from}-{to}");
        known(r1, from, &what)?;
        known(r1, to, &what)?;
        let ckt = rd.text(r1, 3);
        let (cw, cz, cm) = (rd.int(r1, 4, "CW")?, rd.int(r1, 5, "CZ")?, rd.int(r1, 6, "CM")?);
        let (mag1, mag2) = (rd.num_or(r1, 7, "MAG1", 0.0)?, rd.num_or(r1, 8, "MAG2", 0.0)?);
        let stat = rd.int(r1, 11, "STAT")?;
        if stat == 0 {
            *skipped.entry("out-of-service transformer").or_default() += 1;
            continue;
        }
        let (mut r, mut x) = (rd.num(r2, 0, "R1-2")?, rd.num(r2, 1, "X1-2")?);
        match cz {
            1 => {}
            2 => {
                let sb = rd.num(r2, 2, "SBASE1-2")?;
                if sb <= 0.0 {
                    return Err(rd.err(r2.line, format!("{what}: SBASE1-2 = {sb} must be positive with CZ = 2")));
                }
                r *= sbase / sb;
                x *= sbase / sb;
            }
            _ => {
                return Err(rd.err(r1.line, format!("{what}: CZ = {cz} is not supported (use 1 or 2)")));
            }
        }
        let (w1, ang) = (rd.num(r3, 0, "WINDV1")?, rd.num_or(r3, 2, "ANG1", 0.0)?);
        let w2 = rd.num(r4, 0, "WINDV2")?;
        let (t1, t2) = match cw {
            1 => (w1, w2),
            2 => (w1 / base_kv[&from], w2 / base_kv[&to]),
            3 => {
                let n1 = rd.num_or(r3, 1, "NOMV1", 0.0)?;
                let n2 = rd.num_or(r4, 1, "NOMV2", 0.0)?;
                let n1 = if n1 > 0.0 { n1 / base_kv[&from] } else { 1.0 };
                let n2 = if n2 > 0.0 { n2 / base_kv[&to] } else { 1.0 };
                (w1 * n1, w2 * n2)
            }
            _ => return Err(rd.err(r1.line, format!("{what}: CW = {cw} is not 1, 2 or 3"))),
        };
        if !(t1 > 0.0 && t2 > 0.0) {
            return Err(rd.err(r3.line, format!("{what}: winding ratios {t1}, {t2} must be positive")));
        }
        if cm != 1 {
            return Err(rd.err(r1.line, format!("{what}: CM = {cm} is not supported (use 1)")));
        }
        if mag1 != 0.0 || mag2 != 0.0 {
            shunts.push(Shunt { bus: from, g_mw: mag1 * sbase, b_mvar: mag2 * sbase });
        }
        // The winding-2 ratio moves to the impedance: z' = z t2^2, tap = t1/t2.
        branches.push(Branch {
            from,
            to,
            r_pu: r * t2 * t2,
            x_pu: x * t2 * t2,
            b_pu: 0.0,
            tap: t1 / t2,
            shift_deg: ang,
            ckt: if ckt.is_empty() { "1".into() } else { ckt },
        });
    }

    if three_winding > 0 {
        warnings.push(format!(
            "{raw_file}: {three_winding} three-winding transformer(s) modelled as three branches about a star-point bus each (buses {}..{}, added after the file's bus numbers)",
            star_buses.first().map(|b| b.id).unwrap_or(0),
            star_buses.last().map(|b| b.id).unwrap_or(0)
        ));
    }
    buses.extend(star_buses);
    // The sections after the transformers this reader does not model
    // (area, zone, owner, substation, inter-area transfer and multi-section
    // line grouping records carry no physics: the lines of a multi-section
    // line are branches already).
    let mut not_modelled: BTreeMap<&str, usize> = BTreeMap::new();
    for (i, name) in names.iter().enumerate().skip(at("transformer") + 1) {
        if matches!(
            *name,
            "area" | "zone" | "owner" | "substation" | "switched shunt" | "inter-area transfer" | "multi-section line"
        ) {
            continue;
        }
        if let Some(r) = sections[i].first() {
            if unmodelled == Unmodelled::Refuse {
                return Err(rd.err(
                    r.line,
                    format!("{name} data: not modelled by this plant (refused with --strict; without it the network is solved without them)"),
                ));
            }
            not_modelled.insert(name, sections[i].len());
        }
    }

    // Dynamic data.
    let dyr_controls = match dyr {
        Some((dyr, dyr_file)) => read_dyr(dyr, dyr_file, &mut gens, &mut warnings, unmodelled)?,
        None => Default::default(),
    };
    if !skipped.is_empty() {
        let list: Vec<String> = skipped.iter().map(|(k, n)| format!("{n} {k} record(s)")).collect();
        warnings.push(format!("{raw_file}: ignored: {}", list.join(", ")));
    }
    if !not_modelled.is_empty() {
        let list: Vec<String> = not_modelled.iter().map(|(k, n)| format!("{n} {k} record(s)")).collect();
        warnings.push(format!(
            "{raw_file}: not modelled, the network is solved without them: {} (--strict refuses them)",
            list.join(", ")
        ));
    }
    for (g, line) in gens.iter().filter(|_| dyr.is_some()) {
        let dyr_file = dyr.map(|d| d.1).unwrap_or_default();
        if g.h_s == 0.0 {
            return Err(PlantError::Parse {
                file: dyr_file.to_string(),
                line: 0,
                reason: format!(
                    "generator {} at bus {} (id '{}', {raw_file} line {line}) has no GENCLS, GENROU or GENSAL record",
                    g.name, g.bus, g.machine_id
                ),
            });
        }
    }
    // Buses marked PV without an in-service machine regulate nothing.
    let mut demoted = Vec::new();
    for b in &mut buses {
        if b.kind == BusKind::Pv && !gens.iter().any(|(g, _)| g.bus == b.id) {
            b.kind = BusKind::Pq;
            demoted.push(b.id.to_string());
        }
    }
    if !demoted.is_empty() {
        warnings.push(format!(
            "{raw_file}: PV bus(es) {} have no in-service generator and are solved as PQ",
            demoted.join(", ")
        ));
    }
    let case = Case {
        name: std::path::Path::new(raw_file)
            .file_stem()
            .map(|s| s.to_string_lossy().into_owned())
            .unwrap_or_else(|| "raw".into()),
        title,
        base_mva: sbase,
        frequency_hz: freq,
        bus: buses,
        load: loads,
        shunt: shunts,
        branch: branches,
        generator: gens.drain(..).map(|(g, _)| g).collect(),
        dyr_controls,
        dyr_file: dyr.map(|d| d.1.to_string()),
    };
    if dyr.is_some() {
        case.validate()?
    } else {
        case.validate_network()?
    };
    Ok((case, warnings))
}

/// Parse DYR records ("BUS 'MODEL' ID params... /", possibly over several
/// lines) and fill in the generators' dynamic data.
fn read_dyr(
    dyr: &str,
    file: &str,
    gens: &mut [(Generator, usize)],
    warnings: &mut Vec<String>,
    unmodelled: Unmodelled,
) -> Result<crate::controls::Controls> {
    let rd = Reader { file };
    let mut records: Vec<Record> = Vec::new();
    let mut cur: Option<Record> = None;
    for (i, line) in dyr.lines().enumerate() {
        if unclosed_quote(line) {
            return Err(rd.err(i + 1, "a quote opened on this line is not closed on it"));
        }
        let (body, ends) = match split_outside_quotes(line) {
            Some(pos) => (&line[..pos], true),
            None => (line, false),
        };
        let f = split_fields(body);
        if !f.is_empty() {
            cur.get_or_insert_with(|| Record { line: i + 1, fields: Vec::new() }).fields.extend(f);
        }
        if ends && let Some(r) = cur.take() {
            records.push(r);
        }
    }
    if let Some(r) = cur {
        return Err(rd.err(r.line, "record is not terminated by '/' before the end of the file"));
    }
    let mut unknown: BTreeMap<String, usize> = BTreeMap::new();
    let mut seen: HashMap<(u32, String), usize> = HashMap::new();
    let mut controls = crate::controls::Controls::default();
    let mut control_seen: HashMap<(u32, String, &str), usize> = HashMap::new();
    // Records whose first field is not a bus number are not PSS/E DYR
    // records (ANDES's shipped files add event records such as "Line
    // 'Toggle' Line_8 2.0 /"): listed in one warning, not run.
    let mut foreign: Vec<String> = Vec::new();
    for r in &records {
        if r.fields.first().is_some_and(|f| f.parse::<f64>().is_err()) {
            if unmodelled == Unmodelled::Refuse {
                return Err(rd.err(
                    r.line,
                    format!(
                        "'{}': not a PSS/E DYR record (its first field is not a bus number); refused with --strict",
                        r.fields.iter().take(3).cloned().collect::<Vec<_>>().join(" ")
                    ),
                ));
            }
            foreign.push(format!(
                "line {}: {}",
                r.line,
                r.fields.iter().take(3).cloned().collect::<Vec<_>>().join(" ")
            ));
            continue;
        }
        let bus = rd.bus_no(r, 0, "bus")?;
        let model = rd.text(r, 1).to_ascii_uppercase();
        let id = rd.text(r, 2);
        if matches!(
            model.as_str(),
            "IEEET1"
                | "IEEET2"
                | "IEEEX1"
                | "ESDC1A"
                | "ESDC2A"
                | "EXDC2"
                | "SEXS"
                | "SCRX"
                | "EXST1"
                | "ESST1A"
                | "ESST3A"
                | "ESST4B"
                | "ESAC1A"
                | "EXAC1"
                | "TGOV1"
                | "GAST"
                | "IEEEG1"
                | "HYGOV"
                | "IEESGO"
                | "GGOV1"
                | "IEEEST"
                | "ST2CUT"
                | "STAB2A"
                | "PSS2A"
                | "PSS2B"
                | "IEEEVC"
        ) {
            let role = match model.as_str() {
                "IEEET1" | "IEEET2" | "IEEEX1" | "ESDC1A" | "ESDC2A" | "EXDC2" | "SEXS" | "SCRX" | "EXST1"
                | "ESST1A" | "ESST3A" | "ESST4B" | "ESAC1A" | "EXAC1" => "an exciter",
                "TGOV1" | "GAST" | "IEEEG1" | "HYGOV" | "IEESGO" | "GGOV1" => "a governor",
                "IEEEVC" => "a load compensator",
                _ => "a stabilizer",
            };
            let g = gens.iter().position(|(g, _)| g.bus == bus && g.machine_id == id).ok_or_else(|| {
                rd.err(r.line, format!("{model} for bus {bus} id '{id}': there is no in-service generator with that bus and id in the RAW file"))
            })?;
            if let Some(prev) = control_seen.insert((bus, id.clone(), role), r.line) {
                return Err(
                    rd.err(r.line, format!("generator at bus {bus} id '{id}' already has {role} (line {prev})"))
                );
            }
            let names: &[&str] = match model.as_str() {
                "IEEET1" => &crate::controls::Ieeet1::FIELDS,
                "ESDC1A" | "ESDC2A" | "EXDC2" | "IEEEX1" => &crate::controls::Esdc1a::FIELDS,
                "IEEET2" => &crate::controls::Ieeet2::FIELDS,
                "SEXS" => &crate::controls::Sexs::FIELDS,
                "SCRX" => &crate::controls::Scrx::FIELDS,
                "EXST1" => &crate::controls::Exst1::FIELDS,
                "ESST1A" => &crate::controls::Esst1a::RECORD,
                "ESST3A" => &crate::controls::Esst3a::FIELDS,
                "TGOV1" => &crate::controls::Tgov1::FIELDS,
                "GAST" => &crate::controls::Gast::FIELDS,
                "IEEEG1" => &crate::controls::Ieeeg1::RECORD,
                "HYGOV" => &crate::controls::Hygov::FIELDS,
                "STAB2A" => &crate::controls::Stab2a::FIELDS,
                "ESST4B" => &crate::controls::Esst4b::FIELDS,
                "PSS2A" => &crate::controls::Pss2a::RECORD,
                "PSS2B" => &crate::controls::Pss2a::PSS2B_RECORD,
                "ESAC1A" => &crate::controls::Esac1a::FIELDS,
                "EXAC1" => &crate::controls::Esac1a::EXAC1_FIELDS,
                "IEEEVC" => &crate::controls::Ieeevc::FIELDS,
                "IEESGO" => &crate::controls::Ieesgo::FIELDS,
                "GGOV1" => &crate::controls::Ggov1::RECORD,
                "ST2CUT" => &crate::controls::St2cut::RECORD,
                _ => &crate::controls::Ieeest::RECORD,
            };
            if r.fields.len() < 3 + names.len() {
                return Err(rd.err(
                    r.line,
                    format!("{model} at bus {bus}: {} fields, {} expected", r.fields.len(), 3 + names.len()),
                ));
            }
            let mut v = Vec::with_capacity(names.len());
            for (i, n) in names.iter().enumerate() {
                let x = rd.num(r, 3 + i, n)?;
                if x.abs() > MAX_MACHINE_PARAMETER {
                    return Err(rd.err(r.line, format!("{model} at bus {bus}: {n} = {x:e} is implausibly large")));
                }
                v.push(x);
            }
            use crate::controls::{
                Esdc1a, Esst1a, Esst3a, Exciter, Exst1, Gast, Governor, Hygov, Ieeeg1, Ieeest, Scrx, Sexs, St2cut,
                Stabilizer, Tgov1,
            };
            let checked = match model.as_str() {
                "IEEET1" => {
                    let e = crate::controls::Ieeet1::from_constants(&v);
                    let ok = e.validate();
                    controls.exciters.push((g, Exciter::Ieeet1(e)));
                    ok
                }
                "IEEET2" => {
                    let e = crate::controls::Ieeet2::from_constants(&v);
                    let ok = e.validate();
                    controls.exciters.push((g, Exciter::Ieeet2(e)));
                    ok
                }
                "ESDC1A" | "ESDC2A" | "EXDC2" | "IEEEX1" => {
                    let e = Esdc1a::from_constants(&v, model == "ESDC2A" || model == "EXDC2");
                    let ok = e.validate();
                    controls.exciters.push((
                        g,
                        match model.as_str() {
                            "EXDC2" => Exciter::Exdc2(e),
                            "IEEEX1" => Exciter::Ieeex1(e),
                            _ => Exciter::Esdc1a(e),
                        },
                    ));
                    ok
                }
                "EXST1" => {
                    let e = Exst1::from_constants(&v);
                    let ok = e.validate();
                    controls.exciters.push((g, Exciter::Exst1(e)));
                    ok
                }
                "ESST1A" => {
                    if !matches!(v[0], 1.0..=3.0) || v[0].fract() != 0.0 {
                        return Err(rd.err(r.line, format!("ESST1A at bus {bus}: UEL = {} must be 1, 2 or 3", v[0])));
                    }
                    if v[1] != 1.0 && v[1] != 2.0 {
                        return Err(rd.err(
                            r.line,
                            format!(
                                "ESST1A at bus {bus}: VOS = {} must be 1 (stabilizer at the voltage error) or 2 (after the regulator)",
                                v[1]
                            ),
                        ));
                    }
                    let e = Esst1a::from_constants(v[1], &v[2..]);
                    let ok = e.validate();
                    controls.exciters.push((g, Exciter::Esst1a(e)));
                    ok
                }
                "ESST3A" => {
                    let e = Esst3a::from_constants(&v);
                    let ok = e.validate();
                    controls.exciters.push((g, Exciter::Esst3a(e)));
                    ok
                }
                "SEXS" => {
                    let e = Sexs::from_constants(&v);
                    let ok = e.validate();
                    controls.exciters.push((g, Exciter::Sexs(e)));
                    ok
                }
                "SCRX" => {
                    if v[6] != 0.0 && v[6] != 1.0 {
                        return Err(rd.err(
                            r.line,
                            format!("SCRX at bus {bus}: CSWITCH = {} must be 0 (bus fed) or 1 (solid fed)", v[6]),
                        ));
                    }
                    let e = Scrx::from_constants(&v);
                    let ok = e.validate();
                    controls.exciters.push((g, Exciter::Scrx(e)));
                    ok
                }
                "TGOV1" => {
                    let t = Tgov1::from_constants(&v);
                    let ok = t.validate();
                    controls.governors.push((g, Governor::Tgov1(t)));
                    ok
                }
                "ESST4B" => {
                    let e = crate::controls::Esst4b::from_constants(&v);
                    let ok = e.validate();
                    controls.exciters.push((g, Exciter::Esst4b(e)));
                    ok
                }
                "ESAC1A" | "EXAC1" => {
                    let e = if model == "EXAC1" {
                        crate::controls::Esac1a::from_exac1_constants(&v)
                    } else {
                        crate::controls::Esac1a::from_constants(&v)
                    };
                    let ok = e.validate();
                    controls.exciters.push((g, if model == "EXAC1" { Exciter::Exac1(e) } else { Exciter::Esac1a(e) }));
                    ok
                }
                "PSS2A" | "PSS2B" => {
                    for (code, busr, names) in [(v[0], v[1], ("ICS1", "REMBUS1")), (v[2], v[3], ("ICS2", "REMBUS2"))] {
                        if busr != 0.0 && busr != bus as f64 {
                            return Err(rd.err(
                                r.line,
                                format!(
                                    "{model} at bus {bus}: {} = {busr} (a remote bus's signal) is not modelled: use 0",
                                    names.1
                                ),
                            ));
                        }
                        if code.fract() != 0.0 || !(0.0..=6.0).contains(&code) {
                            return Err(rd.err(
                                r.line,
                                format!("{model} at bus {bus}: {} = {code} is not an input code (0 to 6)", names.0),
                            ));
                        }
                    }
                    for (x, name) in [(v[4], "M"), (v[5], "N")] {
                        if x.fract() != 0.0 || !(0.0..=8.0).contains(&x) {
                            return Err(rd.err(
                                r.line,
                                format!("{model} at bus {bus}: {name} = {x} must be a whole number from 0 to 8"),
                            ));
                        }
                    }
                    let (modes, m, n) = ([v[0] as u8, v[2] as u8], v[4] as u8, v[5] as u8);
                    let p = if model == "PSS2B" {
                        crate::controls::Pss2a::from_pss2b_constants(modes, m, n, &v[6..])
                    } else {
                        crate::controls::Pss2a::from_constants(modes, m, n, &v[6..])
                    };
                    let ok = p.validate();
                    controls.stabilizers.push((g, Stabilizer::Pss2a(p)));
                    ok
                }
                "IEEEVC" => {
                    let c = crate::controls::Ieeevc::from_constants(&v);
                    let ok = c.validate();
                    controls.compensators.push((g, c));
                    ok
                }
                "STAB2A" => {
                    let p = crate::controls::Stab2a::from_constants(&v);
                    let ok = p.validate();
                    controls.stabilizers.push((g, Stabilizer::Stab2a(p)));
                    ok
                }
                "GGOV1" => {
                    if !matches!(v[0], -2.0 | -1.0 | 0.0 | 1.0) {
                        return Err(
                            rd.err(r.line, format!("GGOV1 at bus {bus}: RSELECT = {} must be 1, 0, -1 or -2", v[0]))
                        );
                    }
                    if v[1] != 0.0 && v[1] != 1.0 {
                        return Err(rd.err(r.line, format!("GGOV1 at bus {bus}: FLAG = {} must be 0 or 1", v[1])));
                    }
                    let mbase = gens[g].0.mbase_mva;
                    let t = crate::controls::Ggov1::from_constants(v[0] as i8, v[1] == 1.0, &v[2..], mbase);
                    let ok = t.validate();
                    controls.governors.push((g, Governor::Ggov1(t)));
                    ok
                }
                "IEESGO" => {
                    let t = crate::controls::Ieesgo::from_constants(&v);
                    let ok = t.validate();
                    controls.governors.push((g, Governor::Ieesgo(t)));
                    ok
                }
                "GAST" => {
                    let t = Gast::from_constants(&v);
                    let ok = t.validate();
                    controls.governors.push((g, Governor::Gast(t)));
                    ok
                }
                "IEEEG1" => {
                    if v[0] != 0.0 || v[1] != 0.0 {
                        return Err(rd.err(
                            r.line,
                            format!(
                                "IEEEG1 at bus {bus}: JBUS = {}, M = {}: a cross-compound unit (a second machine for the low-pressure output) is not modelled: use JBUS = 0, M = 0 (both outputs on this machine)",
                                v[0], v[1]
                            ),
                        ));
                    }
                    let t = Ieeeg1::from_constants(&v[2..]);
                    let ok = t.validate();
                    controls.governors.push((g, Governor::Ieeeg1(t)));
                    ok
                }
                "HYGOV" => {
                    let t = Hygov::from_constants(&v);
                    let ok = t.validate();
                    controls.governors.push((g, Governor::Hygov(t)));
                    ok
                }
                "ST2CUT" => {
                    for (mode, busr, names) in [(v[0], v[1], ("MODE", "BUSR")), (v[2], v[3], ("MODE2", "BUSR2"))] {
                        if busr != 0.0 && busr != bus as f64 {
                            return Err(rd.err(
                                r.line,
                                format!(
                                    "ST2CUT at bus {bus}: {} = {busr} (a remote bus's signal) is not modelled: use 0",
                                    names.1
                                ),
                            ));
                        }
                        if mode.fract() != 0.0 || !(0.0..=255.0).contains(&mode) {
                            return Err(rd.err(
                                r.line,
                                format!("ST2CUT at bus {bus}: {} = {mode} is not an input code", names.0),
                            ));
                        }
                    }
                    let p = St2cut::from_constants([v[0] as u8, v[2] as u8], &v[4..]);
                    let ok = p.validate();
                    controls.stabilizers.push((g, Stabilizer::St2cut(p)));
                    ok
                }
                _ => {
                    if v[1] != 0.0 && v[1] != bus as f64 {
                        return Err(rd.err(
                            r.line,
                            format!(
                                "IEEEST at bus {bus}: BUSR = {} (a remote bus's signal) is not modelled: use 0",
                                v[1]
                            ),
                        ));
                    }
                    if v[0].fract() != 0.0 || !(0.0..=255.0).contains(&v[0]) {
                        return Err(
                            rd.err(r.line, format!("IEEEST at bus {bus}: MODE = {} is not an input code", v[0]))
                        );
                    }
                    let p = Ieeest::from_constants(v[0] as u8, &v[2..]);
                    let ok = p.validate();
                    controls.stabilizers.push((g, Stabilizer::Ieeest(p)));
                    ok
                }
            };
            checked.map_err(|e| rd.err(r.line, format!("{model} at bus {bus}: {}: {}", e.field, e.reason)))?;
            continue;
        }
        if !matches!(model.as_str(), "GENCLS" | "GENROU" | "GENSAL") {
            if unmodelled == Unmodelled::Refuse {
                return Err(rd.err(
                    r.line,
                    format!(
                        "{model} at bus {bus} id '{id}': a model this plant does not run (without --strict it is ignored and {} stands in)",
                        stand_in(&model)
                    ),
                ));
            }
            *unknown.entry(model).or_default() += 1;
            continue;
        }
        let g = gens
            .iter_mut()
            .find(|(g, _)| g.bus == bus && g.machine_id == id)
            .ok_or_else(|| rd.err(r.line, format!("{model} for bus {bus} id '{id}': there is no in-service generator with that bus and id in the RAW file")))?;
        if let Some(prev) = seen.insert((bus, id.clone()), r.line) {
            return Err(
                rd.err(r.line, format!("generator at bus {bus} id '{id}' already has a machine model (line {prev})"))
            );
        }
        let g = &mut g.0;
        let p = |i: usize, name: &str| -> Result<f64> {
            let v = rd.num(r, i, name)?;
            if v < 0.0 {
                return Err(rd.err(r.line, format!("{model} at bus {bus}: {name} = {v} must not be negative")));
            }
            // No machine constant (seconds, per unit) comes near this: a
            // value beyond it is a typing error, not a machine.
            if v > MAX_MACHINE_PARAMETER {
                return Err(rd.err(
                    r.line,
                    format!(
                        "{model} at bus {bus}: {name} = {v:e} is implausibly large (at most {MAX_MACHINE_PARAMETER:e})"
                    ),
                ));
            }
            Ok(v)
        };
        let need = match model.as_str() {
            "GENCLS" => 5,
            "GENROU" => 17,
            _ => 15,
        };
        if r.fields.len() < need {
            return Err(rd.err(r.line, format!("{model} at bus {bus}: {} fields, {need} expected", r.fields.len())));
        }
        match model.as_str() {
            "GENCLS" => {
                g.h_s = p(3, "H")?;
                g.d_pu_m = p(4, "D")?;
            }
            "GENROU" => {
                g.t_d0p_s = Some(p(3, "T'do")?);
                g.t_q0p_s = Some(p(5, "T'qo")?);
                g.h_s = p(7, "H")?;
                g.d_pu_m = p(8, "D")?;
                g.x_d_pu_m = Some(p(9, "Xd")?);
                g.x_q_pu_m = Some(p(10, "Xq")?);
                g.x_dp_pu_m = p(11, "X'd")?;
                g.x_qp_pu_m = Some(p(12, "X'q")?);
                g.t_d0pp_s = Some(p(4, "T''do")?);
                g.t_q0pp_s = Some(p(6, "T''qo")?);
                g.x_dpp_pu_m = Some(p(13, "X''d")?);
                g.x_l_pu_m = Some(p(14, "Xl")?);
                g.s10 = Some(p(15, "S(1.0)")?);
                g.s12 = Some(p(16, "S(1.2)")?);
                g.check_subtransient().map_err(|why| rd.err(r.line, format!("GENROU at bus {bus}: {why}")))?;
            }
            _ => {
                g.t_d0p_s = Some(p(3, "T'do")?);
                g.t_q0p_s = Some(0.0);
                g.h_s = p(6, "H")?;
                g.d_pu_m = p(7, "D")?;
                g.x_d_pu_m = Some(p(8, "Xd")?);
                let xq = p(9, "Xq")?;
                g.x_q_pu_m = Some(xq);
                g.x_dp_pu_m = p(10, "X'd")?;
                g.x_qp_pu_m = Some(xq);
                g.t_d0pp_s = Some(p(4, "T''do")?);
                g.t_q0pp_s = Some(p(5, "T''qo")?);
                g.x_dpp_pu_m = Some(p(11, "X''d")?);
                g.x_l_pu_m = Some(p(12, "Xl")?);
                g.s10 = Some(p(13, "S(1.0)")?);
                g.s12 = Some(p(14, "S(1.2)")?);
                g.check_subtransient().map_err(|why| rd.err(r.line, format!("GENSAL at bus {bus}: {why}")))?;
            }
        }
        if g.h_s == 0.0 {
            return Err(rd.err(r.line, format!("{model} at bus {bus}: H = 0; a machine needs inertia")));
        }
    }
    if !unknown.is_empty() {
        let list: Vec<String> = unknown.iter().map(|(k, n)| format!("{n} {k} ({})", stand_in(k))).collect();
        warnings.push(format!(
            "{file}: dynamic models not modelled, ignored (what stands in for each): {} (--strict refuses them)",
            list.join(", ")
        ));
    }
    if !foreign.is_empty() {
        warnings.push(format!(
            "{file}: {} record(s) that are not PSS/E DYR records (their first field is not a bus number; ANDES writes events so) ignored: {}",
            foreign.len(),
            foreign.join("; ")
        ));
    }
    Ok(controls)
}

/// Position of the first '/' outside quotes.
fn split_outside_quotes(line: &str) -> Option<usize> {
    let mut q = false;
    for (i, c) in line.char_indices() {
        match c {
            '\'' | '"' => q = !q,
            '/' if !q => return Some(i),
            _ => {}
        }
    }
    None
}

#[cfg(test)]
mod tests {
    use super::split_fields;

    #[test]
    fn fields_split_on_commas_blanks_and_quotes() {
        assert_eq!(split_fields("1,'BUS 1   ', 345.0,1 / comment"), vec!["1", "BUS 1", "345.0", "1"]);
        assert_eq!(split_fields("39 'GENCLS' 1 10.0 0.0 /"), vec!["39", "GENCLS", "1", "10.0", "0.0"]);
        assert_eq!(split_fields("1, ,3"), vec!["1", "", "3"]);
        assert_eq!(split_fields("0 / END OF BUS DATA"), vec!["0"]);
    }
}
