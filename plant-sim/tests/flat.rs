use plant_sim::{Case, MachineModel, Plant, PlantConfig};

fn flat_run(model: MachineModel) {
    let case = Case::ne39();
    let cfg = PlantConfig { model, ..Default::default() };
    let mut plant = Plant::new(&case, cfg, vec![]).unwrap();
    // Initial residual: the power flow is solved to 1e-10 pu, so every
    // derivative is at that level (rotor angles scale by omega_s = 377).
    let dx = plant.derivatives();
    let worst = dx.iter().fold(0.0_f64, |a, v| a.max(v.abs()));
    assert!(worst < 1e-7, "{model:?}: largest initial derivative {worst}");
    let u = vec![0.0; plant.n_generators()];
    let mut max_dev = 0.0_f64;
    for _ in 0..10_000 {
        plant.step(&u).unwrap();
        let m = plant.measurements();
        for w in &m.omega_pu {
            max_dev = max_dev.max((w - 1.0).abs());
        }
    }
    // 10 s undisturbed: the equilibrium must hold (speed deviation < 1e-8 pu).
    assert!(max_dev < 1e-8, "{model:?}: speed deviation {max_dev}");
}

#[test]
fn classical_flat_run() {
    flat_run(MachineModel::Classical);
}

#[test]
fn two_axis_flat_run() {
    flat_run(MachineModel::TwoAxis);
}
