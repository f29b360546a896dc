//! A scenario file (TOML) holds everything one run needs. Unknown keys are
//! errors that name the key; every value is range-checked with its key path.
//! `Scenario::default()` is the built-in default scenario: NE-39, Table II
//! fault 1, two-axis machines, adaptive PFL, fibre links.

use crate::error::Error;
use serde::{Deserialize, Serialize};

#[derive(Debug, Clone, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields, default)]
pub struct Scenario {
    /// A label for the results.
    pub name: String,
    /// Built-in case name, case file (TOML), or "raw:FILE.raw,FILE.dyr".
    pub case: String,
    /// "classical", "two-axis" or "dyr" (each machine as its DYR record
    /// says: GENROU and GENSAL with subtransient circuits and saturation).
    pub model: String,
    /// Machine controls: "none" (constant Efd and Pm, the paper's study),
    /// "ne39" (the data set's IEEE DC1 exciters + TGOV1 governors),
    /// "ne39-exciters", "ne39-governors" or "dyr" (the exciter, governor and
    /// stabilizer records of the case's DYR file) (docs/models.md, "Controls").
    #[serde(skip_serializing_if = "is_none_str")]
    pub controls: String,
    /// Refuse a RAW or DYR record of a kind the plant does not model
    /// (instead of one warning listing them with what stands in).
    #[serde(skip_serializing_if = "is_false")]
    pub strict: bool,
    /// How a DC exciter's VRMAX = 0 and KE = 0 are read: "psse" (computed
    /// at the start, as PSS/E does) or "andes" (KE = 0 a zero gain, VRMAX =
    /// 0 no upper limit, as ANDES 2.0.0 reads them; docs/psse.md).
    #[serde(skip_serializing_if = "is_psse")]
    pub dyr_zeros: String,
    pub t_end_s: f64,
    pub tick_ms: f64,
    pub substeps: u32,
    /// Seed of the channel emulator's random streams.
    pub seed: u64,
    pub fault: Fault,
    pub control: Control,
    pub links: Links,
    pub outage: Vec<Outage>,
    pub dos: Vec<DosWindow>,
    pub stability: Stability,
    /// Study events beside the fault (`[[event]]`, any number; docs/models.md).
    #[serde(rename = "event", skip_serializing_if = "Vec::is_empty")]
    pub events: Vec<StudyEvent>,
    /// trajectory.csv's extra columns, units and names (`[output]`).
    #[serde(skip_serializing_if = "Output::is_default")]
    pub output: Output,
    /// Per-link rules (`[[link]]`), applied in order over `[links]`
    /// (docs/network-models.md).
    #[serde(rename = "link", skip_serializing_if = "Vec::is_empty")]
    pub link_rules: Vec<LinkRule>,
    /// Attackers' traffic competing for links' queues (`[[flood]]`).
    #[serde(rename = "flood", skip_serializing_if = "Vec::is_empty")]
    pub floods: Vec<FloodWindow>,
    /// Data-integrity attacks on links (`[[attack]]`).
    #[serde(rename = "attack", skip_serializing_if = "Vec::is_empty")]
    pub attacks: Vec<AttackWindow>,
    /// The plant's buses as C37.118.2 PMUs served to devices (`[pmu]`,
    /// `cosim run --pmu`; docs/devices.md).
    #[serde(skip_serializing_if = "PmuStream::is_default")]
    pub pmu: PmuStream,
    /// Storage set-points over Modbus TCP (`[modbus]`, `cosim run
    /// --modbus`; docs/devices.md).
    #[serde(skip_serializing_if = "ModbusPort::is_default")]
    pub modbus: ModbusPort,
}

/// `[modbus]`: a Modbus TCP server of the storage set-points; each write
/// reaches the plant through the device -> plant link (`[modbus.link]`,
/// the keys of `[links]`).
#[derive(Debug, Clone, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields, default)]
pub struct ModbusPort {
    /// "" (no server) or "HOST:PORT" with HOST an IP.
    pub serve: String,
    /// After this long without a write to an enabled unit, the unit falls
    /// back to its own law (logged); 0: it holds the last set-point.
    pub watchdog_ms: f64,
    /// Lockstep runs: after each tick that delivered a PMU frame (every
    /// tick without a PMU stream) wait at most this long, wall clock, for
    /// the device's next write (a miss is logged); 0 in real time.
    pub deadline_ms: f64,
    /// The device -> plant link's channel model (`delay_ms` its whole fixed delay).
    pub link: Links,
}

impl Default for ModbusPort {
    fn default() -> Self {
        ModbusPort { serve: String::new(), watchdog_ms: 0.0, deadline_ms: 0.0, link: Links::default() }
    }
}

impl ModbusPort {
    pub fn is_default(&self) -> bool {
        *self == ModbusPort::default()
    }

    pub fn is_on(&self) -> bool {
        !self.serve.is_empty()
    }

    pub fn validate(&self) -> Result<(), Error> {
        let bad = |m: String| Err(Error::Scenario(format!("modbus.{m}")));
        if self.is_on() && self.serve.parse::<std::net::SocketAddr>().is_err() {
            return bad(format!("serve = '{}': give HOST:PORT with HOST an IP, as 127.0.0.1:1502", self.serve));
        }
        if !(self.watchdog_ms.is_finite() && (0.0..=3_600_000.0).contains(&self.watchdog_ms)) {
            return bad(format!("watchdog_ms = {}: use 0 (hold the last set-point) to 3600000 ms", self.watchdog_ms));
        }
        if !(self.deadline_ms.is_finite() && (0.0..=60_000.0).contains(&self.deadline_ms)) {
            return bad(format!("deadline_ms = {}: use 0 (no wait) to 60000 ms", self.deadline_ms));
        }
        self.link.validate("modbus.link")
    }
}

/// `[pmu]`: a C37.118.2-2011 stream of the plant's buses, as a PDC would
/// concentrate them (one stream, one PMU per bus), leaving through its own
/// emulated link (`[pmu.link]`, the keys of `[links]`).
#[derive(Debug, Clone, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields, default)]
pub struct PmuStream {
    /// "" (no stream), "tcp:HOST:PORT" (PDCs connect and command it) or
    /// "udp:HOST:PORT" (spontaneous frames sent to that device).
    pub serve: String,
    /// Reporting rate, frames per second (10 to 240, at most one a tick).
    pub rate_fps: u32,
    /// The buses with a PMU (case bus numbers); empty: every generator's bus.
    pub buses: Vec<u32>,
    /// Branch currents to report, "FROM-TO" or "FROM-TO:CKT", measured at
    /// FROM, which must be a PMU's bus.
    pub branches: Vec<String>,
    /// "float" (phasors, FREQ and DFREQ as float32) or "int16" (scaled).
    pub format: String,
    /// What a float32 FREQ holds: "actual" (Hz) or "deviation" (Hz off
    /// nominal, as pyPMU reads it).
    pub float_freq: String,
    /// The frequency estimate's window, nominal cycles.
    pub window_cycles: f64,
    /// "one" (every PMU in one stream, as a PDC concentrates them) or
    /// "each" (one stream per PMU: the i-th at serve's port + i).
    pub streams: String,
    /// The stream's IDCODE (its PMUs get the next ones); with one stream
    /// per PMU, the i-th stream's (and its PMU's) is idcode + i.
    pub idcode: u16,
    /// Hold tick 0 until a TCP device has sent start (within the join window).
    pub wait_for_start: bool,
    /// The PMU -> device link's channel model (`delay_ms` is its whole
    /// fixed delay: the device's distance is not in the model).
    pub link: Links,
}

