//! `shared-types`: the wire ABI every participant of a multi-process run
//! uses, and the one place service names and QoS are built.
//!
//! Every message is `#[repr(C)]`, `ZeroCopySend`, with an explicit versioned
//! `type_name`, fixed-size arrays with a count, explicit padding and integer
//! ticks; `tests/abi.rs` pins sizes and offsets. The protocol is described
//! in docs/protocol.md well enough to write a participant in another
//! language (C, Python ctypes).

// The ZeroCopySend derive expands to an `unsafe impl` (the promise that the
// type is self-contained plain data); the one other unsafe part is the
// mapping of the wake-up counters' page (`fanin`).
#![allow(unsafe_code)]

use iceoryx2::prelude::*;

pub mod c_header;
pub mod fanin;
pub mod services;

/// Largest number of generators a multi-process run carries.
pub const MAX_GENERATORS: usize = 128;
/// Largest number of records in one frame.
pub const MAX_RECORDS: usize = 1024;

/// What a record carries.
pub mod kind {
    /// A sensor sample: f = [delta_rad, omega_pu, eqp_pu, edp_pu].
    pub const MEASUREMENT: u32 = 1;
    /// A central command: f[0] = u_pu; `data_tick` = oldest sample used.
    pub const COMMAND: u32 = 2;
    /// The plant's switching state: `version` = number of scheduled events applied.
    pub const STATUS: u32 = 3;
    /// A DiPFL area reference: f[0] = omega_hat_pu.
    pub const REFERENCE: u32 = 4;
    /// A generator's local measurement for its own controller (no link):
    /// f = [omega_pu, pe_pu, 0, 0].
    pub const LOCAL: u32 = 5;
    /// An ESS input for the plant (no link): f[0] = u_pu.
    pub const INPUT: u32 = 6;
}

/// One message inside a frame (56 bytes).
#[derive(Debug, Clone, Copy, PartialEq, ZeroCopySend)]
#[type_name("cosim.Record.v1")]
#[repr(C)]
pub struct Record {
    /// Link index of the scenario (`u32::MAX` for LOCAL and INPUT records).
    pub link: u32,
    /// One of [`kind`].
    pub kind: u32,
    /// Tick the sample was taken at (MEASUREMENT, LOCAL) or the command's data tick.
    pub sample_tick: u64,
    /// Generator index (0-based, G1 = 0).
    pub generator: u32,
    /// STATUS: number of scheduled events applied so far.
    pub version: u32,
    pub f: [f64; 4],
}

impl Record {
    pub const EMPTY: Record = Record { link: u32::MAX, kind: 0, sample_tick: 0, generator: 0, version: 0, f: [0.0; 4] };
}

/// The wire protocol's version (docs/protocol.md): set-ups and summaries
/// carry it, and a participant of another version is refused.
pub const PROTOCOL_VERSION: u32 = 2;

/// Which step of the tick a frame belongs to (protocol v2, docs/protocol.md).
pub mod phase {
    /// plant -> everyone: status, sensor samples and local measurements.
    pub const PLANT_OUT: u32 = 1;
    /// emulator -> the centre's controller: deliveries before the central commands.
    pub const DELIVER_A: u32 = 2;
    /// the centre's controller -> emulator: central commands.
    pub const COMMANDS: u32 = 3;
    /// emulator -> controller: the tick's deliveries (after the central commands).
    pub const DELIVER_B: u32 = 4;
    /// controller -> plant: ESS inputs.
    pub const INPUTS: u32 = 5;
    /// Protocol v1 only (emulator -> plant); unused in v2.
    pub const PLANT_IN: u32 = 6;
    /// any -> any: stop (the run is over or aborted).
    pub const STOP: u32 = 7;
    /// controller -> emulator: DiPFL scenario B references.
    pub const REFERENCES: u32 = 8;
}

/// The user header of every sample: a tick, a phase and who sent it. The
/// payload is a slice of [`Record`]s (`n_records` of them, also the slice
/// length; a receiver checks both agree).
#[derive(Debug, Clone, Copy, Default, PartialEq, ZeroCopySend)]
#[type_name("cosim.FrameHeader.v1")]
#[repr(C)]
pub struct FrameHeader {
    pub tick: u64,
    pub phase: u32,
    /// Sender: 0 plant, 1 emulator, 100 + area index for controllers.
    pub sender: u32,
    /// Digest of the scenario the sender runs (FNV-1a, 64 bits).
    pub digest: u64,
    pub n_records: u32,
    /// INPUTS frames: the controller's compute time for this tick, ns
    /// (saturating; 0 = not given), so the plant can tell network time
    /// from compute time. 0 in every other frame.
    pub compute_ns: u32,
}

/// Participant ids used in `FrameHeader::sender`.
pub const SENDER_PLANT: u32 = 0;
pub const SENDER_EMULATOR: u32 = 1;
pub const SENDER_CONTROLLER_BASE: u32 = 100;

/// A live injection, sent on the run's control service
/// (`services::control`) by `cosim inject` or any script; the emulator
/// applies it at the start of its next tick and logs it.
#[derive(Debug, Clone, Copy, PartialEq, ZeroCopySend)]
#[type_name("cosim.Injection.v2")]
#[repr(C)]
pub struct Injection {
    /// One of [`injection`].
    pub kind: u32,
    /// Length of `selector` in bytes.
    pub selector_len: u32,
    /// Links: a link name, a generator name (every link to or from it), or "all" (UTF-8).
    pub selector: [u8; 64],
    /// DOS_START: extra delay, ms.
    pub extra_delay_ms: f64,
    /// DOS_START: extra independent loss probability.
    pub loss: f64,
    /// BIAS_START: the offset; SCALE_START: the factor; REPLAY_START: the
    /// lag, ms; FLOOD_START: the attacker's rate, kbit/s.
    pub value: f64,
    /// Attacks: the values bias and scaling change ([`injection::field`]
    /// bits; 0: all); FLOOD_START: 1 for evenly spaced packets (0: Poisson).
    pub fields: u32,
    /// FLOOD_START: the attacker's packet size, bytes.
    pub packet_bytes: u32,
}

