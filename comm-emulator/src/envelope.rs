//! A message in the emulator, as it is delivered.

/// A message with the tick its sample was taken at, so the receiver can
/// measure its age.
#[derive(Debug, Clone, PartialEq)]
pub struct Envelope<P> {
    pub link: usize,
    pub seq: u64,
    pub sample_tick: u64,
    pub sent_tick: u64,
    pub deliver_tick: u64,
    /// Delivered corrupted: the bit that was flipped (by the emulator's
    /// corruptor, which maps it onto the payload's bits).
    pub corrupt_bit: Option<u32>,
    /// A copy made by the link's `duplicate`.
    pub copy: bool,
    pub payload: P,
}