impl Default for PmuStream {
    fn default() -> Self {
        PmuStream {
            serve: String::new(),
            rate_fps: 30,
            buses: vec![],
            branches: vec![],
            format: "float".into(),
            float_freq: "actual".into(),
            window_cycles: 2.0,
            streams: "one".into(),
            idcode: 1,
            wait_for_start: false,
            link: Links::default(),
        }
    }
}

/// A branch given as "FROM-TO" or "FROM-TO:CKT" (the scenario's
/// `fault.trip`, `pmu.branches`): its buses and circuit; errors name `key`.
pub fn parse_branch(t: &str, key: &str) -> Result<(u32, u32, Option<String>), Error> {
    let (buses, ckt) = match t.split_once(':') {
        Some((b, c)) => (b, Some(c.trim().to_string())),
        None => (t, None),
    };
    let (a, b) =
        buses.split_once('-').ok_or_else(|| Error::Scenario(format!("{key} = '{t}' is not FROM-TO or FROM-TO:CKT")))?;
    let n = |x: &str| {
        x.trim().parse::<u32>().map_err(|_| Error::Scenario(format!("{key} = '{t}': '{x}' is not a bus number")))
    };
    Ok((n(a)?, n(b)?, ckt))
}

impl PmuStream {
    /// The keys a case is not needed for (buses and branches are checked
    /// against the case when the run is set up).
    pub fn validate(&self) -> Result<(), Error> {
        let bad = |m: String| Err(Error::Scenario(format!("pmu.{m}")));
        if self.is_on()
            && let Err(e) = self.serve.parse::<edge::stream::Serve>()
        {
            return bad(format!("serve = {e}"));
        }
        if !(10..=240).contains(&self.rate_fps) {
            return bad(format!("rate_fps = {}: C37.118.1 reporting rates are 10 to 240 frames/s", self.rate_fps));
        }
        if !matches!(self.format.as_str(), "float" | "int16") {
            return bad(format!("format = '{}' must be 'float' or 'int16'", self.format));
        }
        if !matches!(self.streams.as_str(), "one" | "each") {
            return bad(format!("streams = '{}' must be 'one' or 'each'", self.streams));
        }
        if !matches!(self.float_freq.as_str(), "actual" | "deviation") {
            return bad(format!("float_freq = '{}' must be 'actual' or 'deviation'", self.float_freq));
        }
        if !(self.window_cycles.is_finite() && self.window_cycles > 0.0 && self.window_cycles <= 60.0) {
            return bad(format!("window_cycles = {} must be above 0 and at most 60 cycles", self.window_cycles));
        }
        if self.idcode == 0 {
            return bad("idcode = 0: IDCODEs start at 1".into());
        }
        if self.buses.len() > crate::limits::MAX_PMUS {
            return bad(format!("buses: {} PMUs, at most {} in one stream", self.buses.len(), crate::limits::MAX_PMUS));
        }
        if self.wait_for_start && self.is_on() && !self.serve.starts_with("tcp:") {
            return bad("wait_for_start = true needs serve = \"tcp:...\" (a UDP device sends no start)".into());
        }
        self.link.validate("pmu.link")
    }

    pub fn is_default(&self) -> bool {
        *self == PmuStream::default()
    }

    pub fn is_on(&self) -> bool {
        !self.serve.is_empty()
    }
}

/// `[output]`: what trajectory.csv holds beyond the machines' own columns.
#[derive(Debug, Clone, PartialEq, Eq, Deserialize, Serialize, Default)]
#[serde(deny_unknown_fields, default)]
pub struct Output {
    /// Extra columns: "voltage" (every bus's |V|, pu: `v_pu_B<bus>`) and/or
    /// "frequency" (every bus's frequency from the rate of change of its
    /// voltage angle: `f_hz_B<bus>`, or `f_pu_B<bus>` in pu).
    pub columns: Vec<String>,
    /// "" (machine speeds in pu, bus frequencies in Hz, as by default),
    /// "pu" or "hz": every frequency column in that unit (machine speeds
    /// `omega_pu_<G>` or `f_hz_<G>` = omega x the nominal frequency).
    pub frequency_unit: String,
    /// "generator" (G1..Gn, the default) or "bus" (`B<bus>_<id>`: the
    /// machine's bus number and machine id, as the case files name it).
    pub column_names: String,
}

impl Output {
    pub fn is_default(&self) -> bool {
        *self == Output::default()
    }

    /// The columns these keys ask for (errors name the key and value).
    pub fn columns(&self) -> Result<crate::columns::Columns, Error> {
        crate::columns::Columns::parse(&self.columns, &self.frequency_unit, &self.column_names)
            .map_err(|e| Error::Scenario(format!("output.{e}")))
    }
}

/// One `[[event]]`: `at_s` and `kind` (fault, clear, trip, close,
/// trip-gen, load, shunt) with the fields its kind needs: `bus` (fault,
/// clear, load, shunt), `branch` = "FROM-TO" or "FROM-TO:CKT" (trip,
/// close), `generator` = "G5" (trip-gen), `r_pu` and
/// `x_pu` (fault; default 0 + j1e-4), `factor` (load: times its power-flow
/// load), `mvar` (shunt; positive capacitive). The same events as
/// `--event T:KIND:ARGS`.
#[derive(Debug, Clone, PartialEq, Deserialize, Serialize, Default)]
#[serde(deny_unknown_fields, default)]
pub struct StudyEvent {
    pub at_s: f64,
    pub kind: String,
    #[serde(skip_serializing_if = "is_zero")]
    pub bus: u32,
    #[serde(skip_serializing_if = "String::is_empty")]
    pub branch: String,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub r_pu: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub x_pu: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub factor: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub mvar: Option<f64>,
    /// The generator of a `trip-gen` event, "G1".."Gn".
    #[serde(skip_serializing_if = "String::is_empty")]
    pub generator: String,
}

fn is_zero(b: &u32) -> bool {
    *b == 0
}

impl StudyEvent {
    /// As `--event`'s text, T:KIND:ARGS.
    pub fn spec(&self) -> String {
        let args = match self.kind.as_str() {
            "fault" => match (self.r_pu, self.x_pu) {
                (None, None) => self.bus.to_string(),
                (r, x) => format!(
                    "{}:{}:{}",
                    self.bus,
                    r.unwrap_or(plant_sim::events::DEFAULT_FAULT_R_PU),
                    x.unwrap_or(plant_sim::events::DEFAULT_FAULT_X_PU)
                ),
            },
            "clear" => self.bus.to_string(),
            "trip" | "close" => self.branch.clone(),
            "load" => format!("{}:{}", self.bus, self.factor.map(|f| f.to_string()).unwrap_or_default()),
            "shunt" => format!("{}:{}", self.bus, self.mvar.map(|f| f.to_string()).unwrap_or_default()),
            "trip-gen" => self.generator.clone(),
            _ => String::new(),
        };
        format!("{}:{}:{args}", self.at_s, self.kind)
    }

    /// The event, checked as `--event` is (the message names `[[event]]` N).
    pub fn parse(&self, n: usize) -> Result<(f64, plant_sim::EventKind), Error> {
        plant_sim::events::parse_event(&self.spec()).map_err(|e| Error::Scenario(format!("[[event]] {n}: {e}")))
    }

