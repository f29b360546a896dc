//! The order of one tick's phases, stated once. Both drivers follow it:
//! the one in one process (the `drive` module) runs its steps in sequence;
//! the lockstep across processes (the `lockstep` module) gives each
//! participant the steps it sends or receives, in the same sequence
//! ([`Schedule::plan`]), so every participant acts in this order and
//! nothing else orders them.
//!
//! Per tick k (docs/protocol.md has it as a sequence of frames):
//! 1. PLANT_OUT to the emulator: the plant's status and sensor samples of
//!    k enter their links (placed after DELIVER_B when every plant link
//!    delivers at least a tick later: the emulator's lookahead);
//! 2. DELIVER_A, COMMANDS (a central controller, from activation on): the
//!    deliveries due at k to the centre's controller, then its commands
//!    into their links;
//! 3. DELIVER_B to every controller: the rest of what is due at k;
//! 4. PLANT_OUT to every controller: its generators' local measurements;
//! 5. INPUTS from every controller: the ESS inputs, which the plant holds
//!    over [k, k+1) as it integrates;
//! 6. REFERENCES (from activation on): what controllers send on links
//!    after their inputs (DiPFL scenario B heads, relaying scenario C
//!    heads), entered into the links in link order.

use crate::setup::Setup;
use shared_types::{SENDER_CONTROLLER_BASE, SENDER_EMULATOR, SENDER_PLANT, phase};

/// A phase of the tick: one kind of frame.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Phase {
    PlantOut,
    DeliverA,
    Commands,
    DeliverB,
    Inputs,
    References,
}

impl Phase {
    /// The phase number frames carry on the wire.
    pub fn wire(self) -> u32 {
        match self {
            Phase::PlantOut => phase::PLANT_OUT,
            Phase::DeliverA => phase::DELIVER_A,
            Phase::Commands => phase::COMMANDS,
            Phase::DeliverB => phase::DELIVER_B,
            Phase::Inputs => phase::INPUTS,
            Phase::References => phase::REFERENCES,
        }
    }

    /// One frame for every receiver (the plant publishes its frame once).
    pub fn is_broadcast(self) -> bool {
        self == Phase::PlantOut
    }
}

/// Who takes part in a tick.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Party {
    Plant,
    Emulator,
    /// A controller, by its index among the schedule's controllers (the
    /// area, 0-based, across processes).
    Controller(usize),
}

impl Party {
    /// The sender id frames carry (`shared_types::SENDER_*`).
    pub fn sender_id(self) -> u32 {
        match self {
            Party::Plant => SENDER_PLANT,
            Party::Emulator => SENDER_EMULATOR,
            Party::Controller(c) => SENDER_CONTROLLER_BASE + c as u32,
        }
    }

    /// The party of a sender id (None: no such participant).
    pub fn of_sender(id: u32) -> Option<Party> {
        match id {
            SENDER_PLANT => Some(Party::Plant),
            SENDER_EMULATOR => Some(Party::Emulator),
            c if c >= SENDER_CONTROLLER_BASE => Some(Party::Controller((c - SENDER_CONTROLLER_BASE) as usize)),
            _ => None,
        }
    }
}

/// One frame of a tick: `from` sends it to `to`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Step {
    pub phase: Phase,
    pub from: Party,
    pub to: Party,
}

/// What one participant does at one point of the tick.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Action {
    /// Send this step's frame.
    Send(Step),
    /// Take one frame of `phase` from each of `senders` (sender ids), in
    /// whatever order they come.
    Take { phase: Phase, senders: Vec<u32> },
}

/// A participant's actions per tick: before the control's activation, and
/// from it on.
#[derive(Debug, Clone)]
pub struct Plan {
    pub before: Vec<Action>,
    pub active: Vec<Action>,
    /// Per action: whether it is a take whose sleep may last until the
    /// next action's frames are in too (see [`Plan::joins_next`]).
    before_joins: Vec<bool>,
    active_joins: Vec<bool>,
    activate_tick: u64,
}

impl Plan {
    /// The actions of tick k.
    pub fn tick(&self, k: u64) -> &[Action] {
        if k >= self.activate_tick { &self.active } else { &self.before }
    }

