//! `cosim inject --run ID ...`: start or stop an outage or a DoS window on
//! chosen links of a running multi-process run. The emulator applies it at
//! the start of its next tick and logs it with that tick in
//! `injections.csv` and `summary.json`. Any program can do the same by
//! publishing a `cosim.Injection.v1` on `cosim/<run>/control`
//! (docs/protocol.md).

use crate::error::CliError;
use clap::{Args, ValueEnum};
use shared_types::{Injection, injection};

#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum Action {
    Start,
    Stop,
}

#[derive(Args, Debug)]
#[command(allow_negative_numbers = true)]
#[command(
    after_help = "Examples:\n  cosim inject --run demo --list\n  cosim inject --run demo --links G3 --outage start\n  cosim inject --run demo --links all --dos start --extra-delay-ms 200 --loss 0.1\n  cosim inject --run demo --links all --dos stop"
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
    #[arg(long, value_enum, conflicts_with = "dos")]
    pub outage: Option<Action>,
    /// Start or stop a denial-of-service window: extra delay and/or loss.
    #[arg(long, value_enum)]
    pub dos: Option<Action>,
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
    let kind = match (args.outage, args.dos) {
        (Some(Action::Start), None) => injection::OUTAGE_START,
        (Some(Action::Stop), None) => injection::OUTAGE_STOP,
        (None, Some(Action::Start)) => injection::DOS_START,
        (None, Some(Action::Stop)) => injection::DOS_STOP,
        _ if args.list => 0,
        _ => {
            return Err(CliError::Usage("say what to inject: --outage start|stop or --dos start|stop".into()));
        }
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
    let inj = Injection::new(kind, links, args.extra_delay_ms, args.loss)?;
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
        _ => "DoS stopped",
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
