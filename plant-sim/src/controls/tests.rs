use super::*;

/// The saturation passes through both of its points.
#[test]
fn quadratic_saturation_passes_through_its_points() {
    let (a, b) = quadratic_saturation(3.0, 0.08, 4.0, 0.31).unwrap();
    for (e, se) in [(3.0, 0.08), (4.0, 0.31)] {
        assert!((b * (e - a) * (e - a) / e - se).abs() < 1e-12, "{e}: {}", b * (e - a) * (e - a) / e);
    }
    assert_eq!(quadratic_saturation(1.0, 0.0, 2.0, 0.0).unwrap(), (0.0, 0.0));
    // The points in either order give one curve; a factor that falls as
    // the voltage rises is refused.
    assert_eq!(quadratic_saturation(2.0, 0.5, 1.0, 0.1), quadratic_saturation(1.0, 0.1, 2.0, 0.5));
    assert!(quadratic_saturation(2.0, 0.1, 1.0, 0.5).is_err());
    assert!(quadratic_saturation(2.0, 0.1, 2.0, 0.5).is_err());
    // A point at E = 0 disables saturation (kundur_full.dyr's EXDC2: E1 = 0, E2 = 1, SE(E2) = 1).
    assert_eq!(quadratic_saturation(0.0, 0.0, 1.0, 1.0).unwrap(), (0.0, 0.0));
}

/// TA = 0 bypasses the regulator's lag: the record validates, starts
/// flat, and VR follows KA e at once (the field voltage's rate is then
/// (KA e - KE Efd - SE) / TE from the first instant).
#[test]
fn a_zero_ta_bypasses_the_regulator_lag() {
    let e = Ieeet1 { ta_s: 0.0, ..ne39_ieeet1(30).unwrap() };
    e.validate().unwrap();
    let (s, vref) = e.init(2.1, 1.03).unwrap();
    let mut d = [1.0; 4];
    e.derivatives(&s, vref, 1.03, 0.0, &mut d);
    assert!(d.iter().all(|x| x.abs() < 1e-12), "{d:?}");
    // A step of the voltage error: VR jumps (within its limits), the state does not move.
    e.derivatives(&s, vref + 0.01, 1.03, 0.0, &mut d);
    let vr = (s[1] + e.ka_pu * 0.01).clamp(e.vrmin_pu, e.vrmax_pu);
    let sat = e.saturation().voltage(s[2]);
    assert_eq!(d[1], 0.0);
    assert!((d[2] - (vr - e.ke_pu * s[2] - sat) / e.te_s).abs() < 1e-12, "{d:?}");
    assert!(Ieeet1 { ta_s: -0.1, ..e }.validate().is_err());
}

/// At the initial point every derivative is zero (flat start).
#[test]
fn initial_points_are_equilibria() {
    for bus in 30..=38 {
        let e = ne39_ieeet1(bus).unwrap();
        e.validate().unwrap();
        let (s, vref) = e.init(2.1, 1.03).unwrap();
        let mut d = [1.0; 4];
        e.derivatives(&s, vref, 1.03, 0.0, &mut d);
        assert!(d.iter().all(|x| x.abs() < 1e-12), "bus {bus}: {d:?}");
    }
    let g = NE39_TGOV1;
    let (s, pref) = g.init(0.7).unwrap();
    let mut d = [1.0; 2];
    g.derivatives(&s, pref, 0.0, &mut d);
    assert_eq!(d, [0.0, 0.0]);
    assert_eq!(g.pm(&s, 0.0), 0.7);
    let g = TEST_GAST;
    let (s, pref) = g.init(0.7).unwrap();
    let mut d = [1.0; 3];
    g.derivatives(&s, pref, 0.0, &mut d);
    assert_eq!(d, [0.0; 3]);
    assert_eq!(g.pm(&s, 0.0), 0.7);
    let e = g.init(0.95).unwrap_err();
    assert_eq!(e.field, "AT");
}

/// SCRX against its block diagram: solid fed it is SEXS; bus fed it is
/// SEXS times the terminal voltage; with a negative field current the
/// bridge blocks and Efd = -rc/rfd Xad Ifd. The initial point (bus fed)
/// is an equilibrium giving Efd0.
#[test]
fn scrx_is_sexs_times_vt_and_blocks_negative_field_current() {
    let sexs = Sexs { ta_tb: 0.1, tb_s: 10.0, k_pu: 100.0, te_s: 0.05, emin_pu: 0.0, emax_pu: 5.0 };
    let solid = Exciter::Scrx(Scrx { sexs, bus_fed: false, rc_rfd: 10.0 });
    let bus = Exciter::Scrx(Scrx { sexs, bus_fed: true, rc_rfd: 10.0 });
    let (efd0, vt0) = (2.1, 1.03);
    let (s0, vref) = bus.init(efd0, vt0, 0.0).unwrap();
    assert!((bus.efd(&s0, vref, vt0, 0.0, efd0) - efd0).abs() < 1e-12);
    let mut d = [1.0; 2];
    bus.derivatives(&s0, vref, vt0, 0.0, &mut d);
    assert!(d.iter().all(|x| x.abs() < 1e-12), "{d:?}");
    // Away from the initial point: the same states through each.
    let st = [0.03, 1.7];
    for vt in [0.4, 1.0, 1.1] {
        let e = sexs.efd(&st, vref, vt, 0.0);
        assert_eq!(solid.efd(&st, vref, vt, 0.0, 1.0), e);
        assert_eq!(bus.efd(&st, vref, vt, 0.0, 1.0), e * vt);
        let (mut a, mut b) = ([0.0; 2], [0.0; 2]);
        bus.derivatives(&st, vref, vt, 0.0, &mut a);
        sexs.derivatives(&st, vref, vt, 0.0, &mut b);
        assert_eq!(a, b);
    }
    assert_eq!(bus.efd(&st, vref, 1.0, 0.0, -0.2), 2.0);
    let blocked = Exciter::Scrx(Scrx { sexs, bus_fed: true, rc_rfd: 0.0 });
    assert_eq!(blocked.efd(&st, vref, 1.0, 0.0, -0.2), 0.0);
    let e = Scrx { sexs, bus_fed: true, rc_rfd: -1.0 }.validate().unwrap_err();
    assert_eq!(e.field, "rc/rfd");
}

