//! A controller of one's own for one area of a cosim run, as a separate
//! program. `cosim run` starts it and supervises it like its own
//! participants:
//!
//!     cargo build --release --manifest-path examples/rust-participant/Cargo.toml --target-dir target
//!     cosim run --external-controller 3 \
//!       --external-command "target/release/rust-participant --run {run} --scenario {scenario} --area {area}"
//!
//! The law here: each agent of the area pushes its machine back to
//! synchronous speed with its storage in proportion to its own speed
//! deviation, outside a small deadband, from the time control starts
//! (u = -K (omega - 1 -+ band), K = alpha_i, clamped to the storage's
//! power limit). `--paper` runs the paper's laws instead, built by the
//! same factory the built-in controllers use: the run's results are then
//! byte for byte those of the all-Rust run.

use controllers::ControllerError;
use controllers::agent::{AreaController, AreaSetup, Msg};
use cosim_engine::external::Join;
use plant_sim::Measurements;

/// Proportional storage control with a deadband, on local measurements.
struct Proportional {
    agents: Vec<usize>,
    activate_tick: u64,
    gain: Vec<f64>,
    capacity_pu: Vec<f64>,
    band_pu: f64,
}

impl Proportional {
    fn new(a: &AreaSetup) -> Proportional {
        Proportional {
            agents: a.agents.to_vec(),
            activate_tick: a.activate_tick,
            gain: a.alpha.to_vec(),
            capacity_pu: a.ess_capacity_pu.to_vec(),
            band_pu: 1e-4,
        }
    }
}

impl AreaController for Proportional {
    fn receive(&mut self, _link: usize, _msg: Msg) -> Result<(), ControllerError> {
        // A local law: what the scenario's links deliver is not used.
        Ok(())
    }

    fn inputs(&mut self, tick: u64, local: &Measurements, u: &mut [f64], _used: &mut Vec<u64>) {
        for &g in &self.agents {
            let dev = local.omega_pu[g] - 1.0;
            let e = if dev.abs() <= self.band_pu { 0.0 } else { dev - self.band_pu * dev.signum() };
            let c = self.capacity_pu.get(g).copied().unwrap_or(f64::INFINITY);
            u[g] = if tick < self.activate_tick { 0.0 } else { (-self.gain[g] * e).clamp(-c, c) };
        }
    }
}

fn main() -> std::process::ExitCode {
    let mut args: Vec<String> = std::env::args().skip(1).collect();
    let paper = args.iter().any(|a| a == "--paper");
    args.retain(|a| a != "--paper");
    let result = Join::from_args(args).and_then(|join| {
        if paper {
            // The paper's laws need the run's whole set-up (links, t^max*, areas).
            let s = cosim_engine::load::load_scenario(Some(&join.scenario))?;
            let setup = cosim_engine::runner::Setup::new(&s, &cosim_engine::load::case_of(&s)?)?;
            join.run_controller(&|a: &AreaSetup| cosim_engine::runner::paper_controller(&setup, a))
        } else {
            join.run_controller(&|a: &AreaSetup| Ok(Box::new(Proportional::new(a)) as _))
        }
    });
    match result {
        Ok(()) => std::process::ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {e}");
            std::process::ExitCode::from(1)
        }
    }
}
