//! How each machine's controls are wired to it: which generator a
//! stabilizer, exciter or governor belongs to, the signals they take from
//! the machine and the network, and their start from the power flow.

use super::*;

impl MachineControls {
    /// Whether state index i is one of this machine's control states.
    pub(super) fn owns(&self, i: usize) -> bool {
        let inside = |at: usize, n: usize| (at..at + n).contains(&i);
        self.exciter.as_ref().is_some_and(|(e, at, _, _)| inside(*at, e.n_states()))
            || self.governor.as_ref().is_some_and(|(g, at, _)| inside(*at, g.n_states()))
            || self.stabilizer.as_ref().is_some_and(|(p, at)| inside(*at, p.n_states()))
    }
}

/// The stabilizer's input signal (PSS/E IEEEST MODE) for machine g.
/// (Inputs 2 and 6 are measured through filter states:
/// [`controls::filtered_input`]; they are 0 at rest.)
pub(super) fn stabilizer_input(mode: u8, dw: f64, pe_pu: f64, pm_pu: f64, vt: f64, to_system: f64) -> f64 {
    match mode {
        1 => dw,
        3 => pe_pu / to_system,
        4 => (pm_pu - pe_pu) / to_system,
        5 => vt,
        _ => 0.0,
    }
}

/// Machine g's field voltage and mechanical power (system base) from its
/// controls at state `x`: governor first (Pm), then the stabilizer (its
/// signal may use Pm), then the exciter (its input adds Vs). With `dx`,
/// the controls' derivatives are written there.
pub(super) fn control_outputs(
    mc: &Machine,
    c: &MachineControls,
    g: usize,
    x: &[f64],
    alg: &Algebraic,
    omega_s: f64,
    mut dx: Option<&mut [f64]>,
) -> (f64, f64) {
    let dw = x[NS * g + 1] - 1.0;
    let pm = match &c.governor {
        None => mc.pm_pu,
        Some((gov, at, pref)) => {
            let n = gov.n_states();
            let xs = &x[*at..*at + n];
            if let Some(d) = &mut dx {
                gov.derivatives(xs, *pref, dw, alg.pe[g] / c.to_system, &mut d[*at..*at + n]);
            }
            gov.pm(xs, *pref, dw) * c.to_system
        }
    };
    if c.exciter.is_none() && c.stabilizer.is_none() {
        return (mc.efd_pu, pm);
    }
    let v_term = alg.e_src[g] - C64::new(mc.p.ra_pu, mc.x_src_pu) * alg.i_net[g];
    let vt = v_term.norm();
    // Inputs 2 and 6 come from filter states after the stabilizer's own.
    let input = |mode: u8, filter_at: &mut usize, dx: Option<&mut [f64]>| {
        let n = controls::input_filter_states(mode);
        if n == 0 {
            return stabilizer_input(mode, dw, alg.pe[g], pm, vt, c.to_system);
        }
        let at = *filter_at;
        *filter_at += n;
        let d = dx.map(|d| &mut d[at..at + n]);
        controls::filtered_input(mode, &x[at..at + n], v_term.arg(), vt, omega_s, d)
    };
    let vs = match &c.stabilizer {
        None => 0.0,
        Some((Stabilizer::Ieeest(p), at)) => {
            let mut filter_at = at + Ieeest::STATES;
            let sig = input(p.mode, &mut filter_at, dx.as_deref_mut());
            let xs = &x[*at..*at + Ieeest::STATES];
            match dx.as_deref_mut() {
                Some(d) => p.eval(xs, sig, vt, Some(&mut d[*at..*at + Ieeest::STATES])),
                None => p.eval(xs, sig, vt, None),
            }
        }
        Some((Stabilizer::St2cut(p), at)) => {
            let mut filter_at = at + St2cut::STATES;
            let s0 = input(p.modes[0], &mut filter_at, dx.as_deref_mut());
            let s1 = input(p.modes[1], &mut filter_at, dx.as_deref_mut());
            let xs = &x[*at..*at + St2cut::STATES];
            match dx.as_deref_mut() {
                Some(d) => p.eval(xs, [s0, s1], vt, Some(&mut d[*at..*at + St2cut::STATES])),
                None => p.eval(xs, [s0, s1], vt, None),
            }
        }
        Some((Stabilizer::Pss2a(p), at)) => {
            let n = p.n_states();
            let mut filter_at = at + n;
            let s0 = input(p.modes[0], &mut filter_at, dx.as_deref_mut());
            let s1 = if p.modes[1] == 0 { 0.0 } else { input(p.modes[1], &mut filter_at, dx.as_deref_mut()) };
            let xs = &x[*at..*at + n];
            match dx.as_deref_mut() {
                Some(d) => p.eval(xs, [s0, s1], Some(&mut d[*at..*at + n])),
                None => p.eval(xs, [s0, s1], None),
            }
        }
        Some((Stabilizer::Stab2a(p), at)) => {
            let sig = stabilizer_input(Stab2a::MODE, dw, alg.pe[g], pm, vt, c.to_system);
            let xs = &x[*at..*at + Stab2a::STATES];
            match dx.as_deref_mut() {
                Some(d) => p.eval(xs, sig, Some(&mut d[*at..*at + Stab2a::STATES])),
                None => p.eval(xs, sig, None),
            }
        }
    };
    let efd = match &c.exciter {
        None => mc.efd_pu,
        Some((e, at, vref, sat)) => {
            let n = e.n_states();
            let xs = &x[*at..*at + n];
            let xad_ifd = if e.needs_field_current() { xad_ifd(mc, g, x, alg) } else { 0.0 };
            // The terminal current on the machine's base (PSS/E's exciter
            // models take it there: ESST3A's KI I and KP XL I).
            let i = alg.i_net[g] / c.to_system;
            let (v, i) = ((v_term.re, v_term.im), (i.re, i.im));
            let sensed_vt = c.compensator.map_or(vt, |vc| vc.compensated(v, i));
            let t = Terminal { vt: sensed_vt, v, i, xad_ifd };
            if let Some(d) = dx {
                e.derivatives_at(*sat, xs, *vref, &t, vs, &mut d[*at..*at + n]);
            }
            e.efd_at(xs, *vref, &t, vs)
        }
    };
    (efd, pm)
}

