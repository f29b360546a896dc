//! How a participant reaches its peers (docs/network.md): iceoryx2 shared
//! memory between participants on one host (the `ipc` service variant for
//! processes, `local` for threads in tests), zenoh for the links that
//! cross hosts. The lockstep sees only [`Tx`] and [`Rx`]: the frames, their
//! checks and every failure behaviour are the same over each.
//!
//! A service whose receiver is on this host and whose senders are some
//! here, some remote (the plant's inputs when area 3 is remote) has one
//! receiving queue: a bridge thread moves the remote frames into the
//! local iceoryx2 service, so one listener wakes the receiver for both.

use crate::error::Error;
use crate::failure::Failure;
#[cfg(feature = "zenoh")]
use crate::failure::FailureKind;
use crate::multi::Ctx;
pub use crate::peers::{NetPlan, OnFrame, Placement, free_loopback_ports, mesh_args};
use iceoryx2::prelude::*;
use iceoryx2::service::Service;
use shared_types::services::{self, Ports};
use shared_types::{FrameHeader, Record};
use std::time::Duration;

/// What a wait asks when a peer is silent: the dead of this host's
/// iceoryx2 run, and the peers zenoh lost.
#[derive(Clone)]
pub struct PeerWatch {
    run: String,
    #[cfg(feature = "zenoh")]
    me: u32,
    #[cfg(feature = "zenoh")]
    book: Option<std::sync::Arc<std::sync::Mutex<crate::zlink::Book>>>,
}

impl PeerWatch {
    /// The first peer zenoh lost (its sender id), if any.
    pub fn lost(&self) -> Option<u32> {
        #[cfg(feature = "zenoh")]
        if let Some(b) = &self.book {
            let b = b.lock().unwrap_or_else(|e| e.into_inner());
            return b.lost.iter().copied().find(|&id| id != self.me);
        }
        None
    }

    /// Names of the peers that died or were cut off.
    pub fn dead(&self) -> Vec<String> {
        // Liveness is a property of processes: ask the ipc variant (the
        // local variant's threads cannot die alone).
        #[allow(unused_mut)]
        let mut dead = crate::multi::dead_nodes::<ipc::Service>(&self.run);
        #[cfg(feature = "zenoh")]
        if let Some(b) = &self.book {
            let b = b.lock().unwrap_or_else(|e| e.into_inner());
            dead.extend(
                b.lost
                    .iter()
                    .filter(|&&id| id != self.me)
                    .map(|&id| format!("{} (lost over zenoh)", crate::peers::sender_name(id))),
            );
        }
        dead
    }
}

/// One participant's ends of the run's services.
pub struct Net<S: Service> {
    node: Node<S>,
    ctx: Ctx,
    my_id: u32,
    watch: PeerWatch,
    #[cfg(feature = "zenoh")]
    zenoh: Option<crate::zlink::Session>,
    /// The peers reached over zenoh (whose end of the run is awaited).
    zenoh_peers: std::cell::RefCell<Vec<u32>>,
}