/// ST2CUT against IEEEST, itself checked against its transfer function
/// (above) and ANDES: with one input, no limits reached, a transducer
/// lag T1, a washout s T3/(1 + s T4) and two lead-lags it is the IEEEST
/// with A1 = T1, the same lead-lags and KS s T5/(1 + s T6), T5 = T3,
/// T6 = T4: linear stages commute, so their step responses agree (to
/// the integration error). The second input adds linearly; input 0 is
/// none.
#[test]
fn st2cut_equals_ieeest_on_one_input_and_adds_its_second() {
    let st = St2cut {
        modes: [1, 1],
        k: [2.0, 0.0],
        t_s: [0.05, 0.1, 3.0, 3.0, 1.0, 0.2, 0.5, 0.1, 0.0, 0.0],
        lsmax: 10.0,
        lsmin: -10.0,
        vcu: 0.0,
        vcl: 0.0,
    };
    st.validate().unwrap();
    let ie = Ieeest {
        mode: 1,
        a: [0.05, 0.0, 0.0, 0.0, 0.0, 0.0],
        t_s: [1.0, 0.2, 0.5, 0.1, 3.0, 3.0],
        ks: 2.0,
        lsmax: 10.0,
        lsmin: -10.0,
        vcu: 0.0,
        vcl: 0.0,
    };
    ie.validate().unwrap();
    let u = 0.01;
    let (h, steps) = (1e-4, 40_000);
    let mut a = st.init([0.0, 0.0]);
    let mut b = ie.init(0.0);
    let mut worst = 0.0_f64;
    for _ in 0..steps {
        rk4(&mut a, h, 1, |x: &[f64; 6]| {
            let mut d = [0.0; 6];
            st.eval(x, [u, 0.0], 1.0, Some(&mut d));
            d
        });
        rk4(&mut b, h, 1, |x: &[f64; 7]| {
            let mut d = [0.0; 7];
            ie.eval(x, u, 1.0, Some(&mut d));
            d
        });
        worst = worst.max((st.eval(&a, [u, 0.0], 1.0, None) - ie.eval(&b, u, 1.0, None)).abs());
    }
    assert!(worst < 1e-9, "{worst}");
    // Superposition of the two inputs, and input 0 contributes nothing.
    let two = St2cut { k: [2.0, -0.7], ..st };
    let run = |p: St2cut, u: [f64; 2]| {
        let mut x = p.init([0.0, 0.0]);
        rk4(&mut x, 1e-3, 2_000, |y: &[f64; 6]| {
            let mut d = [0.0; 6];
            p.eval(y, u, 1.0, Some(&mut d));
            d
        });
        p.eval(&x, u, 1.0, None)
    };
    let both = run(two, [0.01, 0.03]);
    let sum = run(two, [0.01, 0.0]) + run(two, [0.0, 0.03]);
    assert!((both - sum).abs() < 1e-12, "{both} vs {sum}");
    assert!(St2cut { modes: [1, 7], ..st }.validate().unwrap_err().field == "MODE2");
    assert!(
        St2cut { t_s: [0.05, 0.1, 3.0, 0.0, 1.0, 0.2, 0.5, 0.1, 0.0, 0.0], ..st }.validate().unwrap_err().field == "T4"
    );
}

/// GAST data of the tests and the ANDES case (reference/andes_controls.py,
/// "gast"): typical values (the PowerWorld/PSS/E defaults' order of
/// magnitude), with AT below the largest output so the limit can bind.
const TEST_GAST: Gast = Gast {
    r_pu: 0.05,
    t1_s: 0.4,
    t2_s: 0.1,
    t3_s: 3.0,
    at_pu: 0.9,
    kt_pu: 2.0,
    vmax_pu: 1.0,
    vmin_pu: -0.05,
    dturb_pu: 0.0,
};

/// GAST against its transfer function while neither the valve limits
/// nor the temperature limit act: a speed step of -dw gives
/// Pm(t) = Pm0 + (dw/R) (1 - (T1 e^{-t/T1} - T2 e^{-t/T2}) / (T1 - T2)),
/// the step response of 1 / ((1 + s T1)(1 + s T2)). A larger step runs
/// into the temperature limit: the output settles where
/// x = AT + KT (AT - x), at AT.
#[test]
fn gast_step_response_matches_its_transfer_function_and_its_limit() {
    let g = Gast { dturb_pu: 0.3, ..TEST_GAST };
    let (s0, pref) = g.init(0.5).unwrap();
    let dw = -0.001; // demand rises by dw / R = 0.02 pu: far from AT
    let h = 1e-4;
    let (t1, t2) = (g.t1_s, g.t2_s);
    let f = |x: &[f64; 3]| {
        let mut d = [0.0; 3];
        g.derivatives(x, pref, dw, &mut d);
        d
    };
    let mut s = s0;
    let mut max_err = 0.0_f64;
    for step in 1..=50_000 {
        rk4(&mut s, h, 1, f);
        let t = step as f64 * h;
        let want =
            0.5 + (-dw / g.r_pu) * (1.0 - (t1 * (-t / t1).exp() - t2 * (-t / t2).exp()) / (t1 - t2)) - g.dturb_pu * dw;
        max_err = max_err.max((g.pm(&s, dw) - want).abs());
    }
    assert!(max_err < 1e-9, "{max_err}");
    // -5 % speed: a demand of 1.5 pu, above VMAX and AT; the
    // temperature loop holds the output at AT.
    let big = -0.05;
    let mut s = s0;
    rk4(&mut s, 1e-3, 100_000, |x: &[f64; 3]| {
        let mut d = [0.0; 3];
        g.derivatives(x, pref, big, &mut d);
        d
    });
    assert!((s[1] - g.at_pu).abs() < 1e-9, "{s:?}");
}

