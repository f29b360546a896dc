//! The multi-process lockstep: the same participants as the in-process
//! runner (PlantSide, the emulator, ControlSide per area), each in its own
//! process, exchanging frames through iceoryx2 in a star around the
//! emulator (docs/protocol.md). Only this module touches iceoryx2.

use crate::results::{links_csv, modes_csv, write_trajectory};
use crate::runner::{ControlSide, Msg, Outgoing, PlantSide, RunResult, Sample, Setup};
use comm_emulator::{Emulator, Envelope};
use iceoryx2::node::NodeView;
use iceoryx2::prelude::*;
use iceoryx2::service::Service;
use shared_types::services::{self, Rx, Tx};
use shared_types::{FrameHeader, Record, SENDER_CONTROLLER_BASE, SENDER_EMULATOR, SENDER_PLANT, kind, phase};
use std::path::PathBuf;
use std::time::{Duration, Instant};

/// What every participant process is told.
#[derive(Debug, Clone)]
pub struct Ctx {
    pub run_id: String,
    /// Every wait ends after this long without the expected frame.
    pub timeout: Duration,
    /// Where this participant writes its part of the results.
    pub out: PathBuf,
    /// Real-time mode: pace each tick to the wall clock at this speed-up
    /// factor (1 = real time); None: lockstep as fast as possible.
    pub realtime: Option<f64>,
}

/// 64-bit digest of the scenario (from its hex digest).
pub fn digest64(setup: &Setup) -> u64 {
    u64::from_str_radix(&setup.scenario.digest(), 16).unwrap_or(0)
}

fn node<S: Service>(ctx: &Ctx, name: &str) -> Result<Node<S>, String> {
    let cfg = services::config(&ctx.run_id)?;
    NodeBuilder::new()
        .name(&NodeName::new(name).map_err(|e| format!("node name {name}: {e:?}"))?)
        .config(&cfg)
        .create::<S>()
        .map_err(|e| format!("{name}: cannot create the iceoryx2 node: {e:?}"))
}

/// Names of the nodes of this run that have died (for error messages).
pub fn dead_nodes<S: Service>(run_id: &str) -> Vec<String> {
    let Ok(cfg) = services::config(run_id) else { return vec![] };
    let mut dead = Vec::new();
    let _ = Node::<S>::list(&cfg, |state| {
        if let NodeState::Dead(view) = state {
            dead.push(
                view.details().as_ref().map(|d| d.name().to_string()).unwrap_or_else(|| "an unnamed node".into()),
            );
        }
        CallbackProgression::Continue
    });
    dead
}

/// Names of the live nodes of this run (a run id in use has some).
pub fn live_nodes<S: Service>(run_id: &str) -> Vec<String> {
    let Ok(cfg) = services::config(run_id) else { return vec![] };
    let mut alive = Vec::new();
    let _ = Node::<S>::list(&cfg, |state| {
        if let NodeState::Alive(view) = state {
            alive.push(
                view.details().as_ref().map(|d| d.name().to_string()).unwrap_or_else(|| "an unnamed node".into()),
            );
        }
        CallbackProgression::Continue
    });
    alive
}

/// Remove what dead nodes of this run left behind in shared memory.
pub fn clean_dead_nodes<S: Service>(run_id: &str) -> usize {
    let Ok(cfg) = services::config(run_id) else { return 0 };
    let mut n = 0;
    let _ = Node::<S>::list(&cfg, |state| {
        if let NodeState::Dead(view) = state
            && view.try_remove_stale_resources().is_ok()
        {
            n += 1;
        }
        CallbackProgression::Continue
    });
    n
}

static STOP_REQUESTED: std::sync::atomic::AtomicBool = std::sync::atomic::AtomicBool::new(false);

/// Ask this process's participant to stop at its next wait (SIGINT/SIGTERM
/// handler): it then writes its results so far and exits with an error.
pub fn request_stop() {
    STOP_REQUESTED.store(true, std::sync::atomic::Ordering::SeqCst);
}

/// Whether Ctrl-C or SIGTERM asked this process to stop.
pub fn stop_requested() -> bool {
    STOP_REQUESTED.load(std::sync::atomic::Ordering::SeqCst)
}

/// The orchestrator's process id, when `cosim run` started this participant.
static ORCHESTRATOR_PID: std::sync::atomic::AtomicU32 = std::sync::atomic::AtomicU32::new(0);

/// Stop when the orchestrator with this process id dies: it is this
/// process's parent, so its death shows as a change of parent. Checked at
/// most every [`ORCHESTRATOR_CHECK`] by every wait and every tick.
pub fn watch_orchestrator(pid: u32) {
    ORCHESTRATOR_PID.store(pid, std::sync::atomic::Ordering::SeqCst);
}

/// How often a participant checks that its orchestrator is alive.
pub const ORCHESTRATOR_CHECK: Duration = Duration::from_millis(100);

std::thread_local! {
    static LAST_ORCHESTRATOR_CHECK: std::cell::Cell<Option<Instant>> = const { std::cell::Cell::new(None) };
}