    /// An `[[event]]` for an event given as `--event`'s text.
    pub fn from_spec(spec: &str) -> Result<StudyEvent, Error> {
        use plant_sim::EventKind as K;
        let (t, kind) = plant_sim::events::parse_event(spec)?;
        let e = StudyEvent { at_s: t, ..Default::default() };
        Ok(match kind {
            K::BusFault { bus, r_pu, x_pu } => {
                StudyEvent { kind: "fault".into(), bus, r_pu: Some(r_pu), x_pu: Some(x_pu), ..e }
            }
            K::ClearFault { bus } => StudyEvent { kind: "clear".into(), bus, ..e },
            K::TripBranch { from, to, ckt } | K::CloseBranch { from, to, ckt } => StudyEvent {
                kind: if spec.split(':').nth(1).map(str::trim) == Some("close") { "close" } else { "trip" }.into(),
                branch: format!("{from}-{to}{}", ckt.map(|c| format!(":{c}")).unwrap_or_default()),
                ..e
            },
            K::LoadStep { bus, factor } => StudyEvent { kind: "load".into(), bus, factor: Some(factor), ..e },
            K::ShuntStep { bus, mvar } => StudyEvent { kind: "shunt".into(), bus, mvar: Some(mvar), ..e },
            K::TripGenerator { name } => StudyEvent { kind: "trip-gen".into(), generator: name, ..e },
        })
    }
}

#[derive(Debug, Clone, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields, default)]
pub struct Fault {
    /// Table II case 1..4, or 0 for a fault given by `bus` (or none when bus = 0).
    pub case: u32,
    pub bus: u32,
    /// Branch tripped at clearing, "FROM-TO" or "FROM-TO:CKT"; empty: none.
    pub trip: String,
    pub at_s: f64,
    pub clear_s: f64,
    pub r_pu: f64,
    pub x_pu: f64,
}

#[derive(Debug, Clone, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields, default)]
pub struct Control {
    /// "none", "centralized", "decentralized", "adaptive" or "distributed".
    pub kind: String,
    /// Distributed scenario: "A", "B" or "C".
    pub scenario: String,
    /// Number of control areas (spectral clustering).
    pub areas: usize,
    /// Control starts acting at this time, s (the paper: 0.7 s).
    pub activate_at_s: f64,
    /// Closed-loop time constant tau, s: alpha_i = 2 H_i / tau.
    pub tau_s: f64,
    /// DiPFL update ratio gamma, 1/s.
    pub gamma_per_s: f64,
    /// Adaptive switching margin T_s, s: switch at t^max* - T_s.
    pub safety_margin_s: f64,
    /// ESS capacity as a fraction of each machine's rating (eq. 24's C_i).
    pub ess_fraction_of_rating: f64,
    /// ESS energy capacity of each unit, as seconds at its power limit C_i
    /// (inf: no energy limit, as the paper).
    #[serde(skip_serializing_if = "is_inf")]
    pub ess_energy_s: f64,
    /// Each unit's state of charge at t = 0, a fraction of its energy
    /// capacity (used only with a finite ess_energy_s).
    #[serde(skip_serializing_if = "is_half")]
    pub ess_initial_soc: f64,
    /// Sensors report every this many ticks.
    pub sensor_period_ticks: u64,
    /// The generator whose bus hosts the central controller.
    pub centre: String,
    /// Readings of the paper where it is ambiguous (docs/experiments.md,
    /// "Readings"); each default is the documented one.
    /// DiPFL first level: "eq28" (as printed, u = -alpha (omega - omega_hat))
    /// or "feedback-linearized" (u = -P_A - alpha (omega - omega_hat), P_A
    /// measured at the machine).
    #[serde(skip_serializing_if = "is_eq28")]
    pub dipfl_law: String,
    /// Who actuates in DiPFL scenario B: "all" (the head sends its area
    /// reference, every generator applies eq. 28) or "heads" (only the heads'
    /// ESS act, from their members' measurements).
    #[serde(skip_serializing_if = "is_all")]
    pub b_actuators: String,
    /// Where a scenario C head's P_A comes from: "local" (measured at the
    /// head) or "communicated" (estimated from the latest communicated states
    /// of every machine through the head's network model, as the central
    /// controller does; other areas' states relayed by their heads).
    #[serde(skip_serializing_if = "is_local")]
    pub c_head_pa: String,
}

#[derive(Debug, Clone, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields, default)]
pub struct Links {
    /// "fibre": propagation over the equivalent distance + `delay_ms`;
    /// "constant": `delay_ms` alone.
    pub kind: String,
    /// Fixed sensing/processing/transmission delay (fibre) or the whole delay (constant), ms.
    pub delay_ms: f64,
    /// Delay of the actuation links (controller to ESS), ms, on top of fibre propagation.
    pub actuation_delay_ms: f64,
    /// Jitter distribution: "none", "uniform", "normal", "pareto", "paretonormal".
    pub jitter: String,
    pub jitter_ms: f64,
    pub jitter_correlation: f64,
    pub no_reorder: bool,
    /// Independent loss probability.
    pub loss: f64,
    /// Gilbert-Elliott loss (netem gemodel p r 1-h 1-k); all zero: off.
    pub ge_p: f64,
    pub ge_r: f64,
    pub ge_loss_good: f64,
    pub ge_loss_bad: f64,
    /// Fibre signal speed, m/s.
    pub fibre_speed_m_per_s: f64,
    /// netem `loss random P CORR`: the correlation of `loss`'s draws, [0, 1).
    pub loss_correlation: f64,
    /// netem `loss state p13 [p31 [p32 [p23 [p14]]]]`: the 4-state Markov
    /// loss model, 1 to 5 probabilities with tc's defaults for the rest
    /// (p31 = 1 - p13, p32 = 0, p23 = 1, p14 = 0); empty: off.
    pub loss_state: Vec<f64>,
    /// netem `duplicate P CORR`: probability a message is sent twice.
    pub duplicate: f64,
    pub duplicate_correlation: f64,
    /// netem `corrupt P CORR`: probability one bit of a message flips.
    pub corrupt: f64,
    pub corrupt_correlation: f64,
    /// Deliver corrupted messages (a bit flipped in their values) instead
    /// of dropping them at the receiver's checksum.
    pub corrupt_deliver: bool,
    /// netem `reorder P CORR gap N`: after `reorder_gap` messages sent with
    /// their delay, each further one is sent at once with probability P.
    pub reorder: f64,
    pub reorder_correlation: f64,
    pub reorder_gap: u32,
    /// netem `rate`: the link's capacity, kbit/s; 0: unlimited (no queue).
    pub rate_kbit: f64,
    /// netem's packet overhead: bytes added to each message on the wire.
    pub overhead_bytes: u32,
    /// netem `limit`: messages the link's queue holds (tail drop beyond).
    pub limit: u32,
    /// A measured one-way delay trace (CSV `time_s,delay_ms`, `lost` for a
    /// lost packet) in place of `delay_ms` and jitter; "": none.
    pub delay_trace: String,
    /// Repeat the delay trace; else it must cover the run.
    pub delay_trace_loop: bool,
    /// A Mahimahi delivery-opportunity trace in place of `rate_kbit`; "": none.
    pub bandwidth_trace: String,
    /// Repeat the bandwidth trace (mahimahi's default); else it must cover the run.
    pub bandwidth_trace_loop: bool,
    /// Links with the same name here share one queue (their rate and
    /// limit must agree): a shared bottleneck. "": the link's own.
    pub bottleneck: String,
    /// What `limit` counts: "queue" (the messages waiting for the
    /// bottleneck; only with a rate) or "netem" (every message the link
    /// holds, waiting or delayed, as netem's qdisc counts; with or without
    /// a rate).
    pub limit_counts: String,
}

