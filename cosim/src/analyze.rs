//! `cosim analyze`: EM-wave delay bounds (Table III), control areas and
//! heads, and the algebraic connectivity of the cyber-physical coupling
//! graph against measurement delay for scenarios A, B, C (Fig. 7), on the
//! generators (Kron-reduced weights) and on the paper's node set, the buses.

use crate::cases::CaseArgs;
use crate::error::CliError;
use crate::output::ResultsDir;
use crate::plot;
use clap::Args;
use controllers::areas::{Areas, Scenario, spectral_areas};
use controllers::coupling::{
    CommLink, DelayBound, PhysicalCoupling, bus_coupling_weights, coupling_weights, delay_bounds, fibre_delay_s,
    ne39_table_iii_case, smallest_bound,
};
use controllers::em_wave::{EmParams, FIBRE_SPEED_M_PER_S};
use controllers::graph::{algebraic_connectivity, algebraic_connectivity_normalized};
use nalgebra::DMatrix;
use serde_json::json;
use std::fmt::Write as _;
use std::path::PathBuf;

#[derive(Args, Debug)]
#[command(allow_negative_numbers = true)]
#[command(
    after_help = "Examples:\n  cosim analyze\n  cosim analyze --case ne39 --k 4 --json | jq .t_max_star_s\n  cosim analyze --links my_links.csv --out out/analyze"
)]
pub struct AnalyzeArgs {
    #[command(flatten)]
    pub input: CaseArgs,
    /// For ne39: use the power-flow data as given instead of the documented
    /// Table III interpretation (6-31 tap 0.9 on the bus-6 side, b(25-26) = 0.513).
    #[arg(long)]
    pub as_given: bool,
    /// Number of control areas for spectral clustering.
    #[arg(long, default_value_t = 4)]
    pub k: usize,
    /// Line impedance per mile |z| of the EM-wave model, pu/mile.
    #[arg(long, default_value_t = 0.008)]
    pub z_pu_per_mile: f64,
    /// Signal speed of the fibre links, m/s (the paper's example: 3e8).
    #[arg(long, default_value_t = FIBRE_SPEED_M_PER_S)]
    pub fibre_speed_m_per_s: f64,
    /// Fig. 7 sweep: largest added sensing/transmission delay, ms.
    #[arg(long, default_value_t = 800.0)]
    pub max_delay_ms: f64,
    /// Fig. 7 sweep step, ms.
    #[arg(long, default_value_t = 5.0)]
    pub delay_step_ms: f64,
    /// Your own communication graph: CSV with header a,b,delay_s (agents by
    /// generator name, G3, or generator bus, 32). Its coupling graph is
    /// written to coupling.csv and its lambda_2 reported.
    #[arg(long)]
    pub links: Option<PathBuf>,
    /// Print the results as JSON on standard output instead of tables.
    #[arg(long)]
    pub json: bool,
    /// Results directory.
    #[arg(long, default_value = "out/analyze")]
    pub out: PathBuf,
    /// Write into an --out directory that holds files this program did not
    /// write (they are left alone; only this program's own files are replaced).
    #[arg(long)]
    pub force: bool,
}

struct Analysis {
    case_label: String,
    interpretation: String,
    pc: PhysicalCoupling,
    bounds: Vec<DelayBound>,
    min: DelayBound,
    /// With Table III's reading of NE-39: t^max* of the network as given
    /// (what `cosim run` uses), so the two values are never left unexplained.
    as_given_min: Option<DelayBound>,
    areas: Areas,
    /// (added delay s, lambda_2 physical, A, B, C), normalized Laplacian
    sweep: Vec<(f64, f64, [f64; 3])>,
    /// The same with the combinatorial Laplacian (Fiedler values).
    fiedler: Vec<(f64, [f64; 3])>,
    /// The bus-level graph: (physical, [A, B, C]) normalized, then
    /// combinatorial, per delay step; None when the case is too large.
    bus_sweep: Option<Vec<BusStep>>,
    n_buses: usize,
    user: Option<(Vec<CommLink>, DMatrix<f64>, f64)>,
}

