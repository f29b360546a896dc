//! Channel statistics against their parameters, with bounds from the
//! sampling error (N draws: 5 standard errors, so a correct model fails
//! with probability ~1e-6 per check; the seeds are fixed, so the tests are
//! deterministic anyway).

use comm_emulator::*;

const TICK_S: f64 = 1e-6; // 1 us ticks: delays are measured almost continuously

/// Delays (s) of n messages sent one per tick on a link with `spec`.
fn delays(spec: LinkSpec, n: u64, seed: u64) -> Vec<f64> {
    let mut em: Emulator<()> = Emulator::new(vec![spec], seed, TICK_S).unwrap();
    (0..n).filter_map(|k| em.send(0, k, k, ()).ok().map(|at| (at - k) as f64 * TICK_S)).collect()
}

fn mean_sd(x: &[f64]) -> (f64, f64) {
    let n = x.len() as f64;
    let m = x.iter().sum::<f64>() / n;
    (m, (x.iter().map(|v| (v - m).powi(2)).sum::<f64>() / (n - 1.0)).sqrt())
}

fn quantile(x: &[f64], q: f64) -> f64 {
    let mut v = x.to_vec();
    v.sort_by(|a, b| a.total_cmp(b));
    v[((v.len() - 1) as f64 * q).round() as usize]
}

fn jittered(jitter: Jitter) -> LinkSpec {
    LinkSpec {
        delay: DelayModel { base_s: 0.05, jitter, correlation: 0.0, no_reorder: false },
        ..LinkSpec::ideal("l", 0.05)
    }
}

const N: u64 = 200_000;

#[test]
fn constant_delay_rounds_up_to_the_tick() {
    let mut em: Emulator<u32> =
        Emulator::new(vec![LinkSpec::ideal("a", 0.0105), LinkSpec::ideal("b", 0.0)], 1, 1e-3).unwrap();
    assert_eq!(em.send(0, 100, 100, 7), Ok(111));
    assert_eq!(em.send(1, 100, 99, 8), Ok(100));
    let mut out = Vec::new();
    em.deliver_due(100, &mut out);
    assert_eq!(out.len(), 1);
    assert_eq!((out[0].payload, out[0].sample_tick, out[0].deliver_tick), (8, 99, 100));
    em.deliver_due(110, &mut out);
    assert_eq!(out.len(), 1);
    em.deliver_due(111, &mut out);
    assert_eq!(out[1].payload, 7);
    assert!(em.counters(0).balanced() && em.counters(0).delivered == 1);
}

#[test]
fn uniform_jitter_statistics() {
    let d = delays(jittered(Jitter::Uniform { jitter_s: 0.02 }), N, 3);
    let (m, sd) = mean_sd(&d);
    let sd_true = 0.02 / 3f64.sqrt();
    assert!((m - 0.05).abs() < 5.0 * sd_true / (N as f64).sqrt() + TICK_S, "mean {m}");
    assert!((sd - sd_true).abs() / sd_true < 0.01, "sd {sd}");
    // Quantiles of U[30 ms, 70 ms]: 10 % at 34 ms, 90 % at 66 ms.
    assert!((quantile(&d, 0.1) - 0.034).abs() < 3e-4);
    assert!((quantile(&d, 0.9) - 0.066).abs() < 3e-4);
}

#[test]
fn normal_jitter_statistics() {
    let d = delays(jittered(Jitter::Normal { jitter_s: 0.005 }), N, 4);
    let (m, sd) = mean_sd(&d);
    assert!((m - 0.05).abs() < 5.0 * 0.005 / (N as f64).sqrt() + TICK_S, "mean {m}");
    assert!((sd - 0.005).abs() / 0.005 < 0.01, "sd {sd}");
    // Normal quantiles: +-1.2816 sigma at 10 % / 90 %.
    assert!((quantile(&d, 0.9) - (0.05 + 1.2816 * 0.005)).abs() < 1e-4);
    assert!((quantile(&d, 0.5) - 0.05).abs() < 1e-4);
}

