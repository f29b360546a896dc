//! netem's models against their closed forms (or netem's own table
//! arithmetic), and the bottleneck against queueing theory. Bounds are 5
//! standard errors of the statistic (stated per test); seeds are fixed.

use comm_emulator::*;
use std::sync::Arc;

/// Debian's iproute2 installs netem's tables here (the CI installs
/// iproute2 when they are missing); read as they ship, unedited.
const TC_TABLES: &str = "/usr/lib/x86_64-linux-gnu/tc";

fn table(name: &str) -> Arc<DistTable> {
    let path = format!("{TC_TABLES}/{name}.dist");
    let text = std::fs::read_to_string(&path).unwrap_or_else(|e| panic!("{path}: {e} (install iproute2)"));
    Arc::new(DistTable::parse(&text, &path).unwrap())
}

fn link(name: &str) -> LinkSpec {
    LinkSpec::ideal(name, 0.0)
}

/// Fates of n messages sent one per tick.
fn fates(spec: LinkSpec, n: u64, tick_s: f64, seed: u64) -> (Vec<Result<u64, DropCause>>, Counters) {
    let mut em: Emulator<()> = Emulator::new(vec![spec], seed, tick_s).unwrap();
    let f = (0..n).map(|k| em.send(0, k, k, ()).map(|at| at - k)).collect();
    (f, em.counters(0))
}

fn mean_sd(x: &[f64]) -> (f64, f64) {
    let n = x.len() as f64;
    let m = x.iter().sum::<f64>() / n;
    (m, (x.iter().map(|v| (v - m).powi(2)).sum::<f64>() / (n - 1.0)).sqrt())
}

/// 5 binomial standard errors of a rate p over n trials.
fn five_se(p: f64, n: f64) -> f64 {
    5.0 * (p * (1.0 - p) / n).sqrt()
}

#[test]
fn the_shipped_tables_read_as_netem_reads_them() {
    for name in ["normal", "pareto", "paretonormal", "experimental"] {
        let t = table(name);
        assert!(t.entries.len() > 1000, "{name}: {} entries", t.entries.len());
        let (m, sd) = t.mean_sd();
        // Tables are standardized (mean 0, sigma 1) before netem's
        // fixed point cuts them to [-4, 4): the normal keeps sigma 1, the
        // heavy-tailed ones lose their tails beyond 4 and keep 0.82-0.88
        // (pareto 0.820, paretonormal 0.834, experimental 0.879 as shipped).
        assert!(m.abs() < 0.05, "{name}: mean {m}");
        let (lo, hi) = if name == "normal" { (0.99, 1.01) } else { (0.75, 0.95) };
        assert!(sd > lo && sd < hi, "{name}: sd {sd}");
    }
    // The normal table against the closed-form quantile: the table lists
    // the distribution at evenly spaced probabilities, so entry i is close
    // to the normal quantile at (i + 0.5) / n (away from the cut tails).
    let t = table("normal");
    let n = t.entries.len();
    for i in (n / 20..n - n / 20).step_by(n / 40) {
        let x = t.entries[i] as f64 / dist::DIST_SCALE;
        let z = comm_emulator::rng::normal_quantile((i as f64 + 0.5) / n as f64);
        assert!((x - z).abs() < 0.02, "entry {i}: {x} against {z}");
    }
}

#[test]
fn table_jitter_follows_the_table_with_netem_arithmetic() {
    let tick_s = 1e-6;
    let n = 200_000u64;
    for name in ["normal", "pareto", "experimental"] {
        let t = table(name);
        let jitter_s = 0.004;
        let spec = LinkSpec {
            delay: DelayModel {
                base_s: 0.02,
                jitter: Jitter::Table { jitter_s, table: t.clone() },
                correlation: 0.0,
                no_reorder: false,
            },
            ..link("t")
        };
        let (f, _) = fates(spec, n, tick_s, 5);
        let d: Vec<f64> = f.iter().map(|r| *r.as_ref().unwrap() as f64 * tick_s).collect();
        let (m, sd) = mean_sd(&d);
        let (tm, tsd) = t.mean_sd();
        let (want_m, want_sd) = (0.02 + jitter_s * tm, jitter_s * tsd);
        // The mean within 5 standard errors (+ one tick of rounding up).
        assert!((m - want_m).abs() < 5.0 * want_sd / (n as f64).sqrt() + tick_s, "{name}: mean {m} vs {want_m}");
        assert!((sd - want_sd).abs() / want_sd < 0.02, "{name}: sd {sd} vs {want_sd}");
        // Quantiles: the table's own, delay = base + jitter * entry / 8192.
        let mut sorted = t.entries.clone();
        sorted.sort();
        let mut dd = d.clone();
        dd.sort_by(|a, b| a.total_cmp(b));
        for q in [0.1, 0.5, 0.9, 0.99] {
            let e = sorted[((sorted.len() - 1) as f64 * q).round() as usize] as f64 / dist::DIST_SCALE;
            let want = 0.02 + jitter_s * e;
            let got = dd[((dd.len() - 1) as f64 * q).round() as usize];
            // Neighbouring entries differ by at most ~0.05 sigma in the body.
            assert!((got - want).abs() < 0.1 * jitter_s + tick_s, "{name} q{q}: {got} vs {want}");
        }
    }
}