fn read_links(path: &PathBuf, pc: &PhysicalCoupling) -> Result<Vec<CommLink>, CliError> {
    let text = std::fs::read_to_string(path).map_err(|e| CliError::Usage(format!("{}: {e}", path.display())))?;
    let mut lines = text.lines().enumerate().filter(|(_, l)| !l.trim().is_empty() && !l.trim_start().starts_with('#'));
    let (_, header) = lines.next().ok_or_else(|| CliError::Usage(format!("{}: empty file", path.display())))?;
    let cols: Vec<&str> = header.split(',').map(str::trim).collect();
    if cols != ["a", "b", "delay_s"] {
        return Err(CliError::Usage(format!("{}:1: header must be a,b,delay_s, found '{header}'", path.display())));
    }
    let mut out = Vec::new();
    for (i, line) in lines {
        let at = format!("{}:{}", path.display(), i + 1);
        let f: Vec<&str> = line.split(',').map(str::trim).collect();
        if f.len() != 3 {
            return Err(CliError::Usage(format!("{at}: expected 3 fields a,b,delay_s, found {}", f.len())));
        }
        let a = pc.find(f[0]).map_err(|e| CliError::Usage(format!("{at}: {e}")))?;
        let b = pc.find(f[1]).map_err(|e| CliError::Usage(format!("{at}: {e}")))?;
        let delay_s: f64 =
            f[2].parse().map_err(|_| CliError::Usage(format!("{at}: delay_s '{}' is not a number", f[2])))?;
        if !(delay_s.is_finite() && delay_s > 0.0) {
            return Err(CliError::Usage(format!(
                "{at}: delay_s = {delay_s} must be a positive, finite number of seconds"
            )));
        }
        out.push(CommLink { a, b, delay_s });
    }
    Ok(out)
}

