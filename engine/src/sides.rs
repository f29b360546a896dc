//! The plant's and the controllers' sides of the protocol: the plant with
//! its sensors, and a controller (the paper's laws or a user's) with its
//! compute time and the age of the data it used recorded.

use crate::error::Error;
use crate::setup::Setup;
use comm_emulator::Envelope;
use controllers::agent::{AreaController, AreaSetup, Mode, Msg, Outgoing};
use plant_sim::{Measurements, Plant};

/// The plant's side of the protocol: the plant, its sensors and its
/// switching status.
pub struct PlantSide {
    pub plant: Plant,
    pub meas: Measurements,
    /// The buses' |V| and frequency at the tick measured, when the
    /// scenario's `[output]` asks for them.
    pub buses: crate::columns::BusMeter,
    measure_buses: bool,
}

impl PlantSide {
    pub fn new(setup: &Setup) -> Result<PlantSide, Error> {
        let plant = Plant::new(&setup.case, setup.plant_config.clone(), setup.events.clone())?;
        let c = setup.columns();
        Ok(PlantSide {
            plant,
            meas: Measurements::default(),
            buses: Default::default(),
            measure_buses: c.voltage || c.frequency,
        })
    }

    /// Sample the plant at the tick it is at (and its buses, when the
    /// scenario's `[output]` asks for them).
    pub fn observe(&mut self, setup: &Setup) {
        self.plant.measure_into(&mut self.meas);
        if self.measure_buses {
            self.buses.observe(&self.plant, setup.case.frequency_hz, setup.tick_s);
        }
    }

    /// The same, telling a diverged simulation (a state became NaN or
    /// infinite: the system fell apart) apart from other errors.
    pub fn step_or_diverge(&mut self, u: &[f64]) -> Result<Option<String>, Error> {
        match self.plant.step(u) {
            Ok(()) => Ok(None),
            Err(e @ plant_sim::PlantError::NonFinite { .. }) => Ok(Some(e.to_string())),
            Err(e) => Err(e.into()),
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
    pub fn new(setup: &Setup, agents: Vec<usize>, with_central: bool) -> Result<ControlSide, Error> {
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
    pub fn receive(&mut self, _setup: &Setup, env: Envelope<Msg>) -> Result<(), Error> {
        Ok(self.ctrl.receive(env.link, env.payload)?)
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
pub type ControllerFactory<'f> = dyn Fn(&AreaSetup) -> Result<Box<dyn AreaController + Send>, Error> + 'f;

/// The paper's laws for one area (what [`ControlSide::new`] builds), as a
/// factory for the in-process runner (`runner::run_in_process_with`) and the participant runners.
pub fn paper_controller(setup: &Setup, a: &AreaSetup) -> Result<Box<dyn AreaController + Send>, Error> {
    let model = || Plant::new(&setup.case, setup.plant_config.clone(), vec![]);
    let c = &setup.scenario.control;
    let dipfl_law = c.dipfl_law();
    let ctrl =
        controllers::agent::PaperController::new(a, setup.laws.clone(), model()?, c.safety_margin_s, c.gamma_per_s)
            .with_dipfl_law(dipfl_law)
            .with_head_models(model)?;
    Ok(Box::new(ctrl))
}
