//! The zenoh side of the transport (docs/network.md): one session per
//! participant at explicit endpoints, without scouting: a client of the
//! run's router (`cosim run --remote` hosts it), or a peer of a mesh of
//! direct links (`cosim run --transport zenoh`). A frame's key is its
//! service's name. A frame is one zenoh
//! sample: the 32-byte [`FrameHeader`] and its records, little-endian in
//! the `#[repr(C)]` layout of shared-types (the bytes an iceoryx2 sample
//! holds on x86-64 and arm64), so a Python peer decodes it with `struct`.
//!
//! Peers are watched through liveliness tokens: each participant declares
//! `cosim/<run>/live/alive/<sender>` once all its ports exist (a sender's
//! wait for its receivers' tokens is the connection barrier, as counting
//! subscribers is over shared memory) and `.../done/<sender>` when its
//! loop is over. A token that goes without its `done` is a peer lost: a
//! killed process closes its TCP connection, seen at once; a host that
//! vanishes is seen when its lease (1 s) runs out.

use crate::error::Error;
use crate::failure::{Failure, FailureKind};
use shared_types::{FrameHeader, Record};
use std::cell::RefCell;
use std::collections::BTreeSet;
use std::sync::{Arc, Mutex};
use std::time::Duration;
use zenoh::Wait;
use zenoh::handlers::FifoChannelHandler;
use zenoh::liveliness::LivelinessToken;
use zenoh::pubsub::{Publisher, Subscriber};
use zenoh::sample::{Sample, SampleKind};

/// Bytes of a frame header and of one record on the wire.
pub const HEADER_BYTES: usize = 32;
pub const RECORD_BYTES: usize = 56;

/// How long a link may stay silent before zenoh declares it lost (its
/// keep-alives run at a quarter of it).
pub const LEASE_MS: u64 = 1000;

/// Which peers this session has seen, finished or lost.
#[derive(Debug, Default)]
pub struct Book {
    pub alive: BTreeSet<u32>,
    pub done: BTreeSet<u32>,
    /// Tokens that went without their `done`: dead or cut off.
    pub lost: BTreeSet<u32>,
}

fn alive_key(run: &str, id: u32) -> String {
    format!("cosim/{run}/live/alive/{id}")
}

fn done_key(run: &str, id: u32) -> String {
    format!("cosim/{run}/live/done/{id}")
}

/// The zenoh configuration of a participant, no scouting, a short lease:
/// without `listen`, a client of the router at `connect`; with it, a peer
/// that listens there and connects to the peers at `connect` (a mesh of
/// direct links, as `cosim run --transport zenoh` builds on loopback).
/// Opening waits up to `connect_timeout` for every endpoint to answer.
pub fn participant_config(
    connect: &[String],
    listen: &[String],
    connect_timeout: Duration,
) -> Result<zenoh::Config, Error> {
    let mut c = base_config()?;
    let json = |v: &[String]| serde_json::to_string(v).map_err(|e| Error::Transport(format!("zenoh endpoints: {e}")));
    set(&mut c, "mode", if listen.is_empty() { "\"client\"" } else { "\"peer\"" })?;
    set(&mut c, "connect/endpoints", &json(connect)?)?;
    set(&mut c, "connect/timeout_ms", &connect_timeout.as_millis().to_string())?;
    set(&mut c, "connect/exit_on_failure", "true")?;
    set(&mut c, "listen/endpoints", &json(listen)?)?;
    Ok(c)
}

/// The run's router: listens at `listen`, routes between the participants.
pub fn router_config(listen: &[String]) -> Result<zenoh::Config, Error> {
    let mut c = base_config()?;
    let eps = serde_json::to_string(listen).map_err(|e| Error::Transport(format!("zenoh endpoints: {e}")))?;
    set(&mut c, "mode", "\"router\"")?;
    set(&mut c, "listen/endpoints", &eps)?;
    set(&mut c, "connect/endpoints", "[]")?;
    Ok(c)
}

