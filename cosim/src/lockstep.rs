//! The per-tick exchange of the multi-process lockstep, protocol v2
//! (docs/protocol.md has it as a sequence to implement in any language).
//!
//! The emulator is off the plant's critical path. When every link that
//! leaves the plant delivers at least one tick after sending (the default
//! scenario's sensing delay is 10 ticks), what the links deliver at tick k
//! depends only on what was sent before k, so the emulator prepares tick
//! k's deliveries (and the central controller's round) while the plant
//! integrates [k-1, k). Per tick the plant publishes its measurements once
//! to everyone; each controller takes its tick's deliveries and the
//! plant's frame and sends its ESS inputs straight to the plant. The
//! plant's loop is one fan-out and one fan-in: one round trip.
//!
//! Every wait checks each frame's tick, phase, sender and scenario digest,
//! gives up after the timeout naming who is silent (following who waits
//! for whom to the one that is hung), and notices dead peers, a stopped
//! run and a dead orchestrator.

use crate::failure::{Failure, FailureKind};
use crate::multi::{
    Ctx, Wait, apply_injection, centre_area, check_orchestrator, decode, digest64, encode, finite, header, links_file,
    stop_requested,
};
pub use crate::peers::sender_name;
use crate::results::{TrajectoryWriter, modes_csv};
use crate::runner::{ControlSide, Msg, Outgoing, PlantSide, Setup};
use crate::transport::{Net, PeerWatch, Rx, Tx};
use comm_emulator::{Emulator, Envelope};
use iceoryx2::service::Service;
use shared_types::services::{self, Ports};
use shared_types::{FrameHeader, Record, SENDER_CONTROLLER_BASE, SENDER_EMULATOR, SENDER_PLANT, kind, phase};
use std::path::PathBuf;
use std::time::{Duration, Instant};

/// Where a participant that has waited long says whom it waits for (in
/// the run's shared-memory folder, with the run's prefix, so it goes with
/// the run's files): a hung participant is then found by following who
/// waits for whom.
fn waiting_file(run: &str, id: u32) -> PathBuf {
    PathBuf::from(format!("/dev/shm/cosim_{run}_waiting_{id}"))
}

pub use crate::stop::stop_file;
use crate::stop::stop_file_message;

/// After this long without the expected frame a wait records whom it waits for.
const WAIT_NOTE_AFTER: Duration = Duration::from_millis(100);

/// How often this participant blocked in a wait (the wake-ups it cost).
#[derive(Debug, Default, Clone, Copy)]
pub struct Waits {
    pub blocked: u64,
    /// This participant has had its first frame: every peer it waits for
    /// has joined, and waits end after the per-tick timeout from now on.
    pub joined: bool,
}

/// Frames one wait expects: tick `tick`, phase `phase`, one from each sender.
struct Expect<'a> {
    tick: u64,
    phase: u32,
    senders: &'a [u32],
}

/// The error of a wait that timed out: who is silent, and if that one
/// itself waits for another, the chain to the one that is hung.
fn silent_message(ctx: &Ctx, watch: &PeerWatch, me: &str, missing: u32, tick: u64, waited: Duration) -> String {
    let mut chain = String::new();
    let mut at = missing;
    let mut seen = vec![missing];
    while let Ok(text) = std::fs::read_to_string(waiting_file(&ctx.run_id, at)) {
        let mut f = text.split_whitespace();
        let (Some(Ok(next)), Some(Ok(t))) = (f.next().map(str::parse::<u32>), f.next().map(str::parse::<u64>)) else {
            break;
        };
        if seen.contains(&next) {
            break;
        }
        chain.push_str(&format!("; {} waits for {} (tick {t})", sender_name(at), sender_name(next)));
        seen.push(next);
        at = next;
    }
    let dead = watch.dead();
    let why = if !dead.is_empty() {
        format!("; dead: {}", dead.join(", "))
    } else if chain.is_empty() {
        " (it is alive but silent: hung?)".to_string()
    } else {
        format!("{chain}; {} is alive but silent (hung?)", sender_name(at))
    };
    format!("{me}: no frame from {} for tick {tick} within {waited:?}{why}", sender_name(missing))
}

/// Stop every other participant: the STOP frame reaches the direct
/// receivers, the stop file everyone else within one wait slice.
fn announce_stop<S: Service>(ctx: &Ctx, me: &str, tick: u64, sender: u32, digest: u64, txs: &[&Tx<S>]) {
    let p = stop_file(&ctx.run_id);
    if !p.exists() {
        let _ = std::fs::write(&p, format!("{me} {tick}\n"));
    }
    for tx in txs {
        let _ = tx.send(header(tick, phase::STOP, sender, digest), &[]);
    }
}