#[test]
fn a_bad_table_is_refused_by_file_and_line() {
    let e = DistTable::parse("# ok\n 1 2 3\n 4 x 5\n", "my.dist").unwrap_err();
    assert_eq!(e.to_string(), "my.dist:3: 'x' is not a table entry (an integer in -32768..=32767)");
    let e = DistTable::parse("1\n40000\n", "big.dist").unwrap_err();
    assert!(e.to_string().starts_with("big.dist:2: '40000'"), "{e}");
    let e = DistTable::parse("# nothing\n\n", "empty.dist").unwrap_err();
    assert!(e.to_string().contains("empty.dist: holds no table entries"), "{e}");
    let long = "1 ".repeat(dist::MAX_ENTRIES + 1);
    assert!(DistTable::parse(&long, "long.dist").unwrap_err().to_string().contains("more than 16384"));
}

/// Lengths of runs of consecutive losses.
fn bursts(f: &[Result<u64, DropCause>]) -> Vec<usize> {
    let mut out = vec![];
    let mut run = 0;
    for r in f {
        if r.is_err() {
            run += 1;
        } else if run > 0 {
            out.push(run);
            run = 0;
        }
    }
    out
}

#[test]
fn four_state_loss_rate_and_bursts_match_the_chain() {
    let n = 400_000;
    // With p14 = 0 every loss is in state 3, whose stay lasts 1/(p31 + p32).
    for (p13, p31, p32, p23, p14) in [(0.02, 0.3, 0.1, 0.05, 0.0), (0.01, 0.5, 0.2, 0.1, 0.005)] {
        let loss = Loss::FourState { p13, p31, p32, p23, p14 };
        let (f, c) = fates(LinkSpec { loss, ..link("s") }, n, 1e-3, 21);
        let rate = c.dropped_loss as f64 / n as f64;
        let want = loss.stationary_rate();
        // Markov-correlated losses: bursts of mean length b inflate the
        // variance about b times; 5 such standard errors.
        let b = 1.0 / (p31 + p32);
        assert!((rate - want).abs() < five_se(want, n as f64) * b.sqrt() * 2.0, "rate {rate} vs {want}");
        if p14 == 0.0 {
            let runs = bursts(&f);
            let mean = runs.iter().sum::<usize>() as f64 / runs.len() as f64;
            // Consecutive stays in 3 with transmissions between count apart.
            let sd = (1.0 - 1.0 / b).sqrt() * b;
            assert!((mean - b).abs() < 5.0 * sd / (runs.len() as f64).sqrt(), "bursts {mean} vs {b}");
        }
    }
    // tc's reading of `loss state p13` alone: p31 = 1 - p13, p32 = 0,
    // p23 = 1, p14 = 0, the Bernoulli model.
    let p = 0.05;
    let loss = Loss::FourState { p13: p, p31: 1.0 - p, p32: 0.0, p23: 1.0, p14: 0.0 };
    assert!((loss.stationary_rate() - p).abs() < 1e-9);
}

#[test]
fn gilbert_elliott_rate_matches_its_stationary_formula() {
    let n = 400_000;
    let (p, r, loss_good, loss_bad) = (0.02, 0.2, 0.01, 0.6);
    let loss = Loss::GilbertElliott { p, r, loss_good, loss_bad };
    let (_, c) = fates(LinkSpec { loss, ..link("g") }, n, 1e-3, 22);
    let rate = c.dropped_loss as f64 / n as f64;
    let want = (r * loss_good + p * loss_bad) / (p + r);
    // Bad periods last 1/r = 5 messages: variance up to ~5x binomial.
    assert!((rate - want).abs() < five_se(want, n as f64) * 5f64.sqrt(), "rate {rate} vs {want}");
}

