//! The emulator: every link, and the delivery queue over all of them
//! (calendar.rs), ordered by (delivery tick, sequence): messages due at
//! the same tick come out in the order they were sent.

use crate::attack::{Attack, AttackState, Tamper};
use crate::calendar::Calendar;
pub use crate::envelope::Envelope;
use crate::link::{Counters, DropCause, Fate, Link};
use crate::model::{LinkError, LinkSpec};
use crate::queue::{FloodCounters, Transmitter};
use crate::rng::Rng;
use crate::stats::DelayCounts;

/// One entry of the delivery log (for determinism checks and debugging).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct LogEntry {
    pub link: usize,
    pub seq: u64,
    pub sent_tick: u64,
    pub fate: Result<u64, DropCause>,
}

/// The floods' random stream of a queue is its own (of its first link's
/// index), so a flood moves no draw of any link's messages.
const FLOOD_STREAM_SALT: u64 = 0xF100_D5EE_D000_0001;

pub struct Emulator<P> {
    links: Vec<Link>,
    /// The bottlenecks: each link with a rate has one, its own or shared.
    queues: Vec<Transmitter>,
    queue_of: Vec<Option<usize>>,
    tick_s: f64,
    seq: u64,
    queue: Calendar<P>,
    /// Flips a bit of a payload delivered corrupted; false when the result
    /// would fail the receiver's frame check (then it is dropped, counted
    /// as corrupt). By default the payload is left as it is.
    corruptor: fn(&mut P, u32) -> bool,
    /// Per link with attacks: their state (replay's history, freezes).
    attacks: Vec<Option<AttackState<P>>>,
    /// Applies an attack's change to a payload (by default: none).
    tamperer: fn(&mut P, Tamper),
    pub log: Option<Vec<LogEntry>>,
}

impl<P: Clone> Emulator<P> {
    /// Links get streams 0, 1, 2, ... of the scenario `seed`, in the order given.
    pub fn new(specs: Vec<LinkSpec>, seed: u64, tick_s: f64) -> Result<Emulator<P>, LinkError> {
        if !(tick_s.is_finite() && tick_s > 0.0) {
            return Err(LinkError::Tick(tick_s));
        }
        for s in &specs {
            s.validate()?;
        }
        // The ring spans twice the longest constant delay (and at least 64
        // ticks): jitter, queues and DoS windows beyond it use the far queue.
        let longest_s = specs.iter().map(|s| s.delay.base_s).fold(0.0, f64::max);
        let span = (2.0 * longest_s / tick_s).min(1e6) as u64 + 64;
        let attacks = specs.iter().map(|s| (!s.attacks.is_empty()).then(|| AttackState::new(&s.attacks))).collect();
        let (queues, queue_of) = bottlenecks(&specs, seed)?;
        let links = specs.into_iter().enumerate().map(|(i, s)| Link::new(s, seed, i as u64)).collect();
        Ok(Emulator {
            links,
            queues,
            queue_of,
            tick_s,
            seq: 0,
            queue: Calendar::new(span),
            corruptor: |_, _| true,
            attacks,
            tamperer: |_, _| {},
            log: None,
        })
    }

    /// How an attack changes a payload.
    pub fn with_tamperer(mut self, tamper: fn(&mut P, Tamper)) -> Self {
        self.tamperer = tamper;
        self
    }

    /// Start an attack on `link` (a live injection).
    pub fn add_attack(&mut self, link: usize, attack: Attack) {
        self.links[link].spec.attacks.push(attack);
        self.attacks[link].get_or_insert_with(|| AttackState::new(&[])).add(&attack);
    }
}

impl<P> Emulator<P> {
    /// How a payload delivered corrupted is corrupted (and checked).
    pub fn with_corruptor(mut self, corrupt: fn(&mut P, u32) -> bool) -> Self {
        self.corruptor = corrupt;
        self
    }

    /// Keep a log of every message's fate.
    pub fn with_log(mut self) -> Self {
        self.log = Some(Vec::new());
        self
    }

    pub fn n_links(&self) -> usize {
        self.links.len()
    }

    pub fn spec(&self, link: usize) -> &LinkSpec {
        &self.links[link].spec
    }

    /// Start a flood on `link`'s queue (a live injection; the link needs
    /// a rate). A flood of the same id already there is not added twice.
    pub fn add_flood(&mut self, link: usize, flood: crate::queue::Flood) {
        if let Some(q) = self.queue_of[link] {
            self.queues[q].add_flood(flood);
        }
    }

    /// End the floods in progress on `link`'s queue at `tick`; whether
    /// there was one.
    pub fn stop_floods(&mut self, link: usize, tick: u64) -> bool {
        self.queue_of[link].is_some_and(|q| self.queues[q].stop_floods(tick))
    }

    pub fn has_open_flood(&self, link: usize) -> bool {
        self.queue_of[link].is_some_and(|q| self.queues[q].has_open_flood())
    }

    pub fn spec_mut(&mut self, link: usize) -> &mut LinkSpec {
        &mut self.links[link].spec
    }

    pub fn counters(&self, link: usize) -> Counters {
        self.links[link].counters
    }

