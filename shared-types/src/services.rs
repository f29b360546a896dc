//! Service names and QoS, built in one place for every process.
//!
//! Topology (protocol v2, docs/protocol.md): the plant publishes each
//! tick's measurements once to everyone (`cosim/<run>/v2/plant->all`);
//! the controllers send their ESS inputs straight to the plant
//! (`v2/ctrl->plant`, one publisher per area) and what travels on links to
//! the emulator (`v2/ctrl->emu`); the emulator sends each area what its
//! links deliver (`v2/emu->ctrl<area>`). Each publish-subscribe service has
//! an event service of the same name for wake-ups. At most three frames
//! are in flight per connection (the emulator works one tick ahead), so a
//! buffer of 8 never fills; safe overflow is off, so iceoryx2 never drops.

use crate::fanin::Slot;
use crate::{FrameHeader, MAX_RECORDS, Record};
use iceoryx2::port::listener::Listener;
use iceoryx2::port::notifier::Notifier;
use iceoryx2::port::publisher::Publisher;
use iceoryx2::port::subscriber::Subscriber;
use iceoryx2::prelude::*;
use iceoryx2::service::Service;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering::Relaxed};

pub const SUBSCRIBER_BUFFER: usize = 8;

/// The plant's measurements of each tick, to the emulator and every controller.
pub fn plant_to_all(run: &str) -> String {
    format!("cosim/{run}/v2/plant->all")
}
/// Every area controller's ESS inputs, to the plant.
pub fn ctrl_to_plant(run: &str) -> String {
    format!("cosim/{run}/v2/ctrl->plant")
}
/// Central commands and DiPFL references, to the emulator's links.
pub fn ctrl_to_emu(run: &str) -> String {
    format!("cosim/{run}/v2/ctrl->emu")
}
/// What the links deliver to area `area` (1-based).
pub fn emu_to_ctrl(run: &str, area: usize) -> String {
    format!("cosim/{run}/v2/emu->ctrl{area}")
}

/// How many ports a service has: every participant opens a service with
/// the same numbers (an external participant too: `cosim external-info`
/// prints them).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Ports {
    pub publishers: usize,
    pub subscribers: usize,
    pub nodes: usize,
}

impl Ports {
    /// One publisher, one subscriber (emulator -> area, ping-pong).
    pub const ONE_TO_ONE: Ports = Ports { publishers: 1, subscribers: 1, nodes: 2 };
    /// The plant to the emulator and `areas` controllers.
    pub fn plant_to_all(areas: usize) -> Ports {
        Ports { publishers: 1, subscribers: areas + 1, nodes: areas + 2 }
    }
    /// `areas` controllers to one receiver (the plant or the emulator).
    pub fn ctrls_to_one(areas: usize) -> Ports {
        Ports { publishers: areas, subscribers: 1, nodes: areas + 1 }
    }
}

/// The run's control service: live injections (any number of senders).
pub fn control(run: &str) -> String {
    format!("cosim/{run}/control")
}

/// The acknowledgement event of the control service: the emulator
/// notifies, each concurrent `cosim inject` listens.
const CONTROL_ACK_PORTS: Ports = Ports { publishers: 2, subscribers: 64, nodes: 80 };

type ControlService<S> = iceoryx2::service::port_factory::publish_subscribe::PortFactory<S, crate::Injection, ()>;

/// Why a service of a run could not be used.
#[derive(Debug, thiserror::Error)]
pub enum ServiceError {
    /// iceoryx2 refused to open, create or use a service or port (`what`
    /// names it; `detail` is iceoryx2's own error).
    #[error("{what}: {detail}")]
    Iceoryx2 { what: String, detail: String },
    /// A run id iceoryx2 cannot use as its files' prefix.
    #[error("run id '{run}': {detail}")]
    RunId { run: String, detail: String },
    /// A frame holds more records than a frame carries.
    #[error("{service}: {n} records exceed the {max} a frame carries")]
    TooManyRecords { service: String, n: usize, max: usize },
    /// `cosim inject`: nobody listens for injections on this run.
    #[error("run '{run}' has no emulator listening (is it running?)")]
    NoEmulator { run: String },
    #[error("run '{run}': the injection reached no emulator")]
    NotDelivered { run: String },
    /// The emulator refused the injection (its reason).
    #[error("run '{run}' refused the injection at tick {tick}: {reason}")]
    Refused { run: String, tick: u64, reason: String },
    #[error("run '{run}' did not confirm the injection within {timeout:?}")]
    NotConfirmed { run: String, timeout: std::time::Duration },
}

