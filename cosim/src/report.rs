//! Reporting a closed-loop run: summary.json, the notes printed after it,
//! its plots and the verdict in words (the in-process and the
//! multi-process runner report alike).

use crate::output::ResultsDir;
use crate::plot;
use cosim::runner::{RunResult, stability};
use cosim::scenario::Scenario;

pub fn summary(s: &Scenario, r: &RunResult, wall_s: f64) -> serde_json::Value {
    summary_with(s, r, wall_s, r.interrupted_at.is_none(), serde_json::json!({"mode": "in-process"}))
}

/// summary.json. An incomplete run (interrupted, or a participant failed)
/// has no verdict: `stable` and `synchronized` are null, unless it had
/// already lost synchronism or diverged, which no later tick can undo.
pub fn summary_with(
    s: &Scenario,
    r: &RunResult,
    wall_s: f64,
    complete: bool,
    runner: serde_json::Value,
) -> serde_json::Value {
    let st = stability(r, &r.h_s, s.stability.criteria());
    let names = &r.gen_names;
    let decided_unstable = st.lost_synchronism_at_s.is_some() || r.diverged.is_some();
    let mut sum = serde_json::json!({
        "provenance": cosim::provenance::provenance(Some(s.seed)),
        "complete": complete,
        "interrupted_at_s": r.interrupted_at.map(|k| k as f64 * r.tick_s),
        "scenario": s.name,
        "scenario_digest": s.digest(),
        "seed": s.seed,
        "case": s.case,
        "frequency_hz": r.frequency_hz,
        "model": s.model,
        "controls": s.controls,
        "control": s.control.kind,
        "distributed_scenario": (s.control.kind() == cosim::scenario::ControlKind::Distributed).then_some(&s.control.scenario),
        "events": r.events.iter().map(|(t, e)| serde_json::json!({"t_s": t, "event": e})).collect::<Vec<_>>(),
        "tripped_generators": names.iter().zip(&r.tripped_at).filter(|(_, t)| t.is_some()).map(|(n, t)| serde_json::json!({"gen": n, "t_s": t.map(|k| k as f64 * r.tick_s)})).collect::<Vec<_>>(),
        "diverged": r.diverged.as_ref().map(|(k, why)| serde_json::json!({"t_s": *k as f64 * r.tick_s, "why": why})),
        "t_max_star_s": r.t_max_star_s,
        "t_max_star_network": t_max_star_network(s),
        "t_max_star_pair": [names[r.t_max_star_pair.0].clone(), names[r.t_max_star_pair.1].clone()],
        "adaptive_switch_at_age_s": r.t_max_star_s - s.control.safety_margin_s,
        "areas": r.areas.members.iter().zip(&r.areas.heads).map(|(m, &h)| serde_json::json!({
            "head": names[h], "members": m.iter().map(|&g| names[g].clone()).collect::<Vec<_>>()
        })).collect::<Vec<_>>(),
        "mode_changes": r.mode_changes.iter().map(|(k, g, md)| serde_json::json!({
            "t_s": *k as f64 * r.tick_s, "gen": names[*g], "mode": md.name()
        })).collect::<Vec<_>>(),
        "storage": storage_summary(s, r),
        "links": r.link_names.len(),
        // Every link's channel model as resolved from [links] and its
        // [[link]] rules (docs/network-models.md).
        "link_models": r
            .link_names
            .iter()
            .zip(&r.link_models)
            .map(|(name, m)| {
                let mut v = serde_json::to_value(m).unwrap_or_default();
                if let Some(o) = v.as_object_mut() {
                    o.insert("link".into(), serde_json::Value::String(name.clone()));
                }
                v
            })
            .collect::<Vec<_>>(),
        // Every scheduled data-integrity attack, with the ticks it lasts
        // and the links it took in (docs/netem.md, "Attacks").
        "attacks": s.attacks.iter().zip(&r.attack_links).map(|(a, links)| {
            let tick = |t: f64| (t / r.tick_s).round() as u64;
            let mut v = serde_json::to_value(a).unwrap_or_default();
            if let Some(o) = v.as_object_mut() {
                o.insert("links".into(), serde_json::json!(links));
                o.insert("from_tick".into(), serde_json::json!(tick(a.from_s)));
                o.insert("to_tick".into(), serde_json::json!(tick(a.to_s)));
            }
            v
        }).collect::<Vec<_>>(),
        "power_flow": { "iterations": r.power_flow_iterations, "mismatch_pu": r.power_flow_mismatch_pu },
        "wall_time_s": wall_s,
        "runner": runner,
    });
    let keys = st.summary_keys(&s.stability.criteria(), names, r.frequency_hz, complete || decided_unstable);
    merge(&mut sum, keys);
    sum
}

