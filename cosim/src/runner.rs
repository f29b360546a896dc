//! The in-process lockstep runner: plant, channel emulator and controllers
//! stepped in the protocol order of DESIGN section 3, in one process.
//!
//! Per tick k:
//! 1. the plant has applied the events due at k; each is sent as a status
//!    message to the central controller (if any);
//! 2. sensors sample the plant at k (every `sensor_period_ticks`) and send
//!    on their links;
//! 3. the emulator releases every message due at k;
//! 4. the central controller (if any) updates its view and sends commands;
//!    commands due at k are released;
//! 5. each agent computes its ESS input from what it has (every value with
//!    its age); the plant holds it over [k, k+1) and integrates.

use crate::scenario::Scenario;
use crate::scenario::{BActuators, ControlKind, HeadPa};
use comm_emulator::{DelayModel, Dos, Emulator, Envelope, Jitter, LinkSpec, Loss, Window};
use controllers::areas::{Areas, Scenario as CommScenario, spectral_areas};
use controllers::coupling::{PhysicalCoupling, coupling_weights, delay_bounds, smallest_bound};
use controllers::em_wave::{EmParams, METRES_PER_MILE};
use controllers::pfl;
use plant_sim::events::FaultSpec;
use plant_sim::{Case, EventKind, MachineModel, Measurements, Plant, PlantConfig};

pub use controllers::agent::{AreaController, AreaSetup, Law, Mode, Msg, Outgoing, Route, Sample};

/// One run's records.
pub struct RunResult {
    pub gen_names: Vec<String>,
    /// The machines' names, buses and ids (trajectory.csv can name columns by either).
    pub machines: Vec<crate::columns::MachineName>,
    /// trajectory.csv's extras, units and names (the scenario's `[output]`).
    pub columns: crate::columns::Columns,
    /// Every bus's number, and per bus its |V| (pu) and frequency (Hz) at
    /// each row, when `columns` asks for them (else empty).
    pub bus_ids: Vec<u32>,
    pub bus_v_pu: Vec<Vec<f64>>,
    pub bus_f_hz: Vec<Vec<f64>>,
    pub t_s: Vec<f64>,
    pub delta_rad: Vec<Vec<f64>>,
    pub omega_pu: Vec<Vec<f64>>,
    pub pe_pu: Vec<Vec<f64>>,
    pub u_pu: Vec<Vec<f64>>,
    /// Field voltage and mechanical power (system base), recorded when the
    /// plant has controls (`controls` other than "none"); else empty.
    pub efd_pu: Vec<Vec<f64>>,
    pub pm_pu: Vec<Vec<f64>>,
    pub link_names: Vec<String>,
    pub link_counters: Vec<comm_emulator::Counters>,
    /// (tick, generator, mode) each time an agent's mode changes.
    pub mode_changes: Vec<(u64, usize, Mode)>,
    pub t_max_star_s: f64,
    pub t_max_star_pair: (usize, usize),
    pub areas: Areas,
    pub fault_tick: Option<u64>,
    pub tick_s: f64,
    /// The case's nominal frequency, Hz, and its power base, MVA.
    pub frequency_hz: f64,
    pub base_mva: f64,
    pub power_flow_iterations: usize,
    pub power_flow_mismatch_pu: f64,
    /// Inertia of each generator, system base, s.
    pub h_s: Vec<f64>,
    /// Latency histograms of the run (docs/latency.md).
    pub latency: crate::latency::Recorder,
    /// The tick the simulation diverged at, and why (the run ended there).
    pub diverged: Option<(u64, String)>,
    /// The tick at which Ctrl-C stopped the run (it ended there).
    pub interrupted_at: Option<u64>,
    /// For each generator, the tick of its trip (None: in service to the
    /// end); a tripped machine leaves the stability verdict from then on.
    pub tripped_at: Vec<Option<u64>>,
    /// Every network event of the run (the fault's and the study events),
    /// as (time s, what), in the order applied.
    pub events: Vec<(f64, String)>,
    /// Each generator's storage power limit, pu on the system base (a
    /// command beyond it is applied at the limit).
    pub ess_capacity_pu: Vec<f64>,
    /// Each generator's storage energy capacity, pu x s (infinite: no
    /// energy limit), and its state of charge at t = 0.
    pub ess_energy_pu_s: Vec<f64>,
    pub ess_initial_soc: f64,
    /// The model each generator runs ("classical", "two-axis", "genrou",
    /// "gensal"): a classical machine has no field winding to plot.
    pub gen_models: Vec<&'static str>,
}