    /// Whether action `i` of tick k (a take) and the next (a take too)
    /// may share one sleep: the next one's senders do not wait for action
    /// i's frames, so its frames come independently (a controller's
    /// deliveries and the plant's frame). Where they do wait for them
    /// (the emulator: the plant's frame, then the references the
    /// controllers send after it), the first frames are taken on their
    /// own, as early as they come.
    pub fn joins_next(&self, k: u64, i: usize) -> bool {
        let j = if k >= self.activate_tick { &self.active_joins } else { &self.before_joins };
        j.get(i).copied().unwrap_or(false)
    }
}

/// The steps of every tick of a run.
#[derive(Debug, Clone)]
pub struct Schedule {
    /// The areas (0-based) each controller hosts.
    groups: Vec<Vec<usize>>,
    /// The controller hosting the central controller, if the scenario has one.
    centre: Option<usize>,
    /// The controllers that send on links after their inputs.
    referrers: Vec<usize>,
    activate_tick: u64,
    before: Vec<Step>,
    active: Vec<Step>,
}

impl Schedule {
    /// The schedule of `setup`'s run with controllers hosting `groups`
    /// (the areas of each; every area in exactly one). `lookahead`: the
    /// emulator takes the plant's frame after the deliveries (only where
    /// [`Setup::plant_links_have_lookahead`] holds: then nothing sent at k
    /// is due at k, and the order gives the same deliveries).
    pub fn new(setup: &Setup, groups: Vec<Vec<usize>>, lookahead: bool) -> Schedule {
        let group_of = |area: usize| groups.iter().position(|g| g.contains(&area)).unwrap_or(0);
        let centre = setup.has_central().then(|| group_of(setup.centre_area()));
        let referrers: Vec<usize> =
            (0..groups.len()).filter(|&c| groups[c].iter().any(|&a| setup.area_sends_references(a))).collect();
        let n = groups.len();
        let steps = |active: bool| {
            let mut s = Vec::new();
            let step = |phase, from, to| Step { phase, from, to };
            if !lookahead {
                s.push(step(Phase::PlantOut, Party::Plant, Party::Emulator));
            }
            if let (true, Some(c)) = (active, centre) {
                s.push(step(Phase::DeliverA, Party::Emulator, Party::Controller(c)));
                s.push(step(Phase::Commands, Party::Controller(c), Party::Emulator));
            }
            s.extend((0..n).map(|c| step(Phase::DeliverB, Party::Emulator, Party::Controller(c))));
            if lookahead {
                s.push(step(Phase::PlantOut, Party::Plant, Party::Emulator));
            }
            s.extend((0..n).map(|c| step(Phase::PlantOut, Party::Plant, Party::Controller(c))));
            s.extend((0..n).map(|c| step(Phase::Inputs, Party::Controller(c), Party::Plant)));
            if active {
                s.extend(referrers.iter().map(|&c| step(Phase::References, Party::Controller(c), Party::Emulator)));
            }
            s
        };
        Schedule {
            before: steps(false),
            active: steps(true),
            groups,
            centre,
            referrers,
            activate_tick: setup.activate_tick,
        }
    }

    /// One controller per area, as across processes.
    pub fn per_area(setup: &Setup, lookahead: bool) -> Schedule {
        Schedule::new(setup, (0..setup.areas.members.len()).map(|a| vec![a]).collect(), lookahead)
    }

    /// The steps of tick k, in order.
    pub fn tick(&self, k: u64) -> &[Step] {
        if k >= self.activate_tick { &self.active } else { &self.before }
    }

    /// The controllers' areas.
    pub fn groups(&self) -> &[Vec<usize>] {
        &self.groups
    }

    /// The controller hosting the central controller.
    pub fn centre(&self) -> Option<usize> {
        self.centre
    }

    /// Whether controller `c` sends on links after its inputs.
    pub fn sends_references(&self, c: usize) -> bool {
        self.referrers.contains(&c)
    }

    /// The controller hosting `area`.
    pub fn controller_of_area(&self, area: usize) -> usize {
        self.groups.iter().position(|g| g.contains(&area)).unwrap_or(0)
    }

