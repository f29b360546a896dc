//! The participants of a tick as state machines over wire frames: the
//! plant, the channel emulator and the controllers. Each is driven by the
//! [`crate::schedule::Schedule`]: asked for its frame of a step
//! ([`Role::send`]) and given the frames sent to it ([`Role::take`]). The
//! same roles run in one process (the `drive` module) and each in its own
//! process (the `lockstep` module), so the two can only differ in how frames
//! move, never in what is done with them.
//!
//! Every frame is a slice of [`Record`]s, as on the wire; the emulator
//! queues the records themselves (checked, never rebuilt). Records from
//! another process are never trusted: every index and value is checked.

use crate::error::Error;
use crate::multi::{check_record, decode, encode, finite};
use crate::schedule::{Party, Phase, Schedule, Step};
use crate::setup::Setup;
use crate::sides::{ControlSide, PlantSide};
use comm_emulator::{Emulator, Envelope};
use controllers::agent::Outgoing;
use shared_types::{Record, kind};

/// One frame's records and the sender's compute time (what a frame's
/// header carries besides its tick, phase and sender).
#[derive(Debug, Default)]
pub struct Frame {
    pub records: Vec<Record>,
    /// The controller's compute time of this tick, ns (INPUTS frames).
    pub compute_ns: u32,
}

impl Frame {
    pub fn clear(&mut self) {
        self.records.clear();
        self.compute_ns = 0;
    }
}

/// What happened when a role finished its tick.
#[derive(Debug, Clone, PartialEq)]
pub enum Flow {
    Continue,
    /// The simulation diverged (a state became NaN or infinite): the run
    /// ends here, unstable; what came before is kept.
    Diverged(String),
}

/// A participant's part of each tick.
pub trait Role {
    /// Who this is.
    fn party(&self) -> Party;
    /// This role's frame of `step` at tick k, into `frame` (cleared).
    fn send(&mut self, k: u64, step: Step, frame: &mut Frame) -> Result<(), Error>;
    /// One frame of `phase` at tick k from `from`.
    fn take(&mut self, k: u64, phase: Phase, from: Party, frame: &[Record], compute_ns: u32) -> Result<(), Error>;
    /// Every frame of `phase` this role waits for at k is taken.
    fn phase_done(&mut self, _k: u64, _phase: Phase) -> Result<(), Error> {
        Ok(())
    }
    /// The tick's last step is done.
    fn end_tick(&mut self, _k: u64) -> Result<Flow, Error> {
        Ok(Flow::Continue)
    }
}

/// The plant: it samples its sensors and reports its switching status at
/// the start of each tick, takes every controller's ESS inputs, holds them
/// over [k, k+1) and integrates.
pub struct PlantRole<'s> {
    setup: &'s Setup,
    pub side: PlantSide,
    /// The ESS inputs to apply over the tick, pu (held when none arrive).
    pub u: Vec<f64>,
    /// Which controller each generator's input comes from.
    controller_of_gen: Vec<usize>,
    /// How many scheduled events have been applied (the status version).
    applied: usize,
    /// The compute time of the last inputs taken, ns.
    pub last_compute_ns: u64,
}

