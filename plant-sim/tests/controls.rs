//! Exciters and governors on the plant: a flat start stays flat, the
//! controls act the way their physics says after a fault, and bad data is
//! refused by name.
use plant_sim::controls::{Exciter, Governor, Preset};
use plant_sim::{Case, FaultSpec, MachineModel, Plant, PlantConfig};

fn config(preset: Preset, case: &Case) -> PlantConfig {
    PlantConfig { model: MachineModel::TwoAxis, controls: preset.controls(case), ..Default::default() }
}

/// 10 s undisturbed with every NE-39 control: every derivative is at the
/// power flow's residual at t = 0 and the speed deviation stays below 1e-8 pu.
/// A flat start stays flat: every initial derivative below 1e-7, and the
/// speeds within 1e-8 pu of 1 over 10 s at 1 ms (`label` names the case).
pub(crate) fn assert_stays_flat(plant: &mut Plant, label: &str) {
    let worst = plant.derivatives().iter().fold(0.0_f64, |a, v| a.max(v.abs()));
    assert!(worst < 1e-7, "{label}: largest initial derivative {worst}");
    let u = vec![0.0; plant.n_generators()];
    let mut max_dev = 0.0_f64;
    for _ in 0..10_000 {
        plant.step(&u).unwrap();
        max_dev = plant.measurements().omega_pu.iter().fold(max_dev, |a, w| a.max((w - 1.0).abs()));
    }
    assert!(max_dev < 1e-8, "{label}: speed deviation {max_dev}");
}

#[test]
fn flat_start_with_controls_stays_flat() {
    let case = Case::ne39();
    for preset in [Preset::Ne39, Preset::Ne39Exciters, Preset::Ne39Governors] {
        let mut plant = Plant::new(&case, config(preset, &case), vec![]).unwrap();
        assert!(plant.has_controls());
        let dx = plant.derivatives();
        let worst = dx.iter().fold(0.0_f64, |a, v| a.max(v.abs()));
        assert!(worst < 1e-7, "{preset:?}: largest initial derivative {worst}");
        let u = vec![0.0; 10];
        let efd0: Vec<f64> = (0..10).map(|g| plant.efd_pm(g).0).collect();
        let mut max_dev = 0.0_f64;
        let mut max_defd = 0.0_f64;
        for _ in 0..10_000 {
            plant.step(&u).unwrap();
            let m = plant.measurements();
            max_dev = m.omega_pu.iter().fold(max_dev, |a, w| a.max((w - 1.0).abs()));
            max_defd = m.efd_pu.iter().zip(&efd0).fold(max_defd, |a, (e, e0)| a.max((e - e0).abs()));
        }
        assert!(max_dev < 1e-8, "{preset:?}: speed deviation {max_dev}");
        assert!(max_defd < 1e-6, "{preset:?}: field voltage moved by {max_defd}");
    }
}

/// Through Table II fault 1 (bus 17, cleared by tripping 16-17): without
/// governors the system's frequency keeps drifting away; with TGOV1 on every
/// machine it is pulled back towards synchronous speed (droop leaves a
/// small offset). Exciters raise the field of machines near the fault
/// while it is on.
#[test]
fn governors_and_exciters_act_after_a_fault() {
    let case = Case::ne39();
    let run = |preset: Preset| {
        let events = FaultSpec::table_ii(1).unwrap().events(&case, 1e-3).unwrap();
        let mut plant = Plant::new(&case, config(preset, &case), events).unwrap();
        let u = vec![0.0; 10];
        let mut efd_peak = [0.0_f64; 10];
        let mut pm_change = 0.0_f64;
        let pm0: Vec<f64> = plant.measurements().pm_pu;
        for _ in 0..10_000 {
            plant.step(&u).unwrap();
            let m = plant.measurements();
            for g in 0..10 {
                efd_peak[g] = efd_peak[g].max(m.efd_pu[g]);
                pm_change = pm_change.max((m.pm_pu[g] - pm0[g]).abs());
            }
        }
        let m = plant.measurements();
        let h: Vec<f64> = (0..10).map(|g| case.generator[g].h_s * case.generator[g].mbase_mva).collect();
        let coi = m.omega_pu.iter().zip(&h).map(|(w, h)| w * h).sum::<f64>() / h.iter().sum::<f64>();
        let efd0: Vec<f64> = Plant::new(&case, config(preset, &case), vec![]).unwrap().measurements().efd_pu;
        let rise = efd_peak.iter().zip(&efd0).fold(0.0_f64, |a, (p, e)| a.max(p - e));
        (coi - 1.0, rise, pm_change)
    };
    let (none_dev, none_rise, none_pm) = run(Preset::None);
    let (gov_dev, _, gov_pm) = run(Preset::Ne39Governors);
    let (_, exc_rise, _) = run(Preset::Ne39Exciters);
    assert_eq!((none_rise, none_pm), (0.0, 0.0), "constant Efd and Pm without controls");
    assert!(gov_pm > 1e-3, "the governors moved Pm by {gov_pm}");
    assert!(
        gov_dev.abs() < 0.5 * none_dev.abs(),
        "COI speed deviation at 10 s: {gov_dev} with governors, {none_dev} without"
    );
    assert!(exc_rise > 0.1, "the exciters raised Efd by {exc_rise} pu at most");
}