/// Receive the frames `exp` names, handing each frame's records to `on`
/// (in place, in shared memory: nothing is copied), in whatever order
/// they come.
#[allow(clippy::too_many_arguments)]
fn recv_frames<S: Service>(
    ctx: &Ctx,
    me: &str,
    my_id: u32,
    rx: &Rx<S>,
    exp: Expect,
    digest: u64,
    waits: &mut Waits,
    mut on: impl FnMut(usize, &FrameHeader, &[Record]) -> Result<(), String>,
) -> Result<(), Failure> {
    check_orchestrator(me, exp.tick).map_err(|m| Failure::new(FailureKind::OrchestratorGone, Some(exp.tick), m))?;
    let n = exp.senders.len();
    let (tick, ph) = (exp.tick, exp.phase);
    let mut have: u128 = 0;
    let mut count = 0;
    let start = Instant::now();
    let mut last_check = start;
    let mut noted = false;
    // A peer's STOP frame: this participant follows it.
    let mut followed = false;
    let result = loop {
        // Take everything that is ready before sleeping again.
        while count < n {
            let took = rx
                .take(&mut |h: &FrameHeader, recs: &[Record]| {
                    if h.phase == phase::STOP {
                        followed = true;
                        return Err(format!(
                            "{me}: {} stopped the run at tick {} (I was at tick {tick})",
                            sender_name(h.sender),
                            h.tick
                        ));
                    }
                    let i = exp.senders.iter().position(|&s| s == h.sender).ok_or_else(|| {
                        format!(
                            "{me}: a frame from {} (tick {} phase {}) on {} was not expected; rejected",
                            sender_name(h.sender),
                            h.tick,
                            h.phase,
                            rx.name
                        )
                    })?;
                    if h.tick != tick || h.phase != ph || have & (1 << i) != 0 {
                        return Err(format!(
                            "{me}: {} sent tick {} phase {} when tick {tick} phase {ph} was due; frame rejected",
                            sender_name(h.sender),
                            h.tick,
                            h.phase
                        ));
                    }
                    if h.digest != digest {
                        return Err(format!(
                            "{me}: {} runs another scenario (digest {:016x}, mine {digest:016x})",
                            sender_name(h.sender),
                            h.digest
                        ));
                    }
                    if h.n_records as usize != recs.len() {
                        return Err(format!(
                            "{me}: {}'s frame of tick {tick} says {} records and holds {}",
                            sender_name(h.sender),
                            h.n_records,
                            recs.len()
                        ));
                    }
                    on(i, h, recs)?;
                    have |= 1 << i;
                    count += 1;
                    Ok(())
                })
                .map_err(|e| {
                    let m = if e.starts_with(me) { e } else { format!("{me}: {e}") };
                    let kind = if followed { FailureKind::FollowedStop } else { FailureKind::Other };
                    Failure::new(kind, Some(tick), m)
                })?;
            if !took {
                break;
            }
        }
        if count == n {
            break Ok(());
        }
        match ctx.wait {
            Wait::Spin(d) if start.elapsed() < d => {
                std::hint::spin_loop();
                continue;
            }
            Wait::Yield(d) if start.elapsed() < d => {
                std::thread::yield_now();
                continue;
            }
            _ => {}
        }
        if stop_requested() {
            break Err(Failure::new(
                FailureKind::Interrupted,
                Some(tick),
                format!("{me}: stopped at tick {tick} on request"),
            ));
        }
        let missing = exp.senders[(0..n).find(|&i| have & (1 << i) == 0).unwrap_or(0)];
        let waited = start.elapsed();
        // Before the first frame a peer may still be joining: its barrier
        // gives up after the join window and names who never joined; this
        // wait gives it one timeout more, to follow that stop.
        let limit = if waits.joined { ctx.timeout } else { ctx.join.max(ctx.timeout) + ctx.timeout };
        if waited >= limit {
            break Err(Failure::new(
                FailureKind::Silent,
                Some(tick),
                silent_message(ctx, &rx.watch, me, missing, tick, limit),
            ));
        }
        if waited >= WAIT_NOTE_AFTER {
            if !noted {
                noted = true;
                let _ = std::fs::write(waiting_file(&ctx.run_id, my_id), format!("{missing} {tick}\n"));
            }
            if let Ok(t) = std::fs::read_to_string(stop_file(&ctx.run_id)) {
                break Err(Failure::new(FailureKind::FollowedStop, Some(tick), stop_file_message(me, &t, Some(tick))));
            }
        }
        if last_check.elapsed() > Duration::from_millis(250) {
            last_check = Instant::now();
            check_orchestrator(me, tick).map_err(|m| Failure::new(FailureKind::OrchestratorGone, Some(tick), m))?;
            let dead = rx.watch.dead();
            if !dead.is_empty() {
                break Err(Failure::new(
                    FailureKind::PeerDied,
                    Some(tick),
                    format!("{me}: waiting for {} at tick {tick}: {} died", sender_name(missing), dead.join(", ")),
                ));
            }
        }
        // A wake-up may be spurious: loop and look again, deadline by elapsed time.
        let left = (limit - waited).min(Duration::from_millis(100));
        waits.blocked += 1;
        rx.wait(left).map_err(|e| Failure::new(FailureKind::Other, Some(tick), format!("{me}: {e}")))?;
    };
    // A wait that failed keeps its note: others that time out later follow it.
    if noted && result.is_ok() {
        let _ = std::fs::remove_file(waiting_file(&ctx.run_id, my_id));
    }
    waits.joined |= result.is_ok();
    result
}

/// Wait until every sender's receivers are connected (samples sent before
/// that would vanish), within the timeout; peers that die meanwhile are
/// named within 100 ms.
fn barrier<S: Service>(ctx: &Ctx, net: &Net<S>, me: &str, txs: &[&Tx<S>]) -> Result<(), Failure> {
    net.ready().map_err(|e| format!("{me}: {e}"))?;
    let start = Instant::now();
    // Participants may be started by hand, one terminal at a time: the
    // join window, not the per-tick timeout.
    let limit = ctx.timeout.max(ctx.join);
    let mut last_check = Instant::now();
    while !txs.iter().all(|t| t.connected()) {
        if stop_requested() {
            let m = format!("{me}: stopped on request while waiting for peers to connect");
            return Err(Failure::new(FailureKind::Interrupted, Some(0), m));
        }
        if last_check.elapsed() > Duration::from_millis(100) {
            last_check = Instant::now();
            check_orchestrator(me, 0).map_err(|m| Failure::new(FailureKind::OrchestratorGone, Some(0), m))?;
            let dead = net.watch().dead();
            if !dead.is_empty() {
                let m = format!("{me}: while connecting (before tick 0): {} died", dead.join(", "));
                return Err(Failure::new(FailureKind::PeerDied, Some(0), m));
            }
            if let Ok(t) = std::fs::read_to_string(stop_file(&ctx.run_id)) {
                return Err(Failure::new(FailureKind::FollowedStop, Some(0), stop_file_message(me, &t, None)));
            }
        }
        if start.elapsed() > limit {
            let missing: Vec<&str> = txs.iter().filter(|t| !t.connected()).map(|t| t.name.as_str()).collect();
            return Err(format!("{me}: nobody connected to {} within {limit:?}", missing.join(", ")).into());
        }
        std::thread::sleep(Duration::from_micros(200));
    }
    Ok(())
}

