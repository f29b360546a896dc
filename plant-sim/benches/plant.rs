//! Plant speed: steps per second and simulated seconds per wall second, for
//! NE-39 (classical and two-axis) and NE-39 tiled 51 times (1989 buses, 510
//! machines), 5 s at 1 ms through Table II fault 1. Each line is printed next
//! to a baseline run in the same process: the same simulation with the
//! network factored again at every right-hand-side evaluation (no
//! factorization cache), which is what the cache saves.
//!
//!     cargo bench -p plant-sim
//!
//! Not a test: nothing here passes or fails.

use plant_sim::synthetic::ne39_tiled;
use plant_sim::{Case, FaultSpec, MachineModel, Plant, PlantConfig};
use std::time::Instant;

struct Measured {
    setup_s: f64,
    run_s: f64,
    steps: u64,
    rhs: u64,
    factorizations: u64,
    saliency_iterations: u64,
}

fn run(case: &Case, model: MachineModel, t_end_s: f64, baseline: bool) -> Measured {
    let tick_s = 1e-3;
    let t0 = Instant::now();
    let events = FaultSpec::table_ii(1).unwrap().events(case, tick_s).unwrap();
    let cfg = PlantConfig { model, tick_s, refactor_every_evaluation: baseline, ..Default::default() };
    let mut plant = Plant::new(case, cfg, events).unwrap();
    let setup_s = t0.elapsed().as_secs_f64();
    let u = vec![0.0; plant.n_generators()];
    let steps = (t_end_s / tick_s).round() as u64;
    let t1 = Instant::now();
    for _ in 0..steps {
        plant.step(&u).unwrap();
    }
    let run_s = t1.elapsed().as_secs_f64();
    let w = plant.work();
    Measured {
        setup_s,
        run_s,
        steps,
        rhs: w.rhs_calls,
        factorizations: w.network_reductions,
        saliency_iterations: w.saliency_iterations,
    }
}

/// Best of `reps` runs (the least disturbed by other work on the machine).
fn best(case: &Case, model: MachineModel, t_end_s: f64, baseline: bool, reps: usize) -> Measured {
    (0..reps)
        .map(|_| run(case, model, t_end_s, baseline))
        .min_by(|a, b| a.run_s.partial_cmp(&b.run_s).unwrap())
        .unwrap()
}

/// ANDES 2.0.0's time (power flow + simulation, s) on `case` of
/// reference/bench_andes.py, when ANDES_PYTHON names a Python with it; what
/// went wrong is printed instead.
fn andes_seconds(case: &str) -> Option<f64> {
    let Ok(python) = std::env::var("ANDES_PYTHON") else {
        println!(
            "  ANDES not run on this case: set ANDES_PYTHON to a Python with andes==2.0.0 to time it here (reference/bench_andes.py {case})"
        );
        return None;
    };
    let script = concat!(env!("CARGO_MANIFEST_DIR"), "/../reference/bench_andes.py");
    match std::process::Command::new(&python).arg(script).arg(case).output() {
        Ok(o) if o.status.success() => {
            let text = String::from_utf8_lossy(&o.stdout);
            let t = text
                .lines()
                .filter_map(|l| l.split("best ").nth(1))
                .filter_map(|l| l.split(" s").next()?.parse::<f64>().ok())
                .next();
            if t.is_none() {
                println!("  ANDES: no time in its output:\n{text}");
            }
            t
        }
        Ok(o) => {
            println!("  ANDES failed: {}", String::from_utf8_lossy(&o.stderr).lines().last().unwrap_or(""));
            None
        }
        Err(e) => {
            println!("  ANDES not run: {python}: {e}");
            None
        }
    }
}