#[test]
fn correlated_random_loss_clusters() {
    let n = 400_000;
    let cond = |p: f64, c: f64| {
        let (f, _) = fates(LinkSpec { loss: Loss::Bernoulli { p, correlation: c }, ..link("c") }, n, 1e-3, 23);
        let lost: Vec<bool> = f.iter().map(|r| r.is_err()).collect();
        let after_loss = lost.windows(2).filter(|w| w[0]).count() as f64;
        let both = lost.windows(2).filter(|w| w[0] && w[1]).count() as f64;
        (both / after_loss, lost.iter().filter(|&&l| l).count() as f64 / n as f64)
    };
    let (p_ll0, rate0) = cond(0.3, 0.0);
    assert!((rate0 - 0.3).abs() < five_se(0.3, n as f64));
    assert!((p_ll0 - 0.3).abs() < five_se(0.3, rate0 * n as f64), "independent: {p_ll0}");
    // netem's correlation blends uniforms: a loss makes the next more
    // likely, and the blend is not uniform, so the rate falls below p.
    let (p_ll, rate) = cond(0.3, 0.25);
    assert!(p_ll > rate + five_se(rate, rate * n as f64), "P(loss | loss) = {p_ll}, rate {rate}");
    assert!(rate < 0.3 - five_se(0.3, n as f64), "rate {rate} with correlation 0.25");
    // How far: `loss random 10% 50%` loses about 0.1 % (docs/netem.md).
    let (_, rate) = cond(0.1, 0.5);
    assert!(rate < 0.005, "rate {rate} for loss 10 % with correlation 50 %");
}

#[test]
fn duplication_and_corruption_rates_and_what_they_deliver() {
    let n = 200_000u64;
    let spec = LinkSpec {
        duplicate: Chance { p: 0.05, correlation: 0.0 },
        corrupt: Corrupt { chance: Chance { p: 0.02, correlation: 0.0 }, deliver: false },
        ..LinkSpec::ideal("d", 0.003)
    };
    let mut em: Emulator<u64> = Emulator::new(vec![spec.clone()], 31, 1e-3).unwrap();
    let mut out = vec![];
    for k in 0..n {
        let _ = em.send(0, k, k, k);
        em.deliver_due(k, &mut out);
    }
    em.deliver_due(u64::MAX, &mut out);
    let c = em.counters(0);
    assert!(c.balanced(), "{c:?}");
    let dup = c.duplicated as f64 / n as f64;
    assert!((dup - 0.05).abs() < five_se(0.05, n as f64), "duplicated {dup}");
    // Originals and copies are corrupted alike: p of everything that arrives.
    let arrived = (n + c.duplicated) as f64;
    let cor = c.corrupted as f64 / arrived;
    assert!((cor - 0.02).abs() < five_se(0.02, arrived), "corrupted {cor}");
    assert_eq!(c.dropped_corrupt, c.corrupted, "the receiver's checksum drops every corrupted message");
    assert_eq!(out.len() as u64, c.delivered);
    assert!(out.iter().all(|e| e.corrupt_bit.is_none()));
    assert_eq!(out.iter().filter(|e| e.copy).count() as u64, c.duplicated - count_dropped_copies(&spec, n));
    // Delivered corrupted: each carries the bit to flip.
    let spec = LinkSpec { corrupt: Corrupt { deliver: true, ..spec.corrupt }, ..spec };
    let mut em: Emulator<u64> = Emulator::new(vec![spec], 31, 1e-3).unwrap();
    let mut out = vec![];
    for k in 0..n {
        let _ = em.send(0, k, k, k);
    }
    em.deliver_due(u64::MAX, &mut out);
    let c = em.counters(0);
    assert_eq!(c.dropped_corrupt, 0);
    assert_eq!(out.iter().filter(|e| e.corrupt_bit.is_some()).count() as u64, c.corrupted);
}

/// Copies dropped by the checksum in the run above (the same seed).
fn count_dropped_copies(spec: &LinkSpec, n: u64) -> u64 {
    let mut em: Emulator<u64> = Emulator::new(vec![spec.clone()], 31, 1e-3).unwrap().with_log();
    for k in 0..n {
        let _ = em.send(0, k, k, k);
    }
    // Every second log entry of a duplicated message is its copy; the
    // emulator logs an original and then its copy with consecutive seqs.
    let log = em.log.as_ref().unwrap();
    let mut dropped = 0;
    let mut i = 0;
    while i < log.len() {
        if i + 1 < log.len() && log[i + 1].sent_tick == log[i].sent_tick {
            dropped += log[i + 1].fate.is_err() as u64;
            i += 2;
        } else {
            i += 1;
        }
    }
    dropped
}

#[test]
fn reordering_sends_one_in_gap_plus_one_over_p_at_once() {
    let n = 300_000u64;
    for (p, gap) in [(0.25, 5u32), (0.5, 1)] {
        let spec = LinkSpec {
            reorder: Reorder { chance: Chance { p, correlation: 0.0 }, gap },
            ..LinkSpec::ideal("r", 0.010)
        };
        let (f, c) = fates(spec, n, 1e-3, 41);
        let at_once = f.iter().filter(|r| **r == Ok(0)).count() as f64 / n as f64;
        // A cycle: `gap` messages with their delay, then each further one
        // at once with probability p: mean length gap + 1/p.
        let want = 1.0 / (gap as f64 + 1.0 / p);
        assert!((at_once - want).abs() < five_se(want, n as f64), "p {p} gap {gap}: {at_once} vs {want}");
        // Each overtakes the 10 ms of messages in flight before it.
        assert_eq!(c.reordered as f64, at_once * n as f64);
    }
}

