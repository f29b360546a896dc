//! The clock the lockstep driver is given: as fast as possible (each tick
//! starts when the last one's inputs are in), or paced to the wall clock
//! (hardware-in-the-loop style: tick k starts at t0 + k * tick / factor,
//! and inputs that miss their deadline are applied when they arrive).

use super::{check_frame, stop_requested};
use crate::error::Error;
use crate::failure::{Failure, FailureKind};
use crate::multi::{Ctx, check_orchestrator};
use crate::roles::Role;
use crate::schedule::{Party, Phase};
use crate::transport::Rx;
use shared_types::{FrameHeader, Record, SENDER_CONTROLLER_BASE};
use std::time::Duration;

/// How the plant's ticks are timed.
pub enum Clock {
    AsFastAsPossible,
    Paced(Pacing),
}

/// Real time starts this long after every participant is connected and
/// set up, so tick 0 does not meet participants still waking.
pub const REALTIME_START_MARGIN: Duration = Duration::from_millis(20);
/// The last part of a real-time wait before a tick's start is spun, not slept.
const REALTIME_SPIN: Duration = Duration::from_micros(80);

/// Real-time bookkeeping of the plant.
#[derive(Default)]
pub struct Pacing {
    /// Tick 0's start on the monotonic clock, ns (moved by slips).
    t0_ns: u64,
    /// One tick of wall-clock time, ns.
    tick_ns: u64,
    /// The current tick's deadline for its inputs, ns.
    deadline_ns: u64,
    /// Per area: the next tick whose inputs are awaited.
    next_input: Vec<u64>,
    start_lateness_ns: Vec<u64>,
    input_lateness_ns: Vec<u64>,
    late: u64,
    /// (tick of the inputs, tick they were applied from) for late input frames.
    late_list: Vec<(u64, u64)>,
    /// Ticks that started more than a tick late, and the schedule moved by them.
    slips: u64,
    slipped_ns: u64,
    shared_t0: Option<std::rc::Rc<std::cell::Cell<u64>>>,
}

impl Pacing {
    /// Ticks of `tick_s` at `factor` times real time, for `n_areas` controllers,
    /// starting after the start margin from now.
    pub fn new(n_areas: usize, tick_s: f64, factor: f64) -> Pacing {
        Pacing {
            next_input: vec![0; n_areas],
            tick_ns: (tick_s / factor * 1e9).round() as u64,
            t0_ns: crate::rt::now_ns() + REALTIME_START_MARGIN.as_nanos() as u64,
            ..Default::default()
        }
    }

    /// Tick 0's start on the monotonic clock, ns, as the schedule stands:
    /// a slip moves it (the cell is kept up to date for the devices, whose
    /// frames are due on the same schedule).
    pub fn shared_t0(&mut self) -> std::rc::Rc<std::cell::Cell<u64>> {
        let cell = self.shared_t0.get_or_insert_with(|| std::rc::Rc::new(std::cell::Cell::new(self.t0_ns)));
        cell.clone()
    }

    /// Wait for tick k's start (an absolute deadline on the monotonic
    /// clock). A tick that starts more than one tick late moves the
    /// schedule (a slip, counted) rather than running the next ticks back
    /// to back to catch up.
    pub fn start_tick(&mut self, ctx: &Ctx, me: &str, k: u64) -> Result<(), Failure> {
        use crate::rt::{now_ns, sleep_until_ns};
        let _ = ctx;
        let start_k = self.t0_ns + k * self.tick_ns;
        sleep_until_ns(start_k, REALTIME_SPIN);
        check_orchestrator(me, k).map_err(|m| Failure::new(FailureKind::OrchestratorGone, Some(k), m.to_string()))?;
        if stop_requested() {
            return Err(Failure::new(
                FailureKind::Interrupted,
                Some(k),
                format!("{me}: stopped at tick {k} on request"),
            ));
        }
        let late_ns = now_ns().saturating_sub(start_k);
        self.start_lateness_ns.push(late_ns);
        let start_k = if late_ns > self.tick_ns {
            self.slips += 1;
            self.slipped_ns += late_ns;
            self.t0_ns += late_ns;
            if let Some(c) = &self.shared_t0 {
                c.set(self.t0_ns);
            }
            start_k + late_ns
        } else {
            start_k
        };
        self.deadline_ns = start_k + self.tick_ns;
        Ok(())
    }