    /// The delays of what `link` delivered so far.
    pub fn delays(&self, link: usize) -> &DelayCounts {
        &self.links[link].delays
    }

    /// The packets of the floods in `link`'s queue so far.
    pub fn flood_counters(&self, link: usize) -> FloodCounters {
        self.queue_of[link].map(|q| self.queues[q].flood).unwrap_or_default()
    }

    pub fn tick_s(&self) -> f64 {
        self.tick_s
    }

    /// Move every message due at or before `tick` into `out`, in
    /// (delivery tick, sequence) order.
    pub fn deliver_due(&mut self, tick: u64, out: &mut Vec<Envelope<P>>) {
        let links = &mut self.links;
        self.queue.drain_due(tick, |env| {
            links[env.link].mark_delivered(env.deliver_tick - env.sent_tick);
            out.push(env);
        });
    }
}

impl<P: Clone> Emulator<P> {
    /// Send `payload` (sampled at `sample_tick`) on `link` at `tick`: the
    /// message's fate (a copy made by `duplicate` has its own, after it).
    pub fn send(&mut self, link: usize, tick: u64, sample_tick: u64, payload: P) -> Result<u64, DropCause> {
        let payload = match &mut self.attacks[link] {
            None => payload,
            Some(state) => {
                let l = &mut self.links[link];
                let (p, changed) = state.apply(&l.spec.attacks, tick, sample_tick, payload, self.tamperer);
                l.counters.tampered += changed as u64;
                p
            }
        };
        let copy = self.links[link].duplicates();
        let corrupt = self.corruptor;
        let survives = |bit: u32| corrupt(&mut payload.clone(), bit);
        let queue = self.queue_of[link];
        let fate = self.links[link].send(tick, self.tick_s, false, queue.map(|q| &mut self.queues[q]), &survives);
        if copy {
            let second = self.links[link].send(tick, self.tick_s, true, queue.map(|q| &mut self.queues[q]), &survives);
            self.queue(link, tick, sample_tick, fate, false, payload.clone());
            self.queue(link, tick, sample_tick, second, true, payload);
        } else {
            self.queue(link, tick, sample_tick, fate, false, payload);
        }
        fate.at
    }

    fn queue(&mut self, link: usize, tick: u64, sample_tick: u64, fate: Fate, copy: bool, mut payload: P) {
        let seq = self.seq;
        self.seq += 1;
        if let Some(log) = &mut self.log {
            log.push(LogEntry { link, seq, sent_tick: tick, fate: fate.at });
        }
        if let Ok(at) = fate.at {
            if let Some(bit) = fate.corrupt_bit {
                (self.corruptor)(&mut payload, bit);
            }
            let env = Envelope {
                link,
                seq,
                sample_tick,
                sent_tick: tick,
                deliver_tick: at,
                corrupt_bit: fate.corrupt_bit,
                copy,
                payload,
            };
            self.queue.push(env);
        }
    }
}

/// Check the links' bottlenecks (links sharing one agree on its rate and
/// limit) without building an emulator: for a set-up to refuse them
/// before anything runs.
pub fn check_bottlenecks(specs: &[LinkSpec]) -> Result<(), LinkError> {
    bottlenecks(specs, 0).map(|_| ())
}

/// The queues of the links with a rate: one per link, or one per
/// bottleneck name shared by its links (which must agree on the rate and
/// the limit), each with the floods of its links (once each, by id).
fn bottlenecks(specs: &[LinkSpec], seed: u64) -> Result<(Vec<Transmitter>, Vec<Option<usize>>), LinkError> {
    let mut queues: Vec<Transmitter> = Vec::new();
    let mut owner: Vec<usize> = Vec::new();
    let mut names: Vec<(String, usize)> = Vec::new();
    let mut queue_of = vec![None; specs.len()];
    for (l, s) in specs.iter().enumerate() {
        let Some(rate) = &s.rate else { continue };
        let shared = s.bottleneck.as_ref().and_then(|b| names.iter().find(|(n, _)| n == b).map(|&(_, q)| q));
        let q = match shared {
            Some(q) => {
                let first = &specs[owner[q]];
                let other = first.rate.as_ref().expect("a queue's link has a rate");
                if other.bits_per_s != rate.bits_per_s
                    || other.limit != rate.limit
                    || other.opportunities != rate.opportunities
                {
                    return Err(LinkError::Conflict {
                        link: s.name.clone(),
                        why: format!(
                            "shares bottleneck '{}' with {} but not its rate and limit (one queue has one of each)",
                            s.bottleneck.as_deref().unwrap_or(""),
                            first.name
                        ),
                    });
                }
                q
            }
            None => {
                queues.push(Transmitter::new(Rng::new(seed ^ FLOOD_STREAM_SALT, l as u64)));
                owner.push(l);
                if let Some(b) = &s.bottleneck {
                    names.push((b.clone(), queues.len() - 1));
                }
                queues.len() - 1
            }
        };
        for f in &s.floods {
            queues[q].add_flood(*f);
        }
        queue_of[l] = Some(q);
    }
    Ok((queues, queue_of))
}
