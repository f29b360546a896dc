use plant_sim::events::tick_of;
use plant_sim::{Case, FaultSpec, MachineModel, Plant, PlantConfig};

#[test]
fn events_land_on_their_tick() {
    let case = Case::ne39();
    let events = FaultSpec::table_ii(1).unwrap().events(&case, 1e-3).unwrap();
    let mut plant = Plant::new(&case, PlantConfig::default(), events).unwrap();
    let u = vec![0.0; 10];
    let pe0 = plant.measurements().pe_pu;
    for _ in 0..499 {
        plant.step(&u).unwrap();
    }
    // Tick 499: still the pre-fault network (flat: Pe unchanged to 1e-9).
    let m = plant.measurements();
    assert_eq!(m.tick, 499);
    assert!(m.pe_pu.iter().zip(&pe0).all(|(a, b)| (a - b).abs() < 1e-9));
    plant.step(&u).unwrap();
    // Tick 500 = 0.5 s: the fault is on; G1's electrical power collapses near bus 17.
    let m = plant.measurements();
    assert_eq!(m.tick, 500);
    assert!(m.pe_pu.iter().zip(&pe0).any(|(a, b)| (a - b).abs() > 0.5));
    assert_eq!(plant.work().network_reductions, 2);
    for _ in 0..100 {
        plant.step(&u).unwrap();
    }
    // Tick 600: cleared and tripped, one reduction for both events.
    assert_eq!(plant.work().network_reductions, 3);
    assert_eq!(plant.work().events_applied, 3);
}

#[test]
fn event_times_must_be_on_step_boundaries() {
    assert_eq!(tick_of(0.5, 1e-3, "t").unwrap(), 500);
    assert_eq!(tick_of(0.6, 1e-3, "t").unwrap(), 600);
    let e = tick_of(0.5005, 1e-3, "fault time").unwrap_err().to_string();
    assert!(e.contains("fault time") && e.contains("not a multiple"), "{e}");
    assert!(tick_of(-1.0, 1e-3, "t").is_err());
    assert!(tick_of(f64::NAN, 1e-3, "t").is_err());
}

#[test]
fn ess_input_is_limited_by_capacity_and_enters_the_swing_equation() {
    let case = Case::ne39();
    let cfg =
        PlantConfig { model: MachineModel::Classical, ess_capacity_pu: Some(vec![0.5; 10]), ..Default::default() };
    let mut plant = Plant::new(&case, cfg, vec![]).unwrap();
    let mut u = vec![0.0; 10];
    u[1] = 3.0; // above C = 0.5: applied as 0.5 (eq. 24)
    u[2] = -0.2; // inside the limit: applied as is
    u[3] = -7.0; // below -C: applied as -0.5
    plant.step(&u).unwrap();
    assert_eq!(plant.u_applied_pu()[1..4], [0.5, -0.2, -0.5]);
    // Eq. 23: d omega/dt = u / (2H) at equilibrium. One 1 ms step of G2
    // (H = 30.3 s on the system base) gains 0.5/(60.6) * 1e-3 pu, up to
    // the O(dt^2) change of Pe as the angle starts to move (< 1e-4 relative).
    let m = plant.measurements();
    let expect = 0.5 / (2.0 * 30.3) * 1e-3;
    let got = m.omega_pu[1] - 1.0;
    assert!((got - expect).abs() / expect < 1e-3, "{got} vs {expect}");
    let mut bad = vec![0.0; 10];
    bad[4] = f64::NAN;
    let e = plant.step(&bad).unwrap_err().to_string();
    assert!(e.contains("G5") && e.contains("ESS command"), "{e}");
}

#[test]
fn default_ess_capacity_is_half_the_rating() {
    let case = Case::ne39();
    let plant = Plant::new(&case, PlantConfig::default(), vec![]).unwrap();
    // G2 is rated 560 MVA: 0.5 * 5.6 pu.
    assert!((plant.ess_capacity_pu()[1] - 2.8).abs() < 1e-12);
}

