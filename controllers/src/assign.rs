//! Which law each generator runs and which links an architecture has,
//! next to the laws: from the control architecture (`control.kind`), the
//! distributed communication scenario (Fig. 7's A, B, C) and the readings
//! of the paper where it is ambiguous. The engine gives each planned link
//! its channel model (delay, jitter, loss) from the scenario.

use crate::agent::{Law, Route};
use crate::areas::{Areas, Scenario};

/// The control architecture (`control.kind`).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ControlKind {
    /// No storage control (the plant alone).
    None,
    Centralized,
    Decentralized,
    Adaptive,
    Distributed,
}

impl ControlKind {
    /// Whether the architecture has a central controller (its links and status).
    pub fn has_centre(self) -> bool {
        matches!(self, ControlKind::Centralized | ControlKind::Adaptive)
    }
}

/// Scenario B's actuators (`control.b_actuators`): every machine, or the heads only.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum BActuators {
    All,
    Heads,
}

/// Where a scenario C head takes P_A from (`control.c_head_pa`).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum HeadPa {
    Local,
    Communicated,
}

/// One run's control choices.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Architecture {
    pub kind: ControlKind,
    /// The distributed communication scenario (used with `Distributed`).
    pub scenario: Scenario,
    pub b_actuators: BActuators,
    pub c_head_pa: HeadPa,
}

/// What a link's delay is made of (the engine adds the equivalent
/// distance's propagation where the link joins two generators).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum LinkDelay {
    /// A sensor's sample from `from` to `to`: propagation + the sensing delay.
    Sensing { from: usize, to: usize },
    /// A command, reference or relay from `from` to `to`: propagation +
    /// the actuation delay.
    Actuation { from: usize, to: usize },
    /// The plant's switching status: the sensing delay alone.
    Status,
}

/// One link of an architecture: its name (as links.csv and selectors name
/// it), where it goes, and what its delay is made of.
#[derive(Debug, Clone, PartialEq)]
pub struct PlannedLink {
    pub name: String,
    pub route: Route,
    pub delay: LinkDelay,
}

impl Architecture {
    /// Each generator's law.
    pub fn laws(&self, areas: &Areas) -> Vec<Law> {
        (0..areas.area_of.len())
            .map(|g| match self.kind {
                ControlKind::Centralized => Law::Central,
                ControlKind::Decentralized => Law::Local,
                ControlKind::Adaptive => Law::Adaptive,
                ControlKind::Distributed => {
                    let head = areas.heads.contains(&g);
                    match self.scenario {
                        Scenario::B if head => Law::DiPfl,
                        Scenario::B if self.b_actuators == BActuators::Heads => Law::Off,
                        Scenario::B => Law::DiPflFollower,
                        Scenario::C if head && self.c_head_pa == HeadPa::Communicated => Law::HeadPflCommunicated,
                        Scenario::C if head => Law::HeadPfl,
                        _ => Law::DiPfl,
                    }
                }
                ControlKind::None => Law::Off,
            })
            .collect()
    }

    /// The links, in the order links.csv lists them, for generators named
    /// `names` in `areas`, the central controller at generator `centre`.
    pub fn links(&self, names: &[String], areas: &Areas, centre: usize) -> Vec<PlannedLink> {
        let mut out = Vec::new();
        let mut link = |name: String, route: Route, delay: LinkDelay| out.push(PlannedLink { name, route, delay });
        match self.kind {
            ControlKind::Centralized | ControlKind::Adaptive => {
                for g in 0..names.len() {
                    link(
                        format!("meas:{}->centre", names[g]),
                        Route::SensorToCentre(g),
                        LinkDelay::Sensing { from: g, to: centre },
                    );
                }
                for g in 0..names.len() {
                    link(
                        format!("cmd:centre->{}", names[g]),
                        Route::CentreToEss(g),
                        LinkDelay::Actuation { from: centre, to: g },
                    );
                }
                link("status:plant->centre".into(), Route::StatusToCentre, LinkDelay::Status);
            }
            ControlKind::Distributed => {
                let sc = self.scenario;
                let communicated = sc == Scenario::C && self.c_head_pa == HeadPa::Communicated;
                for (a, b) in sc.links(areas) {
                    if sc == Scenario::B {
                        // Members report to their head; the head sends back the
                        // area reference (eq. 29 computed once, at the head),
                        // unless only the heads actuate.
                        let (head, member) = if areas.heads.contains(&a) { (a, b) } else { (b, a) };
                        link(
                            format!("meas:{}->{}", names[member], names[head]),
                            Route::SensorToAgent { from: member, to: head },
                            LinkDelay::Sensing { from: member, to: head },
                        );
                        if self.b_actuators == BActuators::All {
                            link(
                                format!("ref:{}->{}", names[head], names[member]),
                                Route::HeadToMember { member },
                                LinkDelay::Actuation { from: head, to: member },
                            );
                        }
                    } else if communicated && areas.heads.contains(&a) && areas.heads.contains(&b) {
                        // Between heads: each head's own samples (sensor), and
                        // the samples it holds of its members (relayed).
                        for (from, to) in [(a, b), (b, a)] {
                            link(
                                format!("meas:{}->{}", names[from], names[to]),
                                Route::SensorToAgent { from, to },
                                LinkDelay::Sensing { from, to },
                            );
                            link(
                                format!("relay:{}->{}", names[from], names[to]),
                                Route::HeadToHead { from, to },
                                LinkDelay::Actuation { from, to },
                            );
                        }
                    } else {
                        for (from, to) in [(a, b), (b, a)] {
                            link(
                                format!("meas:{}->{}", names[from], names[to]),
                                Route::SensorToAgent { from, to },
                                LinkDelay::Sensing { from, to },
                            );
                        }
                    }
                }
                if communicated {
                    // A head's own state reaches its estimator through its
                    // sensor's fixed delay (as G1's reaches the centre), and the
                    // switching status reaches its network model.
                    for &h in &areas.heads {
                        link(
                            format!("meas:{}->{}", names[h], names[h]),
                            Route::SensorToAgent { from: h, to: h },
                            LinkDelay::Sensing { from: h, to: h },
                        );
                        link(format!("status:plant->{}", names[h]), Route::StatusToAgent { to: h }, LinkDelay::Status);
                    }
                }
            }
            ControlKind::Decentralized | ControlKind::None => {}
        }
        out
    }
}
