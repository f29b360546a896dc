//! Counted wake-ups: a receiver is woken once, when the last frame it
//! sleeps for has been published, not once per frame.
//!
//! Each (service, receiver) pair has a slot of four counters in a page of
//! shared memory (`/dev/shm/cosim_<run>_count_<service>_<receiver>`, with
//! the run's prefix, so it goes with the run's files), and each receiver a
//! bell (`..._count_bell_<receiver>`): how many of the slots it sleeps on
//! still fall short of their want, so that a receiver waiting for frames
//! on several services (a controller: its deliveries and the plant's
//! frame) is woken once, by the sender that completes the set.
//! - `published`: frames this run's own senders have published to the
//!   receiver on the service (each adds one after its frame is out);
//! - `want`: 0 while the receiver is awake; else the value of `published`
//!   at which it is to be woken (it sleeps on the service's listener);
//! - `senders`: one bit per sender that counts (set before its first frame);
//! - `asleep_by_want`: 1 while a receiver that sets `want` holds the slot
//!   (a receiver that does not, such as a controller written in Python
//!   from docs/protocol.md, is notified at every frame, as before).
//!
//! A sender notifies only when its frame brings `published` to the
//! receiver's `want` (it takes the want, so one sender per slot) and that
//! slot was the last one short (the bell counts down to zero), and always
//! for a STOP frame. A sender that does not count (another
//! language's participant, the zenoh bridge) notifies at every frame; the
//! receiver tells the two apart by the bit, read when it takes the
//! sender's frame, and treats a sender it has not heard from as counting
//! (safe: a sender that does not count wakes it anyway). Frames are still
//! received and checked one by one as before; only the notifications
//! change. The sequence, for a receiver missing `m` frames of counting
//! senders, `c` being `published` when it last found its queue empty:
//! set the bell to the number of such slots; per slot store `want = c +
//! m` and look at `published` again (if it reached `want` meanwhile, take
//! the want itself and count the bell down); sleep unless the bell is at
//! zero. A sender: publish, add one, read `want`; if reached, take it
//! (compare-exchange to 0), count the bell down, and notify if it was the
//! last. With sequentially consistent operations either the sender sees
//! the want or the receiver sees the count, and each taken want counts the
//! bell down once: no wake-up is lost. (A count-down of an earlier wait
//! that lands late can only wake the receiver early: it looks again.)

// Pages of shared memory seen as atomics, and an epoll set over the
// listeners of one wait: the one place this crate calls the OS itself
// (every call checked).
#![allow(unsafe_code)]

use std::sync::atomic::{AtomicU64, Ordering::SeqCst};

/// One (service, receiver) pair's counters.
#[repr(C)]
struct SlotMem {
    published: AtomicU64,
    want: AtomicU64,
    senders: AtomicU64,
    asleep_by_want: AtomicU64,
}

/// A receiver's bell: how many slots of its wait are still short.
#[repr(C)]
struct BellMem {
    short: AtomicU64,
}

const PAGE: usize = 4096;

/// A page of a file in /dev/shm, mapped shared (created zero-filled if new).
struct Page {
    mem: *mut u8,
}

// Atomics in a shared mapping that lives as long as the value.
unsafe impl Send for Page {}
unsafe impl Sync for Page {}

impl Page {
    fn map(path: &std::path::Path) -> std::io::Result<Page> {
        use std::os::fd::AsRawFd;
        let file = std::fs::OpenOptions::new().read(true).write(true).create(true).truncate(false).open(path)?;
        // Growing a new file zero-fills it; a file already this long is left as it is.
        if file.metadata()?.len() < PAGE as u64 {
            file.set_len(PAGE as u64)?;
        }
        // SAFETY: a shared read-write mapping of a file at least PAGE
        // long; the kernel aligns it to a page, which suits AtomicU64.
        let p = unsafe {
            libc::mmap(
                std::ptr::null_mut(),
                PAGE,
                libc::PROT_READ | libc::PROT_WRITE,
                libc::MAP_SHARED,
                file.as_raw_fd(),
                0,
            )
        };
        if p == libc::MAP_FAILED {
            return Err(std::io::Error::last_os_error());
        }
        Ok(Page { mem: p.cast() })
    }
}

impl Drop for Page {
    fn drop(&mut self) {
        // SAFETY: mem is the start of a PAGE-long mapping made in `map`,
        // unmapped only here.
        unsafe {
            libc::munmap(self.mem.cast(), PAGE);
        }
    }
}

/// A mapped slot, shared by the receiver and every sender of the service,
/// with the receiver's bell.
pub struct Slot {
    slot: Page,
    bell: Page,
}

/// The bit of a sender id in `senders` (None: an id with no bit, whose
/// frames are treated as not counting; its sender always notifies).
pub fn sender_bit(id: u32) -> Option<u64> {
    match id {
        crate::SENDER_PLANT => Some(1),
        crate::SENDER_EMULATOR => Some(2),
        c if (crate::SENDER_CONTROLLER_BASE..crate::SENDER_CONTROLLER_BASE + 62).contains(&c) => {
            Some(1 << (2 + c - crate::SENDER_CONTROLLER_BASE))
        }
        _ => None,
    }
}