#[test]
fn pareto_jitter_has_its_heavy_tail() {
    let d = delays(jittered(Jitter::Pareto { jitter_s: 0.005 }), N, 5);
    let (m, _) = mean_sd(&d);
    // Standardized pareto(3) (x_m = 1: mean 1.5, sd sqrt(3/4)): mean 0,
    // p-quantile ((1 - p)^(-1/3) - 1.5) / sd: median -0.2772, 99 % 3.6276.
    let sd = 0.75f64.sqrt();
    let z = |p: f64| ((1.0 - p).powf(-1.0 / 3.0) - 1.5) / sd;
    assert!((z(0.99) - 3.6276).abs() < 1e-4 && (z(0.5) + 0.2772).abs() < 1e-4);
    // Tolerances: 5 standard errors of the sample quantile,
    // sqrt(p (1 - p) / N) / f(q), with f the density of the delay at q
    // (pareto density 3 x^-4 times sd / jitter).
    let se = |p: f64| {
        let x = (1.0 - p).powf(-1.0 / 3.0);
        (p * (1.0 - p) / N as f64).sqrt() / (3.0 * x.powi(-4) * sd / 0.005)
    };
    assert!((m - 0.05).abs() < 2e-4, "mean {m}");
    let q50 = quantile(&d, 0.5);
    assert!((q50 - (0.05 + z(0.5) * 0.005)).abs() < 5.0 * se(0.5), "median {q50}");
    let q99 = quantile(&d, 0.99);
    assert!((q99 - (0.05 + z(0.99) * 0.005)).abs() < 5.0 * se(0.99), "99 % quantile {q99}");
}

#[test]
fn paretonormal_mixes_both() {
    let d = delays(jittered(Jitter::ParetoNormal { jitter_s: 0.005 }), N, 6);
    let (m, _) = mean_sd(&d);
    // X = 0.25 N + 0.75 P: mean 0 (the variance is finite, so the sample mean
    // converges; the sample sd does not usefully, pareto(3) has no 4th moment).
    assert!((m - 0.05).abs() < 1e-4, "mean {m}");
    // Its right tail is heavier than a normal of the same sd (0.7906 * jitter):
    // the 99.9 % quantile lies beyond that normal's 3.09 sd.
    assert!(quantile(&d, 0.999) > 0.05 + 3.09 * 0.7906 * 0.005);
    // And its left tail is lighter: the pareto part is bounded below at -0.577.
    assert!(quantile(&d, 0.001) > 0.05 - 3.09 * 0.7906 * 0.005);
}

#[test]
fn correlation_couples_successive_delays() {
    let lag1 = |c: f64| {
        let spec = LinkSpec {
            delay: DelayModel {
                base_s: 0.05,
                jitter: Jitter::Uniform { jitter_s: 0.02 },
                correlation: c,
                no_reorder: false,
            },
            ..LinkSpec::ideal("l", 0.0)
        };
        let d = delays(spec, 50_000, 7);
        let (m, sd) = mean_sd(&d);
        d.windows(2).map(|w| (w[0] - m) * (w[1] - m)).sum::<f64>() / ((d.len() - 1) as f64 * sd * sd)
    };
    assert!(lag1(0.0).abs() < 0.03);
    // u_k = (1 - c) u_new + c u_{k-1} is AR(1) with coefficient c.
    assert!((lag1(0.8) - 0.8).abs() < 0.03, "{}", lag1(0.8));
}

#[test]
fn no_reorder_keeps_fifo() {
    let spec = LinkSpec {
        delay: DelayModel {
            base_s: 0.01,
            jitter: Jitter::Normal { jitter_s: 0.01 },
            correlation: 0.0,
            no_reorder: true,
        },
        ..LinkSpec::ideal("l", 0.0)
    };
    let mut em: Emulator<u64> = Emulator::new(vec![spec], 8, 1e-3).unwrap();
    let mut out = Vec::new();
    for k in 0..5000 {
        em.send(0, k, k, k).unwrap();
        em.deliver_due(k, &mut out);
    }
    em.deliver_due(u64::MAX, &mut out);
    assert_eq!(out.len(), 5000);
    assert!(out.windows(2).all(|w| w[0].payload < w[1].payload));
    // Without the option the same jitter reorders.
    let spec = LinkSpec { delay: DelayModel { no_reorder: false, ..em.spec(0).delay.clone() }, ..em.spec(0).clone() };
    let mut em: Emulator<u64> = Emulator::new(vec![spec], 8, 1e-3).unwrap();
    let mut out = Vec::new();
    for k in 0..5000 {
        em.send(0, k, k, k).unwrap();
    }
    em.deliver_due(u64::MAX, &mut out);
    assert!(out.windows(2).any(|w| w[0].payload > w[1].payload));
}