/// Which network t^max* is of, and why `cosim analyze` of the built-in
/// NE-39 gives another value (it reads the network as Table III does).
fn t_max_star_network(s: &Scenario) -> String {
    use controllers::coupling::{PhysicalCoupling, delay_bounds, ne39_table_iii_case, smallest_bound};
    use controllers::em_wave::EmParams;
    let given = "the case's network as given (as `cosim analyze --as-given`)";
    if s.case != "ne39" {
        return given.to_string();
    }
    let case = ne39_table_iii_case();
    let table_iii = PhysicalCoupling::of_case(&case)
        .ok()
        .and_then(|pc| smallest_bound(&delay_bounds(&pc, &EmParams::paper(case.frequency_hz))));
    match table_iii {
        Some(b) => format!(
            "{given}; `cosim analyze` reads NE-39 as Table III does (6-31 tap on the bus-6 side, b(25-26) = 0.513; docs/coupling.md) and reports {:.4} s there",
            b.t_max_s
        ),
        None => given.to_string(),
    }
}

/// The plant's controls in a plot title: "no exciters or governors", or
/// which set ran.
pub fn plant_controls(controls: &str) -> String {
    match controls {
        "none" => "no exciters or governors".to_string(),
        "dyr" => "the DYR file's exciters, governors and stabilizers".to_string(),
        other => format!("{other} exciters and governors"),
    }
}

/// Adds `extra`'s keys to the object `into`.
pub fn merge(into: &mut serde_json::Value, extra: serde_json::Value) {
    if let (Some(a), serde_json::Value::Object(b)) = (into.as_object_mut(), extra) {
        a.extend(b);
    }
}

/// The storage's share of generation at the end above which a run is
/// said to end with storage carrying the load (a note, and
/// storage.carries_load_at_end in summary.json).
pub const STORAGE_SHARE_WARNING: f64 = 0.1;

/// Each generator's storage: its power and energy limits, the ticks its
/// input sat at the power limit (commands clamped), the energy it
/// delivered, its peak and state of charge, and the storage's share of
/// generation at the end.
fn storage_summary(s: &Scenario, r: &RunResult) -> serde_json::Value {
    let use_ = r.storage_use();
    let saturated: u64 = use_.iter().map(|x| x.saturated_ticks).sum();
    let share = r.storage_share_at_end();
    let energy_limit = if s.control.ess_energy_s.is_finite() {
        format!(
            "an energy capacity of {} s at the power limit (control.ess_energy_s), starting at a state of charge of {} (control.ess_initial_soc); a unit delivers at most what it holds and absorbs at most the room it has left",
            s.control.ess_energy_s, s.control.ess_initial_soc
        )
    } else {
        "no energy limit (as the paper; control.ess_energy_s = inf)".to_string()
    };
    let mwh = |e: f64| e * r.base_mva / 3600.0;
    serde_json::json!({
        "definition": format!(
            "each generator's energy storage: a power limit of {} x its rating (control.ess_fraction_of_rating) and {energy_limit}; commands beyond the limit are applied at it and counted in saturated_ticks; energy_pu_s is the integral of the applied input over the run (pu x s on the system base; negative: absorbed); share_of_generation_at_end is |sum of u| / sum of Pe at the last row",
            s.control.ess_fraction_of_rating
        ),
        "energy_limited": s.control.ess_energy_s.is_finite(),
        "saturated_ticks_total": saturated,
        "share_of_generation_at_end": share,
        "carries_load_at_end": share.map(|x| x > STORAGE_SHARE_WARNING),
        "share_warning_above": STORAGE_SHARE_WARNING,
        "per_generator": r.gen_names.iter().zip(&use_).enumerate().map(|(g, (n, u))| {
            let e = r.ess_energy_pu_s.get(g).copied().filter(|e| e.is_finite());
            serde_json::json!({
                "gen": n,
                "capacity_pu": r.ess_capacity_pu.get(g),
                "saturated_ticks": u.saturated_ticks,
                "energy_pu_s": u.energy_pu_s,
                "energy_mwh": mwh(u.energy_pu_s),
                "peak_pu": u.peak_pu,
                "energy_capacity_pu_s": e,
                "energy_capacity_mwh": e.map(mwh),
                "soc_final": u.soc_final,
                "soc_min": u.soc_min,
                "soc_max": u.soc_max,
                "empty_or_full_ticks": u.empty_or_full_ticks,
            })
        }).collect::<Vec<_>>(),
    })
}

/// Notes on the storage: commands clamped at the power limit, stores run
/// empty or full, and a run that ends with storage carrying the load.
pub fn note_saturation(r: &RunResult) {
    let use_ = r.storage_use();
    let hit: Vec<String> = r
        .gen_names
        .iter()
        .zip(&use_)
        .filter(|(_, u)| u.saturated_ticks > 0)
        .map(|(n, u)| format!("{n} {} tick(s)", u.saturated_ticks))
        .collect();
    if !hit.is_empty() {
        cosim::note!(
            "note: storage at its power limit (commands clamped): {}; see summary.json storage",
            hit.join(", ")
        );
    }
    let empty: Vec<String> = r
        .gen_names
        .iter()
        .zip(&use_)
        .filter(|(_, u)| u.empty_or_full_ticks > 0)
        .map(|(n, u)| format!("{n} {} tick(s)", u.empty_or_full_ticks))
        .collect();
    if !empty.is_empty() {
        cosim::note!("note: storage empty or full (limited by energy): {}; see summary.json storage", empty.join(", "));
    }
    if let Some(share) = r.storage_share_at_end().filter(|x| *x > STORAGE_SHARE_WARNING) {
        let total: f64 = r.u_pu.iter().map(|u| u.last().copied().unwrap_or(0.0)).sum();
        cosim::note!(
            "warning: the run ends with storage carrying {:.0} % of generation ({:+.2} pu, {:+.0} MW in all): the storage holds the load, not the grid; set control.ess_energy_s to give it a finite store",
            100.0 * share,
            total,
            total * r.base_mva
        );
    }
}