fn base_config() -> Result<zenoh::Config, Error> {
    let mut c = zenoh::Config::default();
    set(&mut c, "scouting/multicast/enabled", "false")?;
    set(&mut c, "scouting/gossip/enabled", "false")?;
    set(&mut c, "transport/link/tx/lease", &LEASE_MS.to_string())?;
    // Each frame is written to the socket as it is put: no batching
    // pipeline (and so no priorities, which the lockstep does not need).
    // Frames (at most 57 kB) fit one 64 kB batch, as this mode requires.
    set(&mut c, "transport/unicast/lowlatency", "true")?;
    set(&mut c, "transport/unicast/qos/enabled", "false")?;
    // No timestamps, no admin space: nothing the lockstep does not use.
    set(&mut c, "timestamping/enabled", "false")?;
    set(&mut c, "adminspace/enabled", "false")?;
    Ok(c)
}

/// Open a zenoh session. zenoh reads its own `ZENOH_RUNTIME` variable
/// (thread pools) when its first session opens, and panics on a value it
/// cannot parse; that is turned into an error naming the variable.
fn open_session(config: zenoh::Config) -> Result<zenoh::Result<zenoh::Session>, Error> {
    let Some(v) = std::env::var_os("ZENOH_RUNTIME") else {
        return Ok(zenoh::open(config).wait());
    };
    let hook = std::panic::take_hook();
    std::panic::set_hook(Box::new(|_| {}));
    let r = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| zenoh::open(config).wait()));
    std::panic::set_hook(hook);
    r.map_err(|_| {
        Error::Transport(format!(
            "ZENOH_RUNTIME={} is not a zenoh runtime configuration (zenoh's own variable: fix or unset it)",
            v.to_string_lossy()
        ))
    })
}

/// A zenoh error as a user reads it: without the source file it came from.
fn said(e: impl std::fmt::Display) -> String {
    let t = e.to_string();
    match t.find(" at /") {
        Some(i) => t[..i].trim_end_matches('.').to_string(),
        None => t,
    }
}

fn set(c: &mut zenoh::Config, key: &str, value: &str) -> Result<(), Error> {
    c.insert_json5(key, value).map_err(|e| Error::Transport(format!("zenoh configuration {key} = {value}: {e}")))
}

/// An endpoint as the user gives it (`tcp/HOST:PORT`), checked before
/// anything starts.
pub fn check_endpoint(ep: &str) -> Result<(), Error> {
    let (proto, addr) = ep
        .split_once('/')
        .ok_or_else(|| Error::Transport(format!("endpoint '{ep}': use tcp/HOST:PORT (e.g. tcp/192.168.1.10:7447)")))?;
    if proto != "tcp" {
        return Err(Error::Transport(format!("endpoint '{ep}': only tcp is built in (tcp/HOST:PORT)")));
    }
    let (host, port) =
        addr.rsplit_once(':').ok_or_else(|| Error::Transport(format!("endpoint '{ep}': no port (tcp/HOST:PORT)")))?;
    if host.is_empty() || port.parse::<u16>().is_err() {
        return Err(Error::Transport(format!("endpoint '{ep}': host and a port 0-65535 are needed (tcp/HOST:PORT)")));
    }
    ep.parse::<zenoh::config::EndPoint>().map_err(|e| Error::Transport(format!("endpoint '{ep}': {e}")))?;
    Ok(())
}

/// The router of a run: lives as long as this value.
pub struct Router {
    _session: zenoh::Session,
    listen: Vec<String>,
    loopback: String,
}

impl Router {
    /// A router at `listen` and at a free loopback port, for the
    /// participants on this host.
    pub fn open(listen: &[String]) -> Result<Router, Error> {
        let port = crate::peers::free_loopback_ports(1)?[0];
        let loopback = format!("tcp/127.0.0.1:{port}");
        let mut all = vec![loopback.clone()];
        all.extend(listen.iter().filter(|l| **l != loopback).cloned());
        let session = open_session(router_config(&all)?)?
            .map_err(|e| Error::Transport(format!("zenoh router on {}: {}", all.join(", "), said(e))))?;
        Ok(Router { _session: session, listen: all, loopback })
    }

    /// Where it listens.
    pub fn locators(&self) -> Vec<String> {
        self.listen.clone()
    }

    /// Its loopback endpoint, for the participants on this host.
    pub fn loopback(&self) -> &str {
        &self.loopback
    }
}