/// TGOV1 against its transfer function: a speed step of -dw gives, with
/// no limit reached, Pm(t) = Pm0 + (dw/R) (1 - a e^{-t/T1} - b e^{-t/T3}),
/// the step response of (1 + s T2) / ((1 + s T1)(1 + s T3)).
#[test]
fn tgov1_step_response_matches_its_transfer_function() {
    let g = NE39_TGOV1;
    let (mut s, pref) = g.init(0.5).unwrap();
    let dw = -0.001; // the machine slows: the gate opens by dw / R = 0.02 pu
    let h = 1e-4;
    let (t1, t2, t3) = (g.t1_s, g.t2_s, g.t3_s);
    let a = (t1 - t2) / (t1 - t3);
    let b = (t3 - t2) / (t3 - t1);
    let mut max_err = 0.0_f64;
    for step in 1..=100_000 {
        // RK4 on the two states.
        let f = |x: &[f64; 2]| {
            let mut d = [0.0; 2];
            g.derivatives(x, pref, dw, &mut d);
            d
        };
        let k1 = f(&s);
        let k2 = f(&[s[0] + 0.5 * h * k1[0], s[1] + 0.5 * h * k1[1]]);
        let k3 = f(&[s[0] + 0.5 * h * k2[0], s[1] + 0.5 * h * k2[1]]);
        let k4 = f(&[s[0] + h * k3[0], s[1] + h * k3[1]]);
        for i in 0..2 {
            s[i] += h / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i]);
        }
        let t = step as f64 * h;
        let want = 0.5 + (-dw / g.r_pu) * (1.0 - a * (-t / t1).exp() - b * (-t / t3).exp());
        max_err = max_err.max((g.pm(&s, dw) - want).abs());
    }
    assert!(max_err < 1e-9, "{max_err}");
}

/// The unit step response at t of N(s) / prod_k (1 + s T_k) (distinct
/// T_k > 0) by partial fractions: N(0) + sum_k N(p_k) e^{p_k t} /
/// (p_k T_k prod_{j != k} (1 + p_k T_j)), p_k = -1/T_k.
fn step_response(num: impl Fn(f64) -> f64, t_k: &[f64], t: f64) -> f64 {
    let mut y = num(0.0);
    for (k, &tk) in t_k.iter().enumerate() {
        let p = -1.0 / tk;
        let den: f64 = t_k.iter().enumerate().filter(|&(j, _)| j != k).map(|(_, &tj)| 1.0 + p * tj).product::<f64>();
        y += num(p) * (p * t).exp() / (p * tk * den);
    }
    y
}

/// IEEEG1 against its transfer function: a speed step dw gives, with no
/// limit reached, Pm - Pm0 = -K dw times the step response of
/// (1 + s T2)/((1 + s T1)(1 + s T3)) sum_j (K_2j+1 + K_2j+2) / prod_{i<=j} (1 + s T_i+4),
/// at every step over 20 s; then the rate and gate limits.
#[test]
fn ieeeg1_step_response_matches_its_transfer_function() {
    let g = Ieeeg1 {
        k_pu: 20.0,
        t1_s: 0.5,
        t2_s: 0.1,
        t3_s: 0.15,
        uo_pu_s: 10.0,
        uc_pu_s: -10.0,
        pmax_pu: 5.0,
        pmin_pu: 0.0,
        t_s: [0.3, 7.0, 0.6, 0.05],
        k: [0.2, 0.1, 0.25, 0.05, 0.2, 0.1, 0.05, 0.05],
    };
    g.validate().unwrap();
    let (s0, pref) = g.init(0.6).unwrap();
    let mut s = s0;
    let mut d = [1.0; 6];
    g.derivatives(&s, pref, 0.0, &mut d);
    assert!(d.iter().all(|x| x.abs() < 1e-15) && (g.pm(&s, 0.0) - 0.6).abs() < 1e-15, "flat: {d:?}");
    let dw = -1e-3;
    let h = 1e-3;
    let mut worst = 0.0_f64;
    for step in 1..=20_000 {
        rk4(&mut s, h, 1, |x| {
            let mut d = [0.0; 6];
            g.derivatives(x, pref, dw, &mut d);
            d
        });
        let t = step as f64 * h;
        let mut want = 0.6;
        for j in 0..4 {
            let mut poles = vec![g.t1_s, g.t3_s];
            poles.extend_from_slice(&g.t_s[..=j]);
            let c = g.k[2 * j] + g.k[2 * j + 1];
            want += -g.k_pu * dw * c * step_response(|x| 1.0 + x * g.t2_s, &poles, t);
        }
        worst = worst.max((g.pm(&s, dw) - want).abs());
    }
    assert!(worst < 1e-9, "{worst}");
    // A large step: the gate opens at UO at most and stops at PMAX.
    let q = Ieeeg1 { uo_pu_s: 0.1, pmax_pu: 0.7, ..g };
    let (mut s, pref) = q.init(0.6).unwrap();
    let mut d = [0.0; 6];
    q.derivatives(&s, pref, -0.1, &mut d);
    assert_eq!(d[1], 0.1, "rate limit");
    rk4(&mut s, 1e-3, 5_000, |x| {
        let mut d = [0.0; 6];
        q.derivatives(x, pref, -0.1, &mut d);
        d
    });
    assert!((s[1] - 0.7).abs() < 1e-3, "gate at PMAX: {}", s[1]);
    // (A large overspeed, so that the lead-lag's memory of the
    // underspeed is outweighed.)
    q.derivatives(&s, pref, 1.0, &mut d);
    assert!(d[1] < 0.0, "non-windup: leaves PMAX at once");
    for bad in [Ieeeg1 { uc_pu_s: 0.1, ..g }, Ieeeg1 { t1_s: 0.0, ..g }, Ieeeg1 { k: [0.0; 8], ..g }] {
        assert!(bad.validate().is_err(), "{bad:?}");
    }
    assert!(g.init(6.0).is_err(), "an initial gate above PMAX is refused");
}

