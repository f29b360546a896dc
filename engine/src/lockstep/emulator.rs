//! The channel emulator's process: its role, live injections from `cosim
//! inject`, and injections.csv and links.csv kept on disk as the run goes.

use super::clock::Clock;
use super::{Drive, Participant, Wiring, announce_stop, barrier, context_switches, drive, write_waits};
use crate::error::Error;
use crate::failure::Failure;
use crate::multi::{Ctx, apply_injection, links_file};
use crate::roles::{EmulatorRole, Role};
use crate::schedule::{Party, Phase, Schedule};
use crate::setup::Setup;
use crate::transport::{Net, Tx};
use comm_emulator::Emulator;
use iceoryx2::service::Service;
use shared_types::services::{self, ControlRx, Ports};
use shared_types::{SENDER_CONTROLLER_BASE, SENDER_EMULATOR, SENDER_PLANT};

struct EmulatorProcess<'s, S: Service> {
    role: EmulatorRole<'s>,
    out: std::path::PathBuf,
    control: ControlRx<S>,
    link_names: Vec<String>,
    /// The devices' links (the plant answers injections on them).
    device_links: Vec<String>,
    injections: InjectionLog,
    counters_text: String,
}

impl<S: Service> Participant for EmulatorProcess<'_, S> {
    fn role(&mut self) -> &mut dyn Role {
        &mut self.role
    }

    fn begin_tick(&mut self, k: u64) -> Result<(), Failure> {
        let me = "comm-emulator";
        // From tick 0 on, so an emulator stopped early leaves its file.
        if k.is_multiple_of(LINKS_EVERY) {
            write_counters(&self.out, &self.link_names, &self.role.emu, &mut self.counters_text)
                .map_err(|e| Error::Rejected(format!("{me}: {e}")))?;
        }
        // Live injections take effect at the start of the tick, before
        // anything is sent at it.
        while let Some(sample) =
            self.control.injections.receive().map_err(|e| Error::Rejected(format!("{me}: control: {e:?}")))?
        {
            let inj = *sample.payload();
            let from = sample.header().publisher_id().value();
            drop(sample);
            // The devices' links are the plant's: it answers those.
            if inj.selector().is_ok_and(|s| self.device_links.iter().any(|d| d == s)) {
                continue;
            }
            // Each injection is answered, by the id of its sender.
            let reply = match apply_injection(&mut self.role.emu, &self.link_names, &inj, k) {
                Ok((line, n)) => {
                    self.injections.line(&line).map_err(|e| Error::Rejected(format!("{me}: {e}")))?;
                    shared_types::InjectionReply::new(from, k, true, n as u32, "applied")
                }
                Err(e) => {
                    self.injections
                        .line(&crate::multi::refused_injection_line(&inj, k, &e.to_string()))
                        .map_err(|e| Error::Rejected(format!("{me}: {e}")))?;
                    shared_types::InjectionReply::new(from, k, false, 0, &e.to_string())
                }
            };
            let _ = self.control.replies.send_copy(reply);
            let _ = self.control.ack.notify();
        }
        Ok(())
    }
}

