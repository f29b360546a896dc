//! `cosim run --in-process [SCENARIO.toml]`: one closed-loop run, results
//! to a directory (trajectory.csv, links.csv, summary.json, omega.png).

use crate::error::CliError;
use crate::loading::case_announced;
use crate::output::ResultsDir;
use crate::report::{note_saturation, run_plots, summary, verdict_text};
use crate::run_args::{RunArgs, resolve_scenario};
use cosim::results::links_csv;
use cosim::runner::run_in_process;
use std::io::Write as _;
use std::time::Instant;

pub fn run(args: RunArgs) -> Result<(), CliError> {
    if args.print_default {
        print!("{}", crate::default_scenario_toml());
        return Ok(());
    }
    if !args.in_process {
        return crate::orchestrate::run(&args);
    }
    let started = Instant::now();
    let s = resolve_scenario(&args)?;
    cosim::note!("scenario {} (digest {}), seed {}", s.name, s.digest(), s.seed);
    if s.fault.case == 0 && s.fault.bus == 0 {
        cosim::note!("note: no fault in this scenario (fault.case = 0 and fault.bus = 0): an undisturbed run");
    }
    if s.pmu.is_on() || s.modbus.is_on() {
        return Err(CliError::Run(format!(
            "{}: devices are served by the plant's own process; run without --in-process",
            if s.pmu.is_on() {
                format!("pmu.serve = {}", s.pmu.serve)
            } else {
                format!("modbus.serve = {}", s.modbus.serve)
            }
        )));
    }
    let case = case_announced(&s)?;
    let dir = ResultsDir::create(&args.out, args.force)?;
    let r = run_in_process(&s, &case)?;
    let wall = started.elapsed().as_secs_f64();
    dir.write("scenario.toml", &s.to_toml()?)?;
    let mut f = dir.file("trajectory.csv")?;
    cosim::results::write_trajectory_with(&r, &mut f, args.record_every, args.precision)
        .map_err(|e| CliError::Usage(format!("trajectory.csv: {e}")))?;
    f.flush()?;
    drop(f);
    dir.write("links.csv", &links_csv(&r.link_names, &r.link_counters, &r.link_delays))?;
    r.latency.write(&dir.path("latency"))?;
    crate::bench::run_latency_png(&dir.path("latency"), &dir.path("latency.png"))?;
    let mut sum = summary(&s, &r, wall);
    note_saturation(&r);
    sum["latency"] = cosim::latency::summary_of_dir(&dir.path("latency"));
    dir.write("summary.json", &(serde_json::to_string_pretty(&sum)? + "\n"))?;
    run_plots(&dir, &s, &r)?;
    let out = dir.commit_as(r.interrupted_at.is_none())?;
    if let Some(k) = r.interrupted_at {
        return Err(CliError::Usage(format!(
            "stopped at t = {:.3} s (tick {k}); results so far (marked incomplete) in {}",
            k as f64 * r.tick_s,
            out.display()
        )));
    }
    cosim::say!(
        "{}: {} control, {} ticks, {} links; {}; {:.3} s wall; results in {}",
        s.name,
        s.control.kind,
        r.t_s.len() - 1,
        r.link_names.len(),
        verdict_text(&sum),
        wall,
        out.display()
    );
    Ok(())
}
