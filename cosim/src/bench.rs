//! `cosim bench latency`: a fixed latency benchmark. The default scenario
//! runs across processes (NE-39 two-axis, 5 s at 1 ms, adaptive PFL, six
//! processes); its HDR histograms are printed as percentiles side by side
//! with a bare iceoryx2 ping-pong between two processes measured in the
//! same run. Histograms go to `--out` (interval logs, percentile
//! distributions, and a PNG of the distributions).

use crate::output::ResultsDir;
use crate::plot;
use clap::{Args, Subcommand};
use cosim::latency::{percentiles_us, read_hlog};
use std::path::PathBuf;
use std::process::Command;

#[derive(Subcommand, Debug)]
pub enum BenchCommand {
    /// Controller and loop latency percentiles next to a bare IPC ping-pong.
    Latency(LatencyArgs),
    /// Lockstep speed: the default scenario in one process and across
    /// processes, next to a bare iceoryx2 ping-pong, in one run.
    Lockstep(LockstepArgs),
    /// A Python controller (cosim_sdk) against the Rust one: loop speed and
    /// compute-time percentiles of the same area in the same scenario.
    Python(PythonArgs),
    /// The channel emulator with every model on against its earlier models:
    /// ns per message on one link, us per tick with 21 and 10,000 links.
    Channel(crate::bench_channel::ChannelArgs),
}

#[derive(Args, Debug)]
#[command(
    after_help = "Examples:\n  cosim bench python --python venv/bin/python\n  cosim bench python --areas 2 --t-end 2"
)]
pub struct PythonArgs {
    /// The Python with cosim_sdk and iceoryx2 (pip install ./python).
    #[arg(long, default_value = "python3")]
    pub python: PathBuf,
    /// The controller script (run with --run, --info, --scenario).
    #[arg(long, default_value = "examples/python/pfl_controller.py")]
    pub script: PathBuf,
    /// Areas of the default scenario to run in Python, one at a time
    /// (area 1 hosts the central controller).
    #[arg(long, value_delimiter = ',', default_values_t = [1usize, 2])]
    pub areas: Vec<usize>,
    /// Simulated seconds per run (at the default 1 ms tick).
    #[arg(long, default_value_t = 5.0)]
    pub t_end: f64,
    /// Print one JSON object instead of the table.
    #[arg(long)]
    pub json: bool,
}

#[derive(Args, Debug)]
#[command(
    after_help = "Examples:\n  cosim bench lockstep\n  cosim bench lockstep --t-end 2 --repeat 1 --json\n  cosim bench lockstep --spin-us 50\n  cosim bench lockstep --helics --python venv/bin/python"
)]
pub struct LockstepArgs {
    /// Simulated seconds per run (at the default 1 ms tick).
    #[arg(long, default_value_t = 10.0)]
    pub t_end: f64,
    /// Runs of each kind; the best is reported.
    #[arg(long, default_value_t = 3)]
    pub repeat: u32,
    /// Ping-pong round trips for the floor.
    #[arg(long, default_value_t = 20000)]
    pub rounds: u64,
    /// Also measure a spin-then-block wait (--wait spin:US) on the smallest
    /// multi-process run (one control area: plant, emulator, one controller).
    #[arg(long)]
    pub spin_us: Option<u64>,
    /// Also run HELICS's 3-federate lockstep loop (plant, emulator,
    /// controller, each a process, over its ipc core) in this invocation,
    /// next to ours: needs a Python with the helics package (pip install
    /// helics), given by --python.
    #[arg(long)]
    pub helics: bool,
    /// The Python for --helics.
    #[arg(long, default_value = "python3", requires = "helics")]
    pub python: PathBuf,
    /// Print one JSON object instead of the table.
    #[arg(long)]
    pub json: bool,
}

#[derive(Args, Debug)]
#[command(after_help = "Examples:\n  cosim bench latency\n  cosim bench latency --rounds 5000 --out out/bench-latency")]
pub struct LatencyArgs {
    /// Ping-pong round trips for the floor.
    #[arg(long, default_value_t = 20000)]
    pub rounds: u64,
    /// Results directory: the benchmark run, the ping-pong floor's
    /// histogram, latency.png and summary.json.
    #[arg(long, default_value = "out/bench-latency")]
    pub out: PathBuf,
    /// Write into an --out directory that holds files this program did not
    /// write (they are left alone; only this program's own files are replaced).
    #[arg(long)]
    pub force: bool,
}

