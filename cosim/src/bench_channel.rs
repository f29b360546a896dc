//! `cosim bench channel`: the channel emulator's cost per message and per
//! tick with every model on (a netem table, the 4-state loss, duplication,
//! corruption, reordering, a rate and queue with a flood), next to the
//! same emulator with the models it had before them (constant delay,
//! uniform jitter, random loss) measured in the same run: one link's
//! messages per second, and a tick (one message per link, then the
//! tick's deliveries) of the default scenario's 21 links and of 10,000.
//! Each figure is the fastest of three runs.

use crate::error::CliError;
use clap::Args;
use comm_emulator::{
    Chance, Corrupt, DelayModel, DistTable, Emulator, Flood, Jitter, LinkSpec, Loss, Rate, Reorder, Window,
};
use shared_types::Record;
use std::sync::Arc;
use std::time::Instant;

/// netem's normal table where Debian's iproute2 installs it.
const NORMAL_DIST: &str = "/usr/lib/x86_64-linux-gnu/tc/normal.dist";
const MAX_MESSAGES: u64 = 100_000_000;
const MAX_TICKS: u64 = 1_000_000;

#[derive(Args, Debug)]
#[command(after_help = "Examples:\n  cosim bench channel\n  cosim bench channel --messages 500000 --ticks 500 --json")]
pub struct ChannelArgs {
    /// Messages through one link per measurement.
    #[arg(long, default_value_t = 2_000_000)]
    pub messages: u64,
    /// Ticks per measurement of the 21-link and 10,000-link ticks.
    #[arg(long, default_value_t = 2000)]
    pub ticks: u64,
    /// Print one JSON object instead of the table.
    #[arg(long)]
    pub json: bool,
}

/// The models the emulator had before netem parity, on `spec`.
fn baseline(spec: &LinkSpec) -> LinkSpec {
    LinkSpec {
        delay: DelayModel { jitter: Jitter::Uniform { jitter_s: 0.002 }, ..spec.delay.clone() },
        loss: Loss::Bernoulli { p: 0.01, correlation: 0.0 },
        ..spec.clone()
    }
}

/// Every model on `spec`.
fn everything(spec: &LinkSpec, table: &Option<Arc<DistTable>>) -> LinkSpec {
    let jitter = match table {
        Some(t) => Jitter::Table { jitter_s: 0.002, table: t.clone() },
        None => Jitter::Normal { jitter_s: 0.002 },
    };
    LinkSpec {
        delay: DelayModel { jitter, correlation: 0.25, ..spec.delay.clone() },
        loss: Loss::FourState { p13: 0.01, p31: 0.3, p32: 0.05, p23: 0.2, p14: 0.002 },
        duplicate: Chance { p: 0.01, correlation: 0.1 },
        corrupt: Corrupt { chance: Chance { p: 0.01, correlation: 0.0 }, deliver: true },
        reorder: Reorder { chance: Chance { p: 0.01, correlation: 0.0 }, gap: 5 },
        rate: Some(Rate { bits_per_s: 10e6, overhead_bytes: 28, limit: 1000, opportunities: None }),
        message_bytes: std::mem::size_of::<Record>() as u32,
        floods: vec![Flood {
            id: 0,
            window: Window { from_tick: 0, to_tick: u64::MAX },
            bits_per_s: 2e6,
            packet_bytes: 1000,
            poisson: true,
        }],
        ..spec.clone()
    }
}

/// Repeats of each measurement; the fastest is reported (the others met
/// the machine's other work or a cold cache).
const REPEATS: usize = 3;

/// ns per tick of `ticks` ticks (the fastest of REPEATS runs): one message
/// on every link, then the tick's deliveries.
fn time_ticks(specs: Vec<LinkSpec>, ticks: u64) -> Result<f64, CliError> {
    let mut best = f64::INFINITY;
    for _ in 0..REPEATS {
        best = best.min(time_ticks_once(specs.clone(), ticks)?);
    }
    Ok(best)
}

fn time_ticks_once(specs: Vec<LinkSpec>, ticks: u64) -> Result<f64, CliError> {
    let n = specs.len();
    let mut emu: Emulator<Record> = Emulator::new(specs, 1, 1e-3)
        .map_err(|e| CliError::Bench(e.to_string()))?
        .with_corruptor(cosim::roles::flip_value_bit);
    let mut out = Vec::with_capacity(4 * n);
    let rec = Record { f: [1.0, 0.5, 0.25, 0.0], ..Record::EMPTY };
    // Warm up the queue's tables and the delivery queue.
    let warm = (ticks / 10).max(10);
    let t0 = Instant::now();
    let mut started = t0;
    for k in 0..warm + ticks {
        if k == warm {
            started = Instant::now();
        }
        for l in 0..n {
            let _ = emu.send(l, k, k, rec);
        }
        emu.deliver_due(k, &mut out);
        std::hint::black_box(&out);
        out.clear();
    }
    Ok(started.elapsed().as_nanos() as f64 / ticks as f64)
}

