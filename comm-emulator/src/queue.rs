//! A link's bottleneck: serialization at a rate with a per-message
//! overhead (netem `rate RATE PACKETOVERHEAD`), a FIFO queue of `limit`
//! messages with tail drop, and floods, attackers' traffic that competes
//! for the same queue. Time is continuous (s); the emulator rounds the
//! arrival to its tick.

use crate::rng::Rng;
use crate::trace::{MAHIMAHI_MTU_BYTES, OpportunityTrace};
use crate::window::Window;
use std::collections::VecDeque;
use std::sync::Arc;

/// The bottleneck of a link.
#[derive(Debug, Clone, PartialEq)]
pub struct Rate {
    /// Capacity, bit/s (unused with `opportunities`).
    pub bits_per_s: f64,
    /// Bytes added to every message on the wire (netem's packet
    /// overhead: 28 for UDP over IPv4, 42 with Ethernet's header too).
    pub overhead_bytes: u32,
    /// Messages the queue holds, the one being sent included; a message
    /// that finds it full is dropped (tail drop).
    pub limit: u32,
    /// A Mahimahi trace's delivery opportunities in place of the constant
    /// rate: each drains up to 1504 bytes, a message leaving at the
    /// opportunity that drains its last byte.
    pub opportunities: Option<Arc<OpportunityTrace>>,
}

impl Rate {
    /// Time to put `bytes` (overhead excluded) on the wire, s.
    pub fn serialization_s(&self, bytes: u32) -> f64 {
        (bytes + self.overhead_bytes) as f64 * 8.0 / self.bits_per_s
    }
}

/// An attacker's traffic on a link while `window` lasts: packets of
/// `packet_bytes` (on the wire) at a mean `bits_per_s`, as a Poisson
/// stream (or evenly spaced), entering the same queue as the link's
/// messages. `id` names the flood: one flood on several links that share
/// a bottleneck enters its queue once.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Flood {
    pub id: u64,
    pub window: Window,
    pub bits_per_s: f64,
    pub packet_bytes: u32,
    pub poisson: bool,
}

/// Counts of a link's floods.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct FloodCounters {
    pub sent: u64,
    pub dropped_queue: u64,
}

/// The queue's state: when each message in it leaves the wire, the
/// floods' next packet, their random stream.
#[derive(Debug, Clone)]
pub(crate) struct Transmitter {
    /// Departure times of the messages (the link's and the floods') still
    /// queued or being sent, in order, s.
    departures: VecDeque<f64>,
    /// When the wire is free of everything queued so far, s.
    free_at_s: f64,
    /// With a Mahimahi trace: the opportunity in use and its bytes used.
    opportunity: u64,
    opportunity_used: u32,
    /// The floods entering this queue.
    pub(crate) floods: Vec<Flood>,
    /// The next flood packet's arrival, s, per flood (None: not started).
    next_flood_s: Vec<Option<f64>>,
    /// No flood acts before this time, s (a shortcut past idle calls).
    next_any_s: f64,
    rng: Rng,
    pub flood: FloodCounters,
}

impl Transmitter {
    pub(crate) fn new(rng: Rng) -> Transmitter {
        Transmitter {
            floods: Vec::new(),
            departures: VecDeque::new(),
            free_at_s: 0.0,
            opportunity: 0,
            opportunity_used: 0,
            next_flood_s: Vec::new(),
            next_any_s: f64::NEG_INFINITY,
            rng,
            flood: FloodCounters::default(),
        }
    }

    /// A flood entering this queue (once, by its id).
    pub(crate) fn add_flood(&mut self, flood: Flood) {
        if self.floods.iter().any(|f| f.id == flood.id) {
            return;
        }
        self.floods.push(flood);
        self.next_flood_s.push(None);
        self.next_any_s = f64::NEG_INFINITY;
    }

    /// End every flood in progress at `tick`; whether there was one.
    pub(crate) fn stop_floods(&mut self, tick: u64) -> bool {
        let mut any = false;
        for f in self.floods.iter_mut().filter(|f| f.window.to_tick == u64::MAX) {
            f.window.to_tick = tick.max(f.window.from_tick + 1);
            any = true;
        }
        self.next_any_s = f64::NEG_INFINITY;
        any
    }

    pub(crate) fn has_open_flood(&self) -> bool {
        self.floods.iter().any(|f| f.window.to_tick == u64::MAX)
    }

    /// Messages in the queue at `t_s` (sending or waiting).
    fn backlog(&mut self, t_s: f64) -> usize {
        while self.departures.front().is_some_and(|&d| d <= t_s) {
            self.departures.pop_front();
        }
        self.departures.len()
    }