/// How one generator's storage was used over a run.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StorageUse {
    /// Ticks whose applied input sat at the power limit (commands clamped).
    pub saturated_ticks: u64,
    /// Energy delivered, pu x s (integral of u; negative: absorbed).
    pub energy_pu_s: f64,
    /// Largest |u|, pu.
    pub peak_pu: f64,
    /// State of charge at the end, lowest and highest (None: no energy
    /// limit).
    pub soc_final: Option<f64>,
    pub soc_min: Option<f64>,
    pub soc_max: Option<f64>,
    /// Ticks that ended with the store empty or full (then the next
    /// command in that direction is limited by energy, not power).
    pub empty_or_full_ticks: u64,
}

pub fn model_of(s: &Scenario) -> MachineModel {
    match s.model.as_str() {
        "classical" => MachineModel::Classical,
        "dyr" => MachineModel::Dyr,
        _ => MachineModel::TwoAxis,
    }
}

fn parse_trip(t: &str) -> Result<Option<(u32, u32, Option<String>)>, String> {
    if t.trim().is_empty() {
        return Ok(None);
    }
    let (buses, ckt) = match t.split_once(':') {
        Some((b, c)) => (b, Some(c.trim().to_string())),
        None => (t, None),
    };
    let (a, b) = buses.split_once('-').ok_or_else(|| format!("fault.trip = '{t}' is not FROM-TO or FROM-TO:CKT"))?;
    let n = |x: &str| x.trim().parse::<u32>().map_err(|_| format!("fault.trip = '{t}': '{x}' is not a bus number"));
    Ok(Some((n(a)?, n(b)?, ckt)))
}