#[test]
fn bernoulli_loss_rate() {
    let p = 0.1;
    let spec = LinkSpec { loss: Loss::Bernoulli { p, correlation: 0.0 }, ..LinkSpec::ideal("l", 0.0) };
    let mut em: Emulator<()> = Emulator::new(vec![spec], 9, 1e-3).unwrap();
    for k in 0..N {
        let _ = em.send(0, k, k, ());
    }
    let c = em.counters(0);
    let rate = c.dropped_loss as f64 / N as f64;
    assert!((rate - p).abs() < 5.0 * (p * (1.0 - p) / N as f64).sqrt(), "{rate}");
    assert!(c.balanced());
}

/// Gilbert-Elliott with loss only in Bad (netem h = 0, k = 1): losses come
/// in bursts whose length is geometric with mean 1/r, and the long-run loss
/// rate is p / (p + r).
#[test]
fn gilbert_elliott_bursts_match_theory() {
    let (p, r) = (0.02, 0.25);
    let spec =
        LinkSpec { loss: Loss::GilbertElliott { p, r, loss_good: 0.0, loss_bad: 1.0 }, ..LinkSpec::ideal("l", 0.0) };
    let mut em: Emulator<()> = Emulator::new(vec![spec], 10, 1e-3).unwrap();
    let lost: Vec<bool> = (0..1_000_000u64).map(|k| em.send(0, k, k, ()).is_err()).collect();
    let rate = lost.iter().filter(|&&l| l).count() as f64 / lost.len() as f64;
    assert!((rate - p / (p + r)).abs() < 0.005, "rate {rate}");
    let mut bursts = Vec::new();
    let mut run = 0;
    for &l in &lost {
        if l {
            run += 1;
        } else if run > 0 {
            bursts.push(run as f64);
            run = 0;
        }
    }
    let (m, _) = mean_sd(&bursts);
    // Bursts: ~ 1e6 * rate / 4 = 18,000 of them; sd of the length ~ sqrt(1-r)/r = 3.5.
    assert!((m - 1.0 / r).abs() < 5.0 * 3.5 / (bursts.len() as f64).sqrt(), "mean burst {m}");
}

#[test]
fn outage_delivers_nothing_inside_and_everything_outside() {
    let spec = LinkSpec { outages: vec![Window { from_tick: 100, to_tick: 200 }], ..LinkSpec::ideal("l", 0.005) };
    let mut em: Emulator<u64> = Emulator::new(vec![spec], 11, 1e-3).unwrap();
    let mut out = Vec::new();
    for k in 0..400 {
        let _ = em.send(0, k, k, k);
        let before = out.len();
        em.deliver_due(k, &mut out);
        if (100..200).contains(&k) {
            assert_eq!(out.len(), before, "delivered inside the outage at tick {k}");
        }
        assert!(em.counters(0).balanced());
    }
    em.deliver_due(u64::MAX, &mut out);
    let got: Vec<u64> = out.iter().map(|e| e.payload).collect();
    // 5-tick delay: sent at 95..=99 would arrive inside the window (lost in
    // flight); sent at 100..199 are lost; everything else arrives.
    let want: Vec<u64> = (0..400).filter(|k| !(95..200).contains(k)).collect();
    assert_eq!(got, want);
    assert_eq!(em.counters(0).dropped_outage, 105);
}