pub fn run(cmd: BenchCommand) -> Result<(), crate::error::CliError> {
    let args = match cmd {
        BenchCommand::Latency(a) => a,
        BenchCommand::Lockstep(a) => return lockstep(a),
        BenchCommand::Python(a) => return python(a),
        BenchCommand::Channel(a) => return crate::bench_channel::run(a),
    };
    if !(1..=cosim::limits::MAX_PING_PONG_ROUNDS).contains(&args.rounds) {
        return Err(crate::error::CliError::Bench(format!(
            "--rounds {}: use 1 to {} round trips",
            args.rounds,
            cosim::limits::MAX_PING_PONG_ROUNDS
        )));
    }
    let exe = std::env::current_exe()?;
    // Everything goes into a staging directory and is moved into --out at
    // the end, replacing only this program's own files there.
    let dir = ResultsDir::create(&args.out, args.force)?;
    let scenario = dir.path("scenario.toml");
    std::fs::write(&scenario, "name = \"bench-latency\"\nt_end_s = 5.0\n")?;
    let run_dir = dir.path("run");
    let st = Command::new(&exe).arg("run").arg(&scenario).arg("--out").arg(&run_dir).output()?;
    if !st.status.success() {
        return Err(crate::error::CliError::Bench(format!(
            "the benchmark run failed: {}",
            String::from_utf8_lossy(&st.stderr)
        )));
    }
    // The floor, in the same run.
    let run = format!("bl{}", std::process::id());
    let pp_dir = dir.path("pingpong");
    let rounds = args.rounds.to_string();
    // They stop when this command dies (kill -9 included).
    let me = std::process::id().to_string();
    let mut pong = Command::new(&exe)
        .args(["participant", "--role", "pong", "--run", &run, "--rounds", &rounds, "--orchestrator-pid", &me, "--out"])
        .arg(&pp_dir)
        .spawn()?;
    let ping = Command::new(&exe)
        .args(["participant", "--role", "ping", "--run", &run, "--rounds", &rounds, "--orchestrator-pid", &me, "--out"])
        .arg(&pp_dir)
        .output()?;
    let _ = pong.wait();
    let _ = cosim::multi::remove_run_files(&run);
    if !ping.status.success() {
        return Err(crate::error::CliError::Bench(format!(
            "ping-pong failed: {}",
            String::from_utf8_lossy(&ping.stderr)
        )));
    }
    let lat = run_dir.join("latency");
    println!("latency, default scenario across 6 processes, 5 s at 1 ms (us; wall clock unless marked simulated):");
    println!("  {:<32} {:>9} {:>9} {:>9} {:>9} {:>10} {:>8}", "series", "p50", "p90", "p99", "p99.9", "max", "count");
    let mut shown = Vec::new();
    for name in [
        "loop_latency",
        "controller_compute_area1",
        "controller_compute_area2",
        "age_at_use_area1",
        "emulator_residence",
    ] {
        let p = lat.join(format!("{name}.hlog"));
        let h = read_hlog(&p)?;
        let unit = if name.starts_with("age") || name.starts_with("emulator") { "us_sim" } else { "ns" };
        let q = percentiles_us(&h, unit);
        let label = if unit == "us_sim" { format!("{name} (simulated)") } else { name.to_string() };
        println!("  {label:<32} {:>9.1} {:>9.1} {:>9.1} {:>9.1} {:>10.1} {:>8}", q[0], q[1], q[2], q[3], q[4], h.len());
        if unit == "ns" {
            shown.push((name.to_string(), h));
        }
    }
    let pp = read_hlog(&pp_dir.join("latency").join("ping_pong_round_trip.hlog"))?;
    let q = percentiles_us(&pp, "ns");
    println!(
        "  {:<32} {:>9.1} {:>9.1} {:>9.1} {:>9.1} {:>10.1} {:>8}",
        "bare ping-pong round trip",
        q[0],
        q[1],
        q[2],
        q[3],
        q[4],
        pp.len()
    );
    shown.push(("ping_pong_round_trip".into(), pp));
    latency_png(&shown, &dir.path("latency.png"))?;
    let out = dir.commit()?;
    println!("histograms (.hlog interval logs, .hgrm percentile distributions) and latency.png in {}", out.display());
    Ok(())
}

/// Draw wall-clock latency distributions: value against "nines"
/// (log10 of 1/(1 - percentile)), as HdrHistogram's plots do.
pub fn latency_png(
    series: &[(String, hdrhistogram::Histogram<u64>)],
    path: &std::path::Path,
) -> Result<(), crate::error::CliError> {
    // Out to the nines of the largest count, so the maximum is on the plot.
    let top = series.iter().map(|(_, h)| (h.len().max(10) as f64).log10()).fold(3.0, f64::max);
    let n = (top / 0.05).ceil() as usize;
    let xs: Vec<f64> = (0..=n).map(|i| (i as f64 * 0.05).min(top)).collect();
    let lines: Vec<(String, Vec<f64>)> = series
        .iter()
        .map(|(n, h)| {
            let nines = (h.len().max(10) as f64).log10();
            let v = xs
                .iter()
                .map(|&x| {
                    if x >= nines {
                        h.max() as f64 / 1e3
                    } else {
                        h.value_at_quantile(1.0 - 10f64.powf(-x)) as f64 / 1e3
                    }
                })
                .collect();
            (n.clone(), v)
        })
        .collect();
    plot::lines_png_with(
        path,
        "Latency distribution (us, log scale)",
        "percentile as nines: log10(1 / (1 - p))   (1 = 90 %, 2 = 99 %, 3 = 99.9 %; the last point is the maximum)",
        "latency (us)",
        &xs,
        &lines,
        &plot::PlotOptions { log_y: true, ..Default::default() },
    )
}

/// The PNG every run writes: its wall-clock series from `latency/*.hlog`.
pub fn run_latency_png(latency_dir: &std::path::Path, path: &std::path::Path) -> Result<(), crate::error::CliError> {
    let mut shown = Vec::new();
    let mut files: Vec<_> = std::fs::read_dir(latency_dir)?.flatten().map(|e| e.path()).collect();
    files.sort();
    for f in files {
        let name = f.file_stem().map(|s| s.to_string_lossy().into_owned()).unwrap_or_default();
        if f.extension().is_some_and(|x| x == "hlog") && (name.starts_with("loop") || name.starts_with("controller")) {
            shown.push((name, read_hlog(&f)?));
        }
    }
    latency_png(&shown, path)
}

