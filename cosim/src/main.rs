//! `cosim`: the command-line entry point. `main` is `run(parse())` plus one
//! place that maps errors to exit codes.

mod analyze;
mod bench;
mod bench_channel;
mod cases;
mod clean;
mod comtrade;
mod error;
mod inject;
mod loading;
mod orchestrate;
mod output;
mod participant;
mod plot;
mod powerflow;
mod report;
mod run;
mod run_args;
mod simulate;
mod sweep;

use clap::{Parser, Subcommand};
use std::process::ExitCode;

#[derive(Parser, Debug)]
#[command(name = "cosim", version, about = "Cyber-physical power-grid co-simulation")]
struct Cli {
    /// Say only errors (no progress, notes or summary lines).
    #[arg(short, long, global = true, conflicts_with = "verbose")]
    quiet: bool,
    /// Also say what is started and written.
    #[arg(short, long, global = true)]
    verbose: bool,
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand, Debug)]
enum Command {
    /// Run the plant alone (no control) through a fault and write its trajectories.
    Simulate(simulate::SimulateArgs),
    /// Cyber-physical coupling analysis: EM-wave delay bounds (Table III),
    /// control areas, and algebraic connectivity against delay (Fig. 7).
    Analyze(analyze::AnalyzeArgs),
    /// Run a closed-loop scenario (plant, channel emulator, controllers) and write its results.
    Run(run_args::RunArgs),
    /// Families of runs in parallel: Fig. 5 (centralized/adaptive vs latency) and Table IV (DiPFL A, B, C).
    Sweep(sweep::SweepArgs),
    /// Start or stop an outage or DoS on links of a running multi-process run.
    Inject(inject::InjectArgs),
    /// Remove the shared-memory files of runs whose processes are all gone
    /// (left by a process killed with SIGKILL that was alone in its domain).
    Clean(clean::CleanArgs),
    /// Fixed benchmarks, each next to a baseline run in the same process:
    /// latency (controller and loop latency vs a bare IPC ping-pong),
    /// lockstep (steps per second, one process vs across processes) and
    /// python (a Python controller vs the Rust one).
    #[command(
        subcommand,
        after_help = "Examples:\n  cosim bench latency --rounds 20000\n  cosim bench lockstep\n  cosim bench python --python venv/bin/python"
    )]
    Bench(bench::BenchCommand),
    /// What an external controller of an area must do (JSON), for `cosim run --external-controller`.
    ExternalInfo(participant::ExternalInfoArgs),
    /// The central controller's network model as a pipe (binary, stdin/stdout),
    /// for an external central controller (docs/controllers.md).
    NetworkModel(participant::NetworkModelArgs),
    /// Print a shell completion script (bash, zsh, fish, elvish, powershell):
    /// `cosim completions bash > ~/.local/share/bash-completion/completions/cosim`.
    #[command(
        after_help = "Examples:\n  cosim completions bash > ~/.local/share/bash-completion/completions/cosim\n  cosim completions zsh > ~/.zfunc/_cosim"
    )]
    Completions { shell: clap_complete::Shell },
    /// A run's trajectories as a COMTRADE record (IEEE C37.111, ASCII .cfg/.dat).
    Comtrade(comtrade::ComtradeArgs),
    /// The power flow of a case alone (a RAW file needs no DYR): bus voltages, branch flows and losses, generator outputs.
    Powerflow(powerflow::PowerflowArgs),
    /// Finish the results of a multi-process run whose orchestrator was killed and whose participants could not publish them (they do when they can).
    Recover(RecoverArgs),
    /// One process of a multi-process run (started by `cosim run`; usable by hand).
    Participant(participant::ParticipantArgs),
}

#[derive(clap::Args, Debug)]
#[command(after_help = "Examples:\n  cosim recover out/run")]
pub struct RecoverArgs {
    /// The results directory the stopped run was writing (its --out).
    pub dir: std::path::PathBuf,
    /// Move the results in even if DIR holds files this program did not write.
    #[arg(long)]
    pub force: bool,
}

/// The built-in default scenario, as a commented TOML file.
pub fn default_scenario_toml() -> &'static str {
    include_str!("../scenarios/default.toml")
}

fn main() -> ExitCode {
    // A closed pipe on stdout (`cosim analyze --json | head`) ends the
    // program quietly with 141 (128 + SIGPIPE), as a shell tool does,
    // instead of the panic `println!` raises.
    let default_hook = std::panic::take_hook();
    std::panic::set_hook(Box::new(move |info| {
        let msg = info
            .payload()
            .downcast_ref::<String>()
            .map(String::as_str)
            .or_else(|| info.payload().downcast_ref::<&str>().copied())
            .unwrap_or("");
        if msg.contains("failed printing to stdout") && msg.contains("Broken pipe") {
            std::process::exit(141);
        }
        default_hook(info)
    }));
    let cli = Cli::parse();
    cosim::ui::set_level(if cli.quiet {
        -1
    } else if cli.verbose {
        1
    } else {
        0
    });
    // Ctrl-C (SIGINT) and SIGTERM: every command stops at its next check,
    // keeps (and marks incomplete) what it has, and exits with 130.
    let _ = ctrlc::set_handler(cosim::multi::request_stop);
    let result = match cli.command {
        Command::Simulate(args) => simulate::run(args),
        Command::Analyze(args) => analyze::run(args),
        Command::Run(args) => run::run(args),
        Command::Sweep(args) => sweep::run(args),
        Command::Participant(args) => participant::run(args),
        Command::Bench(cmd) => bench::run(cmd),
        Command::Inject(args) => inject::run(args),
        Command::Clean(args) => clean::run(args),
        Command::ExternalInfo(args) => participant::external_info(args),
        Command::NetworkModel(args) => participant::network_model(args),
        Command::Recover(args) => orchestrate::recover(&args),
        Command::Comtrade(args) => comtrade::run(args),
        Command::Powerflow(args) => powerflow::run(args),
        Command::Completions { shell } => {
            use clap::CommandFactory as _;
            clap_complete::generate(shell, &mut Cli::command(), "cosim", &mut std::io::stdout());
            Ok(())
        }
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) if cosim::multi::stop_requested() => {
            eprintln!("interrupted: {e}");
            ExitCode::from(130)
        }
        Err(e) => {
            eprintln!("error: {e}");
            ExitCode::from(1)
        }
    }
}