    /// Enter a message of `bytes` on the wire at `t_s`: its departure
    /// time, s, or None when the queue is full.
    fn enter(&mut self, rate: &Rate, t_s: f64, bytes: u32) -> Option<f64> {
        let backlog = self.backlog(t_s);
        if backlog >= rate.limit as usize {
            return None;
        }
        let done = match &rate.opportunities {
            None => self.free_at_s.max(t_s) + bytes as f64 * 8.0 / rate.bits_per_s,
            Some(trace) => self.drain(trace, t_s, backlog == 0, bytes)?,
        };
        self.free_at_s = done;
        self.departures.push_back(done);
        Some(done)
    }

    /// The time a message of `bytes` entering at `t_s` leaves through a
    /// Mahimahi trace's opportunities (mahimahi's byte accounting: an
    /// opportunity drains up to 1504 bytes of the queue's head, a message
    /// may span several); None past the end of a trace that does not loop.
    /// An idle queue wastes the opportunities before `t_s`.
    fn drain(&mut self, trace: &OpportunityTrace, t_s: f64, idle: bool, bytes: u32) -> Option<f64> {
        if idle && trace.time_s(self.opportunity).is_some_and(|o| o < t_s) {
            self.opportunity = first_at_or_after(trace, t_s);
            self.opportunity_used = 0;
        }
        let mut left = bytes;
        loop {
            let time = trace.time_s(self.opportunity)?;
            let room = MAHIMAHI_MTU_BYTES - self.opportunity_used;
            if left <= room {
                self.opportunity_used += left;
                return Some(time.max(t_s));
            }
            left -= room;
            self.opportunity += 1;
            self.opportunity_used = 0;
        }
    }

    /// Bring the floods' packets up to `t_s` into the queue, in time order.
    fn flood_until(&mut self, rate: &Rate, t_s: f64, tick_s: f64) {
        if t_s <= self.next_any_s {
            return;
        }
        loop {
            // The earliest pending flood packet before t_s.
            let mut next: Option<(usize, f64)> = None;
            for i in 0..self.floods.len() {
                let f = self.floods[i];
                let from_s = f.window.from_tick as f64 * tick_s;
                let to_s = f.window.to_tick as f64 * tick_s;
                if self.next_flood_s[i].is_none() && t_s >= from_s {
                    self.next_flood_s[i] = Some(from_s + self.gap_s(&f));
                }
                let Some(a) = self.next_flood_s[i] else { continue };
                if a >= to_s {
                    continue;
                }
                if a < t_s && next.is_none_or(|(_, b)| a < b) {
                    next = Some((i, a));
                }
            }
            let Some((i, a)) = next else {
                // Nothing before t_s: the earliest packet still to come
                // (or a window still to open) bounds the next call's work.
                self.next_any_s = self.earliest_pending_s(tick_s);
                return;
            };
            self.flood.sent += 1;
            let f = self.floods[i];
            if self.enter(rate, a, f.packet_bytes).is_none() {
                self.flood.dropped_queue += 1;
            }
            let gap = self.gap_s(&f);
            self.next_flood_s[i] = Some(a + gap);
        }
    }

    /// A bound below which no flood acts (a call at t_s <= it has nothing
    /// to do): the next packet's time, or just before a window not yet
    /// open (infinite when every flood is over).
    fn earliest_pending_s(&self, tick_s: f64) -> f64 {
        let mut t = f64::INFINITY;
        for (i, f) in self.floods.iter().enumerate() {
            let to_s = f.window.to_tick as f64 * tick_s;
            let next = match self.next_flood_s[i] {
                Some(a) if a < to_s => a,
                Some(_) => continue,
                // A window opens at from_s itself (t_s >= from_s).
                None => (f.window.from_tick as f64 * tick_s).next_down(),
            };
            t = t.min(next);
        }
        t
    }

    /// Time to a flood's next packet, s.
    fn gap_s(&mut self, f: &Flood) -> f64 {
        let mean = f.packet_bytes as f64 * 8.0 / f.bits_per_s;
        if f.poisson { -mean * self.rng.uniform().ln() } else { mean }
    }

    /// A message of `bytes` sent at `t_s`, after the floods' packets before
    /// it: its departure time, s, or None when the queue is full.
    /// (`bytes` before the rate's overhead.)
    pub(crate) fn send(&mut self, rate: &Rate, t_s: f64, tick_s: f64, bytes: u32) -> Option<f64> {
        if !self.floods.is_empty() {
            self.flood_until(rate, t_s, tick_s);
        }
        self.enter(rate, t_s, bytes + rate.overhead_bytes)
    }
}

/// The first opportunity at or after `t_s` (counted over the loops).
fn first_at_or_after(trace: &OpportunityTrace, t_s: f64) -> u64 {
    let period = trace.period_ms();
    let t_ms = t_s * 1e3;
    let lap = (t_ms / period as f64).floor().max(0.0) as u64;
    let within = t_ms - (lap * period) as f64;
    let i = trace.ms.partition_point(|&m| (m as f64) < within - 1e-9) as u64;
    lap * trace.ms.len() as u64 + i
}
