//! `cosim participant`: one process of a multi-process run (started by
//! `cosim run`, or by hand in its own terminal; docs/protocol.md).

use crate::error::CliError;
use crate::loading::{case_of, load_scenario};
use crate::run_args::{Transport, TuningArgs};
use clap::{Args, ValueEnum};
use cosim::lockstep::{run_controller, run_emulator, run_plant};
use cosim::multi::Ctx;
use cosim::runner::Setup;
use iceoryx2::prelude::ipc::Service as Ipc;
use shared_types::services::{self, Ports};
use std::path::PathBuf;
use std::time::Duration;

#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum Role {
    Plant,
    Emulator,
    Controller,
    /// Benchmark floor: the ping side of a bare ping-pong (prints round trips).
    Ping,
    /// Benchmark floor: the pong side.
    Pong,
}

/// Where a participant's peers are: shared by `cosim participant` and
/// what `cosim run` passes on.
#[derive(Args, Debug, Clone, Default)]
pub struct NetArgs {
    /// How to reach the other participants: ipc (this host, shared memory)
    /// or zenoh (any host, through the run's router at --connect).
    #[arg(long, value_enum, default_value_t = Transport::Ipc)]
    pub transport: Transport,
    /// The run's zenoh router, tcp/HOST:PORT (printed by `cosim run
    /// --remote`); repeatable.
    #[arg(long, value_name = "ENDPOINT")]
    pub connect: Vec<String>,
    /// With --transport ipc: the controllers of these areas run on other
    /// hosts; the links to them go over zenoh (set by `cosim run --remote`).
    #[arg(long, value_delimiter = ',', value_name = "AREAS")]
    pub remote_areas: Vec<usize>,
    /// With --transport zenoh: be a zenoh peer listening here, and reach
    /// the peers at --connect directly, without a router (the mesh `cosim
    /// run --transport zenoh` builds on loopback); repeatable.
    #[arg(long, value_name = "ENDPOINT")]
    pub listen: Vec<String>,
    /// The iceoryx2 domain of this participant's shared memory (default:
    /// the run id), e.g. another host's own when two share one machine.
    #[arg(long, value_name = "NAME")]
    pub ipc_domain: Option<String>,
}

impl NetArgs {
    /// The plan, checked: endpoints well formed, areas given once.
    pub fn plan(&self) -> Result<cosim::transport::NetPlan, CliError> {
        use cosim::transport::Placement;
        #[cfg(feature = "zenoh")]
        for ep in &self.connect {
            cosim::zlink::check_endpoint(ep).map_err(|e| CliError::Run(format!("--connect {e}")))?;
        }
        #[cfg(feature = "zenoh")]
        for ep in &self.listen {
            cosim::zlink::check_endpoint(ep).map_err(|e| CliError::Run(format!("--listen {e}")))?;
        }
        if !self.listen.is_empty() && self.transport != Transport::Zenoh {
            return Err(CliError::Run("--listen makes a zenoh peer: it goes with --transport zenoh".into()));
        }
        let placement = match (self.transport, self.remote_areas.is_empty()) {
            (Transport::Ipc, true) => Placement::Local,
            (Transport::Ipc, false) => Placement::Remote(self.remote_areas.clone()),
            (Transport::Zenoh, true) => Placement::Zenoh,
            (Transport::Zenoh, false) => {
                return Err(CliError::Run(
                    "--remote-areas goes with --transport ipc (with zenoh every link is remote)".into(),
                ));
            }
        };
        if placement.uses_zenoh() && self.connect.is_empty() && self.listen.is_empty() {
            return Err(CliError::Run(
                "a participant over zenoh needs --connect tcp/HOST:PORT (the run's router)".into(),
            ));
        }
        if let Some(d) = &self.ipc_domain
            && (d.is_empty() || d.len() > 32 || !d.chars().all(|c| c.is_ascii_alphanumeric()))
        {
            return Err(CliError::Run(format!("--ipc-domain '{d}': use 1 to 32 letters and digits")));
        }
        Ok(cosim::transport::NetPlan {
            placement,
            connect: self.connect.clone(),
            listen: self.listen.clone(),
            ipc_domain: self.ipc_domain.clone(),
        })
    }
}