/// Bad control data is refused naming the generator, the model and the field.
#[test]
fn bad_control_data_is_refused_by_name() {
    let case = Case::ne39();
    let mut cfg = config(Preset::Ne39, &case);
    if let (_, Exciter::Ieeet1(e)) = &mut cfg.controls.exciters[0] {
        e.ta_s = -0.1;
    }
    let e = Plant::new(&case, cfg, vec![]).err().unwrap().to_string();
    assert!(e.contains("IEEET1") && e.contains("TA") && e.contains("must not be negative"), "{e}");
    let mut cfg = config(Preset::Ne39Governors, &case);
    {
        let (_, Governor::Tgov1(t)) = &mut cfg.controls.governors[3] else {
            panic!("the NE-39 preset has TGOV1 governors")
        };
        t.vmin_pu = 2.0;
    }
    let e = Plant::new(&case, cfg, vec![]).err().unwrap().to_string();
    assert!(e.contains("TGOV1") && e.contains("VMAX") && e.contains(&case.generator[3].name), "{e}");
    // An exciter on a classical machine has nothing to drive.
    let cfg = PlantConfig {
        model: MachineModel::Classical,
        controls: Preset::Ne39Exciters.controls(&case),
        ..Default::default()
    };
    let e = Plant::new(&case, cfg, vec![]).err().unwrap().to_string();
    assert!(e.contains("two-axis"), "{e}");
    // A governor whose gate limit is below the unit's initial output.
    let mut cfg = config(Preset::Ne39Governors, &case);
    {
        let (_, Governor::Tgov1(t)) = &mut cfg.controls.governors[0] else {
            panic!("the NE-39 preset has TGOV1 governors")
        };
        t.vmax_pu = 1e-3;
    }
    let e = Plant::new(&case, cfg, vec![]).err().unwrap().to_string();
    assert!(e.contains("initial mechanical power"), "{e}");
}

/// GENROU (`MachineModel::Dyr` on DYR GENROU records), with and without
/// saturation, with and without the NE-39 exciters and governors: a flat
/// start stays flat for 10 s and every initial derivative is at the power
/// flow's residual.
#[test]
fn genrou_flat_start_stays_flat() {
    use plant_sim::psse::read_case;
    let raw = include_str!("data/ne39.raw");
    let plain = include_str!("data/ne39_genrou.dyr");
    // S(1.0) = 0.1, S(1.2) = 0.4 on every GENROU record (fields 16, 17).
    let saturated = plain.replace(" 0.0 0.0 /", " 0.1 0.4 /");
    assert_ne!(plain, saturated);
    for (dyr, preset) in [(plain, Preset::None), (saturated.as_str(), Preset::None), (saturated.as_str(), Preset::Ne39)]
    {
        let (case, _) = read_case(raw, "ne39.raw", dyr, "g.dyr").unwrap();
        let cfg = PlantConfig { model: MachineModel::Dyr, controls: preset.controls(&case), ..Default::default() };
        let mut plant = Plant::new(&case, cfg, vec![]).unwrap();
        assert_eq!((0..10).filter(|&g| plant.model_of(g) == "genrou").count(), 9);
        assert_eq!(plant.model_of(9), "gensal", "G10 is GENSAL");
        assert_stays_flat(&mut plant, &format!("{preset:?}"));
    }
}