/// HYGOV linearised: for a small speed step dw (1e-5 pu) the change of
/// Pm follows -(At/R) dw times the step response of
/// (1 + s Tr)(1 - s (q0 - qNL) TW) / ((1 + s Ta)(1 + s Tb)(1 + s Tg)(1 + s TW q0/2)),
/// where (1 + s Ta)(1 + s Tb) R = r Tr Tf s^2 + (r + R) Tr s + R is the
/// governor loop (filter, PI, droop) and the last two factors the gate
/// servo and the water column (with its non-minimum-phase zero); within
/// 1e-3 of the response's size (the neglected second-order terms).
#[test]
fn hygov_small_step_matches_its_linearised_transfer_function() {
    let g = Hygov {
        r_pu: 0.04,
        r_temp_pu: 0.5,
        tr_s: 5.0,
        tf_s: 0.05,
        tg_s: 0.5,
        velm_pu_s: 0.2,
        gmax_pu: 1.0,
        gmin_pu: 0.0,
        tw_s: 1.5,
        at_pu: 1.2,
        dturb_pu: 0.0,
        qnl_pu: 0.08,
    };
    g.validate().unwrap();
    let pm0 = 0.7;
    let (s0, nref) = g.init(pm0).unwrap();
    let mut d = [1.0; 4];
    g.derivatives(&s0, nref, 0.0, &mut d);
    assert!(d.iter().all(|x| x.abs() < 1e-15) && (g.pm(&s0, 0.0) - pm0).abs() < 1e-15, "flat: {d:?}");
    let q0 = s0[3];
    let (a2, a1, a0) = (g.r_temp_pu * g.tr_s * g.tf_s, (g.r_temp_pu + g.r_pu) * g.tr_s, g.r_pu);
    let disc = (a1 * a1 - 4.0 * a2 * a0).sqrt();
    let (p1, p2) = ((-a1 + disc) / (2.0 * a2), (-a1 - disc) / (2.0 * a2));
    let poles = [-1.0 / p1, -1.0 / p2, g.tg_s, g.tw_s * q0 / 2.0];
    let a = q0 - g.qnl_pu;
    let dw = 1e-5;
    let mut s = s0;
    let (mut worst, mut size) = (0.0_f64, 0.0_f64);
    for step in 1..=20_000 {
        rk4(&mut s, 1e-3, 1, |x| {
            let mut d = [0.0; 4];
            g.derivatives(x, nref, dw, &mut d);
            d
        });
        let t = step as f64 * 1e-3;
        let want = -(g.at_pu / g.r_pu) * dw * step_response(|x| (1.0 + x * g.tr_s) * (1.0 - x * a * g.tw_s), &poles, t);
        let got = g.pm(&s, dw) - pm0;
        worst = worst.max((got - want).abs());
        size = size.max(want.abs());
    }
    assert!(worst < 1e-3 * size, "{worst} against a response of {size}");
    // The water column: opening the gate first lowers the power.
    let mut s = s0;
    rk4(&mut s, 1e-3, 200, |x| {
        let mut d = [0.0; 4];
        g.derivatives(x, nref, -0.01, &mut d);
        d
    });
    assert!(s[2] > s0[2] && g.pm(&s, -0.01) < pm0, "gate {} power {}", s[2], g.pm(&s, -0.01));
    // The gate servo's velocity limit.
    let mut d = [0.0; 4];
    g.derivatives(&[0.0, 1.0, 0.2, 0.2], nref, 0.0, &mut d);
    assert_eq!(d[2], 0.2);
    for bad in [Hygov { r_temp_pu: 0.0, ..g }, Hygov { gmin_pu: 2.0, ..g }, Hygov { qnl_pu: 1.0, ..g }] {
        assert!(bad.validate().is_err(), "{bad:?}");
    }
}

/// Drive exciter `e` from its flat start with Vref stepped by `dv`
/// (terminal `t` held) for `steps` of `h`, returning Efd - Efd0 at
/// every step.
fn exciter_step(e: &Exciter, efd0: f64, t: &Terminal, dv: f64, h: f64, steps: usize) -> Vec<f64> {
    let (s0, vref) = e.init_at(efd0, t, 0.0).unwrap();
    let n = s0.len();
    let mut d = vec![1.0; n];
    e.derivatives_at(Saturation::default(), &s0, vref, t, 0.0, &mut d);
    assert!(d.iter().all(|x| x.abs() < 1e-12), "{}: flat start {d:?}", e.name());
    assert!((e.efd_at(&s0, vref, t, 0.0) - efd0).abs() < 1e-12, "{}: initial Efd", e.name());
    let mut x = s0;
    let f = |x: &[f64]| {
        let mut d = vec![0.0; n];
        e.derivatives_at(Saturation::default(), x, vref + dv, t, 0.0, &mut d);
        d
    };
    let mut out = Vec::with_capacity(steps);
    for _ in 0..steps {
        let k1 = f(&x);
        let y: Vec<f64> = (0..n).map(|i| x[i] + 0.5 * h * k1[i]).collect();
        let k2 = f(&y);
        let y: Vec<f64> = (0..n).map(|i| x[i] + 0.5 * h * k2[i]).collect();
        let k3 = f(&y);
        let y: Vec<f64> = (0..n).map(|i| x[i] + h * k3[i]).collect();
        let k4 = f(&y);
        for i in 0..n {
            x[i] += h / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i]);
        }
        out.push(e.efd_at(&x, vref + dv, t, 0.0) - efd0);
    }
    out
}

fn worst_against(got: &[f64], h: f64, want: impl Fn(f64) -> f64) -> f64 {
    got.iter().enumerate().fold(0.0_f64, |a, (k, g)| a.max((g - want((k + 1) as f64 * h)).abs()))
}