/// This process's context switches so far (voluntary: it slept, i.e. a
/// wake-up; involuntary: it was preempted), from /proc/self/status.
pub fn context_switches() -> (u64, u64) {
    let text = std::fs::read_to_string("/proc/self/status").unwrap_or_default();
    let field = |name: &str| {
        text.lines().find_map(|l| l.strip_prefix(name)).and_then(|v| v.trim().parse::<u64>().ok()).unwrap_or(0)
    };
    (field("voluntary_ctxt_switches:"), field("nonvoluntary_ctxt_switches:"))
}

/// Write this participant's wait and wake-up counts (summed by `cosim run`).
fn write_waits(ctx: &Ctx, id: u32, waits: &Waits, switches_at_start: (u64, u64)) {
    let (v, n) = context_switches();
    let text = format!(
        "{} {} {}\n",
        waits.blocked,
        v.saturating_sub(switches_at_start.0),
        n.saturating_sub(switches_at_start.1)
    );
    let _ = std::fs::write(ctx.out.join(format!("waits_{id}.txt")), text);
}

fn controller_ids(setup: &Setup) -> Vec<u32> {
    (0..setup.areas.members.len()).map(|a| SENDER_CONTROLLER_BASE + a as u32).collect()
}

/// The plant process.
pub fn run_plant<S: Service>(setup: &Setup, ctx: &Ctx) -> Result<(), Failure> {
    let me = "plant-sim";
    let digest = digest64(setup);
    let n_areas = setup.areas.members.len();
    let net = Net::<S>::open(ctx, me, SENDER_PLANT)?;
    let ctrls = controller_ids(setup);
    let mut everyone = vec![SENDER_EMULATOR];
    everyone.extend(&ctrls);
    let tx = net.tx(&services::plant_to_all(&ctx.run_id), Ports::plant_to_all(n_areas), &everyone)?;
    let rx = net.rx(&services::ctrl_to_plant(&ctx.run_id), Ports::ctrls_to_one(n_areas), &ctrls)?;
    // Everything slow (the power flow, the first factorization) before the
    // barrier, so tick 0 starts with every participant ready.
    let mut plant = PlantSide::new(setup)?;
    barrier(ctx, &net, me, &[&tx])?;
    let switches = context_switches();
    let m = setup.n_generators();
    // The trajectory goes to disk row by row: what was done survives a kill.
    let bus_ids: Vec<u32> = setup.case.bus.iter().map(|b| b.id).collect();
    let machines = crate::columns::MachineName::of_case(&setup.case);
    let mut traj = TrajectoryWriter::create(
        &ctx.out.join("trajectory.csv"),
        &machines,
        plant.plant.has_controls(),
        setup.columns(),
        &bus_ids,
    )
    .map_err(|e| format!("{me}: trajectory.csv: {e}"))?;
    let mut latency = crate::latency::Recorder::default();
    // Row k (the measurements at k and the inputs applied over [k, k+1))
    // is written after tick k + 1's frame is out, while the controllers
    // compute, not on the plant's critical path.
    let mut row = plant_sim::Measurements::default();
    let mut row_buses = crate::columns::BusMeter::default();
    let mut row_u = vec![0.0; m];
    let mut row_pending = false;
    let mut rows: u64 = 0;
    let mut out: Vec<Outgoing> = Vec::new();
    let mut recs: Vec<Record> = Vec::new();
    let mut u = vec![0.0; m];
    let mut waits = Waits::default();
    let loop_started = Instant::now();
    let mut rt = Pacing {
        next_input: vec![0; n_areas],
        tick_ns: (setup.tick_s / ctx.realtime.unwrap_or(1.0) * 1e9).round() as u64,
        t0_ns: crate::rt::now_ns() + REALTIME_START_MARGIN.as_nanos() as u64,
        ..Default::default()
    };
    let result = (|| -> Result<(), Failure> {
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
                    if row_pending {
                        traj.row(&row, &row_u, &row_buses).map_err(|e| format!("{me}: trajectory.csv: {e}"))?;
                        row_pending = false;
                    }
                    let exp = Expect { tick: k, phase: phase::INPUTS, senders: &ctrls };
                    let mut last_compute_ns = 0;
                    recv_frames(ctx, me, SENDER_PLANT, &rx, exp, digest, &mut waits, |a, h, r| {
                        last_compute_ns = h.compute_ns as u64;
                        apply_inputs(setup, me, a, k, r, &mut u)
                    })?;
                    let loop_ns = sent.elapsed().as_nanos() as u64;
                    latency.record("loop_latency", "ns", loop_ns);
                    // The last controller to answer closed the loop: its
                    // compute time is the loop's; the rest is the transport
                    // and the waits (docs/network.md).
                    latency.record("loop_compute", "ns", last_compute_ns.min(loop_ns));
                    latency.record("loop_network", "ns", loop_ns.saturating_sub(last_compute_ns));
                }
                Some(_) => realtime_tick(
                    setup,
                    ctx,
                    me,
                    k,
                    (&tx, &rx),
                    &recs,
                    &mut rt,
                    &mut u,
                    &mut latency,
                    (&mut traj, (&row, &row_buses), &row_u, &mut row_pending),
                )?,
            }
            if k % 1000 == 0 {
                // For the orchestrator's progress line (a person watching).
                let _ = std::fs::write(ctx.out.join("progress.txt"), format!("{k}\n"));
            }
            copy_measurements(&plant.meas, &mut row);
            row_buses.v_pu.clone_from(&plant.buses.v_pu);
            row_buses.f_hz.clone_from(&plant.buses.f_hz);
            if k < setup.n_ticks {
                plant.step(&u)?;
            }
            row_u.copy_from_slice(plant.plant.u_applied_pu());
            row_pending = true;
            rows = k + 1;
        }
        Ok(())
    })();
    if row_pending {
        traj.row(&row, &row_u, &row_buses).map_err(|e| format!("{me}: trajectory.csv: {e}"))?;
    }
    traj.finish().map_err(|e| format!("{me}: trajectory.csv: {e}"))?;
    let loop_s = loop_started.elapsed().as_secs_f64();
    if let Some(factor) = ctx.realtime {
        let ticks = rows.saturating_sub(1) as f64;
        // Paced time runs from tick 0's start (after the start margin).
        let paced_s = loop_s - REALTIME_START_MARGIN.as_secs_f64();
        let achieved = ticks * setup.tick_s / paced_s.max(1e-9);
        for (name, v) in [("tick_start_lateness", &rt.start_lateness_ns), ("input_lateness", &rt.input_lateness_ns)] {
            for &x in v {
                latency.record(name, "ns", x);
            }
        }
        let report = serde_json::json!({
            "speed_requested": factor,
            "real_time_factor_achieved": achieved,
            "ticks": ticks,
            "input_frames": rt.input_lateness_ns.len(),
            "inputs_late": rt.late,
            "slips": rt.slips,
            "slipped_s": rt.slipped_ns as f64 * 1e-9,
            "start_margin_s": REALTIME_START_MARGIN.as_secs_f64(),
            "late_inputs": rt.late_list.iter().take(1000).map(|(j, k)| serde_json::json!({"tick": j, "applied_at_tick": k})).collect::<Vec<_>>(),
        });
        std::fs::write(ctx.out.join("realtime.json"), report.to_string()).map_err(|e| format!("{me}: {e}"))?;
    }
    latency.write(&ctx.out.join("latency"))?;
    std::fs::write(ctx.out.join("loop_time_s.txt"), format!("{loop_s}\n")).map_err(|e| format!("{me}: {e}"))?;
    write_waits(ctx, SENDER_PLANT, &waits, switches);
    if result.is_err() {
        announce_stop(ctx, me, plant.plant.tick(), SENDER_PLANT, digest, &[&tx]);
    } else {
        net.finish();
    }
    result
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

