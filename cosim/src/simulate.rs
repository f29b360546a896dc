//! `cosim simulate`: the plant alone through a fault, results to a directory.

use crate::cases::CaseArgs;
use crate::output::ResultsDir;
use crate::plot;
use clap::Args;
use cosim::scenario::Stability;
use plant_sim::events::{DEFAULT_FAULT_R_PU, DEFAULT_FAULT_X_PU, FaultSpec};
use plant_sim::{MachineModel, Measurements, Plant, PlantConfig};
use std::io::Write;
use std::path::PathBuf;
use std::time::{Duration, Instant};

#[derive(Args, Debug)]
#[command(allow_negative_numbers = true)]
#[command(
    after_help = "Examples:\n  cosim simulate --fault-case 2 --t-end 5\n  cosim simulate --scenario my.toml --set controls=ne39 --set fault.case=3\n  cosim simulate --raw case.raw --dyr case.dyr --fault-bus 16 --trip 16-17 --fault-at 0.2 --clear-at 0.3\n  cosim simulate --no-fault --t-end 60 --record-every 10 --precision 8\n  cosim simulate --no-fault --event 0.5:fault:17 --event 0.6:clear:17 --event 0.6:trip:17-18 --event 1.5:close:17-18"
)]
pub struct SimulateArgs {
    #[command(flatten)]
    pub input: CaseArgs,
    /// Take the plant from a scenario file: its case, model, controls,
    /// fault, t_end_s, tick_ms and substeps (its control and links are not
    /// used: simulate runs the plant alone). Instead of the options below.
    #[arg(long, conflicts_with_all = PLANT_OPTIONS)]
    pub scenario: Option<PathBuf>,
    /// Change a key of the scenario (the built-in default without
    /// --scenario), as `cosim run --set`: case, model, controls, t_end_s,
    /// tick_ms, substeps or fault.* (repeatable).
    #[arg(long = "set", value_name = "KEY=VALUE", conflicts_with_all = PLANT_OPTIONS)]
    pub set: Vec<String>,
    /// Machine model: classical, two-axis, or dyr (each machine as its DYR
    /// record says: GENROU and GENSAL with subtransient circuits and
    /// saturation). Default: dyr with --dyr (as the file says), else two-axis.
    #[arg(long, value_parser = parse_model)]
    pub model: Option<MachineModel>,
    /// Machine controls: none (constant Efd and Pm), ne39 (the NE-39 data
    /// set's IEEE DC1 exciters + TGOV1 governors), ne39-exciters,
    /// ne39-governors, dyr (the exciter, governor and stabilizer records of --dyr: IEEET1, IEEET2, IEEEX1, ESDC1A, ESDC2A, EXDC2, SEXS, SCRX, EXST1, ESST1A, ESST3A, ESST4B, ESAC1A, EXAC1, TGOV1, GAST, IEEEG1, HYGOV, IEESGO, GGOV1, IEEEST, ST2CUT, STAB2A, PSS2A, PSS2B, and the IEEEVC compensator). With controls, trajectory.csv gains efd_pu_G* and
    /// pm_pu_G* and the plots efd.png and pm.png. Default: dyr with --dyr
    /// (the file's records act), else none.
    #[arg(long, value_parser = ["none", "ne39", "ne39-exciters", "ne39-governors", "dyr"])]
    pub controls: Option<String>,
    /// Refuse a RAW or DYR record of a kind this plant does not model
    /// (naming its file and line), instead of one warning listing them with
    /// what stands in (constant Efd or Pm, no stabilizing signal).
    #[arg(long)]
    pub strict: bool,
    /// How a DC exciter's VRMAX = 0 and KE = 0 are read: psse (computed at
    /// the start, as PSS/E does; the default) or andes (KE = 0 a zero gain,
    /// VRMAX = 0 no upper limit, as ANDES 2.0.0 reads them).
    #[arg(long, value_parser = ["psse", "andes"])]
    pub dyr_zeros: Option<String>,
    /// The paper's Table II fault case (1..4): fault at 0.5 s, cleared at 0.6 s by a line trip.
    /// Used when no --fault-bus is given.
    #[arg(long, default_value_t = 1, conflicts_with = "fault_bus")]
    pub fault_case: usize,
    /// Three-phase fault at this bus (instead of a Table II case);
    /// `--fault BUS` says the same.
    #[arg(long, visible_alias = "fault")]
    pub fault_bus: Option<u32>,
    /// Branch tripped when the fault clears, FROM-TO or FROM-TO:CKT.
    #[arg(long, requires = "fault_bus", value_parser = parse_trip)]
    pub trip: Option<(u32, u32, Option<String>)>,
    /// Fault time, s (with --fault-bus; a Table II case has its own).
    #[arg(long, default_value_t = 0.5, requires = "fault_bus")]
    pub fault_at: f64,
    /// Clearing time, s (with --fault-bus; a Table II case has its own).
    #[arg(long, default_value_t = 0.6, requires = "fault_bus")]
    pub clear_at: f64,
    /// Fault resistance, pu.
    #[arg(long, default_value_t = DEFAULT_FAULT_R_PU)]
    pub fault_r_pu: f64,
    /// Fault reactance, pu.
    #[arg(long, default_value_t = DEFAULT_FAULT_X_PU)]
    pub fault_x_pu: f64,
    /// Run undisturbed (no fault).
    #[arg(long, conflicts_with_all = ["fault_bus", "trip"])]
    pub no_fault: bool,
    /// A study event, T:KIND:ARGS (repeatable, any number): T:fault:BUS[:R:X]
    /// (three-phase fault, R + jX pu, default 0 + j1e-4), T:clear:BUS,
    /// T:trip:FROM-TO[:CKT], T:close:FROM-TO[:CKT] (reclosing),
    /// T:trip-gen:Gi (the machine is disconnected, its states held),
    /// T:load:BUS:FACTOR (the load becomes FACTOR x its power-flow load),
    /// T:shunt:BUS:MVAR (positive: capacitive); T in s, on a tick. Added to
    /// the fault options' events (--no-fault for none of them).
    #[arg(long = "event", value_name = "T:KIND:ARGS", value_parser = plant_sim::events::parse_event)]
    pub events: Vec<(f64, plant_sim::EventKind)>,
    /// Simulated time, s.
    #[arg(long, default_value_t = 10.0)]
    pub t_end: f64,
    /// Step (one tick), ms.
    #[arg(long, default_value_t = 1.0)]
    pub dt_ms: f64,
    /// RK4 substeps per tick.
    #[arg(long, default_value_t = 1)]
    pub substeps: u32,
    /// Results directory (trajectory.csv, summary.json, omega.png).
    #[arg(long, default_value = "out/simulate")]
    pub out: PathBuf,
    /// Write into an --out directory that holds files this program did not
    /// write (they are left alone; only this program's own files are replaced).
    #[arg(long)]
    pub force: bool,
    /// Extra trajectory.csv columns: voltage (every bus's |V|, pu:
    /// `v_pu_B<bus>`) and/or frequency (every bus's frequency from the rate
    /// of change of its voltage angle, Hz: `f_hz_B<bus>`).
    #[arg(long, value_delimiter = ',', value_parser = ["voltage", "frequency"])]
    pub columns: Vec<String>,
    /// Every frequency column in pu or hz: machine speeds as `omega_pu_G1`
    /// or `f_hz_G1`, bus frequencies as `f_pu_B30` or `f_hz_B30` (default:
    /// speeds in pu, bus frequencies in Hz).
    #[arg(long, value_parser = ["pu", "hz"])]
    pub frequency_unit: Option<String>,
    /// Name the machines' columns by generator (G1..Gn, the default) or by
    /// bus number and machine id (`B30_1`).
    #[arg(long, value_parser = ["generator", "bus"])]
    pub column_names: Option<String>,
    /// Write every Nth tick to trajectory.csv (the last tick always).
    #[arg(long, default_value_t = 1, value_parser = clap::value_parser!(u64).range(1..=1_000_000))]
    pub record_every: u64,
    /// Significant digits of the values in trajectory.csv (default: the
    /// shortest text that reads back to the same number, exact).
    #[arg(long, value_parser = clap::value_parser!(u32).range(1..=17))]
    pub precision: Option<u32>,
}