#[test]
fn dos_window_raises_delay_and_loss() {
    let dos = Dos { window: Window { from_tick: 1000, to_tick: 2000 }, extra_delay_s: 0.1, extra_loss_p: 0.5 };
    let spec = LinkSpec { dos: vec![dos], ..LinkSpec::ideal("l", 0.01) };
    let mut em: Emulator<()> = Emulator::new(vec![spec], 12, 1e-3).unwrap();
    let mut lost_in = 0;
    for k in 0..3000u64 {
        match em.send(0, k, k, ()) {
            Ok(at) => assert_eq!(at - k, if (1000..2000).contains(&k) { 110 } else { 10 }),
            Err(DropCause::Loss) => {
                assert!((1000..2000).contains(&k));
                lost_in += 1;
            }
            Err(e) => panic!("{e:?}"),
        }
    }
    assert!((lost_in as f64 - 500.0).abs() < 5.0 * (1000.0f64 * 0.25).sqrt(), "{lost_in}");
}

#[test]
fn same_seed_same_log_and_streams_are_independent() {
    let spec = LinkSpec {
        delay: DelayModel {
            base_s: 0.02,
            jitter: Jitter::Normal { jitter_s: 0.01 },
            correlation: 0.3,
            no_reorder: false,
        },
        loss: Loss::Bernoulli { p: 0.2, correlation: 0.0 },
        ..LinkSpec::ideal("l", 0.0)
    };
    let run = |seed: u64, links: usize| {
        let mut em: Emulator<()> = Emulator::new(vec![spec.clone(); links], seed, 1e-3).unwrap().with_log();
        for k in 0..2000 {
            for l in 0..links {
                let _ = em.send(l, k, k, ());
            }
        }
        em.log.unwrap()
    };
    assert_eq!(run(42, 2), run(42, 2));
    assert_ne!(run(42, 2), run(43, 2));
    // Link 0's fates do not depend on how many other links there are.
    let a: Vec<_> = run(42, 1).into_iter().map(|e| e.fate).collect();
    let b: Vec<_> = run(42, 3).into_iter().filter(|e| e.link == 0).map(|e| e.fate).collect();
    assert_eq!(a, b);
}

#[test]
fn bad_parameters_name_the_link() {
    let mut spec = LinkSpec::ideal("G3->ctrl", -0.01);
    assert!(Emulator::<()>::new(vec![spec.clone()], 1, 1e-3).err().unwrap().to_string().contains("G3->ctrl"));
    spec.delay.base_s = 0.01;
    spec.loss = Loss::Bernoulli { p: 1.5, correlation: 0.0 };
    assert!(Emulator::<()>::new(vec![spec.clone()], 1, 1e-3).err().unwrap().to_string().contains("loss probability"));
    spec.loss = Loss::None;
    spec.outages = vec![Window { from_tick: 5, to_tick: 5 }];
    assert!(Emulator::<()>::new(vec![spec], 1, 1e-3).err().unwrap().to_string().contains("empty"));
}

/// The lookahead bound: no draw is ever delivered earlier than
/// `min_delay_ticks` after its sending tick.
#[test]
fn no_message_arrives_before_the_minimum_delay() {
    let tick_s = 0.001;
    for jitter in [
        Jitter::None,
        Jitter::Uniform { jitter_s: 0.004 },
        Jitter::Pareto { jitter_s: 0.004 },
        Jitter::Normal { jitter_s: 0.004 },
        Jitter::ParetoNormal { jitter_s: 0.004 },
    ] {
        let delay = DelayModel { base_s: 0.005, jitter: jitter.clone(), correlation: 0.3, no_reorder: false };
        let min = delay.min_delay_ticks(tick_s);
        let spec = LinkSpec { delay, ..LinkSpec::ideal("l", 0.0) };
        let mut emu: Emulator<u64> = Emulator::new(vec![spec], 3, tick_s).unwrap();
        let mut earliest = u64::MAX;
        for k in 0..20_000u64 {
            if let Ok(at) = emu.send(0, k, k, k) {
                earliest = earliest.min(at - k);
            }
        }
        assert!(earliest >= min, "{jitter:?}: delivered after {earliest} ticks, bound {min}");
        match jitter {
            Jitter::None => assert_eq!(min, 5),
            Jitter::Uniform { .. } => assert_eq!(min, 1),
            Jitter::Pareto { .. } => assert_eq!(min, 3),
            _ => assert_eq!(min, 0),
        }
    }
}

mod netem;
