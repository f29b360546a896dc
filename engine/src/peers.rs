//! Who the participants of a run are and how they find each other: their
//! names on the wire, where each one is (this host or another), and what
//! a receiver does with a frame. Shared by the transports and the
//! lockstep below them; it depends on neither.

use crate::error::Error;
use shared_types::{FrameHeader, Record, SENDER_CONTROLLER_BASE, SENDER_EMULATOR, SENDER_PLANT};

/// A participant's name in messages, from its sender id.
pub fn sender_name(id: u32) -> String {
    match id {
        SENDER_PLANT => "plant-sim".into(),
        SENDER_EMULATOR => "comm-emulator".into(),
        c if c >= SENDER_CONTROLLER_BASE => format!("controller --area {}", c - SENDER_CONTROLLER_BASE + 1),
        other => format!("sender {other}"),
    }
}

/// What a receiver does with one frame: its header and its records
/// (over shared memory, in place).
pub type OnFrame<'a> = dyn FnMut(&FrameHeader, &[Record]) -> Result<(), Error> + 'a;

/// Where the other participants of a run are, seen from one participant.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub enum Placement {
    /// Every participant on this host, over iceoryx2 (the default).
    #[default]
    Local,
    /// Every link over zenoh (`--transport zenoh`).
    Zenoh,
    /// The controllers of these areas (1-based) are on other hosts, over
    /// zenoh; every other participant is here, over iceoryx2.
    Remote(Vec<usize>),
}

impl Placement {
    fn remote_area(&self, id: u32) -> bool {
        match self {
            Placement::Remote(areas) => {
                id >= SENDER_CONTROLLER_BASE && areas.contains(&((id - SENDER_CONTROLLER_BASE + 1) as usize))
            }
            _ => false,
        }
    }

    /// Whether the link between `me` and `peer` crosses hosts.
    pub fn over_zenoh(&self, me: u32, peer: u32) -> bool {
        match self {
            Placement::Local => false,
            Placement::Zenoh => true,
            Placement::Remote(_) => self.remote_area(me) != self.remote_area(peer),
        }
    }

    pub fn uses_zenoh(&self) -> bool {
        !matches!(self, Placement::Local)
    }

    /// Whether participant `me` has a link over zenoh: a local controller
    /// of a run with remote areas talks only to the plant and the
    /// emulator, here, and needs no zenoh session.
    pub fn needs_zenoh(&self, me: u32) -> bool {
        match self {
            Placement::Local => false,
            Placement::Zenoh => true,
            Placement::Remote(_) => me < SENDER_CONTROLLER_BASE || self.remote_area(me),
        }
    }
}

/// `n` distinct free loopback ports: all bound at once, then let go for
/// their users to take (a zenoh router or peers started next).
pub fn free_loopback_ports(n: usize) -> Result<Vec<u16>, Error> {
    let held: Vec<std::net::TcpListener> = (0..n)
        .map(|_| std::net::TcpListener::bind("127.0.0.1:0"))
        .collect::<Result<_, _>>()
        .map_err(|e| Error::Transport(format!("no free loopback ports for zenoh: {e}")))?;
    held.iter()
        .map(|l| l.local_addr().map(|a| a.port()))
        .collect::<Result<_, _>>()
        .map_err(|e| Error::Transport(format!("a free loopback port: {e}")))
}

/// The arguments that make `n` participants on this host a mesh of zenoh
/// peers: participant i listens on a loopback port of its own and connects
/// to those of participants 0..i, so every pair has a direct link.
pub fn mesh_args(n: usize) -> Result<Vec<Vec<String>>, Error> {
    let eps: Vec<String> = free_loopback_ports(n)?.iter().map(|p| format!("tcp/127.0.0.1:{p}")).collect();
    Ok((0..n)
        .map(|i| {
            let mut a = vec!["--transport".to_string(), "zenoh".into(), "--listen".into(), eps[i].clone()];
            for ep in &eps[..i] {
                a.extend(["--connect".into(), ep.clone()]);
            }
            a
        })
        .collect())
}

/// How a participant is to reach its peers (`cosim participant
/// --transport`, `--remote-areas`, `--connect`).
#[derive(Debug, Clone, Default)]
pub struct NetPlan {
    pub placement: Placement,
    /// Where to reach the zenoh router (or, with `listen`, the other peers): `tcp/HOST:PORT`.
    pub connect: Vec<String>,
    /// Where this participant listens as a zenoh peer (none: a client of the router).
    pub listen: Vec<String>,
    /// The iceoryx2 domain (prefix) of this participant's shared memory,
    /// when not the run id's: a host's own domain.
    pub ipc_domain: Option<String>,
}
