use plant_sim::{Case, FaultSpec, MachineModel, Plant, PlantConfig};

/// Rotor angles at t = 1 s through Table II fault 1 (events at 0.5 and
/// 0.6 s, on every step boundary used), with `substeps` RK4 steps per 20 ms tick.
fn angles_at_1s(model: MachineModel, substeps: u32) -> Vec<f64> {
    let case = Case::ne39();
    let tick_s = 20e-3;
    let events = FaultSpec::table_ii(1).unwrap().events(&case, tick_s).unwrap();
    let cfg = PlantConfig { model, tick_s, substeps, ..Default::default() };
    let mut plant = Plant::new(&case, cfg, events).unwrap();
    let u = vec![0.0; plant.n_generators()];
    for _ in 0..50 {
        plant.step(&u).unwrap();
    }
    plant.measurements().delta_rad
}

fn observed_order(model: MachineModel) -> f64 {
    // Steps h = 20, 10, 5, 2.5 ms. With errors C h^p, successive differences
    // shrink by 2^p. (At 1 ms the error is already ~1e-10 rad and the
    // ratios drown in round-off, so the steps are large on purpose.)
    let x: Vec<Vec<f64>> = [1, 2, 4, 8].iter().map(|&s| angles_at_1s(model, s)).collect();
    let diff = |a: &[f64], b: &[f64]| a.iter().zip(b).map(|(p, q)| (p - q).abs()).fold(0.0, f64::max);
    let d1 = diff(&x[0], &x[1]);
    let d2 = diff(&x[1], &x[2]);
    let d3 = diff(&x[2], &x[3]);
    let p1 = (d1 / d2).log2();
    let p2 = (d2 / d3).log2();
    eprintln!("{model:?}: differences {d1:.3e} {d2:.3e} {d3:.3e}, observed order {p1:.3} {p2:.3}");
    assert!((p1 - 4.0).abs() < 0.3, "observed order {p1} between 20 and 10 ms");
    p2
}

/// RK4 is fourth order; events land on step boundaries so the smooth
/// pieces keep that order. Observed orders within 0.3 of 4 are accepted
/// (the asymptotic range is not reached exactly at these steps).
#[test]
fn rk4_is_fourth_order_classical() {
    let p = observed_order(MachineModel::Classical);
    assert!((p - 4.0).abs() < 0.3, "observed order {p}");
}

#[test]
fn rk4_is_fourth_order_two_axis() {
    let p = observed_order(MachineModel::TwoAxis);
    assert!((p - 4.0).abs() < 0.3, "observed order {p}");
}

/// The sparse network solve with the iterative saliency solve gives the
/// same trajectories as the dense direct one (to round-off: they are two
/// exact methods for the same linear system, the iteration run to 1e-14).
#[test]
fn sparse_iterative_saliency_equals_dense_direct() {
    use plant_sim::NetworkSolve;
    for case in [Case::ne39(), plant_sim::synthetic::ne39_tiled(3)] {
        let run = |solve: NetworkSolve| {
            let events = FaultSpec::table_ii(1).unwrap().events(&case, 1e-3).unwrap();
            let cfg = PlantConfig { model: MachineModel::TwoAxis, network_solve: solve, ..Default::default() };
            let mut plant = Plant::new(&case, cfg, events).unwrap();
            let u = vec![0.0; plant.n_generators()];
            for _ in 0..1500 {
                plant.step(&u).unwrap();
            }
            (plant.measurements(), plant.work())
        };
        let (a, _) = run(NetworkSolve::Dense);
        let (b, work) = run(NetworkSolve::Sparse);
        let worst = a.delta_rad.iter().zip(&b.delta_rad).map(|(x, y)| (x - y).abs()).fold(0.0, f64::max);
        let worst_e = a.eqp_pu.iter().zip(&b.eqp_pu).map(|(x, y)| (x - y).abs()).fold(0.0, f64::max);
        eprintln!(
            "{}: dense vs sparse after 1.5 s: angle {worst:.2e} rad, E'q {worst_e:.2e} pu; {:.1} saliency iterations per evaluation",
            case.name,
            work.saliency_iterations as f64 / work.rhs_calls as f64
        );
        assert!(worst < 1e-9 && worst_e < 1e-9, "{}: {worst} {worst_e}", case.name);
    }
}