/// One multi-process run's figures, from its summary.json.
struct MpRun {
    loop_s: f64,
    wakeups_per_tick: f64,
    /// Per participant: (name, wake-ups per tick, its blocked waits per
    /// tick by phase as "PHASE n, ...").
    wakeups_by_participant: Vec<(String, f64, String)>,
    blocking_waits_per_tick: f64,
    loop_latency_us: [f64; 3],
}

fn multi_process_run(
    exe: &std::path::Path,
    scenario: &std::path::Path,
    out: &std::path::Path,
    extra: &[&str],
) -> Result<MpRun, crate::error::CliError> {
    let st = Command::new(exe).arg("run").arg(scenario).arg("--out").arg(out).arg("--force").args(extra).output()?;
    if !st.status.success() {
        return Err(crate::error::CliError::Bench(format!(
            "the benchmark run failed: {}",
            String::from_utf8_lossy(&st.stderr)
        )));
    }
    let text = std::fs::read_to_string(out.join("summary.json"))?;
    let v: serde_json::Value = serde_json::from_str(&text)?;
    let f = |x: &serde_json::Value| x.as_f64().unwrap_or(f64::NAN);
    let ll = &v["latency"]["loop_latency"];
    Ok(MpRun {
        loop_s: f(&v["runner"]["loop_wall_time_s"]),
        wakeups_per_tick: f(&v["runner"]["wakeups_per_tick"]),
        wakeups_by_participant: v["runner"]["wakeups_by_participant"]
            .as_object()
            .map(|m| {
                m.iter()
                    .map(|(k, x)| {
                        let by = x["blocking_waits_per_tick_by_phase"].as_object().map(|p| {
                            p.iter().map(|(ph, n)| format!("{ph} {:.2}", f(n))).collect::<Vec<_>>().join(", ")
                        });
                        (k.clone(), f(&x["wakeups_per_tick"]), by.unwrap_or_default())
                    })
                    .collect()
            })
            .unwrap_or_default(),
        blocking_waits_per_tick: f(&v["runner"]["blocking_waits_per_tick"]),
        loop_latency_us: [f(&ll["p50"]), f(&ll["p99"]), f(&ll["p99_9"])],
    })
}

/// `cosim bench lockstep`: the loop's own cost, side by side with the
/// transport's floor measured in the same run. Nothing passes or fails.
fn lockstep(args: LockstepArgs) -> Result<(), crate::error::CliError> {
    if !(args.t_end.is_finite() && args.t_end > 0.0 && args.t_end <= 600.0) {
        return Err(crate::error::CliError::Bench(format!("--t-end {}: use 0 to 600 s", args.t_end)));
    }
    if !(1..=20).contains(&args.repeat) {
        return Err(crate::error::CliError::Bench(format!("--repeat {}: use 1 to 20", args.repeat)));
    }
    if !(1..=cosim::limits::MAX_PING_PONG_ROUNDS).contains(&args.rounds) {
        return Err(crate::error::CliError::Bench(format!(
            "--rounds {}: use 1 to {}",
            args.rounds,
            cosim::limits::MAX_PING_PONG_ROUNDS
        )));
    }
    if let Some(us) = args.spin_us
        && !(1..=10_000).contains(&us)
    {
        return Err(crate::error::CliError::Bench(format!("--spin-us {us}: use 1 to 10000")));
    }
    if args.helics && !has_helics(&args.python) {
        return Err(crate::error::CliError::Bench(format!(
            "--helics: {} cannot import helics (pip install helics, then give that Python with --python)",
            args.python.display()
        )));
    }
    let exe = std::env::current_exe()?;
    // A scratch folder of this program's own, removed at the end.
    let tmp = std::env::temp_dir().join(format!("cosim-bench-lockstep-{}", std::process::id()));
    // Created here (never an existing folder), so removing it removes only what this run made.
    std::fs::create_dir(&tmp).map_err(|e| crate::error::CliError::Bench(format!("{}: {e}", tmp.display())))?;
    let result = lockstep_in(&args, &exe, &tmp);
    let _ = std::fs::remove_dir_all(&tmp);
    result
}

