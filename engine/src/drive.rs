//! The driver in one process: the schedule's steps of each tick, in
//! order, with every frame handed from its sender to its receiver in
//! memory. The roles are the ones the lockstep runs across processes
//! ([`crate::roles`]), so the two agree by construction.

use crate::record::RunResult;
use crate::roles::{ControllerRole, EmulatorRole, Flow, Frame, PlantRole, Role};
use crate::schedule::{Party, Phase, Schedule};
use crate::setup::Setup;
use crate::sides::ControlSide;
use controllers::agent::Mode;

/// Run `setup` with `sides[c]` the controller of `schedule`'s group c.
pub fn run(setup: &Setup, schedule: &Schedule, sides: Vec<ControlSide>) -> Result<RunResult, crate::error::Error> {
    let mut plant = PlantRole::new(setup, schedule)?;
    let mut emu = EmulatorRole::new(setup, schedule)?;
    let mut ctrls: Vec<ControllerRole> =
        sides.into_iter().enumerate().map(|(c, side)| ControllerRole::new(setup, schedule, c, side)).collect();
    let mut res = RunResult::new(setup, &plant.side.plant);
    let (mut plant_frame, mut frame) = (Frame::default(), Frame::default());
    for k in 0..=setup.n_ticks {
        if crate::stop::stop_requested() {
            res.interrupted_at = Some(k);
            break;
        }
        // The plant's frame first: the loop's time runs from its sending.
        let steps = schedule.tick(k);
        plant_frame.clear();
        if let Some(first) = steps.iter().find(|s| s.phase == Phase::PlantOut) {
            plant.send(k, *first, &mut plant_frame)?;
        }
        let loop_started = std::time::Instant::now();
        for (i, step) in steps.iter().enumerate() {
            let sent = if step.phase.is_broadcast() {
                &plant_frame
            } else {
                frame.clear();
                role(step.from, &mut plant, &mut emu, &mut ctrls).send(k, *step, &mut frame)?;
                &frame
            };
            let to = role(step.to, &mut plant, &mut emu, &mut ctrls);
            to.take(k, step.phase, step.from, &sent.records, sent.compute_ns)?;
            // The last frame of this phase to this receiver.
            if steps.get(i + 1).is_none_or(|n| n.phase != step.phase || n.to != step.to) {
                to.phase_done(k, step.phase)?;
            }
        }
        res.latency.record("loop_latency", "ns", loop_started.elapsed().as_nanos() as u64);
        res.record(&plant.side.meas);
        res.record_buses(&plant.side.buses);
        let flow = plant.end_tick(k)?;
        res.record_inputs(plant.side.plant.u_applied_pu());
        if let Flow::Diverged(why) = flow {
            // A diverged run ends here, unstable; what came before is kept.
            res.diverged = Some((k, why));
            break;
        }
    }
    res.link_counters = (0..emu.emu.n_links()).map(|l| emu.emu.counters(l)).collect();
    res.link_delays = (0..emu.emu.n_links()).map(|l| emu.emu.delays(l).summary(setup.tick_s)).collect();
    let mut modes: Vec<(u64, usize, Mode)> = ctrls.iter_mut().flat_map(|c| c.side.take_mode_changes()).collect();
    modes.sort_by_key(|&(k, g, _)| (k, g));
    res.mode_changes = modes;
    for series in [std::mem::take(&mut emu.latency.series)]
        .into_iter()
        .chain(ctrls.iter_mut().map(|c| std::mem::take(&mut c.side.latency.series)))
    {
        res.latency.series.extend(series);
    }
    Ok(res)
}

/// The role of `p`.
fn role<'a, 's>(
    p: Party,
    plant: &'a mut PlantRole<'s>,
    emu: &'a mut EmulatorRole<'s>,
    ctrls: &'a mut [ControllerRole<'s>],
) -> &'a mut dyn Role {
    match p {
        Party::Plant => plant,
        Party::Emulator => emu,
        Party::Controller(c) => &mut ctrls[c],
    }
}