fn main() {
    if std::env::args().any(|a| a == "--list") {
        return;
    }
    println!("plant-sim: Table II fault 1, dt = 1 ms, RK4 (best of several runs; wall times in ms)");
    println!(
        "{:<9} {:<10} {:>5} {:>5} {:>7} | {:>9} {:>9} {:>11} {:>8} | {:>13} {:>9} {:>7}",
        "case",
        "model",
        "buses",
        "gens",
        "sim s",
        "setup ms",
        "run ms",
        "steps/s",
        "sim x",
        "baseline ms",
        "steps/s",
        "speedup"
    );
    let ne39 = Case::ne39();
    let (x5, x13, x26) = (ne39_tiled(5), ne39_tiled(13), ne39_tiled(26));
    let big = ne39_tiled(51);
    // The scaling rows (x5, x13, x26, x51 classical) show how cost grows with size.
    let rows: [(&Case, MachineModel, f64, f64, usize); 7] = [
        (&ne39, MachineModel::Classical, 5.0, 5.0, 20),
        (&ne39, MachineModel::TwoAxis, 5.0, 5.0, 20),
        (&x5, MachineModel::Classical, 5.0, 0.5, 5),
        (&x13, MachineModel::Classical, 5.0, 0.2, 3),
        (&x26, MachineModel::Classical, 5.0, 0.1, 3),
        (&big, MachineModel::Classical, 5.0, 0.05, 3),
        (&big, MachineModel::TwoAxis, 5.0, 0.02, 1),
    ];
    // `cargo bench -p plant-sim -- FILTER`: only rows whose "case model" contains FILTER.
    let filter: Option<String> = std::env::args().skip(1).find(|a| !a.starts_with('-'));
    for (case, model, t_end, t_base, reps) in rows {
        if let Some(f) = &filter
            && !format!("{} {}", case.name, model.name()).contains(f.as_str())
        {
            continue;
        }
        let m = best(case, model, t_end, false, reps);
        let b = best(case, model, t_base, true, 1.max(reps / 5));
        let sps = m.steps as f64 / m.run_s;
        let bsps = b.steps as f64 / b.run_s;
        println!(
            "{:<9} {:<10} {:>5} {:>5} {:>7.2} | {:>9.2} {:>9.2} {:>11.0} {:>8.1} | {:>13.2} {:>9.0} {:>6.1}x",
            case.name,
            model.name(),
            case.bus.len(),
            case.generator.len(),
            t_end,
            m.setup_s * 1e3,
            m.run_s * 1e3,
            sps,
            t_end / m.run_s,
            b.run_s * 1e3 * (t_end / t_base),
            bsps,
            sps / bsps
        );
        println!(
            "{:<9} {:<10}   work: {} steps, {} RHS evaluations, {} factorizations, {} saliency iterations (baseline over {} s, extrapolated to {} s)",
            "", "", m.steps, m.rhs, m.factorizations, m.saliency_iterations, t_base, t_end
        );
    }
    // Machine models and controls on NE-39 (the RAW/DYR fixtures of the
    // ANDES comparison), next to the two-axis run without controls in the
    // same process: what subtransient circuits and controller states cost.
    if filter.as_deref().is_none_or(|f| "controls".contains(f)) {
        use plant_sim::controls::Preset;
        let raw = include_str!("../tests/data/ne39.raw");
        let (genrou, _) =
            plant_sim::psse::read_case(raw, "ne39.raw", include_str!("../tests/data/ne39_controls.dyr"), "c.dyr")
                .expect("fixture");
        let (statics, _) =
            plant_sim::psse::read_case(raw, "ne39.raw", include_str!("../tests/data/ne39_static.dyr"), "s.dyr")
                .expect("fixture");
        let (pss, _) = plant_sim::psse::read_case(raw, "ne39.raw", include_str!("../tests/data/ne39_pss.dyr"), "p.dyr")
            .expect("fixture");
        let rows: [(&str, &Case, MachineModel, Preset); 7] = [
            ("two-axis (baseline)", &ne39, MachineModel::TwoAxis, Preset::None),
            ("two-axis + DC1 + TGOV1", &ne39, MachineModel::TwoAxis, Preset::Ne39),
            ("GENROU, no controls", &genrou, MachineModel::Dyr, Preset::None),
            ("GENROU + IEEET1 + TGOV1", &genrou, MachineModel::Dyr, Preset::Dyr),
            ("GENROU + TGOV1 only", &genrou, MachineModel::Dyr, Preset::Ne39Governors),
            ("GENROU + ST exciters, IEEEG1/HYGOV", &statics, MachineModel::Dyr, Preset::Dyr),
            ("GENROU + exciters + IEEEST", &pss, MachineModel::Dyr, Preset::Dyr),
        ];
        let big_genrou = plant_sim::synthetic::tiled(&genrou, 51);
        let big_rows: [(&str, &Case, MachineModel, Preset); 2] = [
            ("two-axis, no controls", &big, MachineModel::TwoAxis, Preset::None),
            ("GENROU + IEEET1 + TGOV1", &big_genrou, MachineModel::Dyr, Preset::Dyr),
        ];
        println!("NE-39 x 51 (1,989 buses, 510 machines), 5 s at 1 ms through Table II fault 1 (one run each):");
        let mut ours_genrou_s = None;
        for (label, case, model, preset) in big_rows {
            let tick_s = 1e-3;
            let events = FaultSpec::table_ii(1).unwrap().events(case, tick_s).unwrap();
            let cfg =
                PlantConfig { model, tick_s, controls: preset.controls_checked(case).unwrap(), ..Default::default() };
            let t0 = Instant::now();
            let mut plant = Plant::new(case, cfg, events).unwrap();
            let setup_s = t0.elapsed().as_secs_f64();
            let u = vec![0.0; plant.n_generators()];
            let t = Instant::now();
            for _ in 0..5000 {
                plant.step(&u).unwrap();
            }
            let run_s = t.elapsed().as_secs_f64();
            println!(
                "  {label:<26} {:>7} states  set-up {:>7.1} ms  run {:>9.1} ms",
                plant.state().len(),
                setup_s * 1e3,
                run_s * 1e3
            );
            if preset == Preset::Dyr {
                ours_genrou_s = Some(setup_s + run_s);
            }
        }
        // ANDES on the same case, in this run, when a Python with
        // andes==2.0.0 is named (reference/bench_andes.py tiled builds the
        // case as synthetic::tiled does, from the same RAW/DYR fixtures).
        if let Some(a) = andes_seconds("tiled")
            && let Some(o) = ours_genrou_s
        {
            println!(
                "  ANDES 2.0.0, same case (trapezoid, fixed 1 ms, power flow + simulation): {a:.1} s, against {o:.2} s here (set-up + run): {:.0}x",
                a / o
            );
        }
        println!("NE-39, 5 s at 1 ms through Table II fault 1, machine models and controls (best of 20):");
        println!("  {:<36} {:>7} {:>9} {:>11} {:>14}", "plant", "states", "run ms", "steps/s", "vs baseline");
        let mut base_ms = None;
        for (label, case, model, preset) in rows {
            let mut best_s = f64::INFINITY;
            let mut states = 0;
            for _ in 0..20 {
                let tick_s = 1e-3;
                let events = FaultSpec::table_ii(1).unwrap().events(case, tick_s).unwrap();
                let cfg = PlantConfig {
                    model,
                    tick_s,
                    controls: preset.controls_checked(case).unwrap(),
                    ..Default::default()
                };
                let mut plant = Plant::new(case, cfg, events).unwrap();
                states = plant.state().len();
                let u = vec![0.0; plant.n_generators()];
                let t = Instant::now();
                for _ in 0..5000 {
                    plant.step(&u).unwrap();
                }
                best_s = best_s.min(t.elapsed().as_secs_f64());
            }
            let ms = best_s * 1e3;
            let base = *base_ms.get_or_insert(ms);
            println!("  {label:<36} {states:>7} {ms:>9.2} {:>11.0} {:>13.2}x", 5000.0 / best_s, ms / base);
        }
    }
    // Study events: NE-39 through ten events (faults with impedance,
    // clearings, trips and a reclosing, a load step, a capacitor, a
    // generator trip) against Table II fault 1's three; and the largest
    // PSS/E case ANDES ships (npcc, 140 buses, 48 machines, every DYR
    // control acting) through a fault and a trip, next to ANDES when
    // ANDES_PYTHON is set.
    if filter.as_deref().is_none_or(|f| "events".contains(f)) {
        use plant_sim::events::{EventKind as K, schedule};
        let case = Case::ne39();
        let tick_s = 1e-3;
        let three = FaultSpec::table_ii(1).unwrap().events(&case, tick_s).unwrap();
        let ten: Vec<(f64, K)> = vec![
            (0.5, K::BusFault { bus: 17, r_pu: 0.0, x_pu: 1e-4 }),
            (0.6, K::ClearFault { bus: 17 }),
            (0.6, K::TripBranch { from: 17, to: 18, ckt: None }),
            (1.2, K::CloseBranch { from: 17, to: 18, ckt: None }),
            (1.5, K::LoadStep { bus: 16, factor: 1.1 }),
            (2.0, K::ShuntStep { bus: 16, mvar: 50.0 }),
            (2.5, K::BusFault { bus: 4, r_pu: 0.01, x_pu: 0.05 }),
            (2.6, K::ClearFault { bus: 4 }),
            (3.0, K::TripGenerator { name: "G7".into() }),
            (3.5, K::TripBranch { from: 26, to: 29, ckt: None }),
        ];
        let ten = schedule(&case, &ten, tick_s, 5.0).unwrap();
        println!("NE-39 two-axis, 5 s at 1 ms: Table II fault 1 (3 events, baseline) and a list of 10 (best of 20):");
        let mut base_ms = None;
        for (label, events) in [("3 events (Table II fault 1)", three), ("10 events", ten)] {
            let mut best_s = f64::INFINITY;
            let mut refactors = 0;
            for _ in 0..20 {
                let cfg = PlantConfig { tick_s, ..Default::default() };
                let mut plant = Plant::new(&case, cfg, events.clone()).unwrap();
                let u = vec![0.0; plant.n_generators()];
                let t = Instant::now();
                for _ in 0..5000 {
                    plant.step(&u).unwrap();
                }
                best_s = best_s.min(t.elapsed().as_secs_f64());
                refactors = plant.work().network_reductions;
            }
            let ms = best_s * 1e3;
            let base = *base_ms.get_or_insert(ms);
            println!("  {label:<28} run {ms:>7.2} ms  {refactors:>2} factorizations  {:>5.2}x", ms / base);
        }
        let data = concat!(env!("CARGO_MANIFEST_DIR"), "/tests/data/");
        let read = |f: &str| std::fs::read_to_string(format!("{data}{f}")).unwrap();
        let (npcc, _) =
            plant_sim::psse::read_case(&read("npcc.raw"), "npcc.raw", &read("npcc_full.dyr"), "npcc_full.dyr").unwrap();
        let events =
            FaultSpec { bus: 4, trip: Some((4, 5, None)), fault_at_s: 0.5, clear_at_s: 0.6, r_pu: 0.0, x_pu: 1e-4 }
                .events(&npcc, tick_s)
                .unwrap();
        let power_flow = plant_sim::powerflow::PowerFlowOptions { enforce_q_limits: false, ..Default::default() };
        let cfg = PlantConfig {
            model: MachineModel::Dyr,
            tick_s,
            controls: plant_sim::controls::Preset::Dyr.controls_checked(&npcc).unwrap(),
            power_flow,
            ..Default::default()
        };
        let t0 = Instant::now();
        let mut plant = Plant::new(&npcc, cfg, events).unwrap();
        let u = vec![0.0; plant.n_generators()];
        for _ in 0..5000 {
            plant.step(&u).unwrap();
        }
        let ours_s = t0.elapsed().as_secs_f64();
        println!(
            "npcc (ANDES's shipped PSS/E case: {} buses, {} machines, {} states), fault at bus 4 0.5-0.6 s, trip 4-5, 5 s at 1 ms: {:.3} s (power flow + set-up + run)",
            npcc.bus.len(),
            plant.n_generators(),
            plant.state().len(),
            ours_s
        );
        if let Some(a) = andes_seconds("npcc") {
            println!(
                "  ANDES 2.0.0, same case and events (trapezoid, fixed 1 ms, power flow + simulation): {a:.2} s: {:.0}x",
                a / ours_s
            );
        }
    }
    // Fill-reducing ordering and set-up on large networks (tied NE-39
    // copies), next to the former scan ordering where it finishes in time.
    if filter.as_deref().is_none_or(|f| "ordering".contains(f)) {
        println!(
            "ordering (minimum degree, Y-bus structure) and plant set-up; baseline: the scan ordering (quadratic)"
        );
        for copies in [128usize, 513, 2051] {
            let case = ne39_tiled(copies);
            let n = case.bus.len();
            let index: std::collections::HashMap<u32, usize> =
                case.bus.iter().enumerate().map(|(i, b)| (b.id, i)).collect();
            let edges: Vec<(usize, usize)> = case.branch.iter().map(|b| (index[&b.from], index[&b.to])).collect();
            let t = Instant::now();
            let sym = plant_sim::sparse::Symbolic::new(n, edges.iter().copied());
            let fast_s = t.elapsed().as_secs_f64();
            let scan = if n <= 21_000 {
                let t = Instant::now();
                let _ = plant_sim::sparse::Symbolic::new_by_scan(n, edges.iter().copied());
                format!("{:.3} s", t.elapsed().as_secs_f64())
            } else {
                "not run (about 30 s at 80,000 buses)".into()
            };
            // One numeric factorization and solve of a diagonally dominant
            // matrix of that structure (the Y-bus pattern).
            let mut triplets: Vec<(usize, usize, f64)> = (0..n).map(|i| (i, i, 10.0)).collect();
            for &(i, j) in &edges {
                triplets.push((i, j, -1.0));
                triplets.push((j, i, -1.0));
            }
            let t = Instant::now();
            let lu = plant_sim::sparse::SparseLu::factor(&sym, &triplets).expect("diagonally dominant");
            let mut b = vec![1.0; n];
            let mut work = vec![0.0; n];
            lu.solve_in_place(&mut b, &mut work);
            let lu_s = t.elapsed().as_secs_f64();
            println!(
                "  {n:>6} buses: ordering {fast_s:.3} s (fill {} per triangle), baseline {scan}; numeric factorization and one solve {lu_s:.3} s",
                sym.fill_nnz()
            );
        }
    }
}
