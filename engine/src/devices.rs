//! The devices' side of the setup: the PMU stream of `[pmu]` resolved
//! against the case (which buses, which branch currents, the channels'
//! names and scales, the C37.118.2 configuration), checked before anything
//! runs. The plant's process serves it (lockstep/pmu.rs).

use crate::error::Error;
use crate::scenario::Scenario;
use comm_emulator::LinkSpec;
use edge::c37118::{self, FloatFreq, Format, PhasorKind};
use edge::pmu::FrameClock;
use edge::stream::Serve;
use plant_sim::Case;

/// The PMU -> device link's name (outages and DoS windows select it).
pub const PMU_LINK: &str = "pmu";
/// The Modbus device -> plant link's name.
pub const MODBUS_LINK: &str = "modbus";

/// One PMU: a bus, what it reports, and its per-unit bases.
#[derive(Debug, Clone, PartialEq)]
pub struct PmuSite {
    /// Index into `case.bus`.
    pub bus: usize,
    /// Volts (phase to neutral, RMS) per pu of voltage: base kV x 1000 / sqrt 3.
    pub v_base_v: f64,
    /// Amperes per pu of current: base MVA / (sqrt 3 x base kV).
    pub i_base_a: f64,
    /// Branch currents reported: (branch index, measured at the branch's from end).
    pub currents: Vec<(usize, bool)>,
    /// Generators at the bus (their speeds are the analogs).
    pub generators: Vec<usize>,
    /// The branches at the bus whose status the digital word carries (at
    /// most 16; bit j set when branch j is open).
    pub breakers: Vec<usize>,
}

/// One C37.118 stream: where, its configuration, and its PMUs (a range
/// of `PmuSetup::sites`).
#[derive(Debug, Clone)]
pub struct Stream {
    pub serve: Serve,
    pub config: c37118::Config,
    pub sites: std::ops::Range<usize>,
}

/// The stream(s) `[pmu]` asks for.
#[derive(Debug, Clone)]
pub struct PmuSetup {
    pub serve: Serve,
    pub clock: FrameClock,
    /// Every PMU (the one stream's configuration, or the streams' together).
    pub config: c37118::Config,
    /// One stream, or one per PMU (`[pmu] streams`).
    pub streams: Vec<Stream>,
    pub sites: Vec<PmuSite>,
    pub window_cycles: f64,
    pub wait_for_start: bool,
    pub link: LinkSpec,
    /// The header frame's text: what the stream is and how to read it.
    pub header: String,
    /// What CFG-3 adds: a P-class service for windows up to two cycles
    /// (M beyond), the window in us, and a group delay of 0 (the phasor is
    /// the sample at the frame's time; the frequency lags by W / 2, said
    /// in the header and docs/devices.md).
    pub cfg3: c37118::Cfg3Info,
}

/// A phasor's int16 scale (PHUNIT, 10^-5 units per bit) so that `full`
/// (in V or A) is the largest value.
fn scale_for(full: f64) -> u32 {
    ((full / 32767.0) / 1e-5).round().clamp(1.0, ((1u32 << 24) - 1) as f64) as u32
}

/// The branch `spec` names (`key` in messages) and whether `spec`'s FROM
/// is the branch's from end.
fn branch_of(case: &Case, spec: &str, key: &str) -> Result<(usize, bool), Error> {
    let (from, to, ckt) = crate::scenario::parse_branch(spec, key)?;
    let k = case.find_branch(from, to, ckt.as_deref()).map_err(|e| {
        Error::Scenario(match e {
            plant_sim::BranchLookupError::NoBranch { .. } => format!(
                "{key} = '{spec}': the case has no branch {from}-{to}{}",
                ckt.as_deref().map(|c| format!(" circuit {c}")).unwrap_or_default()
            ),
            plant_sim::BranchLookupError::Parallel { .. } => {
                format!(
                    "{key} = '{spec}': the case has parallel branches {from}-{to}: name the circuit, {from}-{to}:CKT"
                )
            }
        })
    })?;
    Ok((k, case.branch[k].from == from))
}