/// Open this participant's zenoh session while watching the run: opening
/// blocks until every endpoint answers (up to the join window), and a peer
/// killed before it listens would keep it there; meanwhile the run's stop
/// file, a stop request and the orchestrator's death end the wait at once,
/// as they end every other wait before tick 0.
#[cfg(feature = "zenoh")]
fn open_zenoh_watching_the_run(ctx: &Ctx, my_id: u32) -> Result<crate::zlink::Session, Failure> {
    let me = crate::peers::sender_name(my_id);
    let (run, connect, listen) = (ctx.run_id.clone(), ctx.net.connect.clone(), ctx.net.listen.clone());
    let limit = ctx.timeout.max(ctx.join);
    let (tx, rx) = std::sync::mpsc::channel();
    std::thread::Builder::new()
        .name("zenoh-open".into())
        .spawn(move || {
            let _ = tx.send(crate::zlink::Session::open(&run, my_id, &connect, &listen, limit));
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

impl<S: Service> Net<S> {
    pub fn open(ctx: &Ctx, node_name: &str, my_id: u32) -> Result<Net<S>, Failure> {
        let node = crate::multi::node::<S>(ctx, node_name)?;
        #[cfg(feature = "zenoh")]
        let zenoh = if ctx.net.placement.needs_zenoh(my_id) {
            if ctx.net.connect.is_empty() && ctx.net.listen.is_empty() {
                return Err(Error::Transport(format!(
                    "{}: a zenoh transport needs the run's router (--connect tcp/HOST:PORT)",
                    crate::peers::sender_name(my_id)
                ))
                .into());
            }
            Some(open_zenoh_watching_the_run(ctx, my_id)?)
        } else {
            None
        };
        #[cfg(not(feature = "zenoh"))]
        if ctx.net.placement.uses_zenoh() {
            return Err(
                Error::Transport("this cosim was built without zenoh (cargo build --features zenoh)".into()).into()
            );
        }
        let watch = PeerWatch {
            run: ctx.ipc_domain().to_string(),
            #[cfg(feature = "zenoh")]
            me: my_id,
            #[cfg(feature = "zenoh")]
            book: zenoh.as_ref().map(|z| z.book.clone()),
        };
        Ok(Net {
            node,
            ctx: ctx.clone(),
            my_id,
            watch,
            #[cfg(feature = "zenoh")]
            zenoh,
            zenoh_peers: Default::default(),
        })
    }

    /// The iceoryx2 node (for this host's own services: live injections).
    pub fn node(&self) -> &Node<S> {
        &self.node
    }

    pub fn watch(&self) -> &PeerWatch {
        &self.watch
    }

    fn split(&self, peers: &[u32]) -> (Vec<u32>, Vec<u32>) {
        let p = &self.ctx.net.placement;
        let (remote, local): (Vec<u32>, Vec<u32>) = peers.iter().partition(|&&id| p.over_zenoh(self.my_id, id));
        let mut known = self.zenoh_peers.borrow_mut();
        for &r in &remote {
            if !known.contains(&r) {
                known.push(r);
            }
        }
        (local, remote)
    }

    /// The sending end of service `name` to `receivers` (sender ids).
    pub fn tx(&self, name: &str, ports: Ports, receivers: &[u32]) -> Result<Tx<S>, Error> {
        let (local, remote) = self.split(receivers);
        let ipc = if local.is_empty() {
            None
        } else {
            let mut t = services::tx(&self.node, name, ports)?;
            t.receivers = local.len();
            Some(t)
        };
        #[cfg(feature = "zenoh")]
        let zenoh = match (&self.zenoh, remote.is_empty()) {
            (Some(z), false) => Some(z.tx(name, remote)?),
            _ => None,
        };
        #[cfg(not(feature = "zenoh"))]
        let _ = remote;
        Ok(Tx {
            name: name.to_string(),
            ipc,
            #[cfg(feature = "zenoh")]
            zenoh,
            watch: self.watch.clone(),
        })
    }

    /// The receiving end of service `name` from `senders` (sender ids).
    pub fn rx(&self, name: &str, ports: Ports, senders: &[u32]) -> Result<Rx<S>, Error> {
        let (local, remote) = self.split(senders);
        #[cfg(not(feature = "zenoh"))]
        let _ = remote;
        #[cfg(feature = "zenoh")]
        if let Some(z) = &self.zenoh
            && !remote.is_empty()
        {
            let zrx = z.rx(name)?;
            if local.is_empty() {
                return Ok(Rx { name: name.to_string(), end: RxEnd::Zenoh(zrx), watch: self.watch.clone() });
            }
            // Both: the remote frames join the local queue.
            let rx = services::rx(&self.node, name, ports)?;
            let bridge = Bridge::start::<S>(&self.ctx, name, ports, zrx)?;
            return Ok(Rx { name: name.to_string(), end: RxEnd::Ipc(rx, Some(bridge)), watch: self.watch.clone() });
        }
        let _ = local;
        let rx = services::rx(&self.node, name, ports)?;
        Ok(Rx { name: name.to_string(), end: RxEnd::Ipc(rx, None), watch: self.watch.clone() })
    }

    /// Every port exists: tell the peers (over zenoh) that this one is here.
    pub fn ready(&self) -> Result<(), Error> {
        #[cfg(feature = "zenoh")]
        if let Some(z) = &self.zenoh {
            z.ready()?;
        }
        Ok(())
    }

    /// The loop is over: say so, and keep the session (and what it still
    /// has to send) until every zenoh peer is done or gone, within the
    /// timeout. Over shared memory nothing is needed: a sample outlives
    /// its sender.
    pub fn finish(&self) {
        #[cfg(feature = "zenoh")]
        if let Some(z) = &self.zenoh {
            let _ = z.done();
            let peers = self.zenoh_peers.borrow().clone();
            let start = std::time::Instant::now();
            while !z.all_done_or_gone(&peers) && start.elapsed() < self.ctx.timeout {
                std::thread::sleep(Duration::from_millis(1));
            }
        }
    }
}

/// The sending end of one service: over iceoryx2 to the receivers on this
/// host, over zenoh to the others.
pub struct Tx<S: Service> {
    pub name: String,
    ipc: Option<services::Tx<S>>,
    #[cfg(feature = "zenoh")]
    zenoh: Option<crate::zlink::ZTx>,
    pub watch: PeerWatch,
}

impl<S: Service> Tx<S> {
    /// Whether every receiver is connected (a frame sent before would vanish).
    pub fn connected(&self) -> bool {
        #[cfg(feature = "zenoh")]
        if let Some(z) = &self.zenoh
            && !z.connected()
        {
            return false;
        }
        self.ipc.as_ref().is_none_or(|t| t.connected())
    }

    pub fn send(&self, header: FrameHeader, records: &[Record]) -> Result<(), Error> {
        if records.len() > shared_types::MAX_RECORDS {
            return Err(Error::Transport(format!(
                "{}: {} records exceed the {} a frame carries",
                self.name,
                records.len(),
                shared_types::MAX_RECORDS
            )));
        }
        // The network first: its frames have further to go.
        #[cfg(feature = "zenoh")]
        if let Some(z) = &self.zenoh {
            let h = FrameHeader { n_records: records.len() as u32, ..header };
            z.send(&h, records).map_err(|e| Error::Transport(format!("{}: {e}", self.name)))?;
        }
        if let Some(t) = &self.ipc {
            t.send(header, records)?;
        }
        Ok(())
    }
}

enum RxEnd<S: Service> {
    Ipc(services::Rx<S>, Option<Bridge>),
    #[cfg(feature = "zenoh")]
    Zenoh(crate::zlink::ZRx),
}

/// The receiving end of one service.
pub struct Rx<S: Service> {
    pub name: String,
    end: RxEnd<S>,
    pub watch: PeerWatch,
}

impl<S: Service> Rx<S> {
    /// Hand the next frame, if one is there, to `on` (over shared memory in
    /// place: nothing is copied); false if none is there.
    pub fn take(&self, on: &mut OnFrame) -> Result<bool, Error> {
        match &self.end {
            RxEnd::Ipc(rx, bridge) => {
                if let Some(b) = bridge {
                    b.check()?;
                }
                let Some(sample) = rx
                    .subscriber
                    .receive()
                    .map_err(|e| Error::Transport(format!("receive on {}: {e:?}", self.name)))?
                else {
                    return Ok(false);
                };
                on(sample.user_header(), sample.payload())?;
                Ok(true)
            }
            #[cfg(feature = "zenoh")]
            RxEnd::Zenoh(z) => z.take(&self.name, on),
        }
    }

    /// Block until a frame may be there, at most `d` (a wake-up may be spurious).
    pub fn wait(&self, d: Duration) -> Result<(), Error> {
        match &self.end {
            RxEnd::Ipc(rx, _) => {
                rx.listener
                    .timed_wait(|_| {}, d)
                    .map_err(|e| Error::Transport(format!("wait on {}: {e:?}", self.name)))?;
                Ok(())
            }
            #[cfg(feature = "zenoh")]
            RxEnd::Zenoh(z) => z.wait(&self.name, d),
        }
    }
}

/// Moves the frames a service receives over zenoh into its local iceoryx2
/// service (one publisher of its own), on a thread of its own; a frame it
/// cannot read stops it, and the receiver's next take reports why.
pub struct Bridge {
    stop: std::sync::Arc<std::sync::atomic::AtomicBool>,
    error: std::sync::Arc<std::sync::Mutex<Option<String>>>,
    thread: Option<std::thread::JoinHandle<()>>,
}

impl Bridge {
    #[cfg(feature = "zenoh")]
    fn start<S: Service>(ctx: &Ctx, name: &str, ports: Ports, zrx: crate::zlink::ZRx) -> Result<Bridge, Error> {
        use std::sync::atomic::Ordering;
        let stop = std::sync::Arc::new(std::sync::atomic::AtomicBool::new(false));
        let error = std::sync::Arc::new(std::sync::Mutex::new(None));
        let (ready_tx, ready_rx) = std::sync::mpsc::channel::<Result<(), Error>>();
        let (ctx, name) = (ctx.clone(), name.to_string());
        let (st, er) = (stop.clone(), error.clone());
        let thread = std::thread::spawn(move || {
            // The iceoryx2 ports live on this thread.
            let made = crate::multi::node::<S>(&ctx, "zenoh-bridge").and_then(|node| {
                let mut tx = services::tx(&node, &name, ports)?;
                tx.receivers = 1;
                Ok((node, tx))
            });
            let (_node, tx) = match made {
                Ok(x) => {
                    let _ = ready_tx.send(Ok(()));
                    x
                }
                Err(e) => {
                    let _ = ready_tx.send(Err(e));
                    return;
                }
            };
            let mut recs = Vec::new();
            while !st.load(Ordering::Relaxed) {
                let got = zrx.next(Duration::from_millis(50)).and_then(|s| match s {
                    None => Ok(()),
                    Some(s) => {
                        let h = crate::zlink::decode_frame(&s.payload().to_bytes(), &mut recs)?;
                        tx.send(h, &recs).map_err(Error::from)
                    }
                });
                if let Err(e) = got {
                    *er.lock().unwrap_or_else(|e| e.into_inner()) = Some(format!("{name} (from zenoh): {e}"));
                    // Wake the receiver so it sees the error.
                    let _ = tx.notifier.notify();
                    return;
                }
            }
        });
        ready_rx.recv().map_err(|_| Error::Transport("the zenoh bridge thread failed to start".into()))??;
        Ok(Bridge { stop, error, thread: Some(thread) })
    }

    fn check(&self) -> Result<(), Error> {
        match self.error.lock().unwrap_or_else(|e| e.into_inner()).as_ref() {
            Some(e) => Err(Error::Transport(e.clone())),
            None => Ok(()),
        }
    }
}

impl Drop for Bridge {
    fn drop(&mut self) {
        self.stop.store(true, std::sync::atomic::Ordering::Relaxed);
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
    }
}