pub fn run(a: ChannelArgs) -> Result<(), CliError> {
    if !(1..=MAX_MESSAGES).contains(&a.messages) {
        return Err(CliError::Bench(format!("--messages {}: use 1 to {MAX_MESSAGES}", a.messages)));
    }
    if !(1..=MAX_TICKS).contains(&a.ticks) {
        return Err(CliError::Bench(format!("--ticks {}: use 1 to {MAX_TICKS}", a.ticks)));
    }
    let table =
        std::fs::read_to_string(NORMAL_DIST).ok().and_then(|t| DistTable::parse(&t, NORMAL_DIST).ok()).map(Arc::new);
    let setup = cosim::runner::Setup::new(&cosim::scenario::Scenario::default(), &plant_sim::Case::ne39())?;
    let default_specs = setup.link_specs.clone();
    let one = LinkSpec::ideal("one", 0.010);
    // One link: ns per message (one sent per tick, delivered as due).
    let per_message = |spec: LinkSpec| time_ticks(vec![spec], a.messages);
    let one_base = per_message(baseline(&one))?;
    let one_full = per_message(everything(&one, &table))?;
    let mut rows = vec![("one link, ns per message", one_base, one_full)];
    // What each model adds on its own (one link, over the earlier models).
    let full = everything(&one, &table);
    let base = baseline(&one);
    let alone: Vec<(&str, LinkSpec)> = vec![
        ("  + table jitter", LinkSpec { delay: full.delay.clone(), ..base.clone() }),
        ("  + 4-state loss", LinkSpec { loss: full.loss, ..base.clone() }),
        ("  + duplicate", LinkSpec { duplicate: full.duplicate, ..base.clone() }),
        ("  + corrupt", LinkSpec { corrupt: full.corrupt, ..base.clone() }),
        ("  + reorder", LinkSpec { reorder: full.reorder, ..base.clone() }),
        ("  + rate and queue", LinkSpec { rate: full.rate.clone(), message_bytes: full.message_bytes, ..base.clone() }),
        (
            "  + rate, queue and flood",
            LinkSpec {
                rate: full.rate.clone(),
                message_bytes: full.message_bytes,
                floods: full.floods.clone(),
                ..base.clone()
            },
        ),
    ];
    let mut each = vec![];
    for (what, spec) in alone {
        each.push((what, per_message(spec)?));
    }
    for (what, n) in [("21 links (default scenario), us per tick", 21usize), ("10,000 links, us per tick", 10_000)] {
        let specs: Vec<LinkSpec> = (0..n).map(|i| default_specs[i % default_specs.len()].clone()).collect();
        let base = time_ticks(specs.iter().map(baseline).collect(), a.ticks)? / 1e3;
        let full = time_ticks(specs.iter().map(|s| everything(s, &table)).collect(), a.ticks)? / 1e3;
        rows.push((what, base, full));
    }
    let jitter = if table.is_some() { NORMAL_DIST } else { "normal (closed form; no netem table found)" };
    if a.json {
        let v = serde_json::json!({
            "jitter": jitter,
            "messages": a.messages,
            "ticks": a.ticks,
            "one_link_ns_per_message": {"baseline": rows[0].1, "every_model": rows[0].2},
            "ticks_21_links_us": {"baseline": rows[1].1, "every_model": rows[1].2},
            "ticks_10000_links_us": {"baseline": rows[2].1, "every_model": rows[2].2},
            "one_link_messages_per_s": {"baseline": 1e9 / rows[0].1, "every_model": 1e9 / rows[0].2},
            "one_link_ns_per_message_each_model_alone":
                each.iter().map(|(w, ns)| (w.trim_start_matches("  + ").to_string(), *ns)).collect::<std::collections::BTreeMap<_, _>>(),
        });
        println!("{}", serde_json::to_string_pretty(&v)?);
        return Ok(());
    }
    println!(
        "channel emulator, every model on (jitter from {jitter}) against the earlier models (uniform jitter, random loss), same run:"
    );
    println!("{:<42} {:>12} {:>12} {:>7}", "", "earlier", "every model", "ratio");
    for (what, base, full) in &rows {
        println!("{what:<42} {base:>12.2} {full:>12.2} {:>6.2}x", full / base);
    }
    println!("{:<42} {:>12.0} {:>12.0}", "one link, messages per s", 1e9 / rows[0].1, 1e9 / rows[0].2);
    println!("each model alone on one link, ns per message (earlier models: {one_base:.2}):");
    for (what, ns) in &each {
        println!("{what:<42} {:>12} {ns:>12.2} {:>6.2}x", "", ns / one_base);
    }
    Ok(())
}