/// Why an injection's link selector is refused.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum SelectorError {
    #[error("link selector '{0}' must be 1 to 64 bytes")]
    Size(String),
    /// Received memory: the length field is out of range.
    #[error("injection selector length {0} is out of range")]
    Length(usize),
    #[error("injection selector is not UTF-8")]
    NotUtf8,
}

/// Kinds of [`Injection`].
pub mod injection {
    pub const OUTAGE_START: u32 = 1;
    pub const OUTAGE_STOP: u32 = 2;
    pub const DOS_START: u32 = 3;
    pub const DOS_STOP: u32 = 4;
    pub const BIAS_START: u32 = 5;
    pub const SCALE_START: u32 = 6;
    pub const REPLAY_START: u32 = 7;
    pub const FREEZE_START: u32 = 8;
    /// Ends every attack in progress on the links.
    pub const ATTACK_STOP: u32 = 9;
    pub const FLOOD_START: u32 = 10;
    pub const FLOOD_STOP: u32 = 11;

    /// The values an attack changes, by name, whatever the record's kind.
    pub mod field {
        pub const DELTA_RAD: u32 = 1;
        pub const OMEGA_PU: u32 = 2;
        pub const EQP_PU: u32 = 4;
        pub const EDP_PU: u32 = 8;
        pub const U_PU: u32 = 16;
        pub const OMEGA_HAT_PU: u32 = 32;
        /// Each bit's name.
        pub const NAMES: [(&str, u32); 6] = [
            ("delta_rad", DELTA_RAD),
            ("omega_pu", OMEGA_PU),
            ("eqp_pu", EQP_PU),
            ("edp_pu", EDP_PU),
            ("u_pu", U_PU),
            ("omega_hat_pu", OMEGA_HAT_PU),
        ];
    }
}

impl Injection {
    pub fn new(kind: u32, selector: &str, extra_delay_ms: f64, loss: f64) -> Result<Injection, SelectorError> {
        let b = selector.as_bytes();
        if b.is_empty() || b.len() > 64 {
            return Err(SelectorError::Size(selector.to_string()));
        }
        let mut sel = [0u8; 64];
        sel[..b.len()].copy_from_slice(b);
        Ok(Injection {
            kind,
            selector_len: b.len() as u32,
            selector: sel,
            extra_delay_ms,
            loss,
            value: 0.0,
            fields: 0,
            packet_bytes: 0,
        })
    }

    /// An attack or a flood: its value, field bits (or flood spacing) and
    /// packet size.
    pub fn with(mut self, value: f64, fields: u32, packet_bytes: u32) -> Injection {
        self.value = value;
        self.fields = fields;
        self.packet_bytes = packet_bytes;
        self
    }

    /// The selector, checked (received memory is not trusted).
    pub fn selector(&self) -> Result<&str, SelectorError> {
        let n = self.selector_len as usize;
        if n == 0 || n > 64 {
            return Err(SelectorError::Length(n));
        }
        std::str::from_utf8(&self.selector[..n]).map_err(|_| SelectorError::NotUtf8)
    }
}

/// The emulator's answer to one [`Injection`], published on the run's
/// `control-reply` service: which injection (the id of the publisher that
/// sent it), the tick it took effect at, and whether it was applied.
#[derive(Debug, Clone, Copy, PartialEq, ZeroCopySend)]
#[type_name("cosim.InjectionReply.v1")]
#[repr(C)]
pub struct InjectionReply {
    /// The sending publisher's unique id (u128: low word, then high word).
    pub publisher_id: [u64; 2],
    /// The tick the injection took effect at (or was refused at).
    pub tick: u64,
    /// 1 applied, 2 refused.
    pub status: u32,
    /// Links it changed.
    pub n_links: u32,
    /// Length of `message` in bytes.
    pub message_len: u32,
    pub _pad: u32,
    /// Why it was refused (UTF-8), or what it did.
    pub message: [u8; 120],
}

impl InjectionReply {
    pub const APPLIED: u32 = 1;
    pub const REFUSED: u32 = 2;

    pub fn new(publisher_id: u128, tick: u64, applied: bool, n_links: u32, message: &str) -> InjectionReply {
        let mut m = [0u8; 120];
        // Cut at a character boundary.
        let mut n = message.len().min(120);
        while !message.is_char_boundary(n) {
            n -= 1;
        }
        m[..n].copy_from_slice(&message.as_bytes()[..n]);
        InjectionReply {
            publisher_id: [publisher_id as u64, (publisher_id >> 64) as u64],
            tick,
            status: if applied { Self::APPLIED } else { Self::REFUSED },
            n_links,
            message_len: n as u32,
            _pad: 0,
            message: m,
        }
    }

    pub fn id(&self) -> u128 {
        self.publisher_id[0] as u128 | (self.publisher_id[1] as u128) << 64
    }

    pub fn message(&self) -> String {
        let n = (self.message_len as usize).min(120);
        String::from_utf8_lossy(&self.message[..n]).into_owned()
    }
}
