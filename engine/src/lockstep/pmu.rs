//! The plant's PMU stream (`[pmu]`, `cosim run --pmu`): at the end of
//! every tick, before the plant integrates, the buses' phasors at that
//! tick go into each PMU's estimator; the frames due up to the tick are
//! built, sent through the PMU -> device link of a channel emulator of
//! their own (delay, loss, outages and DoS windows as any link), and the
//! frames the link delivers at the tick go to the devices. Every frame's
//! fate is logged in pmu.csv, every command and connection in
//! pmu_events.csv; pmu.json sums them up.

use crate::devices::PmuSetup;
use crate::error::Error;
use comm_emulator::emulator::{Emulator, Envelope};
use comm_emulator::link::DropCause;
use edge::c37118::{PmuValues, Stamp};
use edge::pmu::Estimator;
use edge::stream::{Event, Frames, StreamServer};
use num_complex::Complex64 as C64;
use std::io::Write;

/// A frame delayed longer than this is lost for good (its slot reused).
const SLOT_SPAN_S: f64 = 10.0;
/// Time quality (FRACSEC's top byte): in real time at factor 1 the stamp
/// follows the host's clock within a second (code 0xA: within 1 s of UTC);
/// otherwise it is simulated time, not UTC (0xF: not reliable).
const QUALITY_WALL: u8 = 0x0A;
const QUALITY_SIMULATED: u8 = 0x0F;

struct Slot {
    frame: u64,
    /// The stream's IDCODE.
    stream: u16,
    t_s: f64,
    stamp: Stamp,
    sample_tick: u64,
    /// Sent into the link and not yet delivered (a frame still in flight
    /// when the run ends is logged as such).
    in_flight: bool,
    bytes: Vec<u8>,
}

#[derive(Default, Clone, Copy)]
struct Counts {
    built: u64,
    delivered: u64,
    expired: u64,
    to_nobody: u64,
    refused_commands: u64,
}

pub(super) struct PmuPort {
    setup: PmuSetup,
    /// Per stream (one, or one per PMU): its server and its link (index).
    servers: Vec<StreamServer>,
    /// Frames kept per stream (slot = stream x n_slots + frame mod n_slots).
    n_slots: usize,
    link_names: Vec<String>,
    est: Estimator,
    /// The buses the estimator follows (case.bus indices): the PMUs' and
    /// the far ends of the branches whose currents are reported.
    buses: Vec<usize>,
    /// Per site, per current: (branch, index of the near and far bus in `buses`, admittances).
    currents: Vec<Vec<Current>>,
    /// The case's bus numbers (`case.bus` order).
    bus_ids: Vec<u32>,
    v: Vec<C64>,
    work: Vec<C64>,
    sample: Vec<(f64, f64)>,
    values: Vec<PmuValues>,
    omega_prev: Vec<f64>,
    omega_now: Vec<f64>,
    tick_s: f64,
    emu: Emulator<u64>,
    slots: Vec<Slot>,
    delivered: Vec<Envelope<u64>>,
    events: Vec<Event>,
    log: std::io::BufWriter<std::fs::File>,
    events_log: std::fs::File,
    epoch_soc: u32,
    quality: u8,
    /// Real time: tick 0's start on the monotonic clock as the schedule
    /// stands (slips move it), and ns per tick.
    paced: Option<(std::rc::Rc<std::cell::Cell<u64>>, f64)>,
    lateness: crate::latency::Recorder,
    counts: Counts,
    primed: bool,
    last_departure: Option<(u64, u64)>,
}

/// A reported current: (branch, index of the near and far bus in the
/// estimator's buses, the near and far admittances of I = y_near V_near +
/// y_far V_far).
type Current = (usize, usize, usize, C64, C64);

/// The wall clock, since 1970: a device-edge read (the stamps' epoch and
/// the frames' departure times), never an input of the simulation.
#[allow(clippy::disallowed_methods)]
fn unix_now() -> std::time::Duration {
    std::time::SystemTime::now().duration_since(std::time::UNIX_EPOCH).unwrap_or_default()
}