/// GAST on four machines (ne39_gast.dyr, reference/andes_controls.py), the
/// rest TGOV1, with GENROU and IEEET1: a flat start stays flat; after
/// Table II fault 1 G7's GAST runs into its temperature limit (its
/// demand exceeds AT + KT (AT - x3)), so its output stays below what the
/// same governor without the limit gives.
#[test]
fn gast_flat_start_stays_flat_and_its_temperature_limit_acts() {
    use plant_sim::psse::read_case;
    let raw = include_str!("data/ne39.raw");
    let dyr = include_str!("data/ne39_gast.dyr");
    let run = |dyr: &str, fault: bool| {
        let (case, _) = read_case(raw, "ne39.raw", dyr, "g.dyr").unwrap();
        let controls = Preset::Dyr.controls_checked(&case).unwrap();
        let gast = controls.governors.iter().filter(|(_, g)| matches!(g, Governor::Gast(_))).count();
        assert_eq!(gast, 4);
        let events = if fault { FaultSpec::table_ii(1).unwrap().events(&case, 1e-3).unwrap() } else { vec![] };
        let cfg = PlantConfig { model: MachineModel::Dyr, controls, ..Default::default() };
        let mut plant = Plant::new(&case, cfg, events).unwrap();
        if !fault {
            let worst = plant.derivatives().iter().fold(0.0_f64, |a, v| a.max(v.abs()));
            assert!(worst < 1e-7, "largest initial derivative {worst}");
        }
        let u = vec![0.0; 10];
        let (mut max_dev, mut pm_g7) = (0.0_f64, Vec::new());
        for _ in 0..5_000 {
            plant.step(&u).unwrap();
            let m = plant.measurements();
            max_dev = m.omega_pu.iter().fold(max_dev, |a, w| a.max((w - 1.0).abs()));
            pm_g7.push(m.pm_pu[6]);
        }
        (max_dev, pm_g7)
    };
    let (flat, _) = run(dyr, false);
    assert!(flat < 1e-8, "speed deviation {flat}");
    let (_, limited) = run(dyr, true);
    let (_, free) = run(&dyr.replace("3.0 0.71 2.0", "3.0 5.0 2.0"), true);
    let (lim_max, free_max) =
        (limited.iter().fold(f64::MIN, |a, &b| a.max(b)), free.iter().fold(f64::MIN, |a, &b| a.max(b)));
    assert!(lim_max < free_max - 1e-4, "limited peak {lim_max}, free peak {free_max}");
}