/// An error naming the tick if the orchestrator this participant watches has died.
fn check_orchestrator(me: &str, tick: u64) -> Result<(), String> {
    let pid = ORCHESTRATOR_PID.load(std::sync::atomic::Ordering::Relaxed);
    if pid == 0 {
        return Ok(());
    }
    let now = Instant::now();
    let due = LAST_ORCHESTRATOR_CHECK.with(|c| match c.get() {
        Some(t) if now.duration_since(t) < ORCHESTRATOR_CHECK => false,
        _ => {
            c.set(Some(now));
            true
        }
    });
    if due && std::os::unix::process::parent_id() != pid {
        return Err(format!("{me}: the orchestrator (cosim run, pid {pid}) died; stopped at tick {tick}"));
    }
    Ok(())
}

/// How long a participant waits for its peers to appear at start-up.
pub const CONNECT_TIMEOUT: Duration = Duration::from_secs(30);

/// Remove the files this run's prefix left in /dev/shm and /tmp/iceoryx2
/// (iceoryx2 keeps one management file per prefix forever); call it only
/// when every participant has exited.
pub fn remove_run_files(run_id: &str) -> usize {
    let prefix = format!("cosim_{run_id}_");
    let mut n = 0;
    for dir in ["/dev/shm", "/tmp/iceoryx2", "/tmp/iceoryx2/nodes", "/tmp/iceoryx2/services"] {
        if let Ok(entries) = std::fs::read_dir(dir) {
            for e in entries.flatten() {
                if e.file_name().to_string_lossy().starts_with(&prefix) {
                    let p = e.path();
                    let ok = if p.is_dir() { std::fs::remove_dir_all(&p) } else { std::fs::remove_file(&p) };
                    n += ok.is_ok() as usize;
                }
            }
        }
    }
    n
}

/// Where a running run lists its links for `cosim inject` (beside the
/// run's shared memory, with its prefix, so it goes with the run's files).
pub fn links_file(run_id: &str) -> PathBuf {
    PathBuf::from(format!("/dev/shm/cosim_{run_id}_links.txt"))
}

/// Wait until every sender's receiver is connected (samples sent before
/// that would vanish), within the timeout.
fn barrier<S: Service>(ctx: &Ctx, me: &str, txs: &[&Tx<S>]) -> Result<(), String> {
    let start = Instant::now();
    // Participants may be started by hand, one terminal at a time.
    let limit = ctx.timeout.max(CONNECT_TIMEOUT);
    let mut last_check = Instant::now();
    while !txs.iter().all(|t| t.connected()) {
        if stop_requested() {
            return Err(format!("{me}: stopped on request while waiting for peers to connect"));
        }
        if last_check.elapsed() > Duration::from_millis(100) {
            last_check = Instant::now();
            check_orchestrator(me, 0)?;
            let dead = dead_nodes::<S>(&ctx.run_id);
            if !dead.is_empty() {
                return Err(format!("{me}: while connecting (before tick 0): {} died", dead.join(", ")));
            }
        }
        if start.elapsed() > limit {
            let missing: Vec<&str> = txs.iter().filter(|t| !t.connected()).map(|t| t.name.as_str()).collect();
            return Err(format!("{me}: nobody connected to {} within {limit:?}", missing.join(", ")));
        }
        std::thread::sleep(Duration::from_micros(200));
    }
    Ok(())
}

/// Receive the frame of `tick` and `phase` from `peer`, checking every
/// header field before trusting the records; give up after the timeout,
/// or as soon as a node of the run is seen dead (checked every 250 ms).
#[allow(clippy::too_many_arguments)]
fn recv<S: Service>(
    ctx: &Ctx,
    me: &str,
    rx: &Rx<S>,
    peer: &str,
    tick: u64,
    ph: u32,
    digest: u64,
    out: &mut Vec<Record>,
) -> Result<(), String> {
    check_orchestrator(me, tick)?;
    let start = Instant::now();
    let mut last_check = Instant::now();
    loop {
        if let Some(sample) = rx.subscriber.receive().map_err(|e| format!("{me}: receive on {}: {e:?}", rx.name))? {
            let h: FrameHeader = *sample.user_header();
            if h.phase == phase::STOP {
                return Err(format!("{me}: {peer} stopped the run at tick {}", h.tick));
            }
            let recs = sample.payload();
            if h.tick != tick || h.phase != ph {
                return Err(format!(
                    "{me}: {peer} sent tick {} phase {} when tick {tick} phase {ph} was due; frame rejected",
                    h.tick, h.phase
                ));
            }
            if h.digest != digest {
                return Err(format!(
                    "{me}: {peer} runs another scenario (digest {:016x}, mine {digest:016x})",
                    h.digest
                ));
            }
            if h.n_records as usize != recs.len() {
                return Err(format!(
                    "{me}: {peer}'s frame of tick {tick} says {} records and holds {}",
                    h.n_records,
                    recs.len()
                ));
            }
            out.clear();
            out.extend_from_slice(recs);
            return Ok(());
        }
        if stop_requested() {
            return Err(format!("{me}: stopped at tick {tick} on request"));
        }
        let waited = start.elapsed();
        if waited >= ctx.timeout {
            let dead = dead_nodes::<S>(&ctx.run_id);
            return Err(format!(
                "{me}: no frame from {peer} for tick {tick} within {:?}{}",
                ctx.timeout,
                if dead.is_empty() {
                    " (it is alive but silent: hung?)".to_string()
                } else {
                    format!("; dead: {}", dead.join(", "))
                }
            ));
        }
        if last_check.elapsed() > Duration::from_millis(250) {
            last_check = Instant::now();
            check_orchestrator(me, tick)?;
            let dead = dead_nodes::<S>(&ctx.run_id);
            if !dead.is_empty() {
                return Err(format!("{me}: waiting for {peer} at tick {tick}: {} died", dead.join(", ")));
            }
        }
        // A wake-up may be spurious: loop and look again, deadline by elapsed time.
        let left = (ctx.timeout - waited).min(Duration::from_millis(100));
        rx.listener.timed_wait(|_| {}, left).map_err(|e| format!("{me}: wait on {}: {e:?}", rx.name))?;
    }
}

