//! Storage set-points over Modbus TCP (`[modbus]`, `cosim run --modbus`):
//! polled at the end of every tick, before the plant integrates. The
//! server answers a write at once (the device reads back what it wrote);
//! the write itself reaches the plant through the device -> plant link
//! (`[modbus.link]`: delay, loss, outages as any link) and takes effect
//! over the tick it is delivered at. An enabled unit's set-point replaces
//! its law's input; a watchdog, if set, gives a unit back to its law when
//! its device stops writing. In lockstep a deadline holds the plant for
//! the device's write after each PMU frame. Every step is logged in
//! modbus.csv with its tick.

use crate::error::Error;
use comm_emulator::emulator::{Emulator, Envelope};
use comm_emulator::link::DropCause;
use edge::modbus::Outcome;
use std::io::Write as _;
use std::time::Duration;

/// One write on its way to the plant.
#[derive(Debug, Clone, Copy)]
struct Write {
    unit: usize,
    /// A set-point (pu), or an enable (Some(true) / Some(false)).
    value_pu: f32,
    enable: Option<bool>,
    /// The sample tick of the last PMU frame out before the write came
    /// (what the device could have acted on), for the end-to-end latency.
    frame_tick: Option<u64>,
    received_tick: u64,
}

pub(super) struct ModbusPort {
    server: edge::modbus::Server,
    map: edge::modbus::Setpoints,
    outcomes: Vec<Outcome>,
    log: std::io::BufWriter<std::fs::File>,
    names: Vec<String>,
    emu: Emulator<Write>,
    delivered: Vec<Envelope<Write>>,
    applied_pu: Vec<f64>,
    applied_on: Vec<bool>,
    last_write: Vec<u64>,
    timed_out: Vec<bool>,
    watchdog_ticks: Option<u64>,
    deadline: Option<Duration>,
    tick_s: f64,
    pub latency: crate::latency::Recorder,
    missed: u64,
}

fn io(e: impl std::fmt::Display) -> Error {
    Error::Results(format!("plant-sim: modbus.csv: {e}"))
}

impl ModbusPort {
    /// Open the server (listening when this returns) and modbus.csv;
    /// `lockstep` says whether the run is paced by nobody (then the
    /// deadline applies).
    pub fn open(setup: &crate::setup::Setup, out: &std::path::Path, lockstep: bool) -> Result<ModbusPort, Error> {
        let m = &setup.scenario.modbus;
        let server = edge::modbus::Server::bind(&m.serve)
            .map_err(|e| Error::Rejected(format!("plant-sim: modbus.serve = {}: {e}", m.serve)))?;
        let limits = setup.plant_config.ess_capacity_pu.clone().unwrap_or_else(|| vec![0.0; setup.n_generators()]);
        let mut log = std::io::BufWriter::new(std::fs::File::create(out.join("modbus.csv")).map_err(io)?);
        log.write_all(b"tick,what,generator,value_pu,code,reason\n").map_err(io)?;
        let link = setup.modbus_link.clone().expect("a Modbus link");
        let emu = Emulator::new(vec![link], setup.scenario.seed ^ 0x4D4F_4442_5553_4C4B, setup.tick_s)
            .map_err(|e| Error::Scenario(format!("modbus.link: {e}")))?;
        let n = setup.n_generators();
        let ticks = |ms: f64| ((ms * 1e-3 / setup.tick_s).round() as u64).max(1);
        Ok(ModbusPort {
            server,
            map: edge::modbus::Setpoints::new(limits),
            outcomes: Vec::new(),
            log,
            names: setup.names.clone(),
            emu,
            delivered: Vec::with_capacity(16),
            applied_pu: vec![0.0; n],
            applied_on: vec![false; n],
            last_write: vec![0; n],
            timed_out: vec![false; n],
            watchdog_ticks: (m.watchdog_ms > 0.0).then(|| ticks(m.watchdog_ms)),
            deadline: (lockstep && m.deadline_ms > 0.0).then(|| Duration::from_secs_f64(m.deadline_ms * 1e-3)),
            tick_s: setup.tick_s,
            latency: Default::default(),
            missed: 0,
        })
    }

    /// A live injection (`cosim inject --links modbus`) on the device -> plant link at `k`.
    pub fn inject(&mut self, inj: &shared_types::Injection, k: u64) -> Result<(String, usize), Error> {
        crate::multi::apply_injection(&mut self.emu, &[crate::devices::MODBUS_LINK.to_string()], inj, k)
    }

    /// Before tick 0 (while the run waits for a PMU device): answer what
    /// came in; the writes are passed on at tick 0.
    pub fn poll_before_start(&mut self) {
        self.server.poll(&mut self.map, &mut self.outcomes);
    }

