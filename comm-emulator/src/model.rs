//! Everything about one directed link: its delay, loss, duplication,
//! corruption, reordering, bottleneck, outages, denial-of-service windows
//! and floods (each concern in its own module). The models follow Linux
//! netem's where netem has one (tc-netem(8)), in simulated time.

pub use crate::attack::{Attack, Tamper, Tampering};
pub use crate::delay::{DelayModel, Jitter};
pub use crate::loss::Loss;
pub use crate::mangle::{Chance, Corrupt, Reorder};
pub use crate::queue::{Flood, Rate};
pub use crate::trace::{DelayTrace, OpportunityTrace};
pub use crate::window::Window;

/// A denial-of-service window: extra delay and/or extra independent loss.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Dos {
    pub window: Window,
    pub extra_delay_s: f64,
    pub extra_loss_p: f64,
}

/// Everything about one directed link.
#[derive(Debug, Clone, PartialEq)]
pub struct LinkSpec {
    pub name: String,
    pub delay: DelayModel,
    pub loss: Loss,
    pub duplicate: Chance,
    pub corrupt: Corrupt,
    pub reorder: Reorder,
    /// The link's bottleneck (None: unlimited capacity, no queue).
    pub rate: Option<Rate>,
    /// Bytes of one message on the wire before the rate's overhead (the
    /// records it carries), for the rate.
    pub message_bytes: u32,
    /// The link delivers nothing while an outage lasts: a message sent in
    /// it, or due for delivery in it, is dropped.
    pub outages: Vec<Window>,
    pub dos: Vec<Dos>,
    /// Attackers' traffic in the link's queue (needs a rate).
    pub floods: Vec<Flood>,
    /// Data-integrity attacks on what the link carries.
    pub attacks: Vec<Attack>,
    /// A measured delay trace in place of `delay` (its jitter unused).
    pub delay_trace: Option<std::sync::Arc<DelayTrace>>,
    /// Links with the same bottleneck name (and the same rate and limit)
    /// share one queue; None: the link's own.
    pub bottleneck: Option<String>,
    /// netem's reading of `limit`: the most messages the link holds,
    /// waiting or delayed (netem's qdisc counts both); a message sent
    /// beyond it is dropped (`dropped_queue`). None: only the
    /// bottleneck's queue limits.
    pub held_limit: Option<u32>,
}

impl LinkSpec {
    pub fn ideal(name: impl Into<String>, delay_s: f64) -> LinkSpec {
        LinkSpec {
            name: name.into(),
            delay: DelayModel::constant(delay_s),
            loss: Loss::None,
            duplicate: Chance::NEVER,
            corrupt: Corrupt::default(),
            reorder: Reorder::default(),
            rate: None,
            message_bytes: 0,
            outages: vec![],
            dos: vec![],
            floods: vec![],
            attacks: vec![],
            delay_trace: None,
            bottleneck: None,
            held_limit: None,
        }
    }

    /// The smallest delay a message of this link can have, s: a message
    /// reordered by netem's `reorder` is sent at once.
    pub fn min_delay_s(&self) -> f64 {
        if self.reorder.chance.is_on() {
            0.0
        } else if let Some(t) = &self.delay_trace {
            t.min_delay_s()
        } else {
            self.delay.min_delay_s()
        }
    }

    /// The fewest ticks after its sending tick a message can be delivered.
    pub fn min_delay_ticks(&self, tick_s: f64) -> u64 {
        crate::delay::ticks_at_or_after(self.min_delay_s(), tick_s)
    }

