//! The delivery queue over all links: messages come out in (delivery
//! tick, sequence) order. A ring of per-tick buckets holds what is due
//! within the ring's span (a message is appended to its tick's bucket, in
//! sequence order by construction); what is due later waits in a heap,
//! and what is due at a tick already delivered waits for the next call.
//! Buckets keep their capacity, so a run in its steady state allocates
//! nothing per message.

use crate::envelope::Envelope;
use std::cmp::Reverse;
use std::collections::BinaryHeap;

/// Hashing for the far queue's sequence numbers: unique, increasing
/// integers, spread by a multiplication (Fibonacci hashing) instead of
/// SipHash, which guards against keys an adversary picks.
#[derive(Default, Clone, Copy)]
struct SeqHasher(u64);

impl std::hash::Hasher for SeqHasher {
    fn finish(&self) -> u64 {
        self.0
    }
    fn write(&mut self, bytes: &[u8]) {
        for &b in bytes {
            self.0 = (self.0.rotate_left(8) ^ b as u64).wrapping_mul(0x9E37_79B9_7F4A_7C15);
        }
    }
    fn write_u64(&mut self, k: u64) {
        self.0 = k.wrapping_mul(0x9E37_79B9_7F4A_7C15);
    }
}

type SeqHash = std::hash::BuildHasherDefault<SeqHasher>;

pub(crate) struct Calendar<P> {
    /// buckets[t & mask]: what is due at tick t, for base <= t < base + span.
    buckets: Vec<Vec<Envelope<P>>>,
    mask: u64,
    /// The next tick to deliver.
    base: u64,
    /// Due at a tick before `base` (sent after that tick was delivered).
    late: Vec<Envelope<P>>,
    /// Due at or after base + span.
    far: BinaryHeap<Reverse<(u64, u64)>>,
    far_pending: std::collections::HashMap<u64, Envelope<P>, SeqHash>,
}

impl<P> Calendar<P> {
    /// A ring of at least `span_ticks` buckets (a power of two).
    pub(crate) fn new(span_ticks: u64) -> Calendar<P> {
        let span = span_ticks.clamp(64, 1 << 16).next_power_of_two();
        Calendar {
            buckets: (0..span).map(|_| Vec::new()).collect(),
            mask: span - 1,
            base: 0,
            late: Vec::new(),
            far: BinaryHeap::new(),
            far_pending: Default::default(),
        }
    }

    fn span(&self) -> u64 {
        self.mask + 1
    }

    pub(crate) fn push(&mut self, env: Envelope<P>) {
        let at = env.deliver_tick;
        if at < self.base {
            self.late.push(env);
        } else if at - self.base < self.span() {
            self.buckets[(at & self.mask) as usize].push(env);
        } else {
            self.far.push(Reverse((at, env.seq)));
            self.far_pending.insert(env.seq, env);
        }
    }

    fn far_due_at(&self, t: u64) -> bool {
        self.far.peek().is_some_and(|&Reverse((at, _))| at == t)
    }

    fn pop_far(&mut self) -> Envelope<P> {
        let Reverse((_, seq)) = self.far.pop().expect("a far message");
        self.far_pending.remove(&seq).expect("queued message")
    }

    /// Everything due at or before `tick`, in (delivery tick, sequence)
    /// order, handed to `each`.
    pub(crate) fn drain_due(&mut self, tick: u64, mut each: impl FnMut(Envelope<P>)) {
        if !self.late.is_empty() {
            self.late.sort_by_key(|e| (e.deliver_tick, e.seq));
            self.late.drain(..).for_each(&mut each);
        }
        if tick < self.base {
            return;
        }
        let stop = tick.min(self.base + self.span() - 1);
        for t in self.base..=stop {
            let i = (t & self.mask) as usize;
            if !self.far_due_at(t) {
                self.buckets[i].drain(..).for_each(&mut each);
                continue;
            }
            // Merge the bucket's and the far queue's messages of tick t by sequence.
            let mut bucket = std::mem::take(&mut self.buckets[i]);
            let mut from_bucket = bucket.drain(..).peekable();
            loop {
                let far_seq = self.far.peek().filter(|&&Reverse((at, _))| at == t).map(|&Reverse((_, s))| s);
                match (from_bucket.peek().map(|e| e.seq), far_seq) {
                    (Some(b), Some(f)) if f < b => each(self.pop_far()),
                    (Some(_), _) => each(from_bucket.next().expect("peeked")),
                    (None, Some(_)) => each(self.pop_far()),
                    (None, None) => break,
                }
            }
            drop(from_bucket);
            self.buckets[i] = bucket;
        }
        self.base = stop + 1;
        if tick >= self.base {
            // Beyond the ring's span: the ring is empty, the rest is far.
            while self.far.peek().is_some_and(|&Reverse((at, _))| at <= tick) {
                let env = self.pop_far();
                each(env);
            }
            self.base = tick.saturating_add(1);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::rng::Rng;

    fn env(seq: u64, sent: u64, at: u64) -> Envelope<u64> {
        Envelope {
            link: 0,
            seq,
            sample_tick: sent,
            sent_tick: sent,
            deliver_tick: at,
            corrupt_bit: None,
            copy: false,
            payload: seq,
        }
    }

    /// Against a sorted reference: near, far and late messages, ticks
    /// delivered twice, and a jump past the ring.
    #[test]
    fn delivers_in_tick_then_sequence_order() {
        let mut rng = Rng::new(3, 0);
        let mut cal: Calendar<u64> = Calendar::new(64);
        let mut sent: Vec<(u64, u64)> = vec![];
        let mut got: Vec<(u64, u64)> = vec![];
        let mut seq = 0;
        for k in 0..5000u64 {
            for _ in 0..(rng.next_u64() % 4) {
                let u = rng.uniform();
                // Mostly near, some far (beyond the 64-tick ring), some due now.
                let d = if u < 0.1 {
                    0
                } else if u < 0.8 {
                    (u * 50.0) as u64
                } else {
                    (u * 500.0) as u64
                };
                cal.push(env(seq, k, k + d));
                sent.push((k + d, seq));
                seq += 1;
            }
            cal.drain_due(k, |e| got.push((e.deliver_tick, e.seq)));
            // A second delivery in the same tick, after messages due at once.
            if k % 7 == 0 {
                cal.push(env(seq, k, k));
                sent.push((k, seq));
                seq += 1;
                cal.drain_due(k, |e| got.push((e.deliver_tick, e.seq)));
            }
        }
        cal.drain_due(u64::MAX, |e| got.push((e.deliver_tick, e.seq)));
        sent.sort();
        assert_eq!(got, sent);
    }
}