#[test]
fn a_saturated_link_delays_by_the_serialization_time_and_drops_at_the_limit() {
    let tick_s = 1e-6;
    // 1 Mbit/s, 100-byte messages + 28 bytes of overhead: 1.024 ms each.
    let rate = Rate { bits_per_s: 1e6, overhead_bytes: 28, limit: 10, opportunities: None };
    let spec = LinkSpec { rate: Some(rate.clone()), message_bytes: 100, ..LinkSpec::ideal("q", 0.002) };
    let mut em: Emulator<()> = Emulator::new(vec![spec], 1, tick_s).unwrap();
    let s = rate.serialization_s(100);
    assert!((s - 1.024e-3).abs() < 1e-12);
    // A burst of 15 at tick 0: the first 10 fill the queue, 5 tail-dropped.
    let fates: Vec<_> = (0..15).map(|_| em.send(0, 0, 0, ())).collect();
    for (i, f) in fates.iter().enumerate() {
        if i < 10 {
            let want = (((i + 1) as f64 * s + 0.002) / tick_s - 1e-9).ceil() as u64;
            assert_eq!(*f, Ok(want), "message {i}");
        } else {
            assert_eq!(*f, Err(DropCause::Queue), "message {i}");
        }
    }
    // Once the first has left, there is room for exactly one more.
    let k1 = (s / tick_s).ceil() as u64;
    assert!(em.send(0, k1, k1, ()).is_ok());
    assert_eq!(em.send(0, k1, k1, ()), Err(DropCause::Queue));
    let c = em.counters(0);
    assert_eq!((c.dropped_queue, c.in_flight), (6, 11));
}

/// Mean and 5 batch-means standard errors of a correlated series.
fn mean_and_five_se(x: &[f64]) -> (f64, f64) {
    let batches = 100;
    let per = x.len() / batches;
    let means: Vec<f64> = x.chunks(per).take(batches).map(|c| c.iter().sum::<f64>() / c.len() as f64).collect();
    let (m, sd) = mean_sd(&means);
    (m, 5.0 * sd / (batches as f64).sqrt())
}

#[test]
fn a_poisson_flood_queues_as_m_d_1() {
    // 10 Mbit/s; a Poisson flood of 1000-byte packets (0.8 ms each) at 80 %
    // of the capacity. Probes of 1 byte every ms see the queue's
    // time-average waiting time (their own load is 0.08 %), which for
    // M/D/1 is rho S / (2 (1 - rho)) = 1.6 ms.
    let tick_s = 1e-6;
    let rate = Rate { bits_per_s: 10e6, overhead_bytes: 0, limit: 100_000, opportunities: None };
    let flood = Flood {
        id: 0,
        window: Window { from_tick: 0, to_tick: u64::MAX },
        bits_per_s: 8e6,
        packet_bytes: 1000,
        poisson: true,
    };
    let spec =
        LinkSpec { rate: Some(rate.clone()), message_bytes: 1, floods: vec![flood], ..LinkSpec::ideal("f", 0.0) };
    let mut em: Emulator<()> = Emulator::new(vec![spec], 7, tick_s).unwrap();
    let s_probe = rate.serialization_s(1);
    let every = 1000u64;
    let waits: Vec<f64> = (0..200_000u64)
        .map(|i| {
            let k = i * every;
            (em.send(0, k, k, ()).unwrap() - k) as f64 * tick_s - s_probe
        })
        .collect();
    let (rho, s) = (0.8, 0.8e-3);
    let want = rho * s / (2.0 * (1.0 - rho));
    let (m, se5) = mean_and_five_se(&waits[1000..]);
    assert!((m - want).abs() < se5 + tick_s, "mean wait {m} s vs M/D/1 {want} s (5 se {se5})");
    let fc = em.flood_counters(0);
    let offered = fc.sent as f64 * 1000.0 * 8.0 / (200_000.0 * every as f64 * tick_s);
    assert!((offered / 8e6 - 1.0).abs() < 0.01, "flood offered {offered} bit/s");
}

