//! Delay of a link: a constant part and netem-style jitter (uniform,
//! normal, pareto, paretonormal in closed form, or a netem distribution
//! table), with netem's correlation of successive draws.

use crate::dist::DistTable;
use crate::rng::{Rng, normal_quantile};
use std::sync::Arc;

/// Jitter distribution, netem-style: the delay is `base + jitter * X` with X
/// drawn from a standardized distribution (never below zero in total).
#[derive(Debug, Clone, PartialEq)]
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
    /// X from a netem distribution table (an iproute2 `.dist` file), with
    /// netem's lookup: X = table[floor(u * size)] / 8192.
    Table {
        jitter_s: f64,
        table: Arc<DistTable>,
    },
}

impl Jitter {
    /// The jitter's scale, s (0 without jitter).
    pub fn scale_s(&self) -> f64 {
        match self {
            Jitter::None => 0.0,
            Jitter::Uniform { jitter_s }
            | Jitter::Normal { jitter_s }
            | Jitter::Pareto { jitter_s }
            | Jitter::ParetoNormal { jitter_s }
            | Jitter::Table { jitter_s, .. } => *jitter_s,
        }
    }
}

/// Delay of a link.
#[derive(Debug, Clone, PartialEq)]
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

    /// The smallest delay this model can draw, s (a DoS window or a queue
    /// only adds): uniform jitter reaches base - jitter, the standardized
    /// pareto(3) never goes below (1 - 1.5) / sqrt(3/4) = -0.577, a table
    /// its smallest entry; normal and paretonormal jitter are unbounded
    /// below (the total is floored at 0).
    pub fn min_delay_s(&self) -> f64 {
        let lowest = match &self.jitter {
            Jitter::None => self.base_s,
            Jitter::Uniform { jitter_s } => self.base_s - jitter_s,
            Jitter::Pareto { jitter_s } => self.base_s - jitter_s * 0.5 / 0.75f64.sqrt(),
            Jitter::Table { jitter_s, table } => self.base_s + jitter_s * table.min_x(),
            Jitter::Normal { .. } | Jitter::ParetoNormal { .. } => 0.0,
        };
        lowest.max(0.0)
    }

    /// The fewest ticks of `tick_s` after its sending tick a message can
    /// be delivered (the emulator's rounding: the first tick at or after
    /// its arrival). A link with at least 1 gives lookahead.
    pub fn min_delay_ticks(&self, tick_s: f64) -> u64 {
        ticks_at_or_after(self.min_delay_s(), tick_s)
    }
}

/// The first whole number of ticks at or after `t_s` (a tiny tolerance
/// keeps an exact multiple of the tick on that tick).
pub fn ticks_at_or_after(t_s: f64, tick_s: f64) -> u64 {
    let x = (t_s / tick_s) - 1e-9;
    if x <= 0.0 {
        return 0;
    }
    // ceil without the libm call (x86-64's baseline has no rounding
    // instruction): the same value for every x in (0, 2^53).
    let i = x as u64;
    if (i as f64) < x { i + 1 } else { i }
}

/// netem's correlated uniform (get_crandom): u = (1 - c) u_new + c u_prev.
/// The first draw is uncorrelated. One per concern (delay, loss,
/// duplication, corruption, reordering), as netem keeps them.
#[derive(Debug, Clone, Copy, Default)]
pub struct Correlated {
    last: Option<f64>,
}

impl Correlated {
    pub fn draw(&mut self, rng: &mut Rng, c: f64) -> f64 {
        let u = rng.uniform();
        let v = match self.last {
            Some(prev) if c > 0.0 => (1.0 - c) * u + c * prev,
            _ => u,
        };
        self.last = Some(v);
        v
    }
}

/// Pareto shape used for the pareto jitter (netem's table uses 3).
const PARETO_SHAPE: f64 = 3.0;

fn standard_pareto(u: f64) -> f64 {
    let a = PARETO_SHAPE;
    let mean = a / (a - 1.0);
    let sd = (a / ((a - 1.0) * (a - 1.0) * (a - 2.0))).sqrt();
    ((1.0 - u).powf(-1.0 / a) - mean) / sd
}

impl DelayModel {
    /// One message's delay, s (before DoS windows and queueing).
    pub(crate) fn draw_s(&self, rng: &mut Rng, state: &mut Correlated) -> f64 {
        let base = self.base_s;
        let c = self.correlation;
        let d = match &self.jitter {
            Jitter::None => base,
            Jitter::Uniform { jitter_s } => base + jitter_s * (2.0 * state.draw(rng, c) - 1.0),
            Jitter::Normal { jitter_s } => base + jitter_s * normal_quantile(state.draw(rng, c)),
            Jitter::Pareto { jitter_s } => base + jitter_s * standard_pareto(state.draw(rng, c)),
            Jitter::ParetoNormal { jitter_s } => {
                let n = normal_quantile(state.draw(rng, c));
                let p = standard_pareto(state.draw(rng, c));
                base + jitter_s * (0.25 * n + 0.75 * p)
            }
            Jitter::Table { jitter_s, table } => base + jitter_s * table.lookup(state.draw(rng, c)),
        };
        d.max(0.0)
    }
}