/// Milliseconds to 3 decimals, or nothing (written without allocating).
struct Ms(Option<f64>);

impl std::fmt::Display for Ms {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self.0 {
            Some(ms) => write!(f, "{ms:.3}"),
            None => Ok(()),
        }
    }
}

fn io(what: &str, e: impl std::fmt::Display) -> Error {
    Error::Results(format!("plant-sim: {what}: {e}"))
}

impl PmuPort {
    /// Open the stream (a TCP port is listening when this returns) and
    /// the logs in `out`; `realtime` is the speed factor of a paced run.
    pub fn open(setup: &crate::setup::Setup, out: &std::path::Path, realtime: Option<f64>) -> Result<PmuPort, Error> {
        let p = setup.pmu.clone().expect("a PMU stream");
        let servers = p
            .streams
            .iter()
            .map(|st| {
                let frames = Frames { config: st.config.clone(), header: p.header.clone(), cfg3: p.cfg3 };
                StreamServer::open(st.serve, frames)
                    .map_err(|e| Error::Rejected(format!("plant-sim: pmu.serve = {}: {e}", st.serve)))
            })
            .collect::<Result<Vec<_>, Error>>()?;
        let case = &setup.case;
        let mut buses: Vec<usize> = p.sites.iter().map(|s| s.bus).collect();
        let idx = case.bus_index();
        let mut currents = Vec::new();
        for site in &p.sites {
            let mut cs = Vec::new();
            for &(k, at_from) in &site.currents {
                let br = &case.branch[k];
                let (near, far) = if at_from { (br.from, br.to) } else { (br.to, br.from) };
                let far_i = idx[&far];
                let f = buses.iter().position(|&b| b == far_i).unwrap_or_else(|| {
                    buses.push(far_i);
                    buses.len() - 1
                });
                let n = buses.iter().position(|&b| b == idx[&near]).expect("the PMU's bus");
                let [yff, yft, ytf, ytt] = plant_sim::ybus::branch_admittances(br);
                let (y_near, y_far) = if at_from { (yff, yft) } else { (ytt, ytf) };
                cs.push((k, n, f, y_near, y_far));
            }
            currents.push(cs);
        }
        let est = Estimator::new(buses.len(), setup.tick_s, case.frequency_hz, p.window_cycles)
            .map_err(|e| Error::Scenario(format!("pmu.window_cycles: {e}")))?;
        let n_slots = ((SLOT_SPAN_S * p.clock.fps as f64) as usize).max(16);
        let frame_bytes = p.link.message_bytes as usize;
        let slots = (0..n_slots * p.streams.len())
            .map(|i| Slot {
                frame: u64::MAX,
                stream: p.streams[i / n_slots].config.idcode,
                t_s: 0.0,
                stamp: Stamp { soc: 0, fraction: 0, quality: 0 },
                sample_tick: 0,
                in_flight: false,
                bytes: Vec::with_capacity(frame_bytes),
            })
            .collect();
        let values = p
            .config
            .pmus
            .iter()
            .map(|m| PmuValues {
                stat: 0,
                phasors: vec![(0.0, 0.0); m.phasors.len()],
                freq_hz: 0.0,
                rocof_hz_per_s: 0.0,
                analogs: vec![0.0; m.analogs.len()],
                digitals: vec![0; m.digitals.len()],
            })
            .collect();
        // One link per stream, each with the link's model: "pmu", or
        // "pmu:B<bus>" per stream (an injection on "pmu" takes them all).
        let one = p.streams.len() == 1;
        let links: Vec<comm_emulator::LinkSpec> = p
            .streams
            .iter()
            .map(|st| {
                let mut l = p.link.clone();
                if !one {
                    l.name = format!("{}:{}", crate::devices::PMU_LINK, st.config.pmus[0].station);
                }
                l
            })
            .collect();
        let link_names = links.iter().map(|l| l.name.clone()).collect();
        let emu = Emulator::new(links, setup.scenario.seed ^ 0x504D_555F_4C49_4E4B, setup.tick_s)
            .map_err(|e| Error::Scenario(format!("pmu.link: {e}")))?
            // A frame delivered corrupted has a bit flipped on the wire
            // (deliver, below).
            .with_corruptor(|_, _| true);
        let log_path = out.join("pmu.csv");
        let mut log = std::io::BufWriter::new(std::fs::File::create(&log_path).map_err(|e| io("pmu.csv", e))?);
        log.write_all(
            b"frame,stream,t_s,soc,fracsec,sample_tick,sent_tick,delivered_tick,fate,receivers,departed_unix_s,lateness_ms\n",
        )
        .map_err(|e| io("pmu.csv", e))?;
        let mut events_log = std::fs::File::create(out.join("pmu_events.csv")).map_err(|e| io("pmu_events.csv", e))?;
        events_log.write_all(b"tick,event,peer,detail\n").map_err(|e| io("pmu_events.csv", e))?;
        // The epoch: the next whole second of the wall clock, so that frame
        // n / fps of a second is at that fraction of a UTC second.
        let now = unix_now();
        let epoch_soc = now.as_secs() as u32 + 1;
        let quality = if realtime == Some(1.0) { QUALITY_WALL } else { QUALITY_SIMULATED };
        let m = setup.n_generators();
        Ok(PmuPort {
            sample: vec![(0.0, 0.0); buses.len()],
            buses,
            currents,
            bus_ids: case.bus.iter().map(|b| b.id).collect(),
            setup: p,
            servers,
            n_slots,
            link_names,
            est,
            v: Vec::new(),
            work: Vec::new(),
            values,
            omega_prev: vec![1.0; m],
            omega_now: vec![1.0; m],
            tick_s: setup.tick_s,
            emu,
            slots,
            delivered: Vec::with_capacity(64),
            events: Vec::with_capacity(16),
            log,
            events_log,
            epoch_soc,
            quality,
            paced: None,
            lateness: Default::default(),
            counts: Counts::default(),
            primed: false,
            last_departure: None,
        })
    }