#[derive(Args, Debug)]
pub struct ParticipantArgs {
    /// Which participant this process is: plant, emulator, controller
    /// (with --area), or ping / pong (the latency benchmark's pair).
    #[arg(long, value_enum)]
    pub role: Role,
    /// Area number (1-based), for a controller.
    #[arg(long)]
    pub area: Option<usize>,
    /// Run id: isolates this run's shared-memory resources from others.
    #[arg(long)]
    pub run: String,
    /// Scenario file (the built-in default without one).
    #[arg(long)]
    pub scenario: Option<PathBuf>,
    /// Directory for this participant's part of the results.
    #[arg(long)]
    pub out: PathBuf,
    /// Plant only: pace ticks to the wall clock at this speed factor.
    #[arg(long)]
    pub realtime: Option<f64>,
    /// Ping-pong rounds (benchmark roles).
    #[arg(long, default_value_t = 20000)]
    pub rounds: u64,
    /// Give up when a peer is silent this long, ms (once the run has started).
    #[arg(long, default_value_t = 2000)]
    pub timeout_ms: u64,
    /// The join window, s: how long to wait for the peers to connect and
    /// for the first frame.
    #[arg(long, default_value_t = cosim::multi::JOIN_TIMEOUT_S)]
    pub join_timeout_s: f64,
    #[command(flatten)]
    pub tuning: TuningArgs,
    #[command(flatten)]
    pub net: NetArgs,
    /// Stop (writing the results so far) when this process, the
    /// orchestrator that started this one, dies (set by `cosim run`).
    #[arg(long)]
    pub orchestrator_pid: Option<u32>,
}

pub fn run(args: ParticipantArgs) -> Result<(), CliError> {
    // SIGINT/SIGTERM (handled in main): stop at the next wait, keeping the results so far.
    if let Some(pid) = args.orchestrator_pid {
        cosim::multi::watch_orchestrator(pid);
    }
    if !(1..=cosim::limits::MAX_TIMEOUT_MS).contains(&args.timeout_ms) {
        return Err(CliError::Run(format!(
            "--timeout-ms {}: use 1 to {} ms",
            args.timeout_ms,
            cosim::limits::MAX_TIMEOUT_MS
        )));
    }
    if matches!(args.role, Role::Ping | Role::Pong) {
        let ctx = Ctx {
            run_id: args.run.clone(),
            timeout: Duration::from_millis(args.timeout_ms),
            join: cosim::multi::join_window(args.join_timeout_s)?,
            out: args.out.clone(),
            realtime: None,
            wait: args.tuning.wait,
            net: args.net.plan()?,
        };
        let times =
            cosim::lockstep::ping_pong::<iceoryx2::prelude::ipc::Service>(&ctx, args.role == Role::Ping, args.rounds);
        clean_own_domain(&ctx, args.orchestrator_pid);
        let times = times?;
        if args.role == Role::Ping {
            let mut rec = cosim::latency::Recorder::default();
            for t in &times {
                rec.record("ping_pong_round_trip", "ns", t.as_nanos() as u64);
            }
            rec.write(&args.out.join("latency"))?;
            let mut ns: Vec<u128> = times.iter().map(|d| d.as_nanos()).collect();
            ns.sort_unstable();
            let q = |p: f64| ns[((ns.len() - 1) as f64 * p) as usize] as f64 / 1e3;
            println!("{} {} {} {}", q(0.5), q(0.99), ns.iter().sum::<u128>() as f64 / ns.len() as f64 / 1e3, ns.len());
        }
        return Ok(());
    }
    let s = load_scenario(args.scenario.as_ref())?;
    let case = case_of(&s)?;
    let setup = Setup::new(&s, &case)?;
    let n_areas = setup.areas.members.len();
    for &a in &args.net.remote_areas {
        if a == 0 || a > n_areas {
            return Err(CliError::Run(format!("--remote-areas {a}: the scenario has areas 1..{n_areas}")));
        }
        if args.role == Role::Controller && args.area == Some(a) {
            return Err(CliError::Run(format!(
                "--remote-areas {a}: area {a}'s own controller runs with --transport zenoh where it is remote"
            )));
        }
    }
    if !args.run.chars().all(|c| c.is_ascii_alphanumeric()) || args.run.is_empty() || args.run.len() > 32 {
        return Err(CliError::Run(format!("--run '{}': use 1 to 32 letters and digits", args.run)));
    }
    // Every wait has the same timeout: a participant that times out names
    // the hung one by following who waits for whom (cosim::lockstep).
    let ctx = Ctx {
        run_id: args.run.clone(),
        timeout: Duration::from_millis(args.timeout_ms),
        join: cosim::multi::join_window(args.join_timeout_s)?,
        out: args.out.clone(),
        realtime: args.realtime,
        wait: args.tuning.wait,
        net: args.net.plan()?,
    };
    if let Some(f) = args.realtime
        && !(f.is_finite() && f > 0.0)
    {
        return Err(CliError::Run(format!("--realtime {f}: the speed factor must be positive")));
    }
    std::fs::create_dir_all(&ctx.out).map_err(|e| CliError::Run(format!("--out {}: {e}", ctx.out.display())))?;
    // Held while this participant writes its part of the results: recovery
    // waits for every holder to let go.
    let writing = crate::output::hold_as_writer(&ctx.out)?;
    let rt = cosim::rt::RtOptions {
        priority: args.tuning.rt_priority,
        cpus: args.tuning.cpus.clone(),
        mlock: args.tuning.mlock,
    };
    let report = cosim::rt::apply(&rt);
    let tag = match args.role {
        Role::Controller => format!("controller{}", args.area.unwrap_or(0)),
        r => format!("{r:?}").to_lowercase(),
    };
    let _ = std::fs::write(ctx.out.join(format!("rtsetup_{tag}.txt")), report.join("\n") + "\n");
    let result = match args.role {
        Role::Plant => run_plant::<Ipc>(&setup, &ctx),
        Role::Emulator => run_emulator::<Ipc>(&setup, &ctx),
        Role::Controller => {
            let a = args.area.ok_or(CliError::Run("a controller needs --area N".into()))?;
            if a == 0 {
                return Err(CliError::Run("--area counts from 1".into()));
            }
            run_controller::<Ipc>(&setup, &ctx, a - 1)
        }
        Role::Ping | Role::Pong => unreachable!("handled above"),
    };
    clean_own_domain(&ctx, args.orchestrator_pid);
    drop(writing);
    // The orchestrator died: nobody else will publish the results.
    if let Some(pid) = args.orchestrator_pid
        && std::os::unix::process::parent_id() != pid
    {
        let me = match args.role {
            Role::Plant => "plant-sim".to_string(),
            Role::Emulator => "comm-emulator".to_string(),
            _ => format!("controller --area {}", args.area.unwrap_or(0)),
        };
        crate::orchestrate::publish_orphaned(&ctx.out, &me);
    }
    result.map_err(|f| {
        // Why this participant stopped, as data, for the orchestrator.
        f.write_to(&ctx.out, &tag);
        CliError::from(f)
    })
}

