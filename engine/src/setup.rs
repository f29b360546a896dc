//! What every participant derives, identically, from the scenario and
//! the case: timing, events, the analysis (bounds, areas, gains), the
//! links and their routes, and each generator's law.

use crate::error::Error;
use crate::scenario::{JitterKind, LinkKind, Scenario};
use comm_emulator::{
    Attack, Chance, Corrupt, DelayModel, DelayTrace, DistTable, Dos, Flood, Jitter, LinkSpec, Loss, OpportunityTrace,
    Rate, Reorder, Tampering, Window,
};
use controllers::agent::{AreaSetup, Law, Route};
use controllers::areas::{Areas, spectral_areas};
use controllers::assign::LinkDelay;
use controllers::coupling::{PhysicalCoupling, coupling_weights, delay_bounds, smallest_bound};
use controllers::em_wave::{EmParams, METRES_PER_MILE};
use controllers::pfl;
use plant_sim::events::FaultSpec;
use plant_sim::{Case, MachineModel, PlantConfig};
use std::collections::HashMap;
use std::sync::Arc;

pub fn model_of(s: &Scenario) -> MachineModel {
    match s.model.as_str() {
        "classical" => MachineModel::Classical,
        "dyr" => MachineModel::Dyr,
        _ => MachineModel::TwoAxis,
    }
}

fn parse_trip(t: &str) -> Result<Option<(u32, u32, Option<String>)>, Error> {
    if t.trim().is_empty() {
        return Ok(None);
    }
    crate::scenario::parse_branch(t, "fault.trip").map(Some)
}

/// The fault of a scenario, if any.
pub fn fault_of(s: &Scenario) -> Result<Option<FaultSpec>, Error> {
    let f = &s.fault;
    if f.case > 0 {
        let mut spec = FaultSpec::table_ii(f.case as usize).map_err(|e| Error::Scenario(format!("fault.case: {e}")))?;
        spec.r_pu = f.r_pu;
        spec.x_pu = f.x_pu;
        return Ok(Some(spec));
    }
    if f.bus == 0 {
        return Ok(None);
    }
    Ok(Some(FaultSpec {
        bus: f.bus,
        trip: parse_trip(&f.trip)?,
        fault_at_s: f.at_s,
        clear_at_s: f.clear_s,
        r_pu: f.r_pu,
        x_pu: f.x_pu,
    }))
}

/// Bytes of one message on the wire before the rate's overhead: every
/// link's message carries one record (shared_types::Record: link, kind,
/// generator and version as u32, the sample tick as u64, four f64 values).
pub const MESSAGE_BYTES: u32 = std::mem::size_of::<shared_types::Record>() as u32;

/// The field bits (shared_types::injection::field) of value names.
pub fn field_bits(names: &[String]) -> Result<u32, String> {
    let all = shared_types::injection::field::NAMES;
    names.iter().try_fold(0, |bits, n| match all.iter().find(|(w, _)| w == n) {
        Some((_, b)) => Ok(bits | b),
        None => {
            let words: Vec<&str> = all.iter().map(|(w, _)| *w).collect();
            Err(format!("'{n}' is not a value name ({})", words.join(", ")))
        }
    })
}

/// The values of a link's records (in the record's order) that field
/// `bits` name, as the tamperer's mask; 0 names all of them.
pub fn record_fields(link: &str, bits: u32) -> Result<u8, String> {
    use shared_types::injection::field::*;
    let own: &[(&str, u32)] = match link.split(':').next().unwrap_or("") {
        "meas" | "relay" => &[("delta_rad", DELTA_RAD), ("omega_pu", OMEGA_PU), ("eqp_pu", EQP_PU), ("edp_pu", EDP_PU)],
        "cmd" => &[("u_pu", U_PU)],
        "ref" => &[("omega_hat_pu", OMEGA_HAT_PU)],
        _ => return Err("a status link carries no values to attack".into()),
    };
    if bits == 0 {
        return Ok((1u8 << own.len()) - 1);
    }
    let theirs: Vec<&str> = own.iter().map(|(n, _)| *n).collect();
    if let Some((n, _)) = NAMES.iter().find(|(_, b)| bits & b != 0 && !own.iter().any(|(_, o)| o == b)) {
        return Err(format!("its records have no field '{n}' (they have {})", theirs.join(", ")));
    }
    Ok(own.iter().enumerate().filter(|(_, (_, b))| bits & b != 0).fold(0, |m, (i, _)| m | (1 << i)))
}

/// netem tables read so far, by path (each file read once per set-up).
type Tables = HashMap<String, Arc<DistTable>>;