/// One `[[link]]` rule: the links `select` picks, and the `[links]` keys it
/// sets for them (later rules override earlier ones key by key).
#[derive(Debug, Clone, PartialEq, Default, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct LinkRule {
    /// A link name (`meas:G3->centre`), a pattern with `*` (`meas:*`), a
    /// kind (`kind:meas`, `kind:cmd`, `kind:status`, `kind:ref`,
    /// `kind:relay`), an area (`area:2`, counted from 1: every link that
    /// starts or ends at one of its generators), a generator (`G3`), or `all`.
    pub select: String,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub kind: Option<String>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub delay_ms: Option<f64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub actuation_delay_ms: Option<f64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub jitter: Option<String>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub jitter_ms: Option<f64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub jitter_correlation: Option<f64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub no_reorder: Option<bool>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub loss: Option<f64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub ge_p: Option<f64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub ge_r: Option<f64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub ge_loss_good: Option<f64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub ge_loss_bad: Option<f64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub fibre_speed_m_per_s: Option<f64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub loss_correlation: Option<f64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub loss_state: Option<Vec<f64>>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub duplicate: Option<f64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub duplicate_correlation: Option<f64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub corrupt: Option<f64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub corrupt_correlation: Option<f64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub corrupt_deliver: Option<bool>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub reorder: Option<f64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub reorder_correlation: Option<f64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub reorder_gap: Option<u32>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub rate_kbit: Option<f64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub overhead_bytes: Option<u32>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub limit: Option<u32>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub delay_trace: Option<String>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub delay_trace_loop: Option<bool>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub bandwidth_trace: Option<String>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub bandwidth_trace_loop: Option<bool>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub bottleneck: Option<String>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub limit_counts: Option<String>,
}

impl LinkRule {
    /// `links` with this rule's keys set.
    pub fn apply(&self, links: &mut Links) {
        macro_rules! set {
            ($($k:ident),*) => {$(
                if let Some(v) = &self.$k {
                    links.$k = v.clone();
                }
            )*};
        }
        set!(
            kind,
            delay_ms,
            actuation_delay_ms,
            jitter,
            jitter_ms,
            jitter_correlation,
            no_reorder,
            loss,
            ge_p,
            ge_r,
            ge_loss_good,
            ge_loss_bad,
            fibre_speed_m_per_s,
            loss_correlation,
            loss_state,
            duplicate,
            duplicate_correlation,
            corrupt,
            corrupt_correlation,
            corrupt_deliver,
            reorder,
            reorder_correlation,
            reorder_gap,
            rate_kbit,
            overhead_bytes,
            limit,
            delay_trace,
            delay_trace_loop,
            bandwidth_trace,
            bandwidth_trace_loop,
            bottleneck,
            limit_counts
        );
    }
}

/// An outage of the named links (the `link` column of links.csv) or of every
/// link touching a generator ("G3") or "all".
#[derive(Debug, Clone, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct Outage {
    pub links: Vec<String>,
    pub from_s: f64,
    pub to_s: f64,
}

#[derive(Debug, Clone, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct DosWindow {
    pub links: Vec<String>,
    pub from_s: f64,
    pub to_s: f64,
    #[serde(default)]
    pub extra_delay_ms: f64,
    #[serde(default)]
    pub loss: f64,
}

/// An attacker's flood: traffic at `rate_kbit` in packets of
/// `packet_bytes` entering the queue of each link `links` selects (in any
/// form a `[[link]]` rule's `select` takes; links with a `rate_kbit`),
/// while [from_s, to_s) lasts.
#[derive(Debug, Clone, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct FloodWindow {
    pub links: Vec<String>,
    pub from_s: f64,
    pub to_s: f64,
    pub rate_kbit: f64,
    #[serde(default = "default_flood_packet_bytes")]
    pub packet_bytes: u32,
    /// "poisson" (exponential gaps, the default) or "constant" (even gaps).
    #[serde(default = "default_flood_pattern")]
    pub pattern: String,
}

/// A data-integrity attack: while [from_s, to_s) lasts, an attacker on
/// the path of each link `links` selects (any `[[link]]` select form)
/// rewrites what it carries: `kind = "bias"` adds `offset` to the chosen
/// `fields`, `"scale"` multiplies them by `factor`, `"replay"` sends the
/// message of `lag_ms` earlier stamped as fresh, `"freeze"` sends the
/// window's first message again and again stamped as fresh.
#[derive(Debug, Clone, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct AttackWindow {
    pub links: Vec<String>,
    pub from_s: f64,
    pub to_s: f64,
    pub kind: String,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub offset: Option<f64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub factor: Option<f64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub lag_ms: Option<f64>,
    /// The values bias and scaling change, by name (measurements:
    /// delta_rad, omega_pu, eqp_pu, edp_pu; commands: u_pu; references:
    /// omega_hat_pu); empty: all of them.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub fields: Vec<String>,
}

/// `attack.kind`'s words.
pub const ATTACK_KINDS: [&str; 4] = ["bias", "scale", "replay", "freeze"];

fn default_flood_packet_bytes() -> u32 {
    1000
}

fn default_flood_pattern() -> String {
    "poisson".into()
}

#[derive(Debug, Clone, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields, default)]
pub struct Stability {
    /// A generator is settled once |omega - 1| stays below this, pu.
    pub omega_band_pu: f64,
    /// Synchronism is lost when any rotor-angle difference exceeds this, rad.
    pub max_angle_difference_rad: f64,
    /// A stable run whose last generator settled less than this before the
    /// end says so in its verdict, s.
    pub settle_margin_s: f64,
}

impl Default for Scenario {
    fn default() -> Self {
        Scenario {
            name: "default".into(),
            case: "ne39".into(),
            model: "two-axis".into(),
            controls: "none".into(),
            strict: false,
            dyr_zeros: "psse".into(),
            t_end_s: 10.0,
            tick_ms: 1.0,
            substeps: 1,
            seed: 1,
            fault: Fault::default(),
            control: Control::default(),
            links: Links::default(),
            outage: vec![],
            dos: vec![],
            stability: Stability::default(),
            events: vec![],
            output: Output::default(),
            link_rules: vec![],
            floods: vec![],
            attacks: vec![],
            pmu: PmuStream::default(),
            modbus: ModbusPort::default(),
        }
    }
}

impl Default for Fault {
    fn default() -> Self {
        Fault { case: 1, bus: 0, trip: String::new(), at_s: 0.5, clear_s: 0.6, r_pu: 0.0, x_pu: 1e-4 }
    }
}

impl Default for Control {
    fn default() -> Self {
        Control {
            kind: "adaptive".into(),
            scenario: "A".into(),
            areas: 4,
            activate_at_s: 0.7,
            tau_s: 0.2,
            gamma_per_s: 0.5,
            safety_margin_s: 0.02,
            ess_fraction_of_rating: 0.5,
            ess_energy_s: f64::INFINITY,
            ess_initial_soc: 0.5,
            sensor_period_ticks: 1,
            centre: "G1".into(),
            dipfl_law: "eq28".into(),
            b_actuators: "all".into(),
            c_head_pa: "local".into(),
        }
    }
}

