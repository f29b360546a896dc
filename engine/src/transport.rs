//! How a participant reaches its peers (docs/network.md). A [`Transport`]
//! opens a service's ends among the peers it reaches: [`SharedMemory`]
//! (iceoryx2: the `ipc` service variant for processes, `local` for threads
//! in tests) between participants on one host, and zenoh
//! (`zlink::Session`) for the links that cross hosts. [`Net`] composes
//! them by where each peer is: a service's [`Tx`] sends through one end
//! per transport its receivers need, its [`Rx`] takes from one. The
//! lockstep sees only [`Tx`] and [`Rx`]: the frames, their checks and
//! every failure behaviour are the same over each.
//!
//! A service whose receiver is on this host and whose senders are some
//! here, some remote (the plant's inputs when area 3 is remote) has one
//! receiving queue: a bridge thread (the remote transport's own) moves the
//! remote frames into the local iceoryx2 service, so one listener wakes
//! the receiver for both.

pub use crate::endpoint::{FrameSink, FrameSource, LostPeers, Transport};
use crate::error::Error;
use crate::failure::Failure;
use crate::multi::Ctx;
pub use crate::peers::{NetPlan, OnFrame, Placement, free_loopback_ports, mesh_args};
use iceoryx2::prelude::*;
use iceoryx2::service::Service;
use shared_types::services::{self, Ports};
use shared_types::{FrameHeader, Record};
use std::time::Duration;

/// What a wait asks when a peer is silent: the dead of this host's
/// iceoryx2 run, and the peers the remote transport lost.
#[derive(Clone)]
pub struct PeerWatch {
    run: String,
    lost: Option<LostPeers>,
}

impl PeerWatch {
    fn new(run: &str) -> PeerWatch {
        PeerWatch { run: run.to_string(), lost: None }
    }

    /// The first peer the remote transport lost (its sender id), if any.
    pub fn lost(&self) -> Option<u32> {
        self.lost.as_ref().and_then(|l| l().first().copied())
    }

    /// Names of the peers that died or were cut off.
    pub fn dead(&self) -> Vec<String> {
        // Liveness is a property of processes: ask the ipc variant (the
        // local variant's threads cannot die alone).
        let mut dead = crate::multi::dead_nodes::<ipc::Service>(&self.run);
        if let Some(l) = &self.lost {
            dead.extend(l().into_iter().map(|id| format!("{} (lost over zenoh)", crate::peers::sender_name(id))));
        }
        dead
    }
}

/// iceoryx2 shared memory: the participants on this host. Wake-ups are
/// counted (`shared_types::fanin`): a receiver is notified once, by the
/// last frame it sleeps for.
pub struct SharedMemory<S: Service> {
    node: Node<S>,
    /// The run's iceoryx2 domain (the counters' files carry its prefix).
    domain: String,
    my_id: u32,
}

impl<S: Service> SharedMemory<S> {
    fn rx(&self, name: &str, ports: Ports) -> Result<services::Rx<S>, Error> {
        Ok(services::rx_counted(&self.node, name, ports, Some((&self.domain, self.my_id)))?)
    }
}

impl<S: Service + 'static> Transport for SharedMemory<S> {
    fn sink(&self, name: &str, ports: Ports, receivers: &[u32]) -> Result<Box<dyn FrameSink>, Error> {
        let mut t = services::tx(&self.node, name, ports)?;
        t.receivers = receivers.len();
        t.count(&self.domain, self.my_id, receivers)?;
        Ok(Box::new(t))
    }

    fn source(&self, name: &str, ports: Ports) -> Result<Box<dyn FrameSource>, Error> {
        Ok(Box::new(ShmSource { rx: self.rx(name, ports)?, bridge: None, polls: Default::default() }))
    }
}

impl<S: Service> FrameSink for services::Tx<S> {
    fn connected(&self) -> bool {
        services::Tx::connected(self)
    }

    fn send(&self, header: FrameHeader, records: &[Record]) -> Result<(), Error> {
        Ok(services::Tx::send(self, header, records)?)
    }
}

/// A shared-memory receiving end, with the bridge that feeds it from
/// another transport, if any.
struct ShmSource<S: Service> {
    rx: services::Rx<S>,
    bridge: Option<Bridge>,
    /// The epoll sets of the waits on this and other sources (one per set, kept).
    polls: std::cell::RefCell<Vec<shared_types::fanin::Poll>>,
}

