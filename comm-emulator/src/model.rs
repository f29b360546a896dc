//! What a link does to a message: delay with jitter, loss, outages and
//! denial-of-service windows. The models follow Linux netem's where netem
//! has one (tc-netem(8)), in simulated time.

/// Jitter distribution, netem-style: the delay is `base + jitter * X` with X
/// drawn from a standardized distribution (never below zero in total).
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Jitter {
    None,
    /// X uniform on [-1, 1] (netem's default without a table).
    Uniform {
        jitter_s: f64,
    },
    /// X standard normal (mean 0, sigma 1): sigma = jitter.
    Normal {
        jitter_s: f64,
    },
    /// X Pareto with shape 3, shifted and scaled to mean 0 and sigma 1 (the
    /// heavy right tail of netem's pareto table).
    Pareto {
        jitter_s: f64,
    },
    /// X = 0.25 normal + 0.75 pareto (both standardized), netem's
    /// paretonormal mix.
    ParetoNormal {
        jitter_s: f64,
    },
}

/// Delay of a link.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DelayModel {
    /// Constant part, s (fibre propagation plus sensing/processing, or any constant).
    pub base_s: f64,
    pub jitter: Jitter,
    /// netem correlation in [0, 1): each uniform draw is blended with the
    /// previous one, u = (1 - c) u_new + c u_prev, before the distribution
    /// is applied (netem's get_crandom; not a true correlated process).
    pub correlation: f64,
    /// Forbid reordering: a message is never delivered before one sent
    /// earlier on the same link (it waits for it instead).
    pub no_reorder: bool,
}

impl DelayModel {
    pub fn constant(base_s: f64) -> DelayModel {
        DelayModel { base_s, jitter: Jitter::None, correlation: 0.0, no_reorder: false }
    }

    /// The smallest delay this model can draw, s (a DoS window only adds):
    /// uniform jitter reaches base - jitter, the standardized pareto(3)
    /// never goes below (1 - 1.5) / sqrt(3/4) = -0.577; normal and
    /// paretonormal jitter are unbounded below (the total is floored at 0).
    pub fn min_delay_s(&self) -> f64 {
        let lowest = match self.jitter {
            Jitter::None => self.base_s,
            Jitter::Uniform { jitter_s } => self.base_s - jitter_s,
            Jitter::Pareto { jitter_s } => self.base_s - jitter_s * 0.5 / 0.75f64.sqrt(),
            Jitter::Normal { .. } | Jitter::ParetoNormal { .. } => 0.0,
        };
        lowest.max(0.0)
    }

    /// The fewest ticks of `tick_s` after its sending tick a message can
    /// be delivered (the emulator's rounding: the first tick at or after
    /// its arrival). A link with at least 1 gives lookahead.
    pub fn min_delay_ticks(&self, tick_s: f64) -> u64 {
        ((self.min_delay_s() / tick_s) - 1e-9).ceil().max(0.0) as u64
    }
}

/// Loss process of a link.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Loss {
    None,
    /// Independent loss with probability p.
    Bernoulli {
        p: f64,
    },
    /// Gilbert-Elliott, netem's `gemodel p r 1-h 1-k`: Good -> Bad with
    /// probability p per message, Bad -> Good with r; a message is lost with
    /// probability `loss_good` (netem 1-k) in Good and `loss_bad` (netem 1-h)
    /// in Bad. The chain steps once per message, before its fate is drawn.
    GilbertElliott {
        p: f64,
        r: f64,
        loss_good: f64,
        loss_bad: f64,
    },
}

/// A window of ticks [from_tick, to_tick).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Window {
    pub from_tick: u64,
    pub to_tick: u64,
}

impl Window {
    pub fn contains(&self, tick: u64) -> bool {
        self.from_tick <= tick && tick < self.to_tick
    }
}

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
    /// The link delivers nothing while an outage lasts: a message sent in
    /// it, or due for delivery in it, is dropped.
    pub outages: Vec<Window>,
    pub dos: Vec<Dos>,
}

impl LinkSpec {
    pub fn ideal(name: impl Into<String>, delay_s: f64) -> LinkSpec {
        LinkSpec {
            name: name.into(),
            delay: DelayModel::constant(delay_s),
            loss: Loss::None,
            outages: vec![],
            dos: vec![],
        }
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
        let j = match d.jitter {
            Jitter::None => 0.0,
            Jitter::Uniform { jitter_s }
            | Jitter::Normal { jitter_s }
            | Jitter::Pareto { jitter_s }
            | Jitter::ParetoNormal { jitter_s } => jitter_s,
        };
        if !(j.is_finite() && j >= 0.0) {
            return bad("jitter (s, must be >= 0)", j);
        }
        let prob = |v: f64| v.is_finite() && (0.0..=1.0).contains(&v);
        match self.loss {
            Loss::None => {}
            Loss::Bernoulli { p } if !prob(p) => return bad("loss probability", p),
            Loss::GilbertElliott { p, r, loss_good, loss_bad } => {
                for (n, v) in [("p", p), ("r", r), ("loss_good", loss_good), ("loss_bad", loss_bad)] {
                    if !prob(v) {
                        return bad(&format!("Gilbert-Elliott {n}"), v);
                    }
                }
            }
            _ => {}
        }
        for w in self.outages.iter().chain(self.dos.iter().map(|d| &d.window)) {
            if w.to_tick <= w.from_tick {
                return Err(LinkError::Window { link: self.name.clone(), from_tick: w.from_tick, to_tick: w.to_tick });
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
    #[error("tick {0} s must be positive")]
    Tick(f64),
}