/// The ESS inputs of area `area`'s frame into `u` (every value checked: the
/// memory is another process's).
fn apply_inputs(setup: &Setup, me: &str, area: usize, k: u64, inbox: &[Record], u: &mut [f64]) -> Result<(), String> {
    let m = setup.n_generators();
    for r in inbox {
        let g = r.generator as usize;
        if r.kind != kind::INPUT || g >= m || setup.areas.area_of[g] != area || !r.f[0].is_finite() {
            return Err(format!(
                "{me}: input record {r:?} from controller --area {} at tick {k} rejected (kind, generator of another area, or value)",
                area + 1
            ));
        }
        u[g] = r.f[0];
    }
    Ok(())
}

/// Real-time bookkeeping of the plant.
#[derive(Default)]
struct Pacing {
    /// Tick 0's start on the monotonic clock, ns (moved by slips).
    t0_ns: u64,
    /// One tick of wall-clock time, ns.
    tick_ns: u64,
    /// Per area: the next tick whose inputs are awaited.
    next_input: Vec<u64>,
    start_lateness_ns: Vec<u64>,
    input_lateness_ns: Vec<u64>,
    late: u64,
    /// (tick of the inputs, tick they were applied from) for late input frames.
    late_list: Vec<(u64, u64)>,
    /// Ticks that started more than a tick late, and the schedule moved by them.
    slips: u64,
    slipped_ns: u64,
}

/// Real time starts this long after every participant is connected and
/// set up, so tick 0 does not meet participants still waking.
const REALTIME_START_MARGIN: Duration = Duration::from_millis(20);
/// The last part of a real-time wait before a tick's start is spun, not slept.
const REALTIME_SPIN: Duration = Duration::from_micros(80);

/// One real-time tick of the plant: tick k starts at t0 + k * tick / factor
/// (an absolute deadline on the monotonic clock); its inputs are due one
/// tick later. Late inputs are applied when they arrive (the held ones
/// meanwhile), as a real actuator would. A tick that starts more than one
/// tick late moves the schedule (a slip, counted) rather than running the
/// next ticks back to back to catch up.
#[allow(clippy::too_many_arguments)]
fn realtime_tick<S: Service>(
    setup: &Setup,
    ctx: &Ctx,
    me: &str,
    k: u64,
    (tx, rx): (&Tx<S>, &Rx<S>),
    recs: &[Record],
    rt: &mut Pacing,
    u: &mut [f64],
    latency: &mut crate::latency::Recorder,
    (traj, (row, row_buses), row_u, row_pending): (
        &mut TrajectoryWriter,
        (&plant_sim::Measurements, &crate::columns::BusMeter),
        &[f64],
        &mut bool,
    ),
) -> Result<(), Failure> {
    use crate::rt::{now_ns, sleep_until_ns};
    let digest = digest64(setup);
    let start_k = rt.t0_ns + k * rt.tick_ns;
    sleep_until_ns(start_k, REALTIME_SPIN);
    check_orchestrator(me, k).map_err(|m| Failure::new(FailureKind::OrchestratorGone, Some(k), m))?;
    if stop_requested() {
        return Err(Failure::new(FailureKind::Interrupted, Some(k), format!("{me}: stopped at tick {k} on request")));
    }
    let late_ns = now_ns().saturating_sub(start_k);
    rt.start_lateness_ns.push(late_ns);
    let start_k = if late_ns > rt.tick_ns {
        rt.slips += 1;
        rt.slipped_ns += late_ns;
        rt.t0_ns += late_ns;
        start_k + late_ns
    } else {
        start_k
    };
    tx.send(header(k, phase::PLANT_OUT, SENDER_PLANT, digest), recs)?;
    if *row_pending {
        traj.row(row, row_u, row_buses).map_err(|e| format!("{me}: trajectory.csv: {e}"))?;
        *row_pending = false;
    }
    let deadline = start_k + rt.tick_ns;
    while rt.next_input.iter().any(|&j| j <= k) {
        let mut got: Option<(usize, FrameHeader)> = None;
        let mut followed = false;
        rx.take(&mut |h: &FrameHeader, recs: &[Record]| {
            if h.phase == phase::STOP {
                followed = true;
                return Err(format!(
                    "{me}: {} stopped the run at tick {} (I was at tick {k})",
                    sender_name(h.sender),
                    h.tick
                ));
            }
            let a = h.sender.wrapping_sub(SENDER_CONTROLLER_BASE) as usize;
            if a >= rt.next_input.len()
                || h.phase != phase::INPUTS
                || h.tick != rt.next_input[a]
                || h.digest != digest
                || h.n_records as usize != recs.len()
            {
                return Err(format!(
                    "{me}: unexpected frame from {} tick {} phase {}; rejected",
                    sender_name(h.sender),
                    h.tick,
                    h.phase
                ));
            }
            apply_inputs(setup, me, a, k, recs, u)?;
            got = Some((a, *h));
            Ok(())
        })
        .map_err(|e| {
            let m = if e.starts_with(me) { e } else { format!("{me}: {e}") };
            Failure::new(if followed { FailureKind::FollowedStop } else { FailureKind::Other }, Some(k), m)
        })?;
        if let Some((a, h)) = got {
            let arrived = now_ns();
            let tick_start = rt.t0_ns + h.tick * rt.tick_ns;
            rt.input_lateness_ns.push(arrived.saturating_sub(tick_start + rt.tick_ns));
            if h.tick < k {
                rt.late += 1;
                rt.late_list.push((h.tick, k));
            }
            let loop_ns = arrived.saturating_sub(tick_start);
            latency.record("loop_latency", "ns", loop_ns);
            latency.record("loop_compute", "ns", (h.compute_ns as u64).min(loop_ns));
            latency.record("loop_network", "ns", loop_ns.saturating_sub(h.compute_ns as u64));
            rt.next_input[a] += 1;
            continue;
        }
        let now = now_ns();
        let oldest = rt.next_input.iter().copied().min().unwrap_or(k);
        if now >= deadline {
            if now - deadline > ctx.timeout.as_nanos() as u64 {
                let a = rt.next_input.iter().position(|&j| j == oldest).unwrap_or(0);
                return Err(Failure::new(
                    FailureKind::Silent,
                    Some(k),
                    format!(
                        "{me}: no inputs from controller --area {} for tick {oldest} within {:?} of their deadline",
                        a + 1,
                        ctx.timeout
                    ),
                ));
            }
            // Go on with the held inputs; a small wait keeps the lag
            // bounded by the controllers' pace.
            if k - oldest < 2 {
                break;
            }
        }
        let left = Duration::from_nanos(if now < deadline { deadline - now } else { 1_000_000 });
        rx.wait(left.min(Duration::from_millis(100))).map_err(|e| format!("{me}: {e}"))?;
    }
    Ok(())
}