/// Where the slot of `service`'s frames to `receiver` lives for the run
/// whose iceoryx2 prefix is `cosim_<domain>_`.
fn slot_path(domain: &str, service: &str, receiver: u32) -> std::path::PathBuf {
    // FNV-1a of the service name: a file name of fixed length whatever the name.
    let h = service.bytes().fold(0xcbf2_9ce4_8422_2325u64, |h, b| (h ^ b as u64).wrapping_mul(0x100_0000_01b3));
    std::path::PathBuf::from(format!("/dev/shm/cosim_{domain}_count_{h:016x}_{receiver}"))
}

fn bell_path(domain: &str, receiver: u32) -> std::path::PathBuf {
    std::path::PathBuf::from(format!("/dev/shm/cosim_{domain}_count_bell_{receiver}"))
}

/// The counter files a run with this prefix left (a run that crashed); the
/// orchestrator removes them before a run with the same id starts.
pub fn slot_files(domain: &str) -> Vec<std::path::PathBuf> {
    let prefix = format!("cosim_{domain}_count_");
    std::fs::read_dir("/dev/shm")
        .into_iter()
        .flatten()
        .flatten()
        .filter(|e| e.file_name().to_string_lossy().starts_with(&prefix))
        .map(|e| e.path())
        .collect()
}

impl Slot {
    /// Map (creating them if they are not there) the slot of `service`'s
    /// frames to `receiver`, and the receiver's bell.
    pub fn open(domain: &str, service: &str, receiver: u32) -> std::io::Result<Slot> {
        Ok(Slot {
            slot: Page::map(&slot_path(domain, service, receiver))?,
            bell: Page::map(&bell_path(domain, receiver))?,
        })
    }

    fn mem(&self) -> &SlotMem {
        // SAFETY: mapped for the value's life (Drop unmaps), aligned,
        // and only ever accessed through atomics.
        unsafe { &*self.slot.mem.cast::<SlotMem>() }
    }

    fn bell(&self) -> &BellMem {
        // SAFETY: as for `mem`.
        unsafe { &*self.bell.mem.cast::<BellMem>() }
    }

    pub fn published(&self) -> u64 {
        self.mem().published.load(SeqCst)
    }

    /// The senders that count, as bits.
    pub fn senders(&self) -> u64 {
        self.mem().senders.load(SeqCst)
    }

    /// A sender, before its first frame: it counts.
    pub fn join_as_sender(&self, bit: u64) {
        self.mem().senders.fetch_or(bit, SeqCst);
    }

    /// A sender, after its frame is out: whether it is the one to wake
    /// the receiver (the frame completed the receiver's wait, or the
    /// receiver does not sleep by want).
    pub fn count_one(&self) -> bool {
        let m = self.mem();
        let now = m.published.fetch_add(1, SeqCst) + 1;
        if m.asleep_by_want.load(SeqCst) == 0 {
            return true;
        }
        let w = m.want.load(SeqCst);
        w != 0 && now >= w && m.want.compare_exchange(w, 0, SeqCst, SeqCst).is_ok() && self.ring_down()
    }

    /// One slot of the receiver's wait is complete: whether it was the last.
    fn ring_down(&self) -> bool {
        self.bell().short.fetch_sub(1, SeqCst) == 1
    }

    /// The receiver: from now on it sleeps by want (before its subscriber
    /// exists, so before any sender can send to it).
    pub fn hold_as_receiver(&self) {
        let m = self.mem();
        m.want.store(0, SeqCst);
        m.asleep_by_want.store(1, SeqCst);
    }

    /// The receiver is going away: senders notify at every frame again.
    pub fn release_as_receiver(&self) {
        self.mem().asleep_by_want.store(0, SeqCst);
    }

    /// The receiver, before it sleeps: `n` slots of its wait will be short.
    pub fn arm_bell(&self, n: u64) {
        self.bell().short.store(n, SeqCst);
    }

    /// The receiver, before it sleeps: wake me when `published` reaches
    /// `w` (after [`Slot::arm_bell`]). False: it already has (the receiver
    /// took the want and counted the bell down itself); then `true` in the
    /// second place if that left the bell at zero: nothing to sleep for.
    pub fn set_want(&self, w: u64) -> (bool, bool) {
        let m = self.mem();
        m.want.store(w, SeqCst);
        if m.published.load(SeqCst) >= w && m.want.compare_exchange(w, 0, SeqCst, SeqCst).is_ok() {
            return (false, self.ring_down());
        }
        (true, false)
    }

    /// The receiver is awake again.
    pub fn clear_want(&self) {
        self.mem().want.store(0, SeqCst);
    }
}

