//! The multi-process lockstep: the same participants as the in-process
//! runner (PlantSide, the emulator, ControlSide per area), each in its own
//! process, exchanging frames through iceoryx2 (docs/protocol.md). This
//! module holds what every participant shares (nodes, liveness, the wire
//! encoding, injections); `lockstep` holds the per-tick exchange, over
//! `transport` (iceoryx2 on one host, zenoh across hosts; docs/network.md).

use crate::error::Error;
use crate::setup::Setup;
use comm_emulator::Emulator;
use controllers::agent::{Msg, Sample};
use iceoryx2::node::NodeView;
use iceoryx2::prelude::*;
use iceoryx2::service::Service;
use shared_types::services;
use shared_types::{FrameHeader, Record, kind};
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

/// What every participant process is told.
#[derive(Debug, Clone)]
pub struct Ctx {
    pub run_id: String,
    /// Every wait ends after this long without the expected frame, once
    /// the run has started (this participant has had its first frame).
    pub timeout: Duration,
    /// The join window: how long a participant waits for its peers to
    /// connect and for its first frame (peers started late, by hand, on
    /// another host, in another language); `cosim run --join-timeout-s`.
    pub join: Duration,
    /// Where this participant writes its part of the results.
    pub out: PathBuf,
    /// Real-time mode: pace each tick to the wall clock at this speed-up
    /// factor (1 = real time); None: lockstep as fast as possible.
    pub realtime: Option<f64>,
    /// How waits wait before they block (`cosim run --wait`).
    pub wait: Wait,
    /// Where the peers are and how to reach them (iceoryx2 here, zenoh elsewhere).
    pub net: crate::peers::NetPlan,
}

/// How a participant waits for a frame.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Wait {
    /// Block on the listener at once (the default): no CPU spent waiting.
    #[default]
    Block,
    /// Poll this long, busy, before blocking: for cores to spare.
    Spin(Duration),
    /// Poll this long, giving the core to any other runnable process
    /// between polls (sched_yield), before blocking: the processes of a run
    /// hand the cores to each other without sleeping, so no wake-up pays
    /// the idle-exit latency; the cores stay busy meanwhile.
    Yield(Duration),
}

impl Wait {
    /// `block`, `spin:US` or `yield:US` (1 <= US <= 10000).
    pub fn parse(s: &str) -> Result<Wait, Error> {
        let bad = || Error::Scenario(format!("--wait '{s}': use block, spin:US or yield:US with 1 <= US <= 10000"));
        if s == "block" {
            return Ok(Wait::Block);
        }
        let (kind, us) = s.split_once(':').ok_or_else(bad)?;
        let us = us.parse::<u64>().ok().filter(|us| (1..=10_000).contains(us)).ok_or_else(bad)?;
        let d = Duration::from_micros(us);
        match kind {
            "spin" => Ok(Wait::Spin(d)),
            "yield" => Ok(Wait::Yield(d)),
            _ => Err(bad()),
        }
    }

    pub fn text(&self) -> String {
        match self {
            Wait::Block => "block".into(),
            Wait::Spin(d) => format!("spin:{}", d.as_micros()),
            Wait::Yield(d) => format!("yield:{}", d.as_micros()),
        }
    }
}

impl Ctx {
    /// The iceoryx2 domain of this participant's shared memory: the run
    /// id, unless the participant was given one of its own.
    pub fn ipc_domain(&self) -> &str {
        self.net.ipc_domain.as_deref().unwrap_or(&self.run_id)
    }
}

pub(crate) fn node<S: Service>(ctx: &Ctx, name: &str) -> Result<Node<S>, Error> {
    let cfg = services::config(ctx.ipc_domain())?;
    NodeBuilder::new()
        .name(&NodeName::new(name).map_err(|e| Error::Transport(format!("node name {name}: {e:?}")))?)
        .config(&cfg)
        .create::<S>()
        .map_err(|e| Error::Transport(format!("{name}: cannot create the iceoryx2 node: {e:?}")))
}