impl<'s> PlantRole<'s> {
    pub fn new(setup: &'s Setup, schedule: &Schedule) -> Result<PlantRole<'s>, Error> {
        let m = setup.n_generators();
        Ok(PlantRole {
            side: PlantSide::new(setup)?,
            u: vec![0.0; m],
            controller_of_gen: (0..m).map(|g| schedule.controller_of_area(setup.areas.area_of[g])).collect(),
            applied: 0,
            last_compute_ns: 0,
            setup,
        })
    }

    /// The plant's frame of tick k: the status of the events applied at k
    /// (if any link carries status), every sensor sample on each of its
    /// links, then one LOCAL record per generator.
    fn plant_out(&mut self, k: u64, recs: &mut Vec<Record>) {
        let setup = self.setup;
        let side = &mut self.side;
        let new_events = side.plant.events_this_tick().len();
        if !setup.status_links().is_empty() && new_events > 0 {
            self.applied += new_events;
            for &l in setup.status_links() {
                recs.push(Record {
                    link: l as u32,
                    kind: kind::STATUS,
                    sample_tick: k,
                    version: self.applied as u32,
                    ..Record::EMPTY
                });
            }
        }
        side.observe(setup);
        if k.is_multiple_of(setup.scenario.control.sensor_period_ticks) {
            let meas = &side.meas;
            for g in 0..setup.n_generators() {
                for &l in setup.sensor_links_of(g) {
                    recs.push(Record {
                        link: l as u32,
                        kind: kind::MEASUREMENT,
                        sample_tick: k,
                        generator: g as u32,
                        version: 0,
                        f: [meas.delta_rad[g], meas.omega_pu[g], meas.eqp_pu[g], meas.edp_pu[g]],
                    });
                }
            }
        }
        for g in 0..setup.n_generators() {
            recs.push(Record {
                link: u32::MAX,
                kind: kind::LOCAL,
                sample_tick: k,
                generator: g as u32,
                version: 0,
                f: [side.meas.omega_pu[g], side.meas.pe_pu[g], 0.0, 0.0],
            });
        }
    }

    /// Controller `c`'s ESS inputs into `u` (every value checked: across
    /// processes the memory is another process's).
    pub fn apply_inputs(&mut self, c: usize, k: u64, recs: &[Record]) -> Result<(), Error> {
        let m = self.setup.n_generators();
        for r in recs {
            let g = r.generator as usize;
            if r.kind != kind::INPUT || g >= m || self.controller_of_gen[g] != c || !r.f[0].is_finite() {
                return Err(Error::Rejected(format!(
                    "plant-sim: input record {r:?} from controller --area {} at tick {k} rejected (kind, generator of another area, or value)",
                    c + 1
                )));
            }
            self.u[g] = r.f[0];
        }
        Ok(())
    }
}

impl Role for PlantRole<'_> {
    fn party(&self) -> Party {
        Party::Plant
    }

    fn send(&mut self, k: u64, step: Step, frame: &mut Frame) -> Result<(), Error> {
        match step.phase {
            Phase::PlantOut => {
                self.plant_out(k, &mut frame.records);
                Ok(())
            }
            p => Err(Error::Rejected(format!("plant-sim: sends no {p:?} frame"))),
        }
    }

    fn take(&mut self, k: u64, phase: Phase, from: Party, recs: &[Record], compute_ns: u32) -> Result<(), Error> {
        match (phase, from) {
            (Phase::Inputs, Party::Controller(c)) => {
                self.last_compute_ns = compute_ns as u64;
                self.apply_inputs(c, k, recs)
            }
            _ => Err(Error::Rejected(format!("plant-sim: takes no {phase:?} frame from {from:?}"))),
        }
    }

    /// Hold the inputs over [k, k+1) and integrate (not after the last tick).
    fn end_tick(&mut self, k: u64) -> Result<Flow, Error> {
        if k >= self.setup.n_ticks {
            return Ok(Flow::Continue);
        }
        Ok(match self.side.step_or_diverge(&self.u)? {
            Some(why) => Flow::Diverged(why),
            None => Flow::Continue,
        })
    }
}

/// The channel emulator: it owns the links, so every message on a link
/// passes it; it queues the records it is given and releases each at its
/// delivery tick, to the controller of the link's destination.
pub struct EmulatorRole<'s> {
    setup: &'s Setup,
    pub emu: Emulator<Record>,
    /// The controller each link delivers to.
    controller_of_link: Vec<usize>,
    /// What is due for each controller and not yet sent.
    due: Vec<Vec<Record>>,
    delivered: Vec<Envelope<Record>>,
    refs: Vec<Record>,
    /// The tick whose second release (after the central commands) is done.
    released_b: Option<u64>,
    /// How long each message stayed in the emulator (simulated time).
    pub latency: crate::latency::Recorder,
}