fn lockstep_in(
    args: &LockstepArgs,
    exe: &std::path::Path,
    tmp: &std::path::Path,
) -> Result<(), crate::error::CliError> {
    let sc = tmp.join("default.toml");
    std::fs::write(&sc, format!("name = \"bench\"\nt_end_s = {}\n", args.t_end))?;
    let s = cosim::scenario::Scenario::from_toml(&std::fs::read_to_string(&sc)?, "bench")?;
    let case = plant_sim::Case::ne39();
    let ticks = s.t_end_s / (s.tick_ms * 1e-3);
    let mut in_proc = f64::INFINITY;
    for _ in 0..args.repeat {
        let t = std::time::Instant::now();
        cosim::runner::run_in_process(&s, &case)?;
        in_proc = in_proc.min(t.elapsed().as_secs_f64());
    }
    let mut mp = Vec::new();
    for i in 0..args.repeat {
        mp.push(multi_process_run(exe, &sc, &tmp.join(format!("mp{i}")), &[])?);
    }
    let mp = best_of(mp).ok_or(crate::error::CliError::Bench("no multi-process run".into()))?;
    // The same with waits that hand the cores over instead of sleeping.
    let mut yielded = Vec::new();
    for i in 0..args.repeat {
        yielded.push(multi_process_run(exe, &sc, &tmp.join(format!("y{i}")), &["--wait", "yield:100"])?);
    }
    let yielded = best_of(yielded).ok_or(crate::error::CliError::Bench("no multi-process run".into()))?;
    // The smallest multi-process run (one area: plant, emulator, one
    // controller), the shape of the 3-party loops in docs/performance.md.
    let small = tmp.join("one-area.toml");
    std::fs::write(&small, format!("name = \"bench\"\nt_end_s = {}\n[control]\nareas = 1\n", args.t_end))?;
    let spin = match args.spin_us {
        Some(us) => {
            let w = format!("spin:{us}");
            let mut block = Vec::new();
            let mut spun = Vec::new();
            for i in 0..args.repeat {
                block.push(multi_process_run(exe, &small, &tmp.join(format!("b{i}")), &[])?);
                spun.push(multi_process_run(exe, &small, &tmp.join(format!("s{i}")), &["--wait", &w])?);
            }
            Some((
                us,
                best_of(block).ok_or(crate::error::CliError::Bench("no run".into()))?,
                best_of(spun).ok_or(crate::error::CliError::Bench("no run".into()))?,
            ))
        }
        None => None,
    };
    // HELICS's 3-federate loop in the same minute (both readings of its
    // shape), and ours with three processes (one area) beside it.
    let helics = if args.helics {
        // Both readings of "HELICS's loop", best of --repeat each.
        let (mut strict, mut piped): (Option<HelicsRun>, Option<HelicsRun>) = (None, None);
        let mut three = Vec::new();
        for i in 0..args.repeat {
            for (shape, kept) in [("strict", &mut strict), ("pipelined", &mut piped)] {
                let r = helics_loop(&args.python, tmp, ticks as u64, shape)?;
                if kept.as_ref().is_none_or(|b| r.steps_per_s > b.steps_per_s) {
                    *kept = Some(r);
                }
            }
            three.push(multi_process_run(exe, &small, &tmp.join(format!("h3-{i}")), &[])?);
        }
        let three = best_of(three).ok_or(crate::error::CliError::Bench("no run".into()))?;
        strict.zip(piped).map(|(s, p)| ([s, p], three))
    } else {
        None
    };
    // The floor: a bare ping-pong between two processes, same services and waits.
    let (rtt_p50_us, rtt_mean_us, pp_len) = ping_pong_floor(exe, &tmp.join("pingpong"), args.rounds, "block")?;
    let (yrtt_p50_us, yrtt_mean_us, _) = ping_pong_floor(exe, &tmp.join("pingpong-yield"), args.rounds, "yield:100")?;
    let ipc_per_step = (mp.loop_s - in_proc) / ticks * 1e6 / rtt_mean_us;
    // The same 6 processes over zenoh on loopback TCP, through a router,
    // next to a bare zenoh ping-pong through a router.
    let zenoh = if cfg!(feature = "zenoh") {
        let mut runs = Vec::new();
        for i in 0..args.repeat {
            runs.push(multi_process_run(exe, &sc, &tmp.join(format!("z{i}")), &["--transport", "zenoh"])?);
        }
        let run = best_of(runs).ok_or(crate::error::CliError::Bench("no zenoh run".into()))?;
        let mut three = Vec::new();
        for i in 0..args.repeat {
            three.push(multi_process_run(exe, &small, &tmp.join(format!("z3-{i}")), &["--transport", "zenoh"])?);
        }
        let three = best_of(three).ok_or(crate::error::CliError::Bench("no zenoh run".into()))?;
        let (p50, mean, _) = ping_pong_over(exe, &tmp.join("pingpong-zenoh"), args.rounds, "block", true)?;
        Some((run, three, p50, mean))
    } else {
        None
    };
    let j = serde_json::json!({
        "scenario": "default (NE-39 two-axis, adaptive PFL, 4 areas, fibre links), 6 processes",
        "ticks": ticks,
        "in_process_steps_per_s": ticks / in_proc,
        "multi_process_steps_per_s": ticks / mp.loop_s,
        "ping_pong_rtt_p50_us": rtt_p50_us,
        "ping_pong_rtt_mean_us": rtt_mean_us,
        "ipc_per_step_round_trips": ipc_per_step,
        "wakeups_per_tick": mp.wakeups_per_tick,
        "wakeups_by_participant": mp.wakeups_by_participant.iter().map(|(k, x, _)| (k.clone(), serde_json::json!(x))).collect::<serde_json::Map<_, _>>(),
        "blocking_waits_by_participant_and_phase": mp.wakeups_by_participant.iter().map(|(k, _, by)| (k.clone(), serde_json::json!(by))).collect::<serde_json::Map<_, _>>(),
        "blocking_waits_per_tick": mp.blocking_waits_per_tick,
        "loop_latency_p50_us": mp.loop_latency_us[0],
        "loop_latency_p99_us": mp.loop_latency_us[1],
        "loop_latency_p99_9_us": mp.loop_latency_us[2],
        "yield": {
            "wait": "yield:100",
            "multi_process_steps_per_s": ticks / yielded.loop_s,
            "ping_pong_rtt_p50_us": yrtt_p50_us,
            "ipc_per_step_round_trips": (yielded.loop_s - in_proc) / ticks * 1e6 / yrtt_mean_us,
            "wakeups_per_tick": yielded.wakeups_per_tick,
            "loop_latency_p50_us": yielded.loop_latency_us[0],
            "loop_latency_p99_us": yielded.loop_latency_us[1],
            "loop_latency_p99_9_us": yielded.loop_latency_us[2],
        },
        "zenoh": zenoh.as_ref().map(|(z, z3, p50, mean)| serde_json::json!({
            "transport": "zenoh 1.x, TCP loopback, peers with direct links",
            "multi_process_steps_per_s": ticks / z.loop_s,
            "ping_pong_rtt_p50_us": p50,
            "ping_pong_rtt_mean_us": mean,
            "network_per_step_round_trips": (z.loop_s - in_proc) / ticks * 1e6 / mean,
            "loop_latency_p50_us": z.loop_latency_us[0],
            "loop_latency_p99_us": z.loop_latency_us[1],
            "loop_latency_p99_9_us": z.loop_latency_us[2],
            "three_processes_steps_per_s": ticks / z3.loop_s,
            "three_processes_loop_latency_p50_us": z3.loop_latency_us[0],
            "three_processes_loop_latency_p99_us": z3.loop_latency_us[1],
        })),
        "helics": helics.as_ref().map(|(runs, three)| {
            let mut j = serde_json::json!({
                "loop": "3 federates (plant, emulator, controller), one process each, Python API",
                "core": runs[0].core,
                "version": runs[0].version,
                "ours_3_processes_steps_per_s": ticks / three.loop_s,
            });
            for h in runs {
                j[&h.shape] = serde_json::json!({
                    "steps_per_s": h.steps_per_s,
                    "step_p50_us": h.step_p50_us,
                    "step_p99_us": h.step_p99_us,
                    "ours_6_processes_over_helics": ticks / mp.loop_s / h.steps_per_s,
                    "ours_3_processes_over_helics": ticks / three.loop_s / h.steps_per_s,
                });
            }
            j
        }),
        "spin": spin.as_ref().map(|(us, b, s)| serde_json::json!({
            "scenario": "default with one control area (3 processes)",
            "spin_us": us,
            "block_steps_per_s": ticks / b.loop_s,
            "spin_steps_per_s": ticks / s.loop_s,
            "block_loop_latency_p50_us": b.loop_latency_us[0],
            "spin_loop_latency_p50_us": s.loop_latency_us[0],
            "block_wakeups_per_tick": b.wakeups_per_tick,
            "spin_wakeups_per_tick": s.wakeups_per_tick,
        })),
    });
    if args.json {
        println!("{}", serde_json::to_string_pretty(&j)?);
        return Ok(());
    }
    println!("lockstep, default scenario, {ticks} ticks (best of {}):", args.repeat);
    println!("  {:<44} {:>12.0} steps/s", "in one process", ticks / in_proc);
    println!("  {:<44} {:>12.0} steps/s", "6 processes (iceoryx2, protocol v2)", ticks / mp.loop_s);
    println!("  {:<44} {:>12.1} bare round trips", "IPC per step", ipc_per_step);
    println!(
        "  {:<44} {:>12.1} (blocking waits {:.1})",
        "wake-ups per tick (voluntary switches)", mp.wakeups_per_tick, mp.blocking_waits_per_tick
    );
    for (who, w, by) in &mp.wakeups_by_participant {
        println!("  {:<44} {:>12.2}   (waits for {by})", format!("  of which {who}"), w);
    }
    println!(
        "  {:<44} {:>8.1} / {:.1} / {:.1} us",
        "loop latency p50 / p99 / p99.9", mp.loop_latency_us[0], mp.loop_latency_us[1], mp.loop_latency_us[2]
    );
    println!(
        "  {:<44} {:>8.1} us p50, {:.1} us mean ({} round trips)",
        "bare ping-pong, 2 processes", rtt_p50_us, rtt_mean_us, pp_len
    );
    println!("the same 6 processes with --wait yield:100 (cores handed over, never idle):");
    println!("  {:<44} {:>12.0} steps/s", "speed", ticks / yielded.loop_s);
    println!(
        "  {:<44} {:>12.1} bare round trips",
        "IPC per step",
        (yielded.loop_s - in_proc) / ticks * 1e6 / yrtt_mean_us
    );
    println!("  {:<44} {:>12.2}", "wake-ups per tick", yielded.wakeups_per_tick);
    println!("  {:<44} {:>8.1} us p50, {:.1} us mean", "bare ping-pong with the same wait", yrtt_p50_us, yrtt_mean_us);
    println!(
        "  {:<44} {:>8.1} / {:.1} / {:.1} us",
        "loop latency p50 / p99 / p99.9",
        yielded.loop_latency_us[0],
        yielded.loop_latency_us[1],
        yielded.loop_latency_us[2]
    );
    if let Some((z, z3, p50, mean)) = &zenoh {
        println!("the same 6 processes over zenoh (loopback TCP, direct peer links):");
        println!("  {:<44} {:>12.0} steps/s", "speed", ticks / z.loop_s);
        println!("  {:<44} {:>12.1} bare round trips", "network per step", (z.loop_s - in_proc) / ticks * 1e6 / mean);
        println!(
            "  {:<44} {:>8.1} / {:.1} / {:.1} us",
            "loop latency p50 / p99 / p99.9", z.loop_latency_us[0], z.loop_latency_us[1], z.loop_latency_us[2]
        );
        println!("  {:<44} {:>8.1} us p50, {:.1} us mean", "bare zenoh ping-pong, 2 processes", p50, mean);
        println!(
            "  {:<44} {:>12.0} steps/s, loop p50 / p99 {:.1} / {:.1} us",
            "one area (3 processes) over zenoh",
            ticks / z3.loop_s,
            z3.loop_latency_us[0],
            z3.loop_latency_us[1]
        );
    }
    match &helics {
        Some((runs, three)) => {
            println!(
                "HELICS {} 3-federate loop (plant, emulator, controller; {} core, Python API), same invocation:",
                runs[0].version, runs[0].core
            );
            println!("  {:<44} {:>12.0} steps/s", "ours, one area (3 processes, its shape)", ticks / three.loop_s);
            for h in runs {
                let what = match h.shape.as_str() {
                    "strict" => "HELICS strict (the loop each step, as ours)",
                    _ => "HELICS pipelined (one hop a step)",
                };
                println!(
                    "  {:<44} {:>12.0} steps/s, p50 / p99 {:.1} / {:.1} us",
                    what, h.steps_per_s, h.step_p50_us, h.step_p99_us
                );
                println!(
                    "  {:<44} {:>12.1} times it with 6 processes, {:.1} with 3",
                    "  ours",
                    ticks / mp.loop_s / h.steps_per_s,
                    ticks / three.loop_s / h.steps_per_s
                );
            }
        }
        None => println!(
            "HELICS: not measured here (cosim bench lockstep --helics --python PY, with a Python that has `pip install helics`)"
        ),
    }
    if let Some((us, b, s)) = &spin {
        println!("one control area (3 processes), blocking vs --wait spin:{us}:");
        println!("  {:<44} {:>12.0} vs {:.0} steps/s", "speed", ticks / b.loop_s, ticks / s.loop_s);
        println!("  {:<44} {:>8.1} vs {:.1} us", "loop latency p50", b.loop_latency_us[0], s.loop_latency_us[0]);
        println!("  {:<44} {:>8.1} vs {:.1}", "wake-ups per tick", b.wakeups_per_tick, s.wakeups_per_tick);
    }
    Ok(())
}