/// Traces read so far, by (path, looped).
#[derive(Default)]
struct Traces {
    delay: HashMap<(String, bool), Arc<DelayTrace>>,
    bandwidth: HashMap<(String, bool), Arc<OpportunityTrace>>,
}

fn read_file(key: &str, path: &str) -> Result<String, Error> {
    std::fs::read_to_string(path).map_err(|e| Error::Scenario(format!("{key} = '{path}': {e}")))
}

/// A trace file (read once per set-up, by path and looping), which must
/// cover the run unless it loops; errors name `key` (and the file's line).
fn load_trace<T>(
    path: &str,
    looped: bool,
    key: &str,
    run_s: f64,
    cache: &mut HashMap<(String, bool), Arc<T>>,
    parse: fn(&str, &str, bool) -> Result<T, comm_emulator::TraceError>,
    covers_s: fn(&T) -> f64,
) -> Result<Option<Arc<T>>, Error> {
    if path.is_empty() {
        return Ok(None);
    }
    let id = (path.to_string(), looped);
    if let Some(t) = cache.get(&id) {
        return Ok(Some(t.clone()));
    }
    let text = read_file(key, path)?;
    let t = Arc::new(parse(&text, path, looped).map_err(|e| Error::Scenario(format!("{key}: {e}")))?);
    if covers_s(&t) < run_s {
        return Err(Error::Scenario(format!(
            "{key} = '{path}' covers {} s and the run lasts {run_s} s: set {}_loop = true or shorten the run",
            covers_s(&t),
            key.rsplit('.').next().unwrap_or(key)
        )));
    }
    cache.insert(id, t.clone());
    Ok(Some(t))
}

/// A link's delay trace (`delay_trace`).
fn delay_trace_of(
    l: &crate::scenario::Links,
    key: &str,
    run_s: f64,
    traces: &mut Traces,
) -> Result<Option<Arc<DelayTrace>>, Error> {
    load_trace(
        &l.delay_trace,
        l.delay_trace_loop,
        key,
        run_s,
        &mut traces.delay,
        DelayTrace::parse,
        DelayTrace::covers_s,
    )
}

/// A link's Mahimahi trace (`bandwidth_trace`).
fn bandwidth_trace_of(
    l: &crate::scenario::Links,
    key: &str,
    run_s: f64,
    traces: &mut Traces,
) -> Result<Option<Arc<OpportunityTrace>>, Error> {
    load_trace(
        &l.bandwidth_trace,
        l.bandwidth_trace_loop,
        key,
        run_s,
        &mut traces.bandwidth,
        OpportunityTrace::parse,
        OpportunityTrace::covers_s,
    )
}

fn jitter_of(l: &crate::scenario::Links, key: &str, tables: &mut Tables) -> Result<Jitter, Error> {
    let j = l.jitter_ms * 1e-3;
    Ok(match l.jitter_kind() {
        JitterKind::Uniform => Jitter::Uniform { jitter_s: j },
        JitterKind::Normal => Jitter::Normal { jitter_s: j },
        JitterKind::Pareto => Jitter::Pareto { jitter_s: j },
        JitterKind::ParetoNormal => Jitter::ParetoNormal { jitter_s: j },
        JitterKind::Table => {
            let path = l.jitter_table_path().unwrap_or_default().to_string();
            let table = match tables.get(&path) {
                Some(t) => t.clone(),
                None => {
                    let text = std::fs::read_to_string(&path)
                        .map_err(|e| Error::Scenario(format!("{key} = 'dist:{path}': {e}")))?;
                    let t =
                        Arc::new(DistTable::parse(&text, &path).map_err(|e| Error::Scenario(format!("{key}: {e}")))?);
                    tables.insert(path, t.clone());
                    t
                }
            };
            Jitter::Table { jitter_s: j, table }
        }
        JitterKind::None => Jitter::None,
    })
}

/// The loss model of a link's keys: `loss_state` (netem's 4-state model)
/// before `ge_*` (Gilbert-Elliott) before `loss` (random), when more than
/// one is set.
fn loss_of(l: &crate::scenario::Links) -> Loss {
    if let Some([p13, p31, p32, p23, p14]) = l.four_state() {
        Loss::FourState { p13, p31, p32, p23, p14 }
    } else if l.ge_p > 0.0 || l.ge_r > 0.0 || l.ge_loss_good > 0.0 || l.ge_loss_bad > 0.0 {
        Loss::GilbertElliott { p: l.ge_p, r: l.ge_r, loss_good: l.ge_loss_good, loss_bad: l.ge_loss_bad }
    } else if l.loss > 0.0 {
        Loss::Bernoulli { p: l.loss, correlation: l.loss_correlation }
    } else {
        Loss::None
    }
}