    /// Take the controllers' inputs until tick k's deadline: each frame of
    /// the tick a controller is due for, late ones applied when they come
    /// (the held inputs meanwhile), as a real actuator would. The plant
    /// goes on with held inputs at most two ticks behind the oldest.
    #[allow(clippy::too_many_arguments)]
    pub fn take_inputs(
        &mut self,
        ctx: &Ctx,
        me: &str,
        k: u64,
        rx: &Rx,
        digest: u64,
        role: &mut dyn Role,
        latency: &mut crate::latency::Recorder,
    ) -> Result<(), Failure> {
        use crate::rt::now_ns;
        let deadline = self.deadline_ns;
        while self.next_input.iter().any(|&j| j <= k) {
            let mut got: Option<(usize, FrameHeader)> = None;
            let mut followed = false;
            let next_input = &self.next_input;
            rx.take(&mut |h: &FrameHeader, recs: &[Record]| {
                let a = h.sender.wrapping_sub(SENDER_CONTROLLER_BASE) as usize;
                let due = next_input.get(a).copied();
                followed = h.phase == shared_types::phase::STOP;
                check_frame(me, k, h, recs, digest)?;
                if due.is_none_or(|d| h.phase != Phase::Inputs.wire() || h.tick != d) {
                    return Err(Error::Rejected(format!(
                        "{me}: unexpected frame from {} tick {} phase {}; rejected",
                        crate::peers::sender_name(h.sender),
                        h.tick,
                        h.phase
                    )));
                }
                role.take(k, Phase::Inputs, Party::Controller(a), recs, h.compute_ns)?;
                got = Some((a, *h));
                Ok(())
            })
            .map_err(|e| {
                let e = e.to_string();
                let m = if e.starts_with(me) { e } else { format!("{me}: {e}") };
                Failure::new(if followed { FailureKind::FollowedStop } else { FailureKind::Other }, Some(k), m)
            })?;
            if let Some((a, h)) = got {
                let arrived = now_ns();
                let tick_start = self.t0_ns + h.tick * self.tick_ns;
                self.input_lateness_ns.push(arrived.saturating_sub(tick_start + self.tick_ns));
                if h.tick < k {
                    self.late += 1;
                    self.late_list.push((h.tick, k));
                }
                let loop_ns = arrived.saturating_sub(tick_start);
                latency.record("loop_latency", "ns", loop_ns);
                latency.record("loop_compute", "ns", (h.compute_ns as u64).min(loop_ns));
                latency.record("loop_network", "ns", loop_ns.saturating_sub(h.compute_ns as u64));
                self.next_input[a] += 1;
                continue;
            }
            let now = now_ns();
            let oldest = self.next_input.iter().copied().min().unwrap_or(k);
            if now >= deadline {
                if now - deadline > ctx.timeout.as_nanos() as u64 {
                    let a = self.next_input.iter().position(|&j| j == oldest).unwrap_or(0);
                    return Err(Failure::new(
                        FailureKind::Silent,
                        Some(k),
                        format!(
                            "{me}: no inputs from controller --area {} for tick {oldest} within {:?} of their deadline",
                            a + 1,
                            ctx.timeout
                        ),
                    ));
                }
                // Go on with the held inputs; a small wait keeps the lag
                // bounded by the controllers' pace.
                if k - oldest < 2 {
                    break;
                }
            }
            let left = Duration::from_nanos(if now < deadline { deadline - now } else { 1_000_000 });
            // Wake for the last input due by k (counted wake-ups); the
            // deadline ends the sleep before that.
            let mut due = [0u32; 256];
            let mut m = 0;
            for (a, &j) in self.next_input.iter().enumerate() {
                for _ in j..=k {
                    if m < due.len() {
                        due[m] = SENDER_CONTROLLER_BASE + a as u32;
                        m += 1;
                    }
                }
            }
            rx.wait(&due[..m], left.min(Duration::from_millis(100)))
                .map_err(|e| Error::Rejected(format!("{me}: {e}")))?;
        }
        Ok(())
    }

    /// The lateness series, into the plant's latency histograms.
    pub fn record_into(&self, latency: &mut crate::latency::Recorder) {
        for (name, v) in [("tick_start_lateness", &self.start_lateness_ns), ("input_lateness", &self.input_lateness_ns)]
        {
            for &x in v {
                latency.record(name, "ns", x);
            }
        }
    }

    /// realtime.json.
    pub fn report(&self, factor: f64, achieved: f64, ticks: f64) -> serde_json::Value {
        serde_json::json!({
            "speed_requested": factor,
            "real_time_factor_achieved": achieved,
            "ticks": ticks,
            "input_frames": self.input_lateness_ns.len(),
            "inputs_late": self.late,
            "slips": self.slips,
            "slipped_s": self.slipped_ns as f64 * 1e-9,
            "start_margin_s": REALTIME_START_MARGIN.as_secs_f64(),
            "late_inputs": self.late_list.iter().take(1000).map(|(j, k)| serde_json::json!({"tick": j, "applied_at_tick": k})).collect::<Vec<_>>(),
        })
    }
}
