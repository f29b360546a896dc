//! The plant's process: its role, the trajectory written row by row, and
//! its clock (as fast as the controllers answer, or paced to the wall
//! clock).

use super::clock::{Clock, Pacing, REALTIME_START_MARGIN};
use super::{Drive, Participant, Wiring, announce_stop, barrier, context_switches, drive, write_waits};
use crate::error::Error;
use crate::failure::{Failure, FailureKind};
use crate::multi::Ctx;
use crate::results::TrajectoryWriter;
use crate::roles::{PlantRole, Role};
use crate::schedule::{Party, Phase, Schedule};
use crate::setup::Setup;
use crate::transport::Net;
use iceoryx2::service::Service;
use shared_types::services::{self, Ports};
use shared_types::{SENDER_CONTROLLER_BASE, SENDER_EMULATOR, SENDER_PLANT};
use std::time::Instant;

struct PlantProcess<'s> {
    role: PlantRole<'s>,
    out: std::path::PathBuf,
    traj: TrajectoryWriter,
    // Row k (the measurements at k and the inputs applied over [k, k+1))
    // is written after tick k + 1's frame is out, while the controllers
    // compute, not on the plant's critical path.
    row: plant_sim::Measurements,
    row_buses: crate::columns::BusMeter,
    row_u: Vec<f64>,
    row_pending: bool,
    rows: u64,
    modbus: Option<ModbusPort>,
    pmu: Option<super::pmu::PmuPort>,
}

/// Storage set-points over Modbus TCP (`cosim run --modbus`): polled at
/// the end of every tick, before the plant integrates; an enabled unit's
/// set-point replaces its law's input over that tick. Every request is
/// logged in modbus.csv with its tick.
struct ModbusPort {
    server: edge::modbus::Server,
    map: edge::modbus::Setpoints,
    outcomes: Vec<edge::modbus::Outcome>,
    log: std::fs::File,
    names: Vec<String>,
}

impl ModbusPort {
    fn open(addr: &str, setup: &Setup, out: &std::path::Path) -> Result<ModbusPort, Error> {
        let server = edge::modbus::Server::bind(addr)
            .map_err(|e| Error::Rejected(format!("plant-sim: --modbus {addr}: {e}")))?;
        let limits = setup.plant_config.ess_capacity_pu.clone().unwrap_or_else(|| vec![0.0; setup.n_generators()]);
        let path = out.join("modbus.csv");
        let mut log =
            std::fs::File::create(&path).map_err(|e| Error::Rejected(format!("plant-sim: {}: {e}", path.display())))?;
        std::io::Write::write_all(&mut log, b"tick,what,generator,value_pu,code,reason\n")
            .map_err(|e| Error::Rejected(format!("plant-sim: modbus.csv: {e}")))?;
        Ok(ModbusPort {
            server,
            map: edge::modbus::Setpoints::new(limits),
            outcomes: Vec::new(),
            log,
            names: setup.names.clone(),
        })
    }

    /// Serve what came in at tick `k`, log it, and put the enabled units'
    /// set-points into `u`.
    fn tick(&mut self, k: u64, u: &mut [f64]) -> Result<(), Error> {
        let names = &self.names;
        use edge::modbus::Outcome::*;
        self.server.poll(&mut self.map, &mut self.outcomes);
        for o in self.outcomes.drain(..) {
            let lines: Vec<String> = match o {
                Read => vec![],
                Setpoints(v) => v.iter().map(|(g, x)| format!("{k},setpoint,{},{x},,", names[*g])).collect(),
                Enables(v) => v
                    .iter()
                    .map(|(g, on)| format!("{k},{},{},,,", if *on { "enable" } else { "disable" }, names[*g]))
                    .collect(),
                Refused { function, code, why } => {
                    vec![format!("{k},refused,,,{code},\"function {function}: {}\"", why.replace('"', "'"))]
                }
                Malformed(why) => vec![format!("{k},malformed,,,,\"{}\"", why.replace('"', "'"))],
            };
            for l in lines {
                std::io::Write::write_all(&mut self.log, format!("{l}\n").as_bytes())
                    .map_err(|e| Error::Rejected(format!("plant-sim: modbus.csv: {e}")))?;
            }
        }
        for (g, on) in self.map.enabled.iter().enumerate() {
            if *on {
                u[g] = self.map.value_pu[g] as f64;
            }
        }
        Ok(())
    }
}