fn analyse(args: &AnalyzeArgs) -> Result<Analysis, CliError> {
    let loaded = args.input.load()?;
    for w in &loaded.warnings {
        eprintln!("warning: {w}");
    }
    let (case, interpretation) = if loaded.case.name == "ne39" && args.input.raw.is_none() && !args.as_given {
        (
            ne39_table_iii_case(),
            "Table III interpretation of NE-39: 6-31 transformer at 0.9 on the bus-6 side, b(25-26) = 0.513 (docs/coupling.md)"
                .to_string(),
        )
    } else {
        (loaded.case.clone(), "the case's network as given".to_string())
    };
    for (name, v) in [("--z-pu-per-mile", args.z_pu_per_mile), ("--fibre-speed-m-per-s", args.fibre_speed_m_per_s)] {
        if !(v.is_finite() && v > 0.0) {
            return Err(CliError::Usage(format!("{name} {v}: must be a positive number")));
        }
    }
    if !(args.max_delay_ms.is_finite() && args.max_delay_ms >= 0.0) {
        return Err(CliError::Usage(format!("--max-delay-ms {}: must not be negative", args.max_delay_ms)));
    }
    if !(args.delay_step_ms.is_finite() && args.delay_step_ms > 0.0) {
        return Err(CliError::Usage(format!("--delay-step-ms {}: must be positive", args.delay_step_ms)));
    }
    // The delay sweep's length is bounded before it starts (each point is
    // an eigenvalue problem; 100,000 take about a minute on NE-39).
    let points = args.max_delay_ms / args.delay_step_ms;
    if points > MAX_DELAY_POINTS as f64 {
        return Err(CliError::Usage(format!(
            "--max-delay-ms {} with --delay-step-ms {} is {points:.3e} delay points; at most {MAX_DELAY_POINTS} (docs/limits.md)",
            args.max_delay_ms, args.delay_step_ms
        )));
    }
    let em = EmParams { z_pu_per_mile: args.z_pu_per_mile, ..EmParams::paper(case.frequency_hz) };
    let pc = PhysicalCoupling::of_case(&case)?;
    if pc.len() < 2 {
        return Err(CliError::Usage("the case needs at least two generators for a coupling analysis".into()));
    }
    let bounds = delay_bounds(&pc, &em);
    let min =
        smallest_bound(&bounds).ok_or(CliError::Usage("no two generators are connected by the network".into()))?;
    let phys = coupling_weights(&pc, &em, &[])?;
    let areas = spectral_areas(&phys, &pc.h_s, args.k)?;
    let user = match &args.links {
        Some(p) => {
            let links = read_links(p, &pc)?;
            let w = coupling_weights(&pc, &em, &links).map_err(|e| CliError::Usage(format!("{}: {e}", p.display())))?;
            let l2 = algebraic_connectivity_normalized(&w);
            Some((links, w, l2))
        }
        None => None,
    };
    let scenario_links: Vec<Vec<(usize, usize)>> = Scenario::ALL.iter().map(|s| s.links(&areas)).collect();
    let l2_phys = algebraic_connectivity_normalized(&phys);
    let steps = (args.max_delay_ms / args.delay_step_ms).floor() as usize;
    let mut sweep = Vec::with_capacity(steps + 1);
    let mut fiedler = Vec::with_capacity(steps + 1);
    let f_phys = algebraic_connectivity(&phys);
    let fibre = |i: usize, j: usize, extra: f64| {
        fibre_delay_s(&pc, &em, i, j, 0.0) * (FIBRE_SPEED_M_PER_S / args.fibre_speed_m_per_s) + extra
    };
    // The bus graph is dense here: eigenvalues of an n-bus matrix per step.
    let with_buses = case.bus.len() <= MAX_BUS_GRAPH;
    let bus_phys = if with_buses {
        let w = bus_coupling_weights(&case, &pc, &em, &[])?;
        Some((algebraic_connectivity_normalized(&w), algebraic_connectivity(&w)))
    } else {
        None
    };
    let mut bus_sweep: Vec<BusStep> = Vec::with_capacity(if with_buses { steps + 1 } else { 0 });
    for s in 0..=steps {
        if cosim::multi::stop_requested() {
            return Err(CliError::Usage(format!("stopped on request at delay point {s} of {steps}; nothing written")));
        }
        let extra_s = s as f64 * args.delay_step_ms * 1e-3;
        let (mut l2, mut f2, mut bl2, mut bf2) = ([0.0; 3], [0.0; 3], [0.0; 3], [0.0; 3]);
        for (k, links) in scenario_links.iter().enumerate() {
            let links: Vec<CommLink> =
                links.iter().map(|&(a, b)| CommLink { a, b, delay_s: fibre(a, b, extra_s) }).collect();
            let w = coupling_weights(&pc, &em, &links)?;
            l2[k] = algebraic_connectivity_normalized(&w);
            f2[k] = algebraic_connectivity(&w);
            if with_buses {
                let w = bus_coupling_weights(&case, &pc, &em, &links)?;
                bl2[k] = algebraic_connectivity_normalized(&w);
                bf2[k] = algebraic_connectivity(&w);
            }
        }
        sweep.push((extra_s, l2_phys, l2));
        fiedler.push((f_phys, f2));
        if let Some((p_norm, p_comb)) = bus_phys {
            bus_sweep.push((p_norm, bl2, p_comb, bf2));
        }
    }
    let bus_sweep = with_buses.then_some(bus_sweep);
    let as_given_min = if case.name == "ne39-table-iii" {
        let pc_given = PhysicalCoupling::of_case(&loaded.case)?;
        smallest_bound(&delay_bounds(&pc_given, &em))
    } else {
        None
    };
    Ok(Analysis {
        case_label: format!("{} ({})", case.name, loaded.source),
        interpretation,
        pc,
        bounds,
        min,
        as_given_min,
        areas,
        sweep,
        fiedler,
        bus_sweep,
        n_buses: case.bus.len(),
        user,
    })
}

/// One delay step of the bus-level sweep: (physical, [A, B, C]) of the
/// normalized Laplacian, then the same of the combinatorial one.
type BusStep = (f64, [f64; 3], f64, [f64; 3]);

