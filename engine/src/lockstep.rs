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

mod clock;
mod controller;
mod emulator;
mod modbus;
mod plant;
mod pmu;

pub use clock::Clock;
pub use controller::{run_controller, run_controller_with};
pub use emulator::run_emulator;
pub use plant::run_plant;

use crate::error::Error;
use crate::failure::{Failure, FailureKind};
use crate::multi::{Ctx, Wait, check_orchestrator, header, stop_requested};
pub use crate::peers::sender_name;
use crate::roles::{Flow, Frame, Role};
use crate::schedule::{Action, Party, Phase, Plan};
use crate::setup::Setup;
use crate::transport::{Net, PeerWatch, Rx, Tx};
use iceoryx2::service::Service;
use shared_types::services::Ports;
use shared_types::{FrameHeader, Record, SENDER_EMULATOR, SENDER_PLANT, phase};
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
    /// The same, by the phase of the frames waited for (index: the wire
    /// phase number), so a report shows where each wake-up goes.
    pub by_phase: [u64; 9],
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

/// The stop of a participant whose peer died (on this host) or was lost
/// over zenoh (the lost one named by its id).
fn dead_peer(watch: &PeerWatch, tick: u64, message: String) -> Failure {
    match watch.lost() {
        Some(id) => Failure::new(FailureKind::PeerLost, Some(tick), message).with_peer(id),
        None => Failure::new(FailureKind::PeerDied, Some(tick), message),
    }
}

/// Stop every other participant: the STOP frame reaches the direct
/// receivers, the stop file everyone else within one wait slice.
fn announce_stop(ctx: &Ctx, me: &str, tick: u64, sender: u32, digest: u64, txs: &[&Tx]) {
    let p = stop_file(&ctx.run_id);
    if !p.exists() {
        let _ = std::fs::write(&p, format!("{me} {tick}\n"));
    }
    for tx in txs {
        let _ = tx.send(header(tick, phase::STOP, sender, digest), &[]);
    }
}

/// The checks every received frame passes, whatever is due: a STOP frame
/// ends the wait (this participant follows it), a frame of another
/// scenario or whose record count disagrees with its payload is refused.
pub(crate) fn check_frame(me: &str, tick: u64, h: &FrameHeader, recs: &[Record], digest: u64) -> Result<(), Error> {
    if h.phase == phase::STOP {
        return Err(Error::Rejected(format!(
            "{me}: {} stopped the run at tick {} (I was at tick {tick})",
            sender_name(h.sender),
            h.tick
        )));
    }
    if h.digest != digest {
        return Err(Error::Rejected(format!(
            "{me}: {} runs another scenario (digest {:016x}, mine {digest:016x})",
            sender_name(h.sender),
            h.digest
        )));
    }
    if h.n_records as usize != recs.len() {
        return Err(Error::Rejected(format!(
            "{me}: {}'s frame of tick {} says {} records and holds {}",
            sender_name(h.sender),
            h.tick,
            h.n_records,
            recs.len()
        )));
    }
    Ok(())
}

