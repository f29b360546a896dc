//! `cosim inject --run ID ...`: start or stop an outage, a DoS window, a
//! data-integrity attack (bias, scaling, replay, freezing) or a flood on
//! chosen links of a running multi-process run. The emulator applies it at
//! the start of its next tick and logs it with that tick in
//! `injections.csv` and `summary.json`. Any program can do the same by
//! publishing a `cosim.Injection.v2` on `cosim/<run>/control`
//! (docs/protocol.md).

use crate::error::CliError;
use clap::{Args, ValueEnum};
use shared_types::{Injection, injection};

#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum Action {
    Start,
    Stop,
}

/// `--attack`: which attack to start, or stop every one in progress.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum AttackAction {
    Bias,
    Scale,
    Replay,
    Freeze,
    Stop,
}

#[derive(Args, Debug)]
#[command(allow_negative_numbers = true)]
#[command(
    after_help = "Examples:\n  cosim inject --run demo --list\n  cosim inject --run demo --links G3 --outage start\n  cosim inject --run demo --links all --dos start --extra-delay-ms 200 --loss 0.1\n  cosim inject --run demo --links all --dos stop\n  cosim inject --run demo --links meas:G3->centre --attack bias --value 0.01 --fields omega_pu\n  cosim inject --run demo --links G3 --attack replay --value 300\n  cosim inject --run demo --links G3 --attack stop\n  cosim inject --run demo --links meas:G3->centre --flood start --value 900 --packet-bytes 1000"
)]
pub struct InjectArgs {
    /// The run id (printed by `cosim run`, or set with its --run-id).
    #[arg(long)]
    pub run: String,
    /// List the running run's links and exit.
    #[arg(long)]
    pub list: bool,
    /// Links: a link name (see --list or links.csv), a generator (G3: every
    /// link to or from it), or "all".
    #[arg(long, required_unless_present = "list")]
    pub links: Option<String>,
    /// Start or stop an outage: the links deliver nothing.
    #[arg(long, value_enum, conflicts_with_all = ["dos", "attack", "flood"])]
    pub outage: Option<Action>,
    /// Start or stop a denial-of-service window: extra delay and/or loss.
    #[arg(long, value_enum, conflicts_with_all = ["attack", "flood"])]
    pub dos: Option<Action>,
    /// Start a data-integrity attack (bias: --value added; scale: values
    /// times --value; replay: the message of --value ms earlier, stamped
    /// fresh, after recording that long; freeze: the next message held),
    /// or stop every attack in progress on the links.
    #[arg(long, value_enum, conflicts_with = "flood")]
    pub attack: Option<AttackAction>,
    /// Start or stop a flood: an attacker's --value kbit/s in packets of
    /// --packet-bytes entering the links' queues (links with a rate).
    #[arg(long, value_enum)]
    pub flood: Option<Action>,
    /// With --attack bias|scale|replay: the offset, factor or lag (ms);
    /// with --flood start: the attacker's rate, kbit/s.
    #[arg(long)]
    pub value: Option<f64>,
    /// With --attack bias|scale: the values to change, comma-separated
    /// (delta_rad, omega_pu, eqp_pu, edp_pu, u_pu, omega_hat_pu); default all.
    #[arg(long, value_delimiter = ',')]
    pub fields: Vec<String>,
    /// With --flood start: the attacker's packet size, bytes.
    #[arg(long, default_value_t = 1000)]
    pub packet_bytes: u32,
    /// With --flood start: evenly spaced packets instead of Poisson.
    #[arg(long)]
    pub constant: bool,
    /// With --dos start: extra delay, ms.
    #[arg(long, default_value_t = 0.0)]
    pub extra_delay_ms: f64,
    /// With --dos start: extra loss probability.
    #[arg(long, default_value_t = 0.0)]
    pub loss: f64,
}

/// The longest extra delay an injection may add, ms (an hour: longer is
/// an outage, `--outage`).
const MAX_EXTRA_DELAY_MS: f64 = 3_600_000.0;