impl Default for Links {
    fn default() -> Self {
        Links {
            kind: "fibre".into(),
            delay_ms: 10.0,
            actuation_delay_ms: 0.0,
            jitter: "none".into(),
            jitter_ms: 0.0,
            jitter_correlation: 0.0,
            no_reorder: false,
            loss: 0.0,
            ge_p: 0.0,
            ge_r: 0.0,
            ge_loss_good: 0.0,
            ge_loss_bad: 0.0,
            fibre_speed_m_per_s: 3.0e8,
            loss_correlation: 0.0,
            loss_state: vec![],
            duplicate: 0.0,
            duplicate_correlation: 0.0,
            corrupt: 0.0,
            corrupt_correlation: 0.0,
            corrupt_deliver: false,
            reorder: 0.0,
            reorder_correlation: 0.0,
            reorder_gap: 1,
            rate_kbit: 0.0,
            overhead_bytes: 0,
            limit: 1000,
            delay_trace: String::new(),
            delay_trace_loop: false,
            bandwidth_trace: String::new(),
            bandwidth_trace_loop: true,
            bottleneck: String::new(),
            limit_counts: "queue".into(),
        }
    }
}

impl Default for Stability {
    fn default() -> Self {
        Stability { omega_band_pu: 1e-3, max_angle_difference_rad: std::f64::consts::PI, settle_margin_s: 2.0 }
    }
}

impl Stability {
    /// The verdict's criteria.
    pub fn criteria(&self) -> crate::stability::Criteria {
        crate::stability::Criteria {
            omega_band_pu: self.omega_band_pu,
            max_angle_difference_rad: self.max_angle_difference_rad,
            settle_margin_s: self.settle_margin_s,
        }
    }
}

impl Scenario {
    pub fn from_toml(text: &str, file: &str) -> Result<Scenario, Error> {
        let s: Scenario = toml::from_str(text).map_err(|e| {
            let line = e.span().map(|sp| text[..sp.start].matches('\n').count() + 1).unwrap_or(0);
            Error::Scenario(format!("{file}:{line}: {}", e.message()))
        })?;
        // Defaults follow the file: a PSS/E case without `model` or
        // `controls` runs its machines and controls as its DYR file says.
        let mut s = s;
        if s.case.starts_with("raw:") {
            let table: toml::Table =
                text.parse().map_err(|e: toml::de::Error| Error::Scenario(format!("{file}: {}", e.message())))?;
            if !table.contains_key("model") {
                s.model = "dyr".into();
            }
            if !table.contains_key("controls") {
                s.controls = "dyr".into();
            }
        }
        s.validate().map_err(|e| Error::Scenario(format!("{file}: {e}")))?;
        Ok(s)
    }