#[test]
fn a_flood_moves_only_its_own_link_and_only_through_the_queue() {
    let tick_s = 1e-4;
    let rate = Rate { bits_per_s: 1e6, overhead_bytes: 28, limit: 1000, opportunities: None };
    let jitter =
        DelayModel { base_s: 0.005, jitter: Jitter::Normal { jitter_s: 0.001 }, correlation: 0.0, no_reorder: false };
    let base = LinkSpec { rate: Some(rate), message_bytes: 56, delay: jitter, ..link("a") };
    let flood = Flood {
        id: 0,
        window: Window { from_tick: 1000, to_tick: 3000 },
        bits_per_s: 0.9e6,
        packet_bytes: 500,
        poisson: true,
    };
    let flooded = LinkSpec { floods: vec![flood], ..base.clone() };
    let run = |specs: Vec<LinkSpec>| {
        let mut em: Emulator<()> = Emulator::new(specs, 9, tick_s).unwrap();
        let mut d = vec![vec![]; em.n_links()];
        for k in (0..5000u64).step_by(10) {
            for (l, dl) in d.iter_mut().enumerate() {
                dl.push(em.send(l, k, k, ()).map(|at| at - k));
            }
        }
        d
    };
    let quiet = run(vec![base.clone(), base.clone()]);
    let loud = run(vec![flooded, base]);
    assert_eq!(quiet[1], loud[1], "the other link is untouched");
    let (before, during): (Vec<_>, Vec<_>) = (0..loud[0].len()).partition(|&i| i * 10 < 1000);
    assert!(before.iter().all(|&i| loud[0][i] == quiet[0][i]), "nothing changes before the flood");
    // During it, every delivered message is at least as late as without,
    // and on average clearly later (the queue's wait).
    let later: Vec<i64> = during
        .iter()
        .filter_map(|&i| Some(*loud[0][i].as_ref().ok()? as i64 - *quiet[0][i].as_ref().ok()? as i64))
        .collect();
    assert!(later.iter().all(|&d| d >= 0));
    let mean_ticks = later.iter().sum::<i64>() as f64 / later.len() as f64;
    assert!(mean_ticks * tick_s > 1e-3, "mean extra delay {} s", mean_ticks * tick_s);
}

#[test]
fn delay_counts_give_exact_quantiles() {
    let mut c = DelayCounts::default();
    for d in [3u64, 1, 2, 2, 10, 2, 1, 4, 2, 3] {
        c.record(d);
    }
    // Sorted: 1 1 2 2 2 2 3 3 4 10.
    assert_eq!(c.quantile_ticks(0.5), Some(2));
    assert_eq!(c.quantile_ticks(0.99), Some(10));
    assert_eq!(c.quantile_ticks(0.1), Some(1));
    let s = c.summary(1e-3);
    assert!((s.mean_ms.unwrap() - 3.0).abs() < 1e-12);
    assert_eq!(DelayCounts::default().summary(1e-3).mean_ms, None);
}

#[test]
fn bad_new_parameters_name_the_link() {
    let bad = |spec: LinkSpec, words: &str| {
        let e = Emulator::<()>::new(vec![spec], 1, 1e-3).err().unwrap().to_string();
        assert!(e.contains("x->y") && e.contains(words), "{e}");
    };
    let l = LinkSpec::ideal("x->y", 0.01);
    let rate = Rate { bits_per_s: 1e6, overhead_bytes: 0, limit: 10, opportunities: None };
    bad(LinkSpec { rate: Some(Rate { bits_per_s: -1.0, ..rate.clone() }), ..l.clone() }, "rate");
    bad(LinkSpec { rate: Some(Rate { limit: 0, ..rate }), ..l.clone() }, "queue limit");
    bad(LinkSpec { duplicate: Chance { p: 1.5, correlation: 0.0 }, ..l.clone() }, "duplicate probability");
    bad(
        LinkSpec { reorder: Reorder { chance: Chance { p: 0.1, correlation: 1.0 }, gap: 1 }, ..l.clone() },
        "reorder correlation",
    );
    let mut nr = l.clone();
    nr.delay.no_reorder = true;
    bad(LinkSpec { reorder: Reorder { chance: Chance { p: 0.1, correlation: 0.0 }, gap: 1 }, ..nr }, "no_reorder");
    let flood = Flood {
        id: 0,
        window: Window { from_tick: 0, to_tick: 10 },
        bits_per_s: 1e5,
        packet_bytes: 100,
        poisson: true,
    };
    bad(LinkSpec { floods: vec![flood], ..l.clone() }, "has none");
    bad(LinkSpec { loss: Loss::FourState { p13: 0.6, p31: 0.5, p32: 0.0, p23: 1.0, p14: 0.6 }, ..l }, "p13 + p14");
}

/// A payload of (value, stamp) for the attack tests.
type Msg = (f64, u64);

fn tamper(m: &mut Msg, t: Tamper) {
    match t {
        Tamper::Bias { offset, fields } if fields & 1 != 0 => m.0 += offset,
        Tamper::Scale { factor, fields } if fields & 1 != 0 => m.0 *= factor,
        Tamper::Restamp { sample_tick } => m.1 = sample_tick,
        _ => {}
    }
}