/// Largest case whose bus-level graph is analysed (a dense eigenproblem
/// per delay step and scenario).
const MAX_BUS_GRAPH: usize = 400;

/// The A-B gap of a sweep: (gap at zero added delay, largest gap, the
/// added delay where it is largest, s).
fn a_b_gap(delays_s: &[f64], a: &[f64], b: &[f64]) -> (f64, f64, f64) {
    let gaps: Vec<f64> = a.iter().zip(b).map(|(x, y)| x - y).collect();
    let (k, largest) = gaps
        .iter()
        .enumerate()
        .fold((0, 0.0f64), |(bk, bv), (k, g)| if g.abs() > bv.abs() { (k, *g) } else { (bk, bv) });
    (gaps.first().copied().unwrap_or(0.0), largest, delays_s.get(k).copied().unwrap_or(0.0))
}

/// The A-B gaps of both graphs and Laplacians, as JSON and text.
fn gaps(a: &Analysis) -> Vec<(&'static str, (f64, f64, f64))> {
    let t: Vec<f64> = a.sweep.iter().map(|s| s.0).collect();
    let col = |f: &dyn Fn(usize) -> f64, n: usize| (0..n).map(f).collect::<Vec<f64>>();
    let n = a.sweep.len();
    let mut out = vec![
        ("generator graph, normalized", a_b_gap(&t, &col(&|k| a.sweep[k].2[0], n), &col(&|k| a.sweep[k].2[1], n))),
        (
            "generator graph, combinatorial",
            a_b_gap(&t, &col(&|k| a.fiedler[k].1[0], n), &col(&|k| a.fiedler[k].1[1], n)),
        ),
    ];
    if let Some(bs) = &a.bus_sweep {
        out.push(("bus graph, normalized", a_b_gap(&t, &col(&|k| bs[k].1[0], n), &col(&|k| bs[k].1[1], n))));
        out.push(("bus graph, combinatorial", a_b_gap(&t, &col(&|k| bs[k].3[0], n), &col(&|k| bs[k].3[1], n))));
    }
    out
}

fn table_iii_text(a: &Analysis) -> String {
    let n = a.pc.len();
    let mut t = vec![vec![None; n]; n];
    for b in &a.bounds {
        t[b.i][b.j] = Some(b.t_max_s);
        t[b.j][b.i] = Some(b.t_max_s);
    }
    let mut s = String::new();
    let _ = write!(s, "{:<5}", "No.");
    for name in &a.pc.names {
        let _ = write!(s, "{name:>8}");
    }
    s.push('\n');
    for i in 0..n {
        let _ = write!(s, "{:<5}", a.pc.names[i]);
        for cell in &t[i] {
            match cell {
                Some(v) => {
                    let _ = write!(s, "{v:>8.4}");
                }
                None => s.push_str("        "),
            }
        }
        s.push('\n');
    }
    s
}