pub fn run(args: InjectArgs) -> Result<(), CliError> {
    if !(!args.run.is_empty() && args.run.len() <= 32 && args.run.chars().all(|c| c.is_ascii_alphanumeric())) {
        return Err(CliError::Usage(format!("--run '{}': a run id is 1 to 32 letters and digits", args.run)));
    }
    let kind = match (args.outage, args.dos, args.attack, args.flood) {
        (Some(Action::Start), None, None, None) => injection::OUTAGE_START,
        (Some(Action::Stop), None, None, None) => injection::OUTAGE_STOP,
        (None, Some(Action::Start), None, None) => injection::DOS_START,
        (None, Some(Action::Stop), None, None) => injection::DOS_STOP,
        (None, None, Some(a), None) => match a {
            AttackAction::Bias => injection::BIAS_START,
            AttackAction::Scale => injection::SCALE_START,
            AttackAction::Replay => injection::REPLAY_START,
            AttackAction::Freeze => injection::FREEZE_START,
            AttackAction::Stop => injection::ATTACK_STOP,
        },
        (None, None, None, Some(Action::Start)) => injection::FLOOD_START,
        (None, None, None, Some(Action::Stop)) => injection::FLOOD_STOP,
        _ if args.list => 0,
        _ => {
            return Err(CliError::Usage(
                "say what to inject: --outage start|stop, --dos start|stop, --attack bias|scale|replay|freeze|stop or --flood start|stop".into(),
            ));
        }
    };
    let needs_value = matches!(
        kind,
        injection::BIAS_START | injection::SCALE_START | injection::REPLAY_START | injection::FLOOD_START
    );
    let value = match (args.value, needs_value) {
        (Some(v), true) if v.is_finite() => v,
        (Some(v), true) => return Err(CliError::Usage(format!("--value {v}: must be a finite number"))),
        (None, true) => {
            return Err(CliError::Usage(
                "--value: bias needs the offset, scale the factor, replay the lag in ms, a flood its rate in kbit/s"
                    .into(),
            ));
        }
        (Some(_), false) => {
            return Err(CliError::Usage("--value is for --attack bias|scale|replay and --flood start".into()));
        }
        (None, false) => 0.0,
    };
    if kind == injection::REPLAY_START && !(value > 0.0 && value <= 3_600_000.0) {
        return Err(CliError::Usage(format!("--value {value}: a replay lag is more than 0 and at most an hour, ms")));
    }
    if kind == injection::FLOOD_START && !(value > 0.0 && value <= 1e9) {
        return Err(CliError::Usage(format!("--value {value}: a flood's rate is more than 0 and at most 1e9 kbit/s")));
    }
    if !(1..=65_535).contains(&args.packet_bytes) {
        return Err(CliError::Usage(format!("--packet-bytes {}: use 1 to 65535", args.packet_bytes)));
    }
    if !args.fields.is_empty() && !matches!(kind, injection::BIAS_START | injection::SCALE_START) {
        return Err(CliError::Usage("--fields is for --attack bias|scale".into()));
    }
    let fields = if kind == injection::FLOOD_START {
        args.constant as u32
    } else {
        cosim::runner::field_bits(&args.fields).map_err(|why| CliError::Usage(format!("--fields: {why}")))?
    };
    if !(args.extra_delay_ms.is_finite() && (0.0..=MAX_EXTRA_DELAY_MS).contains(&args.extra_delay_ms)) {
        return Err(CliError::Usage(format!(
            "--extra-delay-ms {}: use 0 to {MAX_EXTRA_DELAY_MS} ms (an hour)",
            args.extra_delay_ms
        )));
    }
    if !(args.loss.is_finite() && (0.0..=1.0).contains(&args.loss)) {
        return Err(CliError::Usage(format!("--loss {}: must be a probability in [0, 1]", args.loss)));
    }
    // The run's link list: its absence means no such run is running, and
    // nothing is created for it (no shared-memory file is left behind).
    let names: Vec<String> = match std::fs::read_to_string(cosim::multi::links_file(&args.run)) {
        Ok(t) => t.lines().map(String::from).collect(),
        Err(_) => {
            return Err(CliError::Usage(format!("no run '{}' is running on this machine", args.run)));
        }
    };
    if args.list {
        for n in &names {
            println!("{n}");
        }
        return Ok(());
    }
    let links = args.links.as_deref().unwrap_or_default();
    let hit = cosim::runner::select_links(links, &names, "--links")?;
    let inj = Injection::new(kind, links, args.extra_delay_ms, args.loss)?.with(
        value,
        fields,
        if kind == injection::FLOOD_START { args.packet_bytes } else { 0 },
    );
    let cfg = shared_types::services::config(&args.run)?;
    let node = iceoryx2::prelude::NodeBuilder::new()
        .config(&cfg)
        .create::<iceoryx2::prelude::ipc::Service>()
        .map_err(|e| CliError::Usage(format!("cannot reach run '{}': {e:?}", args.run)))?;
    let reply = shared_types::services::send_injection(&node, &args.run, inj, std::time::Duration::from_secs(5))?;
    let what = match kind {
        injection::OUTAGE_START => "outage started",
        injection::OUTAGE_STOP => "outage stopped",
        injection::DOS_START => "DoS started",
        injection::DOS_STOP => "DoS stopped",
        injection::BIAS_START => "bias attack started",
        injection::SCALE_START => "scaling attack started",
        injection::REPLAY_START => "replay attack started (recording its lag first)",
        injection::FREEZE_START => "freeze attack started",
        injection::ATTACK_STOP => "attacks stopped",
        injection::FLOOD_START => "flood started",
        _ => "flood stopped",
    };
    println!(
        "run {}: {what} on {links} ({} of {} selected link(s)) at tick {}",
        args.run,
        reply.n_links,
        hit.len(),
        reply.tick
    );
    Ok(())
}