/// The channel-emulator process: it owns the links, so every message on a
/// link passes it; it works one tick ahead of the plant where the links
/// allow it (see the module's comment).
pub fn run_emulator<S: Service>(setup: &Setup, ctx: &Ctx) -> Result<(), Failure> {
    let me = "comm-emulator";
    let digest = digest64(setup);
    let net = Net::<S>::open(ctx, me, SENDER_EMULATOR)?;
    let n_areas = setup.areas.members.len();
    let from_plant = net.rx(&services::plant_to_all(&ctx.run_id), Ports::plant_to_all(n_areas), &[SENDER_PLANT])?;
    let link_senders: Vec<u32> = (0..n_areas)
        .filter(|&a| setup.area_sends_references(a) || (setup.has_central() && a == centre_area(setup)))
        .map(|a| SENDER_CONTROLLER_BASE + a as u32)
        .collect();
    let from_ctrl = net.rx(&services::ctrl_to_emu(&ctx.run_id), Ports::ctrls_to_one(n_areas), &link_senders)?;
    let to_ctrl: Vec<Tx<S>> = (0..n_areas)
        .map(|a| {
            net.tx(&services::emu_to_ctrl(&ctx.run_id, a + 1), Ports::ONE_TO_ONE, &[SENDER_CONTROLLER_BASE + a as u32])
        })
        .collect::<Result<_, _>>()?;
    let control = services::control_rx(net.node(), &ctx.run_id)?;
    let txs: Vec<&Tx<S>> = to_ctrl.iter().collect();
    let mut emu: Emulator<Msg> = Emulator::new(setup.link_specs.clone(), setup.scenario.seed, setup.tick_s)?;
    barrier(ctx, &net, me, &txs)?;
    let switches = context_switches();
    let link_names = setup.link_names();
    // The run's link names, for `cosim inject` to check selectors against
    // before it sends anything (removed with the run's other files).
    let listing: String = link_names.iter().map(|n| format!("{n}\n")).collect();
    let _ = std::fs::write(links_file(&ctx.run_id), listing);
    // injections.csv and links.csv are on disk as the run goes (like the
    // plant's trajectory), so an emulator that dies or hangs leaves them:
    // each injection is written when applied, the counters every
    // `LINKS_EVERY` ticks.
    let mut injections = InjectionLog::create(&ctx.out.join("injections.csv")).map_err(|e| format!("{me}: {e}"))?;
    let mut counters_text = String::new();
    let m = setup.n_generators();
    let centre = centre_area(setup);
    let area_of_dest = |link: usize| match setup.destination(link) {
        Some(g) => setup.areas.area_of[g],
        None => centre,
    };
    let lookahead = setup.plant_links_have_lookahead();
    let centre_id = [SENDER_CONTROLLER_BASE + centre as u32];
    let plant_id = [SENDER_PLANT];
    let ref_ids: Vec<u32> =
        (0..n_areas).filter(|&a| setup.area_sends_references(a)).map(|a| SENDER_CONTROLLER_BASE + a as u32).collect();
    let mut delivered: Vec<Envelope<Msg>> = Vec::new();
    let mut per_area: Vec<Vec<Record>> = vec![Vec::new(); n_areas];
    let mut refs: Vec<(usize, u64, Msg)> = Vec::new();
    let mut waits = Waits::default();
    let mut stopped_at = 0;
    let mut latency = crate::latency::Recorder::default();
    let residence_us =
        |env: &Envelope<Msg>| ((env.deliver_tick - env.sent_tick) as f64 * setup.tick_s * 1e6).round() as u64;
    let result = (|| -> Result<(), Failure> {
        // The plant's frame of tick k: its sensor samples and status enter the links.
        let take_plant = |k: u64, emu: &mut Emulator<Msg>, waits: &mut Waits| -> Result<(), Failure> {
            let exp = Expect { tick: k, phase: phase::PLANT_OUT, senders: &plant_id };
            recv_frames(ctx, me, SENDER_EMULATOR, &from_plant, exp, digest, waits, |_, _, recs| {
                for r in recs {
                    if r.kind == kind::LOCAL {
                        if r.generator as usize >= m || !r.f.iter().all(|x| x.is_finite()) {
                            return Err(format!("{me}: local measurement {r:?} at tick {k} rejected"));
                        }
                    } else {
                        let (l, st, msg) = decode(setup, me, k, r)?;
                        let _ = emu.send(l, k, st, msg);
                    }
                }
                Ok(())
            })
        };
        for k in 0..=setup.n_ticks {
            stopped_at = k;
            // From tick 0 on, so an emulator stopped early leaves its file.
            if k % LINKS_EVERY == 0 {
                write_counters(&ctx.out, &link_names, &emu, &mut counters_text).map_err(|e| format!("{me}: {e}"))?;
            }
            // Live injections take effect at the start of the tick, before
            // anything is sent at it.
            while let Some(sample) = control.injections.receive().map_err(|e| format!("{me}: control: {e:?}"))? {
                let inj = *sample.payload();
                let from = sample.header().publisher_id().value();
                drop(sample);
                // Each injection is answered, by the id of its sender.
                let reply = match apply_injection(&mut emu, &link_names, &inj, k) {
                    Ok((line, n)) => {
                        injections.line(&line).map_err(|e| format!("{me}: {e}"))?;
                        shared_types::InjectionReply::new(from, k, true, n as u32, "applied")
                    }
                    Err(e) => {
                        injections
                            .line(&crate::multi::refused_injection_line(&inj, k, &e))
                            .map_err(|e| format!("{me}: {e}"))?;
                        shared_types::InjectionReply::new(from, k, false, 0, &e)
                    }
                };
                let _ = control.replies.send_copy(reply);
                let _ = control.ack.notify();
            }
            if !lookahead {
                // A plant link can deliver within the tick: its frame first (a same-tick round).
                take_plant(k, &mut emu, &mut waits)?;
            }
            // Deliveries before the central commands (A); the centre's
            // area gets its part, sends its commands, and the emulator
            // releases what they made due (B). The emulator sees the same
            // sends per link, in the same order, as in one process.
            for recs in per_area.iter_mut() {
                recs.clear();
            }
            emu.deliver_due(k, &mut delivered);
            for env in delivered.drain(..) {
                latency.record("emulator_residence", "us_sim", residence_us(&env));
                per_area[area_of_dest(env.link)].push(encode(env.link, env.sample_tick, &env.payload));
            }
            if setup.has_central() && k >= setup.activate_tick {
                to_ctrl[centre].send(header(k, phase::DELIVER_A, SENDER_EMULATOR, digest), &per_area[centre])?;
                per_area[centre].clear();
                let exp = Expect { tick: k, phase: phase::COMMANDS, senders: &centre_id };
                recv_frames(ctx, me, SENDER_EMULATOR, &from_ctrl, exp, digest, &mut waits, |_, _, recs| {
                    for r in recs {
                        let (l, st, msg) = decode(setup, me, k, r)?;
                        let _ = emu.send(l, k, st, msg);
                    }
                    Ok(())
                })?;
                emu.deliver_due(k, &mut delivered);
                for env in delivered.drain(..) {
                    latency.record("emulator_residence", "us_sim", residence_us(&env));
                    per_area[area_of_dest(env.link)].push(encode(env.link, env.sample_tick, &env.payload));
                }
            }
            for (a, tx) in to_ctrl.iter().enumerate() {
                tx.send(header(k, phase::DELIVER_B, SENDER_EMULATOR, digest), &per_area[a])?;
            }
            if lookahead {
                take_plant(k, &mut emu, &mut waits)?;
            }
            // Scenario B heads' references enter their links in link order,
            // as in the in-process runner.
            if k >= setup.activate_tick && !ref_ids.is_empty() {
                refs.clear();
                let exp = Expect { tick: k, phase: phase::REFERENCES, senders: &ref_ids };
                recv_frames(ctx, me, SENDER_EMULATOR, &from_ctrl, exp, digest, &mut waits, |_, _, recs| {
                    for r in recs {
                        refs.push(decode(setup, me, k, r)?);
                    }
                    Ok(())
                })?;
                refs.sort_by_key(|r| r.0);
                for (l, st, msg) in refs.drain(..) {
                    let _ = emu.send(l, k, st, msg);
                }
            }
        }
        Ok(())
    })();
    latency.write(&ctx.out.join("latency"))?;
    write_waits(ctx, SENDER_EMULATOR, &waits, switches);
    write_counters(&ctx.out, &link_names, &emu, &mut counters_text).map_err(|e| format!("{me}: {e}"))?;
    if result.is_err() {
        announce_stop(ctx, me, stopped_at, SENDER_EMULATOR, digest, &txs);
    } else {
        net.finish();
    }
    result
}