const EXST1: Exst1 = Exst1 {
    tr_s: 0.02,
    vimax_pu: 0.2,
    vimin_pu: -0.2,
    tc_s: 1.0,
    tb_s: 10.0,
    ka_pu: 80.0,
    ta_s: 0.05,
    vrmax_pu: 8.0,
    vrmin_pu: -6.0,
    kc_pu: 0.05,
    kf_pu: 0.0,
    tf_s: 1.0,
};

/// EXST1 against KA (1 + s TC)/((1 + s TB)(1 + s TA)) for a Vref step
/// (KF = 0, Vt held, limits not reached); then its input limit, its
/// output limits Vt VRMIN .. Vt VRMAX - KC Ifd, and refused data.
#[test]
fn exst1_step_response_and_limits() {
    let e = Exciter::Exst1(EXST1);
    e.validate().unwrap();
    let t = Terminal::at(1.02, 2.0);
    let (dv, h) = (0.01, 1e-3);
    let got = exciter_step(&e, 2.0, &t, dv, h, 5_000);
    let p = EXST1;
    let worst = worst_against(&got, h, |x| p.ka_pu * dv * step_response(|s| 1.0 + s * p.tc_s, &[p.tb_s, p.ta_s], x));
    assert!(worst < 1e-9, "{worst}");
    // A large step: the input limit VIMAX caps the drive, and the output
    // stops at Vt VRMAX - KC Ifd while VR goes on.
    let big = exciter_step(&e, 2.0, &t, 5.0, h, 20_000);
    let top = 1.02 * 8.0 - 0.05 * 2.0 - 2.0;
    assert!((big.last().unwrap() - top).abs() < 1e-12, "{} against {top}", big.last().unwrap());
    let small_vt = Terminal::at(0.2, 2.0);
    let (s, vref) = e.init_at(2.0, &t, 0.0).unwrap();
    assert!((e.efd_at(&s, vref, &small_vt, 0.0) - (0.2 * 8.0 - 0.1)).abs() < 1e-12, "the ceiling falls with Vt");
    for bad in [Exst1 { ta_s: 0.0, ..p }, Exst1 { vimin_pu: 0.5, ..p }, Exst1 { tb_s: 0.0, ..p }] {
        assert!(bad.validate().is_err(), "{bad:?}");
    }
    assert!(e.init_at(9.0, &t, 0.0).is_err(), "an initial Efd above the ceiling is refused");
}

/// ESST1A against KA (1 + s TC)(1 + s TC1)/((1 + s TB)(1 + s TB1)(1 + s TA))
/// (KF = 0, no field current limit); the field current limiter lowers
/// Efd by KLR (Ifd - ILR) above ILR, VOS = 2 adds Vs after the
/// regulator at once, VAMAX holds the regulator.
#[test]
fn esst1a_step_response_and_limits() {
    let p = Esst1a {
        vs_after_regulator: false,
        tr_s: 0.0,
        vimax_pu: 0.3,
        vimin_pu: -0.3,
        tc_s: 1.0,
        tb_s: 8.0,
        tc1_s: 0.2,
        tb1_s: 0.05,
        ka_pu: 100.0,
        ta_s: 0.04,
        vamax_pu: 8.0,
        vamin_pu: -6.0,
        vrmax_pu: 7.0,
        vrmin_pu: -5.0,
        kc_pu: 0.04,
        kf_pu: 0.0,
        tf_s: 1.0,
        klr_pu: 2.0,
        ilr_pu: 4.0,
    };
    let e = Exciter::Esst1a(p);
    e.validate().unwrap();
    let t = Terminal::at(1.0, 2.5);
    let (dv, h) = (0.005, 1e-3);
    let got = exciter_step(&e, 2.5, &t, dv, h, 5_000);
    let want = |x: f64| {
        p.ka_pu * dv * step_response(|s| (1.0 + s * p.tc_s) * (1.0 + s * p.tc1_s), &[p.tb_s, p.tb1_s, p.ta_s], x)
    };
    let worst = worst_against(&got, h, want);
    assert!(worst < 1e-9, "{worst}");
    // Field current 4.5 > ILR: the limiter takes 2 (4.5 - 4) = 1 pu off.
    let (s, vref) = e.init_at(2.5, &t, 0.0).unwrap();
    let hot = Terminal::at(1.0, 4.5);
    assert!((e.efd_at(&s, vref, &hot, 0.0) - 1.5).abs() < 1e-12);
    // The flat start with the limiter acting (Ifd0 = Efd0 = 4.4).
    let t44 = Terminal::at(1.0, 4.4);
    let got = exciter_step(&e, 4.4, &t44, 0.0, h, 10);
    assert!(got.iter().all(|x| x.abs() < 1e-12));
    // VOS = 2: the stabilizer's signal reaches Efd directly.
    let q = Exciter::Esst1a(Esst1a { vs_after_regulator: true, ..p });
    let (s, vref) = q.init_at(2.5, &t, 0.0).unwrap();
    assert!((q.efd_at(&s, vref, &t, 0.05) - 2.55).abs() < 1e-12);
    // VAMAX: the regulator's state stops at its limit.
    let mut s = s;
    s[3] = 8.0;
    let mut d = [0.0; 5];
    q.derivatives_at(Saturation::default(), &s, vref + 1.0, &t, 0.0, &mut d);
    assert_eq!(d[3], 0.0, "non-windup at VAMAX");
    for bad in [Esst1a { tc1_s: 0.2, tb1_s: 0.0, ..p }, Esst1a { vamax_pu: -7.0, ..p }, Esst1a { klr_pu: -1.0, ..p }] {
        assert!(bad.validate().is_err(), "{bad:?}");
    }
}