impl ServiceError {
    fn iceoryx2(what: impl Into<String>, e: impl std::fmt::Debug) -> ServiceError {
        ServiceError::Iceoryx2 { what: what.into(), detail: format!("{e:?}") }
    }
}

fn open_control<S: Service>(node: &Node<S>, run: &str) -> Result<ControlService<S>, ServiceError> {
    let name = control(run);
    let sn = ServiceName::new(&name).map_err(|e| ServiceError::iceoryx2(format!("service {name}"), e))?;
    node.service_builder(&sn)
        .publish_subscribe::<crate::Injection>()
        .enable_safe_overflow(false)
        .subscriber_max_buffer_size(64)
        .history_size(0)
        .max_publishers(64)
        // The emulator (the run's links) and the plant (the devices' links).
        .max_subscribers(4)
        .max_nodes(80)
        .open_or_create()
        .map_err(|e| ServiceError::iceoryx2(format!("service {name}"), e))
}

type ReplyService<S> = iceoryx2::service::port_factory::publish_subscribe::PortFactory<S, crate::InjectionReply, ()>;

/// The emulator's answers, one per injection, to every `cosim inject`.
fn open_reply<S: Service>(node: &Node<S>, run: &str) -> Result<ReplyService<S>, ServiceError> {
    let name = format!("{}-reply", control(run));
    let sn = ServiceName::new(&name).map_err(|e| ServiceError::iceoryx2(format!("service {name}"), e))?;
    node.service_builder(&sn)
        .publish_subscribe::<crate::InjectionReply>()
        .enable_safe_overflow(true)
        .subscriber_max_buffer_size(64)
        .history_size(0)
        .max_publishers(2)
        .max_subscribers(64)
        .max_nodes(80)
        .open_or_create()
        .map_err(|e| ServiceError::iceoryx2(format!("service {name}"), e))
}

/// The emulator's end of the control service: the injections, the
/// publisher of its answers, and the notifier that wakes the senders.
pub struct ControlRx<S: Service> {
    pub injections: Subscriber<S, crate::Injection, ()>,
    pub replies: Publisher<S, crate::InjectionReply, ()>,
    pub ack: Notifier<S>,
}

pub fn control_rx<S: Service>(node: &Node<S>, run: &str) -> Result<ControlRx<S>, ServiceError> {
    let injections = open_control(node, run)?
        .subscriber_builder()
        .buffer_size(64)
        .create()
        .map_err(|e| ServiceError::iceoryx2("control subscriber", e))?;
    // Safe overflow on the answers: a sender that went away must never
    // block the emulator.
    let replies = open_reply(node, run)?
        .publisher_builder()
        .backpressure_strategy(BackpressureStrategy::DiscardData)
        .create()
        .map_err(|e| ServiceError::iceoryx2("control reply publisher", e))?;
    let ack = open_event(node, &format!("{}-ack", control(run)), CONTROL_ACK_PORTS)?
        .notifier_builder()
        .create()
        .map_err(|e| ServiceError::iceoryx2("control acknowledgement notifier", e))?;
    Ok(ControlRx { injections, replies, ack })
}