/// One participant's session.
pub struct Session {
    session: zenoh::Session,
    run: String,
    my_id: u32,
    pub book: Arc<Mutex<Book>>,
    _watch: Subscriber<()>,
    tokens: Mutex<Vec<LivelinessToken>>,
}

impl Session {
    pub fn open(
        run: &str,
        my_id: u32,
        connect: &[String],
        listen: &[String],
        connect_timeout: Duration,
    ) -> Result<Session, Error> {
        let who = crate::peers::sender_name(my_id);
        let session = open_session(participant_config(connect, listen, connect_timeout)?)?.map_err(|e| {
            if listen.is_empty() {
                Error::Transport(format!(
                    "{who}: cannot reach the run's zenoh router at {}: {}",
                    connect.join(", "),
                    said(e)
                ))
            } else {
                Error::Transport(format!(
                    "{who}: zenoh peer at {} cannot reach {}: {}",
                    listen.join(", "),
                    connect.join(", "),
                    said(e)
                ))
            }
        })?;
        let book = Arc::new(Mutex::new(Book::default()));
        let b = book.clone();
        let prefix = format!("cosim/{run}/live/");
        let watch = session
            .liveliness()
            .declare_subscriber(format!("cosim/{run}/live/**"))
            .history(true)
            .callback(move |s: Sample| {
                let k = s.key_expr().as_str();
                let Some(rest) = k.strip_prefix(&prefix) else { return };
                let Some((what, id)) = rest.split_once('/') else { return };
                let Ok(id) = id.parse::<u32>() else { return };
                let mut b = b.lock().unwrap_or_else(|e| e.into_inner());
                match (what, s.kind()) {
                    ("alive", SampleKind::Put) => {
                        b.alive.insert(id);
                        b.lost.remove(&id);
                    }
                    ("alive", SampleKind::Delete) => {
                        b.alive.remove(&id);
                        if !b.done.contains(&id) {
                            b.lost.insert(id);
                        }
                    }
                    ("done", SampleKind::Put) => {
                        b.done.insert(id);
                    }
                    _ => {}
                }
            })
            .wait()
            .map_err(|e| Error::Transport(format!("{who}: zenoh liveliness: {e}")))?;
        Ok(Session { session, run: run.to_string(), my_id, book, _watch: watch, tokens: Mutex::new(Vec::new()) })
    }

    /// Declare this participant present (all its ports exist).
    pub fn ready(&self) -> Result<(), Error> {
        self.declare(&alive_key(&self.run, self.my_id))
    }

    /// Declare this participant's loop over.
    pub fn done(&self) -> Result<(), Error> {
        self.declare(&done_key(&self.run, self.my_id))
    }

    fn declare(&self, key: &str) -> Result<(), Error> {
        let t = self
            .session
            .liveliness()
            .declare_token(key)
            .wait()
            .map_err(|e| Error::Transport(format!("zenoh token {key}: {e}")))?;
        self.tokens.lock().unwrap_or_else(|e| e.into_inner()).push(t);
        Ok(())
    }

    pub fn lost(&self) -> Vec<u32> {
        self.book.lock().unwrap_or_else(|e| e.into_inner()).lost.iter().copied().collect()
    }

    pub fn all_alive(&self, ids: &[u32]) -> bool {
        let b = self.book.lock().unwrap_or_else(|e| e.into_inner());
        ids.iter().all(|i| b.alive.contains(i) || b.done.contains(i))
    }

    pub fn all_done_or_gone(&self, ids: &[u32]) -> bool {
        let b = self.book.lock().unwrap_or_else(|e| e.into_inner());
        ids.iter().all(|i| b.done.contains(i) || b.lost.contains(i))
    }

    pub fn tx(&self, service: &str, receivers: Vec<u32>) -> Result<ZTx, Error> {
        let publisher = self
            .session
            .declare_publisher(service.to_string())
            .congestion_control(zenoh::qos::CongestionControl::Block)
            .priority(zenoh::qos::Priority::RealTime)
            .express(true)
            .wait()
            .map_err(|e| Error::Transport(format!("zenoh publisher on {service}: {e}")))?;
        Ok(ZTx { publisher, receivers, book: self.book.clone(), buf: RefCell::new(Vec::new()) })
    }

