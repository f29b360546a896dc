//! What netem does to a message besides delaying or losing it:
//! duplication, corruption and reordering (tc-netem(8) `duplicate`,
//! `corrupt`, `reorder ... gap`), each with its own correlated draw.

/// A probability with netem's correlation of successive draws.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Chance {
    pub p: f64,
    pub correlation: f64,
}

impl Chance {
    pub const NEVER: Chance = Chance { p: 0.0, correlation: 0.0 };

    pub fn is_on(&self) -> bool {
        self.p > 0.0
    }
}

/// netem `corrupt PERCENT [CORR]`: one bit of the message is flipped. The
/// receiver's checksum catches it (the message is dropped and counted)
/// unless `deliver` is set, for a controller's own checks to meet it.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Corrupt {
    pub chance: Chance,
    pub deliver: bool,
}

/// netem `reorder PERCENT [CORR] gap N`: after every `gap` messages sent
/// with their delay, each further message is, with probability p, sent at
/// once (no delay, ahead of the queue) and the count starts again; netem
/// takes gap 1 when none is given.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Reorder {
    pub chance: Chance,
    pub gap: u32,
}

impl Default for Reorder {
    fn default() -> Self {
        Reorder { chance: Chance::NEVER, gap: 1 }
    }
}
