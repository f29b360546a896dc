//! Loss processes of a link, netem's three (tc-netem(8) `loss random`,
//! `loss state`, `loss gemodel`), in netem's arithmetic.

use crate::delay::Correlated;
use crate::rng::Rng;

/// Loss process of a link.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Loss {
    None,
    /// netem `loss random P [CORR]`: a message is lost when a correlated
    /// uniform (netem's get_crandom with correlation `correlation`) is
    /// below p. With correlation 0 the losses are independent.
    Bernoulli {
        p: f64,
        correlation: f64,
    },
    /// netem `loss state p13 p31 p32 p23 p14`: the 4-state Markov model
    /// of Salsano et al. (1 good reception in a gap, 2 good reception in
    /// a burst, 3 loss in a burst, 4 isolated loss in a gap). The chain
    /// steps once per message; the message is lost when it steps into 3
    /// or 4 or stays in 3.
    FourState {
        p13: f64,
        p31: f64,
        p32: f64,
        p23: f64,
        p14: f64,
    },
    /// Gilbert-Elliott, netem's `gemodel p r 1-h 1-k`: Good -> Bad with
    /// probability p per message, Bad -> Good with r; the message is lost
    /// with probability `loss_good` (netem 1-k) or `loss_bad` (netem 1-h)
    /// of the state the chain was in before it stepped (netem's order).
    GilbertElliott {
        p: f64,
        r: f64,
        loss_good: f64,
        loss_bad: f64,
    },
}

impl Loss {
    /// The long-run fraction of messages lost (the chains' stationary
    /// distributions).
    pub fn stationary_rate(&self) -> f64 {
        match *self {
            Loss::None => 0.0,
            // The correlated draw is not uniform: this is its rate at
            // correlation 0 only.
            Loss::Bernoulli { p, .. } => p,
            Loss::FourState { p13, p31, p32, p23, p14 } => {
                let [_, _, pi3, pi4] = four_state_stationary(p13, p31, p32, p23, p14);
                pi3 + pi4
            }
            Loss::GilbertElliott { p, r, loss_good, loss_bad } => {
                if p + r == 0.0 {
                    return loss_good;
                }
                (r * loss_good + p * loss_bad) / (p + r)
            }
        }
    }
}

/// Stationary probabilities of the 4-state chain's states 1..4.
pub fn four_state_stationary(p13: f64, p31: f64, p32: f64, p23: f64, p14: f64) -> [f64; 4] {
    // Transition matrix rows (from) and columns (to), states 1..4.
    let t = [
        [1.0 - p13 - p14, 0.0, p13, p14],
        [0.0, 1.0 - p23, p23, 0.0],
        [p31, p32, 1.0 - p31 - p32, 0.0],
        [1.0, 0.0, 0.0, 0.0],
    ];
    // Power iteration from uniform: the chain of a valid parameter set is
    // finite; a few thousand steps of a 4x4 product converge far below the
    // tests' sampling error.
    let mut pi = [0.25; 4];
    for _ in 0..20_000 {
        let mut next = [0.0; 4];
        for (from, row) in t.iter().enumerate() {
            for (to, p) in row.iter().enumerate() {
                next[to] += pi[from] * p;
            }
        }
        pi = next;
    }
    pi
}

/// The state of a link's loss process.
#[derive(Debug, Clone, Copy)]
pub(crate) struct LossState {
    correlated: Correlated,
    /// The 4-state chain's state (1..4) or Gilbert-Elliott's (1 good, 2 bad).
    state: u8,
}

impl Default for LossState {
    fn default() -> Self {
        LossState { correlated: Correlated::default(), state: 1 }
    }
}

impl LossState {
    /// Whether the next message is lost.
    pub(crate) fn lost(&mut self, loss: &Loss, rng: &mut Rng) -> bool {
        match *loss {
            Loss::None => false,
            Loss::Bernoulli { p, correlation } => self.correlated.draw(rng, correlation) < p,
            Loss::FourState { p13, p31, p32, p23, p14 } => {
                let u = rng.uniform();
                let (next, lost) = match self.state {
                    1 if u < p14 => (4, true),
                    1 if u < p13 + p14 => (3, true),
                    1 => (1, false),
                    2 if u < p23 => (3, true),
                    2 => (2, false),
                    3 if u < p32 => (2, false),
                    3 if u < p31 + p32 => (1, false),
                    3 => (3, true),
                    _ => (1, false),
                };
                self.state = next;
                lost
            }
            Loss::GilbertElliott { p, r, loss_good, loss_bad } => {
                let bad = self.state == 2;
                let flip = rng.uniform();
                self.state = match (bad, flip < if bad { r } else { p }) {
                    (false, true) | (true, false) => 2,
                    _ => 1,
                };
                rng.uniform() < if bad { loss_bad } else { loss_good }
            }
        }
    }
}