/// SCRX (ne39_genrou.dyr with an SCRX on G2..G9, K = 100, TE = 0.05 s):
/// bus fed and solid fed, a flat start stays flat; through Table II fault 1
/// (bus 17) the bus-fed bridges lose ceiling with their terminal voltage,
/// so during the fault the machines near it (G4..G7) get less field
/// voltage than from solid-fed bridges with the same data.
#[test]
fn scrx_flat_start_and_bus_fed_ceiling_drops_in_a_fault() {
    use plant_sim::psse::read_case;
    let raw = include_str!("data/ne39.raw");
    let base = include_str!("data/ne39_genrou.dyr");
    let run = |cswitch: u8, fault: bool| {
        let mut dyr = base.to_string();
        for bus in 31..=38 {
            dyr.push_str(&format!("{bus} 'SCRX' 1 0.1 10.0 100.0 0.05 -5.0 6.0 {cswitch} 10.0 /\n"));
        }
        let (case, _) = read_case(raw, "ne39.raw", &dyr, "scrx.dyr").unwrap();
        let controls = Preset::Dyr.controls_checked(&case).unwrap();
        assert_eq!(controls.exciters.iter().filter(|(_, e)| e.name() == "SCRX").count(), 8);
        let events = if fault { FaultSpec::table_ii(1).unwrap().events(&case, 1e-3).unwrap() } else { vec![] };
        let cfg = PlantConfig { model: MachineModel::Dyr, controls, ..Default::default() };
        let mut plant = Plant::new(&case, cfg, events).unwrap();
        let worst = plant.derivatives().iter().fold(0.0_f64, |a, v| a.max(v.abs()));
        assert!(worst < 1e-7, "CSWITCH {cswitch}: largest initial derivative {worst}");
        let u = vec![0.0; 10];
        let (mut max_dev, mut efd_mid_fault) = (0.0_f64, vec![]);
        for k in 1..=if fault { 700 } else { 10_000 } {
            plant.step(&u).unwrap();
            let m = plant.measurements();
            max_dev = m.omega_pu.iter().fold(max_dev, |a, w| a.max((w - 1.0).abs()));
            if k == 550 {
                efd_mid_fault = m.efd_pu.clone();
            }
        }
        (max_dev, efd_mid_fault)
    };
    for cswitch in [0, 1] {
        let (dev, _) = run(cswitch, false);
        assert!(dev < 1e-8, "CSWITCH {cswitch}: speed deviation {dev}");
    }
    let (_, bus_fed) = run(0, true);
    let (_, solid) = run(1, true);
    for g in 3..=6 {
        assert!(bus_fed[g] < solid[g] - 0.05, "G{}: bus fed {} solid fed {}", g + 1, bus_fed[g], solid[g]);
    }
}

/// ST2CUT on G2..G9 (ne39_st2cut.dyr, reference/andes_controls.py
/// st2cut: two speed inputs) with GENROU, IEEET1 and TGOV1: a flat start
/// stays flat, and after Table II fault 1 the stabilizers act (their
/// output leaves 0).
#[test]
fn st2cut_flat_start_stays_flat_and_acts_after_a_fault() {
    use plant_sim::psse::read_case;
    let (case, _) =
        read_case(include_str!("data/ne39.raw"), "ne39.raw", include_str!("data/ne39_st2cut.dyr"), "s.dyr").unwrap();
    let controls = Preset::Dyr.controls_checked(&case).unwrap();
    assert_eq!(controls.stabilizers.iter().filter(|(_, p)| p.name() == "ST2CUT").count(), 8);
    for fault in [false, true] {
        let events = if fault { FaultSpec::table_ii(1).unwrap().events(&case, 1e-3).unwrap() } else { vec![] };
        let cfg = PlantConfig { model: MachineModel::Dyr, controls: controls.clone(), ..Default::default() };
        let mut plant = Plant::new(&case, cfg, events).unwrap();
        let efd0: Vec<f64> = (0..10).map(|g| plant.efd_pm(g).0).collect();
        if !fault {
            let worst = plant.derivatives().iter().fold(0.0_f64, |a, v| a.max(v.abs()));
            assert!(worst < 1e-7, "largest initial derivative {worst}");
        }
        let u = vec![0.0; 10];
        let mut max_dev = 0.0_f64;
        for _ in 0..if fault { 2_000 } else { 10_000 } {
            plant.step(&u).unwrap();
            max_dev = plant.measurements().omega_pu.iter().fold(max_dev, |a, w| a.max((w - 1.0).abs()));
        }
        if fault {
            assert!(max_dev > 1e-3, "the fault did not move the speeds");
            let moved = (1..9).filter(|&g| (plant.efd_pm(g).0 - efd0[g]).abs() > 1e-3).count();
            assert_eq!(moved, 8);
        } else {
            assert!(max_dev < 1e-8, "speed deviation {max_dev}");
        }
    }
}