/// Send one injection to a running run and wait (up to `timeout`) for the
/// emulator's answer to this very injection (matched by this publisher's
/// id, so concurrent senders never take each other's answers); fails if
/// no emulator listens, if the emulator refused it, or on the timeout.
pub fn send_injection(
    node: &Node<ipc::Service>,
    run: &str,
    inj: crate::Injection,
    timeout: std::time::Duration,
) -> Result<crate::InjectionReply, ServiceError> {
    let svc = open_control(node, run)?;
    let replies = open_reply(node, run)?
        .subscriber_builder()
        .buffer_size(64)
        .create()
        .map_err(|e| ServiceError::iceoryx2("control reply subscriber", e))?;
    let ack = open_event(node, &format!("{}-ack", control(run)), CONTROL_ACK_PORTS)?
        .listener_builder()
        .create()
        .map_err(|e| ServiceError::iceoryx2("control acknowledgement listener", e))?;
    if svc.dynamic_config().number_of_subscribers() == 0 {
        return Err(ServiceError::NoEmulator { run: run.to_string() });
    }
    let publisher = svc
        .publisher_builder()
        .backpressure_strategy(BackpressureStrategy::RetryUntilDelivered)
        .create()
        .map_err(|e| ServiceError::iceoryx2("control publisher", e))?;
    let me = publisher.id().value();
    let n = publisher.send_copy(inj).map_err(|e| ServiceError::iceoryx2("control send", e))?;
    if n == 0 {
        return Err(ServiceError::NotDelivered { run: run.to_string() });
    }
    // Keep the publisher (and its sample) alive until the emulator answers.
    let start = std::time::Instant::now();
    loop {
        while let Some(r) = replies.receive().map_err(|e| ServiceError::iceoryx2("control reply", e))? {
            if r.payload().id() == me {
                let reply = *r.payload();
                return if reply.status == crate::InjectionReply::APPLIED {
                    Ok(reply)
                } else {
                    Err(ServiceError::Refused {
                        run: run.to_string(),
                        tick: reply.tick,
                        reason: reply.message().to_string(),
                    })
                };
            }
        }
        if start.elapsed() > timeout {
            return Err(ServiceError::NotConfirmed { run: run.to_string(), timeout });
        }
        ack.timed_wait(|_| {}, std::time::Duration::from_millis(50))
            .map_err(|e| ServiceError::iceoryx2("acknowledgement", e))?;
    }
}

/// The iceoryx2 config of a run: its own prefix, so concurrent runs and
/// test suites never see each other's resources.
pub fn config(run: &str) -> Result<Config, ServiceError> {
    let mut cfg = Config::default();
    let prefix = format!("cosim_{run}_");
    cfg.global.prefix = FileName::new(prefix.as_bytes())
        .map_err(|e| ServiceError::RunId { run: run.to_string(), detail: format!("{e:?}") })?;
    Ok(cfg)
}

type PubSub<S> = iceoryx2::service::port_factory::publish_subscribe::PortFactory<S, [Record], FrameHeader>;
type Event<S> = iceoryx2::service::port_factory::event::PortFactory<S>;

/// The sending end of one service: publisher + notifier.
pub struct Tx<S: Service = ipc::Service> {
    pub name: String,
    pub service: PubSub<S>,
    pub event: Event<S>,
    pub publisher: Publisher<S, [Record], FrameHeader>,
    pub notifier: Notifier<S>,
    /// How many receivers must connect before the first frame is sent.
    pub receivers: usize,
    /// Counted wake-ups ([`crate::fanin`]): each receiver's slot, and this
    /// sender's bit (none: every frame is notified).
    slots: Vec<Slot>,
    bit: u64,
    joined: AtomicBool,
}

impl<S: Service> Tx<S> {
    /// Whether every receiving side has connected (subscribers and listeners).
    pub fn connected(&self) -> bool {
        self.service.dynamic_config().number_of_subscribers() >= self.receivers
            && self.event.dynamic_config().number_of_listeners() >= self.receivers
    }