/// ESST3A: VB from the phasors as |KP e^{j THETAP} V + j (KI + KP e^{j THETAP} XL) I|
/// (computed here with complex numbers) times FEX; with Vt, It and Ifd
/// held, a Vref step gives Efd = VB VM with VM/VR the inner loop
/// KM/(1 + s TM + KM KG VB) (gain KM/(1 + KM KG VB), time constant
/// TM/(1 + KM KG VB)) after KA (1 + s TC)/((1 + s TB)(1 + s TA)).
#[test]
fn esst3a_power_source_and_step_response() {
    use nalgebra::Complex;
    let p = Esst3a {
        tr_s: 0.0,
        vimax_pu: 0.2,
        vimin_pu: -0.2,
        km_pu: 8.0,
        tc_s: 1.0,
        tb_s: 5.0,
        ka_pu: 20.0,
        ta_s: 0.02,
        vrmax_pu: 10.0,
        vrmin_pu: -10.0,
        kg_pu: 1.0,
        kp_pu: 6.0,
        ki_pu: 0.3,
        vbmax_pu: 8.0,
        kc_pu: 0.2,
        xl_pu: 0.08,
        vgmax_pu: 6.0,
        thetap_deg: 10.0,
        tm_s: 0.4,
        vmmax_pu: 1.0,
        vmmin_pu: 0.0,
    };
    let e = Exciter::Esst3a(p);
    e.validate().unwrap();
    let (v, i) = (Complex::new(0.95, 0.3), Complex::new(0.7, -0.2));
    let t = Terminal { vt: v.norm(), v: (v.re, v.im), i: (i.re, i.im), xad_ifd: 2.4 };
    let kp = Complex::from_polar(p.kp_pu, p.thetap_deg.to_radians());
    let ve = (kp * v + Complex::new(0.0, 1.0) * (p.ki_pu + kp * p.xl_pu) * i).norm();
    let vb = ve * fex(p.kc_pu * 2.4 / ve);
    assert!((p.vb(&t) - vb).abs() < 1e-12, "{} against {vb}", p.vb(&t));
    assert!((fex(0.433) - (0.75f64 - 0.433 * 0.433).sqrt()).abs() < 1e-3 && fex(1.2) == 0.0 && fex(-1.0) == 1.0);
    let (dv, h) = (0.002, 1e-4);
    let got = exciter_step(&e, 2.4, &t, dv, h, 30_000);
    let loop_gain = 1.0 + p.km_pu * p.kg_pu * vb;
    let want = |x: f64| {
        vb * p.km_pu / loop_gain
            * p.ka_pu
            * dv
            * step_response(|s| 1.0 + s * p.tc_s, &[p.tb_s, p.ta_s, p.tm_s / loop_gain], x)
    };
    let worst = worst_against(&got, h, want);
    assert!(worst < 1e-9, "{worst}");
    assert!(e.init_at(20.0, &t, 0.0).is_err(), "VM above VMMAX at the start is refused");
}

/// Stabilizer inputs 2 and 6 through their filters: a bus angle
/// turning at a constant frequency offset df (pu) reads df once the
/// filters settle (the washout of a ramp is a constant), also while the
/// measured angle wraps at +-pi; a voltage ramp reads its slope.
#[test]
fn bus_frequency_and_voltage_derivative_inputs() {
    let omega_s = 2.0 * std::f64::consts::PI * 60.0;
    let df = 0.02;
    let theta0 = 3.0;
    let mut s = input_filter_init(2, theta0, 1.0);
    assert_eq!(filtered_input(2, &s, theta0, 1.0, omega_s, None), 0.0, "0 at rest");
    let h = 1e-4;
    let mut t = 0.0;
    let mut last = 0.0;
    for _ in 0..20_000 {
        // Forward Euler is enough here: the check is the settled value.
        let measured =
            (theta0 + omega_s * df * t + std::f64::consts::PI).rem_euclid(std::f64::consts::TAU) - std::f64::consts::PI;
        let mut d = [0.0; 2];
        last = filtered_input(2, &s, measured, 1.0, omega_s, Some(&mut d));
        s[0] += h * d[0];
        s[1] += h * d[1];
        t += h;
    }
    assert!(omega_s * df * t > 2.0 * std::f64::consts::TAU, "the angle wrapped a few times");
    assert!((last - df).abs() < 1e-3 * df, "read {last}, offset {df}");
    let mut v = input_filter_init(6, 0.0, 1.0);
    let slope = -0.5;
    let mut out = 0.0;
    for k in 0..5_000 {
        let vt = 1.0 + slope * k as f64 * h;
        let mut d = [0.0; 1];
        out = filtered_input(6, &v, 0.0, vt, omega_s, Some(&mut d));
        v[0] += h * d[0];
    }
    assert!((out - slope).abs() < 1e-2 * slope.abs(), "read {out}, slope {slope}");
}

/// Integrate `f` (d = f(x)) with RK4 for `steps` of `h`.
fn rk4<const N: usize>(x: &mut [f64; N], h: f64, steps: usize, f: impl Fn(&[f64; N]) -> [f64; N]) {
    for _ in 0..steps {
        let k1 = f(x);
        let mut y = *x;
        for i in 0..N {
            y[i] = x[i] + 0.5 * h * k1[i];
        }
        let k2 = f(&y);
        for i in 0..N {
            y[i] = x[i] + 0.5 * h * k2[i];
        }
        let k3 = f(&y);
        for i in 0..N {
            y[i] = x[i] + h * k3[i];
        }
        let k4 = f(&y);
        for i in 0..N {
            x[i] += h / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i]);
        }
    }
}

