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

struct PlantProcess<'s, S: Service> {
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
    modbus: Option<super::modbus::ModbusPort>,
    pmu: Option<super::pmu::PmuPort>,
    /// `cosim inject` on the devices' links (the plant owns them), and
    /// device_injections.csv.
    control: Option<(shared_types::services::ControlRx<S>, super::emulator::InjectionLog)>,
}

impl<S: Service> PlantProcess<'_, S> {
    /// Live injections on the devices' links take effect at the start of
    /// the tick, as the emulator's do on the run's links; each is answered.
    /// Only outages and DoS windows: the devices' links carry frames and
    /// writes, not records an attack could rewrite.
    fn device_injections(&mut self, k: u64) -> Result<(), Error> {
        use shared_types::injection as ik;
        let Some((control, log)) = &mut self.control else { return Ok(()) };
        while let Some(sample) =
            control.injections.receive().map_err(|e| Error::Rejected(format!("plant-sim: control: {e:?}")))?
        {
            let inj = *sample.payload();
            let from = sample.header().publisher_id().value();
            drop(sample);
            let Ok(sel) = inj.selector() else { continue };
            let emu_result = match sel {
                crate::devices::PMU_LINK => self.pmu.as_mut().map(|p| p.inject(&inj, k)),
                crate::devices::MODBUS_LINK => self.modbus.as_mut().map(|m| m.inject(&inj, k)),
                _ => None,
            };
            // Any other selector is the emulator's to answer.
            let Some(result) = emu_result else { continue };
            let result = if matches!(inj.kind, ik::OUTAGE_START | ik::OUTAGE_STOP | ik::DOS_START | ik::DOS_STOP) {
                result
            } else {
                Err(Error::Injection(format!(
                    "injection on '{sel}': a device's link takes outages and DoS windows (it carries frames and writes, not records to attack or a queue to flood)"
                )))
            };
            let reply = match result {
                Ok((line, n)) => {
                    log.line(&line)?;
                    shared_types::InjectionReply::new(from, k, true, n as u32, "applied")
                }
                Err(e) => {
                    log.line(&crate::multi::refused_injection_line(&inj, k, &e.to_string()))?;
                    shared_types::InjectionReply::new(from, k, false, 0, &e.to_string())
                }
            };
            let _ = control.replies.send_copy(reply);
            let _ = control.ack.notify();
        }
        Ok(())
    }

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

impl<S: Service> Participant for PlantProcess<'_, S> {
    fn role(&mut self) -> &mut dyn Role {
        &mut self.role
    }

    fn begin_tick(&mut self, k: u64) -> Result<(), Failure> {
        self.device_injections(k).map_err(|e| Failure::new(FailureKind::Other, Some(k), e.to_string()))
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
        let fail = |e: Error| Failure::new(FailureKind::Other, Some(k), e.to_string());
        // Without a PMU stream a lockstep device is waited for every tick.
        let mut frames_out = self.pmu.is_none();
        if let Some(p) = &mut self.pmu {
            let side = &self.role.side;
            frames_out = p.tick(k, &side.plant, &side.meas.omega_pu).map_err(fail)? > 0;
        }
        if let Some(m) = &mut self.modbus {
            let frame = self.pmu.as_ref().and_then(|p| p.last_departure());
            m.tick(k, &mut self.role.u, frames_out, frame).map_err(fail)?;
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

/// Hold the plant before it joins until a PMU device has sent start
/// (`[pmu] wait_for_start`), for at most the join window, answering the
/// Modbus device meanwhile.
fn wait_for_devices(
    ctx: &Ctx,
    pmu: &mut Option<super::pmu::PmuPort>,
    modbus: &mut Option<super::modbus::ModbusPort>,
) -> Result<(), Error> {
    let Some(p) = pmu.as_mut().filter(|p| p.waits_for_start()) else { return Ok(()) };
    let until = Instant::now() + ctx.join;
    while !p.poll_before_start()? {
        if super::stop_requested() {
            return Err(Error::Rejected("plant-sim: stopped on request while waiting for a PMU device's start".into()));
        }
        if let Some(m) = modbus.as_mut() {
            m.poll_before_start();
        }
        if Instant::now() > until {
            return Err(Error::Rejected(format!(
                "plant-sim: pmu.wait_for_start: no device sent start to {} within the join window ({:.0} s)",
                p.serve(),
                ctx.join.as_secs_f64()
            )));
        }
        std::thread::sleep(std::time::Duration::from_millis(1));
    }
    Ok(())
}

/// The plant process.
pub fn run_plant<S: Service + 'static>(setup: &Setup, ctx: &Ctx) -> Result<(), Failure> {
    let me = "plant-sim";
    let n_areas = setup.areas.members.len();
    let schedule = Schedule::per_area(setup, setup.plant_links_have_lookahead());
    // The devices' ports are open before the run starts (a bad address or
    // a port in use stops it here, named), and a device that is to start
    // the PMU stream is waited for before this process joins: the others
    // wait for it within the join window, not the per-tick timeout.
    let mut modbus = setup
        .scenario
        .modbus
        .is_on()
        .then(|| super::modbus::ModbusPort::open(setup, &ctx.out, ctx.realtime.is_none()))
        .transpose()?;
    let mut pmu = setup.pmu.as_ref().map(|_| super::pmu::PmuPort::open(setup, &ctx.out, ctx.realtime)).transpose()?;
    wait_for_devices(ctx, &mut pmu, &mut modbus)?;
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
    let control = if setup.device_link_names().is_empty() {
        None
    } else {
        let rx = services::control_rx(net.node(), &ctx.run_id).map_err(Error::from)?;
        Some((rx, super::emulator::InjectionLog::create(&ctx.out.join("device_injections.csv"))?))
    };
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
        control,
    };
    let mut clock = match ctx.realtime {
        Some(factor) => {
            let mut pacing = Pacing::new(n_areas, setup.tick_s, factor);
            if let Some(p) = &mut p.pmu {
                p.set_paced(pacing.shared_t0(), factor);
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
    if let Some(m) = &mut p.modbus {
        m.finish(&ctx.out)?;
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
