//! One link's state: its random streams, the loss chain, the correlated
//! draws, the queue, the last delivery (for no-reorder), its counters and
//! delivered delays. A message's fate is decided when it is sent.

use crate::delay::{Correlated, ticks_at_or_after};
use crate::loss::LossState;
use crate::model::LinkSpec;
use crate::queue::Transmitter;
use crate::rng::Rng;
use crate::stats::DelayCounts;

/// Why a message was not delivered.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum DropCause {
    /// The loss model or a DoS window's loss.
    Loss,
    /// Sent or due in an outage.
    Outage,
    /// The link's queue was full (tail drop).
    Queue,
    /// Corrupted, and caught by the receiver's checksum.
    Corrupt,
}

/// Counters of a link. Always: sent + duplicated = delivered +
/// dropped_loss + dropped_outage + dropped_queue + dropped_corrupt +
/// in_flight.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct Counters {
    pub sent: u64,
    pub delivered: u64,
    pub dropped_loss: u64,
    pub dropped_outage: u64,
    pub in_flight: u64,
    pub dropped_queue: u64,
    pub dropped_corrupt: u64,
    /// Copies made by `duplicate` (each has its own fate).
    pub duplicated: u64,
    /// Messages with a bit flipped (dropped or, if the link says so,
    /// delivered).
    pub corrupted: u64,
    /// Delivered messages that arrived before one sent earlier on the link.
    pub reordered: u64,
    /// Messages an attack changed (bias, scaling, replay, freezing).
    pub tampered: u64,
}

impl Counters {
    pub fn balanced(&self) -> bool {
        self.sent + self.duplicated
            == self.delivered
                + self.dropped_loss
                + self.dropped_outage
                + self.dropped_queue
                + self.dropped_corrupt
                + self.in_flight
    }
}

/// A message's fate: the tick it is delivered at or why it is dropped,
/// and the bit to flip in it if it is delivered corrupted.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Fate {
    pub at: Result<u64, DropCause>,
    pub corrupt_bit: Option<u32>,
}

#[derive(Debug, Clone)]
pub struct Link {
    pub spec: LinkSpec,
    rng: Rng,
    loss: LossState,
    delay_cor: Correlated,
    dup_cor: Correlated,
    corrupt_cor: Correlated,
    reorder_cor: Correlated,
    /// Messages sent with their delay since the last reordered one.
    reorder_count: u64,
    last_deliver_tick: u64,
    /// The latest delivery tick of a message sent so far.
    latest_at: u64,
    pub counters: Counters,
    pub delays: DelayCounts,
}

impl Link {
    pub fn new(spec: LinkSpec, seed: u64, stream: u64) -> Link {
        Link {
            spec,
            rng: Rng::new(seed, stream),
            loss: LossState::default(),
            delay_cor: Correlated::default(),
            dup_cor: Correlated::default(),
            corrupt_cor: Correlated::default(),
            reorder_cor: Correlated::default(),
            reorder_count: 0,
            last_deliver_tick: 0,
            latest_at: 0,
            counters: Counters::default(),
            delays: DelayCounts::default(),
        }
    }

    /// Whether the next message is duplicated (netem draws this first).
    pub(crate) fn duplicates(&mut self) -> bool {
        let c = self.spec.duplicate;
        c.is_on() && self.dup_cor.draw(&mut self.rng, c.correlation) < c.p
    }