/// SEXS against its transfer function: a step dv of Vref (Vt held)
/// gives Efd(t) = Efd0 + K dv (1 - cb e^{-t/TB} - ce e^{-t/TE}), the
/// step response of K (1 + s TA)/((1 + s TB)(1 + s TE)) by partial
/// fractions; checked at every step over 5 s.
#[test]
fn sexs_step_response_matches_its_transfer_function() {
    let e = Sexs { ta_tb: 0.1, tb_s: 10.0, k_pu: 100.0, te_s: 0.05, emin_pu: -50.0, emax_pu: 50.0 };
    e.validate().unwrap();
    let (s0, vref) = e.init(2.0, 1.0).unwrap();
    let mut s = s0;
    let dv = 0.001;
    let (ta, tb, te, k) = (e.ta_tb * e.tb_s, e.tb_s, e.te_s, e.k_pu);
    // Partial fractions of (1 + s TA) / (s (1 + s TB)(1 + s TE)).
    let cb = (tb - ta) / (tb - te);
    let ce = (te - ta) / (te - tb);
    let h = 1e-4;
    let mut worst = 0.0_f64;
    for step in 1..=50_000 {
        rk4(&mut s, h, 1, |x| {
            let mut d = [0.0; 2];
            e.derivatives(x, vref + dv, 1.0, 0.0, &mut d);
            d
        });
        let t = step as f64 * h;
        let want = 2.0 + k * dv * (1.0 - cb * (-t / tb).exp() - ce * (-t / te).exp());
        worst = worst.max((e.efd(&s, vref + dv, 1.0, 0.0) - want).abs());
    }
    assert!(worst < 1e-9, "{worst}");
    // Limits: a large step stops at EMAX, and the output leaves the
    // limit as soon as its input turns (non-windup: nothing to unwind).
    let mut s = s0;
    rk4(&mut s, h, 20_000, |x| {
        let mut d = [0.0; 2];
        e.derivatives(x, vref + 5.0, 1.0, 0.0, &mut d);
        d
    });
    assert_eq!(e.efd(&s, vref + 5.0, 1.0, 0.0), 50.0);
    let mut d = [0.0; 2];
    e.derivatives(&s, vref - 5.0, 1.0, 0.0, &mut d);
    assert!(d[1] < 0.0, "non-windup: leaves the limit at once");
}

/// IEEEST against its transfer function with the lead-lags and the
/// washout (A = 0): the step response of
/// KS s T5 (1 + s T1)(1 + s T3)/((1 + s T2)(1 + s T4)(1 + s T6)) by
/// partial fractions, at every step over 3 s; then the output limits,
/// the voltage cut-off and refused data.
#[test]
fn ieeest_step_response_matches_its_transfer_function() {
    let p = Ieeest {
        mode: 1,
        a: [0.0; 6],
        t_s: [0.5, 0.1, 0.3, 0.05, 2.0, 2.0],
        ks: 10.0,
        lsmax: 1e3,
        lsmin: -1e3,
        vcu: 0.0,
        vcl: 0.0,
    };
    p.validate().unwrap();
    let mut s = p.init(0.0);
    let du = 0.001;
    let [t1, t2, t3, t4, t5, t6] = p.t_s;
    // Y(s)/U(s) = KS T5 s (1+sT1)(1+sT3) / ((1+sT2)(1+sT4)(1+sT6)); step
    // response = KS T5 sum over poles p_i = -1/T_i of residues.
    let poles = [(t2, 1.0 / t2), (t4, 1.0 / t4), (t6, 1.0 / t6)];
    let num = |x: f64| p.ks * t5 * (1.0 + x * t1) * (1.0 + x * t3);
    let want = |t: f64| -> f64 {
        poles
            .iter()
            .map(|&(ti, ai)| {
                let x = -ai;
                let den: f64 = poles.iter().filter(|q| q.0 != ti).map(|&(tj, _)| 1.0 + x * tj).product();
                num(x) / (den * ti) * (-ai * t).exp()
            })
            .sum::<f64>()
            * du
    };
    let h = 1e-4;
    let mut worst = 0.0_f64;
    for step in 1..=30_000 {
        rk4(&mut s, h, 1, |x| {
            let mut d = [0.0; 7];
            p.eval(x, du, 1.0, Some(&mut d));
            d
        });
        let t = step as f64 * h;
        worst = worst.max((p.eval(&s, du, 1.0, None) - want(t)).abs());
    }
    assert!(worst < 1e-9, "{worst}");
    // Limits and cut-off.
    let q = Ieeest { lsmax: 0.01, lsmin: -0.01, vcu: 1.2, vcl: 0.8, ..p };
    let s = q.init(0.0);
    assert_eq!(q.eval(&s, 1.0, 1.0, None), 0.01);
    assert_eq!(q.eval(&s, 1.0, 1.3, None), 0.0);
    assert_eq!(q.eval(&s, 1.0, 0.7, None), 0.0);
    for bad in
        [Ieeest { mode: 7, ..p }, Ieeest { t_s: [0.5, 0.0, 0.3, 0.05, 2.0, 2.0], ..p }, Ieeest { lsmin: 2e3, ..p }]
    {
        assert!(bad.validate().is_err(), "{bad:?}");
    }
}