fn header(tick: u64, ph: u32, sender: u32, digest: u64) -> FrameHeader {
    FrameHeader { tick, phase: ph, sender, digest, n_records: 0, _pad: 0 }
}

fn finite(me: &str, what: &str, v: &[f64], tick: u64) -> Result<(), String> {
    if v.iter().all(|x| x.is_finite()) {
        Ok(())
    } else {
        Err(format!("{me}: {what} at tick {tick} is not finite; rejected"))
    }
}

/// Encode a message for the wire.
fn encode(link: usize, sample_tick: u64, msg: &Msg) -> Record {
    let mut r = Record { link: link as u32, sample_tick, ..Record::EMPTY };
    match msg {
        Msg::Meas(s) => {
            r.kind = kind::MEASUREMENT;
            r.generator = s.generator as u32;
            r.f = [s.delta_rad, s.omega_pu, s.eqp_pu, s.edp_pu];
        }
        Msg::Cmd { u_pu, data_tick } => {
            r.kind = kind::COMMAND;
            r.sample_tick = *data_tick;
            r.f[0] = *u_pu;
        }
        Msg::Status { version, .. } => {
            r.kind = kind::STATUS;
            r.version = *version as u32;
        }
        Msg::Reference { omega_hat_pu } => {
            r.kind = kind::REFERENCE;
            r.f[0] = *omega_hat_pu;
        }
    }
    r
}

/// Decode and check a record from the wire (the memory is another
/// process's: every index and value is checked).
fn decode(setup: &Setup, me: &str, tick: u64, r: &Record) -> Result<(usize, u64, Msg), String> {
    let bad = |why: String| format!("{me}: record on link {} at tick {tick} rejected: {why}", r.link);
    let link = r.link as usize;
    if link >= setup.link_specs.len() {
        return Err(bad(format!("no such link (the scenario has {})", setup.link_specs.len())));
    }
    if !r.f.iter().all(|x| x.is_finite()) {
        return Err(bad("a value is not finite".into()));
    }
    let m = setup.n_generators();
    let msg = match r.kind {
        kind::MEASUREMENT => {
            let g = r.generator as usize;
            if g >= m {
                return Err(bad(format!("unknown generator index {g}")));
            }
            if r.sample_tick > tick {
                return Err(bad(format!("sample tick {} is in the future", r.sample_tick)));
            }
            Msg::Meas(Sample {
                generator: g,
                sample_tick: r.sample_tick,
                delta_rad: r.f[0],
                omega_pu: r.f[1],
                eqp_pu: r.f[2],
                edp_pu: r.f[3],
            })
        }
        kind::COMMAND => Msg::Cmd { u_pu: r.f[0], data_tick: r.sample_tick },
        kind::STATUS => {
            let v = r.version as usize;
            if v > setup.events.len() {
                return Err(bad(format!("status version {v} exceeds the {} scheduled events", setup.events.len())));
            }
            Msg::Status { version: v, events: setup.events[..v].iter().map(|e| e.kind.clone()).collect() }
        }
        kind::REFERENCE => Msg::Reference { omega_hat_pu: r.f[0] },
        k => return Err(bad(format!("unknown kind {k}"))),
    };
    Ok((link, r.sample_tick, msg))
}