/// Every link's emulator model, route and resolved `[links]` keys.
type BuiltLinks = (Vec<LinkSpec>, Vec<Route>, Vec<crate::scenario::Links>);

/// The links of the scenario's control architecture (which, where, and
/// what each delay is made of: `controllers::assign`), each with its
/// channel model: `[links]`, then every `[[link]]` rule that selects it,
/// in order. A rule that selects nothing is an error naming it.
fn build_links(
    s: &Scenario,
    pc: &PhysicalCoupling,
    em: &EmParams,
    areas: &Areas,
    centre: usize,
) -> Result<BuiltLinks, Error> {
    let planned = s.control.assignment().links(&pc.names, areas, centre);
    let owned: Vec<String> = planned.iter().map(|l| l.name.clone()).collect();
    let names: Vec<&str> = owned.iter().map(String::as_str).collect();
    let mut models = vec![s.links.clone(); planned.len()];
    // Per rule, the links it picked (for naming a link's key in messages).
    let mut picks: Vec<Vec<bool>> = Vec::with_capacity(s.link_rules.len());
    for (i, rule) in s.link_rules.iter().enumerate() {
        let picked = select_by_rule(&rule.select, &names, &pc.names, areas)
            .map_err(|why| Error::Scenario(format!("link[{i}].select = '{}': {why}", rule.select)))?;
        if picked.is_empty() {
            return Err(Error::Scenario(format!(
                "link[{i}].select = '{}' selects no link of this scenario (links: {})",
                rule.select,
                names.join(", ")
            )));
        }
        let mut mask = vec![false; planned.len()];
        for l in picked {
            rule.apply(&mut models[l]);
            mask[l] = true;
        }
        picks.push(mask);
    }
    // Which key names a link's file in messages: the last rule that set it.
    let key_of = |l: usize, key: &str| {
        let sets = |r: &crate::scenario::LinkRule| match key {
            "jitter" => r.jitter.is_some(),
            "delay_trace" => r.delay_trace.is_some(),
            _ => r.bandwidth_trace.is_some(),
        };
        let picked_by = |i: usize| sets(&s.link_rules[i]) && picks[i][l];
        (0..s.link_rules.len())
            .rev()
            .find(|&i| picked_by(i))
            .map_or(format!("links.{key}"), |i| format!("link[{i}].{key}"))
    };
    let run_s = s.t_end_s;
    let mut tables = Tables::new();
    let mut traces = Traces::default();
    let mut specs = Vec::new();
    let mut routes = Vec::new();
    for (index, (l, m)) in planned.into_iter().zip(&models).enumerate() {
        let fibre_s = |i: usize, j: usize| {
            if i == j || m.link_kind() == LinkKind::Constant {
                0.0
            } else {
                em.equivalent_distance_miles(pc.z_pu(i, j)) * METRES_PER_MILE / m.fibre_speed_m_per_s
            }
        };
        let (d, act) = (m.delay_ms * 1e-3, m.actuation_delay_ms * 1e-3);
        let base_s = match l.delay {
            LinkDelay::Sensing { from, to } => fibre_s(from, to) + d,
            LinkDelay::Actuation { from, to } => fibre_s(from, to) + act,
            LinkDelay::Status => d,
        };
        specs.push(link_spec(l.name, base_s, m, &|key| key_of(index, key), run_s, &mut tables, &mut traces)?);
        routes.push(l.route);
    }
    Ok((specs, routes, models))
}