/// An epoll set over the file descriptors of the listeners one wait
/// sleeps on (built once per set and kept).
pub struct Poll {
    fd: i32,
    fds: Vec<i32>,
}

impl Poll {
    pub fn new(fds: &[i32]) -> std::io::Result<Poll> {
        // SAFETY: plain system calls on descriptors this value owns
        // (the epoll set) or borrows for its life (the listeners').
        let fd = unsafe { libc::epoll_create1(libc::EPOLL_CLOEXEC) };
        if fd < 0 {
            return Err(std::io::Error::last_os_error());
        }
        let poll = Poll { fd, fds: fds.to_vec() };
        for &f in fds {
            let mut ev = libc::epoll_event { events: libc::EPOLLIN as u32, u64: f as u64 };
            // SAFETY: as above.
            if unsafe { libc::epoll_ctl(fd, libc::EPOLL_CTL_ADD, f, &mut ev) } < 0 {
                return Err(std::io::Error::last_os_error());
            }
        }
        Ok(poll)
    }

    /// The listeners' descriptors this set watches.
    pub fn fds(&self) -> &[i32] {
        &self.fds
    }

    /// Sleep until one of the listeners has an event, at most `d`
    /// (rounded up to whole milliseconds; an interrupted sleep returns).
    pub fn wait(&self, d: std::time::Duration) -> std::io::Result<()> {
        let ms = d.as_nanos().div_ceil(1_000_000).min(i32::MAX as u128) as i32;
        let mut ev = [libc::epoll_event { events: 0, u64: 0 }; 4];
        // SAFETY: as above; the buffer holds 4 events.
        let r = unsafe { libc::epoll_wait(self.fd, ev.as_mut_ptr(), ev.len() as i32, ms) };
        if r < 0 {
            let e = std::io::Error::last_os_error();
            if e.kind() != std::io::ErrorKind::Interrupted {
                return Err(e);
            }
        }
        Ok(())
    }
}

impl Drop for Poll {
    fn drop(&mut self) {
        // SAFETY: the epoll descriptor is this value's own.
        unsafe {
            libc::close(self.fd);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn slot(tag: &str) -> (Slot, Slot, String) {
        let domain = format!("fanin{tag}{}", std::process::id());
        let r = Slot::open(&domain, "svc", 0).unwrap();
        let s = Slot::open(&domain, "svc", 0).unwrap();
        (r, s, domain)
    }

    fn clean(domain: &str) {
        slot_files(domain).into_iter().for_each(|p| std::fs::remove_file(p).unwrap());
    }

    /// The last of four senders wakes the receiver, and only it.
    #[test]
    fn only_the_last_counted_frame_wakes() {
        let (r, s, d) = slot("last");
        r.hold_as_receiver();
        for b in [4, 8, 16, 32] {
            s.join_as_sender(b);
        }
        r.arm_bell(1);
        assert_eq!(r.set_want(4), (true, false));
        assert_eq!([s.count_one(), s.count_one(), s.count_one()], [false; 3]);
        assert!(s.count_one());
        // The want was taken: a further frame wakes nobody.
        assert!(!s.count_one());
        // Already reached: the receiver does not sleep.
        r.arm_bell(1);
        assert_eq!(r.set_want(5), (false, true));
        clean(&d);
    }

    /// Two services, one receiver: the frame that completes both wakes it.
    #[test]
    fn the_set_of_two_services_wakes_once() {
        let domain = format!("faninpair{}", std::process::id());
        let (a, b) = (Slot::open(&domain, "a", 7).unwrap(), Slot::open(&domain, "b", 7).unwrap());
        a.hold_as_receiver();
        b.hold_as_receiver();
        a.arm_bell(2);
        assert_eq!(a.set_want(1), (true, false));
        assert_eq!(b.set_want(1), (true, false));
        assert!(!a.count_one(), "one of two is in: no wake-up");
        assert!(b.count_one(), "both are in: wake");
        // Again, with one already in when the receiver looks.
        assert!(!a.count_one());
        a.arm_bell(2);
        assert_eq!(a.set_want(2), (false, false));
        assert_eq!(b.set_want(2), (true, false));
        assert!(b.count_one());
        clean(&domain);
    }

    /// A receiver that does not sleep by want is woken at every frame.
    #[test]
    fn a_receiver_that_sets_no_want_hears_every_frame() {
        let (r, s, d) = slot("plain");
        assert!(s.count_one() && s.count_one());
        r.hold_as_receiver();
        assert!(!s.count_one());
        r.release_as_receiver();
        assert!(s.count_one());
        clean(&d);
    }

    #[test]
    fn sender_bits_are_distinct() {
        let ids = [0u32, 1, 100, 101, 161];
        let bits: Vec<u64> = ids.iter().map(|&i| sender_bit(i).unwrap()).collect();
        assert_eq!(bits.iter().fold(0, |a, b| a | b).count_ones(), 5);
        assert_eq!(sender_bit(162), None);
        assert_eq!(sender_bit(7), None);
    }
}