/// The case of EXST1, ESST1A, ESST3A, IEEEG1 and HYGOV
/// (ne39_static.dyr, reference/andes_controls.py static) with GENROU: a
/// flat start stays flat (every derivative below 1e-7 at t = 0, speeds
/// within 1e-8 pu for 10 s), with ESST1A's field current limiter already
/// acting on G5 (its Ifd0 is above ILR).
#[test]
fn static_exciters_and_ieeeg1_hygov_flat_start_stays_flat() {
    use plant_sim::psse::read_case;
    let (case, _) =
        read_case(include_str!("data/ne39.raw"), "ne39.raw", include_str!("data/ne39_static.dyr"), "s.dyr").unwrap();
    let controls = Preset::Dyr.controls_checked(&case).unwrap();
    let names: Vec<&str> = controls.exciters.iter().map(|(_, e)| e.name()).collect();
    assert_eq!(names, ["EXST1", "EXST1", "ESST1A", "ESST1A", "ESST3A", "ESST3A", "IEEET1", "IEEET1"]);
    let govs: Vec<&str> = controls.governors.iter().map(|(_, g)| g.name()).collect();
    assert_eq!(govs.iter().filter(|n| **n == "IEEEG1").count(), 5);
    assert_eq!(govs.iter().filter(|n| **n == "HYGOV").count(), 2);
    let cfg = PlantConfig { model: MachineModel::Dyr, controls, ..Default::default() };
    let mut plant = Plant::new(&case, cfg, vec![]).unwrap();
    assert_stays_flat(&mut plant, "ne39_static.dyr");
}

/// EXDC2 records run as ESDC2A's blocks (the same data and limits times
/// Vt): the ESDC2A case with its records renamed gives the same
/// trajectory, step for step, under its own name.
#[test]
fn exdc2_runs_as_esdc2a() {
    use plant_sim::psse::read_case;
    let raw = include_str!("data/ne39.raw");
    let esdc2a = include_str!("data/ne39_esdc2a.dyr");
    let exdc2 = esdc2a.replace("'ESDC2A'", "'EXDC2'");
    assert_ne!(esdc2a, exdc2);
    let run = |dyr: &str, name: &str| {
        let (case, _) = read_case(raw, "ne39.raw", dyr, "d.dyr").unwrap();
        let controls = Preset::Dyr.controls_checked(&case).unwrap();
        assert!(controls.exciters.iter().all(|(_, e)| e.name() == name));
        let events = FaultSpec::table_ii(1).unwrap().events(&case, 1e-3).unwrap();
        let mut plant =
            Plant::new(&case, PlantConfig { model: MachineModel::Dyr, controls, ..Default::default() }, events)
                .unwrap();
        let u = vec![0.0; 10];
        (0..2000)
            .map(|_| {
                plant.step(&u).unwrap();
                plant.measurements().delta_rad
            })
            .collect::<Vec<_>>()
    };
    assert_eq!(run(esdc2a, "ESDC2A"), run(&exdc2, "EXDC2"));
}