/// The fastest of some multi-process runs.
fn best_of(runs: Vec<MpRun>) -> Option<MpRun> {
    runs.into_iter().min_by(|a, b| a.loop_s.total_cmp(&b.loop_s))
}

/// HELICS's loop: its figures, as the script reports them.
struct HelicsRun {
    steps_per_s: f64,
    step_p50_us: f64,
    step_p99_us: f64,
    /// "strict" or "pipelined" (`helics_loop.py`).
    shape: String,
    core: String,
    version: String,
}

/// Whether `python` imports helics.
fn has_helics(python: &std::path::Path) -> bool {
    std::process::Command::new(python)
        .args(["-c", "import helics"])
        .stdout(std::process::Stdio::null())
        .stderr(std::process::Stdio::null())
        .status()
        .is_ok_and(|s| s.success())
}

/// HELICS's 3-federate loop (`helics_loop.py`, written into `tmp`) for
/// `steps` steps in `shape` (strict or pipelined); refused unless every
/// step carried the value as far as the shape says (each hop adds one).
fn helics_loop(
    python: &std::path::Path,
    tmp: &std::path::Path,
    steps: u64,
    shape: &str,
) -> Result<HelicsRun, crate::error::CliError> {
    let bench = |m: String| crate::error::CliError::Bench(format!("HELICS loop: {m}"));
    // A path (not a name looked up in PATH) stays valid from the scratch
    // folder; made absolute, not resolved (a virtual environment's python
    // is a link that must keep its own name).
    let python = if python.components().count() > 1 { std::path::absolute(python)? } else { python.to_path_buf() };
    let script = tmp.join("helics_loop.py");
    std::fs::write(&script, include_str!("helics_loop.py"))?;
    let o = std::process::Command::new(&python)
        .arg(&script)
        .args(["--steps", &steps.to_string(), "--core", "ipc", "--shape", shape])
        .current_dir(tmp)
        .output()
        .map_err(|e| bench(format!("{}: {e}", python.display())))?;
    if !o.status.success() {
        return Err(bench(String::from_utf8_lossy(&o.stderr).trim().to_string()));
    }
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).map_err(|e| bench(format!("its output: {e}")))?;
    let f = |k: &str| v[k].as_f64().ok_or_else(|| bench(format!("no {k} in {v}")));
    let want = if shape == "strict" { 3.0 * steps as f64 - 3.0 } else { steps as f64 };
    if f("check")? != want {
        return Err(bench(format!(
            "the values did not go around the loop every step ({} against {want})",
            f("check")?
        )));
    }
    Ok(HelicsRun {
        steps_per_s: f("steps_per_s")?,
        step_p50_us: f("step_p50_us")?,
        step_p99_us: f("step_p99_us")?,
        shape: shape.to_string(),
        core: v["core"].as_str().unwrap_or("?").to_string(),
        version: v["helics"].as_str().unwrap_or("?").to_string(),
    })
}

