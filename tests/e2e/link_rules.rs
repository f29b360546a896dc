//! Per-link channel rules (`[[link]]`): selection by name, pattern, kind,
//! area, generator or all; later rules override earlier ones key by key;
//! a rule that selects nothing, or selects in a form that is not one, is
//! refused naming it before anything runs; summary.json lists every link's
//! resolved model; the results are the same bytes in one process and
//! across processes.

use crate::common::*;
use cosim::runner::Setup;
use cosim::scenario::Scenario;
use plant_sim::Case;

fn setup_of(toml: &str) -> Result<Setup, String> {
    let s = Scenario::from_toml(toml, "s.toml").map_err(|e| e.to_string())?;
    Setup::new(&s, &Case::ne39()).map_err(|e| e.to_string())
}

fn model<'a>(setup: &'a Setup, link: &str) -> &'a cosim::scenario::Links {
    let i = setup.link_names.iter().position(|n| n == link).unwrap_or_else(|| panic!("no link {link}"));
    &setup.link_models[i]
}

#[test]
fn later_rules_override_earlier_ones_key_by_key() {
    let setup = setup_of(
        "[links]\ndelay_ms = 10.0\n\
         [[link]]\nselect = \"all\"\ndelay_ms = 50.0\n\
         [[link]]\nselect = \"meas:G3->*\"\nloss = 0.2\n\
         [[link]]\nselect = \"G3\"\ndelay_ms = 20.0\n\
         [[link]]\nselect = \"kind:cmd\"\nactuation_delay_ms = 7.0\n\
         [[link]]\nselect = \"area:1\"\njitter = \"uniform\"\njitter_ms = 1.0\n",
    )
    .unwrap();
    // G3's sensor link: every rule that picks it, in order.
    let g3 = model(&setup, "meas:G3->centre");
    assert_eq!((g3.delay_ms, g3.loss), (20.0, 0.2));
    // Another sensor link: only the first rule.
    let g5 = model(&setup, "meas:G5->centre");
    assert_eq!((g5.delay_ms, g5.loss), (50.0, 0.0));
    // Command links: their own key, and G3's by the generator rule.
    assert_eq!(model(&setup, "cmd:centre->G5").actuation_delay_ms, 7.0);
    assert_eq!(model(&setup, "cmd:centre->G3").delay_ms, 20.0);
    // The status link names no generator: only `all` picks it.
    assert_eq!(model(&setup, "status:plant->centre").delay_ms, 50.0);
    // Area 1's generators' links, and no other.
    let a1: Vec<String> = setup.areas.members[0].iter().map(|&g| setup.names[g].clone()).collect();
    for (name, m) in setup.link_names.iter().zip(&setup.link_models) {
        let touches = name.split([':', '-', '>']).any(|p| a1.iter().any(|g| g == p));
        assert_eq!(m.jitter == "uniform", touches, "{name}");
    }
    // The emulator's model is the resolved one (the constant part of the delay).
    let i = setup.link_names.iter().position(|n| n == "status:plant->centre").unwrap();
    assert!((setup.link_specs[i].delay.base_s - 0.050).abs() < 1e-12);
}

#[test]
fn rules_that_select_nothing_or_nothing_known_are_refused_by_name() {
    let e = setup_of("[[link]]\nselect = \"meas:G99*\"\ndelay_ms = 1.0\n").err().unwrap();
    assert!(e.contains("link[0].select = 'meas:G99*' selects no link of this scenario (links: meas:G1->centre"), "{e}");
    let e = setup_of("[[link]]\nselect = \"all\"\n[[link]]\nselect = \"area:9\"\nloss = 0.1\n").err().unwrap();
    assert!(e.contains("link[1].select = 'area:9': '9' is not an area of this scenario (1 to 4)"), "{e}");
    let e = setup_of("[[link]]\nselect = \"kind:video\"\n").err().unwrap();
    assert!(e.contains("kind 'video' is not one of meas, cmd, status, ref, relay"), "{e}");
    let e = setup_of("[[link]]\nselect = \"G3->centre\"\n").err().unwrap();
    assert!(e.contains("not a link name, a pattern with *, kind:K, area:N, a generator or all"), "{e}");
    let e = setup_of("[[link]]\nselect = \"all\"\nloss = 1.5\n").err().unwrap();
    assert!(e.contains("link[0].loss = 1.5 must be a probability in [0, 1]"), "{e}");
    let e = setup_of("[[link]]\nselect = \"\"\n").err().unwrap();
    assert!(e.contains("link[0].select = ''"), "{e}");
    let e = setup_of("[[link]]\nselect = \"all\"\nbandwidth_kbit = 5\n").err().unwrap();
    assert!(e.contains("bandwidth_kbit"), "{e}");
}