/// Stabilizer inputs 2 (bus frequency deviation) and 6 (dVt/dt): the
/// stabilizer case (ne39_pss.dyr) with IEEEST inputs 2 on G2..G5 and 6 on
/// G6, G7 (with a small negative KS there: the speed-tuned gains make a
/// voltage-derivative input unstable): a flat start stays flat for 10 s;
/// through Table II fault 1 the field voltages differ from the same case
/// with input 1 everywhere, and the run stays stable.
#[test]
fn stabilizer_inputs_2_and_6_flat_start_and_act() {
    use plant_sim::psse::read_case;
    let raw = include_str!("data/ne39.raw");
    let base = include_str!("data/ne39_pss.dyr");
    let mut mixed = String::new();
    for line in base.lines() {
        let mode = match line.split_whitespace().next() {
            Some("31" | "32" | "33" | "34") => "2",
            Some("35" | "36") => "6",
            _ => "1",
        };
        let mut rec = line.to_string();
        if rec.contains("'IEEEST' 1 1 ") {
            rec = rec.replacen("'IEEEST' 1 1 ", &format!("'IEEEST' 1 {mode} "), 1);
        }
        if mode == "6" {
            // The speed-tuned gains would make a voltage-derivative input
            // unstable: a small negative KS for these two.
            rec = rec.replace(" 10.0 10.0 4.0 ", " 10.0 10.0 -0.02 ").replace(" 10.0 10.0 7.5 ", " 10.0 10.0 -0.02 ");
        }
        mixed.push_str(&rec);
        mixed.push('\n');
    }
    assert_eq!(mixed.matches("'IEEEST' 1 2 ").count(), 4);
    assert_eq!(mixed.matches("'IEEEST' 1 6 ").count(), 2);
    assert_eq!(mixed.matches(" -0.02 0.2 -0.2 ").count(), 2);
    let run = |dyr: &str, fault: bool| {
        let (case, _) = read_case(raw, "ne39.raw", dyr, "p.dyr").unwrap();
        let controls = Preset::Dyr.controls_checked(&case).unwrap();
        let events = if fault { FaultSpec::table_ii(1).unwrap().events(&case, 1e-3).unwrap() } else { vec![] };
        let cfg = PlantConfig { model: MachineModel::Dyr, controls, substeps: 4, ..Default::default() };
        let mut plant = Plant::new(&case, cfg, events).unwrap();
        if !fault {
            let worst = plant.derivatives().iter().fold(0.0_f64, |a, v| a.max(v.abs()));
            assert!(worst < 1e-7, "largest initial derivative {worst}");
        }
        let u = vec![0.0; 10];
        let (mut max_dev, mut efd) = (0.0_f64, Vec::new());
        for _ in 0..10_000 {
            plant.step(&u).unwrap();
            let m = plant.measurements();
            max_dev = m.omega_pu.iter().fold(max_dev, |a, w| a.max((w - 1.0).abs()));
            efd.push(m.efd_pu.clone());
        }
        (max_dev, efd)
    };
    let (flat, _) = run(&mixed, false);
    assert!(flat < 1e-8, "speed deviation {flat}");
    let (dev2, efd2) = run(&mixed, true);
    let (_, efd1) = run(base, true);
    assert!(dev2 < 0.05, "stable: largest speed deviation {dev2}");
    let gap = efd1.iter().zip(&efd2).fold(0.0_f64, |a, (x, y)| (1..7).fold(a, |a, g| a.max((x[g] - y[g]).abs())));
    assert!(gap > 1e-3, "the inputs changed the field voltages by {gap} pu at most");
}

/// ieee14 with and without ANDES's IEEEVC record (RC = 0, XC = 0.06 on the
/// unit at bus 8) through a fault at bus 4: with XC = 0 the compensator is
/// the plain terminal voltage, so the run equals ieee14.dyr's bit for bit;
/// with the file's XC the unit's exciter regulates |Vt + j XC It| and the
/// unit at bus 8 answers the fault with a different field voltage. (ANDES 2.0.0 cannot be
/// the reference here: it fails to initialise its own ieee14_ieeevc case,
/// "v ESST3A 5, mismatch 0.005", its exciter starting from the
/// uncompensated voltage; docs/psse.md.)
#[test]
fn ieeevc_compensates_the_sensed_voltage() {
    use plant_sim::events::{Event, EventKind};
    use plant_sim::psse::read_case;
    let raw = include_str!("data/ieee14.raw");
    let run = |dyr: &str| {
        let (case, _) = read_case(raw, "ieee14.raw", dyr, "ieee14.dyr").unwrap();
        let controls = Preset::Dyr.controls_checked(&case).unwrap();
        let n_comp = controls.compensators.len();
        let cfg = PlantConfig { model: MachineModel::Dyr, controls, ..Default::default() };
        let events = vec![
            Event { tick: 500, kind: EventKind::BusFault { bus: 4, r_pu: 0.0, x_pu: 1e-4 } },
            Event { tick: 600, kind: EventKind::ClearFault { bus: 4 } },
        ];
        let mut plant = Plant::new(&case, cfg, events).unwrap();
        let g8 = case.generator.iter().position(|g| g.bus == 8).unwrap();
        let u = vec![0.0; plant.n_generators()];
        let mut rows = Vec::new();
        for _ in 0..3000 {
            plant.step(&u).unwrap();
            let m = plant.measurements();
            rows.push((m.delta_rad.clone(), m.omega_pu.clone(), plant.efd_pm(g8).0));
        }
        (n_comp, rows)
    };
    let plain = run(include_str!("data/ieee14.dyr"));
    let vc_file = include_str!("data/ieee14_ieeevc.dyr");
    let neutral = run(&vc_file.replace("'IEEEVC' 1     0.0000      0.60000E-01", "'IEEEVC' 1     0.0000      0.0"));
    let compensated = run(vc_file);
    assert_eq!((plain.0, neutral.0, compensated.0), (0, 1, 1));
    assert!(plain.1 == neutral.1, "RC = XC = 0 must be the terminal voltage itself");
    // Both start from the power flow's Efd (only Vref absorbs the
    // compensation), then respond differently to the fault.
    assert_eq!(compensated.1[0].2.to_bits(), plain.1[0].2.to_bits());
    let moved = compensated.1.iter().zip(&plain.1).fold(0.0_f64, |a, (c, p)| a.max((c.2 - p.2).abs()));
    assert!(moved > 1e-3, "the compensator changed the bus-8 unit's field voltage by only {moved:.2e} pu");
}

