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
use comm_emulator::{DelayModel, Dos, Emulator, Envelope, Jitter, LinkSpec, Loss, Window};
use controllers::areas::{Areas, Scenario as CommScenario, spectral_areas};
use controllers::coupling::{PhysicalCoupling, coupling_weights, delay_bounds, smallest_bound};
use controllers::em_wave::{EmParams, METRES_PER_MILE};
use controllers::pfl;
use plant_sim::events::FaultSpec;
use plant_sim::{Case, EventKind, MachineModel, Measurements, Plant, PlantConfig, STATE_SLOTS};

/// A sensor sample as it travels.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Sample {
    pub generator: usize,
    pub sample_tick: u64,
    pub delta_rad: f64,
    pub omega_pu: f64,
    pub eqp_pu: f64,
    pub edp_pu: f64,
}

#[derive(Debug, Clone, PartialEq)]
pub enum Msg {
    Meas(Sample),
    /// A central command for one ESS, with the oldest sample tick it used.
    Cmd {
        u_pu: f64,
        data_tick: u64,
    },
    /// The plant's switching state: every event applied so far, in order
    /// (`version` = how many), so a lost or late status message never
    /// leaves the controller's model wrong once a newer one arrives.
    Status {
        version: usize,
        events: Vec<EventKind>,
    },
    /// Scenario B: a head's area reference speed omega_hat (eq. 29) for its members.
    Reference {
        omega_hat_pu: f64,
    },
}

/// What an agent did at a tick.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Mode {
    Off,
    Central,
    Local,
    Distributed,
}

impl Mode {
    pub fn name(self) -> &'static str {
        match self {
            Mode::Off => "off",
            Mode::Central => "central",
            Mode::Local => "local",
            Mode::Distributed => "distributed",
        }
    }
}

#[derive(Debug, Clone, Copy, PartialEq)]
enum Law {
    Off,
    Central,
    Local,
    Adaptive,
    /// DiPFL over the agent's area (eqs. 28-29).
    DiPfl,
    /// Scenario B member: eq. (28) with the reference its head sends.
    DiPflFollower,
    /// Scenario C head: centralized PFL with its own measured P_A.
    HeadPfl,
}

/// Where each link goes.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Route {
    SensorToCentre(usize),
    CentreToEss(usize),
    StatusToCentre,
    /// Sensor of `from` to agent `to`.
    SensorToAgent {
        from: usize,
        to: usize,
    },
    /// Scenario B: head to member, the area reference.
    HeadToMember {
        member: usize,
    },
}

/// One run's records.
pub struct RunResult {
    pub gen_names: Vec<String>,
    pub t_s: Vec<f64>,
    pub delta_rad: Vec<Vec<f64>>,
    pub omega_pu: Vec<Vec<f64>>,
    pub pe_pu: Vec<Vec<f64>>,
    pub u_pu: Vec<Vec<f64>>,
    pub link_names: Vec<String>,
    pub link_counters: Vec<comm_emulator::Counters>,
    /// (tick, generator, mode) each time an agent's mode changes.
    pub mode_changes: Vec<(u64, usize, Mode)>,
    pub t_max_star_s: f64,
    pub t_max_star_pair: (usize, usize),
    pub areas: Areas,
    pub fault_tick: Option<u64>,
    pub tick_s: f64,
    pub power_flow_iterations: usize,
    pub power_flow_mismatch_pu: f64,
    /// Inertia of each generator, system base, s.
    pub h_s: Vec<f64>,
}

struct Central {
    model: Plant,
    topology_version: usize,
    latest: Vec<Option<Sample>>,
    x: Vec<f64>,
    pe: Vec<f64>,
    pm: Vec<f64>,
}

impl Central {
    /// eq. (25) for every generator from the latest samples through the
    /// controller's own network model; None until every generator has reported.
    fn commands(&mut self, alpha: &[f64]) -> Option<(Vec<f64>, u64)> {
        let mut oldest = u64::MAX;
        for (g, s) in self.latest.iter().enumerate() {
            let s = s.as_ref()?;
            oldest = oldest.min(s.sample_tick);
            self.x[STATE_SLOTS * g..STATE_SLOTS * g + 4].copy_from_slice(&[
                s.delta_rad,
                s.omega_pu,
                s.eqp_pu,
                s.edp_pu,
            ]);
        }
        self.model.electrical_power_pu(&self.x, &mut self.pe);
        let u = (0..self.latest.len())
            .map(|g| {
                let s = self.latest[g].as_ref().expect("checked");
                pfl::centralized_u(self.pm[g] - self.pe[g], s.omega_pu - 1.0, alpha[g])
            })
            .collect();
        Some((u, oldest))
    }
}