#[test]
fn rules_without_any_keep_the_scenario_and_its_digest() {
    let plain = Scenario::default();
    let text = plain.to_toml().unwrap();
    assert!(!text.contains("[[link]]"), "{text}");
    assert_eq!(Scenario::from_toml(&text, "s").unwrap().digest(), plain.digest());
    // A rule changes the digest (every participant must run the same links).
    let mut ruled = plain.clone();
    ruled.link_rules.push(cosim::scenario::LinkRule { select: "all".into(), loss: Some(0.1), ..Default::default() });
    assert_ne!(ruled.digest(), plain.digest());
    // And it survives the resolved scenario.toml.
    let back = Scenario::from_toml(&ruled.to_toml().unwrap(), "s").unwrap();
    assert_eq!(back.link_rules, ruled.link_rules);
}

#[test]
fn resolved_models_in_summary_and_the_same_bytes_across_runners() {
    let dir = scratch("link-rules");
    let sc = write_scenario(
        &dir,
        "rules.toml",
        "name = \"rules\"\nt_end_s = 1.5\n[links]\ndelay_ms = 10.0\n\
         [[link]]\nselect = \"meas:G3->centre\"\ndelay_ms = 40.0\nloss = 0.5\n\
         [[link]]\nselect = \"kind:cmd\"\nactuation_delay_ms = 30.0\n",
    );
    let (a, b) = (dir.join("in"), dir.join("mp"));
    run_ok(cosim().args(["run", "-q", "--in-process"]).arg(&sc).arg("--out").arg(&a));
    run_ok(cosim().args(["run", "-q"]).arg(&sc).arg("--out").arg(&b));
    for f in ["trajectory.csv", "links.csv"] {
        assert_eq!(std::fs::read(a.join(f)).unwrap(), std::fs::read(b.join(f)).unwrap(), "{f}");
    }
    let s = summary(&a);
    let models = s["link_models"].as_array().unwrap();
    assert_eq!(models.len(), 21);
    let g3 = models.iter().find(|m| m["link"] == "meas:G3->centre").unwrap();
    assert_eq!((g3["delay_ms"].as_f64(), g3["loss"].as_f64()), (Some(40.0), Some(0.5)));
    let g4 = models.iter().find(|m| m["link"] == "meas:G4->centre").unwrap();
    assert_eq!((g4["delay_ms"].as_f64(), g4["loss"].as_f64()), (Some(10.0), Some(0.0)));
    // G3's link lost about half its samples; G4's none (links.csv).
    let links = std::fs::read_to_string(a.join("links.csv")).unwrap();
    let row = |name: &str| -> Vec<u64> {
        let l = links.lines().find(|l| l.starts_with(&format!("{name},"))).unwrap();
        l.split(',').skip(1).take(10).map(|x| x.parse().unwrap()).collect()
    };
    let (g3, g4) = (row("meas:G3->centre"), row("meas:G4->centre"));
    assert!(g3[2] as f64 > 0.4 * g3[0] as f64 && (g3[2] as f64) < 0.6 * g3[0] as f64, "{g3:?}");
    assert_eq!(g4[2], 0, "{g4:?}");
}

#[test]
fn a_rule_that_selects_nothing_stops_the_run_before_anything_is_written() {
    let dir = scratch("link-rules-bad");
    let sc = write_scenario(&dir, "bad.toml", "t_end_s = 1.0\n[[link]]\nselect = \"ref:*\"\ndelay_ms = 5.0\n");
    let out = dir.join("out");
    let e = run_err(cosim().args(["run", "-q"]).arg(&sc).arg("--out").arg(&out));
    assert!(e.contains("link[0].select = 'ref:*' selects no link of this scenario"), "{e}");
    assert!(!out.exists(), "nothing may be written for a refused scenario");
}