/// A bare ping-pong between two processes over the lockstep's kind of
/// services, with the given wait: (p50, mean, count) of the round trip, us.
fn ping_pong_floor(
    exe: &std::path::Path,
    dir: &std::path::Path,
    rounds: u64,
    wait: &str,
) -> Result<(f64, f64, u64), crate::error::CliError> {
    ping_pong_over(exe, dir, rounds, wait, false)
}

/// The bare round trip over iceoryx2, or over zenoh between two peers on
/// loopback (`zenoh`), as the lockstep's participants use them.
fn ping_pong_over(
    exe: &std::path::Path,
    dir: &std::path::Path,
    rounds: u64,
    wait: &str,
    zenoh: bool,
) -> Result<(f64, f64, u64), crate::error::CliError> {
    let run = format!("bls{}{}{}", std::process::id(), wait.len(), zenoh as u8);
    let rounds = rounds.to_string();
    // Over zenoh a mesh of two peers: pong listens, ping connects to it.
    let mesh = if zenoh { cosim::transport::mesh_args(2)? } else { vec![vec![]; 2] };
    let args = |role: &str| -> Vec<String> {
        let mut v: Vec<String> = ["participant", "--role", role, "--run", &run, "--rounds", &rounds, "--wait", wait]
            .iter()
            .map(|s| s.to_string())
            .collect();
        // They stop when this command dies (kill -9 included).
        v.extend(["--orchestrator-pid".to_string(), std::process::id().to_string()]);
        v.extend(mesh[if role == "pong" { 0 } else { 1 }].iter().cloned());
        v.push("--out".into());
        v
    };
    let mut pong = Command::new(exe).args(args("pong")).arg(dir).spawn()?;
    let ping = Command::new(exe).args(args("ping")).arg(dir).output()?;
    let _ = pong.wait();
    let _ = cosim::multi::remove_run_files(&run);
    if !ping.status.success() {
        return Err(crate::error::CliError::Bench(format!(
            "ping-pong failed: {}",
            String::from_utf8_lossy(&ping.stderr)
        )));
    }
    let pp = read_hlog(&dir.join("latency").join("ping_pong_round_trip.hlog"))?;
    Ok((pp.value_at_quantile(0.5) as f64 / 1e3, pp.mean() / 1e3, pp.len()))
}