    /// Range checks; each error names the key.
    pub fn validate(&self) -> Result<(), Error> {
        let pos = |k: &str, v: f64| {
            if v.is_finite() && v > 0.0 { Ok(()) } else { Err(Error::Scenario(format!("{k} = {v} must be positive"))) }
        };
        let nonneg = |k: &str, v: f64| {
            if v.is_finite() && v >= 0.0 {
                Ok(())
            } else {
                Err(Error::Scenario(format!("{k} = {v} must not be negative")))
            }
        };
        let prob = |k: &str, v: f64| {
            if v.is_finite() && (0.0..=1.0).contains(&v) {
                Ok(())
            } else {
                Err(Error::Scenario(format!("{k} = {v} must be a probability in [0, 1]")))
            }
        };
        crate::limits::check_run_size(
            self.t_end_s,
            self.tick_ms,
            self.substeps,
            0,
            ("t_end_s", "tick_ms", "substeps"),
        )?;
        if !matches!(self.model.as_str(), "classical" | "two-axis" | "dyr") {
            return Err(Error::Scenario(format!("model = '{}' must be 'classical', 'two-axis' or 'dyr'", self.model)));
        }
        if plant_sim::controls::Preset::parse(&self.controls).is_none() {
            return Err(Error::Scenario(format!(
                "controls = '{}' must be 'none', 'ne39', 'ne39-exciters', 'ne39-governors' or 'dyr'",
                self.controls
            )));
        }
        if self.controls != "none" && self.model == "classical" {
            return Err(Error::Scenario(format!(
                "controls = '{}' needs model = 'two-axis' or 'dyr' (an exciter drives a field winding)",
                self.controls
            )));
        }
        let f = &self.fault;
        if f.case > 4 {
            return Err(Error::Scenario(format!(
                "fault.case = {} must be 0 (use fault.bus) or a Table II case 1..4",
                f.case
            )));
        }
        nonneg("fault.at_s", f.at_s)?;
        nonneg("fault.clear_s", f.clear_s)?;
        nonneg("fault.r_pu", f.r_pu)?;
        nonneg("fault.x_pu", f.x_pu)?;
        self.dc_zeros()?;
        let c = &self.control;
        c.parse_kind()?;
        c.parse_architecture()?;
        c.parse_dipfl_law()?;
        c.parse_b_actuators()?;
        c.parse_c_head_pa()?;
        if c.areas == 0 {
            return Err(Error::Scenario("control.areas = 0 must be at least 1".into()));
        }
        let t_end = self.t_end_s;
        let within = |k: &str, v: f64| {
            if v <= t_end {
                Ok(())
            } else {
                Err(Error::Scenario(format!("{k} = {v} s is after the end of the run (t_end_s = {t_end} s)")))
            }
        };
        if f.case != 0 || f.bus != 0 {
            within("fault.at_s", f.at_s)?;
            within("fault.clear_s", f.clear_s)?;
        }
        if c.kind != "none" {
            within("control.activate_at_s", c.activate_at_s)?;
        }
        nonneg("control.activate_at_s", c.activate_at_s)?;
        pos("control.tau_s", c.tau_s)?;
        nonneg("control.gamma_per_s", c.gamma_per_s)?;
        nonneg("control.safety_margin_s", c.safety_margin_s)?;
        nonneg("control.ess_fraction_of_rating", c.ess_fraction_of_rating)?;
        if c.ess_energy_s.is_nan() || c.ess_energy_s <= 0.0 {
            return Err(Error::Scenario(format!(
                "control.ess_energy_s = {} must be positive (seconds at the power limit; inf: no energy limit)",
                c.ess_energy_s
            )));
        }
        prob("control.ess_initial_soc", c.ess_initial_soc)?;
        if c.sensor_period_ticks == 0 {
            return Err(Error::Scenario("control.sensor_period_ticks = 0 must be at least 1".into()));
        }
        self.links.validate("links")?;
        self.pmu.validate()?;
        self.modbus.validate()?;
        for (i, rule) in self.link_rules.iter().enumerate() {
            if rule.select.trim().is_empty() {
                return Err(Error::Scenario(format!(
                    "link[{i}].select = '': name links (a link, a pattern such as meas:*, kind:K, area:N, a generator or all)"
                )));
            }
            let mut l = self.links.clone();
            rule.apply(&mut l);
            l.validate(&format!("link[{i}]"))?;
        }
        for (i, o) in self.outage.iter().enumerate() {
            nonneg(&format!("outage[{i}].from_s"), o.from_s)?;
            within(&format!("outage[{i}].from_s"), o.from_s)?;
            if o.links.is_empty() {
                return Err(Error::Scenario(format!(
                    "outage[{i}].links = []: name at least one link, generator (\"G3\") or \"all\""
                )));
            }
            if !(o.to_s.is_finite() && o.to_s > o.from_s) {
                return Err(Error::Scenario(format!(
                    "outage[{i}].to_s = {} must be after from_s = {}",
                    o.to_s, o.from_s
                )));
            }
        }
        for (i, d) in self.dos.iter().enumerate() {
            nonneg(&format!("dos[{i}].from_s"), d.from_s)?;
            within(&format!("dos[{i}].from_s"), d.from_s)?;
            if d.links.is_empty() {
                return Err(Error::Scenario(format!(
                    "dos[{i}].links = []: name at least one link, generator (\"G3\") or \"all\""
                )));
            }
            if !(d.to_s.is_finite() && d.to_s > d.from_s) {
                return Err(Error::Scenario(format!("dos[{i}].to_s = {} must be after from_s = {}", d.to_s, d.from_s)));
            }
            nonneg(&format!("dos[{i}].extra_delay_ms"), d.extra_delay_ms)?;
            prob(&format!("dos[{i}].loss"), d.loss)?;
        }
        for (i, f) in self.floods.iter().enumerate() {
            nonneg(&format!("flood[{i}].from_s"), f.from_s)?;
            within(&format!("flood[{i}].from_s"), f.from_s)?;
            if f.links.is_empty() {
                return Err(Error::Scenario(format!(
                    "flood[{i}].links = []: name at least one link, generator (\"G3\") or \"all\""
                )));
            }
            if !(f.to_s.is_finite() && f.to_s > f.from_s) {
                return Err(Error::Scenario(format!(
                    "flood[{i}].to_s = {} must be after from_s = {}",
                    f.to_s, f.from_s
                )));
            }
            pos(&format!("flood[{i}].rate_kbit"), f.rate_kbit)?;
            if f.packet_bytes == 0 || f.packet_bytes > 65_535 {
                return Err(Error::Scenario(format!(
                    "flood[{i}].packet_bytes = {} must be 1..=65535 (an IP packet)",
                    f.packet_bytes
                )));
            }
            choose(&format!("flood[{i}].pattern"), &f.pattern, &FLOOD_PATTERNS, true)?;
        }
        for (i, a) in self.attacks.iter().enumerate() {
            let key = |k: &str| format!("attack[{i}].{k}");
            nonneg(&key("from_s"), a.from_s)?;
            within(&key("from_s"), a.from_s)?;
            if a.links.is_empty() {
                return Err(Error::Scenario(format!("{} = []: name at least one link", key("links"))));
            }
            if !(a.to_s.is_finite() && a.to_s > a.from_s) {
                return Err(Error::Scenario(format!(
                    "{} = {} must be after from_s = {}",
                    key("to_s"),
                    a.to_s,
                    a.from_s
                )));
            }
            let choices: Vec<(&str, ())> = ATTACK_KINDS.iter().map(|w| (*w, ())).collect();
            choose(&key("kind"), &a.kind, &choices, true)?;
            let needs = |k: &str, v: Option<f64>| match v {
                Some(v) if v.is_finite() => Ok(v),
                Some(v) => Err(Error::Scenario(format!("{} = {v} must be a finite number", key(k)))),
                None => Err(Error::Scenario(format!("{} = \"{}\" needs {}", key("kind"), a.kind, key(k)))),
            };
            let unused = |k: &str, v: Option<f64>| match v {
                Some(_) => Err(Error::Scenario(format!("{} is not used by kind = \"{}\"", key(k), a.kind))),
                None => Ok(()),
            };
            let (o, f, l) = (a.offset, a.factor, a.lag_ms);
            match a.kind.as_str() {
                "bias" => {
                    needs("offset", o)?;
                    unused("factor", f)?;
                    unused("lag_ms", l)?;
                }
                "scale" => {
                    needs("factor", f)?;
                    unused("offset", o)?;
                    unused("lag_ms", l)?;
                }
                "replay" => {
                    if needs("lag_ms", l)? <= 0.0 {
                        return Err(Error::Scenario(format!(
                            "{} = {} must be positive",
                            key("lag_ms"),
                            l.unwrap_or(0.0)
                        )));
                    }
                    unused("offset", o)?;
                    unused("factor", f)?;
                }
                _ => {
                    unused("offset", o)?;
                    unused("factor", f)?;
                    unused("lag_ms", l)?;
                }
            }
            if matches!(a.kind.as_str(), "replay" | "freeze") && !a.fields.is_empty() {
                return Err(Error::Scenario(format!(
                    "{}: a {} replaces whole messages; fields is for bias and scale",
                    key("fields"),
                    a.kind
                )));
            }
        }
        pos("stability.omega_band_pu", self.stability.omega_band_pu)?;
        pos("stability.max_angle_difference_rad", self.stability.max_angle_difference_rad)?;
        nonneg("stability.settle_margin_s", self.stability.settle_margin_s)?;
        self.output.columns()?;
        Ok(())
    }

    /// The scenario as a TOML file that reads back to the same scenario
    /// (every key resolved: written into results folders for provenance).
    pub fn to_toml(&self) -> Result<String, Error> {
        let text =
            toml::to_string(self).map_err(|e| Error::Scenario(format!("cannot write the scenario as TOML: {e}")))?;
        if self.case.starts_with("raw:") && is_none_str(&self.controls) {
            // Left out, "none" would read back as the PSS/E case's default
            // ("dyr"): say it.
            let model = format!("model = \"{}\"\n", self.model);
            return Ok(text.replacen(&model, &format!("{model}controls = \"none\"\n"), 1));
        }
        Ok(text)
    }

    /// A short digest of the scenario's content (FNV-1a of its canonical
    /// debug form), so results can be traced to their inputs.
    pub fn digest(&self) -> String {
        // Keys added later (the readings, the event list) at their defaults are left out,
        // so a scenario that does not use them keeps the digest its results
        // were recorded with. (Debug escapes quotes inside strings, so no
        // value can contain these patterns.)
        let mut text = format!("{self:?}");
        text = text.replacen(&format!(", pmu: {:?}", PmuStream::default()), "", 1);
        text = text.replacen(&format!(", modbus: {:?}", ModbusPort::default()), "", 1);
        for default in [
            ", strict: false",
            ", dyr_zeros: \"psse\"",
            ", dipfl_law: \"eq28\"",
            ", b_actuators: \"all\"",
            ", c_head_pa: \"local\"",
            ", events: []",
            ", settle_margin_s: 2.0",
            ", ess_energy_s: inf",
            ", ess_initial_soc: 0.5",
            ", output: Output { columns: [], frequency_unit: \"\", column_names: \"\" }",
            ", link_rules: []",
            ", floods: []",
            ", attacks: []",
        ] {
            text = text.replacen(default, "", 1);
        }
        // The channel keys added with netem's models, at their defaults
        // ([links]) or unset ([[link]] rules).
        let links = format!("{:?}", Links::default());
        let first = ", loss_correlation: ";
        if let Some(at) = links.find(first) {
            text = text.replace(&links[at..links.len() - 2], "");
        }
        let rule = format!("{:?}", LinkRule::default());
        if let Some(at) = rule.find(first) {
            text = text.replace(&rule[at..rule.len() - 2], "");
        }
        // Each event's generator field (added with trip-gen), when unused.
        text = text.replace(", generator: \"\"", "");
        let mut h: u64 = 0xcbf2_9ce4_8422_2325;
        for b in text.bytes() {
            h ^= b as u64;
            h = h.wrapping_mul(0x0100_0000_01b3);
        }
        format!("{h:016x}")
    }
}