    /// A paced run's tick 0 (monotonic ns, kept by the pacing) and its
    /// speed factor.
    pub fn set_paced(&mut self, t0_ns: std::rc::Rc<std::cell::Cell<u64>>, factor: f64) {
        self.paced = Some((t0_ns, self.tick_s / factor * 1e9));
    }

    fn stamp(&self, t_s: f64) -> Stamp {
        Stamp::at(self.epoch_soc, t_s.max(0.0), self.setup.config.time_base, self.quality)
    }

    /// A live injection (`cosim inject --links pmu`) on the PMU link at `k`.
    pub fn inject(&mut self, inj: &shared_types::Injection, k: u64) -> Result<(String, usize), Error> {
        crate::multi::apply_injection(&mut self.emu, &self.link_names, inj, k)
    }

    /// Whether the run is to wait for a device's start before tick 0.
    pub fn waits_for_start(&self) -> bool {
        self.setup.wait_for_start
    }

    /// Before tick 0: obey what devices sent; whether every stream has a
    /// device that started its data.
    pub fn poll_before_start(&mut self) -> Result<bool, Error> {
        let now = self.stamp(0.0);
        for s in &mut self.servers {
            s.poll(now, &mut self.events);
        }
        self.log_events(0)?;
        Ok(self.servers.iter().all(|s| s.any_on()))
    }

    pub fn serve(&self) -> edge::stream::Serve {
        self.setup.serve
    }