/// `cosim bench python`: each area of `--areas` run by the Python script,
/// next to the all-Rust run of the same scenario measured in the same
/// invocation. Nothing passes or fails; the trajectories are compared and
/// reported (they are equal when the script implements the same laws).
fn python(args: PythonArgs) -> Result<(), crate::error::CliError> {
    if !(args.t_end.is_finite() && args.t_end > 0.0 && args.t_end <= 600.0) {
        return Err(crate::error::CliError::Bench(format!("--t-end {}: use 0 to 600 s", args.t_end)));
    }
    if args.areas.is_empty() || args.areas.iter().any(|&a| !(1..=4).contains(&a)) {
        return Err(crate::error::CliError::Bench(format!(
            "--areas {:?}: the default scenario has areas 1 to 4",
            args.areas
        )));
    }
    if !args.script.is_file() {
        return Err(crate::error::CliError::Bench(format!(
            "--script {}: no such file (run from the checkout, or give its path)",
            args.script.display()
        )));
    }
    let script = std::fs::canonicalize(&args.script)
        .map_err(|e| crate::error::CliError::Bench(format!("{}: {e}", args.script.display())))?;
    let exe = std::env::current_exe()?;
    let tmp = std::env::temp_dir().join(format!("cosim-bench-python-{}", std::process::id()));
    // Created here (never an existing folder), so removing it removes only what this run made.
    std::fs::create_dir(&tmp).map_err(|e| crate::error::CliError::Bench(format!("{}: {e}", tmp.display())))?;
    let result = python_in(&args, &script, &exe, &tmp);
    let _ = std::fs::remove_dir_all(&tmp);
    result
}

/// A run's loop latency percentiles, us (docs/latency.md).
fn loop_latency(dir: &std::path::Path) -> Result<[f64; 5], crate::error::CliError> {
    let h = read_hlog(&dir.join("latency").join("loop_latency.hlog"))?;
    Ok(percentiles_us(&h, "ns"))
}

