//! The controller interface: what an area controller is given at set-up
//! and per tick, and what it returns. The runners (in one process, across
//! processes, threads over iceoryx2's local service) drive only this
//! trait; the paper's laws are one implementation ([`PaperController`]),
//! a user's law is another (examples/pi_deadband.rs).

use crate::areas::Areas;
use crate::error::ControllerError;
use crate::pfl;
use plant_sim::{EventKind, Measurements, Plant, STATE_SLOTS};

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

/// What travels on a link.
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

/// Where a link goes.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Route {
    /// The sensor of a generator to the central controller.
    SensorToCentre(usize),
    /// The central controller to a generator's ESS.
    CentreToEss(usize),
    /// The plant's switching status to the central controller.
    StatusToCentre,
    /// The sensor of `from` to the agent of `to`.
    SensorToAgent { from: usize, to: usize },
    /// Scenario B: head to member, the area reference.
    HeadToMember { member: usize },
    /// Scenario C with `c_head_pa = "communicated"`: head `from` relays the
    /// samples it holds of its area's members to head `to`.
    HeadToHead { from: usize, to: usize },
    /// Scenario C with `c_head_pa = "communicated"`: the plant's switching
    /// status to head `to` (its network model, like the centre's).
    StatusToAgent { to: usize },
}

/// The scenario B reference links: (link, member it goes to), in link order.
pub fn reference_links(routes: &[Route]) -> Vec<(usize, usize)> {
    routes
        .iter()
        .enumerate()
        .filter_map(|(l, r)| match r {
            Route::HeadToMember { member } => Some((l, *member)),
            _ => None,
        })
        .collect()
}

/// The relay links between heads: (link, from, to), in link order.
pub fn relay_links(routes: &[Route]) -> Vec<(usize, usize, usize)> {
    routes
        .iter()
        .enumerate()
        .filter_map(|(l, r)| match r {
            Route::HeadToHead { from, to } => Some((l, *from, *to)),
            _ => None,
        })
        .collect()
}

/// A message to send: (link, sample tick, payload).
pub type Outgoing = (usize, u64, Msg);

/// What an agent did at a tick (reported in the results).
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

/// What an area controller is given at set-up (every slice indexed by
/// generator, G1 = 0, over the whole case).
pub struct AreaSetup<'a> {
    /// The area (0-based) and the generators it controls.
    pub area: usize,
    pub agents: &'a [usize],
    /// Whether this controller also hosts the central controller.
    pub hosts_centre: bool,
    pub names: &'a [String],
    /// Inertia constants, s (system base), and the closed-loop gains alpha_i = 2 H_i / tau.
    pub h_s: &'a [f64],
    pub alpha: &'a [f64],
    /// Each ESS's capacity, pu on the system base (eq. 24's C_i).
    pub ess_capacity_pu: &'a [f64],
    pub tick_s: f64,
    /// The first tick at which control acts.
    pub activate_tick: u64,
    /// The EM-wave delay bound t_ij^max (Table III), s, and its minimum t^max*.
    pub t_max_s: &'a [Vec<f64>],
    pub t_max_star_s: f64,
    /// Every link of the scenario, by index: its name and route.
    pub link_names: &'a [String],
    pub routes: &'a [Route],
    pub areas: &'a Areas,
}

/// One area controller. Per tick k the runner calls, in order:
/// [`receive`](AreaController::receive) for each message the links deliver
/// before the central commands; on the centre's host
/// [`central_commands`](AreaController::central_commands) (k >= the
/// activation tick); `receive` for what the commands made due;
/// [`inputs`](AreaController::inputs); then
/// [`references`](AreaController::references).
pub trait AreaController {
    /// Take in one delivered message (link index, its payload).
    fn receive(&mut self, link: usize, msg: Msg) -> Result<(), ControllerError>;

    /// The central controller's commands at tick k (only on the centre's host).
    fn central_commands(&mut self, _tick: u64, _out: &mut Vec<Outgoing>) {}