/// One link's channel model from its resolved `[links]` keys `m`, with
/// `base_s` its fixed delay; `key_of` names the key that set a file (for
/// messages), `run_s` the run's length (a trace must cover it or loop).
fn link_spec(
    name: String,
    base_s: f64,
    m: &crate::scenario::Links,
    key_of: &dyn Fn(&str) -> String,
    run_s: f64,
    tables: &mut Tables,
    traces: &mut Traces,
) -> Result<LinkSpec, Error> {
    // netem's limit counts every message held, the queue's none more.
    let queue_limit = if m.limit_is_netem() { u32::MAX } else { m.limit };
    Ok(LinkSpec {
        name,
        delay: DelayModel {
            base_s,
            jitter: jitter_of(m, &key_of("jitter"), tables)?,
            correlation: m.jitter_correlation,
            no_reorder: m.no_reorder,
        },
        loss: loss_of(m),
        duplicate: Chance { p: m.duplicate, correlation: m.duplicate_correlation },
        corrupt: Corrupt {
            chance: Chance { p: m.corrupt, correlation: m.corrupt_correlation },
            deliver: m.corrupt_deliver,
        },
        reorder: Reorder { chance: Chance { p: m.reorder, correlation: m.reorder_correlation }, gap: m.reorder_gap },
        rate: match bandwidth_trace_of(m, &key_of("bandwidth_trace"), run_s, traces)? {
            Some(t) => Some(Rate {
                bits_per_s: t.mean_bits_per_s(),
                overhead_bytes: m.overhead_bytes,
                limit: queue_limit,
                opportunities: Some(t),
            }),
            None => (m.rate_kbit > 0.0).then_some(Rate {
                bits_per_s: m.rate_kbit * 1e3,
                overhead_bytes: m.overhead_bytes,
                limit: queue_limit,
                opportunities: None,
            }),
        },
        delay_trace: delay_trace_of(m, &key_of("delay_trace"), run_s, traces)?,
        bottleneck: (!m.bottleneck.is_empty()).then(|| m.bottleneck.clone()),
        held_limit: m.limit_is_netem().then_some(m.limit),
        message_bytes: MESSAGE_BYTES,
        outages: vec![],
        dos: vec![],
        floods: vec![],
        attacks: vec![],
    })
}

/// A device's link (`[pmu.link]`, `[modbus.link]`, named `name`):
/// `delay_ms` is its whole fixed delay (the device's distance is not in
/// the model).
fn device_link_spec(s: &Scenario, m: &crate::scenario::Links, name: &str) -> Result<LinkSpec, Error> {
    let key = |k: &str| format!("{name}.link.{k}");
    link_spec(name.into(), m.delay_ms * 1e-3, m, &key, s.t_end_s, &mut Tables::new(), &mut Traces::default())
}

/// The PMU -> device link (`[pmu.link]`).
pub(crate) fn pmu_link_spec(s: &Scenario) -> Result<LinkSpec, Error> {
    device_link_spec(s, &s.pmu.link, crate::devices::PMU_LINK)
}

/// The device -> plant link of the Modbus set-points (`[modbus.link]`).
pub(crate) fn modbus_link_spec(s: &Scenario) -> Result<LinkSpec, Error> {
    let mut spec = device_link_spec(s, &s.modbus.link, crate::devices::MODBUS_LINK)?;
    // A write of one float: function 16's request, MBAP header included.
    spec.message_bytes = 17;
    Ok(spec)
}

/// The links (indices into `links`) a `[[link]]` rule's `select` picks:
/// a link name, a pattern with `*`, `kind:K`, `area:N` (from 1), a
/// generator, or `all`.
fn select_by_rule(sel: &str, links: &[&str], gens: &[String], areas: &Areas) -> Result<Vec<usize>, String> {
    let parts = |name: &str| name.split([':', '-', '>']).map(str::to_string).collect::<Vec<_>>();
    let all = 0..links.len();
    if sel == "all" {
        return Ok(all.collect());
    }
    if let Some(k) = sel.strip_prefix("kind:") {
        let prefix = match k {
            "meas" | "measurement" => "meas",
            "cmd" | "command" => "cmd",
            "status" => "status",
            "ref" | "reference" => "ref",
            "relay" => "relay",
            _ => return Err(format!("kind '{k}' is not one of meas, cmd, status, ref, relay")),
        };
        return Ok(all.filter(|&i| links[i].split(':').next() == Some(prefix)).collect());
    }
    if let Some(a) = sel.strip_prefix("area:") {
        let n: usize = a
            .parse()
            .ok()
            .filter(|&n| n >= 1 && n <= areas.members.len())
            .ok_or_else(|| format!("'{a}' is not an area of this scenario (1 to {})", areas.members.len()))?;
        let members: Vec<&str> = areas.members[n - 1].iter().map(|&g| gens[g].as_str()).collect();
        return Ok(all.filter(|&i| parts(links[i]).iter().any(|p| members.contains(&p.as_str()))).collect());
    }
    if sel.contains('*') {
        return Ok(all.filter(|&i| glob(sel, links[i])).collect());
    }
    if let Some(i) = links.iter().position(|n| *n == sel) {
        return Ok(vec![i]);
    }
    if gens.iter().any(|g| g == sel) {
        return Ok(all.filter(|&i| parts(links[i]).iter().any(|p| p == sel)).collect());
    }
    Err("not a link name, a pattern with *, kind:K, area:N, a generator or all".into())
}