/// Ticks between the emulator's writes of links.csv during a run.
const LINKS_EVERY: u64 = 100;

/// injections.csv, one line per injection, on disk as soon as it is applied.
struct InjectionLog(std::fs::File);

impl InjectionLog {
    fn create(path: &std::path::Path) -> Result<InjectionLog, String> {
        let mut f = std::fs::File::create(path).map_err(|e| format!("{}: {e}", path.display()))?;
        std::io::Write::write_all(&mut f, b"tick,kind,selector,links,extra_delay_ms,loss,status,reason\n")
            .map_err(|e| format!("injections.csv: {e}"))?;
        Ok(InjectionLog(f))
    }

    /// One unbuffered write per line: a reader sees whole lines only.
    fn line(&mut self, line: &str) -> Result<(), String> {
        std::io::Write::write_all(&mut self.0, format!("{line}\n").as_bytes())
            .map_err(|e| format!("injections.csv: {e}"))
    }
}

/// links.csv with the counters so far, written beside and moved in, so a
/// reader (or a kill) never meets half a file.
fn write_counters<M>(
    out: &std::path::Path,
    names: &[String],
    emu: &Emulator<M>,
    text: &mut String,
) -> Result<(), String> {
    crate::results::links_csv_into(text, names, (0..emu.n_links()).map(|l| emu.counters(l)));
    let tmp = out.join("links.csv.new");
    std::fs::write(&tmp, text.as_bytes())
        .and_then(|_| std::fs::rename(&tmp, out.join("links.csv")))
        .map_err(|e| format!("links.csv: {e}"))
}