    /// Each agent's ESS input at tick k from its local measurements
    /// (`local`: no delay; index by generator) and what it has received;
    /// write `u[g]` for every agent g of the area. Push the sample tick of
    /// every remote datum a law used to `used` (its age is recorded).
    fn inputs(&mut self, tick: u64, local: &Measurements, u: &mut [f64], used: &mut Vec<u64>);

    /// Messages sent on links after the inputs (DiPFL scenario B references).
    fn references(&mut self, _tick: u64, _out: &mut Vec<Outgoing>) {}

    /// (tick, generator, mode) each time an agent's mode changed (taken).
    fn take_mode_changes(&mut self) -> Vec<(u64, usize, Mode)> {
        Vec::new()
    }
}

/// The paper's law of each generator.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Law {
    Off,
    /// Centralized PFL, eq. (25): the central command.
    Central,
    /// Decentralized PFL, eq. (26).
    Local,
    /// Adaptive: central while its data is younger than t^max* - T_s, else local.
    Adaptive,
    /// DiPFL over the agent's area (eqs. 28-29).
    DiPfl,
    /// Scenario B member: eq. (28) with the reference its head sends.
    DiPflFollower,
    /// Scenario C head: centralized PFL with its own measured P_A.
    HeadPfl,
    /// Scenario C head with `c_head_pa = "communicated"`: centralized PFL
    /// with P_A estimated, as the central controller does, from the latest
    /// communicated states of every machine through its own network model
    /// (the decentralized law until every machine has been heard of).
    HeadPflCommunicated,
}

/// The DiPFL first level (scenario key `control.dipfl_law`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum DipflLaw {
    /// Eq. (28) as printed: u = -alpha (omega - omega_hat).
    #[default]
    Eq28,
    /// "Frequency is controlled with a feedback linearization": u = -P_A -
    /// alpha (omega - omega_hat), P_A = Pm - Pe measured at the machine.
    FeedbackLinearized,
}

/// A network model fed with the latest communicated states: the central
/// controller's P_A estimate, and a scenario C head's with
/// `c_head_pa = "communicated"`.
struct Estimator {
    model: Plant,
    topology_version: usize,
    latest: Vec<Option<Sample>>,
    x: Vec<f64>,
    pe: Vec<f64>,
}

impl Estimator {
    fn new(model: Plant, m: usize) -> Estimator {
        Estimator { model, topology_version: 0, latest: vec![None; m], x: vec![0.0; STATE_SLOTS * m], pe: vec![0.0; m] }
    }

    /// Keep a sample if it is newer than the one held.
    fn take(&mut self, smp: Sample) {
        if self.latest[smp.generator].is_none_or(|o| o.sample_tick < smp.sample_tick) {
            self.latest[smp.generator] = Some(smp);
        }
    }

    fn status(&mut self, version: usize, events: &[EventKind]) -> Result<(), plant_sim::PlantError> {
        if version > self.topology_version {
            self.model.set_topology(events)?;
            self.topology_version = version;
        }
        Ok(())
    }

    /// Every machine's Pe from the latest samples (into `self.pe`) and the
    /// oldest sample tick used; None until every machine has reported.
    fn electrical_power(&mut self) -> Option<u64> {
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
        Some(oldest)
    }
}

/// The central controller: the latest sample of every generator, run
/// through its own network model.
struct Central {
    est: Estimator,
    pm: Vec<f64>,
    cmd_link: Vec<Option<usize>>,
    /// The last commands (reused each tick).
    u_buf: Vec<f64>,
}

impl Central {
    /// eq. (25) for every generator from the latest samples through the
    /// controller's own network model; None until every generator has reported.
    fn commands(&mut self, alpha: &[f64]) -> Option<(&[f64], u64)> {
        let oldest = self.est.electrical_power()?;
        let est = &self.est;
        // Into a buffer kept between ticks: no allocation per tick.
        self.u_buf.clear();
        self.u_buf.extend((0..est.latest.len()).map(|g| {
            let s = est.latest[g].as_ref().expect("checked");
            pfl::centralized_u(self.pm[g] - est.pe[g], s.omega_pu - 1.0, alpha[g])
        }));
        Some((&self.u_buf, oldest))
    }
}