/// The channel-emulator process: it owns the links, so every message on a
/// link passes it; it works one tick ahead of the plant where the links
/// allow it (the lockstep module's comment).
pub fn run_emulator<S: Service + 'static>(setup: &Setup, ctx: &Ctx) -> Result<(), Failure> {
    let me = "comm-emulator";
    let schedule = Schedule::per_area(setup, setup.plant_links_have_lookahead());
    let net = Net::<S>::open(ctx, me, SENDER_EMULATOR)?;
    let n_areas = setup.areas.members.len();
    let mut wiring = Wiring::new();
    let from_plant = net.rx(&services::plant_to_all(&ctx.run_id), Ports::plant_to_all(n_areas), &[SENDER_PLANT])?;
    wiring.add_rx(&[Phase::PlantOut], from_plant);
    let link_senders: Vec<u32> = (0..n_areas)
        .filter(|&a| schedule.sends_references(a) || schedule.centre() == Some(a))
        .map(|a| SENDER_CONTROLLER_BASE + a as u32)
        .collect();
    let from_ctrl = net.rx(&services::ctrl_to_emu(&ctx.run_id), Ports::ctrls_to_one(n_areas), &link_senders)?;
    wiring.add_rx(&[Phase::Commands, Phase::References], from_ctrl);
    for a in 0..n_areas {
        let to = [SENDER_CONTROLLER_BASE + a as u32];
        let tx: Tx = net.tx(&services::emu_to_ctrl(&ctx.run_id, a + 1), Ports::ONE_TO_ONE, &to)?;
        // One publisher per area carries both of its delivery phases.
        wiring.add_tx(&[Phase::DeliverA, Phase::DeliverB], Some(Party::Controller(a)), tx);
    }
    let control = services::control_rx(net.node(), &ctx.run_id).map_err(Error::from)?;
    let role = EmulatorRole::new(setup, &schedule)?;
    barrier(ctx, &net, me, &wiring.publishers())?;
    let switches = context_switches();
    let link_names = setup.link_names();
    // The run's link names, for `cosim inject` to check selectors against
    // before it sends anything (removed with the run's other files).
    let device_links = setup.device_link_names();
    let listing: String = link_names.iter().chain(&device_links).map(|n| format!("{n}\n")).collect();
    let _ = std::fs::write(links_file(&ctx.run_id), listing);
    // injections.csv and links.csv are on disk as the run goes (like the
    // plant's trajectory), so an emulator that dies or hangs leaves them:
    // each injection is written when applied, the counters every
    // `LINKS_EVERY` ticks.
    let injections =
        InjectionLog::create(&ctx.out.join("injections.csv")).map_err(|e| Error::Rejected(format!("{me}: {e}")))?;
    let mut p = EmulatorProcess {
        role,
        out: ctx.out.clone(),
        control,
        link_names,
        device_links,
        injections,
        counters_text: String::new(),
    };
    let mut d = Drive::default();
    let plan = schedule.plan(Party::Emulator);
    let result = drive(setup, ctx, me, SENDER_EMULATOR, &plan, &wiring, &mut p, &mut Clock::AsFastAsPossible, &mut d);
    let mut latency = d.latency;
    latency.series.extend(std::mem::take(&mut p.role.latency.series));
    latency.write(&ctx.out.join("latency"))?;
    write_waits(ctx, SENDER_EMULATOR, &d.waits, switches);
    write_counters(&ctx.out, &p.link_names, &p.role.emu, &mut p.counters_text)
        .map_err(|e| Error::Rejected(format!("{me}: {e}")))?;
    if result.is_err() {
        announce_stop(ctx, me, d.at, SENDER_EMULATOR, setup.digest64, &wiring.publishers());
    } else {
        net.finish();
    }
    result
}

/// Ticks between the emulator's writes of links.csv during a run.
const LINKS_EVERY: u64 = 100;

/// injections.csv, one line per injection, on disk as soon as it is applied.
pub(super) struct InjectionLog(std::fs::File);

impl InjectionLog {
    pub(super) fn create(path: &std::path::Path) -> Result<InjectionLog, Error> {
        let mut f = std::fs::File::create(path).map_err(|e| Error::Rejected(format!("{}: {e}", path.display())))?;
        std::io::Write::write_all(&mut f, format!("{}\n", crate::multi::INJECTIONS_CSV_HEADER).as_bytes())
            .map_err(|e| Error::Rejected(format!("injections.csv: {e}")))?;
        Ok(InjectionLog(f))
    }

    /// One unbuffered write per line: a reader sees whole lines only.
    pub(super) fn line(&mut self, line: &str) -> Result<(), Error> {
        std::io::Write::write_all(&mut self.0, format!("{line}\n").as_bytes())
            .map_err(|e| Error::Rejected(format!("injections.csv: {e}")))
    }
}

/// links.csv with the counters so far, written beside and moved in, so a
/// reader (or a kill) never meets half a file.
fn write_counters<M>(
    out: &std::path::Path,
    names: &[String],
    emu: &Emulator<M>,
    text: &mut String,
) -> Result<(), Error> {
    let tick_s = emu.tick_s();
    crate::results::links_csv_into(
        text,
        names,
        (0..emu.n_links()).map(|l| (emu.counters(l), emu.delays(l).summary(tick_s))),
    );
    let tmp = out.join("links.csv.new");
    std::fs::write(&tmp, text.as_bytes())
        .and_then(|_| std::fs::rename(&tmp, out.join("links.csv")))
        .map_err(|e| Error::Rejected(format!("links.csv: {e}")))
}