fn is_inf(v: &f64) -> bool {
    *v == f64::INFINITY
}

fn is_half(v: &f64) -> bool {
    *v == 0.5
}

fn is_false(b: &bool) -> bool {
    !*b
}

fn is_psse(s: &str) -> bool {
    s == "psse"
}

fn is_none_str(s: &str) -> bool {
    s == "none"
}

fn is_eq28(s: &str) -> bool {
    s == "eq28"
}

fn is_all(s: &str) -> bool {
    s == "all"
}

fn is_local(s: &str) -> bool {
    s == "local"
}

impl Scenario {
    /// The reading of DC exciters' VRMAX = 0 and KE = 0 (`dyr_zeros`).
    pub fn dc_zeros(&self) -> Result<plant_sim::controls::DcZeros, Error> {
        use plant_sim::controls::DcZeros::*;
        choose("dyr_zeros", &self.dyr_zeros, &[("psse", Psse), ("andes", Andes)], true)
    }
}

pub use controllers::assign::{BActuators, ControlKind, HeadPa};

/// What a link's delay is made of (`links.kind`).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum LinkKind {
    /// Propagation over the equivalent distance, plus the fixed delay.
    Fibre,
    /// The fixed delay alone.
    Constant,
}

/// The jitter's distribution (`links.jitter`; netem's names).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum JitterKind {
    None,
    Uniform,
    Normal,
    Pareto,
    ParetoNormal,
    /// `dist:FILE`: a netem distribution table (an iproute2 `.dist` file).
    Table,
}

/// `links.limit_counts`'s words: whether `limit` counts every message
/// held (netem's reading) rather than the bottleneck's queue.
pub const LIMIT_COUNTS: [(&str, bool); 2] = [("queue", false), ("netem", true)];

impl Links {
    /// Whether `limit` is netem's (every message held).
    pub fn limit_is_netem(&self) -> bool {
        choose("links.limit_counts", &self.limit_counts, &LIMIT_COUNTS, true).unwrap_or(false)
    }
}

/// `flood.pattern`'s words: whether the flood's gaps are exponential.
pub const FLOOD_PATTERNS: [(&str, bool); 2] = [("poisson", true), ("constant", false)];

/// `links.kind`'s words.
const LINK_KINDS: [(&str, LinkKind); 2] = [("fibre", LinkKind::Fibre), ("constant", LinkKind::Constant)];
/// `links.jitter`'s words (netem's distribution names).
const JITTER_KINDS: [(&str, JitterKind); 5] = [
    ("none", JitterKind::None),
    ("uniform", JitterKind::Uniform),
    ("normal", JitterKind::Normal),
    ("pareto", JitterKind::Pareto),
    ("paretonormal", JitterKind::ParetoNormal),
];

impl Links {
    /// Every key in range; errors name `prefix.key` (`links.delay_ms`,
    /// `link[2].loss`).
    pub fn validate(&self, prefix: &str) -> Result<(), Error> {
        let k = |key: &str| format!("{prefix}.{key}");
        let bad = |key: &str, v: f64, rule: &str| Err(Error::Scenario(format!("{} = {v} {rule}", k(key))));
        let nonneg =
            |key: &str, v: f64| if v.is_finite() && v >= 0.0 { Ok(()) } else { bad(key, v, "must not be negative") };
        let prob = |key: &str, v: f64| {
            if v.is_finite() && (0.0..=1.0).contains(&v) {
                Ok(())
            } else {
                bad(key, v, "must be a probability in [0, 1]")
            }
        };
        choose(&k("kind"), &self.kind, &LINK_KINDS, true)?;
        nonneg("delay_ms", self.delay_ms)?;
        nonneg("actuation_delay_ms", self.actuation_delay_ms)?;
        self.parse_jitter_kind_as(&k("jitter"))?;
        nonneg("jitter_ms", self.jitter_ms)?;
        let corr = |key: &str, v: f64| {
            if v.is_finite() && (0.0..1.0).contains(&v) { Ok(()) } else { bad(key, v, "must be in [0, 1)") }
        };
        corr("jitter_correlation", self.jitter_correlation)?;
        prob("loss", self.loss)?;
        corr("loss_correlation", self.loss_correlation)?;
        if self.loss_state.len() > 5 {
            return Err(Error::Scenario(format!(
                "{} has {} values: netem's 4-state model takes 1 to 5 (p13 [p31 [p32 [p23 [p14]]]])",
                k("loss_state"),
                self.loss_state.len()
            )));
        }
        for (i, &v) in self.loss_state.iter().enumerate() {
            prob(&format!("loss_state[{i}]"), v)?;
        }
        if let Some([p13, p31, p32, _, p14]) = self.four_state() {
            if p13 + p14 > 1.0 {
                return bad("loss_state p13 + p14", p13 + p14, "must be at most 1");
            }
            if p31 + p32 > 1.0 {
                return bad("loss_state p31 + p32", p31 + p32, "must be at most 1");
            }
        }
        for (key, p, c) in [
            ("duplicate", self.duplicate, self.duplicate_correlation),
            ("corrupt", self.corrupt, self.corrupt_correlation),
            ("reorder", self.reorder, self.reorder_correlation),
        ] {
            prob(key, p)?;
            corr(&format!("{key}_correlation"), c)?;
        }
        if self.reorder > 0.0 && self.no_reorder {
            return Err(Error::Scenario(format!(
                "{} = {} and {} = true contradict: reorder sends messages ahead of earlier ones",
                k("reorder"),
                self.reorder,
                k("no_reorder")
            )));
        }
        nonneg("rate_kbit", self.rate_kbit)?;
        if self.limit == 0 {
            return bad("limit", 0.0, "must be at least 1 (messages the queue holds)");
        }
        if !self.delay_trace.is_empty() && self.jitter != "none" {
            return Err(Error::Scenario(format!(
                "{} and {} = '{}' contradict: the trace's delays replace the delay model and its jitter",
                k("delay_trace"),
                k("jitter"),
                self.jitter
            )));
        }
        if !self.bandwidth_trace.is_empty() && self.rate_kbit > 0.0 {
            return Err(Error::Scenario(format!(
                "{} and {} = {} contradict: the trace's delivery opportunities are the link's capacity",
                k("bandwidth_trace"),
                k("rate_kbit"),
                self.rate_kbit
            )));
        }
        choose(&k("limit_counts"), &self.limit_counts, &LIMIT_COUNTS, true)?;
        if !self.bottleneck.is_empty() && self.rate_kbit == 0.0 && self.bandwidth_trace.is_empty() {
            return Err(Error::Scenario(format!(
                "{} = '{}' needs a rate_kbit or a bandwidth_trace (the shared queue's capacity)",
                k("bottleneck"),
                self.bottleneck
            )));
        }
        if self.overhead_bytes > 65_535 {
            return bad("overhead_bytes", self.overhead_bytes as f64, "must be at most 65535");
        }
        for (key, v) in [
            ("ge_p", self.ge_p),
            ("ge_r", self.ge_r),
            ("ge_loss_good", self.ge_loss_good),
            ("ge_loss_bad", self.ge_loss_bad),
        ] {
            prob(key, v)?;
        }
        if !(self.fibre_speed_m_per_s.is_finite() && self.fibre_speed_m_per_s > 0.0) {
            return bad("fibre_speed_m_per_s", self.fibre_speed_m_per_s, "must be positive");
        }
        Ok(())
    }