/// The paper's laws (centralized, decentralized, adaptive with its switch,
/// DiPFL with scenarios A, B and C) for a set of agents, with the central
/// controller if this side hosts it.
pub struct PaperController {
    agents: Vec<usize>,
    laws: Vec<Law>,
    routes: Vec<Route>,
    ref_links: Vec<(usize, usize)>,
    areas: Areas,
    alpha: Vec<f64>,
    tick_s: f64,
    activate_tick: u64,
    t_max_star_s: f64,
    safety_margin_s: f64,
    gamma_per_s: f64,
    central: Option<Central>,
    dipfl_law: DipflLaw,
    /// Scenario C heads' estimators (`c_head_pa = "communicated"`), by generator.
    head_est: Vec<Option<Estimator>>,
    relays: Vec<(usize, usize, usize)>,
    /// The newest sample tick relayed, by (relay, generator).
    relayed: Vec<Vec<Option<u64>>>,
    heard: Vec<Vec<Option<Sample>>>,
    last_cmd: Vec<Option<(f64, u64)>>,
    ref_heard: Vec<Option<f64>>,
    omega_hat: Vec<f64>,
    mode: Vec<Mode>,
    pm: Vec<f64>,
    mode_changes: Vec<(u64, usize, Mode)>,
}

impl PaperController {
    /// `laws` by generator; `model` is the controller's own copy of the
    /// plant (its network and machines), used by the central law.
    pub fn new(
        setup: &AreaSetup,
        laws: Vec<Law>,
        model: Plant,
        safety_margin_s: f64,
        gamma_per_s: f64,
    ) -> PaperController {
        let m = setup.names.len();
        let pm = model.pm_pu();
        let cmd_link =
            (0..m).map(|g| setup.routes.iter().position(|r| matches!(r, Route::CentreToEss(x) if *x == g))).collect();
        let central = setup.hosts_centre.then(|| Central {
            est: Estimator::new(model, m),
            pm: pm.clone(),
            cmd_link,
            u_buf: Vec::with_capacity(m),
        });
        let ref_links = reference_links(setup.routes);
        let relays: Vec<(usize, usize, usize)> =
            relay_links(setup.routes).into_iter().filter(|(_, from, _)| setup.agents.contains(from)).collect();
        PaperController {
            agents: setup.agents.to_vec(),
            laws,
            routes: setup.routes.to_vec(),
            ref_links,
            areas: setup.areas.clone(),
            alpha: setup.alpha.to_vec(),
            tick_s: setup.tick_s,
            activate_tick: setup.activate_tick,
            t_max_star_s: setup.t_max_star_s,
            safety_margin_s,
            gamma_per_s,
            central,
            dipfl_law: DipflLaw::default(),
            head_est: (0..m).map(|_| None).collect(),
            relayed: vec![vec![None; m]; relays.len()],
            relays,
            heard: vec![vec![None; m]; m],
            last_cmd: vec![None; m],
            ref_heard: vec![None; m],
            omega_hat: vec![0.0; m],
            mode: vec![Mode::Off; m],
            pm,
            mode_changes: Vec::new(),
        }
    }

    /// Use this DiPFL first level (default: eq. 28 as printed).
    pub fn with_dipfl_law(mut self, law: DipflLaw) -> PaperController {
        self.dipfl_law = law;
        self
    }

    /// Give each scenario C head of this side whose law is
    /// [`Law::HeadPflCommunicated`] its own network model; `model` builds one.
    pub fn with_head_models(
        mut self,
        mut model: impl FnMut() -> Result<Plant, plant_sim::PlantError>,
    ) -> Result<PaperController, plant_sim::PlantError> {
        let m = self.laws.len();
        for &g in &self.agents {
            if self.laws[g] == Law::HeadPflCommunicated {
                self.head_est[g] = Some(Estimator::new(model()?, m));
            }
        }
        Ok(self)
    }