/// The plant process.
pub fn run_plant<S: Service>(setup: &Setup, ctx: &Ctx) -> Result<(), String> {
    let me = "plant-sim";
    let digest = digest64(setup);
    let node = node::<S>(ctx, me)?;
    let tx = services::tx(&node, &services::plant_to_emu(&ctx.run_id))?;
    let rx = services::rx(&node, &services::emu_to_plant(&ctx.run_id))?;
    barrier(ctx, me, &[&tx])?;
    let m = setup.n_generators();
    let mut plant = PlantSide::new(setup)?;
    let mut res = RunResult::new(setup, &plant.plant);
    let mut out: Vec<Outgoing> = Vec::new();
    let mut recs: Vec<Record> = Vec::new();
    let mut inbox: Vec<Record> = Vec::new();
    let mut u = vec![0.0; m];
    let loop_started = Instant::now();
    let mut rt = Pacing::default();
    let result = (|| -> Result<(), String> {
        for k in 0..=setup.n_ticks {
            plant.outgoing(setup, k, &mut out);
            recs.clear();
            recs.extend(out.drain(..).map(|(l, st, msg)| encode(l, st, &msg)));
            for g in 0..m {
                recs.push(Record {
                    link: u32::MAX,
                    kind: kind::LOCAL,
                    sample_tick: k,
                    generator: g as u32,
                    version: 0,
                    f: [plant.meas.omega_pu[g], plant.meas.pe_pu[g], 0.0, 0.0],
                });
            }
            match ctx.realtime {
                None => {
                    let sent = Instant::now();
                    tx.send(header(k, phase::PLANT_OUT, SENDER_PLANT, digest), &recs)?;
                    recv(ctx, me, &rx, "comm-emulator", k, phase::PLANT_IN, digest, &mut inbox)?;
                    res.latency.record("loop_latency", "ns", sent.elapsed().as_nanos() as u64);
                    u.iter_mut().for_each(|x| *x = 0.0);
                    apply_inputs(me, m, k, &inbox, &mut u)?;
                }
                Some(factor) => {
                    // Tick k starts at t0 + k * tick / factor; its inputs are
                    // due one tick later. Late inputs are applied when they
                    // arrive (the held ones meanwhile), as a real actuator would.
                    let tick_wall = Duration::from_secs_f64(setup.tick_s / factor);
                    let start_k = loop_started + tick_wall * k as u32;
                    let now = Instant::now();
                    if now < start_k {
                        std::thread::sleep(start_k - now);
                    }
                    check_orchestrator(me, k)?;
                    let begun = Instant::now();
                    rt.record_start(begun.saturating_duration_since(start_k));
                    tx.send(header(k, phase::PLANT_OUT, SENDER_PLANT, digest), &recs)?;
                    let deadline = start_k + tick_wall;
                    while rt.next_input <= k {
                        if let Some(sample) = rx.subscriber.receive().map_err(|e| format!("{me}: receive: {e:?}"))? {
                            let h: FrameHeader = *sample.user_header();
                            if h.phase == phase::STOP {
                                return Err(format!("{me}: comm-emulator stopped the run at tick {}", h.tick));
                            }
                            if h.phase != phase::PLANT_IN || h.tick != rt.next_input || h.digest != digest {
                                return Err(format!(
                                    "{me}: unexpected frame tick {} phase {} (tick {} due); rejected",
                                    h.tick, h.phase, rt.next_input
                                ));
                            }
                            inbox.clear();
                            inbox.extend_from_slice(sample.payload());
                            drop(sample);
                            apply_inputs(me, m, k, &inbox, &mut u)?;
                            let due = loop_started + tick_wall * (h.tick as u32 + 1);
                            rt.record_input(Instant::now().saturating_duration_since(due), h.tick, k);
                            res.latency.record(
                                "loop_latency",
                                "ns",
                                Instant::now()
                                    .saturating_duration_since(loop_started + tick_wall * h.tick as u32)
                                    .as_nanos() as u64,
                            );
                            rt.next_input += 1;
                            continue;
                        }
                        let now = Instant::now();
                        if now >= deadline {
                            if now.duration_since(deadline) > ctx.timeout {
                                return Err(format!(
                                    "{me}: no inputs from comm-emulator for tick {} within {:?} of their deadline",
                                    rt.next_input, ctx.timeout
                                ));
                            }
                            // Go on with the held inputs; a small wait keeps
                            // the lag bounded by the emulator's pace.
                            if k - rt.next_input < 2 {
                                break;
                            }
                        }
                        let left = if now < deadline { deadline - now } else { Duration::from_millis(1) };
                        rx.listener
                            .timed_wait(|_| {}, left.min(Duration::from_millis(100)))
                            .map_err(|e| format!("{me}: wait: {e:?}"))?;
                    }
                }
            }
            res.record(&plant.meas);
            if k < setup.n_ticks {
                plant.step(&u)?;
            }
            res.record_inputs(plant.plant.u_applied_pu());
        }
        Ok(())
    })();
    let loop_s = loop_started.elapsed().as_secs_f64();
    if let Some(factor) = ctx.realtime {
        let ticks = res.t_s.len().saturating_sub(1) as f64;
        let achieved = ticks * setup.tick_s / loop_s.max(1e-9);
        for (name, v) in [("tick_start_lateness", &rt.start_lateness_ns), ("input_lateness", &rt.input_lateness_ns)] {
            for &x in v {
                res.latency.record(name, "ns", x);
            }
        }
        let report = serde_json::json!({
            "speed_requested": factor,
            "real_time_factor_achieved": achieved,
            "ticks": ticks,
            "inputs_late": rt.late,
            "late_inputs": rt.late_list.iter().take(1000).map(|(j, k)| serde_json::json!({"tick": j, "applied_at_tick": k})).collect::<Vec<_>>(),
        });
        std::fs::write(ctx.out.join("realtime.json"), report.to_string()).map_err(|e| format!("{me}: {e}"))?;
    }
    res.latency.write(&ctx.out.join("latency"))?;
    std::fs::write(ctx.out.join("loop_time_s.txt"), format!("{loop_s}\n")).map_err(|e| format!("{me}: {e}"))?;
    // Results so far are kept in every case.
    let f = std::fs::File::create(ctx.out.join("trajectory.csv")).map_err(|e| format!("{me}: trajectory.csv: {e}"))?;
    write_trajectory(&res, std::io::BufWriter::new(f)).map_err(|e| format!("{me}: trajectory.csv: {e}"))?;
    if result.is_err() {
        let _ = tx.send(header(plant.plant.tick(), phase::STOP, SENDER_PLANT, digest), &[]);
    }
    result
}