/// NE-39 with EXAC1 on G2, G3, ESAC1A on G4, G5, ESST4B on G6, G7 (IEEET1
/// on G8, G9; reference/andes_controls.py ac) starts flat; with a PSS2A on
/// G2..G9 (IEEE 421.5-2005's sample PSS2A data: speed and electrical
/// power, M = 5, N = 1, KS1 = 20) it starts flat too, and through Table
/// II's fault 1 the stabilizers damp the rotor swings: the speed
/// deviations' energy (from the centre of inertia, 3 s to 10 s) falls as
/// the gain KS1 rises from 0 (no stabilizer) through 5 to the sample's 20.
#[test]
fn ac_exciters_and_pss2a_start_flat_and_damp() {
    use plant_sim::psse::read_case;
    let raw = include_str!("data/ne39.raw");
    let ac = include_str!("data/ne39_ac.dyr");
    let pss = |ks1: f64| -> String {
        [31, 32, 33, 34, 35, 36, 37, 38]
            .iter()
            .map(|b| {
                format!(
                    "{b} 'PSS2A' 1 1 0 3 0 5 1 10.0 10.0 0.0 10.0 0.0 10.0 1.13 1.0 0.3 0.15 {ks1} 0.16 0.02 0.16 0.02 0.2 -0.066 /\n"
                )
            })
            .collect()
    };
    let run = |dyr: &str, label: &str, fault: bool| {
        let (case, warnings) = read_case(raw, "ne39.raw", dyr, label).unwrap();
        assert!(!warnings.iter().any(|w| w.contains("not modelled")), "{warnings:?}");
        let controls = Preset::Dyr.controls_checked(&case).unwrap();
        let names: Vec<&str> = controls.exciters.iter().map(|(_, e)| e.name()).collect();
        assert_eq!(names, ["EXAC1", "EXAC1", "ESAC1A", "ESAC1A", "ESST4B", "ESST4B", "IEEET1", "IEEET1"]);
        let n_pss = controls.stabilizers.len();
        let cfg = PlantConfig { model: MachineModel::Dyr, controls, ..Default::default() };
        let events = if fault { FaultSpec::table_ii(1).unwrap().events(&case, 1e-3).unwrap() } else { vec![] };
        (n_pss, Plant::new(&case, cfg, events).unwrap())
    };
    let sample = format!("{ac}{}", pss(20.0));
    for (dyr, label) in [(ac, "ne39_ac.dyr"), (sample.as_str(), "ne39_ac + PSS2A")] {
        let (_, mut plant) = run(dyr, label, false);
        assert_stays_flat(&mut plant, label);
    }
    let energy = |dyr: &str| {
        let (n_pss, mut plant) = run(dyr, "fault", true);
        let u = vec![0.0; plant.n_generators()];
        let mut e = 0.0;
        for k in 0..10_000 {
            plant.step(&u).unwrap();
            if k >= 3000 {
                let m = plant.measurements();
                let coi = m.omega_pu.iter().sum::<f64>() / m.omega_pu.len() as f64;
                e += m.omega_pu.iter().map(|w| (w - coi).powi(2)).sum::<f64>();
            }
        }
        (n_pss, e)
    };
    let (bare, low, full) = (energy(ac), energy(&format!("{ac}{}", pss(5.0))), energy(&sample));
    assert_eq!((bare.0, low.0, full.0), (0, 8, 8));
    assert!(
        bare.1 > low.1 && low.1 > full.1,
        "swing energy without, KS1 = 5, 20: {:.3e}, {:.3e}, {:.3e}",
        bare.1,
        low.1,
        full.1
    );
}