/// Names of the nodes of this run that have died (for error messages).
pub fn dead_nodes<S: Service>(run_id: &str) -> Vec<String> {
    let Ok(cfg) = services::config(run_id) else { return vec![] };
    let mut dead = Vec::new();
    let _ = Node::<S>::list(&cfg, |state| {
        if let NodeState::Dead(view) = state {
            dead.push(
                view.details().as_ref().map(|d| d.name().to_string()).unwrap_or_else(|| "an unnamed node".into()),
            );
        }
        CallbackProgression::Continue
    });
    dead
}

/// Names of the live nodes of this run (a run id in use has some).
pub fn live_nodes<S: Service>(run_id: &str) -> Vec<String> {
    let Ok(cfg) = services::config(run_id) else { return vec![] };
    let mut alive = Vec::new();
    let _ = Node::<S>::list(&cfg, |state| {
        if let NodeState::Alive(view) = state {
            alive.push(
                view.details().as_ref().map(|d| d.name().to_string()).unwrap_or_else(|| "an unnamed node".into()),
            );
        }
        CallbackProgression::Continue
    });
    alive
}

/// Remove what dead nodes of this run left behind in shared memory.
pub fn clean_dead_nodes<S: Service>(run_id: &str) -> usize {
    let Ok(cfg) = services::config(run_id) else { return 0 };
    let mut n = 0;
    let _ = Node::<S>::list(&cfg, |state| {
        if let NodeState::Dead(view) = state
            && view.try_remove_stale_resources().is_ok()
        {
            n += 1;
        }
        CallbackProgression::Continue
    });
    n
}

pub use crate::stop::{request_stop, stop_requested};

/// The orchestrator's process id, when `cosim run` started this participant.
static ORCHESTRATOR_PID: std::sync::atomic::AtomicU32 = std::sync::atomic::AtomicU32::new(0);

/// Stop when the orchestrator with this process id dies: it is this
/// process's parent, so its death shows as a change of parent. Checked at
/// most every [`ORCHESTRATOR_CHECK`] by every wait and every tick.
pub fn watch_orchestrator(pid: u32) {
    ORCHESTRATOR_PID.store(pid, std::sync::atomic::Ordering::SeqCst);
}

/// How often a participant checks that its orchestrator is alive.
pub const ORCHESTRATOR_CHECK: Duration = Duration::from_millis(100);

std::thread_local! {
    static LAST_ORCHESTRATOR_CHECK: std::cell::Cell<Option<Instant>> = const { std::cell::Cell::new(None) };
}

/// An error naming the tick if the orchestrator this participant watches has died.
pub(crate) fn check_orchestrator(me: &str, tick: u64) -> Result<(), Error> {
    let pid = ORCHESTRATOR_PID.load(std::sync::atomic::Ordering::Relaxed);
    if pid == 0 {
        return Ok(());
    }
    let now = Instant::now();
    let due = LAST_ORCHESTRATOR_CHECK.with(|c| match c.get() {
        Some(t) if now.duration_since(t) < ORCHESTRATOR_CHECK => false,
        _ => {
            c.set(Some(now));
            true
        }
    });
    if due && std::os::unix::process::parent_id() != pid {
        return Err(Error::Rejected(format!(
            "{me}: the orchestrator (cosim run, pid {pid}) died; stopped at tick {tick}"
        )));
    }
    Ok(())
}

/// The join window's default, s (docs/protocol.md).
pub const JOIN_TIMEOUT_S: f64 = 30.0;
/// The longest join window, s.
pub const MAX_JOIN_TIMEOUT_S: f64 = 3600.0;

/// `--join-timeout-s` checked: a number of seconds in (0, 3600].
pub fn join_window(s: f64) -> Result<Duration, Error> {
    if s.is_finite() && s > 0.0 && s <= MAX_JOIN_TIMEOUT_S {
        Ok(Duration::from_secs_f64(s))
    } else {
        Err(Error::Rejected(format!(
            "--join-timeout-s {s}: use a number of seconds above 0 and at most {MAX_JOIN_TIMEOUT_S}"
        )))
    }
}