impl<'s> EmulatorRole<'s> {
    pub fn new(setup: &'s Setup, schedule: &Schedule) -> Result<EmulatorRole<'s>, Error> {
        let centre = schedule.centre().unwrap_or(0);
        let controller_of_link = (0..setup.link_specs.len())
            .map(|l| match setup.destination(l) {
                Some(g) => schedule.controller_of_area(setup.areas.area_of[g]),
                None => centre,
            })
            .collect();
        Ok(EmulatorRole {
            emu: Emulator::new(setup.link_specs.clone(), setup.scenario.seed, setup.tick_s)?
                .with_corruptor(flip_value_bit)
                .with_tamperer(tamper),
            controller_of_link,
            due: vec![Vec::new(); schedule.groups().len()],
            delivered: Vec::new(),
            refs: Vec::new(),
            released_b: None,
            latency: Default::default(),
            setup,
        })
    }

    /// Release every message due at k to its controller's pile.
    fn release(&mut self, k: u64) {
        self.emu.deliver_due(k, &mut self.delivered);
        for env in self.delivered.drain(..) {
            let us = ((env.deliver_tick - env.sent_tick) as f64 * self.setup.tick_s * 1e6).round() as u64;
            self.latency.record("emulator_residence", "us_sim", us);
            self.due[self.controller_of_link[env.link]].push(env.payload);
        }
    }

    /// Enter a checked record into its link at tick k (a drop is the
    /// link's doing, counted by it).
    fn enter(&mut self, k: u64, r: &Record) -> Result<(), Error> {
        let (link, sample_tick) = check_record(self.setup, "comm-emulator", k, r)?;
        let _ = self.emu.send(link, k, sample_tick, *r);
        Ok(())
    }
}

/// A message delivered corrupted (`corrupt_deliver`): one bit of its four
/// values flips (bit mod 256); the header (link, kind, generator, tick)
/// stays, so it reaches its controller. A value no longer finite fails
/// every receiver's frame check: false, and the message is dropped.
pub fn flip_value_bit(r: &mut Record, bit: u32) -> bool {
    let b = bit % 256;
    let v = &mut r.f[(b / 64) as usize];
    *v = f64::from_bits(v.to_bits() ^ (1u64 << (b % 64)));
    v.is_finite()
}

/// An attack's change to a record (`[[attack]]`): bias and scaling of the
/// values its mask names (in the record's order), or a fresh stamp.
fn tamper(r: &mut Record, t: comm_emulator::Tamper) {
    use comm_emulator::Tamper::*;
    match t {
        Bias { offset, fields } => (0..4).filter(|i| fields & (1 << i) != 0).for_each(|i| r.f[i] += offset),
        Scale { factor, fields } => (0..4).filter(|i| fields & (1 << i) != 0).for_each(|i| r.f[i] *= factor),
        Restamp { sample_tick } => r.sample_tick = sample_tick,
    }
}

impl Role for EmulatorRole<'_> {
    fn party(&self) -> Party {
        Party::Emulator
    }

    fn send(&mut self, k: u64, step: Step, frame: &mut Frame) -> Result<(), Error> {
        let Party::Controller(c) = step.to else {
            return Err(Error::Rejected(format!("comm-emulator: sends no frame to {:?}", step.to)));
        };
        match step.phase {
            // Deliveries before the central commands: the centre's part.
            Phase::DeliverA => self.release(k),
            // The rest, with what the commands made due.
            Phase::DeliverB if self.released_b != Some(k) => {
                self.released_b = Some(k);
                self.release(k);
            }
            Phase::DeliverB => {}
            p => return Err(Error::Rejected(format!("comm-emulator: sends no {p:?} frame"))),
        }
        frame.records.append(&mut self.due[c]);
        Ok(())
    }

    fn take(&mut self, k: u64, phase: Phase, _from: Party, recs: &[Record], _compute_ns: u32) -> Result<(), Error> {
        match phase {
            Phase::PlantOut => {
                let m = self.setup.n_generators();
                for r in recs {
                    if r.kind == kind::LOCAL {
                        if r.generator as usize >= m || !r.f.iter().all(|x| x.is_finite()) {
                            return Err(Error::Rejected(format!(
                                "comm-emulator: local measurement {r:?} at tick {k} rejected"
                            )));
                        }
                    } else {
                        self.enter(k, r)?;
                    }
                }
                Ok(())
            }
            Phase::Commands => recs.iter().try_for_each(|r| self.enter(k, r)),
            Phase::References => {
                for r in recs {
                    check_record(self.setup, "comm-emulator", k, r)?;
                    self.refs.push(*r);
                }
                Ok(())
            }
            p => Err(Error::Rejected(format!("comm-emulator: takes no {p:?} frame"))),
        }
    }

    /// References enter their links in link order, however many
    /// controllers sent them and in whatever order their frames came.
    fn phase_done(&mut self, k: u64, phase: Phase) -> Result<(), Error> {
        if phase == Phase::References {
            self.refs.sort_by_key(|r| r.link);
            for i in 0..self.refs.len() {
                let r = self.refs[i];
                let _ = self.emu.send(r.link as usize, k, r.sample_tick, r);
            }
            self.refs.clear();
        }
        Ok(())
    }
}