    fn log_events(&mut self, k: u64) -> Result<(), Error> {
        for e in self.events.drain(..) {
            let (what, peer, detail) = match &e {
                Event::Connected(p) => ("connected", *p, String::new()),
                Event::Closed(p) => ("closed", *p, String::new()),
                Event::Command(p, c) => ("command", *p, format!("{c:?}")),
                Event::Refused(p, why) => {
                    self.counts.refused_commands += 1;
                    ("refused", *p, why.replace('"', "'"))
                }
                Event::Behind(p) => ("behind", *p, "could not take a whole frame: connection closed".into()),
            };
            writeln!(self.events_log, "{k},{what},{peer},\"{detail}\"").map_err(|e| io("pmu_events.csv", e))?;
        }
        Ok(())
    }

    /// The last frame that left for the devices: its sample tick and its
    /// departure on the monotonic clock, ns.
    pub fn last_departure(&self) -> Option<(u64, u64)> {
        self.last_departure
    }

    /// Tick `k`: sample, build and send the frames due, deliver what the
    /// link gives at `k`, obey commands; how many frames left for the devices.
    pub fn tick(&mut self, k: u64, plant: &plant_sim::Plant, omega_pu: &[f64]) -> Result<usize, Error> {
        let t = k as f64 * self.tick_s;
        plant.bus_voltages_into(&mut self.v, &mut self.work);
        for (s, &b) in self.sample.iter_mut().zip(&self.buses) {
            *s = (self.v[b].re, self.v[b].im);
        }
        self.omega_prev.copy_from_slice(&self.omega_now);
        self.omega_now.copy_from_slice(omega_pu);
        if !self.primed {
            self.est.prime(t, &self.sample);
            self.omega_prev.copy_from_slice(omega_pu);
            self.primed = true;
        }
        self.est.push(t, &self.sample);
        let now = self.stamp(t);
        for s in &mut self.servers {
            s.poll(now, &mut self.events);
        }
        self.log_events(k)?;
        let from = if k == 0 { -1.0 } else { t - self.tick_s };
        for n in self.setup.clock.frames(from, t) {
            self.build(n, k, plant.branches_in_service())?;
        }
        self.emu.deliver_due(k, &mut self.delivered);
        let mut delivered = std::mem::take(&mut self.delivered);
        let out = delivered.len();
        for env in delivered.drain(..) {
            self.deliver(&env, now)?;
        }
        self.delivered = delivered;
        self.log_events(k)?;
        Ok(out)
    }

    fn build(&mut self, n: u64, k: u64, in_service: &[bool]) -> Result<(), Error> {
        let t_f = self.setup.clock.time_s(n);
        let w = if self.tick_s > 0.0 {
            ((t_f - (k as f64 - 1.0) * self.tick_s) / self.tick_s).clamp(0.0, 1.0)
        } else {
            1.0
        };
        for (i, site) in self.setup.sites.iter().enumerate() {
            let vals = &mut self.values[i];
            // The PMUs' buses come first in the estimator's.
            let e = self.est.estimate(t_f, i).expect("the window is primed");
            vals.phasors[0] = (e.magnitude * site.v_base_v, e.angle_rad);
            vals.freq_hz = e.freq_hz;
            vals.rocof_hz_per_s = e.rocof_hz_per_s;
            for (j, &(k_br, near, far, y_near, y_far)) in self.currents[i].iter().enumerate() {
                let i_pu = if in_service[k_br] {
                    let ph = |x: usize| {
                        let (m, a) = self.est.phasor(t_f, x).expect("the window is primed");
                        C64::from_polar(m, a)
                    };
                    y_near * ph(near) + y_far * ph(far)
                } else {
                    C64::default()
                };
                vals.phasors[1 + j] = (i_pu.norm() * site.i_base_a, i_pu.arg());
            }
            for (a, &g) in site.generators.iter().enumerate() {
                vals.analogs[a] = self.omega_prev[g] + w * (self.omega_now[g] - self.omega_prev[g]);
            }
            let mut word = 0u16;
            for (bit, &br) in site.breakers.iter().enumerate() {
                word |= u16::from(!in_service[br]) << bit;
            }
            vals.digitals[0] = word;
        }
        let stamp = self.stamp(t_f);
        for (j, st) in self.setup.streams.iter().enumerate() {
            let at = self.slot_of(j, n);
            let slot = &mut self.slots[at];
            slot.frame = n;
            slot.t_s = t_f;
            slot.stamp = stamp;
            slot.sample_tick = k;
            slot.in_flight = false;
            st.config.data_frame(stamp, &self.values[st.sites.clone()], &mut slot.bytes);
            self.counts.built += 1;
            match self.emu.send(j, k, k, n) {
                Ok(_) => self.slots[at].in_flight = true,
                Err(cause) => {
                    let fate = match cause {
                        DropCause::Loss => "dropped_loss",
                        DropCause::Outage => "dropped_outage",
                        DropCause::Queue => "dropped_queue",
                        DropCause::Corrupt => "dropped_corrupt",
                    };
                    let id = st.config.idcode;
                    writeln!(self.log, "{n},{id},{t_f},{},{},{k},{k},,{fate},0,,", stamp.soc, stamp.fracsec())
                        .map_err(|e| io("pmu.csv", e))?;
                }
            }
        }
        Ok(())
    }