    /// Serve what came in at tick `k` (waiting for a set-point write first when
    /// `wait` and a deadline is set), pass the writes into the link, apply
    /// what it delivers at `k`, and put the enabled units' set-points into
    /// `u`. `frame` is the last PMU frame out: (its sample tick, its
    /// departure on the monotonic clock, ns).
    pub fn tick(&mut self, k: u64, u: &mut [f64], wait: bool, frame: Option<(u64, u64)>) -> Result<(), Error> {
        self.server.poll(&mut self.map, &mut self.outcomes);
        if let (true, Some(d)) = (wait, self.deadline) {
            let until = std::time::Instant::now() + d;
            while !self.outcomes.iter().any(|o| matches!(o, Outcome::Setpoints(_))) {
                if std::time::Instant::now() >= until {
                    self.missed += 1;
                    writeln!(self.log, "{k},missed_deadline,,,,\"no write within {} ms\"", d.as_millis())
                        .map_err(io)?;
                    break;
                }
                std::thread::sleep(Duration::from_micros(100));
                self.server.poll(&mut self.map, &mut self.outcomes);
            }
        }
        let now_ns = crate::rt::now_ns();
        let mut outcomes = std::mem::take(&mut self.outcomes);
        for o in outcomes.drain(..) {
            let writes: Vec<Write> = match o {
                Outcome::Read => vec![],
                Outcome::Setpoints(v) => v
                    .iter()
                    .map(|&(unit, value_pu)| Write { unit, value_pu, enable: None, frame_tick: None, received_tick: k })
                    .collect(),
                Outcome::Enables(v) => v
                    .iter()
                    .map(|&(unit, on)| Write {
                        unit,
                        value_pu: 0.0,
                        enable: Some(on),
                        frame_tick: None,
                        received_tick: k,
                    })
                    .collect(),
                Outcome::Refused { function, code, why } => {
                    writeln!(self.log, "{k},refused,,,{code},\"function {function}: {}\"", why.replace('"', "'"))
                        .map_err(io)?;
                    vec![]
                }
                Outcome::Malformed(why) => {
                    writeln!(self.log, "{k},malformed,,,,\"{}\"", why.replace('"', "'")).map_err(io)?;
                    vec![]
                }
            };
            // The device's answer to the last frame out: once per request.
            if let (Some((_, departed_ns)), false) = (frame, writes.is_empty()) {
                self.latency.record("device_response", "ns", now_ns.saturating_sub(departed_ns));
            }
            for mut w in writes {
                w.frame_tick = frame.map(|f| f.0);
                let what = match w.enable {
                    None => "setpoint",
                    Some(true) => "enable",
                    Some(false) => "disable",
                };
                let value = if w.enable.is_none() { w.value_pu.to_string() } else { String::new() };
                writeln!(self.log, "{k},received,{},{value},,{what}", self.names[w.unit]).map_err(io)?;
                if let Err(cause) = self.emu.send(0, k, k, w) {
                    let fate = match cause {
                        DropCause::Loss => "dropped_loss",
                        DropCause::Outage => "dropped_outage",
                        DropCause::Queue => "dropped_queue",
                        DropCause::Corrupt => "dropped_corrupt",
                    };
                    writeln!(self.log, "{k},{fate},{},{value},,{what}", self.names[w.unit]).map_err(io)?;
                }
            }
        }
        self.outcomes = outcomes;
        self.emu.deliver_due(k, &mut self.delivered);
        let mut delivered = std::mem::take(&mut self.delivered);
        for env in delivered.drain(..) {
            let w = env.payload;
            let g = w.unit;
            match w.enable {
                None => {
                    self.applied_pu[g] = w.value_pu as f64;
                    writeln!(self.log, "{k},setpoint,{},{},,", self.names[g], w.value_pu).map_err(io)?;
                }
                Some(on) => {
                    self.applied_on[g] = on;
                    writeln!(self.log, "{k},{},{},,,", if on { "enable" } else { "disable" }, self.names[g])
                        .map_err(io)?;
                }
            }
            self.last_write[g] = k;
            self.timed_out[g] = false;
            let us = |ticks: u64| (ticks as f64 * self.tick_s * 1e6) as u64;
            self.latency.record("setpoint_actuation_link", "us_sim", us(k - w.received_tick));
            if let Some(f) = w.frame_tick {
                self.latency.record("setpoint_end_to_end", "us_sim", us(k.saturating_sub(f)));
            }
        }
        self.delivered = delivered;
        for g in 0..u.len() {
            if !self.applied_on[g] {
                continue;
            }
            if let Some(limit) = self.watchdog_ticks
                && !self.timed_out[g]
                && k - self.last_write[g] >= limit
            {
                self.timed_out[g] = true;
                writeln!(
                    self.log,
                    "{k},watchdog,{},,,\"no write for {} ms: back to its law\"",
                    self.names[g],
                    limit as f64 * self.tick_s * 1e3
                )
                .map_err(io)?;
            }
            if !self.timed_out[g] {
                u[g] = self.applied_pu[g];
            }
        }
        Ok(())
    }

    pub fn finish(&mut self, out: &std::path::Path) -> Result<(), Error> {
        self.log.flush().map_err(io)?;
        let c = self.emu.counters(0);
        let j = serde_json::json!({
            "link": {
                "sent": c.sent, "delivered": c.delivered, "dropped_loss": c.dropped_loss,
                "dropped_outage": c.dropped_outage, "dropped_queue": c.dropped_queue, "in_flight": c.in_flight,
            },
            "missed_deadlines": self.missed,
        });
        std::fs::write(out.join("modbus.json"), serde_json::to_string_pretty(&j).unwrap_or_default() + "\n")
            .map_err(|e| Error::Results(format!("plant-sim: modbus.json: {e}")))?;
        self.latency.write(&out.join("latency"))
    }
}