/// Whether `text` matches `pattern`, where `*` stands for any run of characters.
fn glob(pattern: &str, text: &str) -> bool {
    let mut pieces = pattern.split('*');
    let first = pieces.next().unwrap_or("");
    let Some(mut rest) = text.strip_prefix(first) else { return false };
    let pieces: Vec<&str> = pieces.collect();
    for (i, p) in pieces.iter().enumerate() {
        if i == pieces.len() - 1 {
            return rest.ends_with(p);
        }
        match rest.find(p) {
            Some(at) => rest = &rest[at + p.len()..],
            None => return false,
        }
    }
    rest.is_empty()
}

/// Resolve a link selector of an outage/DoS: a link name, a generator name
/// (every link that starts or ends there), or "all".
pub fn select_links(sel: &str, names: &[String], key: &str) -> Result<Vec<usize>, Error> {
    if sel == "all" {
        return Ok((0..names.len()).collect());
    }
    if let Some(i) = names.iter().position(|n| n == sel) {
        return Ok(vec![i]);
    }
    let hits: Vec<usize> = names
        .iter()
        .enumerate()
        .filter(|(_, n)| n.split([':', '-', '>']).any(|part| part == sel))
        .map(|(i, _)| i)
        .collect();
    if hits.is_empty() {
        return Err(Error::Scenario(format!(
            "{key}: '{sel}' names no link of this scenario (links: {})",
            names.join(", ")
        )));
    }
    Ok(hits)
}

/// What every participant derives, identically, from the scenario and the
/// case: timing, events, the analysis (bounds, areas, gains), the links and
/// their routes, and each generator's law. The in-process and the
/// multi-process runners both start from it.
pub struct Setup {
    pub scenario: Scenario,
    /// The scenario's digest as 64 bits (every frame carries it), computed
    /// once here: the digest formats the whole scenario.
    pub digest64: u64,
    pub case: Case,
    pub tick_s: f64,
    pub n_ticks: u64,
    pub activate_tick: u64,
    pub events: Vec<plant_sim::Event>,
    pub fault_tick: Option<u64>,
    pub plant_config: PlantConfig,
    pub names: Vec<String>,
    pub h_s: Vec<f64>,
    pub t_max_star_s: f64,
    pub t_max_star_pair: (usize, usize),
    /// t_ij^max (Table III), s; infinite for generators not coupled.
    pub t_max_s: Vec<Vec<f64>>,
    pub link_names: Vec<String>,
    pub areas: Areas,
    pub alpha: Vec<f64>,
    pub link_specs: Vec<LinkSpec>,
    /// Each link's resolved `[links]` keys (`[links]`, then its `[[link]]` rules).
    pub link_models: Vec<crate::scenario::Links>,
    /// The links each `[[attack]]` took in.
    pub attack_links: Vec<Vec<usize>>,
    /// The plant's PMU stream (`[pmu]`), resolved against the case.
    pub pmu: Option<crate::devices::PmuSetup>,
    /// The Modbus set-points' device -> plant link (`[modbus.link]`).
    pub modbus_link: Option<LinkSpec>,
    routes: Vec<Route>,
    sensor_links: Vec<Vec<usize>>,
    status_links: Vec<usize>,
    ref_links: Vec<(usize, usize)>,
    pub(crate) laws: Vec<Law>,
}

