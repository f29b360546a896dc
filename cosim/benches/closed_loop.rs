//! Closed-loop speed, in one process: steps per second of the default
//! scenario (NE-39 two-axis, fault 1, adaptive PFL over 21 emulated links)
//! next to the plant alone on the same case and fault (the baseline: no
//! emulator, no controllers), and sweep throughput on 1 and on all cores.
//!
//!     cargo bench -p cosim
//!
//! Not a test: nothing here passes or fails.

use cosim::runner::run_in_process;
use cosim::scenario::Scenario;
use plant_sim::{Case, FaultSpec, MachineModel, Plant, PlantConfig};
use std::time::Instant;

fn best<F: FnMut() -> f64>(reps: usize, mut f: F) -> f64 {
    (0..reps).map(|_| f()).fold(f64::INFINITY, f64::min)
}

fn main() {
    if std::env::args().any(|a| a == "--list") {
        return;
    }
    let case = Case::ne39();
    let s = Scenario::default();
    let ticks = (s.t_end_s / (s.tick_ms * 1e-3)).round();
    let closed = best(10, || {
        let t = Instant::now();
        run_in_process(&s, &case).unwrap();
        t.elapsed().as_secs_f64()
    });
    let plant_alone = best(10, || {
        let t = Instant::now();
        let ev = FaultSpec::table_ii(1).unwrap().events(&case, 1e-3).unwrap();
        let mut p = Plant::new(&case, PlantConfig { model: MachineModel::TwoAxis, ..Default::default() }, ev).unwrap();
        let u = vec![0.0; 10];
        for _ in 0..ticks as u64 {
            p.step(&u).unwrap();
        }
        t.elapsed().as_secs_f64()
    });
    println!("closed loop in one process, default scenario ({} s at {} ms, best of 10):", s.t_end_s, s.tick_ms);
    println!("  {:<44} {:>10} {:>12}", "", "wall ms", "steps/s");
    println!("  {:<44} {:>10.1} {:>12.0}", "plant alone (baseline)", plant_alone * 1e3, ticks / plant_alone);
    println!("  {:<44} {:>10.1} {:>12.0}", "plant + emulator (21 links) + controllers", closed * 1e3, ticks / closed);
    println!(
        "  loop overhead per step: {:.2} us ({:.1}x the plant alone)",
        (closed - plant_alone) / ticks * 1e6,
        closed / plant_alone
    );

    // Sweep throughput: the 12 Table IV scenarios of 10 s, 1 thread and all.
    let jobs: Vec<Scenario> = (1..=4)
        .flat_map(|fc| {
            ["A", "B", "C"].map(|sc| {
                let mut j = Scenario::default();
                j.fault.case = fc;
                j.control.kind = "distributed".into();
                j.control.scenario = sc.into();
                j
            })
        })
        .collect();
    let run_all = |threads: usize| {
        let next = std::sync::atomic::AtomicUsize::new(0);
        let t = Instant::now();
        std::thread::scope(|sc| {
            for _ in 0..threads {
                sc.spawn(|| {
                    loop {
                        let i = next.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
                        if i >= jobs.len() {
                            break;
                        }
                        run_in_process(&jobs[i], &case).unwrap();
                    }
                });
            }
        });
        t.elapsed().as_secs_f64()
    };
    let cores = std::thread::available_parallelism().map(|n| n.get()).unwrap_or(1);
    let one = best(3, || run_all(1));
    let all = best(3, || run_all(cores));
    println!("sweep throughput, 12 DiPFL scenarios of {} s:", s.t_end_s);
    println!("  1 thread:   {:.1} scenarios/s", jobs.len() as f64 / one);
    println!("  {cores} threads:  {:.1} scenarios/s ({:.2}x)", jobs.len() as f64 / all, one / all);
}