/// Remove the files this run's prefix left in /dev/shm and /tmp/iceoryx2
/// (iceoryx2 keeps one management file per prefix forever, and a node
/// killed early leaves its folder `/tmp/iceoryx2/nodes/<node id>/`, whose
/// files carry the prefix); call it only when every participant has
/// exited. Only entries named with the run's prefix are removed, and a
/// node folder only once they have emptied it.
pub fn remove_run_files(run_id: &str) -> usize {
    let prefix = format!("cosim_{run_id}_");
    let mut n = 0;
    let mut remove = |p: &Path| {
        let ok = if p.is_dir() { std::fs::remove_dir_all(p) } else { std::fs::remove_file(p) };
        n += ok.is_ok() as usize;
    };
    for dir in ["/dev/shm", "/tmp/iceoryx2", "/tmp/iceoryx2/nodes", "/tmp/iceoryx2/services"] {
        let Ok(entries) = std::fs::read_dir(dir) else { continue };
        for e in entries.flatten() {
            let p = e.path();
            if e.file_name().to_string_lossy().starts_with(&prefix) {
                remove(&p);
            } else if dir == "/tmp/iceoryx2/nodes" && p.is_dir() {
                // A node folder (named by node id): this run's if its files are.
                let mine: Vec<PathBuf> = std::fs::read_dir(&p)
                    .into_iter()
                    .flatten()
                    .flatten()
                    .filter(|f| f.file_name().to_string_lossy().starts_with(&prefix))
                    .map(|f| f.path())
                    .collect();
                if !mine.is_empty() {
                    mine.iter().for_each(|f| remove(f));
                    let _ = std::fs::remove_dir(&p);
                }
            }
        }
    }
    n
}

/// Where a running run lists its links for `cosim inject` (beside the
/// run's shared memory, with its prefix, so it goes with the run's files).
pub fn links_file(run_id: &str) -> PathBuf {
    PathBuf::from(format!("/dev/shm/cosim_{run_id}_links.txt"))
}

pub(crate) fn header(tick: u64, ph: u32, sender: u32, digest: u64) -> FrameHeader {
    FrameHeader { tick, phase: ph, sender, digest, n_records: 0, compute_ns: 0 }
}

pub(crate) fn finite(me: &str, what: &str, v: &[f64], tick: u64) -> Result<(), Error> {
    if v.iter().all(|x| x.is_finite()) {
        Ok(())
    } else {
        Err(Error::Rejected(format!("{me}: {what} at tick {tick} is not finite; rejected")))
    }
}

/// Encode a message for the wire.
pub(crate) fn encode(link: usize, sample_tick: u64, msg: &Msg) -> Record {
    let mut r = Record { link: link as u32, sample_tick, ..Record::EMPTY };
    match msg {
        Msg::Meas(s) => {
            r.kind = kind::MEASUREMENT;
            r.generator = s.generator as u32;
            r.f = [s.delta_rad, s.omega_pu, s.eqp_pu, s.edp_pu];
        }
        Msg::Cmd { u_pu, data_tick } => {
            r.kind = kind::COMMAND;
            r.sample_tick = *data_tick;
            r.f[0] = *u_pu;
        }
        Msg::Status { version, .. } => {
            r.kind = kind::STATUS;
            r.version = *version as u32;
        }
        Msg::Reference { omega_hat_pu } => {
            r.kind = kind::REFERENCE;
            r.f[0] = *omega_hat_pu;
        }
    }
    r
}