/// What a link delivers, one message sent per tick with value = tick.
fn attacked(tampering: Tampering, window: Window) -> (Vec<Envelope<Msg>>, Counters) {
    let spec = LinkSpec { attacks: vec![Attack { window, tampering, fields: 1 }], ..LinkSpec::ideal("a", 0.002) };
    let mut em: Emulator<Msg> = Emulator::new(vec![spec], 1, 1e-3).unwrap().with_tamperer(tamper);
    let mut out = vec![];
    for k in 0..100u64 {
        em.send(0, k, k, (k as f64, k)).unwrap();
        em.deliver_due(k, &mut out);
    }
    em.deliver_due(u64::MAX, &mut out);
    (out, em.counters(0))
}

#[test]
fn data_attacks_rewrite_what_the_link_carries_in_their_window_only() {
    let w = Window { from_tick: 40, to_tick: 60 };
    let inside = |e: &Envelope<Msg>| w.contains(e.sent_tick);
    let (bias, c) = attacked(Tampering::Bias { offset: 0.5 }, w);
    assert_eq!(c.tampered, 20);
    for e in &bias {
        let want = e.sent_tick as f64 + if inside(e) { 0.5 } else { 0.0 };
        assert_eq!(e.payload, (want, e.sent_tick), "tick {}", e.sent_tick);
    }
    let (scale, _) = attacked(Tampering::Scale { factor: 2.0 }, w);
    assert!(scale.iter().all(|e| e.payload.0 == e.sent_tick as f64 * if inside(e) { 2.0 } else { 1.0 }));
    // Replay: the message of 15 ticks earlier, stamped as sent now.
    let (replay, c) = attacked(Tampering::Replay { lag_ticks: 15 }, w);
    assert_eq!(c.tampered, 20);
    for e in &replay {
        let value = if inside(e) { (e.sent_tick - 15) as f64 } else { e.sent_tick as f64 };
        assert_eq!(e.payload, (value, e.sent_tick), "tick {}", e.sent_tick);
    }
    // Freeze: the window's first message, again and again, stamped fresh.
    let (freeze, _) = attacked(Tampering::Freeze, w);
    for e in &freeze {
        let value = if inside(e) { 40.0 } else { e.sent_tick as f64 };
        assert_eq!(e.payload, (value, e.sent_tick), "tick {}", e.sent_tick);
    }
    // The channel itself is untouched: the same deliveries at the same ticks.
    let (plain, c0) = attacked(Tampering::Bias { offset: 0.0 }, Window { from_tick: 200, to_tick: 300 });
    assert_eq!(c0.tampered, 0);
    let ticks = |v: &[Envelope<Msg>]| v.iter().map(|e| (e.sent_tick, e.deliver_tick)).collect::<Vec<_>>();
    for v in [&bias, &scale, &replay, &freeze] {
        assert_eq!(ticks(v), ticks(&plain));
    }
}

#[test]
fn a_live_replay_records_its_lag_first() {
    let spec = LinkSpec::ideal("a", 0.0);
    let mut em: Emulator<Msg> = Emulator::new(vec![spec], 1, 1e-3).unwrap().with_tamperer(tamper);
    let mut out = vec![];
    for k in 0..50u64 {
        if k == 20 {
            em.add_attack(
                0,
                Attack {
                    window: Window { from_tick: 20, to_tick: u64::MAX },
                    tampering: Tampering::Replay { lag_ticks: 10 },
                    fields: 1,
                },
            );
        }
        em.send(0, k, k, (k as f64, k)).unwrap();
        em.deliver_due(k, &mut out);
    }
    // Ticks 20-29 pass as sent (the attacker records); from 30 on, the
    // message of 10 ticks earlier.
    for e in &out {
        let value = if e.sent_tick >= 30 { e.sent_tick - 10 } else { e.sent_tick };
        assert_eq!(e.payload, (value as f64, e.sent_tick), "tick {}", e.sent_tick);
    }
    assert_eq!(em.counters(0).tampered, 20);
}

#[test]
fn a_delay_trace_replaces_the_delay_step_by_step_and_loops() {
    let text = "# measured\ntime_s,delay_ms\n0.0,10\n0.005,25.5\n0.010,lost\n0.015,\n0.020,3\n";
    let t = Arc::new(DelayTrace::parse(text, "t.csv", false).unwrap());
    assert_eq!(t.steps.len(), 5);
    assert!((t.period_s() - 0.025).abs() < 1e-12);
    let spec = LinkSpec { delay_trace: Some(t.clone()), ..LinkSpec::ideal("t", 0.5) };
    let (f, c) = fates(spec, 25, 1e-3, 1);
    let want: Vec<Result<u64, DropCause>> = (0..25u64)
        .map(|k| match k / 5 {
            0 => Ok(10),
            1 => Ok(26), // 25.5 ms: the first tick at or after it
            2 | 3 => Err(DropCause::Loss),
            _ => Ok(3),
        })
        .collect();
    assert_eq!(f, want);
    assert_eq!(c.dropped_loss, 10);
    // Looped: tick 25 is the trace's time 0 again; unlooped, the last step holds.
    let looped = Arc::new(DelayTrace::parse(text, "t.csv", true).unwrap());
    assert_eq!(looped.at(0.026), Some(0.010));
    assert_eq!(t.at(0.026), Some(0.003));
    assert!(t.covers_s() < 1.0 && looped.covers_s().is_infinite());
}

