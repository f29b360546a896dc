//! One run's records in memory: the trajectory, the links' counters, the
//! modes, the latency histograms, and what they say (storage use, the
//! verdict).

use crate::setup::Setup;
use controllers::agent::Mode;
use controllers::areas::Areas;
use plant_sim::{Measurements, Plant};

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
    /// Each link's resolved channel keys (`[links]`, then its `[[link]]` rules).
    pub link_models: Vec<crate::scenario::Links>,
    /// The links each `[[attack]]` took in, by name.
    pub attack_links: Vec<Vec<String>>,
    pub link_counters: Vec<comm_emulator::Counters>,
    /// Each link's delivered delays (links.csv's delay_* columns).
    pub link_delays: Vec<comm_emulator::DelaySummary>,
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
            link_models: setup.link_models.clone(),
            attack_links: setup
                .attack_links
                .iter()
                .map(|ls| ls.iter().map(|&l| setup.link_names[l].clone()).collect())
                .collect(),
            link_counters: vec![],
            link_delays: vec![],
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