/// A participant over zenoh started by hand (on a host of its own, or in
/// a domain of its own) has nobody to clean up after it: the last one out
/// of its iceoryx2 domain removes the domain's files. One that `cosim run`
/// started leaves that to the run.
fn clean_own_domain(ctx: &Ctx, orchestrator_pid: Option<u32>) {
    use iceoryx2::prelude::ipc::Service as Ipc;
    if orchestrator_pid.is_none() && ctx.net.placement == cosim::transport::Placement::Zenoh {
        let domain = ctx.ipc_domain();
        cosim::multi::clean_dead_nodes::<Ipc>(domain);
        if cosim::multi::live_nodes::<Ipc>(domain).is_empty() {
            cosim::multi::remove_run_files(domain);
        }
    }
}

#[derive(Args, Debug)]
#[command(after_help = "Examples:\n  cosim external-info --area 2 my.toml > info.json")]
pub struct ExternalInfoArgs {
    /// Area number (1-based).
    #[arg(long)]
    pub area: usize,
    /// Scenario file (the built-in default without one).
    pub scenario: Option<PathBuf>,
}

fn service_info(name: &str, p: Ports, role: &str, needed: bool) -> serde_json::Value {
    serde_json::json!({
        "name": name, "role": role, "needed": needed,
        "max_publishers": p.publishers, "max_subscribers": p.subscribers, "max_nodes": p.nodes,
    })
}