/// Attach and initialise the controls: each exciter from its machine's
/// initial Efd and terminal voltage, each governor from its Pm, appending
/// their states to `x`.
pub(super) fn init_controls(
    case: &Case,
    (controls, dc_zeros): (&Controls, controls::DcZeros),
    machines: &[Machine],
    pf: &PowerFlowSolution,
    gen_bus: &[usize],
    x: &mut Vec<f64>,
) -> Result<Vec<MachineControls>> {
    let m = machines.len();
    let mut ctl: Vec<MachineControls> = case
        .generator
        .iter()
        .map(|g| MachineControls { to_system: g.mbase_mva / case.base_mva, ..Default::default() })
        .collect();
    let bad = |g: usize, model: &str, field: &str, reason: String| PlantError::Case {
        element: format!("{model} of generator {} (bus {}), {field}", case.generator[g].name, case.generator[g].bus),
        reason,
    };
    for (g, gov) in &controls.governors {
        let g = *g;
        if g >= m {
            return Err(PlantError::Config {
                setting: "governor".into(),
                reason: format!("generator index {g} of {m}"),
            });
        }
        if ctl[g].governor.is_some() {
            return Err(bad(g, gov.name(), "record", "a second governor for the same machine".into()));
        }
        gov.validate().map_err(|e| bad(g, gov.name(), e.field, e.reason))?;
        let at = x.len();
        let pm0_m = machines[g].pm_pu / ctl[g].to_system;
        let (s, pref) = gov.init(pm0_m).map_err(|er| bad(g, gov.name(), er.field, er.reason))?;
        x.extend_from_slice(&s);
        ctl[g].governor = Some((gov.clone(), at, pref));
    }
    // Initial stabilizer outputs, which the exciters' references absorb.
    let mut vs0 = vec![0.0; m];
    for (g, pss) in &controls.stabilizers {
        let g = *g;
        if g >= m {
            return Err(PlantError::Config {
                setting: "stabilizer".into(),
                reason: format!("generator index {g} of {m}"),
            });
        }
        if ctl[g].stabilizer.is_some() {
            return Err(bad(g, pss.name(), "record", "a second stabilizer for the same machine".into()));
        }
        pss.validate().map_err(|e| bad(g, pss.name(), e.field, e.reason))?;
        let at = x.len();
        match pss {
            Stabilizer::Ieeest(p) => {
                let mc = &machines[g];
                let vt0 = pf.v_pu[gen_bus[g]].norm();
                // Electrical power = mechanical at the initial point.
                let u0 = stabilizer_input(p.mode, 0.0, mc.pm_pu, mc.pm_pu, vt0, ctl[g].to_system);
                let s0 = p.init(u0);
                vs0[g] = p.eval(&s0, u0, vt0, None);
                x.extend_from_slice(&s0);
            }
            Stabilizer::St2cut(p) => {
                let mc = &machines[g];
                let vt0 = pf.v_pu[gen_bus[g]].norm();
                let u0 = p.modes.map(|mode| stabilizer_input(mode, 0.0, mc.pm_pu, mc.pm_pu, vt0, ctl[g].to_system));
                let s0 = p.init(u0);
                vs0[g] = p.eval(&s0, u0, vt0, None);
                x.extend_from_slice(&s0);
            }
            Stabilizer::Pss2a(p) => {
                let mc = &machines[g];
                let vt0 = pf.v_pu[gen_bus[g]].norm();
                let u0 = p.modes.map(|mode| stabilizer_input(mode, 0.0, mc.pm_pu, mc.pm_pu, vt0, ctl[g].to_system));
                let s0 = p.init(u0);
                vs0[g] = p.eval(&s0, u0, None);
                x.extend_from_slice(&s0);
            }
            Stabilizer::Stab2a(p) => {
                let mc = &machines[g];
                let vt0 = pf.v_pu[gen_bus[g]].norm();
                let u0 = stabilizer_input(Stab2a::MODE, 0.0, mc.pm_pu, mc.pm_pu, vt0, ctl[g].to_system);
                let s0 = p.init(u0);
                vs0[g] = p.eval(&s0, u0, None);
                x.extend_from_slice(&s0);
            }
        }
        // Filters of inputs 2 and 6, at rest (their signals are 0 there).
        let v0 = pf.v_pu[gen_bus[g]];
        for &mode in pss.modes() {
            let n = controls::input_filter_states(mode);
            x.extend_from_slice(&controls::input_filter_init(mode, v0.arg(), v0.norm())[..n]);
        }
        ctl[g].stabilizer = Some((pss.clone(), at));
    }
    for (g, vc) in &controls.compensators {
        let g = *g;
        if g >= m {
            return Err(PlantError::Config {
                setting: "compensator".into(),
                reason: format!("generator index {g} of {m}"),
            });
        }
        if ctl[g].compensator.is_some() {
            return Err(bad(g, "IEEEVC", "record", "a second load compensator for the same machine".into()));
        }
        if !controls.exciters.iter().any(|(e, _)| *e == g) {
            return Err(bad(g, "IEEEVC", "machine", "a load compensator needs an exciter on the same machine".into()));
        }
        vc.validate().map_err(|e| bad(g, "IEEEVC", e.field, e.reason))?;
        ctl[g].compensator = Some(*vc);
    }
    for (g, exc) in &controls.exciters {
        let g = *g;
        if g >= m {
            return Err(PlantError::Config {
                setting: "exciter".into(),
                reason: format!("generator index {g} of {m}"),
            });
        }
        if ctl[g].exciter.is_some() {
            return Err(bad(g, exc.name(), "record", "a second exciter for the same machine".into()));
        }
        // VRMAX = 0 and KE = 0 of a DC exciter, as the configured reading says.
        let mut exc = exc.clone();
        exc.resolve_zeros(dc_zeros, machines[g].efd_pu);
        let exc = &exc;
        exc.validate().map_err(|e| bad(g, exc.name(), e.field, e.reason))?;
        if !machines[g].two_axis && machines[g].genrou.is_none() {
            return Err(bad(
                g,
                exc.name(),
                "machine",
                "an exciter needs a machine with a field winding: the two-axis model (model = \"two-axis\")".into(),
            ));
        }
        let v0 = pf.v_pu[gen_bus[g]];
        let i0 = (pf.s_gen_pu[g] / v0).conj() / ctl[g].to_system;
        // At the initial point the field current Xad Ifd equals Efd.
        let efd0 = machines[g].efd_pu;
        let (v, i) = ((v0.re, v0.im), (i0.re, i0.im));
        let vt0 = ctl[g].compensator.map_or(v0.norm(), |vc| vc.compensated(v, i));
        let t0 = Terminal { vt: vt0, v, i, xad_ifd: efd0 };
        let at = x.len();
        let (s, vref) = exc.init_at(efd0, &t0, vs0[g]).map_err(|er| bad(g, exc.name(), er.field, er.reason))?;
        x.extend_from_slice(&s);
        ctl[g].exciter = Some((exc.clone(), at, vref, exc.saturation()));
    }
    for (g, pss) in &controls.stabilizers {
        if ctl[*g].exciter.is_none() {
            return Err(bad(
                *g,
                pss.name(),
                "machine",
                "a stabilizer needs an exciter on the same machine to act on".into(),
            ));
        }
    }
    Ok(ctl)
}