impl PlantProcess<'_> {
    fn write_row(&mut self) -> Result<(), Failure> {
        if self.row_pending {
            self.traj
                .row(&self.row, &self.row_u, &self.row_buses)
                .map_err(|e| Error::Rejected(format!("plant-sim: trajectory.csv: {e}")))?;
            self.row_pending = false;
        }
        Ok(())
    }
}

impl Participant for PlantProcess<'_> {
    fn role(&mut self) -> &mut dyn Role {
        &mut self.role
    }

    fn sent(&mut self, _k: u64, _phase: Phase) -> Result<(), Failure> {
        self.write_row()
    }

    fn end_tick(&mut self, k: u64) -> Result<(), Failure> {
        if k.is_multiple_of(1000) {
            // For the orchestrator's progress line (a person watching).
            let _ = std::fs::write(self.out.join("progress.txt"), format!("{k}\n"));
        }
        let side = &self.role.side;
        copy_measurements(&side.meas, &mut self.row);
        self.row_buses.v_pu.clone_from(&side.buses.v_pu);
        self.row_buses.f_hz.clone_from(&side.buses.f_hz);
        if let Some(p) = &mut self.pmu {
            let side = &self.role.side;
            p.tick(k, &side.plant, &side.meas.omega_pu)
                .map_err(|e| Failure::new(FailureKind::Other, Some(k), e.to_string()))?;
        }
        if let Some(m) = &mut self.modbus {
            m.tick(k, &mut self.role.u).map_err(|e| Failure::new(FailureKind::Other, Some(k), e.to_string()))?;
        }
        match self.role.end_tick(k).map_err(|m| Failure::new(FailureKind::Other, Some(k), m.to_string()))? {
            crate::roles::Flow::Continue => {}
            crate::roles::Flow::Diverged(why) => return Err(Failure::new(FailureKind::Other, Some(k), why)),
        }
        self.row_u.copy_from_slice(self.role.side.plant.u_applied_pu());
        self.row_pending = true;
        self.rows = k + 1;
        Ok(())
    }
}

/// Copy `from` into `to` (no allocation once `to` has its size).
fn copy_measurements(from: &plant_sim::Measurements, to: &mut plant_sim::Measurements) {
    to.t_s = from.t_s;
    for (a, b) in [
        (&from.delta_rad, &mut to.delta_rad),
        (&from.omega_pu, &mut to.omega_pu),
        (&from.pe_pu, &mut to.pe_pu),
        (&from.efd_pu, &mut to.efd_pu),
        (&from.pm_pu, &mut to.pm_pu),
    ] {
        b.clear();
        b.extend_from_slice(a);
    }
}

