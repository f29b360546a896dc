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

/// ANDES 2.0.0's shipped PSS/E cases, RAW and DYR as they ship (RAW v32;
/// zeros as PSS/E data uses them: docs/psse.md), every machine as its DYR
/// record says and with its exciters, governors and stabilizers: they
/// load, every dynamic record is modelled, and 5 s undisturbed stay flat.
#[test]
fn andes_shipped_psse_cases_load_and_stay_flat() {
    use plant_sim::controls::Preset;
    use plant_sim::psse::read_case;
    // (RAW name, RAW, DYR name, DYR, (exciters, governors, stabilizers))
    type Shipped = (&'static str, &'static str, &'static str, &'static str, (usize, usize, usize));
    let cases: [Shipped; 6] = [
        (
            "kundur.raw",
            include_str!("data/kundur.raw"),
            "kundur_full.dyr",
            include_str!("data/kundur_full.dyr"),
            (4, 4, 0),
        ),
        ("ieee14.raw", include_str!("data/ieee14.raw"), "ieee14.dyr", include_str!("data/ieee14.dyr"), (5, 5, 3)),
        ("wecc.raw", include_str!("data/wecc.raw"), "wecc_full.dyr", include_str!("data/wecc_full.dyr"), (29, 29, 29)),
        ("npcc.raw", include_str!("data/npcc.raw"), "npcc_full.dyr", include_str!("data/npcc_full.dyr"), (24, 29, 0)),
        // Nordic 44 (PSS/E 33 as exported by PSS/O): IEEET2, SCRX, SEXS;
        // HYGOV, IEESGO; STAB2A.
        ("N44_BC.raw", include_str!("data/N44_BC.raw"), "N44_BC.dyr", include_str!("data/N44_BC.dyr"), (80, 80, 53)),
        // ieee14 with an IEEEVC load compensator on the unit at bus 8.
        (
            "ieee14.raw",
            include_str!("data/ieee14.raw"),
            "ieee14_ieeevc.dyr",
            include_str!("data/ieee14_ieeevc.dyr"),
            (5, 5, 3),
        ),
    ];
    for (raw_name, raw, dyr_name, dyr, counts) in cases {
        let (case, warnings) = read_case(raw, raw_name, dyr, dyr_name).unwrap_or_else(|e| panic!("{dyr_name}: {e}"));
        let unmodelled: Vec<&String> = warnings.iter().filter(|w| w.contains("dynamic models not modelled")).collect();
        assert!(unmodelled.is_empty(), "{dyr_name}: {warnings:?}");
        let controls = Preset::Dyr.controls_checked(&case).unwrap();
        assert_eq!(controls.compensators.len(), usize::from(dyr_name == "ieee14_ieeevc.dyr"), "{dyr_name}");
        let n = (controls.exciters.len(), controls.governors.len(), controls.stabilizers.len());
        assert_eq!(n, counts, "{dyr_name}: exciters, governors, stabilizers");
        let cfg = PlantConfig { model: MachineModel::Dyr, controls, ..Default::default() };
        let mut plant = Plant::new(&case, cfg, vec![]).unwrap_or_else(|e| panic!("{dyr_name}: {e}"));
        let u = vec![0.0; plant.n_generators()];
        let mut max_dev = 0.0_f64;
        for _ in 0..5_000 {
            plant.step(&u).unwrap();
            for w in &plant.measurements().omega_pu {
                max_dev = max_dev.max((w - 1.0).abs());
            }
        }
        assert!(max_dev < 1e-8, "{dyr_name}: speed deviation {max_dev} pu in 5 s undisturbed");
    }
}
