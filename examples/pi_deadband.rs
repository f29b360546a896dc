//! A control law of your own in the co-simulation: a PI frequency
//! controller with a deadband on every generator's ESS, written against
//! `controllers::agent::AreaController` and run through the default
//! scenario (NE-39, fault case 1, fibre links) in one process:
//!
//!     cargo run --release -p cosim --example pi_deadband
//!
//! Each agent uses only its own local speed (no links): inside the
//! deadband the input holds at zero; outside it,
//! u = -(KP e + KI integral of e), e = omega - 1 beyond the band, clamped to
//! the ESS capacity (the plant applies eq. 24's limit anyway). The run
//! prints the stability verdict next to the paper's adaptive law on the
//! same scenario.

use controllers::ControllerError;
use controllers::agent::{AreaController, AreaSetup, Msg};
use cosim::runner::{run_in_process, run_in_process_with, stability};
use cosim::scenario::Scenario;
use plant_sim::Measurements;

pub struct PiDeadband {
    agents: Vec<usize>,
    activate_tick: u64,
    tick_s: f64,
    capacity_pu: Vec<f64>,
    /// Gains per generator, scaled by its inertia (pu power per pu speed).
    kp: Vec<f64>,
    ki: Vec<f64>,
    band_pu: f64,
    integral: Vec<f64>,
}

impl PiDeadband {
    pub fn new(a: &AreaSetup) -> PiDeadband {
        let m = a.names.len();
        PiDeadband {
            agents: a.agents.to_vec(),
            activate_tick: a.activate_tick,
            tick_s: a.tick_s,
            capacity_pu: a.ess_capacity_pu.to_vec(),
            kp: (0..m).map(|g| a.alpha[g]).collect(),
            ki: (0..m).map(|g| 2.0 * a.alpha[g]).collect(),
            band_pu: 2e-4,
            integral: vec![0.0; m],
        }
    }
}

impl AreaController for PiDeadband {
    fn receive(&mut self, _link: usize, _msg: Msg) -> Result<(), ControllerError> {
        // Nothing arrives for a local law: the scenario's links still run.
        Ok(())
    }

    fn inputs(&mut self, tick: u64, local: &Measurements, u: &mut [f64], _used: &mut Vec<u64>) {
        for &g in &self.agents {
            if tick < self.activate_tick {
                u[g] = 0.0;
                continue;
            }
            let dev = local.omega_pu[g] - 1.0;
            let e = if dev.abs() <= self.band_pu { 0.0 } else { dev - self.band_pu * dev.signum() };
            self.integral[g] += e * self.tick_s;
            let c = self.capacity_pu.get(g).copied().unwrap_or(f64::INFINITY);
            u[g] = (-(self.kp[g] * e + self.ki[g] * self.integral[g])).clamp(-c, c);
        }
    }
}

pub fn main() -> Result<(), cosim::error::Error> {
    let scenario = Scenario::default();
    let case = plant_sim::Case::ne39();
    let mine = run_in_process_with(&scenario, &case, &|a: &AreaSetup| Ok(Box::new(PiDeadband::new(a)) as _))?;
    let paper = run_in_process(&scenario, &case)?;
    for (name, r) in [("PI with deadband (this example)", &mine), ("adaptive PFL (the paper's)", &paper)] {
        let st = stability(r, &r.h_s, scenario.stability.criteria());
        let worst = r.omega_pu.iter().flatten().map(|w| (w - 1.0).abs()).fold(0.0, f64::max);
        println!(
            "{name:<34} stable: {:<5} average stability time: {:>8} largest speed deviation: {worst:.2e} pu",
            st.stable,
            st.average_s.map(|t| format!("{t:.3} s")).unwrap_or_else(|| "-".into())
        );
    }
    Ok(())
}