    /// Count this sender's frames in each receiver's slot
    /// ([`crate::fanin`]): a receiver is then notified only when a frame
    /// brings it the count it sleeps for. `domain`: the run's iceoryx2
    /// prefix is `cosim_<domain>_`; `me` and `receivers` are sender ids. A
    /// sender id with no bit keeps notifying every frame.
    pub fn count(&mut self, domain: &str, me: u32, receivers: &[u32]) -> Result<(), ServiceError> {
        let Some(bit) = crate::fanin::sender_bit(me) else { return Ok(()) };
        self.slots = receivers
            .iter()
            .map(|&r| Slot::open(domain, &self.name, r))
            .collect::<std::io::Result<_>>()
            .map_err(|e| ServiceError::iceoryx2(format!("{}: wake-up counter", self.name), e))?;
        self.bit = bit;
        Ok(())
    }

    /// Send one frame: loan exactly `records.len()` records in shared
    /// memory, write them in place, send, wake the receivers that sleep
    /// for it (every receiver, for an uncounted sender or a STOP frame).
    pub fn send(&self, header: FrameHeader, records: &[Record]) -> Result<(), ServiceError> {
        if records.len() > MAX_RECORDS {
            return Err(ServiceError::TooManyRecords {
                service: self.name.clone(),
                n: records.len(),
                max: MAX_RECORDS,
            });
        }
        let mut sample = self
            .publisher
            .loan_slice_uninit(records.len())
            .map_err(|e| ServiceError::iceoryx2(format!("{}: loan failed", self.name), e))?;
        *sample.user_header_mut() = FrameHeader { n_records: records.len() as u32, ..header };
        let sample = sample.write_from_fn(|i| records[i]);
        if !self.slots.is_empty() && !self.joined.swap(true, Relaxed) {
            // Before the first frame: a receiver that takes it sees the bit.
            self.slots.iter().for_each(|s| s.join_as_sender(self.bit));
        }
        sample.send().map_err(|e| ServiceError::iceoryx2(format!("{}: send failed", self.name), e))?;
        let mut wake = self.slots.is_empty() || header.phase == crate::phase::STOP;
        for s in &self.slots {
            // Every slot counts the frame, whoever is woken.
            wake |= s.count_one();
        }
        if wake {
            self.notifier.notify().map_err(|e| ServiceError::iceoryx2(format!("{}: notify failed", self.name), e))?;
        }
        Ok(())
    }
}

/// The receiving end: subscriber + listener.
pub struct Rx<S: Service = ipc::Service> {
    pub name: String,
    pub subscriber: Subscriber<S, [Record], FrameHeader>,
    pub listener: Listener<S>,
    /// Counted wake-ups ([`crate::fanin`]): this receiver's slot, the
    /// senders known not to count (bits), and how many counting senders'
    /// frames it has taken.
    slot: Option<Slot>,
    quiet: AtomicU64,
    taken: AtomicU64,
}

/// A frame taken from an [`Rx`], in shared memory.
pub type Frame<S> = iceoryx2::sample::Sample<S, [Record], FrameHeader>;

impl<S: Service> Rx<S> {
    /// The next frame, if one is there.
    pub fn receive(&self) -> Result<Option<Frame<S>>, ServiceError> {
        let before = self.slot.as_ref().map(|s| s.published());
        let f =
            self.subscriber.receive().map_err(|e| ServiceError::iceoryx2(format!("receive on {}", self.name), e))?;
        if let Some(slot) = &self.slot {
            match &f {
                // Everything counted before the look was there and is
                // taken. A count above that by more than the frames the
                // senders may have out but not yet counted (one each) is
                // wrong (a sender's bit left by an earlier run): brought
                // back. (Were it brought back at every look, a frame taken
                // before its sender counted it would leave the count one
                // short for good, and every later wait would end a frame
                // early.)
                None => {
                    let before = before.unwrap_or(0);
                    if self.taken.load(Relaxed) > before + slot.senders().count_ones() as u64 {
                        self.taken.store(before, Relaxed);
                    }
                }
                Some(f) => match crate::fanin::sender_bit(f.user_header().sender) {
                    // A counting sender's bit is set before its first frame.
                    Some(b) if slot.senders() & b != 0 => {
                        self.taken.fetch_add(1, Relaxed);
                    }
                    Some(b) => {
                        self.quiet.fetch_or(b, Relaxed);
                    }
                    None => {}
                },
            }
        }
        Ok(f)
    }

