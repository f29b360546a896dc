//! `cosim powerflow`: the power flow of a case on its own (a RAW file needs
//! no DYR): bus voltages, branch flows and losses, generator outputs, as
//! CSV files and a printed summary. The same Newton-Raphson solve, with the
//! same reactive limits, that initialises every simulation.

use crate::error::CliError;
use crate::output::ResultsDir;
use clap::Args;
use num_complex::Complex64 as C64;
use plant_sim::Case;
use plant_sim::powerflow::{PowerFlowOptions, PowerFlowSolution, solve};
use std::fmt::Write as _;
use std::path::PathBuf;

#[derive(Args, Debug)]
#[command(
    after_help = "Examples:\n  cosim powerflow --raw case.raw --out out/pf\n  cosim powerflow --case ne39 --no-q-limits\n\nWrites buses.csv (bus, kind, base_kv, v_pu, angle_deg, generation and load, MW and Mvar), branches.csv (the flows at both ends, MW and Mvar, and the losses), generators.csv and summary.json."
)]
pub struct PowerflowArgs {
    /// Built-in case (ne39, or ne39xN) or a case file in this project's TOML format.
    #[arg(long, default_value = "ne39", conflicts_with = "raw")]
    pub case: String,
    /// PSS/E RAW network file, versions 32 to 35 (no DYR needed).
    #[arg(long)]
    pub raw: Option<PathBuf>,
    /// Hold PV buses at their voltage set points whatever reactive power
    /// their machines need (by default a bus whose machines reach their
    /// summed QT or QB is held there as a PQ bus).
    #[arg(long)]
    pub no_q_limits: bool,
    /// Refuse a RAW record of a kind this plant does not model (dc lines,
    /// FACTS, ...), naming its line, instead of one warning listing them.
    #[arg(long)]
    pub strict: bool,
    /// Results directory.
    #[arg(long, default_value = "out/powerflow")]
    pub out: PathBuf,
    /// Write into an --out directory that holds files this program did not
    /// write (they are left alone; only this program's own files are replaced).
    #[arg(long)]
    pub force: bool,
}

pub fn run(args: PowerflowArgs) -> Result<(), CliError> {
    let unmodelled = if args.strict { plant_sim::psse::Unmodelled::Refuse } else { plant_sim::psse::Unmodelled::Warn };
    let (case, source, warnings) = match &args.raw {
        Some(raw) => {
            let text = std::fs::read_to_string(raw).map_err(|e| CliError::Usage(format!("{}: {e}", raw.display())))?;
            let (case, w) = plant_sim::psse::read_network_with(&text, &raw.display().to_string(), unmodelled)?;
            (case, raw.display().to_string(), w)
        }
        None => {
            let l = crate::cases::load_case(&args.case, None, None)?;
            (l.case, l.source, l.warnings)
        }
    };
    for w in &warnings {
        eprintln!("warning: {w}");
    }
    let dir = ResultsDir::create(&args.out, args.force)?;
    let opts = PowerFlowOptions { enforce_q_limits: !args.no_q_limits, ..Default::default() };
    let pf = solve(&case, opts)?;
    let flows = branch_flows(&case, &pf);
    dir.write("buses.csv", &buses_csv(&case, &pf))?;
    dir.write("branches.csv", &branches_csv(&case, &flows))?;
    dir.write("generators.csv", &generators_csv(&case, &pf))?;
    let base = case.base_mva;
    let generation: C64 = pf.s_gen_pu.iter().sum::<C64>() * base;
    let load = C64::new(case.load.iter().map(|l| l.p_mw).sum(), case.load.iter().map(|l| l.q_mvar).sum());
    let loss: C64 = flows.iter().map(|f| f.0 + f.1).sum::<C64>() * base;
    let summary = serde_json::json!({
        "provenance": cosim::provenance::provenance(None),
        "case": source,
        "buses": case.bus.len(),
        "branches": case.branch.len(),
        "generators": case.generator.len(),
        "iterations": pf.iterations,
        "mismatch_pu": pf.mismatch_pu,
        "q_limits": if args.no_q_limits { "not enforced" } else { "enforced (PV to PQ at the summed QT/QB)" },
        "at_q_limit": pf.at_q_limit.iter().map(|(b, q, lim)| serde_json::json!({"bus": b, "q_mvar": q, "limit": lim})).collect::<Vec<_>>(),
        "generation_mw": generation.re, "generation_mvar": generation.im,
        "load_mw": load.re, "load_mvar": load.im,
        "branch_losses_mw": loss.re, "branch_losses_mvar": loss.im,
        "warnings": warnings,
    });
    dir.write("summary.json", &(serde_json::to_string_pretty(&summary)? + "\n"))?;
    let out = dir.commit()?;
    cosim::say!(
        "{source}: power flow in {} iterations (mismatch {:.1e} pu); generation {:.2} MW {:.2} Mvar, load {:.2} MW {:.2} Mvar, branch losses {:.3} MW; {} bus(es) at a reactive limit; results in {}",
        pf.iterations,
        pf.mismatch_pu,
        generation.re,
        generation.im,
        load.re,
        load.im,
        loss.re,
        pf.at_q_limit.len(),
        out.display()
    );
    Ok(())
}

