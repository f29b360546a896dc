//! Data-integrity attacks on a link: an attacker on the path rewrites
//! what the link carries while a window lasts, before the channel acts on
//! it. Bias adds an offset and scaling multiplies the chosen values;
//! replay sends, in place of each message, the one sent `lag` ticks
//! earlier on the link, stamped as fresh; freezing sends the first
//! message of the window again and again, stamped as fresh. What a value
//! or a stamp is belongs to the payload: the emulator's tamperer applies
//! a [`Tamper`] to it.

use crate::window::Window;
use std::collections::VecDeque;

#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Tampering {
    Bias { offset: f64 },
    Scale { factor: f64 },
    Replay { lag_ticks: u64 },
    Freeze,
}

/// One attack on a link.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Attack {
    pub window: Window,
    pub tampering: Tampering,
    /// Which of the payload's values bias and scaling change (bit i: value
    /// i, as the tamperer numbers them).
    pub fields: u8,
}

/// What the tamperer does to a payload.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Tamper {
    Bias {
        offset: f64,
        fields: u8,
    },
    Scale {
        factor: f64,
        fields: u8,
    },
    /// Stamp a replayed or frozen payload with this sample tick (as fresh).
    Restamp {
        sample_tick: u64,
    },
}

/// A link's attacks' state: what replay needs of the past, what freezing
/// holds.
#[derive(Debug, Clone)]
pub(crate) struct AttackState<P> {
    /// (sent tick, payload) of the link's recent messages, oldest first,
    /// as sent (before any attack), for replay.
    history: VecDeque<(u64, P)>,
    /// The longest replay lag, ticks (how far back history reaches).
    keep_ticks: u64,
    /// Per attack: the payload a freeze holds.
    frozen: Vec<Option<P>>,
}

impl<P: Clone> AttackState<P> {
    pub(crate) fn new(attacks: &[Attack]) -> AttackState<P> {
        let keep_ticks = attacks
            .iter()
            .filter_map(|a| match a.tampering {
                Tampering::Replay { lag_ticks } => Some(lag_ticks),
                _ => None,
            })
            .max()
            .unwrap_or(0);
        AttackState { history: VecDeque::new(), keep_ticks, frozen: vec![None; attacks.len()] }
    }

    /// A new attack added live (its freeze slot, and history for its lag).
    pub(crate) fn add(&mut self, a: &Attack) {
        self.frozen.push(None);
        if let Tampering::Replay { lag_ticks } = a.tampering {
            self.keep_ticks = self.keep_ticks.max(lag_ticks);
        }
    }

    /// The message to send at `tick` in place of `payload` (sampled at
    /// `sample_tick`), and whether any attack changed it.
    pub(crate) fn apply(
        &mut self,
        attacks: &[Attack],
        tick: u64,
        sample_tick: u64,
        payload: P,
        tamper: fn(&mut P, Tamper),
    ) -> (P, bool) {
        if self.keep_ticks > 0 {
            while self.history.front().is_some_and(|&(t, _)| t + self.keep_ticks < tick) {
                self.history.pop_front();
            }
            self.history.push_back((tick, payload.clone()));
        }
        let mut out = payload;
        let mut changed = false;
        for (i, a) in attacks.iter().enumerate() {
            if !a.window.contains(tick) {
                continue;
            }
            match a.tampering {
                Tampering::Bias { offset } => tamper(&mut out, Tamper::Bias { offset, fields: a.fields }),
                Tampering::Scale { factor } => tamper(&mut out, Tamper::Scale { factor, fields: a.fields }),
                Tampering::Replay { lag_ticks } => {
                    // The newest message sent at or before tick - lag; none
                    // yet (a live replay still recording): sent as it is.
                    let Some(then) = tick.checked_sub(lag_ticks) else { continue };
                    let n = self.history.partition_point(|&(t, _)| t <= then);
                    let Some((_, old)) = n.checked_sub(1).map(|j| &self.history[j]) else { continue };
                    out = old.clone();
                    tamper(&mut out, Tamper::Restamp { sample_tick });
                }
                Tampering::Freeze => {
                    let held = self.frozen[i].get_or_insert_with(|| out.clone()).clone();
                    out = held;
                    tamper(&mut out, Tamper::Restamp { sample_tick });
                }
            }
            changed = true;
        }
        (out, changed)
    }
}