/// A finite store: a unit delivers what it holds and absorbs the room it
/// has left, then stops; the energy balance holds tick by tick.
#[test]
fn ess_energy_limit_empties_and_fills_the_store() {
    let case = Case::ne39();
    let tick_s = 1e-3;
    // 0.5 pu for 10 ms holds 5e-3 pu s; starting half full, 2.5e-3 pu s.
    let cfg = PlantConfig {
        model: MachineModel::Classical,
        tick_s,
        ess_capacity_pu: Some(vec![0.5; 10]),
        ess_energy_pu_s: Some(vec![5e-3; 10]),
        ess_initial_soc: 0.5,
        ..Default::default()
    };
    let mut plant = Plant::new(&case, cfg, vec![]).unwrap();
    let mut u = vec![0.0; 10];
    u[0] = 1.0; // delivers at the power limit until empty
    u[1] = -1.0; // absorbs at the power limit until full
    let mut delivered = 0.0;
    let mut absorbed = 0.0;
    for _ in 0..20 {
        let before = plant.ess_stored_pu_s().to_vec();
        plant.step(&u).unwrap();
        let a = plant.u_applied_pu();
        assert!(a[0] >= 0.0 && a[0] <= 0.5 && a[1] <= 0.0 && a[1] >= -0.5);
        for g in [0, 1] {
            let after = plant.ess_stored_pu_s()[g];
            assert!((before[g] - a[g] * tick_s - after).abs() < 1e-15, "energy balance of G{}", g + 1);
            assert!((0.0..=5e-3).contains(&after));
        }
        delivered += a[0] * tick_s;
        absorbed -= a[1] * tick_s;
    }
    // 2.5e-3 pu s each way: five ticks at 0.5 pu, then nothing.
    assert!((delivered - 2.5e-3).abs() < 1e-15, "{delivered}");
    assert!((absorbed - 2.5e-3).abs() < 1e-15, "{absorbed}");
    assert_eq!(plant.u_applied_pu()[0], 0.0);
    assert_eq!(plant.u_applied_pu()[1], 0.0);
    assert!(plant.ess_stored_pu_s()[0].abs() < 1e-15);
    assert!((plant.ess_stored_pu_s()[1] - 5e-3).abs() < 1e-15);
    // A unit without commands keeps its charge; unlimited stores stay so.
    assert_eq!(plant.ess_stored_pu_s()[2], 2.5e-3);
    let plain = Plant::new(&case, PlantConfig::default(), vec![]).unwrap();
    assert!(plain.ess_stored_pu_s().iter().all(|e| e.is_infinite()));
    // Bad values are refused by name.
    for (energy, soc) in [(vec![-1.0; 10], 0.5), (vec![1.0; 10], 1.5), (vec![1.0; 3], 0.5)] {
        let cfg = PlantConfig { ess_energy_pu_s: Some(energy), ess_initial_soc: soc, ..Default::default() };
        let e = Plant::new(&case, cfg, vec![]).err().expect("refused").to_string();
        assert!(e.contains("ess"), "{e}");
    }
}

/// The model a central controller keeps of the network (a `Plant` told of
/// the events by status messages, `set_topology`) sees every study event
/// kind as the plant does: after a generator trip, a load step and a shunt
/// switched, its electrical powers at the plant's own state equal the
/// plant's, the tripped machine's 0.
#[test]
fn a_controllers_model_follows_every_event_kind() {
    use plant_sim::events::{Event, EventKind};
    let case = Case::ne39();
    let kinds = vec![
        EventKind::TripGenerator { name: "G5".into() },
        EventKind::LoadStep { bus: 16, factor: 0.9 },
        EventKind::ShuntStep { bus: 4, mvar: 50.0 },
    ];
    let events: Vec<Event> =
        kinds.iter().enumerate().map(|(i, k)| Event { tick: 100 + 10 * i as u64, kind: k.clone() }).collect();
    let mut plant = Plant::new(&case, PlantConfig::default(), events).unwrap();
    let mut model = Plant::new(&case, PlantConfig::default(), vec![]).unwrap();
    let u = vec![0.0; 10];
    for _ in 0..200 {
        plant.step(&u).unwrap();
    }
    model.set_topology(&kinds).unwrap();
    let x = plant.state().to_vec();
    let mut pe = vec![0.0; 10];
    model.electrical_power_pu(&x, &mut pe);
    let want = plant.measurements().pe_pu;
    for g in 0..10 {
        assert!((pe[g] - want[g]).abs() < 1e-12, "G{}: model {} plant {}", g + 1, pe[g], want[g]);
    }
    assert_eq!(pe[4], 0.0, "the tripped G5 delivers nothing in the model");
}