/// Check a record from the wire (the memory is another process's: every
/// index and value is checked); its link and sample tick.
pub(crate) fn check_record(setup: &Setup, me: &str, tick: u64, r: &Record) -> Result<(usize, u64), Error> {
    let bad = |why: String| Error::Rejected(format!("{me}: record on link {} at tick {tick} rejected: {why}", r.link));
    let link = r.link as usize;
    if link >= setup.link_specs.len() {
        return Err(bad(format!("no such link (the scenario has {})", setup.link_specs.len())));
    }
    if !r.f.iter().all(|x| x.is_finite()) {
        // A law fed a corrupted value (corrupt_deliver) may answer with a
        // non-finite command: say where it may come from.
        let corrupting: Vec<&str> = setup
            .link_specs
            .iter()
            .filter(|l| l.corrupt.deliver && l.corrupt.chance.is_on())
            .map(|l| l.name.as_str())
            .collect();
        let hint = match corrupting.as_slice() {
            [] => String::new(),
            ls => format!(
                " (the links {} deliver corrupted values, corrupt_deliver = true: a law without input checks can turn one into a non-finite command)",
                ls.join(", ")
            ),
        };
        return Err(bad(format!("a value {:?} is not finite{hint}", r.f)));
    }
    match r.kind {
        kind::MEASUREMENT => {
            let g = r.generator as usize;
            if g >= setup.n_generators() {
                return Err(bad(format!("unknown generator index {g}")));
            }
            if r.sample_tick > tick {
                return Err(bad(format!("sample tick {} is in the future", r.sample_tick)));
            }
        }
        kind::COMMAND | kind::REFERENCE => {}
        kind::STATUS => {
            let v = r.version as usize;
            if v > setup.events.len() {
                return Err(bad(format!("status version {v} exceeds the {} scheduled events", setup.events.len())));
            }
        }
        k => return Err(bad(format!("unknown kind {k}"))),
    }
    Ok((link, r.sample_tick))
}

/// Decode and check a record from the wire ([`check_record`]'s checks).
pub(crate) fn decode(setup: &Setup, me: &str, tick: u64, r: &Record) -> Result<(usize, u64, Msg), Error> {
    let (link, sample_tick) = check_record(setup, me, tick, r)?;
    let msg = match r.kind {
        kind::MEASUREMENT => Msg::Meas(Sample {
            generator: r.generator as usize,
            sample_tick: r.sample_tick,
            delta_rad: r.f[0],
            omega_pu: r.f[1],
            eqp_pu: r.f[2],
            edp_pu: r.f[3],
        }),
        kind::COMMAND => Msg::Cmd { u_pu: r.f[0], data_tick: r.sample_tick },
        kind::STATUS => Msg::Status {
            version: r.version as usize,
            events: setup.events[..r.version as usize].iter().map(|e| e.kind.clone()).collect(),
        },
        _ => Msg::Reference { omega_hat_pu: r.f[0] },
    };
    Ok((link, sample_tick, msg))
}

/// The words of an injection kind in injections.csv.
fn injection_kind_name(kind: u32) -> &'static str {
    use shared_types::injection as ik;
    match kind {
        ik::OUTAGE_START => "outage_start",
        ik::OUTAGE_STOP => "outage_stop",
        ik::DOS_START => "dos_start",
        ik::DOS_STOP => "dos_stop",
        ik::BIAS_START => "bias_start",
        ik::SCALE_START => "scale_start",
        ik::REPLAY_START => "replay_start",
        ik::FREEZE_START => "freeze_start",
        ik::ATTACK_STOP => "attack_stop",
        ik::FLOOD_START => "flood_start",
        ik::FLOOD_STOP => "flood_stop",
        _ => "unknown",
    }
}

/// injections.csv's columns.
pub const INJECTIONS_CSV_HEADER: &str =
    "tick,kind,selector,links,extra_delay_ms,loss,status,reason,value,fields,packet_bytes";