impl<S: Service + 'static> FrameSource for ShmSource<S> {
    fn take(&self, _name: &str, on: &mut OnFrame) -> Result<bool, Error> {
        if let Some(b) = &self.bridge {
            b.check()?;
        }
        let Some(sample) = self.rx.receive()? else {
            return Ok(false);
        };
        on(sample.user_header(), sample.payload())?;
        Ok(true)
    }

    fn wait(&self, _name: &str, due: &[u32], d: Duration) -> Result<(), Error> {
        Ok(self.rx.wait(due, d)?)
    }

    fn wait_all(
        &self,
        name: &str,
        due: &[u32],
        others: &[(&dyn FrameSource, &[u32])],
        d: Duration,
    ) -> Result<(), Error> {
        const MOST: usize = 4;
        let mut parts: [(&services::Rx<S>, &[u32]); MOST] = [(&self.rx, due); MOST];
        let mut fds = [0i32; MOST];
        let n = others.len() + 1;
        let Some(fd) = self.rx.fd().filter(|_| n <= MOST) else { return self.wait(name, due, d) };
        fds[0] = fd;
        for (i, (o, due)) in others.iter().enumerate() {
            match o.as_any().downcast_ref::<ShmSource<S>>().and_then(|o| Some((o, o.rx.fd()?))) {
                Some((o, fd)) => {
                    parts[i + 1] = (&o.rx, due);
                    fds[i + 1] = fd;
                }
                // Another transport's source: wait here alone.
                None => return self.wait(name, due, d),
            }
        }
        let mut polls = self.polls.borrow_mut();
        let at = match polls.iter().position(|p| p.fds() == &fds[..n]) {
            Some(at) => at,
            None => {
                polls.push(
                    shared_types::fanin::Poll::new(&fds[..n])
                        .map_err(|e| Error::Transport(format!("{name}: cannot watch its services: {e}")))?,
                );
                polls.len() - 1
            }
        };
        Ok(services::wait_all(&parts[..n], &polls[at], d)?)
    }

    fn as_any(&self) -> &dyn std::any::Any {
        self
    }
}

/// One participant's ends of the run's services: shared memory for the
/// peers on this host, a remote transport (zenoh) for the others.
pub struct Net<S: Service> {
    shm: SharedMemory<S>,
    remote: Option<Box<dyn Transport>>,
    ctx: Ctx,
    my_id: u32,
    watch: PeerWatch,
    /// The peers reached over the remote transport (whose end of the run is awaited).
    remote_peers: std::cell::RefCell<Vec<u32>>,
}

impl<S: Service + 'static> Net<S> {
    pub fn open(ctx: &Ctx, node_name: &str, my_id: u32) -> Result<Net<S>, Failure> {
        let node = crate::multi::node::<S>(ctx, node_name)?;
        let mut watch = PeerWatch::new(ctx.ipc_domain());
        let remote: Option<Box<dyn Transport>> = if ctx.net.placement.needs_zenoh(my_id) {
            #[cfg(feature = "zenoh")]
            {
                if ctx.net.connect.is_empty() && ctx.net.listen.is_empty() {
                    return Err(Error::Transport(format!(
                        "{}: a zenoh transport needs the run's router (--connect tcp/HOST:PORT)",
                        crate::peers::sender_name(my_id)
                    ))
                    .into());
                }
                Some(Box::new(crate::zlink::open_watching_the_run(ctx, my_id)?))
            }
            #[cfg(not(feature = "zenoh"))]
            return Err(
                Error::Transport("this cosim was built without zenoh (cargo build --features zenoh)".into()).into()
            );
        } else {
            None
        };
        watch.lost = remote.as_ref().and_then(|r| r.lost_peers());
        let shm = SharedMemory { node, domain: ctx.ipc_domain().to_string(), my_id };
        Ok(Net { shm, remote, ctx: ctx.clone(), my_id, watch, remote_peers: Default::default() })
    }

    /// The iceoryx2 node (for this host's own services: live injections).
    pub fn node(&self) -> &Node<S> {
        &self.shm.node
    }

    pub fn watch(&self) -> &PeerWatch {
        &self.watch
    }

    fn split(&self, peers: &[u32]) -> (Vec<u32>, Vec<u32>) {
        let p = &self.ctx.net.placement;
        let (remote, local): (Vec<u32>, Vec<u32>) = peers.iter().partition(|&&id| p.over_zenoh(self.my_id, id));
        let mut known = self.remote_peers.borrow_mut();
        for &r in &remote {
            if !known.contains(&r) {
                known.push(r);
            }
        }
        (local, remote)
    }

    /// The sending end of service `name` to `receivers` (sender ids): one
    /// end per transport they need, the network's first (its frames have
    /// further to go).
    pub fn tx(&self, name: &str, ports: Ports, receivers: &[u32]) -> Result<Tx, Error> {
        let (local, remote) = self.split(receivers);
        let mut ends = Vec::new();
        if let (Some(r), false) = (&self.remote, remote.is_empty()) {
            ends.push(r.sink(name, ports, &remote)?);
        }
        if !local.is_empty() {
            ends.push(self.shm.sink(name, ports, &local)?);
        }
        Ok(Tx { name: name.to_string(), ends, watch: self.watch.clone() })
    }

    /// The receiving end of service `name` from `senders` (sender ids).
    pub fn rx(&self, name: &str, ports: Ports, senders: &[u32]) -> Result<Rx, Error> {
        let (local, remote) = self.split(senders);
        let end = match (&self.remote, remote.is_empty(), local.is_empty()) {
            (Some(r), false, true) => r.source(name, ports)?,
            (Some(r), false, false) => {
                // Both: the remote frames join the local queue.
                let rx = self.shm.rx(name, ports)?;
                let remote = r.sendable_source(name, ports)?.ok_or_else(|| {
                    Error::Transport(format!("{name}: the remote transport cannot feed this host's queue"))
                })?;
                let bridge = Bridge::start::<S>(&self.ctx, name, ports, remote)?;
                Box::new(ShmSource { rx, bridge: Some(bridge), polls: Default::default() })
            }
            _ => self.shm.source(name, ports)?,
        };
        Ok(Rx { name: name.to_string(), end, watch: self.watch.clone() })
    }

    /// Every port exists: tell the peers (over the remote transport) that this one is here.
    pub fn ready(&self) -> Result<(), Error> {
        match &self.remote {
            Some(r) => r.ready(),
            None => Ok(()),
        }
    }

    /// The loop is over: say so, and keep what the remote transport still
    /// has to send until every remote peer is done or gone, within the
    /// timeout. Over shared memory nothing is needed: a sample outlives
    /// its sender.
    pub fn finish(&self) {
        if let Some(r) = &self.remote {
            r.finish(&self.remote_peers.borrow(), self.ctx.timeout);
        }
    }
}