/// The options a scenario's plant replaces.
const PLANT_OPTIONS: [&str; 16] = [
    "case",
    "raw",
    "dyr",
    "model",
    "controls",
    "fault_case",
    "fault_bus",
    "trip",
    "fault_at",
    "clear_at",
    "fault_r_pu",
    "fault_x_pu",
    "no_fault",
    "t_end",
    "dt_ms",
    "substeps",
];

/// The scenario keys simulate uses (the plant's); a `--set` of any other
/// would silently change nothing, so it is refused.
const PLANT_KEYS: [&str; 7] = ["case", "model", "controls", "t_end_s", "tick_ms", "substeps", "fault"];

/// With --scenario or --set: the plant options from the resolved scenario
/// (returned, for summary.json).
fn plant_from_scenario(args: &mut SimulateArgs) -> Result<Option<cosim::scenario::Scenario>, crate::error::CliError> {
    if args.scenario.is_none() && args.set.is_empty() {
        return Ok(None);
    }
    for kv in &args.set {
        let key = kv.split_once('=').map(|(k, _)| k.trim()).unwrap_or(kv);
        let top = key.split('.').next().unwrap_or(key);
        if !PLANT_KEYS.contains(&top) {
            return Err(crate::error::CliError::Usage(format!(
                "--set '{kv}': simulate runs the plant alone and uses only {}, and fault.* (use cosim run for {key})",
                PLANT_KEYS[..6].join(", ")
            )));
        }
    }
    let s = crate::loading::scenario_with_sets(args.scenario.as_ref(), &args.set)?;
    match s.case.strip_prefix("raw:") {
        Some(rest) => {
            let (raw, dyr) = rest.split_once(',').ok_or_else(|| {
                crate::error::CliError::Usage(format!("case = '{}': use raw:FILE.raw,FILE.dyr", s.case))
            })?;
            args.input.raw = Some(PathBuf::from(raw.trim()));
            args.input.dyr = Some(PathBuf::from(dyr.trim()));
        }
        None => args.input.case = s.case.clone(),
    }
    args.model = Some(parse_model(&s.model)?);
    args.controls = Some(s.controls.clone());
    args.t_end = s.t_end_s;
    args.dt_ms = s.tick_ms;
    args.substeps = s.substeps;
    let f = &s.fault;
    args.fault_r_pu = f.r_pu;
    args.fault_x_pu = f.x_pu;
    if f.case > 0 {
        args.fault_case = f.case as usize;
    } else if f.bus == 0 {
        args.no_fault = true;
    } else {
        args.fault_bus = Some(f.bus);
        args.trip = if f.trip.trim().is_empty() { None } else { Some(parse_trip(&f.trip)?) };
        args.fault_at = f.at_s;
        args.clear_at = f.clear_s;
    }
    Ok(Some(s))
}