/// Apply a live injection at tick `k`; returns its log line (the columns
/// of [`INJECTIONS_CSV_HEADER`]) and the number of links it changed.
/// Starting what is already in progress on every selected link, or
/// stopping what is in progress on none, is refused; so is an attack on a
/// link whose records lack the named values, and a flood on a link
/// without a rate.
pub fn apply_injection<P: Clone>(
    emu: &mut Emulator<P>,
    names: &[String],
    inj: &shared_types::Injection,
    k: u64,
) -> Result<(String, usize), Error> {
    use comm_emulator::{Attack, Dos, Flood, Tampering, Window};
    use shared_types::injection as ik;
    let sel = inj.selector()?;
    let links = crate::setup::select_links(sel, names, "injection")?;
    let refuse = |why: String| Err(Error::Injection(format!("injection on '{sel}': {why}")));
    if !(inj.extra_delay_ms.is_finite() && inj.extra_delay_ms >= 0.0) {
        return refuse(format!("extra delay {} ms must not be negative", inj.extra_delay_ms));
    }
    if !(inj.loss.is_finite() && (0.0..=1.0).contains(&inj.loss)) {
        return refuse(format!("loss {} must be a probability", inj.loss));
    }
    if !inj.value.is_finite() {
        return refuse(format!("value {} must be a finite number", inj.value));
    }
    let kind = injection_kind_name(inj.kind);
    if kind == "unknown" {
        return refuse(format!("unknown kind {}", inj.kind));
    }
    let open = |w: &Window| w.to_tick == u64::MAX;
    let from_now = Window { from_tick: k, to_tick: u64::MAX };
    let tampering = match inj.kind {
        ik::BIAS_START => Some(Tampering::Bias { offset: inj.value }),
        ik::SCALE_START => Some(Tampering::Scale { factor: inj.value }),
        ik::REPLAY_START => {
            let lag_ticks = (inj.value * 1e-3 / emu.tick_s()).round();
            if !(lag_ticks >= 1.0 && lag_ticks <= crate::limits::MAX_REPLAY_LAG_TICKS as f64) {
                return refuse(format!(
                    "replay lag {} ms must be 1 tick to {} ticks",
                    inj.value,
                    crate::limits::MAX_REPLAY_LAG_TICKS
                ));
            }
            Some(Tampering::Replay { lag_ticks: lag_ticks as u64 })
        }
        ik::FREEZE_START => Some(Tampering::Freeze),
        _ => None,
    };
    if inj.kind == ik::FLOOD_START && !(inj.value > 0.0 && inj.value <= 1e9 && (1..=65_535).contains(&inj.packet_bytes))
    {
        return refuse(format!(
            "a flood needs a rate of 0 to 1e9 kbit/s (got {}) and packets of 1 to 65535 bytes (got {})",
            inj.value, inj.packet_bytes
        ));
    }
    // Attacks: each link's own mask of the named values; a link whose
    // records lack them refuses the whole injection.
    let mut masks = vec![0u8; links.len()];
    if tampering.is_some() {
        for (i, &l) in links.iter().enumerate() {
            masks[i] = crate::setup::record_fields(&names[l], inj.fields)
                .map_err(|why| Error::Injection(format!("injection on '{sel}': {}: {why}", names[l])))?;
        }
    }
    if inj.kind == ik::FLOOD_START
        && let Some(&l) = links.iter().find(|&&l| emu.spec(l).rate.is_none())
    {
        return refuse(format!("{} has no rate_kbit for a flood to compete for", names[l]));
    }
    let changed: Vec<usize> = (0..links.len())
        .filter(|&i| {
            let spec = emu.spec(links[i]);
            match inj.kind {
                ik::OUTAGE_START => !spec.outages.iter().any(open),
                ik::OUTAGE_STOP => spec.outages.iter().any(open),
                ik::DOS_START => !spec.dos.iter().any(|d| open(&d.window)),
                ik::DOS_STOP => spec.dos.iter().any(|d| open(&d.window)),
                ik::ATTACK_STOP => spec.attacks.iter().any(|a| open(&a.window)),
                ik::FLOOD_START => true,
                ik::FLOOD_STOP => emu.has_open_flood(links[i]),
                // An attack of the same kind in progress is not started twice.
                _ => !spec.attacks.iter().any(|a| {
                    open(&a.window)
                        && std::mem::discriminant(&a.tampering) == std::mem::discriminant(&tampering.unwrap())
                }),
            }
        })
        .collect();
    if changed.is_empty() {
        return Err(Error::Injection(match inj.kind {
            ik::OUTAGE_START => format!("an outage is already in progress on every link of '{sel}'"),
            ik::OUTAGE_STOP => format!("no outage is in progress on '{sel}'"),
            ik::DOS_START => format!("a DoS is already in progress on every link of '{sel}'"),
            ik::DOS_STOP => format!("no DoS is in progress on '{sel}'"),
            ik::ATTACK_STOP => format!("no attack is in progress on '{sel}'"),
            ik::FLOOD_STOP => format!("no flood is in progress on '{sel}'"),
            _ => format!("a {kind} attack is already in progress on every link of '{sel}'"),
        }));
    }
    let close = |w: &mut Window| {
        if w.to_tick == u64::MAX {
            w.to_tick = k.max(w.from_tick + 1);
        }
    };
    // One live flood is one flood, however many links of a bottleneck it names.
    let flood_id = (1u64 << 32) + k;
    for &i in &changed {
        let l = links[i];
        match inj.kind {
            ik::OUTAGE_START => emu.spec_mut(l).outages.push(from_now),
            ik::OUTAGE_STOP => emu.spec_mut(l).outages.iter_mut().for_each(close),
            ik::DOS_START => emu.spec_mut(l).dos.push(Dos {
                window: from_now,
                extra_delay_s: inj.extra_delay_ms * 1e-3,
                extra_loss_p: inj.loss,
            }),
            ik::DOS_STOP => emu.spec_mut(l).dos.iter_mut().for_each(|d| close(&mut d.window)),
            ik::ATTACK_STOP => emu.spec_mut(l).attacks.iter_mut().for_each(|a| close(&mut a.window)),
            ik::FLOOD_START => emu.add_flood(
                l,
                Flood {
                    id: flood_id,
                    window: from_now,
                    bits_per_s: inj.value * 1e3,
                    packet_bytes: inj.packet_bytes,
                    poisson: inj.fields != 1,
                },
            ),
            ik::FLOOD_STOP => {
                emu.stop_floods(l, k);
            }
            _ => emu.add_attack(
                l,
                Attack { window: from_now, tampering: tampering.expect("an attack kind"), fields: masks[i] },
            ),
        }
    }
    let line = format!(
        "{k},{kind},{},{},{},{},applied,,{}",
        csv_field(sel),
        changed.len(),
        inj.extra_delay_ms,
        inj.loss,
        extra_columns(inj)
    );
    Ok((line, changed.len()))
}