/// One area's controller process (area 0-based), with the paper's laws.
pub fn run_controller<S: Service>(setup: &Setup, ctx: &Ctx, area: usize) -> Result<(), Failure> {
    run_controller_with::<S>(setup, ctx, area, &|a| crate::runner::paper_controller(setup, a))
}

/// One area's controller process running a controller of the user's
/// (`factory` is called once, with what the area's controller is given).
pub fn run_controller_with<S: Service>(
    setup: &Setup,
    ctx: &Ctx,
    area: usize,
    factory: &crate::runner::ControllerFactory,
) -> Result<(), Failure> {
    let n_areas = setup.areas.members.len();
    if area >= n_areas {
        return Err(format!("controller --area {}: the scenario has {n_areas} areas", area + 1).into());
    }
    let me = format!("controller --area {}", area + 1);
    let my_id = SENDER_CONTROLLER_BASE + area as u32;
    let digest = digest64(setup);
    let net = Net::<S>::open(ctx, &format!("controller-{}", area + 1), my_id)?;
    let hosts_centre = setup.has_central() && area == centre_area(setup);
    let sends_refs = setup.area_sends_references(area);
    let (emu, plant) = ([SENDER_EMULATOR], [SENDER_PLANT]);
    let deliveries = net.rx(&services::emu_to_ctrl(&ctx.run_id, area + 1), Ports::ONE_TO_ONE, &emu)?;
    let measurements = net.rx(&services::plant_to_all(&ctx.run_id), Ports::plant_to_all(n_areas), &plant)?;
    let to_plant = net.tx(&services::ctrl_to_plant(&ctx.run_id), Ports::ctrls_to_one(n_areas), &plant)?;
    let to_emu = if hosts_centre || sends_refs {
        Some(net.tx(&services::ctrl_to_emu(&ctx.run_id), Ports::ctrls_to_one(n_areas), &emu)?)
    } else {
        None
    };
    let m = setup.n_generators();
    let agents = setup.areas.members[area].clone();
    let info = setup.area_setup(area, &agents, hosts_centre);
    let mut ctrl = ControlSide::with_controller(factory(&info)?);
    let mut txs: Vec<&Tx<S>> = vec![&to_plant];
    txs.extend(to_emu.iter());
    barrier(ctx, &net, &me, &txs)?;
    let switches = context_switches();
    ctrl.set_series_suffix(&format!("_area{}", area + 1));
    let mut local = plant_sim::Measurements { omega_pu: vec![1.0; m], pe_pu: vec![0.0; m], ..Default::default() };
    let mut out: Vec<Outgoing> = Vec::new();
    let mut recs: Vec<Record> = Vec::new();
    let mut u = vec![0.0; m];
    let mut waits = Waits::default();
    let emu_id = [SENDER_EMULATOR];
    let plant_id = [SENDER_PLANT];
    let take = |ctrl: &mut ControlSide, inbox: &[Record], k: u64| -> Result<(), String> {
        for r in inbox {
            let (link, st, payload) = decode(setup, &me, k, r)?;
            ctrl.receive(setup, Envelope { link, seq: 0, sample_tick: st, sent_tick: k, deliver_tick: k, payload })?;
        }
        Ok(())
    };
    // The tick this controller was at when it stopped: its STOP frame
    // names it, so peers and the failure report name the real tick.
    let mut stopped_at = 0;
    let result = (|| -> Result<(), Failure> {
        for k in 0..=setup.n_ticks {
            stopped_at = k;
            if hosts_centre && k >= setup.activate_tick {
                let exp = Expect { tick: k, phase: phase::DELIVER_A, senders: &emu_id };
                recv_frames(ctx, &me, my_id, &deliveries, exp, digest, &mut waits, |_, _, r| take(&mut ctrl, r, k))?;
                ctrl.central_commands(setup, k, &mut out);
                recs.clear();
                recs.extend(out.drain(..).map(|(l, st, msg)| encode(l, st, &msg)));
                if let Some(tx) = &to_emu {
                    tx.send(header(k, phase::COMMANDS, my_id, digest), &recs)?;
                }
            }
            let exp = Expect { tick: k, phase: phase::DELIVER_B, senders: &emu_id };
            recv_frames(ctx, &me, my_id, &deliveries, exp, digest, &mut waits, |_, _, r| take(&mut ctrl, r, k))?;
            // The plant's frame: this area's local measurements (no delay).
            let exp = Expect { tick: k, phase: phase::PLANT_OUT, senders: &plant_id };
            recv_frames(ctx, &me, my_id, &measurements, exp, digest, &mut waits, |_, _, inbox| {
                for r in inbox.iter().filter(|r| r.kind == kind::LOCAL) {
                    let g = r.generator as usize;
                    if g >= m {
                        return Err(format!("{me}: local measurement of generator {g} at tick {k} rejected"));
                    }
                    if agents.contains(&g) {
                        finite(&me, "a local measurement", &r.f, k)?;
                        local.omega_pu[g] = r.f[0];
                        local.pe_pu[g] = r.f[1];
                    }
                }
                Ok(())
            })?;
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
            let compute = ctrl.last_compute_ns().min(u32::MAX as u64) as u32;
            to_plant.send(FrameHeader { compute_ns: compute, ..header(k, phase::INPUTS, my_id, digest) }, &recs)?;
            if sends_refs && k >= setup.activate_tick {
                ctrl.references(setup, k, &mut out);
                recs.clear();
                recs.extend(out.drain(..).map(|(l, st, msg)| encode(l, st, &msg)));
                if let Some(tx) = &to_emu {
                    tx.send(header(k, phase::REFERENCES, my_id, digest), &recs)?;
                }
            }
        }
        Ok(())
    })();
    ctrl.latency.write(&ctx.out.join("latency"))?;
    write_waits(ctx, my_id, &waits, switches);
    std::fs::write(ctx.out.join(format!("modes_area{}.csv", area + 1)), modes_csv(&ctrl.take_mode_changes()))
        .map_err(|e| format!("{me}: modes: {e}"))?;
    if result.is_err() {
        announce_stop(ctx, &me, stopped_at, my_id, digest, &txs);
    } else {
        net.finish();
    }
    result
}