    pub fn rx(&self, service: &str) -> Result<ZRx, Error> {
        let subscriber = self
            .session
            .declare_subscriber(service.to_string())
            .with(zenoh::handlers::FifoChannel::new(64))
            .wait()
            .map_err(|e| Error::Transport(format!("zenoh subscriber on {service}: {e}")))?;
        Ok(ZRx { subscriber, pending: RefCell::new(None), records: RefCell::new(Vec::new()) })
    }
}

/// The sending end of a service over zenoh.
pub struct ZTx {
    publisher: Publisher<'static>,
    receivers: Vec<u32>,
    book: Arc<Mutex<Book>>,
    buf: RefCell<Vec<u8>>,
}

impl ZTx {
    /// Every receiver has declared itself present (its subscriber exists).
    pub fn connected(&self) -> bool {
        let b = self.book.lock().unwrap_or_else(|e| e.into_inner());
        self.receivers.iter().all(|i| b.alive.contains(i))
    }

    pub fn send(&self, header: &FrameHeader, records: &[Record]) -> Result<(), Error> {
        let mut buf = self.buf.borrow_mut();
        encode_frame(header, records, &mut buf);
        self.publisher.put(buf.as_slice()).wait().map_err(|e| Error::Transport(format!("zenoh put: {e}")))
    }
}

/// The receiving end of a service over zenoh.
pub struct ZRx {
    subscriber: Subscriber<FifoChannelHandler<Sample>>,
    /// A sample a wait took off the queue, handed out by the next take.
    pending: RefCell<Option<Sample>>,
    records: RefCell<Vec<Record>>,
}

impl ZRx {
    /// Hand the next frame, if one is there, to `on`; false if none.
    pub fn take(&self, name: &str, on: &mut crate::peers::OnFrame) -> Result<bool, Error> {
        let sample = match self.pending.borrow_mut().take() {
            Some(s) => s,
            None => match self.subscriber.try_recv() {
                Ok(Some(s)) => s,
                Ok(None) => return Ok(false),
                Err(e) => return Err(Error::Transport(format!("{name}: zenoh receive: {e}"))),
            },
        };
        let bytes = sample.payload().to_bytes();
        let mut recs = self.records.borrow_mut();
        let h = decode_frame(&bytes, &mut recs).map_err(|e| Error::Transport(format!("{name}: {e}")))?;
        on(&h, &recs)?;
        Ok(true)
    }

    /// Block until a frame is there or `d` has passed.
    pub fn wait(&self, name: &str, d: Duration) -> Result<(), Error> {
        if self.pending.borrow().is_some() {
            return Ok(());
        }
        match self.subscriber.recv_timeout(d) {
            Ok(s) => {
                *self.pending.borrow_mut() = s;
                Ok(())
            }
            Err(e) => Err(Error::Transport(format!("{name}: zenoh receive: {e}"))),
        }
    }

    /// Block until the next frame (for a bridge thread): None after `d`.
    pub fn next(&self, d: Duration) -> Result<Option<Sample>, Error> {
        self.subscriber.recv_timeout(d).map_err(|e| Error::Transport(format!("zenoh receive: {e}")))
    }
}

/// Write a frame's bytes into `out` (cleared first).
pub fn encode_frame(h: &FrameHeader, records: &[Record], out: &mut Vec<u8>) {
    out.clear();
    out.extend_from_slice(&h.tick.to_le_bytes());
    out.extend_from_slice(&h.phase.to_le_bytes());
    out.extend_from_slice(&h.sender.to_le_bytes());
    out.extend_from_slice(&h.digest.to_le_bytes());
    out.extend_from_slice(&(records.len() as u32).to_le_bytes());
    out.extend_from_slice(&h.compute_ns.to_le_bytes());
    for r in records {
        out.extend_from_slice(&r.link.to_le_bytes());
        out.extend_from_slice(&r.kind.to_le_bytes());
        out.extend_from_slice(&r.sample_tick.to_le_bytes());
        out.extend_from_slice(&r.generator.to_le_bytes());
        out.extend_from_slice(&r.version.to_le_bytes());
        for f in r.f {
            out.extend_from_slice(&f.to_le_bytes());
        }
    }
}