/// `cosim external-info`: what an external controller of an area must do,
/// as JSON: its generators, their laws and gains, the run's digest and
/// length, and whether it hosts the central controller.
pub fn external_info(args: ExternalInfoArgs) -> Result<(), CliError> {
    let s = load_scenario(args.scenario.as_ref())?;
    let case = case_of(&s)?;
    let setup = Setup::new(&s, &case)?;
    let n = setup.areas.members.len();
    if args.area == 0 || args.area > n {
        return Err(CliError::Run(format!("--area {}: the scenario has areas 1..{n}", args.area)));
    }
    let a = args.area - 1;
    let hosts_centre = setup.has_central() && a == setup.centre_area();
    let plant = plant_sim::Plant::new(&setup.case, setup.plant_config.clone(), vec![])?;
    let (pm, capacity) = (plant.pm_pu(), plant.ess_capacity_pu().to_vec());
    if hosts_centre {
        // Taking this area over takes the central controller with it.
        eprintln!(
            "note: area {} hosts the {} controller's centre (hosts_centre): an external controller of this area runs the centre too (central_commands)",
            args.area, s.control.kind
        );
    }
    let law_name = |l: cosim::runner::Law| format!("{l:?}");
    let gens: Vec<serde_json::Value> = setup.areas.members[a]
        .iter()
        .map(|&g| {
            serde_json::json!({
                "index": g, "name": setup.names[g], "alpha_pu": setup.alpha[g], "pm_pu": pm[g],
                // The storage's power limit: the plant applies a command
                // beyond it at the limit (and counts it, summary.json storage).
                "ess_capacity_pu": capacity[g],
                "law": law_name(setup.laws_of()[g]),
                "area_members": setup.areas.members[setup.areas.area_of[g]],
                "head": setup.areas.heads[setup.areas.area_of[g]],
            })
        })
        .collect();
    // Every link that delivers to or leaves this area, with its route.
    let routes = setup.routes_of();
    let links: Vec<serde_json::Value> = routes
        .iter()
        .enumerate()
        .map(|(l, r)| {
            let (kind, from, to) = match *r {
                cosim::runner::Route::SensorToCentre(g) => ("sensor_to_centre", Some(g), None),
                cosim::runner::Route::CentreToEss(g) => ("centre_to_ess", None, Some(g)),
                cosim::runner::Route::StatusToCentre => ("status_to_centre", None, None),
                cosim::runner::Route::SensorToAgent { from, to } => ("sensor_to_agent", Some(from), Some(to)),
                cosim::runner::Route::HeadToMember { member } => ("head_to_member", None, Some(member)),
                cosim::runner::Route::HeadToHead { from, to } => ("head_to_head", Some(from), Some(to)),
                cosim::runner::Route::StatusToAgent { to } => ("status_to_agent", None, Some(to)),
            };
            serde_json::json!({"index": l, "name": setup.link_names[l], "route": kind, "from": from, "to": to})
        })
        .collect();
    let info = serde_json::json!({
        "area": args.area,
        "protocol": shared_types::PROTOCOL_VERSION,
        "services": {
            "prefix": "cosim_<run>_",
            "subscriber_buffer": shared_types::services::SUBSCRIBER_BUFFER,
            "max_records": shared_types::MAX_RECORDS,
            "deliveries": service_info(&services::emu_to_ctrl("<run>", args.area), Ports::ONE_TO_ONE, "subscribe", true),
            "measurements": service_info(&services::plant_to_all("<run>"), Ports::plant_to_all(n), "subscribe", true),
            "inputs": service_info(&services::ctrl_to_plant("<run>"), Ports::ctrls_to_one(n), "publish", true),
            "links": service_info(&services::ctrl_to_emu("<run>"), Ports::ctrls_to_one(n), "publish", hosts_centre || setup.area_sends_references(a)),
        },
        "sender": shared_types::SENDER_CONTROLLER_BASE as usize + a,
        "digest": setup.digest64,
        "ticks": setup.n_ticks + 1,
        "tick_s": setup.tick_s,
        "activate_tick": setup.activate_tick,
        "control": s.control.kind,
        "hosts_centre": hosts_centre,
        "hosts_centre_means": "this area's controller also runs the central controller (centralized or adaptive PFL): it receives the sensors' measurements (phase 2) and sends the centre's commands (phase 3)",
        "sends_references": setup.area_sends_references(a),
        "generators": gens,
        "alpha_pu_all": setup.alpha,
        "gamma_per_s": s.control.gamma_per_s,
        "t_max_star_s": setup.t_max_star_s,
        "safety_margin_s": s.control.safety_margin_s,
        "distributed_scenario": s.control.scenario,
        "readings": {
            "dipfl_law": s.control.dipfl_law,
            "b_actuators": s.control.b_actuators,
            "c_head_pa": s.control.c_head_pa,
        },
        "links": links,
    });
    println!("{}", serde_json::to_string_pretty(&info)?);
    Ok(())
}