/// injections.csv's value, fields and packet_bytes of an injection.
fn extra_columns(inj: &shared_types::Injection) -> String {
    use shared_types::injection as ik;
    let fields = match inj.kind {
        ik::FLOOD_START if inj.fields == 1 => "constant".to_string(),
        ik::FLOOD_START => "poisson".to_string(),
        ik::BIAS_START | ik::SCALE_START if inj.fields == 0 => "all".to_string(),
        ik::BIAS_START | ik::SCALE_START => shared_types::injection::field::NAMES
            .iter()
            .filter(|(_, b)| inj.fields & b != 0)
            .map(|(n, _)| *n)
            .collect::<Vec<_>>()
            .join(";"),
        _ => String::new(),
    };
    // Only the columns an injection of its kind uses are filled.
    let value = match inj.kind {
        ik::BIAS_START | ik::SCALE_START | ik::REPLAY_START | ik::FLOOD_START => inj.value.to_string(),
        _ => String::new(),
    };
    let packet_bytes = if inj.kind == ik::FLOOD_START { inj.packet_bytes.to_string() } else { String::new() };
    format!("{value},{fields},{packet_bytes}")
}

/// The log line of an injection that was refused: what was asked, and why
/// (the columns of [`INJECTIONS_CSV_HEADER`]).
pub fn refused_injection_line(inj: &shared_types::Injection, k: u64, reason: &str) -> String {
    let sel = inj.selector().unwrap_or("?");
    format!(
        "{k},{},{},0,{},{},rejected,{},{}",
        injection_kind_name(inj.kind),
        csv_field(sel),
        inj.extra_delay_ms,
        inj.loss,
        csv_field(reason),
        extra_columns(inj)
    )
}

