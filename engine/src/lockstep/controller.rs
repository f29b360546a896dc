//! One area's controller process: its role (the paper's laws or a user's
//! [`controllers::agent::AreaController`]), and its modes file at the end.

use super::clock::Clock;
use super::{Drive, Participant, Wiring, announce_stop, barrier, context_switches, drive, write_waits};
use crate::error::Error;
use crate::failure::Failure;
use crate::multi::Ctx;
use crate::results::modes_csv;
use crate::roles::{ControllerRole, Role};
use crate::schedule::{Party, Phase, Schedule};
use crate::setup::Setup;
use crate::sides::ControlSide;
use crate::transport::Net;
use iceoryx2::service::Service;
use shared_types::services::{self, Ports};
use shared_types::{SENDER_CONTROLLER_BASE, SENDER_EMULATOR, SENDER_PLANT};

struct ControllerProcess<'s> {
    role: ControllerRole<'s>,
}

impl Participant for ControllerProcess<'_> {
    fn role(&mut self) -> &mut dyn Role {
        &mut self.role
    }
}

/// One area's controller process (area 0-based), with the paper's laws.
pub fn run_controller<S: Service + 'static>(setup: &Setup, ctx: &Ctx, area: usize) -> Result<(), Failure> {
    run_controller_with::<S>(setup, ctx, area, &|a| crate::sides::paper_controller(setup, a))
}

/// One area's controller process running a controller of the user's
/// (`factory` is called once, with what the area's controller is given).
pub fn run_controller_with<S: Service + 'static>(
    setup: &Setup,
    ctx: &Ctx,
    area: usize,
    factory: &crate::sides::ControllerFactory,
) -> Result<(), Failure> {
    let n_areas = setup.areas.members.len();
    if area >= n_areas {
        return Err(Error::Rejected(format!("controller --area {}: the scenario has {n_areas} areas", area + 1)).into());
    }
    let me = format!("controller --area {}", area + 1);
    let my_id = SENDER_CONTROLLER_BASE + area as u32;
    let schedule = Schedule::per_area(setup, setup.plant_links_have_lookahead());
    let net = Net::<S>::open(ctx, &format!("controller-{}", area + 1), my_id)?;
    let hosts_centre = schedule.centre() == Some(area);
    let sends_links = hosts_centre || schedule.sends_references(area);
    let (emu, plant) = ([SENDER_EMULATOR], [SENDER_PLANT]);
    let mut wiring = Wiring::new();
    let deliveries = net.rx(&services::emu_to_ctrl(&ctx.run_id, area + 1), Ports::ONE_TO_ONE, &emu)?;
    wiring.add_rx(&[Phase::DeliverA, Phase::DeliverB], deliveries);
    let measurements = net.rx(&services::plant_to_all(&ctx.run_id), Ports::plant_to_all(n_areas), &plant)?;
    wiring.add_rx(&[Phase::PlantOut], measurements);
    let to_plant = net.tx(&services::ctrl_to_plant(&ctx.run_id), Ports::ctrls_to_one(n_areas), &plant)?;
    wiring.add_tx(&[Phase::Inputs], Some(Party::Plant), to_plant);
    if sends_links {
        let to_emu = net.tx(&services::ctrl_to_emu(&ctx.run_id), Ports::ctrls_to_one(n_areas), &emu)?;
        wiring.add_tx(&[Phase::Commands, Phase::References], Some(Party::Emulator), to_emu);
    }
    let agents = setup.areas.members[area].clone();
    let info = setup.area_setup(area, &agents, hosts_centre);
    let mut side = ControlSide::with_controller(factory(&info)?);
    barrier(ctx, &net, &me, &wiring.publishers())?;
    let switches = context_switches();
    side.set_series_suffix(&format!("_area{}", area + 1));
    let mut p = ControllerProcess { role: ControllerRole::new(setup, &schedule, area, side) };
    let mut d = Drive::default();
    let plan = schedule.plan(Party::Controller(area));
    let result = drive(setup, ctx, &me, my_id, &plan, &wiring, &mut p, &mut Clock::AsFastAsPossible, &mut d);
    p.role.side.latency.write(&ctx.out.join("latency"))?;
    write_waits(ctx, my_id, &d.waits, switches);
    std::fs::write(ctx.out.join(format!("modes_area{}.csv", area + 1)), modes_csv(&p.role.side.take_mode_changes()))
        .map_err(|e| Error::Rejected(format!("{me}: modes: {e}")))?;
    if result.is_err() {
        announce_stop(ctx, &me, d.at, my_id, setup.digest64, &wiring.publishers());
    } else {
        net.finish();
    }
    result
}