#[derive(Args, Debug)]
#[command(after_help = "Protocol (little-endian): on start it writes u32 m, then m f64 (each\n\
generator's Pm, pu). Then per request it reads u32 status version (how many of the\n\
scenario's events have happened) and 4 m f64 (delta rad, omega pu, e'q pu, e'd pu of\n\
every generator) and writes m f64 (each generator's electrical power Pe, pu). It\n\
exits 0 at end of input.\n\nExamples:\n  cosim network-model my.toml")]
pub struct NetworkModelArgs {
    /// Scenario file (the built-in default without one).
    pub scenario: Option<PathBuf>,
}

/// `cosim network-model`: the central controller's own copy of the plant
/// (the same `Plant` the Rust central law uses, so an external centre
/// computes the same bits), answering Pe for given machine states.
pub fn network_model(args: NetworkModelArgs) -> Result<(), CliError> {
    use std::io::{Read, Write};
    let s = load_scenario(args.scenario.as_ref())?;
    let case = case_of(&s)?;
    let setup = Setup::new(&s, &case)?;
    let mut model = plant_sim::Plant::new(&setup.case, setup.plant_config.clone(), vec![])?;
    let m = setup.n_generators();
    let stdin = std::io::stdin();
    let stdout = std::io::stdout();
    let mut input = std::io::BufReader::new(stdin.lock());
    let mut output = std::io::BufWriter::new(stdout.lock());
    let io = |e: std::io::Error| CliError::Usage(format!("network-model: {e}"));
    let mut hello = Vec::with_capacity(4 + 8 * m);
    hello.extend_from_slice(&(m as u32).to_le_bytes());
    for p in model.pm_pu() {
        hello.extend_from_slice(&p.to_le_bytes());
    }
    output.write_all(&hello).and_then(|_| output.flush()).map_err(io)?;
    let mut version = 0usize;
    let mut x = vec![0.0; plant_sim::STATE_SLOTS * m];
    let mut pe = vec![0.0; m];
    let mut request = vec![0u8; 4 + 32 * m];
    let mut reply = vec![0u8; 8 * m];
    for n in 0u64.. {
        // A clean end of input between requests ends the server.
        match input.read(&mut request[..1]) {
            Ok(0) => return Ok(()),
            Ok(_) => input
                .read_exact(&mut request[1..])
                .map_err(|e| CliError::Run(format!("network-model: request {n} cut short: {e}")))?,
            Err(e) => return Err(io(e)),
        }
        let v = u32::from_le_bytes(request[..4].try_into().expect("4 bytes")) as usize;
        if v > setup.events.len() {
            return Err(CliError::Run(format!(
                "network-model: request {n}: status version {v} exceeds the scenario's {} events",
                setup.events.len()
            )));
        }
        if v != version {
            let events: Vec<_> = setup.events[..v].iter().map(|e| e.kind.clone()).collect();
            model.set_topology(&events).map_err(|e| CliError::Run(format!("network-model: request {n}: {e}")))?;
            version = v;
        }
        for g in 0..m {
            for j in 0..4 {
                let at = 4 + 32 * g + 8 * j;
                let value = f64::from_le_bytes(request[at..at + 8].try_into().expect("8 bytes"));
                if !value.is_finite() {
                    return Err(CliError::Run(format!(
                        "network-model: request {n}: state {j} of generator {g} is not finite"
                    )));
                }
                x[plant_sim::STATE_SLOTS * g + j] = value;
            }
        }
        model.electrical_power_pu(&x, &mut pe);
        for (g, p) in pe.iter().enumerate() {
            reply[8 * g..8 * g + 8].copy_from_slice(&p.to_le_bytes());
        }
        output.write_all(&reply).and_then(|_| output.flush()).map_err(io)?;
    }
    Ok(())
}