impl Setup {
    pub fn new(s: &Scenario, case: &Case) -> Result<Setup, Error> {
        s.validate()?;
        crate::limits::check_run_size(
            s.t_end_s,
            s.tick_ms,
            s.substeps,
            case.generator.len(),
            ("t_end_s", "tick_ms", "substeps"),
        )?;
        if s.control.areas > case.generator.len() {
            return Err(Error::Scenario(format!(
                "control.areas = {} but the case has {} generators (at most one area per generator)",
                s.control.areas,
                case.generator.len()
            )));
        }
        let tick_s = s.tick_ms * 1e-3;
        let tick = |t: f64, key: &str| plant_sim::events::tick_of(t, tick_s, key);
        let n_ticks = tick(s.t_end_s, "t_end_s")?;
        let activate_tick = tick(s.control.activate_at_s, "control.activate_at_s")?;
        let fault_events = match fault_of(s)? {
            Some(f) => f.events(case, tick_s)?,
            None => vec![],
        };
        // The fault's events, then the scenario's [[event]] list, checked
        // as one sequence (docs/models.md, "Study events").
        let mut given: Vec<(f64, plant_sim::EventKind)> =
            fault_events.into_iter().map(|e| (e.tick as f64 * tick_s, e.kind)).collect();
        for (n, e) in s.events.iter().enumerate() {
            given.push(e.parse(n + 1)?);
        }
        let events = plant_sim::events::schedule(case, &given, tick_s, s.t_end_s)?;
        // Stability is measured from the first disturbance.
        let fault_tick = events.first().map(|e| e.tick);
        let capacity: Vec<f64> =
            case.generator.iter().map(|g| s.control.ess_fraction_of_rating * g.mbase_mva / case.base_mva).collect();
        let plant_config = PlantConfig {
            model: model_of(s),
            tick_s,
            substeps: s.substeps,
            ess_energy_pu_s: s
                .control
                .ess_energy_s
                .is_finite()
                .then(|| capacity.iter().map(|c| c * s.control.ess_energy_s).collect()),
            ess_initial_soc: s.control.ess_initial_soc,
            ess_capacity_pu: Some(capacity),
            controls: plant_sim::controls::Preset::parse(&s.controls).unwrap_or_default().controls_checked(case)?,
            dc_zeros: s.dc_zeros()?,
            ..Default::default()
        };
        let m = case.generator.len();
        // Analysis: coupling, bounds, areas (the case's own network).
        let em = EmParams::paper(case.frequency_hz);
        let pc = PhysicalCoupling::of_case(case)?;
        let bounds = delay_bounds(&pc, &em);
        let min = smallest_bound(&bounds).ok_or(Error::Scenario("no two generators are connected".into()))?;
        let mut t_max_s = vec![vec![f64::INFINITY; m]; m];
        for b in &bounds {
            t_max_s[b.i][b.j] = b.t_max_s;
            t_max_s[b.j][b.i] = b.t_max_s;
        }
        let phys = coupling_weights(&pc, &em, &[])?;
        let areas = spectral_areas(&phys, &pc.h_s, s.control.areas.min(m))
            .map_err(|e| Error::Scenario(format!("control.areas: {e}")))?;
        let centre = pc.find(&s.control.centre).map_err(|e| Error::Scenario(format!("control.centre: {e}")))?;
        let alpha = pfl::alpha_for_time_constant(&pc.h_s, s.control.tau_s);

        let (mut link_specs, routes, link_models) = build_links(s, &pc, &em, &areas, centre)?;
        let link_names: Vec<String> = link_specs.iter().map(|l| l.name.clone()).collect();
        // Scripted outages and DoS windows, on the links their selectors name.
        let window = |kind: &str, i: usize, from_s: f64, to_s: f64| -> Result<Window, Error> {
            Ok(Window {
                from_tick: tick(from_s, &format!("{kind}[{i}].from_s"))?,
                to_tick: tick(to_s, &format!("{kind}[{i}].to_s"))?,
            })
        };
        let mut pmu =
            if s.pmu.is_on() { crate::devices::PmuSetup::of(s, case, tick_s, pmu_link_spec(s)?)? } else { None };
        let mut modbus_link = if s.modbus.is_on() { Some(modbus_link_spec(s)?) } else { None };
        for (i, o) in s.outage.iter().enumerate() {
            let w = window("outage", i, o.from_s, o.to_s)?;
            for sel in &o.links {
                if let Some(p) = pmu.as_mut().filter(|_| sel == crate::devices::PMU_LINK) {
                    p.link.outages.push(w);
                    continue;
                }
                if let Some(l) = modbus_link.as_mut().filter(|_| sel == crate::devices::MODBUS_LINK) {
                    l.outages.push(w);
                    continue;
                }
                for l in select_links(sel, &link_names, &format!("outage[{i}].links"))? {
                    link_specs[l].outages.push(w);
                }
            }
        }
        for (i, d) in s.dos.iter().enumerate() {
            let w = window("dos", i, d.from_s, d.to_s)?;
            let dos = Dos { window: w, extra_delay_s: d.extra_delay_ms * 1e-3, extra_loss_p: d.loss };
            for sel in &d.links {
                if let Some(p) = pmu.as_mut().filter(|_| sel == crate::devices::PMU_LINK) {
                    p.link.dos.push(dos);
                    continue;
                }
                if let Some(l) = modbus_link.as_mut().filter(|_| sel == crate::devices::MODBUS_LINK) {
                    l.dos.push(dos);
                    continue;
                }
                for l in select_links(sel, &link_names, &format!("dos[{i}].links"))? {
                    link_specs[l].dos.push(dos);
                }
            }
        }
        for (i, f) in s.floods.iter().enumerate() {
            let w = window("flood", i, f.from_s, f.to_s)?;
            let poisson = f.pattern != "constant";
            let names: Vec<&str> = link_names.iter().map(String::as_str).collect();
            for sel in &f.links {
                let picked = select_by_rule(sel, &names, &pc.names, &areas)
                    .map_err(|why| Error::Scenario(format!("flood[{i}].links: '{sel}': {why}")))?;
                if picked.is_empty() {
                    return Err(Error::Scenario(format!("flood[{i}].links: '{sel}' selects no link of this scenario")));
                }
                for l in picked {
                    if link_specs[l].rate.is_none() {
                        return Err(Error::Scenario(format!(
                            "flood[{i}].links: '{sel}' takes in link {}, which has no rate_kbit for the flood to compete for (set it in [links] or a [[link]] rule)",
                            link_names[l]
                        )));
                    }
                    link_specs[l].floods.push(Flood {
                        id: i as u64,
                        window: w,
                        bits_per_s: f.rate_kbit * 1e3,
                        packet_bytes: f.packet_bytes,
                        poisson,
                    });
                }
            }
        }
        comm_emulator::emulator::check_bottlenecks(&link_specs).map_err(|e| Error::Scenario(e.to_string()))?;
        let mut attack_links = Vec::new();
        for (i, a) in s.attacks.iter().enumerate() {
            let w = window("attack", i, a.from_s, a.to_s)?;
            let tampering = match a.kind.as_str() {
                "bias" => Tampering::Bias { offset: a.offset.unwrap_or(0.0) },
                "scale" => Tampering::Scale { factor: a.factor.unwrap_or(1.0) },
                "replay" => {
                    let lag_ms = a.lag_ms.unwrap_or(0.0);
                    let lag_ticks = (lag_ms * 1e-3 / tick_s).round() as u64;
                    if lag_ticks > crate::limits::MAX_REPLAY_LAG_TICKS {
                        return Err(Error::Scenario(format!(
                            "attack[{i}].lag_ms = {lag_ms} is more than {} ticks (a replaying link keeps that many messages)",
                            crate::limits::MAX_REPLAY_LAG_TICKS
                        )));
                    }
                    if lag_ticks == 0 {
                        return Err(Error::Scenario(format!(
                            "attack[{i}].lag_ms = {lag_ms} is less than half a tick ({} ms)",
                            tick_s * 1e3
                        )));
                    }
                    Tampering::Replay { lag_ticks }
                }
                _ => Tampering::Freeze,
            };
            let names: Vec<&str> = link_names.iter().map(String::as_str).collect();
            let mut picked_all = Vec::new();
            for sel in &a.links {
                let picked = select_by_rule(sel, &names, &pc.names, &areas)
                    .map_err(|why| Error::Scenario(format!("attack[{i}].links: '{sel}': {why}")))?;
                if picked.is_empty() {
                    return Err(Error::Scenario(format!(
                        "attack[{i}].links: '{sel}' selects no link of this scenario"
                    )));
                }
                for l in picked {
                    let bits =
                        field_bits(&a.fields).map_err(|why| Error::Scenario(format!("attack[{i}].fields: {why}")))?;
                    let fields = record_fields(&link_names[l], bits).map_err(|why| {
                        Error::Scenario(format!("attack[{i}]: '{sel}' takes in {}: {why}", link_names[l]))
                    })?;
                    link_specs[l].attacks.push(Attack { window: w, tampering, fields });
                    picked_all.push(l);
                }
            }
            attack_links.push(picked_all);
        }
        let sensor_links: Vec<Vec<usize>> = (0..m)
            .map(|g| {
                routes
                    .iter()
                    .enumerate()
                    .filter(|(_, r)| {
                        matches!(r, Route::SensorToCentre(x) if *x == g)
                            || matches!(r, Route::SensorToAgent { from, .. } if *from == g)
                    })
                    .map(|(i, _)| i)
                    .collect()
            })
            .collect();
        let status_links: Vec<usize> = routes
            .iter()
            .enumerate()
            .filter(|(_, r)| matches!(r, Route::StatusToCentre | Route::StatusToAgent { .. }))
            .map(|(l, _)| l)
            .collect();
        let ref_links = controllers::agent::reference_links(&routes);
        let laws = s.control.assignment().laws(&areas);
        Ok(Setup {
            digest64: u64::from_str_radix(&s.digest(), 16).unwrap_or(0),
            scenario: s.clone(),
            case: case.clone(),
            tick_s,
            n_ticks,
            activate_tick,
            events,
            fault_tick,
            plant_config,
            names: pc.names.clone(),
            h_s: pc.h_s.clone(),
            t_max_star_s: min.t_max_s,
            t_max_star_pair: (min.i, min.j),
            t_max_s,
            link_names: link_names.clone(),
            areas,
            alpha,
            link_specs,
            link_models,
            attack_links,
            pmu,
            modbus_link,
            routes,
            sensor_links,
            status_links,
            ref_links,
            laws,
        })
    }