fn parse_model(s: &str) -> Result<MachineModel, crate::error::CliError> {
    match s {
        "classical" => Ok(MachineModel::Classical),
        "two-axis" => Ok(MachineModel::TwoAxis),
        "dyr" => Ok(MachineModel::Dyr),
        _ => {
            Err(crate::error::CliError::Usage(format!("unknown machine model '{s}' (use classical, two-axis or dyr)")))
        }
    }
}

fn parse_trip(s: &str) -> Result<(u32, u32, Option<String>), crate::error::CliError> {
    let (buses, ckt) = match s.split_once(':') {
        Some((b, c)) => (b, Some(c.trim().to_string())),
        None => (s, None),
    };
    let (f, t) = buses
        .split_once('-')
        .ok_or_else(|| crate::error::CliError::Usage(format!("'{s}' is not FROM-TO or FROM-TO:CKT")))?;
    let bus = |x: &str| {
        x.trim()
            .parse::<u32>()
            .map_err(|_| crate::error::CliError::Usage(format!("'{x}' in '{s}' is not a bus number")))
    };
    Ok((bus(f)?, bus(t)?, ckt))
}

pub fn run(mut args: SimulateArgs) -> Result<(), crate::error::CliError> {
    let started = Instant::now();
    let scenario = plant_from_scenario(&mut args)?;
    // Defaults follow the file: with --dyr, the machines and controls its
    // records describe; the built-in cases keep the paper's plant.
    let from_dyr = args.input.dyr.is_some();
    let model = args.model.unwrap_or(if from_dyr { MachineModel::Dyr } else { MachineModel::TwoAxis });
    let controls_name = args.controls.clone().unwrap_or_else(|| if from_dyr { "dyr" } else { "none" }.to_string());
    let loaded = args.input.load_with(args.strict)?;
    for w in &loaded.warnings {
        eprintln!("warning: {w}");
    }
    let case = &loaded.case;
    let mut warnings = loaded.warnings.clone();
    if from_dyr {
        for n in crate::cases::unused_file_data(case, model, &controls_name) {
            eprintln!("warning: {n}");
            warnings.push(n);
        }
    }
    cosim::limits::check_run_size(
        args.t_end,
        args.dt_ms,
        args.substeps,
        0, // the trajectory is streamed to disk, not held in memory
        ("--t-end", "--dt-ms", "--substeps"),
    )?;
    let tick_s = args.dt_ms * 1e-3;
    let n_ticks = plant_sim::events::tick_of(args.t_end, tick_s, "--t-end")?;
    let fault = if args.no_fault {
        None
    } else if let Some(bus) = args.fault_bus {
        Some(FaultSpec {
            bus,
            trip: args.trip.clone(),
            fault_at_s: args.fault_at,
            clear_at_s: args.clear_at,
            r_pu: args.fault_r_pu,
            x_pu: args.fault_x_pu,
        })
    } else {
        let mut f = FaultSpec::table_ii(args.fault_case)?;
        f.r_pu = args.fault_r_pu;
        f.x_pu = args.fault_x_pu;
        Some(f)
    };
    if let Some(f) = &fault
        && (f.fault_at_s > args.t_end || f.clear_at_s > args.t_end)
    {
        return Err(crate::error::CliError::Usage(format!(
            "the fault (at {} s, cleared at {} s) is after the end of the run (--t-end {} s)",
            f.fault_at_s, f.clear_at_s, args.t_end
        )));
    }
    // The fault options' events, then --event's, in time order (one
    // tick's events in the order given), checked as one sequence.
    let mut given: Vec<(f64, plant_sim::EventKind)> = match &fault {
        Some(f) => f.events(case, tick_s)?.into_iter().map(|e| (e.tick as f64 * tick_s, e.kind)).collect(),
        None => vec![],
    };
    given.extend(args.events.iter().cloned());
    let events = plant_sim::events::schedule(case, &given, tick_s, args.t_end)?;
    let event_list: Vec<serde_json::Value> = events
        .iter()
        .map(|e| serde_json::json!({"t_s": e.tick as f64 * tick_s, "event": e.kind.to_string()}))
        .collect();
    let plant_events_start = events.first().map(|e| e.tick as f64 * tick_s);
    let preset = plant_sim::controls::Preset::parse(&controls_name).unwrap_or_default();
    if preset != plant_sim::controls::Preset::None && model == MachineModel::Classical {
        return Err(crate::error::CliError::Usage(format!(
            "--controls {}: needs --model two-axis or dyr (an exciter drives a field winding)",
            controls_name
        )));
    }
    let controls = preset.controls_checked(case)?;
    let dyr_zeros = match args.dyr_zeros.as_deref() {
        Some("andes") => plant_sim::controls::DcZeros::Andes,
        Some(_) => plant_sim::controls::DcZeros::Psse,
        None => scenario.as_ref().map(|sc| sc.dc_zeros()).transpose()?.unwrap_or_default(),
    };
    let config =
        PlantConfig { model, tick_s, substeps: args.substeps, controls, dc_zeros: dyr_zeros, ..Default::default() };
    let mut plant = Plant::new(case, config, events)?;
    let pf = plant.power_flow().clone();
    for (b, q, w) in &pf.at_q_limit {
        cosim::note!("note: bus {b} is held at its generators' reactive limit {w} = {q:.1} Mvar (solved as PQ)");
    }

    // trajectory.csv's columns: the scenario's [output], then the options.
    let mut output = scenario.as_ref().map(|sc| sc.output.clone()).unwrap_or_default();
    if !args.columns.is_empty() {
        output.columns = args.columns.clone();
    }
    if let Some(u) = &args.frequency_unit {
        output.frequency_unit = u.clone();
    }
    if let Some(n) = &args.column_names {
        output.column_names = n.clone();
    }
    let columns = output.columns()?;
    // Everything is valid: now results may be written.
    let dir = ResultsDir::create(&args.out, args.force)?;
    let m_gen = plant.n_generators();
    let names: Vec<&str> = case.generator.iter().map(|g| g.name.as_str()).collect();
    let mut csv = dir.file("trajectory.csv")?;
    let want_c = plant.has_controls();
    let bus_ids: Vec<u32> = case.bus.iter().map(|b| b.id).collect();
    let header = columns.header(&cosim::columns::MachineName::of_case(case), want_c, &bus_ids);
    let (want_v, want_f) = (columns.voltage, columns.frequency);
    writeln!(csv, "{header}")?;
    // Bus voltages and frequencies: the runners' one definition.
    let mut buses = cosim::columns::BusMeter::default();
    let plot_every = (n_ticks / 2000).max(1);
    let mut t_plot = Vec::new();
    let mut w_plot: Vec<Vec<f64>> = vec![Vec::new(); m_gen];
    let mut d_plot: Vec<Vec<f64>> = vec![Vec::new(); m_gen];
    let mut efd_plot: Vec<Vec<f64>> = vec![Vec::new(); m_gen];
    let mut pm_plot: Vec<Vec<f64>> = vec![Vec::new(); m_gen];
    let u = vec![0.0; m_gen];
    let mut meas = Measurements::default();
    let mut line = String::with_capacity(64 * 4 * m_gen);
    let sim_started = Instant::now();
    let mut last_progress = Instant::now();
    let mut printed_progress = false;
    // Progress only for a person watching, never into a log file.
    let on_terminal = std::io::IsTerminal::is_terminal(&std::io::stderr()) && !cosim::ui::quiet();
    // The verdict, judged per tick by the closed-loop runs' definition
    // (cosim::stability), from the first event.
    let criteria =
        scenario.as_ref().map(|sc| sc.stability.criteria()).unwrap_or_else(|| Stability::default().criteria());
    let h_s: Vec<f64> = case.generator.iter().map(|g| g.on_system_base(case.base_mva).h_s).collect();
    let t0_s = plant_events_start.unwrap_or(0.0);
    let mut verdict = cosim::stability::Tracker::new(m_gen, criteria, t0_s);
    let mut interrupted_at: Option<u64> = None;
    for k in 0..=n_ticks {
        if cosim::multi::stop_requested() {
            interrupted_at = Some(k);
            break;
        }
        plant.measure_into(&mut meas);
        verdict.observe(meas.t_s, &meas.omega_pu, &meas.delta_rad, &h_s, plant.generators_in_service());
        if want_v || want_f {
            buses.observe(&plant, case.frequency_hz, tick_s);
        }
        let stepping = k < n_ticks;
        if stepping {
            plant.step(&u)?;
        }
        // u at row k is the input applied over [t_k, t_k+1) (held at the last row).
        if k % args.record_every == 0 || k == n_ticks {
            use std::fmt::Write as _;
            line.clear();
            let _ = write!(line, "{:.6}", meas.t_s);
            let f0 = case.frequency_hz;
            let speeds = meas.omega_pu.iter().map(|w| columns.speed(*w, f0));
            let machine = meas.delta_rad.iter().copied().chain(speeds).chain(meas.pe_pu.iter().copied());
            for v in machine.chain(plant.u_applied_pu().iter().copied()) {
                match args.precision {
                    // Shortest representation that reads back to the same f64.
                    None => {
                        let _ = write!(line, ",{v}");
                    }
                    Some(p) => {
                        line.push(',');
                        cosim::results::write_significant(&mut line, v, p);
                    }
                }
            }
            let extra_c = want_c.then_some(&meas).into_iter().flat_map(|m| m.efd_pu.iter().chain(&m.pm_pu).copied());
            let extra_v = want_v.then_some(&buses.v_pu).into_iter().flat_map(|v| v.iter().copied());
            let extra_f =
                want_f.then_some(&buses.f_hz).into_iter().flat_map(|f| f.iter().map(|x| columns.bus_frequency(*x, f0)));
            for x in extra_c.chain(extra_v).chain(extra_f) {
                match args.precision {
                    None => {
                        let _ = write!(line, ",{x}");
                    }
                    Some(p) => {
                        line.push(',');
                        cosim::results::write_significant(&mut line, x, p);
                    }
                }
            }
            writeln!(csv, "{line}")?;
        }
        if k % plot_every == 0 {
            t_plot.push(meas.t_s);
            for g in 0..m_gen {
                w_plot[g].push(meas.omega_pu[g]);
                d_plot[g].push(meas.delta_rad[g]);
                efd_plot[g].push(meas.efd_pu[g]);
                pm_plot[g].push(meas.pm_pu[g]);
            }
        }
        if on_terminal && k % 256 == 0 && last_progress.elapsed() > Duration::from_millis(500) {
            eprint!(
                "\rsimulating: t = {:.3} s of {:.3} s ({:.0} %)",
                meas.t_s,
                args.t_end,
                100.0 * k as f64 / n_ticks as f64
            );
            last_progress = Instant::now();
            printed_progress = true;
        }
    }
    if printed_progress {
        eprintln!();
    }
    csv.flush()?;
    drop(csv);
    let sim_wall_s = sim_started.elapsed().as_secs_f64();
    let st = verdict.finish(true);
    let series: Vec<(String, Vec<f64>)> = names.iter().map(|n| n.to_string()).zip(w_plot).collect();
    let what = format!("{} ({}, {})", case.name, model.name(), crate::report::plant_controls(&controls_name));
    let title = format!("Rotor speeds, {what}");
    let mut opts = plot::PlotOptions::default();
    if let Some(f) = &fault {
        opts.markers = vec![(f.fault_at_s, "fault".into()), (f.clear_at_s, "cleared".into())];
    }
    // The --event list, labelled by kind.
    for (t, kind) in &args.events {
        let label = match kind {
            plant_sim::EventKind::TripGenerator { name } => format!("trip {name}"),
            k => k.to_string().split_whitespace().next().unwrap_or("event").to_string(),
        };
        opts.markers.push((*t, label));
    }
    if let Some(t) = st.lost_synchronism_at_s {
        opts.markers.push((t, "lost synchronism".into()));
    }
    plot::lines_png_with(&dir.path("omega.png"), &title, "t (s)", "omega (pu)", &t_plot, &series, &opts)?;
    // Rotor angles relative to the inertia-weighted centre (machines in
    // service at each row), as `cosim run` plots them.
    let rel: Vec<(String, Vec<f64>)> = {
        let n = t_plot.len();
        let coi: Vec<f64> = (0..n)
            .map(|k| {
                let h: f64 = h_s.iter().sum();
                (0..m_gen).map(|g| h_s[g] * d_plot[g][k]).sum::<f64>() / h
            })
            .collect();
        names
            .iter()
            .zip(&d_plot)
            .map(|(n, d)| (n.to_string(), d.iter().zip(&coi).map(|(a, c)| a - c).collect()))
            .collect()
    };
    let t_rel = format!("Rotor angles relative to the centre of inertia, {what}");
    plot::lines_png_with(&dir.path("delta_coi.png"), &t_rel, "t (s)", "delta - delta_COI (rad)", &t_plot, &rel, &opts)?;
    if want_c {
        let named =
            |v: Vec<Vec<f64>>| -> Vec<(String, Vec<f64>)> { names.iter().map(|n| n.to_string()).zip(v).collect() };
        let t = format!("Field voltage, {what}");
        // A classical machine (GENCLS) has no field winding: left out, not drawn at 0.
        let efd: Vec<(String, Vec<f64>)> = named(efd_plot)
            .into_iter()
            .enumerate()
            .filter(|(g, _)| plant.model_of(*g) != "classical")
            .map(|(_, s)| s)
            .collect();
        plot::lines_png_with(&dir.path("efd.png"), &t, "t (s)", "Efd (pu)", &t_plot, &efd, &opts)?;
        let t = format!("Mechanical power, {what}");
        plot::lines_png_with(
            &dir.path("pm.png"),
            &t,
            "t (s)",
            "Pm (pu, system base)",
            &t_plot,
            &named(pm_plot),
            &opts,
        )?;
    }

    let max_dev = {
        let m = plant.measurements();
        m.omega_pu.iter().map(|w| (w - 1.0).abs()).fold(0.0, f64::max)
    };
    let work = plant.work();
    let complete = interrupted_at.is_none();
    let names_owned: Vec<String> = names.iter().map(|n| n.to_string()).collect();
    let decided = complete || st.lost_synchronism_at_s.is_some();
    let mut summary = serde_json::json!({
        "provenance": cosim::provenance::provenance(None),
        "complete": complete,
        "interrupted_at_s": interrupted_at.map(|k| k as f64 * tick_s),
        "case": case.name,
        "case_source": loaded.source,
        "frequency_hz": case.frequency_hz,
        "model": model.name(),
        "controls": controls_name,
        "from_scenario": scenario.as_ref().map(|sc| serde_json::json!({
            "file": args.scenario.as_ref().map(|p| p.display().to_string()).unwrap_or_else(|| "the default scenario".into()),
            "set": args.set,
            "scenario_digest": sc.digest(),
        })),
        "settings": {
            "t_end_s": args.t_end,
            "dt_ms": args.dt_ms,
            "substeps": args.substeps,
            "integrator": "rk4",
            "record_every": args.record_every,
            "precision": args.precision.map(|p| format!("{p} significant digits")).unwrap_or_else(|| "exact (shortest round trip)".into()),
            "fault": fault.as_ref().map(|f| serde_json::json!({
                "bus": f.bus,
                "trip": f.trip.as_ref().map(|(a, b, c)| format!("{a}-{b}{}", c.as_ref().map(|c| format!(":{c}")).unwrap_or_default())),
                "fault_at_s": f.fault_at_s,
                "clear_at_s": f.clear_at_s,
                "r_pu": f.r_pu,
                "x_pu": f.x_pu,
            })),
            "fault_case": if args.fault_bus.is_none() && !args.no_fault { Some(args.fault_case) } else { None },
            "events": event_list,
            "loads": "constant impedance at the power-flow voltage",
        },
        "angle_reference": "rotor angles in the synchronous frame rotating at the nominal frequency; power-flow slack bus angle = 0 at t = 0",
        "generators": case.generator.iter().enumerate().map(|(g, gen_)| serde_json::json!({
            "name": gen_.name,
            "bus": gen_.bus,
            "machine_id": gen_.machine_id,
            "model": plant.model_of(g),
            "ess_capacity_pu": plant.ess_capacity_pu()[g],
        })).collect::<Vec<_>>(),
        "power_flow": {
            "iterations": pf.iterations, "mismatch_pu": pf.mismatch_pu,
            "at_reactive_limit": pf.at_q_limit.iter().map(|(b, q, w)| serde_json::json!({"bus": b, "q_mvar": q, "limit": w})).collect::<Vec<_>>(),
        },
        "warnings": warnings,
        "work": { "rhs_calls": work.rhs_calls, "network_reductions": work.network_reductions, "events_applied": work.events_applied },
        "final_max_speed_deviation_pu": max_dev,
        "wall_time_s": started.elapsed().as_secs_f64(),
        "simulation_wall_time_s": sim_wall_s,
    });
    crate::report::merge(&mut summary, st.summary_keys(&criteria, &names_owned, case.frequency_hz, decided));
    dir.write("summary.json", &(serde_json::to_string_pretty(&summary)? + "\n"))?;
    let out = dir.commit_as(interrupted_at.is_none())?;
    if let Some(k) = interrupted_at {
        return Err(crate::error::CliError::Usage(format!(
            "stopped at t = {:.3} s (tick {k}); results so far (marked incomplete) in {}",
            k as f64 * tick_s,
            out.display()
        )));
    }
    cosim::say!(
        "{} ({}), {}: {} steps of {} ms, power flow {} iterations (mismatch {:.1e} pu), {:.3} s wall ({:.0} simulated s per wall s)",
        case.name,
        loaded.source,
        model.name(),
        n_ticks,
        args.dt_ms,
        pf.iterations,
        pf.mismatch_pu,
        sim_wall_s,
        args.t_end / sim_wall_s.max(1e-12)
    );
    cosim::say!("{}; results in {}", cosim::stability::verdict_text(&summary), out.display());
    Ok(())
}