fn apply_inputs(me: &str, m: usize, k: u64, inbox: &[Record], u: &mut [f64]) -> Result<(), String> {
    for r in inbox {
        let g = r.generator as usize;
        if r.kind != kind::INPUT || g >= m || !r.f[0].is_finite() {
            return Err(format!("{me}: input record {r:?} at tick {k} rejected (kind, generator or value)"));
        }
        u[g] = r.f[0];
    }
    Ok(())
}

/// Real-time bookkeeping of the plant.
#[derive(Default)]
struct Pacing {
    next_input: u64,
    start_lateness_ns: Vec<u64>,
    input_lateness_ns: Vec<u64>,
    late: u64,
    /// (tick of the inputs, tick they were applied from) for late inputs.
    late_list: Vec<(u64, u64)>,
}

impl Pacing {
    fn record_start(&mut self, late: Duration) {
        self.start_lateness_ns.push(late.as_nanos() as u64);
    }
    /// Inputs of tick `j` arrived `late` after their deadline; they act from tick `k`.
    fn record_input(&mut self, late: Duration, j: u64, k: u64) {
        self.input_lateness_ns.push(late.as_nanos() as u64);
        if j < k {
            self.late += 1;
            self.late_list.push((j, k));
        }
    }
}

/// The channel-emulator process: it owns the links, so every message passes it.
pub fn run_emulator<S: Service>(setup: &Setup, ctx: &Ctx) -> Result<(), String> {
    let me = "comm-emulator";
    let digest = digest64(setup);
    let node = node::<S>(ctx, me)?;
    let n_areas = setup.areas.members.len();
    let to_plant = services::tx(&node, &services::emu_to_plant(&ctx.run_id))?;
    let from_plant = services::rx(&node, &services::plant_to_emu(&ctx.run_id))?;
    let to_ctrl: Vec<Tx<S>> = (0..n_areas)
        .map(|a| services::tx(&node, &services::emu_to_ctrl(&ctx.run_id, a + 1)))
        .collect::<Result<_, _>>()?;
    let from_ctrl: Vec<Rx<S>> = (0..n_areas)
        .map(|a| services::rx(&node, &services::ctrl_to_emu(&ctx.run_id, a + 1)))
        .collect::<Result<_, _>>()?;
    let (control, control_ack) = services::control_rx(&node, &ctx.run_id)?;
    let mut txs: Vec<&Tx<S>> = vec![&to_plant];
    txs.extend(to_ctrl.iter());
    barrier(ctx, me, &txs)?;
    let link_names = setup.link_names();
    // The run's link names, for `cosim inject` to check selectors against
    // before it sends anything (removed with the run's other files).
    let listing: String = link_names.iter().map(|n| format!("{n}\n")).collect();
    let _ = std::fs::write(links_file(&ctx.run_id), listing);
    let mut injections: Vec<String> = Vec::new();
    let m = setup.n_generators();
    let centre_area = centre_area(setup);
    let area_of_dest = |link: usize| match setup.destination(link) {
        Some(g) => setup.areas.area_of[g],
        None => centre_area,
    };
    let mut emu: Emulator<Msg> = Emulator::new(setup.link_specs.clone(), setup.scenario.seed, setup.tick_s)?;
    let mut inbox: Vec<Record> = Vec::new();
    let mut delivered: Vec<Envelope<Msg>> = Vec::new();
    let mut per_area: Vec<Vec<Record>> = vec![Vec::new(); n_areas];
    let mut locals: Vec<Record> = Vec::new();
    let mut refs: Vec<(usize, u64, Msg)> = Vec::new();
    let mut inputs = vec![Record::EMPTY; m];
    let peer = |a: usize| format!("controller --area {}", a + 1);
    let mut stopped_at = 0;
    let mut latency = crate::latency::Recorder::default();
    let residence_us =
        |env: &Envelope<Msg>| ((env.deliver_tick - env.sent_tick) as f64 * setup.tick_s * 1e6).round() as u64;
    let result = (|| -> Result<(), String> {
        for k in 0..=setup.n_ticks {
            stopped_at = k;
            // Live injections take effect at the start of the tick.
            while let Some(sample) = control.receive().map_err(|e| format!("{me}: control: {e:?}"))? {
                let inj = *sample.payload();
                drop(sample);
                match apply_injection(&mut emu, &link_names, &inj, k) {
                    Ok(line) => injections.push(line),
                    Err(e) => injections.push(format!("{k},rejected,\"{}\",0,0,0", e.replace('"', "'"))),
                }
                let _ = control_ack.notify();
            }
            recv(ctx, me, &from_plant, "plant-sim", k, phase::PLANT_OUT, digest, &mut inbox)?;
            locals.clear();
            for r in &inbox {
                if r.kind == kind::LOCAL {
                    if r.generator as usize >= m || !r.f.iter().all(|x| x.is_finite()) {
                        return Err(format!("{me}: local measurement {r:?} at tick {k} rejected"));
                    }
                    locals.push(*r);
                } else {
                    let (l, st, msg) = decode(setup, me, k, r)?;
                    let _ = emu.send(l, k, st, msg);
                }
            }
            // Deliveries before the central commands (A), each area's local
            // measurements first. The centre's area gets its part now, sends
            // its commands, and gets what they made due (B); every other area
            // gets A and B in one frame. The emulator sees the same calls in
            // the same order as in one process.
            for (a, recs) in per_area.iter_mut().enumerate() {
                recs.clear();
                recs.extend(locals.iter().filter(|r| setup.areas.area_of[r.generator as usize] == a));
            }
            emu.deliver_due(k, &mut delivered);
            for env in delivered.drain(..) {
                latency.record("emulator_residence", "us_sim", residence_us(&env));
                per_area[area_of_dest(env.link)].push(encode(env.link, env.sample_tick, &env.payload));
            }
            if setup.has_central() {
                to_ctrl[centre_area]
                    .send(header(k, phase::DELIVER_A, SENDER_EMULATOR, digest), &per_area[centre_area])?;
                per_area[centre_area].clear();
                recv(ctx, me, &from_ctrl[centre_area], &peer(centre_area), k, phase::COMMANDS, digest, &mut inbox)?;
                for r in &inbox {
                    let (l, st, msg) = decode(setup, me, k, r)?;
                    let _ = emu.send(l, k, st, msg);
                }
                emu.deliver_due(k, &mut delivered);
                for env in delivered.drain(..) {
                    latency.record("emulator_residence", "us_sim", residence_us(&env));
                    per_area[area_of_dest(env.link)].push(encode(env.link, env.sample_tick, &env.payload));
                }
            }
            for (a, tx) in to_ctrl.iter().enumerate() {
                tx.send(header(k, phase::DELIVER_B, SENDER_EMULATOR, digest), &per_area[a])?;
            }
            // Inputs and references; references enter the emulator in link
            // order, as in the in-process runner.
            refs.clear();
            for (a, rx) in from_ctrl.iter().enumerate() {
                recv(ctx, me, rx, &peer(a), k, phase::INPUTS, digest, &mut inbox)?;
                for r in &inbox {
                    if r.kind == kind::INPUT {
                        let g = r.generator as usize;
                        if g >= m || setup.areas.area_of[g] != a || !r.f[0].is_finite() {
                            return Err(format!("{me}: input {r:?} from {} at tick {k} rejected", peer(a)));
                        }
                        inputs[g] = *r;
                    } else {
                        refs.push(decode(setup, me, k, r)?);
                    }
                }
            }
            refs.sort_by_key(|r| r.0);
            for (l, st, msg) in refs.drain(..) {
                let _ = emu.send(l, k, st, msg);
            }
            to_plant.send(header(k, phase::PLANT_IN, SENDER_EMULATOR, digest), &inputs)?;
        }
        Ok(())
    })();
    latency.write(&ctx.out.join("latency"))?;
    let mut log = String::from("tick,kind,selector,links,extra_delay_ms,loss\n");
    for l in &injections {
        log.push_str(l);
        log.push('\n');
    }
    std::fs::write(ctx.out.join("injections.csv"), log).map_err(|e| format!("{me}: injections.csv: {e}"))?;
    let counters: Vec<_> = (0..emu.n_links()).map(|l| emu.counters(l)).collect();
    std::fs::write(ctx.out.join("links.csv"), links_csv(&setup.link_names(), &counters))
        .map_err(|e| format!("{me}: links.csv: {e}"))?;
    if result.is_err() {
        for tx in to_ctrl.iter().chain(std::iter::once(&to_plant)) {
            let _ = tx.send(header(stopped_at, phase::STOP, SENDER_EMULATOR, digest), &[]);
        }
    }
    result
}