    /// trajectory.csv's columns (the scenario's `[output]`, validated with it).
    pub fn columns(&self) -> crate::columns::Columns {
        self.scenario.output.columns().unwrap_or_default()
    }

    pub fn n_generators(&self) -> usize {
        self.names.len()
    }

    /// Each generator's law (the paper's, as the scenario chooses them).
    pub fn laws_of(&self) -> &[Law] {
        &self.laws
    }

    /// Every link's route, by link index.
    pub fn routes_of(&self) -> &[Route] {
        &self.routes
    }

    /// The area (0-based) whose controller hosts the central controller.
    pub fn centre_area(&self) -> usize {
        let centre = self.names.iter().position(|n| *n == self.scenario.control.centre).unwrap_or(0);
        self.areas.area_of[centre]
    }

    /// What an area controller is given at set-up.
    pub fn area_setup<'a>(&'a self, area: usize, agents: &'a [usize], hosts_centre: bool) -> AreaSetup<'a> {
        AreaSetup {
            area,
            agents,
            hosts_centre,
            names: &self.names,
            h_s: &self.h_s,
            alpha: &self.alpha,
            ess_capacity_pu: self.plant_config.ess_capacity_pu.as_deref().unwrap_or(&[]),
            tick_s: self.tick_s,
            activate_tick: self.activate_tick,
            t_max_s: &self.t_max_s,
            t_max_star_s: self.t_max_star_s,
            link_names: &self.link_names,
            routes: &self.routes,
            areas: &self.areas,
        }
    }