    /// Frame `n` of stream `j`'s slot.
    fn slot_of(&self, j: usize, n: u64) -> usize {
        j * self.n_slots + (n % self.n_slots as u64) as usize
    }

    fn deliver(&mut self, env: &Envelope<u64>, now: Stamp) -> Result<(), Error> {
        let n = env.payload;
        let at = self.slot_of(env.link, n);
        if self.slots[at].frame != n {
            self.counts.expired += 1;
            let id = self.setup.streams[env.link].config.idcode;
            return writeln!(self.log, "{n},{id},,,,,{},{},expired,0,,", env.sent_tick, env.deliver_tick)
                .map_err(|e| io("pmu.csv", e));
        }
        // Delivered corrupted: one bit flipped on the wire (the device's CRC
        // check is what catches it), put back after for a duplicate's sake.
        let flip = |bytes: &mut Vec<u8>, bit: u32| {
            let bit = bit as usize % (bytes.len() * 8);
            bytes[bit / 8] ^= 1 << (bit % 8);
        };
        if let Some(bit) = env.corrupt_bit {
            flip(&mut self.slots[at].bytes, bit);
        }
        let receivers = self.servers[env.link].send_data(&self.slots[at].bytes, now, &mut self.events);
        self.last_departure = Some((self.slots[at].sample_tick, crate::rt::now_ns()));
        let departed = unix_now();
        let lateness_ms = match &self.paced {
            Some((t0, ns_per_tick)) => {
                let due = t0.get() as f64 + env.deliver_tick as f64 * ns_per_tick;
                let late_ns = (crate::rt::now_ns() as f64 - due).max(0.0);
                self.lateness.record("pmu_departure_lateness", "ns", late_ns as u64);
                Ms(Some(late_ns * 1e-6))
            }
            None => Ms(None),
        };
        let link_us = ((env.deliver_tick - env.sent_tick) as f64 * self.tick_s * 1e6) as u64;
        self.lateness.record("pmu_link", "us_sim", link_us);
        self.counts.delivered += 1;
        if receivers == 0 {
            self.counts.to_nobody += 1;
        }
        if let Some(bit) = env.corrupt_bit {
            flip(&mut self.slots[at].bytes, bit);
        }
        self.slots[at].in_flight = false;
        let s = &self.slots[at];
        writeln!(
            self.log,
            "{n},{},{},{},{},{},{},{},{},{receivers},{:.6},{lateness_ms}",
            s.stream,
            s.t_s,
            s.stamp.soc,
            s.stamp.fracsec(),
            s.sample_tick,
            env.sent_tick,
            env.deliver_tick,
            if env.corrupt_bit.is_some() { "delivered_corrupt" } else { "delivered" },
            departed.as_secs_f64()
        )
        .map_err(|e| io("pmu.csv", e))
    }