    pub fn parse_link_kind(&self) -> Result<LinkKind, Error> {
        choose("links.kind", &self.kind, &LINK_KINDS, true)
    }

    pub fn parse_jitter_kind(&self) -> Result<JitterKind, Error> {
        self.parse_jitter_kind_as("links.jitter")
    }

    fn parse_jitter_kind_as(&self, key: &str) -> Result<JitterKind, Error> {
        if let Some(path) = self.jitter.strip_prefix("dist:") {
            if path.trim().is_empty() {
                return Err(Error::Scenario(format!(
                    "{key} = 'dist:': name a netem distribution table (dist:/usr/lib/x86_64-linux-gnu/tc/normal.dist)"
                )));
            }
            return Ok(JitterKind::Table);
        }
        choose(key, &self.jitter, &JITTER_KINDS, false)
            .map_err(|e| Error::Scenario(format!("{e}, or dist:FILE (a netem .dist table)")))
    }

    /// The distribution table's file of `jitter = "dist:FILE"`.
    pub fn jitter_table_path(&self) -> Option<&str> {
        self.jitter.strip_prefix("dist:")
    }

    /// `loss_state` with tc's defaults filled in: p13, p31, p32, p23, p14.
    pub fn four_state(&self) -> Option<[f64; 5]> {
        let v = &self.loss_state;
        let p13 = *v.first()?;
        let get = |i: usize, default: f64| v.get(i).copied().unwrap_or(default);
        Some([p13, get(1, 1.0 - p13), get(2, 0.0), get(3, 1.0), get(4, 0.0)])
    }

    /// `links.kind` of a validated scenario (else fibre).
    pub fn link_kind(&self) -> LinkKind {
        self.parse_link_kind().unwrap_or(LinkKind::Fibre)
    }

    /// `links.jitter` of a validated scenario (else none).
    pub fn jitter_kind(&self) -> JitterKind {
        self.parse_jitter_kind().unwrap_or(JitterKind::None)
    }
}

/// `value` of scenario key `key` as one of `choices`: the error names the
/// key, the value and every word allowed (`quoted`: in quotes).
fn choose<T: Copy>(key: &str, value: &str, choices: &[(&str, T)], quoted: bool) -> Result<T, Error> {
    if let Some(&(_, v)) = choices.iter().find(|(w, _)| *w == value) {
        return Ok(v);
    }
    let words: Vec<String> =
        choices.iter().map(|(w, _)| if quoted { format!("'{w}'") } else { w.to_string() }).collect();
    let list = match words.split_last() {
        Some((last, rest)) if !rest.is_empty() => format!("{} or {last}", rest.join(", ")),
        _ => words.join(""),
    };
    Err(Error::Scenario(format!("{key} = '{value}' must be {list}")))
}

impl Control {
    pub fn parse_kind(&self) -> Result<ControlKind, Error> {
        use ControlKind::*;
        let choices = [
            ("none", None),
            ("centralized", Centralized),
            ("decentralized", Decentralized),
            ("adaptive", Adaptive),
            ("distributed", Distributed),
        ];
        choose("control.kind", &self.kind, &choices, false)
    }

    /// The distributed communication scenario (`control.scenario`, Fig. 7's A, B, C).
    pub fn parse_architecture(&self) -> Result<controllers::areas::Scenario, Error> {
        use controllers::areas::Scenario::*;
        choose("control.scenario", &self.scenario, &[("A", A), ("B", B), ("C", C)], false)
    }

    pub fn parse_dipfl_law(&self) -> Result<controllers::agent::DipflLaw, Error> {
        use controllers::agent::DipflLaw::*;
        choose(
            "control.dipfl_law",
            &self.dipfl_law,
            &[("eq28", Eq28), ("feedback-linearized", FeedbackLinearized)],
            true,
        )
    }

    pub fn parse_b_actuators(&self) -> Result<BActuators, Error> {
        choose(
            "control.b_actuators",
            &self.b_actuators,
            &[("all", BActuators::All), ("heads", BActuators::Heads)],
            true,
        )
    }

    pub fn parse_c_head_pa(&self) -> Result<HeadPa, Error> {
        choose(
            "control.c_head_pa",
            &self.c_head_pa,
            &[("local", HeadPa::Local), ("communicated", HeadPa::Communicated)],
            true,
        )
    }

    /// `control.kind` of a validated scenario ([`Scenario::validate`]
    /// refuses any other word; an unvalidated one reads as none).
    pub fn kind(&self) -> ControlKind {
        self.parse_kind().unwrap_or(ControlKind::None)
    }

    /// `control.scenario` of a validated scenario (else A).
    pub fn architecture(&self) -> controllers::areas::Scenario {
        self.parse_architecture().unwrap_or(controllers::areas::Scenario::A)
    }

    /// `control.dipfl_law` of a validated scenario (else eq. 28).
    pub fn dipfl_law(&self) -> controllers::agent::DipflLaw {
        self.parse_dipfl_law().unwrap_or_default()
    }

    /// `control.b_actuators` of a validated scenario (else all).
    pub fn b_actuators(&self) -> BActuators {
        self.parse_b_actuators().unwrap_or(BActuators::All)
    }

    /// `control.c_head_pa` of a validated scenario (else local).
    pub fn c_head_pa(&self) -> HeadPa {
        self.parse_c_head_pa().unwrap_or(HeadPa::Local)
    }

    /// The choices of a validated scenario, for `controllers::assign`
    /// (each generator's law, the architecture's links).
    pub fn assignment(&self) -> controllers::assign::Architecture {
        controllers::assign::Architecture {
            kind: self.kind(),
            scenario: self.architecture(),
            b_actuators: self.b_actuators(),
            c_head_pa: self.c_head_pa(),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The readings at their defaults leave the digest as it was before
    /// they existed (the default scenario's digest then: a5b6840a68efba48);
    /// a reading that is used changes it.
    #[test]
    fn readings_at_their_defaults_keep_the_digest() {
        let s = Scenario::default();
        assert_eq!(s.digest(), "a5b6840a68efba48");
        for (k, v) in [("dipfl_law", "feedback-linearized"), ("b_actuators", "heads"), ("c_head_pa", "communicated")] {
            let mut t = s.clone();
            match k {
                "dipfl_law" => t.control.dipfl_law = v.into(),
                "b_actuators" => t.control.b_actuators = v.into(),
                _ => t.control.c_head_pa = v.into(),
            }
            assert_ne!(t.digest(), s.digest(), "{k}");
        }
    }

    #[test]
    fn scenario_toml_reads_back_identically() {
        let mut s = Scenario::default();
        s.outage.push(Outage { links: vec!["G3".into()], from_s: 1.0, to_s: 2.0 });
        s.dos.push(DosWindow { links: vec!["all".into()], from_s: 1.5, to_s: 2.5, extra_delay_ms: 5.0, loss: 0.1 });
        s.fault.x_pu = 1e-4;
        let text = s.to_toml().unwrap();
        let back = Scenario::from_toml(&text, "resolved.toml").unwrap();
        assert_eq!(back, s, "{text}");
        assert_eq!(back.digest(), s.digest());
    }
}