#[test]
fn bad_delay_traces_are_refused_by_file_and_line() {
    let e = |text: &str| DelayTrace::parse(text, "d.csv", false).unwrap_err().to_string();
    assert_eq!(e("t,d\n0,1\n"), "d.csv:1: header 't,d' must be time_s,delay_ms");
    assert_eq!(e("time_s,delay_ms\n0,1\n0.1,x\n"), "d.csv:3: delay 'x' is not a number of ms or 'lost'");
    assert_eq!(e("time_s,delay_ms\n0.2,1\n0.1,1\n"), "d.csv:3: time 0.1 s is not after the line before's 0.2 s");
    assert_eq!(e("time_s,delay_ms\n0,-4\n"), "d.csv:2: delay -4 ms must be 0 to 3600000 (an hour)");
    assert_eq!(e("time_s,delay_ms\n0,1,2\n"), "d.csv:2: '0,1,2' has 3 fields, not 2 (time_s,delay_ms)");
    assert_eq!(e(""), "d.csv: is empty (a header time_s,delay_ms, then one line per step)");
    assert_eq!(e("time_s,delay_ms\n"), "d.csv: has a header but no steps");
    let m = |text: &str| OpportunityTrace::parse(text, "b.mahi", true).unwrap_err().to_string();
    assert_eq!(m("1\n2\nx\n"), "b.mahi:3: 'x' is not a whole number of ms");
    assert_eq!(m("5\n3\n"), "b.mahi:2: 3 ms is before the line before's");
    assert!(m("\n").contains("needs opportunities"));
}

/// One opportunity per ms is 1504 bytes a ms: 12.032 Mbit/s.
fn every_ms(n: u64) -> Arc<OpportunityTrace> {
    let text: String = (1..=n).map(|m| format!("{m}\n")).collect();
    Arc::new(OpportunityTrace::parse(&text, "cbr.mahi", true).unwrap())
}

fn through(trace: Arc<OpportunityTrace>, sizes: &[(u64, u32)], tick_s: f64) -> Vec<Result<u64, DropCause>> {
    let rate = Rate { bits_per_s: trace.mean_bits_per_s(), overhead_bytes: 0, limit: 1000, opportunities: Some(trace) };
    sizes
        .iter()
        .map(|&(tick, bytes)| {
            // One emulator per size: message_bytes belongs to the link.
            let spec = LinkSpec { rate: Some(rate.clone()), message_bytes: bytes, ..LinkSpec::ideal("m", 0.0) };
            let mut em: Emulator<()> = Emulator::new(vec![spec], 1, tick_s).unwrap();
            em.send(0, tick, tick, ())
        })
        .collect()
}

#[test]
fn mahimahi_opportunities_drain_1504_bytes_each() {
    let tick_s = 1e-4;
    let cbr = every_ms(1000);
    assert!((cbr.mean_bits_per_s() - 12.032e6).abs() < 1.0);
    // A message waits for the next opportunity (the one at 1 ms), one of
    // 3000 bytes for the second (1504 + 1496), one sent at 2.5 ms for the
    // one at 3 ms: an idle queue wastes the opportunities before.
    let f = through(cbr.clone(), &[(0, 100), (0, 3000), (25, 100)], tick_s);
    assert_eq!(f, vec![Ok(10), Ok(20), Ok(30)]);
    // Small messages share an opportunity; the 16th of 100 bytes does not fit.
    let spec = LinkSpec {
        rate: Some(Rate { bits_per_s: 1.0, overhead_bytes: 0, limit: 1000, opportunities: Some(cbr) }),
        message_bytes: 100,
        ..LinkSpec::ideal("m", 0.0)
    };
    let mut em: Emulator<()> = Emulator::new(vec![spec], 1, tick_s).unwrap();
    let f: Vec<_> = (0..16).map(|_| em.send(0, 0, 0, ())).collect();
    assert!(f[..15].iter().all(|r| *r == Ok(10)), "{f:?}");
    assert_eq!(f[15], Ok(20));
    // It loops with the period of its last line: opportunity 1000 is at 1001 ms.
    let t = every_ms(1000);
    assert!((t.time_s(1000).unwrap() - 1.001).abs() < 1e-12);
    // A trace that does not loop carries nothing past its end.
    let once = Arc::new(OpportunityTrace::parse("1\n2\n", "two.mahi", false).unwrap());
    let f = through(once, &[(0, 1504), (0, 3100)], tick_s);
    assert_eq!(f[0], Ok(10));
    assert_eq!(f[1], Err(DropCause::Queue));
}