    /// The DiPFL first level for agent g.
    fn dipfl_first_level(&self, g: usize, dw: f64, omega_hat: f64, local: &Measurements) -> f64 {
        match self.dipfl_law {
            DipflLaw::Eq28 => pfl::dipfl_u(dw, omega_hat, self.alpha[g]),
            DipflLaw::FeedbackLinearized => {
                pfl::dipfl_feedback_linearized_u(self.pm[g] - local.pe_pu[g], dw, omega_hat, self.alpha[g])
            }
        }
    }
}

impl AreaController for PaperController {
    fn receive(&mut self, link: usize, msg: Msg) -> Result<(), ControllerError> {
        let misrouted = |what: &str| ControllerError::Misrouted { link, what: what.to_string() };
        match (&self.routes[link], msg) {
            (Route::SensorToCentre(_), Msg::Meas(smp)) => {
                let c = self
                    .central
                    .as_mut()
                    .ok_or_else(|| misrouted("a measurement for the centre reached a side without it"))?;
                c.est.take(smp);
            }
            (Route::StatusToCentre, Msg::Status { version, events }) => {
                let c = self
                    .central
                    .as_mut()
                    .ok_or_else(|| misrouted("a status message reached a side without the centre"))?;
                c.est.status(version, &events).map_err(|e| ControllerError::Model {
                    whose: "the central controller's".into(),
                    reason: e.to_string(),
                })?;
            }
            (Route::SensorToAgent { to, .. }, Msg::Meas(smp)) => {
                let slot = &mut self.heard[*to][smp.generator];
                if slot.is_none_or(|o| o.sample_tick < smp.sample_tick) {
                    *slot = Some(smp);
                }
                if let Some(e) = self.head_est[*to].as_mut() {
                    e.take(smp);
                }
            }
            (Route::HeadToHead { to, .. }, Msg::Meas(smp)) => {
                let e = self.head_est[*to]
                    .as_mut()
                    .ok_or_else(|| misrouted("relayed samples reached a generator that is not a C head"))?;
                e.take(smp);
            }
            (Route::StatusToAgent { to }, Msg::Status { version, events }) => {
                let e = self.head_est[*to]
                    .as_mut()
                    .ok_or_else(|| misrouted("a status message reached a generator that is not a C head"))?;
                e.status(version, &events)
                    .map_err(|e| ControllerError::Model { whose: "the head's".into(), reason: e.to_string() })?;
            }
            (Route::HeadToMember { member }, Msg::Reference { omega_hat_pu }) => {
                self.ref_heard[*member] = Some(omega_hat_pu);
            }
            (Route::CentreToEss(g), Msg::Cmd { u_pu, data_tick }) => {
                if self.last_cmd[*g].is_none_or(|(_, t)| t <= data_tick) {
                    self.last_cmd[*g] = Some((u_pu, data_tick));
                }
            }
            (r, p) => return Err(misrouted(&format!("message {p:?} does not belong on {r:?}"))),
        }
        Ok(())
    }

    fn central_commands(&mut self, k: u64, out: &mut Vec<Outgoing>) {
        if k < self.activate_tick {
            return;
        }
        if let Some(c) = self.central.as_mut()
            && let Some((_, data_tick)) = c.commands(&self.alpha)
        {
            for (g, l) in c.cmd_link.iter().enumerate() {
                if let Some(l) = *l {
                    out.push((l, data_tick, Msg::Cmd { u_pu: c.u_buf[g], data_tick }));
                }
            }
        }
    }