/// Each branch's complex power into it at its from end and at its to end
/// (pu on the system base), from the same admittances as the network's.
fn branch_flows(case: &Case, pf: &PowerFlowSolution) -> Vec<(C64, C64)> {
    let idx = case.bus_index();
    case.branch
        .iter()
        .map(|br| {
            let [yff, yft, ytf, ytt] = plant_sim::ybus::branch_admittances(br);
            let (vf, vt) = (pf.v_pu[idx[&br.from]], pf.v_pu[idx[&br.to]]);
            let (i_f, i_t) = (yff * vf + yft * vt, ytf * vf + ytt * vt);
            (vf * i_f.conj(), vt * i_t.conj())
        })
        .collect()
}

fn buses_csv(case: &Case, pf: &PowerFlowSolution) -> String {
    let mut s = String::from("bus,kind,base_kv,v_pu,angle_deg,gen_mw,gen_mvar,load_mw,load_mvar\n");
    for (i, b) in case.bus.iter().enumerate() {
        let g: C64 = case.generator.iter().zip(&pf.s_gen_pu).filter(|(g, _)| g.bus == b.id).map(|(_, s)| *s).sum();
        let (lp, lq) =
            case.load.iter().filter(|l| l.bus == b.id).fold((0.0, 0.0), |a, l| (a.0 + l.p_mw, a.1 + l.q_mvar));
        let v = pf.v_pu[i];
        let _ = writeln!(
            s,
            "{},{:?},{},{},{},{},{},{},{}",
            b.id,
            b.kind,
            b.base_kv,
            v.norm(),
            v.arg().to_degrees(),
            g.re * case.base_mva,
            g.im * case.base_mva,
            lp,
            lq
        );
    }
    s
}

fn branches_csv(case: &Case, flows: &[(C64, C64)]) -> String {
    let mut s = String::from("from,to,ckt,p_from_mw,q_from_mvar,p_to_mw,q_to_mvar,loss_mw,loss_mvar\n");
    let base = case.base_mva;
    for (br, (sf, st)) in case.branch.iter().zip(flows) {
        let loss = sf + st;
        let _ = writeln!(
            s,
            "{},{},{},{},{},{},{},{},{}",
            br.from,
            br.to,
            br.ckt,
            sf.re * base,
            sf.im * base,
            st.re * base,
            st.im * base,
            loss.re * base,
            loss.im * base
        );
    }
    s
}

fn generators_csv(case: &Case, pf: &PowerFlowSolution) -> String {
    let mut s = String::from("gen,bus,machine_id,p_mw,q_mvar,at_q_limit\n");
    for (g, sg) in case.generator.iter().zip(&pf.s_gen_pu) {
        let lim = pf.at_q_limit.iter().find(|x| x.0 == g.bus).map(|x| x.2).unwrap_or("");
        let _ = writeln!(
            s,
            "{},{},{},{},{},{}",
            g.name,
            g.bus,
            g.machine_id,
            sg.re * case.base_mva,
            sg.im * case.base_mva,
            lim
        );
    }
    s
}