/// Marked times of a run: the fault and its clearing, control's start,
/// outage and DoS windows, and the first mode switches.
pub fn markers(s: &Scenario, r: &RunResult) -> Vec<(f64, String)> {
    let mut m = Vec::new();
    if let Ok(Some(f)) = cosim::runner::fault_of(s) {
        m.push((f.fault_at_s, "fault".to_string()));
        m.push((f.clear_at_s, "cleared".to_string()));
    }
    if s.control.kind() != cosim::scenario::ControlKind::None {
        m.push((s.control.activate_at_s, "control on".to_string()));
    }
    // Study events beyond the fault's, by kind (trip-gen with its generator).
    for e in &s.events {
        let label = if e.kind == "trip-gen" { format!("trip {}", e.generator) } else { e.kind.clone() };
        m.push((e.at_s, label));
    }
    for o in &s.outage {
        m.push((o.from_s, "outage".to_string()));
        m.push((o.to_s, "outage end".to_string()));
    }
    for d in &s.dos {
        m.push((d.from_s, "DoS".to_string()));
        m.push((d.to_s, "DoS end".to_string()));
    }
    let activate = (s.control.activate_at_s / r.tick_s).round() as u64;
    let mut switches: Vec<u64> = r.mode_changes.iter().map(|c| c.0).filter(|&k| k > activate).collect();
    switches.dedup();
    for k in switches.into_iter().take(3) {
        m.push((k as f64 * r.tick_s, "mode switch".to_string()));
    }
    if let Some(t) = cosim::runner::stability(r, &r.h_s, s.stability.criteria()).lost_synchronism_at_s {
        m.push((t, "lost synchronism".to_string()));
    }
    m
}

/// omega.png, delta_coi.png (rotor angles relative to the centre of
/// inertia), pe.png and u.png of a closed-loop run, with its events marked.
pub fn run_plots(dir: &ResultsDir, s: &Scenario, r: &RunResult) -> Result<(), crate::error::CliError> {
    let every = (r.t_s.len() / 2000).max(1);
    let thin = |v: &[f64]| v.iter().step_by(every).copied().collect::<Vec<f64>>();
    let t = thin(&r.t_s);
    let opts = plot::PlotOptions { markers: markers(s, r), ..Default::default() };
    let named = |cols: &[Vec<f64>]| -> Vec<(String, Vec<f64>)> {
        r.gen_names.iter().cloned().zip(cols.iter().map(|v| thin(v))).collect()
    };
    let h_total: f64 = r.h_s.iter().sum();
    let coi: Vec<f64> = (0..r.t_s.len())
        .map(|k| r.h_s.iter().zip(&r.delta_rad).map(|(h, d)| h * d[k]).sum::<f64>() / h_total)
        .collect();
    let rel: Vec<Vec<f64>> = r.delta_rad.iter().map(|d| d.iter().zip(&coi).map(|(a, c)| a - c).collect()).collect();
    let what = format!("{} ({} control; plant {}, {})", s.name, s.control.kind, s.model, plant_controls(&s.controls));
    for (file, title, y, cols) in [
        ("omega.png", format!("Rotor speeds, {what}"), "omega (pu)", &r.omega_pu),
        (
            "delta_coi.png",
            format!("Rotor angles relative to the centre of inertia, {what}"),
            "delta - delta_COI (rad)",
            &rel,
        ),
        ("pe.png", format!("Electrical power, {what}"), "Pe (pu, system base)", &r.pe_pu),
        ("u.png", format!("ESS inputs applied, {what}"), "u (pu, system base)", &r.u_pu),
    ] {
        plot::lines_png_with(&dir.path(file), &title, "t (s)", y, &t, &named(cols), &opts)?;
    }
    if r.with_controls() {
        let t_efd = format!("Field voltage, {what}");
        // A classical machine (GENCLS) has no field winding: left out, not drawn at 0.
        let efd: Vec<(String, Vec<f64>)> = named(&r.efd_pu)
            .into_iter()
            .zip(&r.gen_models)
            .filter(|(_, m)| **m != "classical")
            .map(|(s, _)| s)
            .collect();
        plot::lines_png_with(&dir.path("efd.png"), &t_efd, "t (s)", "Efd (pu)", &t, &efd, &opts)?;
        let t_pm = format!("Mechanical power, {what}");
        plot::lines_png_with(&dir.path("pm.png"), &t_pm, "t (s)", "Pm (pu, system base)", &t, &named(&r.pm_pu), &opts)?;
    }
    Ok(())
}

pub use cosim::stability::verdict_text;
