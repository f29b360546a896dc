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
    let st = stability(r, &r.h_s, s.stability.omega_band_pu, s.stability.max_angle_difference_rad);
    let names = &r.gen_names;
    let decided_unstable = st.lost_synchronism_at_s.is_some() || r.diverged.is_some();
    let verdict = |v: bool| if complete || decided_unstable { Some(v) } else { None };
    serde_json::json!({
        "provenance": cosim::provenance::provenance(Some(s.seed)),
        "complete": complete,
        "interrupted_at_s": r.interrupted_at.map(|k| k as f64 * r.tick_s),
        "scenario": s.name,
        "scenario_digest": s.digest(),
        "seed": s.seed,
        "case": s.case,
        "model": s.model,
        "controls": s.controls,
        "control": s.control.kind,
        "distributed_scenario": (s.control.kind == "distributed").then_some(&s.control.scenario),
        "stable": verdict(st.stable),
        "synchronized": verdict(st.synchronized),
        "lost_synchronism_at_s": st.lost_synchronism_at_s,
        "events": r.events.iter().map(|(t, e)| serde_json::json!({"t_s": t, "event": e})).collect::<Vec<_>>(),
        "tripped_generators": names.iter().zip(&r.tripped_at).filter(|(_, t)| t.is_some()).map(|(n, t)| serde_json::json!({"gen": n, "t_s": t.map(|k| k as f64 * r.tick_s)})).collect::<Vec<_>>(),
        "diverged": r.diverged.as_ref().map(|(k, why)| serde_json::json!({"t_s": *k as f64 * r.tick_s, "why": why})),
        "stability_time_s": {
            "definition": format!("time from the fault until |omega - 1| stays below {} pu to the end of the run; unstable if any generator never settles or any angle difference exceeds {} rad", s.stability.omega_band_pu, s.stability.max_angle_difference_rad),
            "average": st.average_s,
            "per_generator": names.iter().zip(&st.settle_s).map(|(n, v)| serde_json::json!({"gen": n, "settle_s": v})).collect::<Vec<_>>(),
        },
        "synchronization_time_s": {
            "definition": format!("time from the fault until |omega - omega_COI| stays below {} pu to the end of the run", s.stability.omega_band_pu),
            "average": st.average_sync_s,
            "per_generator": names.iter().zip(&st.sync_s).map(|(n, v)| serde_json::json!({"gen": n, "sync_s": v})).collect::<Vec<_>>(),
        },
        "t_max_star_s": r.t_max_star_s,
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
        "power_flow": { "iterations": r.power_flow_iterations, "mismatch_pu": r.power_flow_mismatch_pu },
        "wall_time_s": wall_s,
        "runner": runner,
    })
}

/// Each generator's storage: its power limit, the ticks its input sat at
/// the limit (commands clamped), the energy it delivered and its peak.
fn storage_summary(s: &Scenario, r: &RunResult) -> serde_json::Value {
    let use_ = r.storage_use();
    let saturated: u64 = use_.iter().map(|x| x.0).sum();
    serde_json::json!({
        "definition": format!(
            "each generator's energy storage: a power limit of {} x its rating (control.ess_fraction_of_rating), no energy limit (as the paper); commands beyond the limit are applied at it and counted in saturated_ticks; energy_pu_s is the integral of the applied input over the run (pu x s on the system base; negative: absorbed)",
            s.control.ess_fraction_of_rating
        ),
        "saturated_ticks_total": saturated,
        "per_generator": r.gen_names.iter().zip(&use_).enumerate().map(|(g, (n, (sat, e, peak)))| serde_json::json!({
            "gen": n,
            "capacity_pu": r.ess_capacity_pu.get(g),
            "saturated_ticks": sat,
            "energy_pu_s": e,
            "peak_pu": peak,
        })).collect::<Vec<_>>(),
    })
}

/// A note when a storage unit's commands were clamped at its limit.
pub fn note_saturation(r: &RunResult) {
    let use_ = r.storage_use();
    let hit: Vec<String> =
        r.gen_names.iter().zip(&use_).filter(|(_, u)| u.0 > 0).map(|(n, u)| format!("{n} {} tick(s)", u.0)).collect();
    if !hit.is_empty() {
        cosim::note!(
            "note: storage at its power limit (commands clamped): {}; see summary.json storage",
            hit.join(", ")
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
    if s.control.kind != "none" {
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
    m
}

/// omega.png, delta_coi.png (rotor angles relative to the centre of
/// inertia), pe.png and u.png of a closed-loop run, with its events marked.
pub fn run_plots(dir: &ResultsDir, s: &Scenario, r: &RunResult) -> Result<(), String> {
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
    let what = format!("{} ({})", s.name, s.control.kind);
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
        plot::lines_png_with(&dir.path("efd.png"), &t_efd, "t (s)", "Efd (pu)", &t, &named(&r.efd_pu), &opts)?;
        let t_pm = format!("Mechanical power, {what}");
        plot::lines_png_with(&dir.path("pm.png"), &t_pm, "t (s)", "Pm (pu, system base)", &t, &named(&r.pm_pu), &opts)?;
    }
    Ok(())
}

/// The stability verdict of a summary.json, in words.
pub fn verdict_text(sum: &serde_json::Value) -> String {
    let lost = sum["lost_synchronism_at_s"].as_f64();
    match (sum["stable"].as_bool(), sum["synchronized"].as_bool()) {
        (None, _) => "incomplete run: no stability verdict".to_string(),
        (Some(true), _) => format!(
            "stable, average stability time {:.3} s",
            sum["stability_time_s"]["average"].as_f64().unwrap_or(f64::NAN)
        ),
        (Some(false), Some(true)) => format!(
            "unstable (speeds not back to synchronous), synchronized after {:.3} s on average",
            sum["synchronization_time_s"]["average"].as_f64().unwrap_or(f64::NAN)
        ),
        (Some(false), _) => match (lost, sum["diverged"]["t_s"].as_f64()) {
            (Some(t), _) => format!("unstable: lost synchronism at {t:.3} s"),
            (None, Some(t)) => format!("unstable: diverged at {t:.3} s"),
            _ => "unstable: speeds never settled".to_string(),
        },
    }
}