    pub fn has_central(&self) -> bool {
        self.scenario.control.kind().has_centre()
    }

    /// Whether every link that leaves the plant (sensor samples, switching
    /// status) delivers at least one tick after sending: then what the
    /// links deliver at tick k is known before the plant's tick-k frame,
    /// and the emulator works one tick ahead (docs/protocol.md).
    pub fn plant_links_have_lookahead(&self) -> bool {
        self.routes.iter().zip(&self.link_specs).all(|(r, l)| {
            matches!(r, Route::CentreToEss(_) | Route::HeadToMember { .. } | Route::HeadToHead { .. })
                || l.min_delay_ticks(self.tick_s) >= 1
        })
    }

    /// The smallest delay, in ticks, of any link between processes (for
    /// the docs and the benchmark's report).
    pub fn min_link_delay_ticks(&self) -> Option<u64> {
        self.link_specs.iter().map(|l| l.min_delay_ticks(self.tick_s)).min()
    }

    /// Whether area `area`'s controller sends messages after its inputs:
    /// DiPFL references (scenario B heads) or relayed samples (scenario C
    /// heads with `c_head_pa = "communicated"`).
    pub fn area_sends_references(&self, area: usize) -> bool {
        self.ref_links.iter().any(|&(_, member)| self.areas.area_of[member] == area)
            || self
                .routes
                .iter()
                .any(|r| matches!(r, Route::HeadToHead { from, .. } if self.areas.area_of[*from] == area))
    }

    /// The links that carry the plant's switching status.
    pub fn status_links(&self) -> &[usize] {
        &self.status_links
    }

    /// The links that carry generator g's sensor samples.
    pub fn sensor_links_of(&self, g: usize) -> &[usize] {
        &self.sensor_links[g]
    }

    /// The devices' links (`pmu`, `modbus`), which the plant's process
    /// owns: `cosim inject` on them is answered by the plant.
    pub fn device_link_names(&self) -> Vec<String> {
        let mut v = Vec::new();
        if self.pmu.is_some() {
            v.push(crate::devices::PMU_LINK.to_string());
        }
        if self.modbus_link.is_some() {
            v.push(crate::devices::MODBUS_LINK.to_string());
        }
        v
    }

    pub fn link_names(&self) -> Vec<String> {
        self.link_specs.iter().map(|l| l.name.clone()).collect()
    }

    /// The generator whose controller receives what travels on `link`
    /// (None: the central controller).
    pub fn destination(&self, link: usize) -> Option<usize> {
        match self.routes[link] {
            Route::SensorToCentre(_) | Route::StatusToCentre => None,
            Route::CentreToEss(g) => Some(g),
            Route::SensorToAgent { to, .. } => Some(to),
            Route::HeadToMember { member } => Some(member),
            Route::HeadToHead { to, .. } | Route::StatusToAgent { to } => Some(to),
        }
    }
}