    /// How many of `due`'s frames (one sender id per frame) come from
    /// senders that count (one not heard from yet is taken to count).
    fn counted(&self, due: &[u32]) -> u64 {
        let quiet = self.quiet.load(Relaxed);
        due.iter().filter(|&&s| crate::fanin::sender_bit(s).is_some_and(|b| quiet & b == 0)).count() as u64
    }

    /// The listener's descriptor, for a wait on several services (None:
    /// a service variant whose listener has none, such as threads').
    pub fn fd(&self) -> Option<i32>
    where
        S: 'static,
    {
        use iceoryx2_bb_posix::file_descriptor::FileDescriptorBased;
        let l = (&self.listener as &dyn std::any::Any).downcast_ref::<Listener<ipc::Service>>()?;
        // SAFETY: the descriptor is only handed to epoll while the listener lives.
        #[allow(unsafe_code)]
        Some(unsafe { l.file_descriptor().native_handle() })
    }

    /// Sleep until a frame may be there, at most `d` (a wake-up may be
    /// spurious). `due`: the sender of each frame still awaited (one
    /// entry per frame): only the last of the counting senders' frames
    /// wakes this receiver; a sender that does not count wakes it with
    /// each frame.
    pub fn wait(&self, due: &[u32], d: std::time::Duration) -> Result<(), ServiceError> {
        let err = |e| ServiceError::iceoryx2(format!("wait on {}", self.name), e);
        if self.slot.is_none() || arm(&[(self, due)]) {
            self.listener.timed_wait(|_| {}, d).map_err(err)?;
        }
        disarm(&[(self, due)]);
        Ok(())
    }
}

/// Before a sleep on `parts` (each a service and the senders of the
/// frames still awaited on it): set each slot's want and the receiver's
/// bell. False: every counted frame is in already (do not sleep).
fn arm<S: Service>(parts: &[(&Rx<S>, &[u32])]) -> bool {
    // Each part short of counted frames: its slot and the count it waits for.
    let short = || {
        parts.iter().filter_map(|(rx, due)| {
            let m = rx.counted(due);
            rx.slot.as_ref().filter(|_| m > 0).map(|s| (s, rx.taken.load(Relaxed) + m))
        })
    };
    let Some((first, _)) = short().next() else {
        // Only senders that do not count are awaited: they notify.
        return true;
    };
    first.arm_bell(short().count() as u64);
    // The bell reached zero here: every part was in already.
    let mut sleep = true;
    for (s, w) in short() {
        if s.set_want(w).1 {
            sleep = false;
        }
    }
    sleep
}

/// After the sleep: nothing is wanted any more; the listeners' events are
/// taken (an epoll set stays ready until they are).
fn disarm<S: Service>(parts: &[(&Rx<S>, &[u32])]) {
    for (rx, _) in parts {
        if let Some(s) = &rx.slot {
            s.clear_want();
        }
    }
}

/// Sleep until the frames awaited on several services of one receiver
/// may all be there, at most `d`: the sender whose frame completes the
/// set wakes it (one wake-up for a controller's deliveries and the
/// plant's frame), any sender that does not count wakes it at once.
/// `poll` watches the parts' listeners ([`crate::fanin::Poll`]).
pub fn wait_all<S: Service>(
    parts: &[(&Rx<S>, &[u32])],
    poll: &crate::fanin::Poll,
    d: std::time::Duration,
) -> Result<(), ServiceError> {
    if arm(parts) {
        poll.wait(d).map_err(|e| ServiceError::iceoryx2("wait on the run's services", e))?;
    }
    disarm(parts);
    for (rx, _) in parts {
        rx.listener.try_wait(|_| {}).map_err(|e| ServiceError::iceoryx2(format!("wait on {}", rx.name), e))?;
    }
    Ok(())
}