/// Receive the frames `exp` names, handing each frame's records to `on`
/// (in place, in shared memory: nothing is copied), in whatever order
/// they come. `then`: the takes that follow this one with no send
/// between (their services and senders): a sleep lasts until their
/// frames are in too, so the set costs one wake-up.
#[allow(clippy::too_many_arguments)]
fn recv_frames(
    ctx: &Ctx,
    me: &str,
    my_id: u32,
    rx: &Rx,
    then: &[(&Rx, &[u32])],
    exp: Expect,
    digest: u64,
    waits: &mut Waits,
    mut on: impl FnMut(usize, &FrameHeader, &[Record]) -> Result<(), Error>,
) -> Result<(), Failure> {
    check_orchestrator(me, exp.tick)
        .map_err(|m| Failure::new(FailureKind::OrchestratorGone, Some(exp.tick), m.to_string()))?;
    let n = exp.senders.len();
    let (tick, ph) = (exp.tick, exp.phase);
    let mut have: u128 = 0;
    let mut count = 0;
    let start = Instant::now();
    let mut last_check = start;
    let mut noted = false;
    // A peer's STOP frame: this participant follows it (the peer's id).
    let mut followed = false;
    let mut stop_from = (0, 0);
    let result = loop {
        // Take everything that is ready before sleeping again.
        while count < n {
            let took = rx
                .take(&mut |h: &FrameHeader, recs: &[Record]| {
                    followed = h.phase == phase::STOP;
                    stop_from = (h.sender, h.tick);
                    let i = exp.senders.iter().position(|&s| s == h.sender);
                    if i.is_some() || followed {
                        check_frame(me, tick, h, recs, digest)?;
                    }
                    let i = i.ok_or_else(|| {
                        Error::Rejected(format!(
                            "{me}: a frame from {} (tick {} phase {}) on {} was not expected; rejected",
                            sender_name(h.sender),
                            h.tick,
                            h.phase,
                            rx.name
                        ))
                    })?;
                    if h.tick != tick || h.phase != ph || have & (1 << i) != 0 {
                        return Err(Error::Rejected(format!(
                            "{me}: {} sent tick {} phase {} when tick {tick} phase {ph} was due; frame rejected",
                            sender_name(h.sender),
                            h.tick,
                            h.phase
                        )));
                    }
                    on(i, h, recs)?;
                    have |= 1 << i;
                    count += 1;
                    Ok(())
                })
                .map_err(|e| {
                    let e = e.to_string();
                    let m = if e.starts_with(me) { e } else { format!("{me}: {e}") };
                    if followed {
                        let mut f = Failure::new(FailureKind::FollowedStop, Some(tick), m).with_peer(stop_from.0);
                        f.peer_tick = Some(stop_from.1);
                        f
                    } else {
                        Failure::new(FailureKind::Other, Some(tick), m)
                    }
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
            check_orchestrator(me, tick)
                .map_err(|m| Failure::new(FailureKind::OrchestratorGone, Some(tick), m.to_string()))?;
            let dead = rx.watch.dead();
            if !dead.is_empty() {
                let m = format!("{me}: waiting for {} at tick {tick}: {} died", sender_name(missing), dead.join(", "));
                break Err(dead_peer(&rx.watch, tick, m));
            }
        }
        // A wake-up may be spurious: loop and look again, deadline by elapsed time.
        let left = (limit - waited).min(Duration::from_millis(100));
        waits.blocked += 1;
        waits.by_phase[(ph as usize).min(8)] += 1;
        // Only the last frame awaited wakes this participant (counted wake-ups).
        let mut due = [0u32; 128];
        let mut m = 0;
        for i in (0..n).filter(|&i| have & (1 << i) == 0) {
            due[m] = exp.senders[i];
            m += 1;
        }
        rx.wait_all(&due[..m], then, left)
            .map_err(|e| Failure::new(FailureKind::Other, Some(tick), format!("{me}: {e}")))?;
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
fn barrier<S: Service + 'static>(ctx: &Ctx, net: &Net<S>, me: &str, txs: &[&Tx]) -> Result<(), Failure> {
    net.ready().map_err(|e| Error::Rejected(format!("{me}: {e}")))?;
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
            check_orchestrator(me, 0)
                .map_err(|m| Failure::new(FailureKind::OrchestratorGone, Some(0), m.to_string()))?;
            let dead = net.watch().dead();
            if !dead.is_empty() {
                let m = format!("{me}: while connecting (before tick 0): {} died", dead.join(", "));
                return Err(dead_peer(net.watch(), 0, m));
            }
            if let Ok(t) = std::fs::read_to_string(stop_file(&ctx.run_id)) {
                return Err(Failure::new(FailureKind::FollowedStop, Some(0), stop_file_message(me, &t, None)));
            }
        }
        if start.elapsed() > limit {
            let missing: Vec<&str> = txs.iter().filter(|t| !t.connected()).map(|t| t.name.as_str()).collect();
            let m = format!("{me}: nobody connected to {} within {limit:?}", missing.join(", "));
            return Err(Failure::new(FailureKind::NeverJoined, Some(0), m));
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

/// The name of a wire phase in reports (docs/protocol.md's names).
pub fn phase_name(wire: u32) -> &'static str {
    match wire {
        phase::PLANT_OUT => "PLANT_OUT",
        phase::DELIVER_A => "DELIVER_A",
        phase::COMMANDS => "COMMANDS",
        phase::DELIVER_B => "DELIVER_B",
        phase::INPUTS => "INPUTS",
        phase::REFERENCES => "REFERENCES",
        _ => "OTHER",
    }
}

/// Write this participant's wait and wake-up counts (summed by `cosim
/// run`): "blocked voluntary involuntary", then the blocked waits by
/// phase ("PLANT_OUT=n ...", the phases it waited in).
fn write_waits(ctx: &Ctx, id: u32, waits: &Waits, switches_at_start: (u64, u64)) {
    let (v, n) = context_switches();
    let by: Vec<String> = (0..9u32)
        .filter(|&p| waits.by_phase[p as usize] > 0)
        .map(|p| format!("{}={}", phase_name(p), waits.by_phase[p as usize]))
        .collect();
    let text = format!(
        "{} {} {}\n{}\n",
        waits.blocked,
        v.saturating_sub(switches_at_start.0),
        n.saturating_sub(switches_at_start.1),
        by.join(" ")
    );
    let _ = std::fs::write(ctx.out.join(format!("waits_{id}.txt")), text);
}

/// Where each of a participant's frames goes and comes from: its phases'
/// publishers (to one receiver, or to all) and subscribers.
pub(crate) struct Wiring {
    tx: Vec<(Phase, Option<Party>, usize)>,
    txs: Vec<Tx>,
    rx: Vec<(Phase, usize)>,
    rxs: Vec<Rx>,
}

impl Wiring {
    pub(crate) fn new() -> Wiring {
        Wiring { tx: Vec::new(), txs: Vec::new(), rx: Vec::new(), rxs: Vec::new() }
    }

    /// `phases`' frames to `to` (None: to everyone) leave through `tx`.
    pub(crate) fn add_tx(&mut self, phases: &[Phase], to: Option<Party>, tx: Tx) {
        self.txs.push(tx);
        self.tx.extend(phases.iter().map(|&p| (p, to, self.txs.len() - 1)));
    }

    /// `phases`' frames come in through `rx`.
    pub(crate) fn add_rx(&mut self, phases: &[Phase], rx: Rx) {
        self.rxs.push(rx);
        self.rx.extend(phases.iter().map(|&p| (p, self.rxs.len() - 1)));
    }

    fn tx(&self, phase: Phase, to: Party) -> Result<&Tx, Error> {
        self.tx
            .iter()
            .find(|(p, t, _)| *p == phase && t.is_none_or(|t| t == to))
            .map(|&(_, _, i)| &self.txs[i])
            .ok_or_else(|| Error::Rejected(format!("no publisher for {phase:?} frames to {to:?}")))
    }

    fn rx(&self, phase: Phase) -> Result<&Rx, Error> {
        self.rx
            .iter()
            .find(|(p, _)| *p == phase)
            .map(|&(_, i)| &self.rxs[i])
            .ok_or_else(|| Error::Rejected(format!("no subscriber for {phase:?} frames")))
    }

    /// Every publisher (the barrier waits for their receivers; a stop is
    /// announced on each).
    pub(crate) fn publishers(&self) -> Vec<&Tx> {
        self.txs.iter().collect()
    }
}

/// A participant of the lockstep: its role, and what its process does
/// around the role's steps (files, live injections).
pub(crate) trait Participant {
    fn role(&mut self) -> &mut dyn Role;
    /// Before tick k's first step.
    fn begin_tick(&mut self, _k: u64) -> Result<(), Failure> {
        Ok(())
    }
    /// Right after this participant's frame of `phase` at k is out.
    fn sent(&mut self, _k: u64, _phase: Phase) -> Result<(), Failure> {
        Ok(())
    }
    /// After tick k's last step (the role's end of tick included).
    fn end_tick(&mut self, k: u64) -> Result<(), Failure> {
        match self.role().end_tick(k).map_err(|m| Failure::new(FailureKind::Other, Some(k), m.to_string()))? {
            Flow::Continue => Ok(()),
            Flow::Diverged(why) => Err(Failure::new(FailureKind::Other, Some(k), why)),
        }
    }
}

/// What a lockstep participant keeps of its run: its waits and latency
/// series, and the tick it was at.
#[derive(Default)]
pub(crate) struct Drive {
    pub waits: Waits,
    pub latency: crate::latency::Recorder,
    /// The tick this participant was at (when it stopped: its STOP frame
    /// names it, so peers and the failure report name the real tick).
    pub at: u64,
}

/// Run `p` through every tick of its `plan`: send its frames, take the
/// frames sent to it (every frame checked), pace the plant's ticks when
/// `clock` is paced.
#[allow(clippy::too_many_arguments)]
pub(crate) fn drive(
    setup: &Setup,
    ctx: &Ctx,
    me: &str,
    my_id: u32,
    plan: &Plan,
    wiring: &Wiring,
    p: &mut dyn Participant,
    clock: &mut Clock,
    d: &mut Drive,
) -> Result<(), Failure> {
    let digest = setup.digest64;
    let mut frame = Frame::default();
    for k in 0..=setup.n_ticks {
        d.at = k;
        p.begin_tick(k)?;
        let mut sent_at = Instant::now();
        let actions = plan.tick(k);
        for (i, action) in actions.iter().enumerate() {
            match action {
                Action::Send(step) => {
                    frame.clear();
                    p.role()
                        .send(k, *step, &mut frame)
                        .map_err(|m| Failure::new(FailureKind::Other, Some(k), m.to_string()))?;
                    if let Clock::Paced(rt) = clock {
                        rt.start_tick(ctx, me, k)?;
                    }
                    let h = FrameHeader { compute_ns: frame.compute_ns, ..header(k, step.phase.wire(), my_id, digest) };
                    sent_at = Instant::now();
                    wiring.tx(step.phase, step.to)?.send(h, &frame.records)?;
                    p.sent(k, step.phase)?;
                }
                Action::Take { phase, senders } => {
                    let rx = wiring.rx(*phase)?;
                    match clock {
                        Clock::Paced(rt) if *phase == Phase::Inputs => {
                            rt.take_inputs(ctx, me, k, rx, digest, p.role(), &mut d.latency)?;
                        }
                        _ => {
                            let exp = Expect { tick: k, phase: phase.wire(), senders };
                            // The takes that follow with no send between: one sleep for all.
                            let mut then: [(&Rx, &[u32]); 3] = [(rx, &[]); 3];
                            let mut n_then = 0;
                            while n_then < then.len() && plan.joins_next(k, i + n_then) {
                                let Some(Action::Take { phase, senders }) = actions.get(i + n_then + 1) else { break };
                                then[n_then] = (wiring.rx(*phase)?, senders);
                                n_then += 1;
                            }
                            let then = &then[..n_then];
                            let role = p.role();
                            let mut last_compute_ns = 0;
                            recv_frames(ctx, me, my_id, rx, then, exp, digest, &mut d.waits, |_, h, recs| {
                                let from = Party::of_sender(h.sender)
                                    .ok_or_else(|| Error::Rejected(format!("no such sender {}", h.sender)))?;
                                last_compute_ns = h.compute_ns as u64;
                                role.take(k, *phase, from, recs, h.compute_ns)
                            })?;
                            if *phase == Phase::Inputs {
                                let loop_ns = sent_at.elapsed().as_nanos() as u64;
                                // The last controller to answer closed the loop: its
                                // compute time is the loop's; the rest is the transport
                                // and the waits (docs/network.md).
                                d.latency.record("loop_latency", "ns", loop_ns);
                                d.latency.record("loop_compute", "ns", last_compute_ns.min(loop_ns));
                                d.latency.record("loop_network", "ns", loop_ns.saturating_sub(last_compute_ns));
                            }
                        }
                    }
                    p.role()
                        .phase_done(k, *phase)
                        .map_err(|m| Failure::new(FailureKind::Other, Some(k), m.to_string()))?;
                }
            }
        }
        p.end_tick(k)?;
    }
    Ok(())
}

/// The bare-IPC floor for benchmarks: `rounds` ping-pong round trips
/// between two processes over the same kind of services, QoS and blocking
/// waits as the lockstep. The ping side returns the round-trip times.
pub fn ping_pong<S: Service + 'static>(ctx: &Ctx, ping: bool, rounds: u64) -> Result<Vec<Duration>, Error> {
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
                return Err(Error::Rejected(format!("{me}: stopped at round {k} on request")));
            }
            check_orchestrator(me, k)?;
        }
        if ping {
            let t = Instant::now();
            tx.send(header(k, phase::PLANT_OUT, my_id[0], 0), &rec)?;
            let exp = Expect { tick: k, phase: phase::INPUTS, senders: &peer_id };
            recv_frames(ctx, me, my_id[0], &rx, &[], exp, 0, &mut waits, |_, _, _| Ok(()))?;
            times.push(t.elapsed());
        } else {
            let exp = Expect { tick: k, phase: phase::PLANT_OUT, senders: &peer_id };
            recv_frames(ctx, me, my_id[0], &rx, &[], exp, 0, &mut waits, |_, _, _| Ok(()))?;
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
        let e = recv_frames(&ctx, "me", SENDER_EMULATOR, &rx, &[], exp, 9, &mut waits, |_, _, _| {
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
        let e = recv_frames(&ctx, "me", SENDER_EMULATOR, &rx, &[], exp, 9, &mut waits, |_, _, _| Ok(())).unwrap_err();
        assert!(e.message.contains("was not expected"), "{e}");
        tx.send(header(5, phase::PLANT_OUT, SENDER_PLANT, 8), &[]).unwrap();
        let exp = Expect { tick: 5, phase: phase::PLANT_OUT, senders: &id };
        let e = recv_frames(&ctx, "me", SENDER_EMULATOR, &rx, &[], exp, 9, &mut waits, |_, _, _| Ok(())).unwrap_err();
        assert!(e.message.contains("another scenario"), "{e}");
        drop((tx, rx, net));
        crate::multi::remove_run_files(&ctx.run_id);
    }
}