fn summary_json(a: &Analysis, args: &AnalyzeArgs) -> serde_json::Value {
    let names = &a.pc.names;
    json!({
        "case": a.case_label,
        "network": a.interpretation,
        "constants": { "z_pu_per_mile": args.z_pu_per_mile, "v_pu": 1.0, "theta_rad": std::f64::consts::FRAC_PI_2,
                        "fibre_speed_m_per_s": args.fibre_speed_m_per_s },
        "t_max": a.bounds.iter().map(|b| json!({"gen_i": names[b.i], "gen_j": names[b.j], "tmax_s": b.t_max_s, "z_pu": b.z_pu})).collect::<Vec<_>>(),
        "t_max_min": { "gen_i": names[a.min.i], "gen_j": names[a.min.j], "tmax_s": a.min.t_max_s },
        "t_max_star_s": a.min.t_max_s,
        "t_max_star_as_given": a.as_given_min.map(|m| json!({
            "gen_i": names[m.i], "gen_j": names[m.j], "tmax_s": m.t_max_s,
            "why": "cosim run uses the case's network as given; this analysis reads NE-39 as Table III does (docs/coupling.md), hence two values",
        })),
        "areas": a.areas.members.iter().zip(&a.areas.heads).enumerate().map(|(k, (m, &h))| json!({
            "area": k + 1, "head": names[h], "members": m.iter().map(|&g| names[g].clone()).collect::<Vec<_>>()
        })).collect::<Vec<_>>(),
        "lambda2_physical": a.sweep.first().map(|s| s.1),
        "lambda2_at_zero_added_delay": a.sweep.first().map(|s| json!({"A": s.2[0], "B": s.2[1], "C": s.2[2]})),
        "bus_graph": match &a.bus_sweep {
            Some(bs) => json!({
                "buses": a.n_buses,
                "lambda2_physical": bs[0].0,
                "lambda2_at_zero_added_delay": {"A": bs[0].1[0], "B": bs[0].1[1], "C": bs[0].1[2]},
                "fiedler_physical": bs[0].2,
                "fiedler_at_zero_added_delay": {"A": bs[0].3[0], "B": bs[0].3[1], "C": bs[0].3[2]},
            }),
            None => json!(format!("not analysed: {} buses, more than {MAX_BUS_GRAPH}", a.n_buses)),
        },
        "a_minus_b": gaps(a).iter().map(|(what, (z, g, t))| json!({
            "graph": what, "at_zero_added_delay": z, "largest": g, "largest_at_added_delay_s": t
        })).collect::<Vec<_>>(),
        "links": a.user.as_ref().map(|(l, _, l2)| json!({
            "count": l.len(), "lambda2": l2
        })),
    })
}

/// Most points of `analyze`'s delay sweep (--max-delay-ms / --delay-step-ms).
const MAX_DELAY_POINTS: usize = 100_000;