fn open_pubsub<S: Service>(node: &Node<S>, name: &str, ports: Ports) -> Result<PubSub<S>, ServiceError> {
    let sn = ServiceName::new(name).map_err(|e| ServiceError::iceoryx2(format!("service {name}"), e))?;
    node.service_builder(&sn)
        .publish_subscribe::<[Record]>()
        .user_header::<FrameHeader>()
        .enable_safe_overflow(false)
        .subscriber_max_buffer_size(SUBSCRIBER_BUFFER)
        .subscriber_max_borrowed_samples(2)
        .history_size(0)
        .max_publishers(ports.publishers)
        .max_subscribers(ports.subscribers)
        .max_nodes(ports.nodes)
        .open_or_create()
        .map_err(|e| ServiceError::iceoryx2(format!("service {name}"), e))
}

fn open_event<S: Service>(node: &Node<S>, name: &str, ports: Ports) -> Result<Event<S>, ServiceError> {
    let sn = ServiceName::new(name).map_err(|e| ServiceError::iceoryx2(format!("event service {name}"), e))?;
    node.service_builder(&sn)
        .event()
        .max_listeners(ports.subscribers)
        .max_notifiers(ports.publishers)
        .max_nodes(ports.nodes)
        .open_or_create()
        .map_err(|e| ServiceError::iceoryx2(format!("event service {name}"), e))
}

pub fn tx<S: Service>(node: &Node<S>, name: &str, ports: Ports) -> Result<Tx<S>, ServiceError> {
    let ps = open_pubsub(node, name, ports)?;
    let publisher = ps
        .publisher_builder()
        .initial_max_slice_len(MAX_RECORDS)
        .allocation_strategy(AllocationStrategy::Static)
        .max_loaned_samples(2)
        .backpressure_strategy(BackpressureStrategy::RetryUntilDelivered)
        .create()
        .map_err(|e| ServiceError::iceoryx2(format!("publisher on {name}"), e))?;
    let ev = open_event(node, name, ports)?;
    let notifier =
        ev.notifier_builder().create().map_err(|e| ServiceError::iceoryx2(format!("notifier on {name}"), e))?;
    Ok(Tx {
        name: name.to_string(),
        service: ps,
        event: ev,
        publisher,
        notifier,
        receivers: ports.subscribers,
        slots: Vec::new(),
        bit: 0,
        joined: AtomicBool::new(false),
    })
}

pub fn rx<S: Service>(node: &Node<S>, name: &str, ports: Ports) -> Result<Rx<S>, ServiceError> {
    rx_counted(node, name, ports, None)
}

/// [`rx`] whose wake-ups are counted ([`crate::fanin`]): `me` = (the
/// run's domain, this receiver's sender id). The slot is held before the
/// subscriber exists, so every sender sees it from its first frame.
pub fn rx_counted<S: Service>(
    node: &Node<S>,
    name: &str,
    ports: Ports,
    me: Option<(&str, u32)>,
) -> Result<Rx<S>, ServiceError> {
    let slot = match me {
        Some((domain, id)) => {
            let s = Slot::open(domain, name, id)
                .map_err(|e| ServiceError::iceoryx2(format!("{name}: wake-up counter"), e))?;
            s.hold_as_receiver();
            Some(s)
        }
        None => None,
    };
    let ps = open_pubsub(node, name, ports)?;
    let subscriber = ps
        .subscriber_builder()
        .buffer_size(SUBSCRIBER_BUFFER)
        .create()
        .map_err(|e| ServiceError::iceoryx2(format!("subscriber on {name}"), e))?;
    let ev = open_event(node, name, ports)?;
    let listener =
        ev.listener_builder().create().map_err(|e| ServiceError::iceoryx2(format!("listener on {name}"), e))?;
    Ok(Rx { name: name.to_string(), subscriber, listener, slot, quiet: AtomicU64::new(0), taken: AtomicU64::new(0) })
}