/// The fault of a scenario, if any.
pub fn fault_of(s: &Scenario) -> Result<Option<FaultSpec>, String> {
    let f = &s.fault;
    if f.case > 0 {
        let mut spec = FaultSpec::table_ii(f.case as usize).map_err(|e| format!("fault.case: {e}"))?;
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

fn jitter_of(s: &Scenario) -> Jitter {
    let j = s.links.jitter_ms * 1e-3;
    match s.links.jitter.as_str() {
        "uniform" => Jitter::Uniform { jitter_s: j },
        "normal" => Jitter::Normal { jitter_s: j },
        "pareto" => Jitter::Pareto { jitter_s: j },
        "paretonormal" => Jitter::ParetoNormal { jitter_s: j },
        _ => Jitter::None,
    }
}

fn loss_of(s: &Scenario) -> Loss {
    let l = &s.links;
    if l.ge_p > 0.0 || l.ge_r > 0.0 || l.ge_loss_good > 0.0 || l.ge_loss_bad > 0.0 {
        Loss::GilbertElliott { p: l.ge_p, r: l.ge_r, loss_good: l.ge_loss_good, loss_bad: l.ge_loss_bad }
    } else if l.loss > 0.0 {
        Loss::Bernoulli { p: l.loss }
    } else {
        Loss::None
    }
}

/// Links, their routes and names for the scenario's control architecture.
fn build_links(
    s: &Scenario,
    pc: &PhysicalCoupling,
    em: &EmParams,
    areas: &Areas,
    centre: usize,
) -> (Vec<LinkSpec>, Vec<Route>) {
    let names = &pc.names;
    let fibre_s = |i: usize, j: usize| {
        if i == j || s.links.kind == "constant" {
            0.0
        } else {
            em.equivalent_distance_miles(pc.z_pu(i, j)) * METRES_PER_MILE / s.links.fibre_speed_m_per_s
        }
    };
    let spec = |name: String, base_s: f64| LinkSpec {
        name,
        delay: DelayModel {
            base_s,
            jitter: jitter_of(s),
            correlation: s.links.jitter_correlation,
            no_reorder: s.links.no_reorder,
        },
        loss: loss_of(s),
        outages: vec![],
        dos: vec![],
    };
    let mut specs = Vec::new();
    let mut routes = Vec::new();
    let d = s.links.delay_ms * 1e-3;
    match s.control.kind() {
        ControlKind::Centralized | ControlKind::Adaptive => {
            for g in 0..pc.len() {
                specs.push(spec(format!("meas:{}->centre", names[g]), fibre_s(g, centre) + d));
                routes.push(Route::SensorToCentre(g));
            }
            for g in 0..pc.len() {
                specs.push(spec(
                    format!("cmd:centre->{}", names[g]),
                    fibre_s(g, centre) + s.links.actuation_delay_ms * 1e-3,
                ));
                routes.push(Route::CentreToEss(g));
            }
            specs.push(spec("status:plant->centre".into(), d));
            routes.push(Route::StatusToCentre);
        }
        ControlKind::Distributed => {
            let sc = s.control.architecture();
            for (a, b) in sc.links(areas) {
                if sc == CommScenario::B {
                    // Members report to their head; the head sends back the
                    // area reference (eq. 29 computed once, at the head),
                    // unless only the heads actuate.
                    let (head, member) = if areas.heads.contains(&a) { (a, b) } else { (b, a) };
                    specs.push(spec(format!("meas:{}->{}", names[member], names[head]), fibre_s(member, head) + d));
                    routes.push(Route::SensorToAgent { from: member, to: head });
                    if s.control.b_actuators() == BActuators::All {
                        specs.push(spec(
                            format!("ref:{}->{}", names[head], names[member]),
                            fibre_s(member, head) + s.links.actuation_delay_ms * 1e-3,
                        ));
                        routes.push(Route::HeadToMember { member });
                    }
                } else if sc == CommScenario::C
                    && s.control.c_head_pa() == HeadPa::Communicated
                    && areas.heads.contains(&a)
                    && areas.heads.contains(&b)
                {
                    // Between heads: each head's own samples (sensor), and
                    // the samples it holds of its members (relayed).
                    for (from, to) in [(a, b), (b, a)] {
                        specs.push(spec(format!("meas:{}->{}", names[from], names[to]), fibre_s(from, to) + d));
                        routes.push(Route::SensorToAgent { from, to });
                        specs.push(spec(
                            format!("relay:{}->{}", names[from], names[to]),
                            fibre_s(from, to) + s.links.actuation_delay_ms * 1e-3,
                        ));
                        routes.push(Route::HeadToHead { from, to });
                    }
                } else {
                    for (from, to) in [(a, b), (b, a)] {
                        specs.push(spec(format!("meas:{}->{}", names[from], names[to]), fibre_s(from, to) + d));
                        routes.push(Route::SensorToAgent { from, to });
                    }
                }
            }
            if sc == CommScenario::C && s.control.c_head_pa() == HeadPa::Communicated {
                // A head's own state reaches its estimator through its
                // sensor's fixed delay (as G1's reaches the centre), and the
                // switching status reaches its network model.
                for &h in &areas.heads {
                    specs.push(spec(format!("meas:{}->{}", names[h], names[h]), d));
                    routes.push(Route::SensorToAgent { from: h, to: h });
                    specs.push(spec(format!("status:plant->{}", names[h]), d));
                    routes.push(Route::StatusToAgent { to: h });
                }
            }
        }
        _ => {}
    }
    (specs, routes)
}

/// Resolve a link selector of an outage/DoS: a link name, a generator name
/// (every link that starts or ends there), or "all".
pub fn select_links(sel: &str, names: &[String], key: &str) -> Result<Vec<usize>, String> {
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
        return Err(format!("{key}: '{sel}' names no link of this scenario (links: {})", names.join(", ")));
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
    routes: Vec<Route>,
    sensor_links: Vec<Vec<usize>>,
    status_links: Vec<usize>,
    ref_links: Vec<(usize, usize)>,
    laws: Vec<Law>,
}

impl Setup {
    pub fn new(s: &Scenario, case: &Case) -> Result<Setup, String> {
        s.validate()?;
        crate::limits::check_run_size(
            s.t_end_s,
            s.tick_ms,
            s.substeps,
            case.generator.len(),
            ("t_end_s", "tick_ms", "substeps"),
        )?;
        if s.control.areas > case.generator.len() {
            return Err(format!(
                "control.areas = {} but the case has {} generators (at most one area per generator)",
                s.control.areas,
                case.generator.len()
            ));
        }
        let tick_s = s.tick_ms * 1e-3;
        let tick = |t: f64, key: &str| plant_sim::events::tick_of(t, tick_s, key).map_err(|e| e.to_string());
        let n_ticks = tick(s.t_end_s, "t_end_s")?;
        let activate_tick = tick(s.control.activate_at_s, "control.activate_at_s")?;
        let fault_events = match fault_of(s)? {
            Some(f) => f.events(case, tick_s).map_err(|e| e.to_string())?,
            None => vec![],
        };
        // The fault's events, then the scenario's [[event]] list, checked
        // as one sequence (docs/models.md, "Study events").
        let mut given: Vec<(f64, plant_sim::EventKind)> =
            fault_events.into_iter().map(|e| (e.tick as f64 * tick_s, e.kind)).collect();
        for (n, e) in s.events.iter().enumerate() {
            given.push(e.parse(n + 1)?);
        }
        let events = plant_sim::events::schedule(case, &given, tick_s, s.t_end_s).map_err(|e| e.to_string())?;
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
        let pc = PhysicalCoupling::of_case(case).map_err(|e| e.to_string())?;
        let bounds = delay_bounds(&pc, &em);
        let min = smallest_bound(&bounds).ok_or("no two generators are connected")?;
        let mut t_max_s = vec![vec![f64::INFINITY; m]; m];
        for b in &bounds {
            t_max_s[b.i][b.j] = b.t_max_s;
            t_max_s[b.j][b.i] = b.t_max_s;
        }
        let phys = coupling_weights(&pc, &em, &[]).map_err(|e| e.to_string())?;
        let areas =
            spectral_areas(&phys, &pc.h_s, s.control.areas.min(m)).map_err(|e| format!("control.areas: {e}"))?;
        let centre = pc.find(&s.control.centre).map_err(|e| format!("control.centre: {e}"))?;
        let alpha = pfl::alpha_for_time_constant(&pc.h_s, s.control.tau_s);

        let (mut link_specs, routes) = build_links(s, &pc, &em, &areas, centre);
        let link_names: Vec<String> = link_specs.iter().map(|l| l.name.clone()).collect();
        // Scripted outages and DoS windows, on the links their selectors name.
        let window = |kind: &str, i: usize, from_s: f64, to_s: f64| -> Result<Window, String> {
            Ok(Window {
                from_tick: tick(from_s, &format!("{kind}[{i}].from_s"))?,
                to_tick: tick(to_s, &format!("{kind}[{i}].to_s"))?,
            })
        };
        for (i, o) in s.outage.iter().enumerate() {
            let w = window("outage", i, o.from_s, o.to_s)?;
            for sel in &o.links {
                for l in select_links(sel, &link_names, &format!("outage[{i}].links"))? {
                    link_specs[l].outages.push(w);
                }
            }
        }
        for (i, d) in s.dos.iter().enumerate() {
            let w = window("dos", i, d.from_s, d.to_s)?;
            for sel in &d.links {
                for l in select_links(sel, &link_names, &format!("dos[{i}].links"))? {
                    link_specs[l].dos.push(Dos {
                        window: w,
                        extra_delay_s: d.extra_delay_ms * 1e-3,
                        extra_loss_p: d.loss,
                    });
                }
            }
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
        let laws = (0..m)
            .map(|g| match s.control.kind() {
                ControlKind::Centralized => Law::Central,
                ControlKind::Decentralized => Law::Local,
                ControlKind::Adaptive => Law::Adaptive,
                ControlKind::Distributed => {
                    let head = areas.heads.contains(&g);
                    match s.control.architecture() {
                        CommScenario::B if head => Law::DiPfl,
                        CommScenario::B if s.control.b_actuators() == BActuators::Heads => Law::Off,
                        CommScenario::B => Law::DiPflFollower,
                        CommScenario::C if head && s.control.c_head_pa() == HeadPa::Communicated => {
                            Law::HeadPflCommunicated
                        }
                        CommScenario::C if head => Law::HeadPfl,
                        _ => Law::DiPfl,
                    }
                }
                ControlKind::None => Law::Off,
            })
            .collect();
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
                || l.delay.min_delay_ticks(self.tick_s) >= 1
        })
    }

    /// The smallest delay, in ticks, of any link between processes (for
    /// the docs and the benchmark's report).
    pub fn min_link_delay_ticks(&self) -> Option<u64> {
        self.link_specs.iter().map(|l| l.delay.min_delay_ticks(self.tick_s)).min()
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

/// The plant's side of the protocol: the plant, its sensors and its
/// switching status.
pub struct PlantSide {
    pub plant: Plant,
    applied: Vec<EventKind>,
    pub meas: Measurements,
    /// The buses' |V| and frequency at the tick measured, when the
    /// scenario's `[output]` asks for them.
    pub buses: crate::columns::BusMeter,
    measure_buses: bool,
}

impl PlantSide {
    pub fn new(setup: &Setup) -> Result<PlantSide, String> {
        let plant =
            Plant::new(&setup.case, setup.plant_config.clone(), setup.events.clone()).map_err(|e| e.to_string())?;
        let c = setup.columns();
        Ok(PlantSide {
            plant,
            applied: Vec::new(),
            meas: Measurements::default(),
            buses: Default::default(),
            measure_buses: c.voltage || c.frequency,
        })
    }

    /// Steps 1-2 at tick k: the status of the events applied at k, then
    /// every sensor sample, in a fixed order.
    pub fn outgoing(&mut self, setup: &Setup, k: u64, out: &mut Vec<Outgoing>) {
        if !setup.status_links.is_empty() && !self.plant.events_this_tick().is_empty() {
            self.applied.extend(self.plant.events_this_tick().iter().cloned());
            for &l in &setup.status_links {
                out.push((l, k, Msg::Status { version: self.applied.len(), events: self.applied.clone() }));
            }
        }
        self.plant.measure_into(&mut self.meas);
        if self.measure_buses {
            self.buses.observe(&self.plant, setup.case.frequency_hz, setup.tick_s);
        }
        if k.is_multiple_of(setup.scenario.control.sensor_period_ticks) {
            for g in 0..setup.n_generators() {
                let sample = Sample {
                    generator: g,
                    sample_tick: k,
                    delta_rad: self.meas.delta_rad[g],
                    omega_pu: self.meas.omega_pu[g],
                    eqp_pu: self.meas.eqp_pu[g],
                    edp_pu: self.meas.edp_pu[g],
                };
                for &l in &setup.sensor_links[g] {
                    out.push((l, k, Msg::Meas(sample)));
                }
            }
        }
    }

    /// Steps 6-8: hold the inputs over [k, k+1) and integrate.
    pub fn step(&mut self, u: &[f64]) -> Result<(), String> {
        self.plant.step(u).map_err(|e| e.to_string())
    }

    /// The same, telling a diverged simulation (a state became NaN or
    /// infinite: the system fell apart) apart from other errors.
    pub fn step_or_diverge(&mut self, u: &[f64]) -> Result<Option<String>, String> {
        match self.plant.step(u) {
            Ok(()) => Ok(None),
            Err(e @ plant_sim::PlantError::NonFinite { .. }) => Ok(Some(e.to_string())),
            Err(e) => Err(e.to_string()),
        }
    }
}

/// The controllers' side of the protocol: an [`AreaController`] (the
/// paper's laws by default, or a user's) driven in protocol order, with
/// its compute time and the age of the data its laws used recorded.
pub struct ControlSide {
    ctrl: Box<dyn AreaController + Send>,
    /// Controller compute time per tick (wall clock) and the age of the
    /// remote data each law used (simulated time).
    pub latency: crate::latency::Recorder,
    compute_ns: u64,
    /// The last tick's compute time, ns (sent with the inputs across processes).
    last_compute_ns: u64,
    used: Vec<u64>,
    age_name: String,
    compute_name: String,
}

impl ControlSide {
    /// The paper's laws for `agents`, with the central controller if
    /// `with_central` and the scenario has one.
    pub fn new(setup: &Setup, agents: Vec<usize>, with_central: bool) -> Result<ControlSide, String> {
        let area = agents.first().map(|&g| setup.areas.area_of[g]).unwrap_or(0);
        let a = setup.area_setup(area, &agents, with_central && setup.has_central());
        Ok(ControlSide::with_controller(paper_controller(setup, &a)?))
    }

    /// Drive a controller of the user's.
    pub fn with_controller(ctrl: Box<dyn AreaController + Send>) -> ControlSide {
        ControlSide {
            ctrl,
            latency: Default::default(),
            compute_ns: 0,
            last_compute_ns: 0,
            used: Vec::new(),
            age_name: "age_at_use".into(),
            compute_name: "controller_compute".into(),
        }
    }

    /// Name this side's latency series with a suffix ("_areaN" across processes).
    pub fn set_series_suffix(&mut self, suffix: &str) {
        self.age_name = format!("age_at_use{suffix}");
        self.compute_name = format!("controller_compute{suffix}");
    }

    /// Steps 3-4: take in a delivered message.
    pub fn receive(&mut self, _setup: &Setup, env: Envelope<Msg>) -> Result<(), String> {
        self.ctrl.receive(env.link, env.payload).map_err(String::from)
    }

    /// Step 4: the central controller's commands at tick k (if this side
    /// hosts it and every generator has reported).
    pub fn central_commands(&mut self, setup: &Setup, k: u64, out: &mut Vec<Outgoing>) {
        if k < setup.activate_tick {
            return;
        }
        let started = std::time::Instant::now();
        self.ctrl.central_commands(k, out);
        self.compute_ns += started.elapsed().as_nanos() as u64;
    }

    /// Step 5: each of this side's agents computes its ESS input from its
    /// local measurement (`local`, no delay) and what it has received.
    pub fn agent_inputs(&mut self, setup: &Setup, k: u64, local: &Measurements, u: &mut [f64]) {
        let started = std::time::Instant::now();
        self.used.clear();
        self.ctrl.inputs(k, local, u, &mut self.used);
        let total = self.compute_ns + started.elapsed().as_nanos() as u64;
        for &t in &self.used {
            let us = ((k - t.min(k)) as f64 * setup.tick_s * 1e6).round() as u64;
            self.latency.record(&self.age_name, "us_sim", us);
        }
        self.latency.record(&self.compute_name, "ns", total);
        self.last_compute_ns = total;
        self.compute_ns = 0;
    }

    /// This tick's compute time so far (central commands and inputs), ns.
    pub fn last_compute_ns(&self) -> u64 {
        self.last_compute_ns
    }

    /// Step 5, last: what the controller sends on links after its inputs
    /// (scenario B heads' area references).
    pub fn references(&mut self, _setup: &Setup, k: u64, out: &mut Vec<Outgoing>) {
        self.ctrl.references(k, out);
    }

    /// (tick, generator, mode) each time an agent's mode changed.
    pub fn take_mode_changes(&mut self) -> Vec<(u64, usize, Mode)> {
        self.ctrl.take_mode_changes()
    }
}

/// A user's controller for each area: called once per area with what the
/// area's controller is given; the area hosting the centre gets
/// `hosts_centre` (the paper's laws: [`ControlSide::new`]).
pub type ControllerFactory<'f> = dyn Fn(&AreaSetup) -> Result<Box<dyn AreaController + Send>, String> + 'f;

/// The paper's laws for one area (what [`ControlSide::new`] builds), as a
/// factory for [`run_in_process_with`] and the participant runners.
pub fn paper_controller(setup: &Setup, a: &AreaSetup) -> Result<Box<dyn AreaController + Send>, String> {
    let model = || Plant::new(&setup.case, setup.plant_config.clone(), vec![]).map_err(|e| e.to_string());
    let c = &setup.scenario.control;
    let dipfl_law = c.dipfl_law();
    let ctrl =
        controllers::agent::PaperController::new(a, setup.laws.clone(), model()?, c.safety_margin_s, c.gamma_per_s)
            .with_dipfl_law(dipfl_law)
            .with_head_models(model)?;
    Ok(Box::new(ctrl))
}

/// The whole run in one process, in protocol order, with the paper's laws.
pub fn run_in_process(s: &Scenario, case: &Case) -> Result<RunResult, String> {
    let setup = Setup::new(s, case)?;
    let m = setup.n_generators();
    let sides = vec![ControlSide::new(&setup, (0..m).collect(), true)?];
    run_sides(&setup, sides, vec![0; m], 0)
}

/// The whole run in one process with a controller of the user's per area
/// (examples/pi_deadband.rs).
pub fn run_in_process_with(s: &Scenario, case: &Case, factory: &ControllerFactory) -> Result<RunResult, String> {
    let setup = Setup::new(s, case)?;
    let n_areas = setup.areas.members.len();
    let centre = setup.centre_area();
    let mut sides = Vec::with_capacity(n_areas);
    for a in 0..n_areas {
        let agents = setup.areas.members[a].clone();
        let info = setup.area_setup(a, &agents, setup.has_central() && a == centre);
        let mut side = ControlSide::with_controller(factory(&info).map_err(|e| format!("area {}: {e}", a + 1))?);
        side.set_series_suffix(&format!("_area{}", a + 1));
        sides.push(side);
    }
    let side_of_gen = setup.areas.area_of.clone();
    run_sides(&setup, sides, side_of_gen, centre)
}

/// The in-process loop over controller sides: `side_of_gen[g]` holds
/// generator g's agent, `centre_side` the central controller.
fn run_sides(
    setup: &Setup,
    mut sides: Vec<ControlSide>,
    side_of_gen: Vec<usize>,
    centre_side: usize,
) -> Result<RunResult, String> {
    let m = setup.n_generators();
    let mut plant = PlantSide::new(setup)?;
    let mut emu: Emulator<Msg> = Emulator::new(setup.link_specs.clone(), setup.scenario.seed, setup.tick_s)?;
    let mut res = RunResult::new(setup, &plant.plant);
    let mut out: Vec<Outgoing> = Vec::new();
    let mut inbox: Vec<Envelope<Msg>> = Vec::new();
    let mut u = vec![0.0; m];
    let side_of = |link: usize| match setup.destination(link) {
        Some(g) => side_of_gen[g],
        None => centre_side,
    };
    // Hand `out` to the emulator at tick k, then give the controllers every
    // message due at k (recording how long each stayed in the emulator).
    let exchange = |k: u64,
                    out: &mut Vec<Outgoing>,
                    emu: &mut Emulator<Msg>,
                    sides: &mut [ControlSide],
                    inbox: &mut Vec<Envelope<Msg>>,
                    res: &mut RunResult|
     -> Result<(), String> {
        for (l, st, msg) in out.drain(..) {
            let _ = emu.send(l, k, st, msg);
        }
        emu.deliver_due(k, inbox);
        for env in inbox.drain(..) {
            let us = ((env.deliver_tick - env.sent_tick) as f64 * setup.tick_s * 1e6).round() as u64;
            res.latency.record("emulator_residence", "us_sim", us);
            let side = side_of(env.link);
            sides[side].receive(setup, env)?;
        }
        Ok(())
    };
    for k in 0..=setup.n_ticks {
        if crate::stop::stop_requested() {
            res.interrupted_at = Some(k);
            break;
        }
        plant.outgoing(setup, k, &mut out);
        let loop_started = std::time::Instant::now();
        exchange(k, &mut out, &mut emu, &mut sides, &mut inbox, &mut res)?;
        if setup.has_central() {
            sides[centre_side].central_commands(setup, k, &mut out);
        }
        if !out.is_empty() {
            exchange(k, &mut out, &mut emu, &mut sides, &mut inbox, &mut res)?;
        }
        for side in sides.iter_mut() {
            side.agent_inputs(setup, k, &plant.meas, &mut u);
        }
        for side in sides.iter_mut() {
            side.references(setup, k, &mut out);
        }
        // References enter their links in link order, however many sides.
        out.sort_by_key(|o| o.0);
        for (l, st, msg) in out.drain(..) {
            let _ = emu.send(l, k, st, msg);
        }
        res.latency.record("loop_latency", "ns", loop_started.elapsed().as_nanos() as u64);
        res.record(&plant.meas);
        res.record_buses(&plant.buses);
        if k < setup.n_ticks
            && let Some(why) = plant.step_or_diverge(&u)?
        {
            // A diverged run ends here, unstable; what came before is kept.
            res.record_inputs(plant.plant.u_applied_pu());
            res.diverged = Some((k, why));
            break;
        }
        res.record_inputs(plant.plant.u_applied_pu());
    }
    res.link_counters = (0..emu.n_links()).map(|l| emu.counters(l)).collect();
    let mut modes: Vec<(u64, usize, Mode)> = sides.iter_mut().flat_map(|s| s.take_mode_changes()).collect();
    modes.sort_by_key(|&(k, g, _)| (k, g));
    res.mode_changes = modes;
    for side in sides.iter_mut() {
        for (name, series) in std::mem::take(&mut side.latency.series) {
            res.latency.series.insert(name, series);
        }
    }
    Ok(res)
}

impl RunResult {
    /// An empty record for `setup`'s run.
    pub fn new(setup: &Setup, plant: &Plant) -> RunResult {
        let m = setup.n_generators();
        let columns = setup.columns();
        let n_bus = setup.case.bus.len();
        RunResult {
            gen_names: setup.names.clone(),
            machines: crate::columns::MachineName::of_case(&setup.case),
            columns,
            bus_ids: setup.case.bus.iter().map(|b| b.id).collect(),
            bus_v_pu: if columns.voltage { vec![Vec::new(); n_bus] } else { Vec::new() },
            bus_f_hz: if columns.frequency { vec![Vec::new(); n_bus] } else { Vec::new() },
            t_s: Vec::with_capacity(setup.n_ticks as usize + 1),
            delta_rad: vec![Vec::new(); m],
            omega_pu: vec![Vec::new(); m],
            pe_pu: vec![Vec::new(); m],
            u_pu: vec![Vec::new(); m],
            efd_pu: if plant.has_controls() { vec![Vec::new(); m] } else { Vec::new() },
            pm_pu: if plant.has_controls() { vec![Vec::new(); m] } else { Vec::new() },
            link_names: setup.link_names(),
            link_counters: vec![],
            mode_changes: vec![],
            t_max_star_s: setup.t_max_star_s,
            t_max_star_pair: setup.t_max_star_pair,
            areas: setup.areas.clone(),
            fault_tick: setup.fault_tick,
            tick_s: setup.tick_s,
            frequency_hz: setup.case.frequency_hz,
            base_mva: setup.case.base_mva,
            power_flow_iterations: plant.power_flow().iterations,
            power_flow_mismatch_pu: plant.power_flow().mismatch_pu,
            h_s: setup.h_s.clone(),
            latency: Default::default(),
            diverged: None,
            interrupted_at: None,
            tripped_at: plant_sim::events::generator_trips(&setup.case, &setup.events),
            events: setup.events.iter().map(|e| (e.tick as f64 * setup.tick_s, e.kind.to_string())).collect(),
            ess_capacity_pu: plant.ess_capacity_pu().to_vec(),
            ess_energy_pu_s: plant.ess_energy_pu_s().to_vec(),
            ess_initial_soc: plant.config().ess_initial_soc,
            gen_models: (0..m).map(|g| plant.model_of(g)).collect(),
        }
    }

    /// Per generator: the ticks whose applied storage input sat at its
    /// limit (the command asked for more, and was clamped), the energy
    /// the storage delivered (pu x s: integral of u over the run; negative
    /// when it absorbed) and its peak |u|, pu.
    pub fn storage_use(&self) -> Vec<StorageUse> {
        self.u_pu
            .iter()
            .enumerate()
            .map(|(g, u)| {
                // Row k's input is applied over [t_k, t_k+1): the last row's
                // is held for the record, never applied.
                let u = &u[..u.len().saturating_sub(1)];
                let c = self.ess_capacity_pu.get(g).copied().unwrap_or(f64::INFINITY);
                // At the limit to rounding: the plant applies exactly +-c.
                let at_limit = u.iter().filter(|v| c.is_finite() && c > 0.0 && v.abs() >= c * (1.0 - 1e-12)).count();
                let energy: f64 = u.iter().sum::<f64>() * self.tick_s;
                let peak = u.iter().fold(0.0f64, |a, v| a.max(v.abs()));
                let e = self.ess_energy_pu_s.get(g).copied().unwrap_or(f64::INFINITY);
                let mut used = StorageUse {
                    saturated_ticks: at_limit as u64,
                    energy_pu_s: energy,
                    peak_pu: peak,
                    soc_final: None,
                    soc_min: None,
                    soc_max: None,
                    empty_or_full_ticks: 0,
                };
                if e.is_finite() && e > 0.0 {
                    // The store as the plant keeps it, tick by tick.
                    let mut stored = e * self.ess_initial_soc;
                    let (mut lo, mut hi) = (stored, stored);
                    for v in u {
                        stored = (stored - v * self.tick_s).clamp(0.0, e);
                        lo = lo.min(stored);
                        hi = hi.max(stored);
                        if stored <= e * 1e-12 || stored >= e * (1.0 - 1e-12) {
                            used.empty_or_full_ticks += 1;
                        }
                    }
                    used.soc_final = Some(stored / e);
                    used.soc_min = Some(lo / e);
                    used.soc_max = Some(hi / e);
                }
                used
            })
            .collect()
    }

    /// The storage's share of generation at the last row: |sum of u| over
    /// the sum of the electrical power of the machines in service.
    pub fn storage_share_at_end(&self) -> Option<f64> {
        let n = self.t_s.len();
        if n == 0 {
            return None;
        }
        let last_tick = (self.t_s[n - 1] / self.tick_s).round() as u64;
        let on = |g: usize| self.tripped_at.get(g).copied().flatten().is_none_or(|t| last_tick < t);
        let m = self.gen_names.len();
        let u: f64 = (0..m).filter(|&g| on(g)).map(|g| self.u_pu[g].last().copied().unwrap_or(0.0)).sum();
        let pe: f64 = (0..m).filter(|&g| on(g)).map(|g| self.pe_pu[g][n - 1]).sum();
        (pe.abs() > 0.0).then(|| u.abs() / pe.abs())
    }

    /// One row's measurements (the inputs follow with `record_inputs`).
    pub fn record(&mut self, meas: &Measurements) {
        self.t_s.push(meas.t_s);
        for g in 0..self.gen_names.len() {
            self.delta_rad[g].push(meas.delta_rad[g]);
            self.omega_pu[g].push(meas.omega_pu[g]);
            self.pe_pu[g].push(meas.pe_pu[g]);
        }
        for (g, v) in self.efd_pu.iter_mut().enumerate() {
            v.push(meas.efd_pu[g]);
        }
        for (g, v) in self.pm_pu.iter_mut().enumerate() {
            v.push(meas.pm_pu[g]);
        }
    }

    /// One row's bus values (nothing unless `columns` asks for them).
    pub fn record_buses(&mut self, buses: &crate::columns::BusMeter) {
        for (b, v) in self.bus_v_pu.iter_mut().enumerate() {
            v.push(buses.v_pu[b]);
        }
        for (b, f) in self.bus_f_hz.iter_mut().enumerate() {
            f.push(buses.f_hz[b]);
        }
    }

    /// Whether the trajectory has Efd and Pm columns.
    pub fn with_controls(&self) -> bool {
        !self.efd_pu.is_empty()
    }

    /// The inputs applied over the step that starts at the last row.
    pub fn record_inputs(&mut self, u: &[f64]) {
        for (g, v) in u.iter().enumerate() {
            self.u_pu[g].push(*v);
        }
    }
}

pub use crate::stability::Stability;

/// The run's verdict (crate::stability's definition), from its rows.
pub fn stability(r: &RunResult, h_s: &[f64], criteria: crate::stability::Criteria) -> Stability {
    let m = r.gen_names.len();
    let t0 = r.fault_tick.map(|k| k as f64 * r.tick_s).unwrap_or(0.0);
    let mut tracker = crate::stability::Tracker::new(m, criteria, t0);
    let (mut omega, mut delta, mut on) = (vec![0.0; m], vec![0.0; m], vec![true; m]);
    for k in 0..r.t_s.len() {
        let tick = (r.t_s[k] / r.tick_s).round() as u64;
        for g in 0..m {
            omega[g] = r.omega_pu[g][k];
            delta[g] = r.delta_rad[g][k];
            // A tripped generator's states are held from its trip on.
            on[g] = r.tripped_at.get(g).copied().flatten().is_none_or(|t| tick < t);
        }
        tracker.observe(r.t_s[k], &omega, &delta, h_s, &on);
    }
    tracker.finish(r.diverged.is_none())
}