/// Read a frame from its bytes (another host's: lengths checked; the
/// values are checked by the lockstep as those from shared memory are).
pub fn decode_frame(b: &[u8], records: &mut Vec<Record>) -> Result<FrameHeader, Error> {
    if b.len() < HEADER_BYTES || !(b.len() - HEADER_BYTES).is_multiple_of(RECORD_BYTES) {
        return Err(Error::Transport(format!(
            "a frame of {} bytes is not a {HEADER_BYTES}-byte header and whole {RECORD_BYTES}-byte records; rejected",
            b.len()
        )));
    }
    let u32_at = |i: usize| u32::from_le_bytes(b[i..i + 4].try_into().expect("4 bytes"));
    let u64_at = |i: usize| u64::from_le_bytes(b[i..i + 8].try_into().expect("8 bytes"));
    let h = FrameHeader {
        tick: u64_at(0),
        phase: u32_at(8),
        sender: u32_at(12),
        digest: u64_at(16),
        n_records: u32_at(24),
        compute_ns: u32_at(28),
    };
    let n = (b.len() - HEADER_BYTES) / RECORD_BYTES;
    if n > shared_types::MAX_RECORDS {
        return Err(Error::Transport(format!(
            "a frame of {n} records exceeds the {} a frame carries; rejected",
            shared_types::MAX_RECORDS
        )));
    }
    records.clear();
    for i in 0..n {
        let o = HEADER_BYTES + i * RECORD_BYTES;
        let f = |j: usize| f64::from_bits(u64_at(o + 24 + 8 * j));
        records.push(Record {
            link: u32_at(o),
            kind: u32_at(o + 4),
            sample_tick: u64_at(o + 8),
            generator: u32_at(o + 16),
            version: u32_at(o + 20),
            f: [f(0), f(1), f(2), f(3)],
        });
    }
    Ok(h)
}

/// zenoh as a transport: the links to participants on other hosts.
impl crate::endpoint::Transport for Session {
    fn sink(
        &self,
        name: &str,
        _ports: shared_types::services::Ports,
        receivers: &[u32],
    ) -> Result<Box<dyn crate::endpoint::FrameSink>, Error> {
        Ok(Box::new(self.tx(name, receivers.to_vec())?))
    }

    fn source(
        &self,
        name: &str,
        _ports: shared_types::services::Ports,
    ) -> Result<Box<dyn crate::endpoint::FrameSource>, Error> {
        Ok(Box::new(self.rx(name)?))
    }

    fn sendable_source(
        &self,
        name: &str,
        _ports: shared_types::services::Ports,
    ) -> Result<Option<Box<dyn crate::endpoint::FrameSource + Send>>, Error> {
        Ok(Some(Box::new(self.rx(name)?)))
    }

    fn ready(&self) -> Result<(), Error> {
        Session::ready(self)
    }

    fn finish(&self, peers: &[u32], timeout: Duration) {
        let _ = self.done();
        let start = std::time::Instant::now();
        while !self.all_done_or_gone(peers) && start.elapsed() < timeout {
            std::thread::sleep(Duration::from_millis(1));
        }
    }

    fn lost_peers(&self) -> Option<crate::endpoint::LostPeers> {
        let (book, me) = (self.book.clone(), self.my_id);
        Some(std::sync::Arc::new(move || {
            let b = book.lock().unwrap_or_else(|e| e.into_inner());
            b.lost.iter().copied().filter(|&id| id != me).collect()
        }))
    }
}

impl crate::endpoint::FrameSink for ZTx {
    fn connected(&self) -> bool {
        ZTx::connected(self)
    }

    fn send(&self, header: FrameHeader, records: &[Record]) -> Result<(), Error> {
        let h = FrameHeader { n_records: records.len() as u32, ..header };
        ZTx::send(self, &h, records)
    }
}

impl crate::endpoint::FrameSource for ZRx {
    fn take(&self, name: &str, on: &mut crate::peers::OnFrame) -> Result<bool, Error> {
        ZRx::take(self, name, on)
    }

    fn wait(&self, name: &str, _due: &[u32], d: Duration) -> Result<(), Error> {
        // zenoh wakes this participant per frame: nothing to count.
        ZRx::wait(self, name, d)
    }