/// docs/psse.md holds each declared model's constants table as the
/// declaration writes it (between `<!-- params:MODEL -->` and
/// `<!-- /params -->`): the page cannot drift from the reader.
#[test]
fn docs_tables_are_the_declarations() {
    let page = include_str!("../../docs/psse.md");
    for (model, params) in plant_sim::controls::declared_models() {
        let open = format!("<!-- params:{model} -->\n");
        let at = page.find(&open).unwrap_or_else(|| panic!("docs/psse.md has no table for {model}"));
        let rest = &page[at + open.len()..];
        let end = rest.find("<!-- /params -->").unwrap_or_else(|| panic!("{model}'s table is not closed"));
        let want = plant_sim::controls::params::table(params);
        assert_eq!(
            &rest[..end],
            want,
            "docs/psse.md's {model} table differs from its declaration; it should read:\n{want}"
        );
    }
}

/// NE-39 with GGOV1 (PSS/E's sample data, droop on the electrical power)
/// in place of TGOV1 on G3, G4 and G7 starts flat; through Table II's
/// fault 1 the units answer the speed swing with their mechanical power and
/// the run stays in synchronism.
#[test]
fn ggov1_starts_flat_and_answers_the_swing() {
    use plant_sim::psse::read_case;
    let ggov1 = "1 0 0.04 1.0 0.05 -0.05 10.0 2.0 0.0 1.0 1.0 0.15 0.5 1.5 0.2 0.1 0.0 0.0 3.0 2.0 0.67 1.0 0.0 0.1 -0.1 0.0 0.1 10.0 0.1 0.0 0.0 4.0 5.0 99.0 -99.0";
    let dyr: String = include_str!("data/ne39_controls.dyr")
        .lines()
        .map(|l| {
            let f: Vec<&str> = l.split_whitespace().collect();
            if f.len() > 2 && f[1] == "'TGOV1'" && ["32", "33", "36"].contains(&f[0]) {
                format!("{} 'GGOV1' 1 {ggov1} /\n", f[0])
            } else {
                format!("{l}\n")
            }
        })
        .collect();
    let (case, warnings) = read_case(include_str!("data/ne39.raw"), "ne39.raw", &dyr, "ggov1.dyr").unwrap();
    assert!(!warnings.iter().any(|w| w.contains("not modelled")), "{warnings:?}");
    let controls = Preset::Dyr.controls_checked(&case).unwrap();
    let ggov: Vec<usize> = controls.governors.iter().filter(|(_, g)| g.name() == "GGOV1").map(|(g, _)| *g).collect();
    assert_eq!(ggov.len(), 3);
    let cfg = PlantConfig { model: MachineModel::Dyr, controls: controls.clone(), ..Default::default() };
    let mut plant = Plant::new(&case, cfg, vec![]).unwrap();
    assert_stays_flat(&mut plant, "GGOV1");
    let cfg = PlantConfig { model: MachineModel::Dyr, controls, ..Default::default() };
    let events = FaultSpec::table_ii(1).unwrap().events(&case, 1e-3).unwrap();
    let mut plant = Plant::new(&case, cfg, events).unwrap();
    let pm0: Vec<f64> = ggov.iter().map(|&g| plant.efd_pm(g).1).collect();
    let u = vec![0.0; plant.n_generators()];
    let mut moved = 0.0_f64;
    let mut spread = 0.0_f64;
    for _ in 0..10_000 {
        plant.step(&u).unwrap();
        for (i, &g) in ggov.iter().enumerate() {
            moved = moved.max((plant.efd_pm(g).1 - pm0[i]).abs());
        }
        let m = plant.measurements();
        let (lo, hi) = m.delta_rad.iter().fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), &x| (a.min(x), b.max(x)));
        spread = spread.max(hi - lo);
    }
    assert!(moved > 1e-3, "GGOV1's mechanical power moved by only {moved:.2e} pu");
    assert!(spread < std::f64::consts::PI, "lost synchronism: angle spread {spread:.2} rad");
}