/// The two traces the project ships read as their maker script says.
#[test]
fn the_shipped_traces_read() {
    let dir = concat!(env!("CARGO_MANIFEST_DIR"), "/../cosim/scenarios/traces");
    let wan = std::fs::read_to_string(format!("{dir}/wan-congested.csv")).unwrap();
    let t = DelayTrace::parse(&wan, "wan-congested.csv", false).unwrap();
    assert_eq!(t.steps.len(), 2000);
    assert!((t.period_s() - 20.0).abs() < 1e-9);
    let lost = t.steps.iter().filter(|s| s.1.is_none()).count();
    assert!(lost > 0 && lost < 100, "{lost} lost steps");
    assert!(t.min_delay_s() >= 0.020);
    let cell = std::fs::read_to_string(format!("{dir}/cell-uplink.mahimahi")).unwrap();
    let c = OpportunityTrace::parse(&cell, "cell-uplink.mahimahi", true).unwrap();
    assert_eq!(c.period_ms(), 10_000);
    let mbps = c.mean_bits_per_s() / 1e6;
    assert!((0.5..3.0).contains(&mbps), "{mbps} Mbit/s");
}

#[test]
fn links_behind_one_bottleneck_share_its_queue_and_its_floods() {
    let tick_s = 1e-4;
    // 100 kbit/s, 100-byte messages: 8 ms each on the wire.
    let rate = Rate { bits_per_s: 1e5, overhead_bytes: 0, limit: 100, opportunities: None };
    let own = LinkSpec { rate: Some(rate.clone()), message_bytes: 100, ..LinkSpec::ideal("a", 0.0) };
    let shared = LinkSpec { bottleneck: Some("wan".into()), ..own.clone() };
    // Two links sending at tick 0: apart, each leaves after 8 ms; behind
    // one bottleneck, the second waits for the first (16 ms).
    let both = |a: LinkSpec, b: LinkSpec| {
        let mut em: Emulator<()> = Emulator::new(vec![a, b], 1, tick_s).unwrap();
        (em.send(0, 0, 0, ()), em.send(1, 0, 0, ()))
    };
    assert_eq!(both(own.clone(), LinkSpec { name: "b".into(), ..own.clone() }), (Ok(80), Ok(80)));
    assert_eq!(both(shared.clone(), LinkSpec { name: "b".into(), ..shared.clone() }), (Ok(80), Ok(160)));
    // One flood named on both links enters the shared queue once: its
    // offered rate is its own, not twice it.
    let flood = Flood {
        id: 3,
        window: Window { from_tick: 0, to_tick: u64::MAX },
        bits_per_s: 5e4,
        packet_bytes: 100,
        poisson: false,
    };
    let a = LinkSpec { floods: vec![flood], message_bytes: 1, ..shared.clone() };
    let b = LinkSpec { name: "b".into(), ..a.clone() };
    let mut em: Emulator<()> = Emulator::new(vec![a, b], 1, tick_s).unwrap();
    for k in (0..100_000u64).step_by(100) {
        let _ = em.send(1, k, k, ());
    }
    let offered = em.flood_counters(0).sent as f64 * 800.0 / (100_000.0 * tick_s);
    assert!((offered / 5e4 - 1.0).abs() < 0.01, "offered {offered} bit/s");
    assert_eq!(em.flood_counters(0), em.flood_counters(1));
    // Links of one bottleneck must agree on its rate.
    let other = LinkSpec { name: "b".into(), rate: Some(Rate { bits_per_s: 2e5, ..rate }), ..shared.clone() };
    let e = Emulator::<()>::new(vec![shared, other], 1, tick_s).err().unwrap().to_string();
    assert!(e.contains("link b: shares bottleneck 'wan' with a but not its rate and limit"), "{e}");
}

/// netem's reading of `limit`: it counts every message held for its
/// delay, so a long delay at a high message rate overflows it.
#[test]
fn netem_limit_counts_the_messages_held_for_their_delay() {
    let spec = LinkSpec { held_limit: Some(50), ..LinkSpec::ideal("n", 0.100) };
    let mut em: Emulator<()> = Emulator::new(vec![spec], 1, 1e-3).unwrap();
    let mut out = vec![];
    let mut fates = vec![];
    for k in 0..300u64 {
        em.deliver_due(k, &mut out);
        fates.push(em.send(0, k, k, ()));
    }
    // 50 held, then each delivery (from 100 ms on) frees one place.
    assert!(fates[..50].iter().all(|f| f.is_ok()));
    assert!(fates[50..100].iter().all(|f| *f == Err(DropCause::Queue)));
    assert!(fates[100..150].iter().all(|f| f.is_ok()), "{:?}", &fates[100..150]);
    assert!(fates[150..200].iter().all(|f| *f == Err(DropCause::Queue)));
    let c = em.counters(0);
    assert!(c.balanced() && c.dropped_queue == 150 && c.in_flight <= 50, "{c:?}");
}