    /// The fate of a message (or a copy) sent at `tick`. The random draws
    /// are made in a fixed order whatever the outcome (loss, corruption,
    /// reordering, delay, DoS windows), so one message's fate never shifts
    /// another's draws.
    /// `survives(bit)`: whether the message, with that bit flipped, passes
    /// the receiver's frame check (asked only of a message delivered
    /// corrupted).
    /// `queue`: the link's bottleneck (its own, or one it shares).
    pub(crate) fn send(
        &mut self,
        tick: u64,
        tick_s: f64,
        copy: bool,
        queue: Option<&mut Transmitter>,
        survives: &dyn Fn(u32) -> bool,
    ) -> Fate {
        if copy {
            self.counters.duplicated += 1;
        } else {
            self.counters.sent += 1;
        }
        let lost = self.loss.lost(&self.spec.loss, &mut self.rng);
        let corrupt = self.spec.corrupt.chance;
        let corrupt_bit = if corrupt.is_on() {
            let hit = self.corrupt_cor.draw(&mut self.rng, corrupt.correlation) < corrupt.p;
            let bit = (self.rng.next_u64() >> 32) as u32;
            hit.then_some(bit)
        } else {
            None
        };
        let reorder = self.spec.reorder;
        let at_once = reorder.chance.is_on()
            && self.reorder_count >= reorder.gap as u64
            && self.reorder_cor.draw(&mut self.rng, reorder.chance.correlation) < reorder.chance.p;
        let (mut delay_s, trace_lost) = match &self.spec.delay_trace {
            None => (self.spec.delay.draw_s(&mut self.rng, &mut self.delay_cor), false),
            Some(trace) => match trace.at(tick as f64 * tick_s) {
                Some(d) => (d, false),
                None => (0.0, true),
            },
        };
        let mut dos_lost = false;
        for d in &self.spec.dos {
            if d.window.contains(tick) {
                delay_s += d.extra_delay_s;
                if d.extra_loss_p > 0.0 {
                    dos_lost |= self.rng.uniform() < d.extra_loss_p;
                }
            }
        }
        let outage = |w: &crate::window::Window, t: u64| w.contains(t);
        let drop = |c: DropCause| Fate { at: Err(c), corrupt_bit: None };
        let fate = if self.spec.outages.iter().any(|w| outage(w, tick)) {
            drop(DropCause::Outage)
        } else if lost || dos_lost || trace_lost {
            drop(DropCause::Loss)
        } else if self.spec.held_limit.is_some_and(|n| self.counters.in_flight >= n as u64) {
            // netem's limit: the qdisc holds every packet until it is sent.
            drop(DropCause::Queue)
        } else {
            // netem sends a reordered message at once, ahead of its queue.
            let mut at = if at_once {
                self.reorder_count = 0;
                Some(tick)
            } else {
                self.reorder_count += 1;
                match (&self.spec.rate, queue) {
                    (Some(rate), Some(queue)) => {
                        let t_s = tick as f64 * tick_s;
                        queue
                            .send(rate, t_s, tick_s, self.spec.message_bytes)
                            .map(|gone_s| tick + ticks_at_or_after(gone_s - t_s + delay_s, tick_s))
                    }
                    _ => Some(tick + ticks_at_or_after(delay_s, tick_s)),
                }
            };
            if self.spec.delay.no_reorder {
                at = at.map(|a| a.max(self.last_deliver_tick));
            }
            match at {
                None => drop(DropCause::Queue),
                Some(a) if self.spec.outages.iter().any(|w| outage(w, a)) => drop(DropCause::Outage),
                Some(_) if corrupt_bit.is_some_and(|b| !self.spec.corrupt.deliver || !survives(b)) => {
                    drop(DropCause::Corrupt)
                }
                Some(a) => Fate { at: Ok(a), corrupt_bit },
            }
        };
        if corrupt_bit.is_some() && !matches!(fate.at, Err(DropCause::Loss | DropCause::Outage | DropCause::Queue)) {
            self.counters.corrupted += 1;
        }
        match fate.at {
            Ok(at) => {
                if at < self.latest_at {
                    self.counters.reordered += 1;
                }
                self.latest_at = self.latest_at.max(at);
                self.last_deliver_tick = at;
                self.counters.in_flight += 1;
            }
            Err(DropCause::Loss) => self.counters.dropped_loss += 1,
            Err(DropCause::Outage) => self.counters.dropped_outage += 1,
            Err(DropCause::Queue) => self.counters.dropped_queue += 1,
            Err(DropCause::Corrupt) => self.counters.dropped_corrupt += 1,
        }
        fate
    }

    pub(crate) fn mark_delivered(&mut self, delay_ticks: u64) {
        self.counters.in_flight -= 1;
        self.counters.delivered += 1;
        self.delays.record(delay_ticks);
    }
}
