//! The arguments of `cosim run`, shared by the command, the orchestrator
//! and the participants it starts (how they reach each other, how they
//! wait), and the scenario they resolve to.

use crate::error::CliError;
use crate::loading::scenario_with_sets;
use clap::{Args, ValueEnum};
use cosim::scenario::Scenario;
use std::path::PathBuf;

#[derive(Args, Debug)]
#[command(
    after_help = "Examples:\n  cosim run\n  cosim run my.toml --out out/mine\n  cosim run --in-process --set links.delay_ms=50 --set control.kind=decentralized\n  cosim run my.toml --realtime=2 --run-id demo\n  cosim run --print-default > my.toml"
)]
pub struct RunArgs {
    /// Scenario file (TOML); without one, the built-in default scenario
    /// (NE-39, fault case 1, adaptive PFL, fibre links).
    pub scenario: Option<PathBuf>,
    /// Run plant, emulator and controllers in this process (default: one
    /// process each, in lockstep over iceoryx2 shared memory).
    #[arg(long)]
    pub in_process: bool,
    /// Pace each tick to the wall clock (hardware-in-the-loop style), at
    /// real time or at the factor given as --realtime=FACTOR (2 = twice as
    /// fast). Inputs that miss their tick's deadline are applied late and
    /// counted.
    #[arg(long, num_args = 0..=1, require_equals = true, default_missing_value = "1.0", conflicts_with = "in_process")]
    pub realtime: Option<f64>,
    /// Serve the storage set-points over Modbus TCP at HOST:PORT (with
    /// --realtime, or --device-deadline-ms in lockstep): holding registers
    /// 2(i-1), 2(i-1)+1 are Gi's set-point, pu, float32 high word first;
    /// coil i-1 enables Gi's unit, whose set-point then replaces its law's;
    /// each write reaches the plant through the `modbus` link
    /// (`[modbus]`, docs/devices.md).
    #[arg(long, value_name = "HOST:PORT")]
    pub modbus: Option<String>,
    /// Lockstep runs with --modbus: after each PMU frame (each tick without
    /// --pmu) wait at most MS, wall clock, for the device's write; a miss
    /// is logged (`[modbus] deadline_ms`).
    #[arg(long, value_name = "MS")]
    pub device_deadline_ms: Option<f64>,
    /// With --modbus: an enabled unit whose device has not written for MS
    /// goes back to its own law (logged); default: it holds the last
    /// set-point (`[modbus] watchdog_ms`).
    #[arg(long, value_name = "MS")]
    pub modbus_watchdog_ms: Option<f64>,
    /// Serve the plant's buses as IEEE C37.118.2 PMUs in one stream:
    /// tcp:HOST:PORT (PDCs connect and command it) or udp:HOST:PORT
    /// (spontaneous frames to that device); the scenario's `[pmu] serve`
    /// (docs/devices.md).
    #[arg(long, value_name = "tcp:HOST:PORT|udp:HOST:PORT")]
    pub pmu: Option<String>,
    /// The PMUs' reporting rate, frames/s (10 to 240, at most one a tick;
    /// default 30); `[pmu] rate_fps`.
    #[arg(long, value_name = "FPS")]
    pub pmu_rate: Option<u32>,
    /// The buses with a PMU, by case bus number (default: every
    /// generator's bus); `[pmu] buses`.
    #[arg(long, value_name = "BUS,BUS,...", value_delimiter = ',')]
    pub pmu_buses: Vec<u32>,
    /// Override the scenario's t_end_s, s.
    #[arg(long)]
    pub t_end: Option<f64>,
    /// Override the scenario's seed (the channel emulator's random streams).
    #[arg(long)]
    pub seed: Option<u64>,
    /// Override any scenario key, KEY=VALUE with KEY as in the file
    /// (links.delay_ms=20, control.kind=decentralized; repeatable). The
    /// resolved scenario is kept in the results as scenario.toml.
    #[arg(long = "set", value_name = "KEY=VALUE")]
    pub set: Vec<String>,
    /// A study event, T:KIND:ARGS, added to the scenario's [[event]] list
    /// (repeatable; kinds as `cosim simulate --event`: fault, clear, trip, trip-gen,
    /// close, load, shunt). Kept in the resolved scenario.toml.
    #[arg(long = "event", value_name = "T:KIND:ARGS")]
    pub events: Vec<String>,
    /// Multi-process runs: do not start the controller of this area (1-based);
    /// wait for an external one instead (docs/protocol.md; repeatable).
    #[arg(long = "external-controller")]
    pub external_controllers: Vec<usize>,
    /// Start this command as the external controller of the
    /// --external-controller given at the same position, with {run},
    /// {area} and {scenario} (the resolved scenario file) replaced; it is
    /// supervised like the others (its death or hang stops the run, named).
    #[arg(long = "external-command")]
    pub external_commands: Vec<String>,
    /// Multi-process runs: how the participants reach each other: ipc
    /// (iceoryx2 shared memory, the default) or zenoh (every participant a
    /// local process talking over zenoh on loopback TCP, as a mesh of
    /// peers with no router; docs/network.md).
    #[arg(long, value_enum, default_value_t = Transport::Ipc, conflicts_with = "in_process")]
    pub transport: Transport,
    /// Leave area AREA's controller to a participant on another host that
    /// joins over zenoh at ENDPOINT (tcp/HOST:PORT, where this command's
    /// router listens); the rest stays on shared memory (repeatable).
    #[arg(long = "remote", value_name = "AREA=ENDPOINT", value_parser = parse_remote, conflicts_with = "in_process")]
    pub remote: Vec<(usize, String)>,
    /// Multi-process runs: the run id (letters and digits), for `cosim inject`.
    #[arg(long)]
    pub run_id: Option<String>,
    /// Multi-process runs: give up when a participant is silent this long, ms
    /// (once the run has started; joining has its own window).
    #[arg(long, default_value_t = 2000)]
    pub timeout_ms: u64,
    /// Multi-process runs: the join window, s: how long the run waits for
    /// every participant to connect (external controllers started before or
    /// after the run, by hand or by --external-command, remote ones over
    /// zenoh) before it names the one that never joined.
    #[arg(long, default_value_t = cosim::multi::JOIN_TIMEOUT_S)]
    pub join_timeout_s: f64,
    #[command(flatten)]
    pub tuning: TuningArgs,
    /// Write every Nth tick to trajectory.csv (the last tick always).
    #[arg(long, default_value_t = 1, value_parser = clap::value_parser!(u64).range(1..=1_000_000))]
    pub record_every: u64,
    /// Significant digits in trajectory.csv (default: exact shortest text).
    #[arg(long, value_parser = clap::value_parser!(u32).range(1..=17))]
    pub precision: Option<u32>,
    /// Extra trajectory.csv columns: voltage (every bus's |V|, pu:
    /// `v_pu_B<bus>`) and/or frequency (every bus's frequency from the rate
    /// of change of its voltage angle: `f_hz_B<bus>`); the scenario's
    /// `[output] columns`.
    #[arg(long, value_delimiter = ',', value_parser = ["voltage", "frequency"])]
    pub columns: Vec<String>,
    /// Every frequency column in pu or hz: machine speeds as `omega_pu_G1`
    /// or `f_hz_G1`, bus frequencies as `f_pu_B30` or `f_hz_B30` (default:
    /// speeds in pu, bus frequencies in Hz); `[output] frequency_unit`.
    #[arg(long, value_parser = ["pu", "hz"])]
    pub frequency_unit: Option<String>,
    /// Name the machines' columns by generator (G1..Gn, the default) or by
    /// bus number and machine id (`B30_1`); `[output] column_names`.
    #[arg(long, value_parser = ["generator", "bus"])]
    pub column_names: Option<String>,
    /// Print the built-in default scenario as TOML and exit.
    #[arg(long)]
    pub print_default: bool,
    /// Results directory.
    #[arg(long, default_value = "out/run")]
    pub out: PathBuf,
    /// Write into an --out directory that holds files this program did not
    /// write (they are left alone; only this program's own files are replaced).
    #[arg(long)]
    pub force: bool,
}