/// Apply a live injection at tick `k`; returns its log line
/// (`tick,kind,selector,links,extra_delay_ms,loss`).
pub fn apply_injection(
    emu: &mut Emulator<Msg>,
    names: &[String],
    inj: &shared_types::Injection,
    k: u64,
) -> Result<String, String> {
    use comm_emulator::{Dos, Window};
    use shared_types::injection as ik;
    let sel = inj.selector()?;
    let links = crate::runner::select_links(sel, names, "injection")?;
    if !(inj.extra_delay_ms.is_finite() && inj.extra_delay_ms >= 0.0) {
        return Err(format!("injection on '{sel}': extra delay {} ms must not be negative", inj.extra_delay_ms));
    }
    if !(inj.loss.is_finite() && (0.0..=1.0).contains(&inj.loss)) {
        return Err(format!("injection on '{sel}': loss {} must be a probability", inj.loss));
    }
    let kind = match inj.kind {
        ik::OUTAGE_START => "outage_start",
        ik::OUTAGE_STOP => "outage_stop",
        ik::DOS_START => "dos_start",
        ik::DOS_STOP => "dos_stop",
        other => return Err(format!("injection on '{sel}': unknown kind {other}")),
    };
    for &l in &links {
        let spec = emu.spec_mut(l);
        match inj.kind {
            ik::OUTAGE_START => spec.outages.push(Window { from_tick: k, to_tick: u64::MAX }),
            ik::OUTAGE_STOP => spec
                .outages
                .iter_mut()
                .filter(|w| w.to_tick == u64::MAX)
                .for_each(|w| w.to_tick = k.max(w.from_tick + 1)),
            ik::DOS_START => spec.dos.push(Dos {
                window: Window { from_tick: k, to_tick: u64::MAX },
                extra_delay_s: inj.extra_delay_ms * 1e-3,
                extra_loss_p: inj.loss,
            }),
            _ => spec
                .dos
                .iter_mut()
                .filter(|d| d.window.to_tick == u64::MAX)
                .for_each(|d| d.window.to_tick = k.max(d.window.from_tick + 1)),
        }
    }
    Ok(format!("{k},{kind},{sel},{},{},{}", links.len(), inj.extra_delay_ms, inj.loss))
}