/// A controller (one area's across processes; every area's in one
/// process): an [`crate::sides::ControlSide`] fed the frames of its tick.
pub struct ControllerRole<'s> {
    setup: &'s Setup,
    index: usize,
    /// The participant's name in messages.
    me: String,
    pub side: ControlSide,
    /// The generators whose ESS this controller drives.
    agents: Vec<usize>,
    /// Per generator: whether it is one of `agents`.
    mine: Vec<bool>,
    /// Its generators' local measurements: speed and electrical power, no
    /// delay (docs/controllers.md); the other fields stay zero.
    local: plant_sim::Measurements,
    out: Vec<Outgoing>,
    u: Vec<f64>,
}

impl<'s> ControllerRole<'s> {
    /// Controller `index` of `schedule`, driving `side`.
    pub fn new(setup: &'s Setup, schedule: &Schedule, index: usize, side: ControlSide) -> ControllerRole<'s> {
        let m = setup.n_generators();
        let agents: Vec<usize> =
            (0..m).filter(|&g| schedule.groups()[index].contains(&setup.areas.area_of[g])).collect();
        let areas = &schedule.groups()[index];
        let me =
            if areas.len() == 1 { format!("controller --area {}", areas[0] + 1) } else { "controller".to_string() };
        let zeros = vec![0.0; m];
        let local = plant_sim::Measurements {
            delta_rad: zeros.clone(),
            omega_pu: vec![1.0; m],
            pe_pu: zeros.clone(),
            pa_pu: zeros.clone(),
            eqp_pu: zeros.clone(),
            edp_pu: zeros.clone(),
            vt_pu: zeros.clone(),
            efd_pu: zeros.clone(),
            pm_pu: zeros,
            ..Default::default()
        };
        let mine = (0..m).map(|g| agents.contains(&g)).collect();
        ControllerRole { setup, index, me, side, agents, mine, local, out: Vec::new(), u: vec![0.0; m] }
    }

    fn encode_out(&mut self, frame: &mut Frame) {
        frame.records.extend(self.out.drain(..).map(|(l, st, msg)| encode(l, st, &msg)));
    }
}

impl Role for ControllerRole<'_> {
    fn party(&self) -> Party {
        Party::Controller(self.index)
    }

    fn send(&mut self, k: u64, step: Step, frame: &mut Frame) -> Result<(), Error> {
        match step.phase {
            Phase::Commands => {
                self.side.central_commands(self.setup, k, &mut self.out);
                self.encode_out(frame);
            }
            Phase::Inputs => {
                self.side.agent_inputs(self.setup, k, &self.local, &mut self.u);
                for &g in &self.agents {
                    frame.records.push(Record {
                        link: u32::MAX,
                        kind: kind::INPUT,
                        sample_tick: k,
                        generator: g as u32,
                        version: 0,
                        f: [self.u[g], 0.0, 0.0, 0.0],
                    });
                }
                frame.compute_ns = self.side.last_compute_ns().min(u32::MAX as u64) as u32;
            }
            Phase::References => {
                self.side.references(self.setup, k, &mut self.out);
                self.encode_out(frame);
            }
            p => return Err(Error::Rejected(format!("{}: sends no {p:?} frame", self.me))),
        }
        Ok(())
    }

    fn take(&mut self, k: u64, phase: Phase, _from: Party, recs: &[Record], _compute_ns: u32) -> Result<(), Error> {
        match phase {
            Phase::DeliverA | Phase::DeliverB => {
                for r in recs {
                    let (link, st, payload) = decode(self.setup, &self.me, k, r)?;
                    let env = Envelope {
                        link,
                        seq: 0,
                        sample_tick: st,
                        sent_tick: k,
                        deliver_tick: k,
                        corrupt_bit: None,
                        copy: false,
                        payload,
                    };
                    self.side.receive(self.setup, env)?;
                }
                Ok(())
            }
            // The plant's frame: this controller's local measurements.
            Phase::PlantOut => {
                let m = self.setup.n_generators();
                for r in recs.iter().filter(|r| r.kind == kind::LOCAL) {
                    let g = r.generator as usize;
                    if g >= m {
                        return Err(Error::Rejected(format!(
                            "{}: local measurement of generator {g} at tick {k} rejected",
                            self.me
                        )));
                    }
                    if self.mine[g] {
                        finite(&self.me, "a local measurement", &r.f, k)?;
                        self.local.omega_pu[g] = r.f[0];
                        self.local.pe_pu[g] = r.f[1];
                    }
                }
                Ok(())
            }
            p => Err(Error::Rejected(format!("{}: takes no {p:?} frame", self.me))),
        }
    }
}