/// The bare-IPC floor for benchmarks: `rounds` ping-pong round trips
/// between two processes over the same kind of services, QoS and blocking
/// waits as the lockstep. The ping side returns the round-trip times.
pub fn ping_pong<S: Service>(ctx: &Ctx, ping: bool, rounds: u64) -> Result<Vec<Duration>, String> {
    let me = if ping { "ping" } else { "pong" };
    let (my_id, peer_id) = if ping { ([SENDER_PLANT], [SENDER_EMULATOR]) } else { ([SENDER_EMULATOR], [SENDER_PLANT]) };
    let net = Net::<S>::open(ctx, me, my_id[0])?;
    let (out_name, in_name) = if ping { ("ping->pong", "pong->ping") } else { ("pong->ping", "ping->pong") };
    let tx = net.tx(&format!("cosim/{}/{out_name}", ctx.run_id), Ports::ONE_TO_ONE, &peer_id)?;
    let rx = net.rx(&format!("cosim/{}/{in_name}", ctx.run_id), Ports::ONE_TO_ONE, &peer_id)?;
    barrier(ctx, &net, me, &[&tx])?;
    let mut waits = Waits::default();
    let mut times = Vec::with_capacity(rounds.min(crate::limits::MAX_PING_PONG_ROUNDS) as usize);
    let rec = [Record::EMPTY];
    for k in 0..rounds {
        // Frames come at once here, so the waits never look: every 1024
        // rounds, Ctrl-C and a dead `cosim bench` end it.
        if k % 1024 == 0 {
            if stop_requested() {
                return Err(format!("{me}: stopped at round {k} on request"));
            }
            check_orchestrator(me, k)?;
        }
        if ping {
            let t = Instant::now();
            tx.send(header(k, phase::PLANT_OUT, my_id[0], 0), &rec)?;
            let exp = Expect { tick: k, phase: phase::INPUTS, senders: &peer_id };
            recv_frames(ctx, me, my_id[0], &rx, exp, 0, &mut waits, |_, _, _| Ok(()))?;
            times.push(t.elapsed());
        } else {
            let exp = Expect { tick: k, phase: phase::PLANT_OUT, senders: &peer_id };
            recv_frames(ctx, me, my_id[0], &rx, exp, 0, &mut waits, |_, _, _| Ok(()))?;
            tx.send(header(k, phase::INPUTS, my_id[0], 0), &rec)?;
        }
    }
    net.finish();
    Ok(times)
}

#[cfg(test)]
mod tests {
    use super::*;
    use iceoryx2::prelude::local::Service as Local;

    /// A frame of another tick (a delayed one injected on purpose) is
    /// refused with both ticks named, never used.
    #[test]
    fn a_frame_of_another_tick_is_refused() {
        let ctx = Ctx {
            run_id: format!("lt{}", std::process::id()),
            timeout: Duration::from_secs(5),
            join: Duration::from_secs(30),
            out: std::env::temp_dir(),
            realtime: None,
            wait: Wait::Block,
            net: Default::default(),
        };
        let net = Net::<Local>::open(&ctx, "t", SENDER_EMULATOR).unwrap();
        let name = format!("cosim/{}/test", ctx.run_id);
        let tx = net.tx(&name, Ports::ONE_TO_ONE, &[SENDER_EMULATOR]).unwrap();
        let rx = net.rx(&name, Ports::ONE_TO_ONE, &[SENDER_PLANT]).unwrap();
        let mut waits = Waits::default();
        let id = [SENDER_PLANT];
        // The frame of tick 4 arrives where tick 5 is due.
        tx.send(header(4, phase::PLANT_OUT, SENDER_PLANT, 9), &[Record::EMPTY]).unwrap();
        let mut used = false;
        let exp = Expect { tick: 5, phase: phase::PLANT_OUT, senders: &id };
        let e = recv_frames(&ctx, "me", SENDER_EMULATOR, &rx, exp, 9, &mut waits, |_, _, _| {
            used = true;
            Ok(())
        })
        .unwrap_err();
        assert!(e.message.contains("sent tick 4 phase 1 when tick 5 phase 1 was due; frame rejected"), "{e}");
        assert_eq!((e.kind, e.tick), (crate::failure::FailureKind::Other, Some(5)));
        assert!(!used);
        // The right tick from the wrong sender, and another scenario, are refused too.
        tx.send(header(5, phase::PLANT_OUT, SENDER_EMULATOR, 9), &[]).unwrap();
        let exp = Expect { tick: 5, phase: phase::PLANT_OUT, senders: &id };
        let e = recv_frames(&ctx, "me", SENDER_EMULATOR, &rx, exp, 9, &mut waits, |_, _, _| Ok(())).unwrap_err();
        assert!(e.message.contains("was not expected"), "{e}");
        tx.send(header(5, phase::PLANT_OUT, SENDER_PLANT, 8), &[]).unwrap();
        let exp = Expect { tick: 5, phase: phase::PLANT_OUT, senders: &id };
        let e = recv_frames(&ctx, "me", SENDER_EMULATOR, &rx, exp, 9, &mut waits, |_, _, _| Ok(())).unwrap_err();
        assert!(e.message.contains("another scenario"), "{e}");
    }
}