    fn inputs(&mut self, k: u64, local: &Measurements, u: &mut [f64], used: &mut Vec<u64>) {
        let areas = &self.areas;
        let alpha = &self.alpha;
        for &g in &self.agents {
            let dw = local.omega_pu[g] - 1.0;
            let (ug, md) = if k < self.activate_tick {
                (0.0, Mode::Off)
            } else {
                match self.laws[g] {
                    Law::Off => (0.0, Mode::Off),
                    Law::Local => (pfl::decentralized_u(dw, alpha[g]), Mode::Local),
                    Law::Central => {
                        if let Some((_, dt)) = self.last_cmd[g] {
                            used.push(dt);
                        }
                        (self.last_cmd[g].map(|c| c.0).unwrap_or(0.0), Mode::Central)
                    }
                    Law::Adaptive => match self.last_cmd[g] {
                        Some((uc, dt))
                            if pfl::adaptive_uses_central(
                                (k - dt.min(k)) as f64 * self.tick_s,
                                self.t_max_star_s,
                                self.safety_margin_s,
                            ) =>
                        {
                            used.push(dt);
                            (uc, Mode::Central)
                        }
                        _ => (pfl::decentralized_u(dw, alpha[g]), Mode::Local),
                    },
                    Law::DiPfl => {
                        // Own speed fresh, the area's as last heard.
                        let area = &areas.members[areas.area_of[g]];
                        let (mut sum, mut n) = (dw, 1.0);
                        for &o in area.iter().filter(|&&o| o != g) {
                            if let Some(smp) = self.heard[g][o] {
                                sum += smp.omega_pu - 1.0;
                                n += 1.0;
                                used.push(smp.sample_tick);
                            }
                        }
                        self.omega_hat[g] =
                            pfl::dipfl_reference_step(self.omega_hat[g], self.gamma_per_s, sum / n, self.tick_s);
                        (self.dipfl_first_level(g, dw, self.omega_hat[g], local), Mode::Distributed)
                    }
                    Law::HeadPfl => (pfl::centralized_u(self.pm[g] - local.pe_pu[g], dw, alpha[g]), Mode::Central),
                    Law::HeadPflCommunicated => {
                        let e = self.head_est[g].as_mut().expect("built with with_head_models");
                        match e.electrical_power() {
                            Some(oldest) => {
                                used.push(oldest);
                                (pfl::centralized_u(self.pm[g] - e.pe[g], dw, alpha[g]), Mode::Central)
                            }
                            None => (pfl::decentralized_u(dw, alpha[g]), Mode::Local),
                        }
                    }
                    Law::DiPflFollower => {
                        (self.dipfl_first_level(g, dw, self.ref_heard[g].unwrap_or(0.0), local), Mode::Distributed)
                    }
                }
            };
            u[g] = ug;
            if md != self.mode[g] || k == 0 {
                self.mode_changes.push((k, g, md));
                self.mode[g] = md;
            }
        }
    }

    fn references(&mut self, k: u64, out: &mut Vec<Outgoing>) {
        if k < self.activate_tick {
            return;
        }
        for &(l, member) in &self.ref_links {
            let head = self.areas.heads[self.areas.area_of[member]];
            if self.agents.contains(&head) {
                out.push((l, k, Msg::Reference { omega_hat_pu: self.omega_hat[head] }));
            }
        }
        // A C head relays the newest sample it holds of each member of
        // its area (once per sample), with the tick it was taken at.
        for (r, &(l, from, _)) in self.relays.iter().enumerate() {
            for &g in &self.areas.members[self.areas.area_of[from]] {
                if g == from {
                    continue;
                }
                if let Some(smp) = self.heard[from][g]
                    && self.relayed[r][g].is_none_or(|t| t < smp.sample_tick)
                {
                    self.relayed[r][g] = Some(smp.sample_tick);
                    out.push((l, smp.sample_tick, Msg::Meas(smp)));
                }
            }
        }
    }

    fn take_mode_changes(&mut self) -> Vec<(u64, usize, Mode)> {
        std::mem::take(&mut self.mode_changes)
    }
}
