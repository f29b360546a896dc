//! One link's state: its random stream, the Gilbert-Elliott state, the
//! previous uniform (for correlation), the last delivery (for no-reorder)
//! and its counters.

use crate::model::{Jitter, LinkSpec, Loss};
use crate::rng::{Rng, normal_quantile};

/// Why a message was not delivered.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum DropCause {
    Loss,
    Outage,
}

/// Counters of a link. Always: sent = delivered + dropped_loss + dropped_outage + in_flight.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct Counters {
    pub sent: u64,
    pub delivered: u64,
    pub dropped_loss: u64,
    pub dropped_outage: u64,
    pub in_flight: u64,
}

impl Counters {
    pub fn balanced(&self) -> bool {
        self.sent == self.delivered + self.dropped_loss + self.dropped_outage + self.in_flight
    }
}

#[derive(Debug, Clone)]
pub struct Link {
    pub spec: LinkSpec,
    rng: Rng,
    ge_bad: bool,
    last_u: Option<f64>,
    last_deliver_tick: u64,
    pub counters: Counters,
}

/// Pareto shape used for the pareto jitter (netem's table uses 3).
const PARETO_SHAPE: f64 = 3.0;

fn standard_pareto(u: f64) -> f64 {
    let a = PARETO_SHAPE;
    let mean = a / (a - 1.0);
    let sd = (a / ((a - 1.0) * (a - 1.0) * (a - 2.0))).sqrt();
    ((1.0 - u).powf(-1.0 / a) - mean) / sd
}

impl Link {
    pub fn new(spec: LinkSpec, seed: u64, stream: u64) -> Link {
        Link {
            spec,
            rng: Rng::new(seed, stream),
            ge_bad: false,
            last_u: None,
            last_deliver_tick: 0,
            counters: Counters::default(),
        }
    }

    fn correlated_uniform(&mut self) -> f64 {
        let u = self.rng.uniform();
        let c = self.spec.delay.correlation;
        let v = match self.last_u {
            Some(prev) if c > 0.0 => (1.0 - c) * u + c * prev,
            _ => u,
        };
        self.last_u = Some(v);
        v
    }

    /// The delay of a message sent now, s (before DoS extra delay).
    fn draw_delay_s(&mut self) -> f64 {
        let base = self.spec.delay.base_s;
        let d = match self.spec.delay.jitter {
            Jitter::None => base,
            Jitter::Uniform { jitter_s } => base + jitter_s * (2.0 * self.correlated_uniform() - 1.0),
            Jitter::Normal { jitter_s } => base + jitter_s * normal_quantile(self.correlated_uniform()),
            Jitter::Pareto { jitter_s } => base + jitter_s * standard_pareto(self.correlated_uniform()),
            Jitter::ParetoNormal { jitter_s } => {
                let n = normal_quantile(self.correlated_uniform());
                let p = standard_pareto(self.correlated_uniform());
                base + jitter_s * (0.25 * n + 0.75 * p)
            }
        };
        d.max(0.0)
    }

    fn lost(&mut self) -> bool {
        match self.spec.loss {
            Loss::None => false,
            Loss::Bernoulli { p } => self.rng.uniform() < p,
            Loss::GilbertElliott { p, r, loss_good, loss_bad } => {
                let flip = self.rng.uniform();
                self.ge_bad = if self.ge_bad { flip >= r } else { flip < p };
                self.rng.uniform() < if self.ge_bad { loss_bad } else { loss_good }
            }
        }
    }

    /// The fate of a message sent at `tick`: the tick it is delivered at,
    /// or why it is dropped. The random draws are made in a fixed order
    /// whatever the outcome, so one message's fate never shifts another's.
    pub fn send(&mut self, tick: u64, tick_s: f64) -> Result<u64, DropCause> {
        self.counters.sent += 1;
        let lost = self.lost();
        let mut delay_s = self.draw_delay_s();
        let mut dos_lost = false;
        for d in &self.spec.dos {
            if d.window.contains(tick) {
                delay_s += d.extra_delay_s;
                if d.extra_loss_p > 0.0 {
                    dos_lost |= self.rng.uniform() < d.extra_loss_p;
                }
            }
        }
        // A message is available at the first tick at or after its arrival
        // (a tiny tolerance keeps an exact multiple of the tick on that tick).
        let mut at = tick + ((delay_s / tick_s) - 1e-9).ceil().max(0.0) as u64;
        if self.spec.delay.no_reorder {
            at = at.max(self.last_deliver_tick);
        }
        let fate = if self.spec.outages.iter().any(|w| w.contains(tick) || w.contains(at)) {
            Err(DropCause::Outage)
        } else if lost || dos_lost {
            Err(DropCause::Loss)
        } else {
            Ok(at)
        };
        match fate {
            Ok(at) => {
                self.last_deliver_tick = at;
                self.counters.in_flight += 1;
            }
            Err(DropCause::Loss) => self.counters.dropped_loss += 1,
            Err(DropCause::Outage) => self.counters.dropped_outage += 1,
        }
        fate
    }

    pub(crate) fn mark_delivered(&mut self) {
        self.counters.in_flight -= 1;
        self.counters.delivered += 1;
    }
}
