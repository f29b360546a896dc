//! The run in one process: plant, channel emulator and controllers
//! stepped in the schedule's order (crate `schedule`; docs/architecture.md),
//! every frame handed over in memory. The names a user builds on are
//! gathered here: the set-up, the sides, the run's records.

use crate::error::Error;
use crate::scenario::Scenario;
use plant_sim::Case;

pub use crate::record::{RunResult, Stability, StorageUse, stability};
pub use crate::setup::{Setup, fault_of, field_bits, model_of, record_fields, select_links};
pub use crate::sides::{ControlSide, ControllerFactory, PlantSide, paper_controller};
pub use controllers::agent::{AreaController, AreaSetup, Law, Mode, Msg, Outgoing, Route, Sample};

/// The whole run in one process, in protocol order, with the paper's laws
/// (one controller for every area, as one process hosts them).
pub fn run_in_process(s: &Scenario, case: &Case) -> Result<RunResult, Error> {
    let setup = Setup::new(s, case)?;
    let m = setup.n_generators();
    let all_areas = vec![(0..setup.areas.members.len()).collect()];
    let schedule = crate::schedule::Schedule::new(&setup, all_areas, false);
    crate::drive::run(&setup, &schedule, vec![ControlSide::new(&setup, (0..m).collect(), true)?])
}

/// The whole run in one process with a controller of the user's per area
/// (examples/pi_deadband.rs).
pub fn run_in_process_with(s: &Scenario, case: &Case, factory: &ControllerFactory) -> Result<RunResult, Error> {
    let setup = Setup::new(s, case)?;
    let n_areas = setup.areas.members.len();
    let centre = setup.centre_area();
    let mut sides = Vec::with_capacity(n_areas);
    for a in 0..n_areas {
        let agents = setup.areas.members[a].clone();
        let info = setup.area_setup(a, &agents, setup.has_central() && a == centre);
        let mut side =
            ControlSide::with_controller(factory(&info).map_err(|e| Error::Scenario(format!("area {}: {e}", a + 1)))?);
        side.set_series_suffix(&format!("_area{}", a + 1));
        sides.push(side);
    }
    crate::drive::run(&setup, &crate::schedule::Schedule::per_area(&setup, false), sides)
}