pub fn run(args: AnalyzeArgs) -> Result<(), CliError> {
    let a = analyse(&args)?;
    let names = &a.pc.names;
    let dir = ResultsDir::create(&args.out, args.force)?;
    let mut tmax = String::from("gen_i,gen_j,tmax_s,z_pu\n");
    for b in &a.bounds {
        let _ = writeln!(tmax, "{},{},{},{}", names[b.i], names[b.j], b.t_max_s, b.z_pu);
    }
    dir.write("tmax.csv", &tmax)?;
    let mut areas = String::from("gen,bus,h_s,area,head\n");
    for g in 0..a.pc.len() {
        let area = a.areas.area_of[g];
        let _ =
            writeln!(areas, "{},{},{},{},{}", names[g], a.pc.buses[g], a.pc.h_s[g], area + 1, a.areas.heads[area] == g);
    }
    dir.write("areas.csv", &areas)?;
    let mut sw = String::from(
        "added_delay_s,lambda2_physical,lambda2_A,lambda2_B,lambda2_C,fiedler_physical,fiedler_A,fiedler_B,fiedler_C\n",
    );
    for ((t, p, l), (fp, f)) in a.sweep.iter().zip(&a.fiedler) {
        let _ = writeln!(sw, "{t},{p},{},{},{},{fp},{},{},{}", l[0], l[1], l[2], f[0], f[1], f[2]);
    }
    dir.write("lambda2_vs_delay.csv", &sw)?;
    if let Some(bs) = &a.bus_sweep {
        let mut c = String::from(
            "added_delay_s,lambda2_physical,lambda2_A,lambda2_B,lambda2_C,fiedler_physical,fiedler_A,fiedler_B,fiedler_C\n",
        );
        for ((t, _, _), (p, l, fp, f)) in a.sweep.iter().zip(bs) {
            let _ = writeln!(c, "{t},{p},{},{},{},{fp},{},{},{}", l[0], l[1], l[2], f[0], f[1], f[2]);
        }
        dir.write("lambda2_bus_vs_delay.csv", &c)?;
    }
    if let Some((links, w, _)) = &a.user {
        let mut c = String::from("a,b,delay_s,y_physical_pu,y_coupling_pu\n");
        let phys = |i: usize, j: usize| a.pc.y_pu(i, j);
        for l in links {
            let _ = writeln!(c, "{},{},{},{},{}", names[l.a], names[l.b], l.delay_s, phys(l.a, l.b), w[(l.a, l.b)]);
        }
        dir.write("coupling.csv", &c)?;
    }
    let t: Vec<f64> = a.sweep.iter().map(|s| s.0).collect();
    let mut series: Vec<(String, Vec<f64>)> = Scenario::ALL
        .iter()
        .enumerate()
        .map(|(k, s)| (format!("Scenario {}", s.name()), a.sweep.iter().map(|x| x.2[k]).collect()))
        .collect();
    series.push(("physical only".into(), a.sweep.iter().map(|x| x.1).collect()));
    plot::lines_png(
        &dir.path("lambda2_vs_delay.png"),
        "Algebraic connectivity of the normalized cyber-physical Laplacian (generators)",
        "added measurement delay (s), on top of fibre propagation",
        "lambda_2",
        &t,
        &series,
    )?;
    if let Some(bs) = &a.bus_sweep {
        let mut series: Vec<(String, Vec<f64>)> = Scenario::ALL
            .iter()
            .enumerate()
            .map(|(k, s)| (format!("Scenario {}", s.name()), bs.iter().map(|x| x.1[k]).collect()))
            .collect();
        series.push(("physical only".into(), bs.iter().map(|x| x.0).collect()));
        plot::lines_png(
            &dir.path("lambda2_bus_vs_delay.png"),
            "Algebraic connectivity of the normalized cyber-physical Laplacian (buses)",
            "added measurement delay (s), on top of fibre propagation",
            "lambda_2",
            &t,
            &series,
        )?;
    }
    let summary = summary_json(&a, &args);
    dir.write("summary.json", &(serde_json::to_string_pretty(&summary)? + "\n"))?;
    let out = dir.commit()?;

    if args.json {
        println!("{}", serde_json::to_string_pretty(&summary)?);
        return Ok(());
    }
    println!("{}: {}", a.case_label, a.interpretation);
    println!("Maximum communication delay via EM-wave propagation t_ij^max (s):");
    print!("{}", table_iii_text(&a));
    println!("t^max* = {:.4} s between {} and {}", a.min.t_max_s, names[a.min.i], names[a.min.j]);
    if let Some(m) = &a.as_given_min {
        println!(
            "  (with the network as given, which `cosim run` uses: {:.5} s between {} and {}; --as-given analyses that one)",
            m.t_max_s, names[m.i], names[m.j]
        );
    }
    println!("Control areas (spectral clustering, k = {}):", args.k);
    for (k, (m, &h)) in a.areas.members.iter().zip(&a.areas.heads).enumerate() {
        let list: Vec<&str> = m.iter().map(|&g| names[g].as_str()).collect();
        println!("  area {}: {} (head {}, H = {:.1} s)", k + 1, list.join(" "), names[h], a.pc.h_s[h]);
    }
    let first = &a.sweep[0];
    println!(
        "lambda_2 (normalized) with fibre links and no added delay: A {:.4}, B {:.4}, C {:.4}; physical only {:.4}",
        first.2[0], first.2[1], first.2[2], first.1
    );
    match &a.bus_sweep {
        Some(bs) => println!(
            "lambda_2 (normalized) on the {} buses, same links: A {:.4}, B {:.4}, C {:.4}; physical only {:.4}",
            a.n_buses, bs[0].1[0], bs[0].1[1], bs[0].1[2], bs[0].0
        ),
        None => println!("bus graph not analysed: {} buses, more than {MAX_BUS_GRAPH}", a.n_buses),
    }
    for (what, (z, g, t)) in gaps(&a) {
        println!("A - B, {what}: {z:.3e} with no added delay, largest {g:.3e} at {:.0} ms added", t * 1e3);
    }
    if let Some((l, _, l2)) = &a.user {
        println!("your {} links: lambda_2 = {l2:.4}", l.len());
    }
    println!("results in {}", out.display());
    Ok(())
}