fn model_of(s: &Scenario) -> MachineModel {
    if s.model == "classical" { MachineModel::Classical } else { MachineModel::TwoAxis }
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
    match s.control.kind.as_str() {
        "centralized" | "adaptive" => {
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
        "distributed" => {
            let sc = match s.control.scenario.as_str() {
                "B" => CommScenario::B,
                "C" => CommScenario::C,
                _ => CommScenario::A,
            };
            for (a, b) in sc.links(areas) {
                if sc == CommScenario::B {
                    // Members report to their head; the head sends back the
                    // area reference (eq. 29 computed once, at the head).
                    let (head, member) = if areas.heads.contains(&a) { (a, b) } else { (b, a) };
                    specs.push(spec(format!("meas:{}->{}", names[member], names[head]), fibre_s(member, head) + d));
                    routes.push(Route::SensorToAgent { from: member, to: head });
                    specs.push(spec(
                        format!("ref:{}->{}", names[head], names[member]),
                        fibre_s(member, head) + s.links.actuation_delay_ms * 1e-3,
                    ));
                    routes.push(Route::HeadToMember { member });
                } else {
                    for (from, to) in [(a, b), (b, a)] {
                        specs.push(spec(format!("meas:{}->{}", names[from], names[to]), fibre_s(from, to) + d));
                        routes.push(Route::SensorToAgent { from, to });
                    }
                }
            }
        }
        _ => {}
    }
    (specs, routes)
}

/// Resolve a link selector of an outage/DoS: a link name, a generator name
/// (every link that starts or ends there), or "all".
fn select_links(sel: &str, names: &[String], key: &str) -> Result<Vec<usize>, String> {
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

pub fn run_in_process(s: &Scenario, case: &Case) -> Result<RunResult, String> {
    s.validate()?;
    let tick_s = s.tick_ms * 1e-3;
    let n_ticks = plant_sim::events::tick_of(s.t_end_s, tick_s, "t_end_s").map_err(|e| e.to_string())?;
    let activate_tick = plant_sim::events::tick_of(s.control.activate_at_s, tick_s, "control.activate_at_s")
        .map_err(|e| e.to_string())?;
    let fault = fault_of(s)?;
    let events = match &fault {
        Some(f) => f.events(case, tick_s).map_err(|e| e.to_string())?,
        None => vec![],
    };
    let fault_tick = events.first().map(|e| e.tick);
    let capacity: Vec<f64> =
        case.generator.iter().map(|g| s.control.ess_fraction_of_rating * g.mbase_mva / case.base_mva).collect();
    let cfg = PlantConfig {
        model: model_of(s),
        tick_s,
        substeps: s.substeps,
        ess_capacity_pu: Some(capacity.clone()),
        ..Default::default()
    };
    let mut plant = Plant::new(case, cfg.clone(), events).map_err(|e| e.to_string())?;
    let m = plant.n_generators();

    // Analysis: coupling, bounds, areas (the case's own network).
    let em = EmParams::paper(case.frequency_hz);
    let pc = PhysicalCoupling::of_case(case).map_err(|e| e.to_string())?;
    let bounds = delay_bounds(&pc, &em);
    let min = smallest_bound(&bounds).ok_or("no two generators are connected")?;
    let phys = coupling_weights(&pc, &em, &[]).map_err(|e| e.to_string())?;
    let areas = spectral_areas(&phys, &pc.h_s, s.control.areas.min(m)).map_err(|e| format!("control.areas: {e}"))?;
    let centre = pc.find(&s.control.centre).map_err(|e| format!("control.centre: {e}"))?;
    let alpha = pfl::alpha_for_time_constant(&pc.h_s, s.control.tau_s);

    let (mut specs, routes) = build_links(s, &pc, &em, &areas, centre);
    let link_names: Vec<String> = specs.iter().map(|l| l.name.clone()).collect();
    for (i, o) in s.outage.iter().enumerate() {
        let w = Window {
            from_tick: plant_sim::events::tick_of(o.from_s, tick_s, &format!("outage[{i}].from_s"))
                .map_err(|e| e.to_string())?,
            to_tick: plant_sim::events::tick_of(o.to_s, tick_s, &format!("outage[{i}].to_s"))
                .map_err(|e| e.to_string())?,
        };
        for sel in &o.links {
            for l in select_links(sel, &link_names, &format!("outage[{i}].links"))? {
                specs[l].outages.push(w);
            }
        }
    }
    for (i, d) in s.dos.iter().enumerate() {
        let window = Window {
            from_tick: plant_sim::events::tick_of(d.from_s, tick_s, &format!("dos[{i}].from_s"))
                .map_err(|e| e.to_string())?,
            to_tick: plant_sim::events::tick_of(d.to_s, tick_s, &format!("dos[{i}].to_s"))
                .map_err(|e| e.to_string())?,
        };
        for sel in &d.links {
            for l in select_links(sel, &link_names, &format!("dos[{i}].links"))? {
                specs[l].dos.push(Dos { window, extra_delay_s: d.extra_delay_ms * 1e-3, extra_loss_p: d.loss });
            }
        }
    }
    let mut emu: Emulator<Msg> = Emulator::new(specs, s.seed, tick_s)?;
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
    let cmd_link: Vec<Option<usize>> =
        (0..m).map(|g| routes.iter().position(|r| matches!(r, Route::CentreToEss(x) if *x == g))).collect();
    let status_link = routes.iter().position(|r| matches!(r, Route::StatusToCentre));
    let ref_links: Vec<(usize, usize)> = routes
        .iter()
        .enumerate()
        .filter_map(|(l, r)| match r {
            Route::HeadToMember { member } => Some((l, *member)),
            _ => None,
        })
        .collect();
    let mut ref_heard: Vec<Option<f64>> = vec![None; m];

    let mut central = match s.control.kind.as_str() {
        "centralized" | "adaptive" => {
            let model = Plant::new(case, cfg.clone(), vec![]).map_err(|e| e.to_string())?;
            let pm = model.pm_pu();
            Some(Central {
                model,
                topology_version: 0,
                latest: vec![None; m],
                x: vec![0.0; STATE_SLOTS * m],
                pe: vec![0.0; m],
                pm,
            })
        }
        _ => None,
    };
    let laws: Vec<Law> = (0..m)
        .map(|g| match s.control.kind.as_str() {
            "centralized" => Law::Central,
            "decentralized" => Law::Local,
            "adaptive" => Law::Adaptive,
            "distributed" => {
                let head = areas.heads.contains(&g);
                match s.control.scenario.as_str() {
                    "B" if head => Law::DiPfl,
                    "B" => Law::DiPflFollower,
                    "C" if head => Law::HeadPfl,
                    _ => Law::DiPfl,
                }
            }
            _ => Law::Off,
        })
        .collect();
    // Per agent: the latest sample of each generator it hears from.
    let mut heard: Vec<Vec<Option<Sample>>> = vec![vec![None; m]; m];
    let mut last_cmd: Vec<Option<(f64, u64)>> = vec![None; m];
    let mut omega_hat = vec![0.0; m];
    let mut mode = vec![Mode::Off; m];
    let mut mode_changes = Vec::new();
    let pm = plant.pm_pu();

    let mut res = RunResult {
        gen_names: pc.names.clone(),
        t_s: Vec::with_capacity(n_ticks as usize + 1),
        delta_rad: vec![Vec::new(); m],
        omega_pu: vec![Vec::new(); m],
        pe_pu: vec![Vec::new(); m],
        u_pu: vec![Vec::new(); m],
        link_names,
        link_counters: vec![],
        mode_changes: vec![],
        t_max_star_s: min.t_max_s,
        t_max_star_pair: (min.i, min.j),
        areas: areas.clone(),
        fault_tick,
        tick_s,
        power_flow_iterations: plant.power_flow().iterations,
        power_flow_mismatch_pu: plant.power_flow().mismatch_pu,
        h_s: pc.h_s.clone(),
    };
    let mut meas = Measurements::default();
    let mut inbox: Vec<Envelope<Msg>> = Vec::new();
    let mut u = vec![0.0; m];
    let mut applied: Vec<EventKind> = Vec::new();
    for k in 0..=n_ticks {
        // 1. Status of the events applied at k.
        if let Some(l) = status_link
            && !plant.events_this_tick().is_empty()
        {
            applied.extend(plant.events_this_tick().iter().cloned());
            let _ = emu.send(l, k, k, Msg::Status { version: applied.len(), events: applied.clone() });
        }
        // 2. Sensors.
        plant.measure_into(&mut meas);
        if k % s.control.sensor_period_ticks == 0 {
            for g in 0..m {
                let sample = Sample {
                    generator: g,
                    sample_tick: k,
                    delta_rad: meas.delta_rad[g],
                    omega_pu: meas.omega_pu[g],
                    eqp_pu: meas.eqp_pu[g],
                    edp_pu: meas.edp_pu[g],
                };
                for &l in &sensor_links[g] {
                    let _ = emu.send(l, k, k, Msg::Meas(sample));
                }
            }
        }
        // 3. Deliveries due at k.
        inbox.clear();
        emu.deliver_due(k, &mut inbox);
        let route_msgs = |inbox: &mut Vec<Envelope<Msg>>,
                          central: &mut Option<Central>,
                          heard: &mut Vec<Vec<Option<Sample>>>,
                          last_cmd: &mut Vec<Option<(f64, u64)>>,
                          ref_heard: &mut Vec<Option<f64>>|
         -> Result<(), String> {
            for env in inbox.drain(..) {
                match (&routes[env.link], env.payload) {
                    (Route::SensorToCentre(_), Msg::Meas(smp)) => {
                        let c = central.as_mut().expect("a centre has sensor links");
                        if c.latest[smp.generator].is_none_or(|o| o.sample_tick < smp.sample_tick) {
                            c.latest[smp.generator] = Some(smp);
                        }
                    }
                    (Route::StatusToCentre, Msg::Status { version, events }) => {
                        let c = central.as_mut().expect("a centre has a status link");
                        if version > c.topology_version {
                            c.model.set_topology(&events).map_err(|e| format!("central controller model: {e}"))?;
                            c.topology_version = version;
                        }
                    }
                    (Route::SensorToAgent { to, .. }, Msg::Meas(smp)) => {
                        let slot = &mut heard[*to][smp.generator];
                        if slot.is_none_or(|o| o.sample_tick < smp.sample_tick) {
                            *slot = Some(smp);
                        }
                    }
                    (Route::HeadToMember { member }, Msg::Reference { omega_hat_pu }) => {
                        ref_heard[*member] = Some(omega_hat_pu);
                    }
                    (Route::CentreToEss(g), Msg::Cmd { u_pu, data_tick }) => {
                        if last_cmd[*g].is_none_or(|(_, t)| t <= data_tick) {
                            last_cmd[*g] = Some((u_pu, data_tick));
                        }
                    }
                    (r, p) => return Err(format!("internal routing error: {p:?} on {r:?}")),
                }
            }
            Ok(())
        };
        route_msgs(&mut inbox, &mut central, &mut heard, &mut last_cmd, &mut ref_heard)?;
        // 4. Central commands.
        if let Some(c) = central.as_mut()
            && k >= activate_tick
            && let Some((cmds, data_tick)) = c.commands(&alpha)
        {
            for g in 0..m {
                if let Some(l) = cmd_link[g] {
                    let _ = emu.send(l, k, data_tick, Msg::Cmd { u_pu: cmds[g], data_tick });
                }
            }
            inbox.clear();
            emu.deliver_due(k, &mut inbox);
            route_msgs(&mut inbox, &mut central, &mut heard, &mut last_cmd, &mut ref_heard)?;
        }
        // 5. Agents.
        for g in 0..m {
            let dw = meas.omega_pu[g] - 1.0;
            let (ug, md) = if k < activate_tick {
                (0.0, Mode::Off)
            } else {
                match laws[g] {
                    Law::Off => (0.0, Mode::Off),
                    Law::Local => (pfl::decentralized_u(dw, alpha[g]), Mode::Local),
                    Law::Central => (last_cmd[g].map(|c| c.0).unwrap_or(0.0), Mode::Central),
                    Law::Adaptive => match last_cmd[g] {
                        Some((uc, dt))
                            if pfl::adaptive_uses_central(
                                (k - dt.min(k)) as f64 * tick_s,
                                min.t_max_s,
                                s.control.safety_margin_s,
                            ) =>
                        {
                            (uc, Mode::Central)
                        }
                        _ => (pfl::decentralized_u(dw, alpha[g]), Mode::Local),
                    },
                    Law::DiPfl => {
                        // Own speed fresh, the area's as last heard.
                        let area = &areas.members[areas.area_of[g]];
                        let (mut sum, mut n) = (dw, 1.0);
                        for &o in area.iter().filter(|&&o| o != g) {
                            if let Some(smp) = heard[g][o] {
                                sum += smp.omega_pu - 1.0;
                                n += 1.0;
                            }
                        }
                        omega_hat[g] = pfl::dipfl_reference_step(omega_hat[g], s.control.gamma_per_s, sum / n, tick_s);
                        (pfl::dipfl_u(dw, omega_hat[g], alpha[g]), Mode::Distributed)
                    }
                    Law::HeadPfl => (pfl::centralized_u(pm[g] - meas.pe_pu[g], dw, alpha[g]), Mode::Central),
                    Law::DiPflFollower => match ref_heard[g] {
                        Some(w_hat) => (pfl::dipfl_u(dw, w_hat, alpha[g]), Mode::Distributed),
                        None => (pfl::dipfl_u(dw, 0.0, alpha[g]), Mode::Distributed),
                    },
                }
            };
            u[g] = ug;
            if md != mode[g] || k == 0 {
                mode_changes.push((k, g, md));
                mode[g] = md;
            }
        }
        // Scenario B heads send their area reference (used from its arrival on).
        for &(l, member) in &ref_links {
            let head = areas.heads[areas.area_of[member]];
            if k >= activate_tick {
                let _ = emu.send(l, k, k, Msg::Reference { omega_hat_pu: omega_hat[head] });
            }
        }
        // Record, then step (u at row k is applied over [k, k+1)).
        res.t_s.push(meas.t_s);
        for g in 0..m {
            res.delta_rad[g].push(meas.delta_rad[g]);
            res.omega_pu[g].push(meas.omega_pu[g]);
            res.pe_pu[g].push(meas.pe_pu[g]);
        }
        if k < n_ticks {
            plant.step(&u).map_err(|e| e.to_string())?;
        }
        for g in 0..m {
            res.u_pu[g].push(plant.u_applied_pu()[g]);
        }
    }
    res.link_counters = (0..emu.n_links()).map(|l| emu.counters(l)).collect();
    res.mode_changes = mode_changes;
    Ok(res)
}

/// Stability by the definitions of docs/experiments.md, both measured from
/// the fault:
/// - settled: generator i has settled at the first time after which
///   |omega_i - 1| stays below the band to the end of the run (back to
///   synchronous speed, the paper's criterion);
/// - synchronized: the same with omega_i - omega_COI (the inertia-weighted
///   mean speed), i.e. the machines swing together again even if the whole
///   system runs off-nominal (no governors: proportional control leaves an
///   offset).
///
/// The run is unstable if any generator has not settled by the end, or if
/// any two rotor angles ever differ by more than `max_angle_difference_rad`.
pub struct Stability {
    pub stable: bool,
    pub synchronized: bool,
    pub lost_synchronism_at_s: Option<f64>,
    /// Per generator, s from the fault (None: not settled).
    pub settle_s: Vec<Option<f64>>,
    pub average_s: Option<f64>,
    pub sync_s: Vec<Option<f64>>,
    pub average_sync_s: Option<f64>,
}

/// First time (s from `t0`) after which |dev(k)| stays below `band`; None if
/// it is outside at the end.
fn settle_time(t_s: &[f64], dev: impl Fn(usize) -> f64, band: f64, t0: f64) -> Option<f64> {
    let n = t_s.len();
    if dev(n - 1).abs() >= band {
        return None;
    }
    Some(match (0..n).rev().find(|&k| dev(k).abs() >= band) {
        Some(k) => (t_s[(k + 1).min(n - 1)] - t0).max(0.0),
        None => 0.0,
    })
}

pub fn stability(r: &RunResult, h_s: &[f64], omega_band_pu: f64, max_angle_difference_rad: f64) -> Stability {
    let m = r.gen_names.len();
    let n = r.t_s.len();
    let t0 = r.fault_tick.map(|k| k as f64 * r.tick_s).unwrap_or(0.0);
    let mut lost = None;
    for k in 0..n {
        let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
        for g in 0..m {
            lo = lo.min(r.delta_rad[g][k]);
            hi = hi.max(r.delta_rad[g][k]);
        }
        if hi - lo > max_angle_difference_rad {
            lost = Some(r.t_s[k]);
            break;
        }
    }
    let h_total: f64 = h_s.iter().sum();
    let coi: Vec<f64> = (0..n).map(|k| (0..m).map(|g| h_s[g] * r.omega_pu[g][k]).sum::<f64>() / h_total).collect();
    let settle_s: Vec<Option<f64>> =
        (0..m).map(|g| settle_time(&r.t_s, |k| r.omega_pu[g][k] - 1.0, omega_band_pu, t0)).collect();
    let sync_s: Vec<Option<f64>> =
        (0..m).map(|g| settle_time(&r.t_s, |k| r.omega_pu[g][k] - coi[k], omega_band_pu, t0)).collect();
    let mean = |v: &[Option<f64>]| v.iter().map(|s| s.unwrap()).sum::<f64>() / m as f64;
    let stable = lost.is_none() && settle_s.iter().all(|s| s.is_some());
    let synchronized = lost.is_none() && sync_s.iter().all(|s| s.is_some());
    Stability {
        stable,
        synchronized,
        lost_synchronism_at_s: lost,
        average_s: stable.then(|| mean(&settle_s)),
        settle_s,
        average_sync_s: synchronized.then(|| mean(&sync_s)),
        sync_s,
    }
}