/// The area (0-based) whose controller hosts the central controller.
pub fn centre_area(setup: &Setup) -> usize {
    let centre = setup.names.iter().position(|n| *n == setup.scenario.control.centre).unwrap_or(0);
    setup.areas.area_of[centre]
}

/// One area's controller process (area 0-based).
pub fn run_controller<S: Service>(setup: &Setup, ctx: &Ctx, area: usize) -> Result<(), String> {
    let n_areas = setup.areas.members.len();
    if area >= n_areas {
        return Err(format!("controller --area {}: the scenario has {n_areas} areas", area + 1));
    }
    let me = format!("controller --area {}", area + 1);
    let digest = digest64(setup);
    let node = node::<S>(ctx, &format!("controller-{}", area + 1))?;
    let tx = services::tx(&node, &services::ctrl_to_emu(&ctx.run_id, area + 1))?;
    let rx = services::rx(&node, &services::emu_to_ctrl(&ctx.run_id, area + 1))?;
    barrier(ctx, &me, &[&tx])?;
    let m = setup.n_generators();
    let agents = setup.areas.members[area].clone();
    let hosts_centre = setup.has_central() && area == centre_area(setup);
    let mut ctrl = ControlSide::new(setup, agents.clone(), hosts_centre)?;
    ctrl.series_suffix = format!("_area{}", area + 1);
    let mut local = plant_sim::Measurements { omega_pu: vec![1.0; m], pe_pu: vec![0.0; m], ..Default::default() };
    let mut inbox: Vec<Record> = Vec::new();
    let mut out: Vec<Outgoing> = Vec::new();
    let mut recs: Vec<Record> = Vec::new();
    let mut u = vec![0.0; m];
    let sender = SENDER_CONTROLLER_BASE + area as u32;
    let take =
        |ctrl: &mut ControlSide, inbox: &[Record], local: &mut plant_sim::Measurements, k: u64| -> Result<(), String> {
            for r in inbox {
                if r.kind == kind::LOCAL {
                    let g = r.generator as usize;
                    if g >= m || !agents.contains(&g) {
                        return Err(format!(
                            "{me}: local measurement of generator {g} at tick {k} is not for this area; rejected"
                        ));
                    }
                    finite(&me, "a local measurement", &r.f, k)?;
                    local.omega_pu[g] = r.f[0];
                    local.pe_pu[g] = r.f[1];
                } else {
                    let (link, st, payload) = decode(setup, &me, k, r)?;
                    ctrl.receive(
                        setup,
                        Envelope { link, seq: 0, sample_tick: st, sent_tick: k, deliver_tick: k, payload },
                    )?;
                }
            }
            Ok(())
        };
    let result = (|| -> Result<(), String> {
        for k in 0..=setup.n_ticks {
            if hosts_centre {
                recv(ctx, &me, &rx, "comm-emulator", k, phase::DELIVER_A, digest, &mut inbox)?;
                take(&mut ctrl, &inbox, &mut local, k)?;
                ctrl.central_commands(setup, k, &mut out);
                recs.clear();
                recs.extend(out.drain(..).map(|(l, st, msg)| encode(l, st, &msg)));
                tx.send(header(k, phase::COMMANDS, sender, digest), &recs)?;
            }
            recv(ctx, &me, &rx, "comm-emulator", k, phase::DELIVER_B, digest, &mut inbox)?;
            take(&mut ctrl, &inbox, &mut local, k)?;
            ctrl.agent_inputs(setup, k, &local, &mut u);
            recs.clear();
            for &g in &agents {
                recs.push(Record {
                    link: u32::MAX,
                    kind: kind::INPUT,
                    sample_tick: k,
                    generator: g as u32,
                    version: 0,
                    f: [u[g], 0.0, 0.0, 0.0],
                });
            }
            ctrl.references(setup, k, &mut out);
            recs.extend(out.drain(..).map(|(l, st, msg)| encode(l, st, &msg)));
            tx.send(header(k, phase::INPUTS, sender, digest), &recs)?;
        }
        Ok(())
    })();
    ctrl.latency.write(&ctx.out.join("latency"))?;
    std::fs::write(ctx.out.join(format!("modes_area{}.csv", area + 1)), modes_csv(&ctrl.mode_changes))
        .map_err(|e| format!("{me}: modes: {e}"))?;
    if result.is_err() {
        let _ = tx.send(header(0, phase::STOP, sender, digest), &[]);
    }
    result
}

