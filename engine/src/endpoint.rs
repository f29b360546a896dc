//! What a transport is: it opens a service's ends among the peers it
//! reaches (the `transport` module composes the implementations by where
//! each peer is; docs/architecture.md, "Transports").

use crate::error::Error;
use crate::peers::OnFrame;
use shared_types::services::Ports;
use shared_types::{FrameHeader, Record};
use std::time::Duration;

/// Which peers a transport has lost (sender ids), asked at each wait.
pub type LostPeers = std::sync::Arc<dyn Fn() -> Vec<u32> + Send + Sync>;

/// One way a service's frames leave this participant: toward the
/// receivers one transport reaches.
pub trait FrameSink {
    /// Whether every receiver this end serves is connected (a frame sent
    /// before would vanish).
    fn connected(&self) -> bool;
    fn send(&self, header: FrameHeader, records: &[Record]) -> Result<(), Error>;
}

/// One way a service's frames reach this participant.
pub trait FrameSource {
    /// Hand the next frame, if one is there, to `on`; false if none.
    fn take(&self, name: &str, on: &mut OnFrame) -> Result<bool, Error>;
    /// Block until a frame may be there, at most `d` (a wake-up may be
    /// spurious). `due`: the sender of each frame still awaited, one entry
    /// per frame (a transport may wake only for the last of them).
    fn wait(&self, name: &str, due: &[u32], d: Duration) -> Result<(), Error>;
    /// Block until the frames due here and on `others` (sources of the
    /// same participant, each with the senders of its frames still
    /// awaited) may all be there, at most `d`: one wake-up where the
    /// transport can count them; otherwise a wait on this source alone.
    fn wait_all(
        &self,
        name: &str,
        due: &[u32],
        others: &[(&dyn FrameSource, &[u32])],
        d: Duration,
    ) -> Result<(), Error> {
        let _ = others;
        self.wait(name, due, d)
    }
    /// The source as `Any` (a transport finds its own kind among `others`).
    fn as_any(&self) -> &dyn std::any::Any;
}

/// A way to reach peers: it opens a service's ends among the peers it
/// reaches, says when this participant's ports exist, and keeps what it
/// still has to deliver at the end.
pub trait Transport {
    /// The sending end of service `name` toward `receivers` (sender ids).
    fn sink(&self, name: &str, ports: Ports, receivers: &[u32]) -> Result<Box<dyn FrameSink>, Error>;
    /// The receiving end of service `name`.
    fn source(&self, name: &str, ports: Ports) -> Result<Box<dyn FrameSource>, Error>;
    /// A receiving end that can move to a thread of its own (a bridge into
    /// this host's shared memory); None where the transport's ends cannot.
    fn sendable_source(&self, _name: &str, _ports: Ports) -> Result<Option<Box<dyn FrameSource + Send>>, Error> {
        Ok(None)
    }
    /// Every port exists: tell the peers that this one is here.
    fn ready(&self) -> Result<(), Error> {
        Ok(())
    }
    /// The loop is over: keep what is still to be delivered until every
    /// one of `peers` is done or gone, within `timeout`.
    fn finish(&self, _peers: &[u32], _timeout: Duration) {}
    /// The peers this transport has lost, for the waits to ask.
    fn lost_peers(&self) -> Option<LostPeers> {
        None
    }
}