    /// Check every parameter; the error names the link and the value.
    pub fn validate(&self) -> Result<(), LinkError> {
        let bad = |what: &str, v: f64| {
            Err(LinkError::OutOfRange { link: self.name.clone(), what: what.to_string(), value: v })
        };
        let d = &self.delay;
        if !(d.base_s.is_finite() && d.base_s >= 0.0) {
            return bad("delay (s, must be >= 0)", d.base_s);
        }
        if !(d.correlation.is_finite() && (0.0..1.0).contains(&d.correlation)) {
            return bad("jitter correlation (must be in [0, 1))", d.correlation);
        }
        let j = d.jitter.scale_s();
        if !(j.is_finite() && j >= 0.0) {
            return bad("jitter (s, must be >= 0)", j);
        }
        let prob = |v: f64| v.is_finite() && (0.0..=1.0).contains(&v);
        let corr = |v: f64| v.is_finite() && (0.0..1.0).contains(&v);
        match self.loss {
            Loss::None => {}
            Loss::Bernoulli { p, correlation } => {
                if !prob(p) {
                    return bad("loss probability", p);
                }
                if !corr(correlation) {
                    return bad("loss correlation (must be in [0, 1))", correlation);
                }
            }
            Loss::FourState { p13, p31, p32, p23, p14 } => {
                for (n, v) in [("p13", p13), ("p31", p31), ("p32", p32), ("p23", p23), ("p14", p14)] {
                    if !prob(v) {
                        return bad(&format!("4-state loss {n}"), v);
                    }
                }
                if p13 + p14 > 1.0 {
                    return bad("4-state loss p13 + p14 (must be at most 1)", p13 + p14);
                }
                if p31 + p32 > 1.0 {
                    return bad("4-state loss p31 + p32 (must be at most 1)", p31 + p32);
                }
            }
            Loss::GilbertElliott { p, r, loss_good, loss_bad } => {
                for (n, v) in [("p", p), ("r", r), ("loss_good", loss_good), ("loss_bad", loss_bad)] {
                    if !prob(v) {
                        return bad(&format!("Gilbert-Elliott {n}"), v);
                    }
                }
            }
        }
        for (what, c) in
            [("duplicate", self.duplicate), ("corrupt", self.corrupt.chance), ("reorder", self.reorder.chance)]
        {
            if !prob(c.p) {
                return bad(&format!("{what} probability"), c.p);
            }
            if !corr(c.correlation) {
                return bad(&format!("{what} correlation (must be in [0, 1))"), c.correlation);
            }
        }
        if self.reorder.chance.is_on() && d.no_reorder {
            return Err(LinkError::Conflict {
                link: self.name.clone(),
                why: "reorder sends messages ahead of earlier ones, no_reorder forbids it".into(),
            });
        }
        if let Some(rate) = &self.rate {
            if rate.opportunities.is_none() && !(rate.bits_per_s.is_finite() && rate.bits_per_s > 0.0) {
                return bad("rate (bit/s, must be positive)", rate.bits_per_s);
            }
            if rate.limit == 0 {
                return bad("queue limit (messages, must be at least 1)", 0.0);
            }
        }
        if self.held_limit == Some(0) {
            return bad("limit (messages held, must be at least 1)", 0.0);
        }
        for f in &self.floods {
            if self.rate.is_none() {
                return Err(LinkError::Conflict {
                    link: self.name.clone(),
                    why: "a flood competes for the link's rate, and the link has none (set rate_kbit)".into(),
                });
            }
            if !(f.bits_per_s.is_finite() && f.bits_per_s > 0.0) {
                return bad("flood rate (bit/s, must be positive)", f.bits_per_s);
            }
            if f.packet_bytes == 0 {
                return bad("flood packet size (bytes, must be at least 1)", 0.0);
            }
            if f.window.to_tick <= f.window.from_tick {
                return Err(LinkError::Window {
                    link: self.name.clone(),
                    from_tick: f.window.from_tick,
                    to_tick: f.window.to_tick,
                });
            }
        }
        for w in self.outages.iter().chain(self.dos.iter().map(|d| &d.window)) {
            if w.to_tick <= w.from_tick {
                return Err(LinkError::Window { link: self.name.clone(), from_tick: w.from_tick, to_tick: w.to_tick });
            }
        }
        for a in &self.attacks {
            if a.window.to_tick <= a.window.from_tick {
                return Err(LinkError::Window {
                    link: self.name.clone(),
                    from_tick: a.window.from_tick,
                    to_tick: a.window.to_tick,
                });
            }
            match a.tampering {
                Tampering::Bias { offset } if !offset.is_finite() => return bad("bias offset", offset),
                Tampering::Scale { factor } if !factor.is_finite() => return bad("scale factor", factor),
                Tampering::Replay { lag_ticks: 0 } => return bad("replay lag (ticks, must be at least 1)", 0.0),
                _ => {}
            }
        }
        for dos in &self.dos {
            if !(dos.extra_delay_s.is_finite() && dos.extra_delay_s >= 0.0) {
                return bad("DoS extra delay", dos.extra_delay_s);
            }
            if !prob(dos.extra_loss_p) {
                return bad("DoS loss probability", dos.extra_loss_p);
            }
        }
        Ok(())
    }
}

/// Why a link model or the emulator is refused; each names the link and
/// the value.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum LinkError {
    #[error("link {link}: {what} = {value} is out of range")]
    OutOfRange { link: String, what: String, value: f64 },
    #[error("link {link}: window [{from_tick}, {to_tick}) is empty or reversed")]
    Window { link: String, from_tick: u64, to_tick: u64 },
    #[error("link {link}: {why}")]
    Conflict { link: String, why: String },
    #[error("tick {0} s must be positive")]
    Tick(f64),
}