impl PmuSetup {
    /// `[pmu]` against the case and the tick, with `link` the PMU link's
    /// channel model (`[pmu.link]`); None when no stream is served.
    pub fn of(s: &Scenario, case: &Case, tick_s: f64, link: LinkSpec) -> Result<Option<PmuSetup>, Error> {
        let p = &s.pmu;
        if !p.is_on() {
            return Ok(None);
        }
        let bad = |m: String| Error::Scenario(format!("pmu.{m}"));
        let serve: Serve = p.serve.parse().map_err(|e| bad(format!("serve = {e}")))?;
        let clock = FrameClock::new(p.rate_fps, tick_s).map_err(|e| bad(format!("rate_fps: {e}")))?;
        let fnom = case.frequency_hz.round() as u32;
        if fnom != 50 && fnom != 60 {
            return Err(bad(format!(
                "the case's nominal frequency {} Hz: C37.118 streams are 50 or 60 Hz",
                case.frequency_hz
            )));
        }
        edge::pmu::Estimator::new(1, tick_s, case.frequency_hz, p.window_cycles)
            .map_err(|e| bad(format!("window_cycles: {e}")))?;
        let each = p.streams == "each";
        let idx = case.bus_index();
        let bus_ids: Vec<u32> = if p.buses.is_empty() {
            let mut v = Vec::new();
            for g in &case.generator {
                if !v.contains(&g.bus) {
                    v.push(g.bus);
                }
            }
            v
        } else {
            p.buses.clone()
        };
        for (i, b) in bus_ids.iter().enumerate() {
            if !idx.contains_key(b) {
                return Err(bad(format!("buses[{i}] = {b}: the case has no bus {b}")));
            }
            if bus_ids[..i].contains(b) {
                return Err(bad(format!("buses[{i}] = {b}: bus {b} is listed twice")));
            }
        }
        if bus_ids.len() + p.idcode as usize >= u16::MAX as usize {
            return Err(bad(format!(
                "idcode = {}: the PMUs' IDCODEs (the next {}) would pass 65535",
                p.idcode,
                bus_ids.len()
            )));
        }
        let mut sites: Vec<PmuSite> = bus_ids
            .iter()
            .map(|b| {
                let bus = idx[b];
                let kv = case.bus[bus].base_kv;
                PmuSite {
                    bus,
                    v_base_v: kv * 1e3 / 3f64.sqrt(),
                    i_base_a: case.base_mva * 1e6 / (3f64.sqrt() * kv * 1e3),
                    currents: vec![],
                    generators: case
                        .generator
                        .iter()
                        .enumerate()
                        .filter(|(_, g)| g.bus == *b)
                        .map(|(i, _)| i)
                        .collect(),
                    breakers: case
                        .branch
                        .iter()
                        .enumerate()
                        .filter(|(_, br)| br.from == *b || br.to == *b)
                        .map(|(k, _)| k)
                        .take(16)
                        .collect(),
                }
            })
            .collect();
        for (i, spec) in p.branches.iter().enumerate() {
            let (k, at_from) = branch_of(case, spec, &format!("pmu.branches[{i}]"))?;
            let br = &case.branch[k];
            let end = if at_from { br.from } else { br.to };
            let Some(site) = bus_ids.iter().position(|b| *b == end) else {
                return Err(bad(format!(
                    "branches[{i}] = '{spec}': its current is measured at bus {end}, which has no PMU (buses: {bus_ids:?})"
                )));
            };
            sites[site].currents.push((k, at_from));
        }
        let format = Format {
            polar: true,
            phasor_float: p.format == "float",
            analog_float: true,
            freq_float: p.format == "float",
        };
        let names = generator_names(case);
        let pmus = sites
            .iter()
            .enumerate()
            .map(|(i, site)| {
                let id = case.bus[site.bus].id;
                let mut phasors = vec![(format!("V_B{id}"), PhasorKind::Voltage, scale_for(1.5 * site.v_base_v))];
                for &(k, at_from) in &site.currents {
                    let br = &case.branch[k];
                    let (a, b) = if at_from { (br.from, br.to) } else { (br.to, br.from) };
                    phasors.push((format!("I_{a}-{b}"), PhasorKind::Current, scale_for(10.0 * site.i_base_a)));
                }
                let mut bits: [String; 16] = Default::default();
                for (j, &k) in site.breakers.iter().enumerate() {
                    let br = &case.branch[k];
                    bits[j] = format!("OPEN_{}-{}", br.from, br.to);
                }
                let valid = if site.breakers.len() >= 16 { u16::MAX } else { (1u16 << site.breakers.len()) - 1 };
                // Bit j set: branch j at the bus is open (out of service);
                // the normal state is every bit clear. (A normal-state mask
                // of 0 also keeps pyPMU reading CFG-2: it does not shift the
                // mask's first word when it decodes one.)
                c37118::Pmu {
                    station: format!("B{id}"),
                    idcode: p.idcode + i as u16 + u16::from(!each),
                    format,
                    phasors,
                    analogs: site.generators.iter().map(|&g| (format!("omega_pu_{}", names[g]), 1)).collect(),
                    digitals: vec![(bits, 0, valid)],
                    fnom_hz: fnom,
                    cfgcnt: 1,
                }
            })
            .collect();
        let config = c37118::Config {
            float_freq: if p.float_freq == "deviation" { FloatFreq::Deviation } else { FloatFreq::Actual },
            idcode: p.idcode,
            time_base: 1_000_000,
            pmus,
            data_rate: p.rate_fps as i16,
        };
        config.check().map_err(|e| bad(e.to_string()))?;
        let streams = if each {
            let shifted = |a: std::net::SocketAddr, i: usize| -> Result<std::net::SocketAddr, Error> {
                let port = a.port() as usize + i;
                if port > u16::MAX as usize {
                    return Err(bad(format!(
                        "serve = {serve}: one stream per PMU takes ports {} to {} (past 65535)",
                        a.port(),
                        a.port() as usize + sites.len() - 1
                    )));
                }
                Ok(std::net::SocketAddr::new(a.ip(), port as u16))
            };
            (0..sites.len())
                .map(|i| {
                    let at = match serve {
                        Serve::Tcp(a) => Serve::Tcp(shifted(a, i)?),
                        Serve::Udp(a) => Serve::Udp(shifted(a, i)?),
                    };
                    let pmu = config.pmus[i].clone();
                    let one = c37118::Config { idcode: pmu.idcode, pmus: vec![pmu], ..config.clone() };
                    Ok(Stream { serve: at, config: one, sites: i..i + 1 })
                })
                .collect::<Result<Vec<_>, Error>>()?
        } else {
            vec![Stream { serve, config: config.clone(), sites: 0..sites.len() }]
        };
        let mut link = link;
        link.message_bytes = streams.iter().map(|st| st.config.data_frame_size()).max().unwrap_or(0) as u32;
        let header = format!(
            "cosim plant '{}': case {}, {} PMUs at {} frames/s; phasors positive sequence in V and A (phase to neutral RMS), \
             polar; FREQ {}; analogs are generator speeds in pu; digital bit j set = branch j at the bus open; \
             SOC/FRACSEC = the run's epoch + simulation time",
            s.name,
            case.name,
            sites.len(),
            p.rate_fps,
            if p.format == "int16" {
                "int16 mHz off nominal".to_string()
            } else {
                format!("float32 ({})", p.float_freq)
            },
        );
        let cfg3 = c37118::Cfg3Info {
            service_class: if p.window_cycles <= 2.0 { b'P' } else { b'M' },
            window_us: (p.window_cycles / case.frequency_hz * 1e6).round() as i32,
            group_delay_us: 0,
        };
        Ok(Some(PmuSetup {
            serve,
            clock,
            config,
            streams,
            cfg3,
            sites,
            window_cycles: p.window_cycles,
            wait_for_start: p.wait_for_start,
            link,
            header,
        }))
    }
}

/// The generators' names as the run uses them (G1..Gn, case order).
fn generator_names(case: &Case) -> Vec<String> {
    case.generator.iter().map(|g| g.name.clone()).collect()
}