/// ESDC1A with TB = TC (its lead-lag is 1) or TB = 0 (bypassed) is
/// IEEET1 step for step; with a lag-lead it starts at the same flat
/// point and moves more slowly after a Vref step.
#[test]
fn esdc1a_is_ieeet1_with_a_lead_lag() {
    let dc = ne39_ieeet1(34).unwrap();
    let t1 = Exciter::Ieeet1(dc);
    let step = |e: &Exciter| {
        let (mut s, vref) = e.init(2.0, 1.02, 0.0).unwrap();
        let n = s.len();
        let mut out = Vec::new();
        for _ in 0..2000 {
            let mut k1 = vec![0.0; n];
            e.derivatives(&s, vref + 0.01, 1.02, 0.0, &mut k1);
            for i in 0..n {
                s[i] += 1e-3 * k1[i];
            }
            out.push(e.efd(&s, vref + 0.01, 1.02, 0.0, 0.0));
        }
        out
    };
    let base = step(&t1);
    for (tb, tc) in [(0.0, 0.0), (2.0, 2.0)] {
        let e = Exciter::Esdc1a(Esdc1a { dc, tb_s: tb, tc_s: tc, limits_times_vt: false });
        e.validate().unwrap();
        let got = step(&e);
        let worst = got.iter().zip(&base).fold(0.0_f64, |a, (x, y)| a.max((x - y).abs()));
        assert!(worst < 1e-12, "TB = {tb}, TC = {tc}: {worst}");
    }
    let lagged = step(&Exciter::Esdc1a(Esdc1a { dc, tb_s: 10.0, tc_s: 1.0, limits_times_vt: false }));
    assert!((lagged[0] - base[0]).abs() < 1e-3 && lagged[500] < base[500], "{} vs {}", lagged[500], base[500]);
    assert!(Esdc1a { dc, tb_s: 0.0, tc_s: 1.0, limits_times_vt: false }.validate().is_err());
    // ESDC2A: the limits scale with Vt (at Vt = 0.5 the regulator stops at VRMAX / 2).
    let tight = Ieeet1 { vrmax_pu: 2.0, vrmin_pu: -2.0, ..dc };
    let e2 = Esdc1a { dc: tight, tb_s: 0.0, tc_s: 0.0, limits_times_vt: true };
    let (mut s, vref) = e2.init(1.0, 1.0).unwrap();
    for _ in 0..20_000 {
        let mut d = [0.0; 5];
        e2.derivatives(&s, vref + 1.0, 0.5, 0.0, &mut d);
        for i in 0..5 {
            s[i] += 1e-4 * d[i];
        }
    }
    // An explicit step can carry the state past the limit by one
    // step's increment (the derivative stops only at the limit); what
    // acts is the limited value. Projecting the state back after each
    // step was tried and moved the ANDES comparisons further off
    // (8.0e-5 to 1.3e-4 rad), so it is not done.
    assert!((s[1].min(1.0) - 1.0).abs() < 1e-12 && s[1] >= 1.0, "VR {} at VRMAX Vt = 1.0", s[1]);
    let mut d = [0.0; 5];
    e2.derivatives(&s, vref + 1.0, 0.5, 0.0, &mut d);
    assert_eq!(d[1], 0.0, "held at the limit");
}

/// IEEET1 with the terminal voltage held (no machine), no saturation
/// and wide limits: a step of Vref by dv moves Efd by KA dv / KE in
/// steady state (the final-value theorem on KA / ((1 + s TA)(KE + s TE))
/// with the rate feedback, which vanishes in steady state); checked
/// after 20 s.
#[test]
fn ieeet1_step_settles_at_the_final_value() {
    let e = Ieeet1 {
        tr_s: 0.0,
        ka_pu: 5.0,
        ta_s: 0.06,
        vrmax_pu: 50.0,
        vrmin_pu: -50.0,
        ke_pu: 1.0,
        te_s: 0.5,
        kf_pu: 0.04,
        tf_s: 1.0,
        e1_pu: 1.0,
        se1: 0.0,
        e2_pu: 2.0,
        se2: 0.0,
    };
    let (mut s, vref) = e.init(1.5, 1.0).unwrap();
    let dv = 0.01;
    let h = 1e-4;
    for _ in 0..200_000 {
        let f = |x: &[f64; 4]| {
            let mut d = [0.0; 4];
            e.derivatives(x, vref + dv, 1.0, 0.0, &mut d);
            d
        };
        let k1 = f(&s);
        let mut x2 = s;
        let mut x3 = s;
        let mut x4 = s;
        for i in 0..4 {
            x2[i] = s[i] + 0.5 * h * k1[i];
        }
        let k2 = f(&x2);
        for i in 0..4 {
            x3[i] = s[i] + 0.5 * h * k2[i];
        }
        let k3 = f(&x3);
        for i in 0..4 {
            x4[i] = s[i] + h * k3[i];
        }
        let k4 = f(&x4);
        for i in 0..4 {
            s[i] += h / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i]);
        }
    }
    // Open terminal voltage (Vt fixed): Efd = KA dv / KE more than before
    // (the rate feedback vanishes in steady state).
    let want = 1.5 + e.ka_pu * dv / e.ke_pu;
    assert!((Ieeet1::efd(&s) - want).abs() < 1e-6, "{} vs {want}", Ieeet1::efd(&s));
}

/// VRMAX = 0 and KE = 0 as PSS/E computes them at the start (wecc's
/// ESDC2A data: E2 = 5.31, SE(E2) = 1.049, VRMIN = -3): VRMAX = SE(E2) E2,
/// VRMIN = -VRMAX, KE = VRMAX/(10 Efd0) - SE(Efd0), so the regulator starts
/// at VRMAX/10; read as ANDES does, KE stays 0 and VRMAX means no limit.
#[test]
fn dc_zeros_are_computed_as_psse_does_or_read_as_andes_does() {
    let v = [0.02, 50.0, 0.05, 0.02, 0.0, 0.0, -3.0, 0.0, 0.512, 0.07, 1.3, 0.0, 3.9825, 0.5, 5.31, 1.049];
    let efd0 = 2.4;
    let mut e = Exciter::Esdc1a(Esdc1a::from_constants(&v, true));
    e.resolve_zeros(DcZeros::Psse, efd0);
    let Exciter::Esdc1a(p) = &e else { unreachable!() };
    let vrmax = 1.049 * 5.31;
    assert!((p.dc.vrmax_pu - vrmax).abs() < 1e-12 && p.dc.vrmin_pu == -p.dc.vrmax_pu);
    let se0 = p.dc.saturation().voltage(efd0) / efd0;
    assert!((p.dc.ke_pu - (vrmax / (10.0 * efd0) - se0)).abs() < 1e-12);
    e.validate().unwrap();
    let (s, _) = e.init(efd0, 1.0, 0.0).unwrap();
    assert!((s[1] - vrmax / 10.0).abs() < 1e-12, "VR0 = {}", s[1]);
    let mut a = Exciter::Esdc1a(Esdc1a::from_constants(&v, true));
    a.resolve_zeros(DcZeros::Andes, efd0);
    let Exciter::Esdc1a(q) = &a else { unreachable!() };
    assert_eq!((q.dc.vrmax_pu, q.dc.vrmin_pu, q.dc.ke_pu), (VRMAX_NONE_PU, -3.0, 0.0));
}