/// The sending end of one service: one end per transport its receivers need.
pub struct Tx {
    pub name: String,
    ends: Vec<Box<dyn FrameSink>>,
    pub watch: PeerWatch,
}

impl Tx {
    /// Whether every receiver is connected (a frame sent before would vanish).
    pub fn connected(&self) -> bool {
        self.ends.iter().all(|e| e.connected())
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
        for e in &self.ends {
            e.send(header, records)?;
        }
        Ok(())
    }
}

/// The receiving end of one service.
pub struct Rx {
    pub name: String,
    end: Box<dyn FrameSource>,
    pub watch: PeerWatch,
}

impl Rx {
    /// Hand the next frame, if one is there, to `on` (over shared memory in
    /// place: nothing is copied); false if none is there.
    pub fn take(&self, on: &mut OnFrame) -> Result<bool, Error> {
        self.end.take(&self.name, on)
    }

    /// Block until a frame may be there, at most `d` (a wake-up may be
    /// spurious). `due`: the sender of each frame still awaited (over
    /// shared memory only the last of them wakes this participant).
    pub fn wait(&self, due: &[u32], d: Duration) -> Result<(), Error> {
        self.end.wait(&self.name, due, d)
    }

    /// Block until the frames due here and on `others` (this
    /// participant's next takes, with their senders) may all be there, at
    /// most `d`: over shared memory one wake-up for the set.
    pub fn wait_all(&self, due: &[u32], others: &[(&Rx, &[u32])], d: Duration) -> Result<(), Error> {
        const MOST: usize = 3;
        if others.is_empty() || others.len() > MOST {
            return self.end.wait(&self.name, due, d);
        }
        let mut ends: [(&dyn FrameSource, &[u32]); MOST] = [(&*self.end, due); MOST];
        for (i, (rx, due)) in others.iter().enumerate() {
            ends[i] = (&*rx.end, due);
        }
        self.end.wait_all(&self.name, due, &ends[..others.len()], d)
    }
}

/// Moves the frames a service receives over another transport (zenoh)
/// into its local iceoryx2 service (one publisher of its own), on a thread
/// of its own; a frame it cannot read stops it, and the receiver's next
/// take reports why.
pub struct Bridge {
    stop: std::sync::Arc<std::sync::atomic::AtomicBool>,
    error: std::sync::Arc<std::sync::Mutex<Option<String>>>,
    thread: Option<std::thread::JoinHandle<()>>,
}

impl Bridge {
    fn start<S: Service>(
        ctx: &Ctx,
        name: &str,
        ports: Ports,
        remote: Box<dyn FrameSource + Send>,
    ) -> Result<Bridge, Error> {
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
            while !st.load(Ordering::Relaxed) {
                let got = remote.wait(&name, &[], Duration::from_millis(50)).and_then(|_| {
                    while remote.take(&name, &mut |h: &FrameHeader, recs: &[Record]| Ok(tx.send(*h, recs)?))? {}
                    Ok(())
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