fn python_in(
    args: &PythonArgs,
    script: &std::path::Path,
    exe: &std::path::Path,
    tmp: &std::path::Path,
) -> Result<(), crate::error::CliError> {
    let sc = tmp.join("default.toml");
    std::fs::write(&sc, format!("name = \"bench\"\nt_end_s = {}\n", args.t_end))?;
    let ticks = (args.t_end * 1000.0).round();
    let compute = |dir: &std::path::Path, a: usize| -> Result<[f64; 5], crate::error::CliError> {
        let h = read_hlog(&dir.join("latency").join(format!("controller_compute_area{a}.hlog")))?;
        Ok(percentiles_us(&h, "ns"))
    };
    let rust_dir = tmp.join("rust");
    let rust = multi_process_run(exe, &sc, &rust_dir, &[])?;
    // The SDK from the checkout next to the script when it is not installed.
    let sdk = script.parent().and_then(|p| p.parent()).and_then(|p| p.parent()).map(|p| p.join("python"));
    let mut rows = Vec::new();
    for &a in &args.areas {
        let info = tmp.join(format!("info{a}.json"));
        let o = Command::new(exe).args(["external-info", "--area", &a.to_string()]).arg(&sc).output()?;
        if !o.status.success() {
            return Err(crate::error::CliError::Bench(format!(
                "external-info: {}",
                String::from_utf8_lossy(&o.stderr)
            )));
        }
        std::fs::write(&info, &o.stdout)?;
        let cmd = format!(
            "{} {} --run {{run}} --info {} --scenario {{scenario}}",
            args.python.display(),
            script.display(),
            info.display()
        );
        let dir = tmp.join(format!("py{a}"));
        let mut c = Command::new(exe);
        c.arg("run").arg(&sc).arg("--out").arg(&dir).args([
            "--external-controller",
            &a.to_string(),
            "--external-command",
            &cmd,
        ]);
        if let Some(p) = sdk.as_ref().filter(|p| p.join("cosim_sdk").is_dir()) {
            c.env("PYTHONPATH", p);
        }
        let st = c.output()?;
        if !st.status.success() {
            return Err(crate::error::CliError::Bench(format!(
                "the run with Python as area {a} failed: {}",
                String::from_utf8_lossy(&st.stderr)
            )));
        }
        let text = std::fs::read_to_string(dir.join("summary.json"))?;
        let v: serde_json::Value = serde_json::from_str(&text)?;
        let loop_s = v["runner"]["loop_wall_time_s"].as_f64().unwrap_or(f64::NAN);
        let same = ["trajectory.csv", "links.csv"]
            .iter()
            .all(|f| std::fs::read(rust_dir.join(f)).ok().is_some_and(|x| std::fs::read(dir.join(f)).ok() == Some(x)));
        rows.push((a, loop_s, compute(&rust_dir, a)?, compute(&dir, a)?, same, loop_latency(&dir)?));
    }
    let rust_loop = loop_latency(&rust_dir)?;
    // The shipped script implements the built-in laws, so its trajectory
    // must equal the Rust run's; another script may differ by design.
    let shipped = script.ends_with("examples/python/pfl_controller.py");
    if args.json {
        let j = serde_json::json!({
            "scenario": "default (NE-39, adaptive PFL, 4 areas), 6 processes",
            "ticks": ticks,
            "script": script.display().to_string(),
            "script_is_the_built_in_law": shipped,
            "rust_steps_per_s": ticks / rust.loop_s,
            "rust_loop_latency_us": {"p50": rust_loop[0], "p90": rust_loop[1], "p99": rust_loop[2], "p99_9": rust_loop[3], "max": rust_loop[4]},
            "areas": rows.iter().map(|(a, l, r, p, same, lp)| serde_json::json!({
                "area": a, "python_steps_per_s": ticks / l,
                "rust_compute_us": {"p50": r[0], "p90": r[1], "p99": r[2], "p99_9": r[3], "max": r[4]},
                "python_compute_us": {"p50": p[0], "p90": p[1], "p99": p[2], "p99_9": p[3], "max": p[4]},
                "python_loop_latency_us": {"p50": lp[0], "p90": lp[1], "p99": lp[2], "p99_9": lp[3], "max": lp[4]},
                "identical_results": same,
            })).collect::<Vec<_>>(),
        });
        println!("{}", serde_json::to_string_pretty(&j)?);
        return Ok(());
    }
    println!("Python controller ({}) vs Rust, default scenario, {ticks} ticks, 6 processes:", script.display());
    println!(
        "  {:<30} {:>9} {:>9} {:>9} {:>10} {:>10} {:>11}",
        "run", "steps/s", "comp p50", "comp p99", "loop p50", "loop p99", "trajectory"
    );
    for (a, l, r, p, same, lp) in &rows {
        println!(
            "  {:<30} {:>9.0} {:>9.1} {:>9.1} {:>10.1} {:>10.1}",
            format!("all Rust (area {a}'s controller)"),
            ticks / rust.loop_s,
            r[0],
            r[2],
            rust_loop[0],
            rust_loop[2]
        );
        let verdict = match (same, shipped) {
            (true, _) => "same",
            (false, true) => "DIFFERS",
            (false, false) => "differs",
        };
        println!(
            "  {:<30} {:>9.0} {:>9.1} {:>9.1} {:>10.1} {:>10.1} {:>11}",
            format!("Python as area {a}"),
            ticks / l,
            p[0],
            p[2],
            lp[0],
            lp[2],
            verdict
        );
    }
    if !shipped && rows.iter().any(|r| !r.4) {
        println!(
            "the script is not the shipped pfl_controller.py: its law may differ from the built-in one by design, so a different trajectory is no fault"
        );
    } else if rows.iter().any(|r| !r.4) {
        println!("DIFFERS: the shipped script should reproduce the built-in law byte for byte; this is a defect");
    }
    println!(
        "comp = the controller's own work per tick (wall clock; the centre's includes the network model's pipe); loop = per tick, the plant's measurements leaving to its inputs arriving (us)"
    );
    Ok(())
}