    /// What `me` does each tick: the steps it sends, and the frames it
    /// takes (consecutive steps of one phase to it are one wait).
    pub fn plan(&self, me: Party) -> Plan {
        let actions = |steps: &[Step]| {
            let mut out: Vec<Action> = Vec::new();
            let mut sent_broadcast = Vec::new();
            for s in steps {
                if s.from == me {
                    if s.phase.is_broadcast() {
                        if sent_broadcast.contains(&s.phase) {
                            continue;
                        }
                        sent_broadcast.push(s.phase);
                    }
                    out.push(Action::Send(*s));
                } else if s.to == me {
                    match out.last_mut() {
                        Some(Action::Take { phase, senders }) if *phase == s.phase => senders.push(s.from.sender_id()),
                        _ => out.push(Action::Take { phase: s.phase, senders: vec![s.from.sender_id()] }),
                    }
                }
            }
            out
        };
        let joins = |steps: &[Step], acts: &[Action]| -> Vec<bool> {
            (0..acts.len())
                .map(|i| match (&acts[i], acts.get(i + 1)) {
                    (Action::Take { phase: pa, senders: sa }, Some(Action::Take { senders: sb, .. })) => !steps
                        .iter()
                        .any(|s| s.phase == *pa && sa.contains(&s.from.sender_id()) && sb.contains(&s.to.sender_id())),
                    _ => false,
                })
                .collect()
        };
        let (before, active) = (actions(&self.before), actions(&self.active));
        Plan {
            before_joins: joins(&self.before, &before),
            active_joins: joins(&self.active, &active),
            before,
            active,
            activate_tick: self.activate_tick,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::scenario::Scenario;

    fn setup(kind: &str) -> Setup {
        let mut s = Scenario::default();
        s.control.kind = kind.into();
        Setup::new(&s, &plant_sim::Case::ne39()).unwrap()
    }

    /// The centralized tick with lookahead, as docs/protocol.md draws it.
    #[test]
    fn the_central_tick_in_order() {
        let s = setup("centralized");
        let sched = Schedule::per_area(&s, true);
        let k = s.activate_tick;
        let phases: Vec<Phase> = sched.tick(k).iter().map(|st| st.phase).collect();
        use Phase::*;
        assert_eq!(phases[..4], [DeliverA, Commands, DeliverB, DeliverB][..]);
        assert!(sched.tick(0).iter().all(|st| st.phase != Commands), "no commands before activation");
        // The plant sends once and waits for every controller's inputs at once.
        let plan = sched.plan(Party::Plant);
        let n = s.areas.members.len();
        assert_eq!(plan.tick(k).len(), 2);
        assert!(matches!(&plan.tick(k)[1], Action::Take { phase: Inputs, senders } if senders.len() == n));
        // Without lookahead the emulator takes the plant's frame first.
        let plan = Schedule::per_area(&s, false).plan(Party::Emulator);
        assert!(matches!(&plan.tick(k)[0], Action::Take { phase: PlantOut, .. }));
    }

    /// Which takes share one sleep: a controller's deliveries and the
    /// plant's frame do (they come independently); the emulator's plant
    /// frame and the references the controllers send after it do not.
    #[test]
    fn independent_takes_share_a_sleep() {
        use Phase::*;
        let mut sc = Scenario::default();
        sc.control.kind = "distributed".into();
        sc.control.scenario = "B".into();
        let s = Setup::new(&sc, &plant_sim::Case::ne39()).unwrap();
        let sched = Schedule::per_area(&s, true);
        let k = s.activate_tick;
        let joined = |party| {
            let plan = sched.plan(party);
            (0..plan.tick(k).len())
                .filter(|&i| plan.joins_next(k, i))
                .map(|i| match &plan.tick(k)[i] {
                    Action::Take { phase, .. } => *phase,
                    a => panic!("{a:?}"),
                })
                .collect::<Vec<_>>()
        };
        assert_eq!(joined(Party::Controller(1)), [DeliverB]);
        let emu = sched.plan(Party::Emulator);
        let takes: Vec<Phase> = emu
            .tick(k)
            .iter()
            .filter_map(|a| if let Action::Take { phase, .. } = a { Some(*phase) } else { None })
            .collect();
        assert_eq!(takes, [PlantOut, References]);
        assert!(joined(Party::Emulator).is_empty());
        assert!(joined(Party::Plant).is_empty());
    }
}
