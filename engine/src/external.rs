//! A participant of one's own, in Rust: join a run that `cosim run
//! SCENARIO --external-controller N --external-command "..."` (or a user,
//! by hand) has started, as the controller of one area, with one's own
//! [`controllers::agent::AreaController`]. The run gives the command its
//! run id, area and resolved scenario (`{run}`, `{area}`, `{scenario}`),
//! and its timeouts and results folder in the environment
//! (`COSIM_TIMEOUT_MS`, `COSIM_JOIN_TIMEOUT_S`, `COSIM_OUT`); everything
//! else (the case, the links, the areas, every generator's law and gains)
//! follows from the scenario exactly as the built-in controllers derive it,
//! so a factory that builds the paper's laws
//! ([`crate::sides::paper_controller`]) gives the all-Rust run bit for
//! bit. `examples/rust-participant/` is a whole program built on this.
//!
//! The API: [`Join::from_args`] (or a [`Join`] built by hand), then
//! [`Join::run_controller`]; errors are messages in the user's terms that
//! name the participant and, where there is one, the tick.

use crate::error::Error;
use crate::multi::{Ctx, Wait};
use crate::setup::Setup;
use crate::sides::ControllerFactory;
use std::path::PathBuf;
use std::time::Duration;

/// The version of this API (and of the wire protocol it speaks).
pub const API_VERSION: u32 = shared_types::PROTOCOL_VERSION;

/// What joining a run takes.
#[derive(Debug, Clone)]
pub struct Join {
    /// The run id (`cosim run` prints it; `{run}` in an external command).
    pub run: String,
    /// The run's resolved scenario.toml (`{scenario}`).
    pub scenario: PathBuf,
    /// The area to control, counted from 1 (`{area}`).
    pub area: usize,
    /// Where this participant writes its part of the results (its compute
    /// time histogram): the run's folder under `cosim run` (`COSIM_OUT`).
    pub out: PathBuf,
    /// Every wait ends after this long without the expected frame once the
    /// run has started (`cosim run --timeout-ms`).
    pub timeout: Duration,
    /// How long to wait for the peers and the first frame (`cosim run
    /// --join-timeout-s`).
    pub join: Duration,
}

impl Join {
    /// From `--run R --scenario FILE --area N [--out DIR]` (the program's
    /// arguments, without the program's name) and the environment `cosim
    /// run` sets for external commands. Each value is checked.
    pub fn from_args(args: impl IntoIterator<Item = String>) -> Result<Join, Error> {
        let (mut run, mut scenario, mut area, mut out) = (None, None, None, None);
        let mut it = args.into_iter();
        while let Some(flag) = it.next() {
            let mut value = || it.next().ok_or_else(|| Error::Scenario(format!("{flag}: needs a value")));
            match flag.as_str() {
                "--run" => run = Some(value()?),
                "--scenario" => scenario = Some(PathBuf::from(value()?)),
                "--area" => {
                    let v = value()?;
                    area = Some(v.parse::<usize>().map_err(|_| Error::Scenario(format!("--area {v}: not a number")))?);
                }
                "--out" => out = Some(PathBuf::from(value()?)),
                other => {
                    return Err(Error::Scenario(format!(
                        "{other}: unknown option (use --run R --scenario FILE --area N [--out DIR])"
                    )));
                }
            }
        }
        let env_ms = |key: &str, default: u64| -> Result<u64, Error> {
            match std::env::var(key) {
                Ok(v) => v.trim().parse::<u64>().map_err(|_| Error::Scenario(format!("{key}={v}: not a whole number"))),
                Err(_) => Ok(default),
            }
        };
        let timeout_ms = env_ms("COSIM_TIMEOUT_MS", 2000)?;
        if !(1..=crate::limits::MAX_TIMEOUT_MS).contains(&timeout_ms) {
            return Err(Error::Scenario(format!(
                "COSIM_TIMEOUT_MS={timeout_ms}: use 1 to {} ms",
                crate::limits::MAX_TIMEOUT_MS
            )));
        }
        let join_s: f64 = match std::env::var("COSIM_JOIN_TIMEOUT_S") {
            Ok(v) => {
                v.trim().parse().map_err(|_| Error::Scenario(format!("COSIM_JOIN_TIMEOUT_S={v}: not a number")))?
            }
            Err(_) => 30.0,
        };
        let join = crate::multi::join_window(join_s)?;
        let out = out
            .or_else(|| std::env::var_os("COSIM_OUT").map(PathBuf::from))
            .unwrap_or_else(|| std::env::temp_dir().join(format!("cosim-participant-{}", std::process::id())));
        let j = Join {
            run: run.ok_or(Error::Scenario("--run R: the run id is needed".into()))?,
            scenario: scenario.ok_or(Error::Scenario("--scenario FILE: the run's scenario is needed".into()))?,
            area: area.ok_or(Error::Scenario("--area N: the area to control is needed".into()))?,
            out,
            timeout: Duration::from_millis(timeout_ms),
            join,
        };
        j.check()?;
        Ok(j)
    }

    fn check(&self) -> Result<(), Error> {
        let r = &self.run;
        if r.is_empty() || r.len() > 32 || !r.chars().all(|c| c.is_ascii_alphanumeric()) {
            return Err(Error::Scenario(format!("--run '{r}': a run id is 1 to 32 letters and digits")));
        }
        if self.area == 0 {
            return Err(Error::Scenario("--area counts from 1".into()));
        }
        Ok(())
    }

    /// Join the run as the controller of `self.area`, with the controller
    /// `factory` builds (called once, with what the area is given), and run
    /// it to the end of the run.
    pub fn run_controller(&self, factory: &ControllerFactory) -> Result<(), Error> {
        self.check()?;
        let s = crate::load::load_scenario(Some(&self.scenario))?;
        let case = crate::load::case_of(&s)?;
        let setup = Setup::new(&s, &case)?;
        let n_areas = setup.areas.members.len();
        if self.area > n_areas {
            return Err(Error::Scenario(format!("--area {}: the scenario has areas 1..{n_areas}", self.area)));
        }
        std::fs::create_dir_all(&self.out)
            .map_err(|e| Error::Scenario(format!("--out {}: {e}", self.out.display())))?;
        let ctx = Ctx {
            run_id: self.run.clone(),
            timeout: self.timeout,
            join: self.join,
            out: self.out.clone(),
            realtime: None,
            wait: Wait::Block,
            net: Default::default(),
        };
        crate::lockstep::run_controller_with::<iceoryx2::prelude::ipc::Service>(&setup, &ctx, self.area - 1, factory)
            .map_err(|f| {
                // Why it stopped, as data, for `cosim run` (as its own participants do).
                f.write_to(&self.out, &format!("controller{}", self.area));
                Error::Participant(f)
            })
    }
}
