//! A window of ticks, for outages, DoS windows and floods.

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