/// `AREA=tcp/HOST:PORT` for --remote.
fn parse_remote(s: &str) -> Result<(usize, String), CliError> {
    let (a, ep) = s
        .split_once('=')
        .ok_or_else(|| CliError::Usage(format!("'{s}': use AREA=tcp/HOST:PORT (e.g. 3=tcp/0.0.0.0:7447)")))?;
    let a = a.trim().parse::<usize>().map_err(|_| CliError::Usage(format!("'{s}': the area '{a}' is not a number")))?;
    #[cfg(feature = "zenoh")]
    {
        cosim::zlink::check_endpoint(ep)?;
        Ok((a, ep.to_string()))
    }
    #[cfg(not(feature = "zenoh"))]
    {
        let _ = (a, ep);
        Err(CliError::Usage(format!("'{s}': this cosim was built without zenoh (cargo build --features zenoh)")))
    }
}

/// The run's scenario: the file (or the built-in default) with the
/// command line's overrides applied, checked as a whole.
pub fn resolve_scenario(args: &RunArgs) -> Result<Scenario, CliError> {
    let mut sets = args.set.clone();
    if let Some(t) = args.t_end {
        sets.push(format!("t_end_s={t}"));
    }
    if let Some(seed) = args.seed {
        sets.push(format!("seed={seed}"));
    }
    let mut s = scenario_with_sets(args.scenario.as_ref(), &sets)?;
    for e in &args.events {
        s.events.push(cosim::scenario::StudyEvent::from_spec(e)?);
    }
    if !args.columns.is_empty() {
        s.output.columns = args.columns.clone();
    }
    if let Some(u) = &args.frequency_unit {
        s.output.frequency_unit = u.clone();
    }
    if let Some(n) = &args.column_names {
        s.output.column_names = n.clone();
    }
    if let Some(p) = &args.pmu {
        s.pmu.serve = p.clone();
    }
    if let Some(m) = &args.modbus {
        s.modbus.serve = m.clone();
    }
    if let Some(d) = args.device_deadline_ms {
        s.modbus.deadline_ms = d;
    }
    if let Some(w) = args.modbus_watchdog_ms {
        s.modbus.watchdog_ms = w;
    }
    if !s.modbus.is_on() && (args.device_deadline_ms.is_some() || args.modbus_watchdog_ms.is_some()) {
        return Err(CliError::Run(
            "--device-deadline-ms and --modbus-watchdog-ms are for a Modbus device: give --modbus HOST:PORT (or [modbus] serve)".into(),
        ));
    }
    if let Some(r) = args.pmu_rate {
        s.pmu.rate_fps = r;
    }
    if !args.pmu_buses.is_empty() {
        s.pmu.buses = args.pmu_buses.clone();
    }
    if !s.pmu.is_on() && (args.pmu_rate.is_some() || !args.pmu_buses.is_empty()) {
        return Err(CliError::Run("--pmu-rate and --pmu-buses set up a PMU stream: give --pmu tcp:HOST:PORT or udp:HOST:PORT (or [pmu] serve)".into()));
    }
    s.validate()?;
    Ok(s)
}