/// The bare-IPC floor for benchmarks: `rounds` ping-pong round trips
/// between two processes over the same services, QoS and blocking waits.
/// The ping side returns the round-trip times.
pub fn ping_pong<S: Service>(ctx: &Ctx, ping: bool, rounds: u64) -> Result<Vec<Duration>, String> {
    let me = if ping { "ping" } else { "pong" };
    let node = node::<S>(ctx, me)?;
    let (out_name, in_name) = if ping { ("ping->pong", "pong->ping") } else { ("pong->ping", "ping->pong") };
    let tx = services::tx(&node, &format!("cosim/{}/{out_name}", ctx.run_id))?;
    let rx = services::rx(&node, &format!("cosim/{}/{in_name}", ctx.run_id))?;
    barrier(ctx, me, &[&tx])?;
    let peer = if ping { "pong" } else { "ping" };
    let mut inbox = Vec::new();
    let mut times = Vec::with_capacity(rounds as usize);
    let rec = [Record::EMPTY];
    for k in 0..rounds {
        if ping {
            let t = Instant::now();
            tx.send(header(k, phase::PLANT_OUT, 0, 0), &rec)?;
            recv(ctx, me, &rx, peer, k, phase::PLANT_IN, 0, &mut inbox)?;
            times.push(t.elapsed());
        } else {
            recv(ctx, me, &rx, peer, k, phase::PLANT_OUT, 0, &mut inbox)?;
            tx.send(header(k, phase::PLANT_IN, 0, 0), &rec)?;
        }
    }
    Ok(times)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::scenario::Scenario;

    fn setup() -> Setup {
        Setup::new(&Scenario::default(), &plant_sim::Case::ne39()).unwrap()
    }

    fn meas(link: u32, generator: u32, sample_tick: u64, f: [f64; 4]) -> Record {
        Record { link, kind: kind::MEASUREMENT, sample_tick, generator, version: 0, f }
    }

    /// Received shared memory is never trusted: NaN, an unknown generator
    /// or link, a sample from the future, an unknown kind are all refused
    /// with the link and tick named.
    #[test]
    fn malformed_records_are_rejected() {
        let s = setup();
        assert!(decode(&s, "t", 5, &meas(0, 0, 5, [0.1, 1.0, 1.0, 0.0])).is_ok());
        let e = decode(&s, "t", 5, &meas(0, 0, 5, [f64::NAN, 1.0, 1.0, 0.0])).unwrap_err();
        assert!(e.contains("link 0 at tick 5") && e.contains("not finite"), "{e}");
        assert!(decode(&s, "t", 5, &meas(0, 42, 5, [0.0; 4])).unwrap_err().contains("unknown generator"));
        assert!(decode(&s, "t", 5, &meas(999, 0, 5, [0.0; 4])).unwrap_err().contains("no such link"));
        assert!(decode(&s, "t", 5, &meas(0, 0, 6, [0.0; 4])).unwrap_err().contains("future"));
        let mut r = meas(0, 0, 5, [0.0; 4]);
        r.kind = 77;
        assert!(decode(&s, "t", 5, &r).unwrap_err().contains("unknown kind"));
        r.kind = kind::STATUS;
        r.version = 99;
        assert!(decode(&s, "t", 5, &r).unwrap_err().contains("status version"));
    }

    #[test]
    fn messages_survive_the_wire() {
        let s = setup();
        let msgs = [
            Msg::Meas(Sample {
                generator: 3,
                sample_tick: 7,
                delta_rad: 0.5,
                omega_pu: 1.001,
                eqp_pu: 1.1,
                edp_pu: 0.2,
            }),
            Msg::Cmd { u_pu: -0.25, data_tick: 6 },
            Msg::Reference { omega_hat_pu: 1e-4 },
        ];
        for m in msgs {
            let r = encode(2, 7, &m);
            let (l, _, back) = decode(&s, "t", 8, &r).unwrap();
            assert_eq!((l, back), (2, m));
        }
    }
}
