//! No allocation per tick in the run loops: a counting allocator around
//! the in-process runner (the same plant, emulator and controller code the
//! participants run). A run of 2N ticks may allocate only a little more
//! than a run of N: the trajectory's vectors grow by doubling (a few
//! allocations in all), nothing is allocated per tick.

// A global allocator is unsafe code by nature; this one only counts and
// forwards to the system allocator.
#![allow(unsafe_code)]

use std::alloc::{GlobalAlloc, Layout, System};
use std::sync::atomic::{AtomicU64, Ordering};

struct Counting;

static ALLOCATIONS: AtomicU64 = AtomicU64::new(0);

unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        ALLOCATIONS.fetch_add(1, Ordering::Relaxed);
        // SAFETY: forwarded unchanged to the system allocator.
        unsafe { System.alloc(layout) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        // SAFETY: `ptr` came from `alloc` above with this layout.
        unsafe { System.dealloc(ptr, layout) }
    }
    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        ALLOCATIONS.fetch_add(1, Ordering::Relaxed);
        // SAFETY: as `alloc` and `dealloc`.
        unsafe { System.realloc(ptr, layout, new_size) }
    }
}

#[global_allocator]
static GLOBAL: Counting = Counting;

fn allocations_of(scenario: &str, t_end_s: f64) -> u64 {
    let mut s = cosim::scenario::Scenario::from_toml(scenario, "test").unwrap();
    s.t_end_s = t_end_s;
    let case = plant_sim::Case::ne39();
    let before = ALLOCATIONS.load(Ordering::Relaxed);
    let r = cosim::runner::run_in_process(&s, &case).unwrap();
    let after = ALLOCATIONS.load(Ordering::Relaxed);
    drop(r);
    after - before
}

/// Each control kind (centralized has the central controller's loop), with
/// jitter and loss on the links. One test, so that no other test's
/// allocations are counted at the same time.
#[test]
fn the_tick_loop_allocates_nothing_per_tick() {
    for (name, body) in [
        ("adaptive", "[links]\njitter = \"uniform\"\njitter_ms = 5.0\nloss = 0.05\n"),
        ("centralized", "[control]\nkind = \"centralized\"\n[links]\nloss = 0.05\n"),
        ("decentralized", "[control]\nkind = \"decentralized\"\n"),
        ("distributed", "[control]\nkind = \"distributed\"\nscenario = \"B\"\n"),
        // Every channel model at once: the queues, floods, replay history
        // and delay counts grow to their steady size, then no more.
        (
            "every channel model",
            "[control]\nkind = \"centralized\"\n\
             [links]\njitter = \"normal\"\njitter_ms = 2.0\nloss_state = [0.01, 0.3]\nduplicate = 0.02\n\
             corrupt = 0.01\nrate_kbit = 2000.0\noverhead_bytes = 28\nlimit = 50\n\
             [[link]]\nselect = \"kind:meas\"\nreorder = 0.05\n\
             [[link]]\nselect = \"area:2\"\nbottleneck = \"wan2\"\n\
             [[flood]]\nlinks = [\"G2\"]\nfrom_s = 0.5\nto_s = 4.0\nrate_kbit = 1200.0\n\
             [[attack]]\nlinks = [\"kind:meas\"]\nfrom_s = 0.8\nto_s = 4.0\nkind = \"replay\"\nlag_ms = 100.0\n",
        ),
    ] {
        let short = allocations_of(body, 2.0);
        let long = allocations_of(body, 4.0);
        let extra_ticks = 2000.0;
        let per_tick = long.saturating_sub(short) as f64 / extra_ticks;
        // The doubling growth of about 50 trajectory vectors accounts for
        // ~50 of the extra allocations; one per tick would be 2000.
        assert!(per_tick < 0.1, "{name}: {short} allocations for 2 s, {long} for 4 s: {per_tick:.3} per tick");
    }
}
