//! The readings of the paper offered as scenario keys (docs/experiments.md,
//! "Readings"): each changes what it should and nothing else.

use cosim::runner::{RunResult, run_in_process};
use cosim::scenario::Scenario;
use plant_sim::Case;

fn distributed(scenario: &str) -> Scenario {
    let mut s = Scenario::default();
    s.control.kind = "distributed".into();
    s.control.scenario = scenario.into();
    s.t_end_s = 2.0;
    s
}

fn run(s: &Scenario) -> RunResult {
    run_in_process(s, &Case::ne39()).unwrap()
}

const ACTIVATION_TICK: usize = 700;

/// The readings' defaults are the documented behaviour: spelling them out
/// changes nothing, and the resolved scenario file does not mention them.
#[test]
fn default_readings_are_todays_behaviour() {
    let mut s = distributed("B");
    let a = run(&s);
    s.control.dipfl_law = "eq28".into();
    s.control.b_actuators = "all".into();
    s.control.c_head_pa = "local".into();
    let b = run(&s);
    assert_eq!(a.omega_pu, b.omega_pu);
    assert_eq!(a.u_pu, b.u_pu);
    let text = Scenario::default().to_toml().unwrap();
    for k in ["dipfl_law", "b_actuators", "c_head_pa"] {
        assert!(!text.contains(k), "{k} in {text}");
    }
    let e = Scenario::from_toml("[control]\nb_actuators = \"some\"\n", "s.toml").unwrap_err().to_string();
    assert!(e.contains("control.b_actuators = 'some'"), "{e}");
    let e = Scenario::from_toml("[control]\nc_head_pa = \"remote\"\n", "s.toml").unwrap_err().to_string();
    assert!(e.contains("control.c_head_pa = 'remote'"), "{e}");
    let e = Scenario::from_toml("[control]\ndipfl_law = \"eq29\"\n", "s.toml").unwrap_err().to_string();
    assert!(e.contains("control.dipfl_law = 'eq29'"), "{e}");
}

/// Scenario B with only the heads actuating: every member's ESS input is
/// zero throughout, the heads' are not, and no reference links exist.
#[test]
fn b_heads_only_members_never_actuate() {
    let mut s = distributed("B");
    s.control.b_actuators = "heads".into();
    let r = run(&s);
    let heads = &r.areas.heads;
    for g in 0..r.gen_names.len() {
        let peak = r.u_pu[g].iter().fold(0.0f64, |m, u| m.max(u.abs()));
        if heads.contains(&g) {
            assert!(peak > 1e-3, "head {} never acted", r.gen_names[g]);
        } else {
            assert_eq!(peak, 0.0, "member {} acted", r.gen_names[g]);
        }
    }
    assert!(r.link_names.iter().all(|n| n.starts_with("meas:")), "{:?}", r.link_names);
    // Members report to their heads exactly as with every generator acting.
    let all = run(&distributed("B"));
    let meas: Vec<&String> = all.link_names.iter().filter(|n| n.starts_with("meas:")).collect();
    assert_eq!(meas, r.link_names.iter().collect::<Vec<_>>());
}

/// Scenario C with the heads' P_A communicated: cutting every link between
/// heads changes the heads' inputs; with the local reading the same cut
/// changes nothing at all (no law uses those links).
#[test]
fn c_communicated_heads_depend_on_the_head_links_and_local_ones_do_not() {
    let cut_head_links = |s: &mut Scenario, r: &RunResult| {
        let heads: Vec<&String> = r.areas.heads.iter().map(|&h| &r.gen_names[h]).collect();
        let between: Vec<String> = r
            .link_names
            .iter()
            .filter(|n| {
                let ends: Vec<&str> = n.split(':').nth(1).unwrap().split("->").collect();
                ends[0] != ends[1] && heads.iter().any(|h| *h == ends[0]) && heads.iter().any(|h| *h == ends[1])
            })
            .cloned()
            .collect();
        assert!(!between.is_empty());
        s.outage.push(cosim::scenario::Outage { links: between, from_s: 0.0, to_s: s.t_end_s });
    };
    for reading in ["local", "communicated"] {
        let mut s = distributed("C");
        s.control.c_head_pa = reading.into();
        let whole = run(&s);
        cut_head_links(&mut s, &whole);
        let cut = run(&s);
        let heads = whole.areas.heads.clone();
        for g in 0..whole.gen_names.len() {
            if reading == "local" {
                assert_eq!(whole.u_pu[g], cut.u_pu[g], "{reading}: {}", whole.gen_names[g]);
            } else if heads.contains(&g) {
                let k = ACTIVATION_TICK + 100;
                assert_ne!(whole.u_pu[g][k], cut.u_pu[g][k], "{reading}: head {}", whole.gen_names[g]);
            }
        }
        if reading == "communicated" {
            // Without the links between heads no head ever hears of the
            // other areas: they stay on the decentralized law.
            for &h in &heads {
                let central = cut.mode_changes.iter().any(|&(_, g, m)| g == h && m == cosim::runner::Mode::Central);
                assert!(!central, "head {} went central without the head links", cut.gen_names[h]);
                let went = whole.mode_changes.iter().any(|&(_, g, m)| g == h && m == cosim::runner::Mode::Central);
                assert!(went, "head {} never had every machine's state", whole.gen_names[h]);
            }
        }
    }
}

/// The feedback-linearized first level differs from eq. (28) by exactly
/// -P_A = Pe - Pm at the first control tick (same states until then), and
/// leaves scenario C's heads, which do not run DiPFL, alone at that tick.
#[test]
fn feedback_linearized_dipfl_adds_minus_the_accelerating_power() {
    let mut s = distributed("C");
    s.control.ess_fraction_of_rating = 100.0; // no saturation
    let eq28 = run(&s);
    s.control.dipfl_law = "feedback-linearized".into();
    let fl = run(&s);
    let k = ACTIVATION_TICK;
    assert_eq!(
        eq28.omega_pu.iter().map(|w| w[k]).collect::<Vec<_>>(),
        fl.omega_pu.iter().map(|w| w[k]).collect::<Vec<_>>()
    );
    for g in 0..fl.gen_names.len() {
        let pm = eq28.pe_pu[g][0]; // the pre-fault steady state: Pe = Pm
        let pa = pm - eq28.pe_pu[g][k];
        let d = fl.u_pu[g][k] - eq28.u_pu[g][k];
        if fl.areas.heads.contains(&g) {
            assert_eq!(d, 0.0, "head {}", fl.gen_names[g]);
        } else {
            assert!((d + pa).abs() < 1e-6, "{}: difference {d} vs -P_A {}", fl.gen_names[g], -pa);
            assert!(pa.abs() > 1e-4, "{}: P_A {pa} too small to tell", fl.gen_names[g]);
        }
    }
}