    fn as_any(&self) -> &dyn std::any::Any {
        self
    }
}

/// Open this participant's zenoh session while watching the run: opening
/// blocks until every endpoint answers (up to the join window), and a peer
/// killed before it listens would keep it there; meanwhile the run's stop
/// file, a stop request and the orchestrator's death end the wait at once,
/// as they end every other wait before tick 0.
pub(crate) fn open_watching_the_run(ctx: &crate::multi::Ctx, my_id: u32) -> Result<Session, Failure> {
    let me = crate::peers::sender_name(my_id);
    let (run, connect, listen) = (ctx.run_id.clone(), ctx.net.connect.clone(), ctx.net.listen.clone());
    let limit = ctx.timeout.max(ctx.join);
    let (tx, rx) = std::sync::mpsc::channel();
    std::thread::Builder::new()
        .name("zenoh-open".into())
        .spawn(move || {
            let _ = tx.send(Session::open(&run, my_id, &connect, &listen, limit));
        })
        .map_err(|e| Error::Transport(format!("{me}: cannot start the zenoh session: {e}")))?;
    loop {
        match rx.recv_timeout(std::time::Duration::from_millis(10)) {
            Ok(session) => return session.map_err(Failure::from),
            Err(std::sync::mpsc::RecvTimeoutError::Disconnected) => {
                return Err(Error::Transport(format!("{me}: the zenoh session could not be opened")).into());
            }
            Err(std::sync::mpsc::RecvTimeoutError::Timeout) => {
                // Still connecting: tick 0 is the one this participant is at.
                if crate::multi::stop_requested() {
                    let m = format!("{me}: stopped on request while waiting for peers to connect");
                    return Err(Failure::new(FailureKind::Interrupted, Some(0), m));
                }
                crate::multi::check_orchestrator(&me, 0)
                    .map_err(|m| Failure::new(FailureKind::OrchestratorGone, Some(0), m.to_string()))?;
                if let Ok(t) = std::fs::read_to_string(crate::stop::stop_file(&ctx.run_id)) {
                    let m = crate::stop::stop_file_message(&me, &t, None);
                    return Err(Failure::new(FailureKind::FollowedStop, Some(0), m));
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A frame survives the wire bit for bit, NaN payloads included (the
    /// lockstep refuses them; the codec must not hide them), and a cut
    /// frame is refused by its length.
    #[test]
    fn frames_survive_the_wire() {
        let h =
            FrameHeader { tick: 7, phase: 5, sender: 102, digest: 0xdead_beef_0123_4567, n_records: 2, compute_ns: 0 };
        let recs = [
            Record { link: 3, kind: 1, sample_tick: 6, generator: 9, version: 2, f: [0.1, -2.5, f64::NAN, 1e-300] },
            Record::EMPTY,
        ];
        let mut b = Vec::new();
        encode_frame(&h, &recs, &mut b);
        assert_eq!(b.len(), HEADER_BYTES + 2 * RECORD_BYTES);
        let mut back = Vec::new();
        assert_eq!(decode_frame(&b, &mut back).unwrap(), h);
        assert_eq!(back.len(), 2);
        for (a, r) in back.iter().zip(&recs) {
            assert_eq!(
                (a.link, a.kind, a.sample_tick, a.generator, a.version),
                (r.link, r.kind, r.sample_tick, r.generator, r.version)
            );
            assert!(a.f.iter().zip(&r.f).all(|(x, y)| x.to_bits() == y.to_bits()));
        }
        let e = decode_frame(&b[..b.len() - 1], &mut back).unwrap_err().to_string();
        assert!(e.contains("not a 32-byte header and whole 56-byte records"), "{e}");
        assert!(decode_frame(&b[..10], &mut back).is_err());
    }

    #[test]
    fn endpoints_are_checked() {
        assert!(check_endpoint("tcp/127.0.0.1:7447").is_ok());
        assert!(check_endpoint("tcp/plant-pc.lab:7447").is_ok());
        for bad in ["127.0.0.1:7447", "udp/1.2.3.4:7447", "tcp/1.2.3.4", "tcp/:7447", "tcp/1.2.3.4:99999"] {
            assert!(check_endpoint(bad).is_err(), "{bad}");
        }
    }
}