    /// pmu.json and the lateness histogram; the logs flushed.
    pub fn finish(&mut self, out: &std::path::Path) -> Result<(), Error> {
        let mut left: Vec<&Slot> = self.slots.iter().filter(|s| s.in_flight).collect();
        left.sort_by_key(|s| (s.frame, s.stream));
        for s in left {
            writeln!(
                self.log,
                "{},{},{},{},{},{},{},,in_flight,0,,",
                s.frame,
                s.stream,
                s.t_s,
                s.stamp.soc,
                s.stamp.fracsec(),
                s.sample_tick,
                s.sample_tick
            )
            .map_err(|e| io("pmu.csv", e))?;
        }
        self.log.flush().map_err(|e| io("pmu.csv", e))?;
        let c = self.counts;
        // The links' own counters (they count duplicates' fates too),
        // summed over the streams.
        let mut lc = comm_emulator::link::Counters::default();
        for l in 0..self.emu.n_links() {
            let c = self.emu.counters(l);
            lc.sent += c.sent;
            lc.delivered += c.delivered;
            lc.duplicated += c.duplicated;
            lc.dropped_loss += c.dropped_loss;
            lc.dropped_outage += c.dropped_outage;
            lc.dropped_queue += c.dropped_queue;
            lc.dropped_corrupt += c.dropped_corrupt;
            lc.corrupted += c.corrupted;
            lc.in_flight += c.in_flight;
        }
        let lateness = self.lateness.series.get("pmu_departure_lateness").map(|s| {
            let q = |p: f64| s.hist.value_at_quantile(p) as f64 * 1e-6;
            serde_json::json!({"p50_ms": q(0.5), "p99_ms": q(0.99), "max_ms": s.hist.max() as f64 * 1e-6, "frames": s.hist.len()})
        });
        let j = serde_json::json!({
            "serve": self.setup.serve.to_string(),
            "streams": self.setup.streams.iter().map(|st| serde_json::json!({
                "serve": st.serve.to_string(), "idcode": st.config.idcode,
                "stations": st.config.pmus.iter().map(|m| m.station.clone()).collect::<Vec<_>>(),
            })).collect::<Vec<_>>(),
            "rate_fps": self.setup.clock.fps,
            "idcode": self.setup.config.idcode,
            "pmus": self.setup.config.pmus.iter().zip(&self.setup.sites).map(|(m, s)| serde_json::json!({
                "station": m.station, "idcode": m.idcode, "bus": self.bus_ids[s.bus],
                "v_base_v": s.v_base_v, "i_base_a": s.i_base_a,
                "phasors": m.phasors.iter().map(|p| p.0.clone()).collect::<Vec<_>>(),
                "analogs": m.analogs.iter().map(|a| a.0.clone()).collect::<Vec<_>>(),
            })).collect::<Vec<_>>(),
            "time_base": self.setup.config.time_base,
            "epoch_soc": self.epoch_soc,
            "time_quality": self.quality,
            "time_source": if self.quality == QUALITY_WALL { "wall clock (real time at factor 1): SOC = epoch + simulated time" } else { "simulated time: SOC = epoch + simulated time" },
            "frames_built": c.built,
            "link": {
                "sent": lc.sent, "delivered": lc.delivered, "duplicated": lc.duplicated,
                "dropped_loss": lc.dropped_loss, "dropped_outage": lc.dropped_outage,
                "dropped_queue": lc.dropped_queue, "dropped_corrupt": lc.dropped_corrupt,
                "corrupted": lc.corrupted, "in_flight": lc.in_flight,
            },
            "expired": c.expired,
            "delivered_to_nobody": c.to_nobody,
            "refused_commands": c.refused_commands,
            "departure_lateness": lateness,
        });
        std::fs::write(out.join("pmu.json"), serde_json::to_string_pretty(&j).unwrap_or_default() + "\n")
            .map_err(|e| io("pmu.json", e))?;
        self.lateness.write(&out.join("latency"))
    }
}