/// How participants wait and run: shared by `cosim run` (which passes them
/// on) and `cosim participant`.
#[derive(Args, Debug, Clone, Default)]
pub struct TuningArgs {
    /// How a participant waits for a frame: "block" (the default: no CPU
    /// spent waiting), "spin:US" (poll busily up to US microseconds, then
    /// block; for cores to spare) or "yield:US" (poll up to US microseconds
    /// handing the core to the run's other processes between polls, then
    /// block: much faster on few cores, which then stay busy).
    #[arg(long, default_value = "block", value_parser = cosim::multi::Wait::parse)]
    pub wait: cosim::multi::Wait,
    /// Run every participant under SCHED_FIFO at this priority (1-99), where
    /// the user has the rights (reported in summary.json either way).
    #[arg(long, value_parser = clap::value_parser!(i32).range(1..=99))]
    pub rt_priority: Option<i32>,
    /// Pin every participant to these CPUs (a list "0,1" or range "0-1").
    #[arg(long, value_parser = cosim::rt::parse_cpus)]
    pub cpus: Option<Vec<usize>>,
    /// Lock every participant's memory (mlockall), where the user has the rights.
    #[arg(long)]
    pub mlock: bool,
}

/// How a participant reaches its peers.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, ValueEnum)]
pub enum Transport {
    /// iceoryx2 shared memory: every participant on this host (the default).
    #[default]
    Ipc,
    /// zenoh over TCP: participants on any hosts, through the run's router.
    Zenoh,
}

impl TuningArgs {
    /// The same settings as command-line arguments, for a participant.
    pub fn to_args(&self) -> Vec<String> {
        let mut v = vec!["--wait".to_string(), self.wait.text()];
        if let Some(p) = self.rt_priority {
            v.extend(["--rt-priority".into(), p.to_string()]);
        }
        if let Some(c) = &self.cpus {
            v.extend(["--cpus".into(), c.iter().map(|x| x.to_string()).collect::<Vec<_>>().join(",")]);
        }
        if self.mlock {
            v.push("--mlock".into());
        }
        v
    }
}