/// The plant process.
pub fn run_plant<S: Service + 'static>(setup: &Setup, ctx: &Ctx) -> Result<(), Failure> {
    let me = "plant-sim";
    let n_areas = setup.areas.members.len();
    let schedule = Schedule::per_area(setup, setup.plant_links_have_lookahead());
    let net = Net::<S>::open(ctx, me, SENDER_PLANT)?;
    let ctrls: Vec<u32> = (0..n_areas).map(|a| SENDER_CONTROLLER_BASE + a as u32).collect();
    let mut everyone = vec![SENDER_EMULATOR];
    everyone.extend(&ctrls);
    let mut wiring = Wiring::new();
    wiring.add_tx(
        &[Phase::PlantOut],
        None,
        net.tx(&services::plant_to_all(&ctx.run_id), Ports::plant_to_all(n_areas), &everyone)?,
    );
    wiring
        .add_rx(&[Phase::Inputs], net.rx(&services::ctrl_to_plant(&ctx.run_id), Ports::ctrls_to_one(n_areas), &ctrls)?);
    // Everything slow (the power flow, the first factorization) before the
    // barrier, so tick 0 starts with every participant ready.
    let role = PlantRole::new(setup, &schedule)?;
    // The device's port is open before the run starts (a bad address or
    // a port in use stops it here, named).
    let modbus = ctx.modbus.as_deref().map(|a| ModbusPort::open(a, setup, &ctx.out)).transpose()?;
    let mut pmu = setup.pmu.as_ref().map(|_| super::pmu::PmuPort::open(setup, &ctx.out, ctx.realtime)).transpose()?;
    if let Some(p) = &mut pmu {
        p.wait_for_start(ctx.join)?;
    }
    barrier(ctx, &net, me, &wiring.publishers())?;
    let switches = context_switches();
    // The trajectory goes to disk row by row: what was done survives a kill.
    let bus_ids: Vec<u32> = setup.case.bus.iter().map(|b| b.id).collect();
    let machines = crate::columns::MachineName::of_case(&setup.case);
    let traj = TrajectoryWriter::create(
        &ctx.out.join("trajectory.csv"),
        &machines,
        role.side.plant.has_controls(),
        setup.columns(),
        &bus_ids,
    )
    .map_err(|e| Error::Rejected(format!("{me}: trajectory.csv: {e}")))?;
    let mut p = PlantProcess {
        role,
        out: ctx.out.clone(),
        traj,
        row: Default::default(),
        row_buses: Default::default(),
        row_u: vec![0.0; setup.n_generators()],
        row_pending: false,
        rows: 0,
        modbus,
        pmu,
    };
    let mut clock = match ctx.realtime {
        Some(factor) => {
            let pacing = Pacing::new(n_areas, setup.tick_s, factor);
            if let Some(p) = &mut p.pmu {
                p.set_paced(pacing.t0_ns(), factor);
            }
            Clock::Paced(pacing)
        }
        None => Clock::AsFastAsPossible,
    };
    let mut d = Drive::default();
    let loop_started = Instant::now();
    let plan = schedule.plan(Party::Plant);
    let result = drive(setup, ctx, me, SENDER_PLANT, &plan, &wiring, &mut p, &mut clock, &mut d);
    p.write_row()?;
    p.traj.finish().map_err(|e| Error::Rejected(format!("{me}: trajectory.csv: {e}")))?;
    let loop_s = loop_started.elapsed().as_secs_f64();
    if let (Some(factor), Clock::Paced(rt)) = (ctx.realtime, &clock) {
        let ticks = p.rows.saturating_sub(1) as f64;
        // Paced time runs from tick 0's start (after the start margin).
        let paced_s = loop_s - REALTIME_START_MARGIN.as_secs_f64();
        let achieved = ticks * setup.tick_s / paced_s.max(1e-9);
        rt.record_into(&mut d.latency);
        let report = rt.report(factor, achieved, ticks);
        std::fs::write(ctx.out.join("realtime.json"), report.to_string())
            .map_err(|e| Error::Rejected(format!("{me}: {e}")))?;
    }
    d.latency.write(&ctx.out.join("latency"))?;
    if let Some(pm) = &mut p.pmu {
        pm.finish(&ctx.out)?;
    }
    std::fs::write(ctx.out.join("loop_time_s.txt"), format!("{loop_s}\n"))
        .map_err(|e| Error::Rejected(format!("{me}: {e}")))?;
    write_waits(ctx, SENDER_PLANT, &d.waits, switches);
    if result.is_err() {
        announce_stop(ctx, me, p.role.side.plant.tick(), SENDER_PLANT, setup.digest64, &wiring.publishers());
    } else {
        net.finish();
    }
    result
}