/// A CSV field: quoted (quotes doubled) when it holds a comma, a quote or
/// a line break.
pub fn csv_field(s: &str) -> String {
    if s.contains([',', '"', '\n', '\r']) {
        format!("\"{}\"", s.replace('"', "\"\"").replace(['\n', '\r'], " "))
    } else {
        s.to_string()
    }
}

/// The fields of one CSV line (quoted fields as `csv_field` writes them).
pub fn csv_fields(line: &str) -> Vec<String> {
    let mut out = Vec::new();
    let mut cur = String::new();
    let mut quoted = false;
    let mut chars = line.chars().peekable();
    while let Some(c) = chars.next() {
        match (c, quoted) {
            ('"', true) if chars.peek() == Some(&'"') => {
                cur.push('"');
                chars.next();
            }
            ('"', _) => quoted = !quoted,
            (',', false) => out.push(std::mem::take(&mut cur)),
            (c, _) => cur.push(c),
        }
    }
    out.push(cur);
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::scenario::Scenario;

    fn setup() -> Setup {
        Setup::new(&Scenario::default(), &plant_sim::Case::ne39()).unwrap()
    }

    fn meas(link: u32, generator: u32, sample_tick: u64, f: [f64; 4]) -> Record {
        Record { link, kind: kind::MEASUREMENT, sample_tick, generator, version: 0, f }
    }

    /// Received shared memory is never trusted: NaN, an unknown generator
    /// or link, a sample from the future, an unknown kind are all refused
    /// with the link and tick named.
    #[test]
    fn malformed_records_are_rejected() {
        let s = setup();
        assert!(decode(&s, "t", 5, &meas(0, 0, 5, [0.1, 1.0, 1.0, 0.0])).is_ok());
        let e = decode(&s, "t", 5, &meas(0, 0, 5, [f64::NAN, 1.0, 1.0, 0.0])).unwrap_err().to_string();
        assert!(e.contains("link 0 at tick 5") && e.contains("not finite"), "{e}");
        assert!(decode(&s, "t", 5, &meas(0, 42, 5, [0.0; 4])).unwrap_err().to_string().contains("unknown generator"));
        assert!(decode(&s, "t", 5, &meas(999, 0, 5, [0.0; 4])).unwrap_err().to_string().contains("no such link"));
        assert!(decode(&s, "t", 5, &meas(0, 0, 6, [0.0; 4])).unwrap_err().to_string().contains("future"));
        let mut r = meas(0, 0, 5, [0.0; 4]);
        r.kind = 77;
        assert!(decode(&s, "t", 5, &r).unwrap_err().to_string().contains("unknown kind"));
        r.kind = kind::STATUS;
        r.version = 99;
        assert!(decode(&s, "t", 5, &r).unwrap_err().to_string().contains("status version"));
    }

    #[test]
    fn messages_survive_the_wire() {
        let s = setup();
        let msgs = [
            Msg::Meas(Sample {
                generator: 3,
                sample_tick: 7,
                delta_rad: 0.5,
                omega_pu: 1.001,
                eqp_pu: 1.1,
                edp_pu: 0.2,
            }),
            Msg::Cmd { u_pu: -0.25, data_tick: 6 },
            Msg::Reference { omega_hat_pu: 1e-4 },
        ];
        for m in msgs {
            let r = encode(2, 7, &m);
            let (l, _, back) = decode(&s, "t", 8, &r).unwrap();
            assert_eq!((l, back), (2, m));
        }
    }
}
