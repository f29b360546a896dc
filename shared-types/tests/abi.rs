//! The ABI is pinned: a change of size, alignment or offset breaks every
//! participant written against it (other languages too), so it must be a
//! new type_name version.

use shared_types::{FrameHeader, Injection, Record};
use std::mem::{align_of, offset_of, size_of};

#[test]
fn record_layout() {
    assert_eq!(size_of::<Record>(), 56);
    assert_eq!(align_of::<Record>(), 8);
    assert_eq!(offset_of!(Record, link), 0);
    assert_eq!(offset_of!(Record, kind), 4);
    assert_eq!(offset_of!(Record, sample_tick), 8);
    assert_eq!(offset_of!(Record, generator), 16);
    assert_eq!(offset_of!(Record, version), 20);
    assert_eq!(offset_of!(Record, f), 24);
}

#[test]
fn header_layout() {
    assert_eq!(size_of::<FrameHeader>(), 32);
    assert_eq!(align_of::<FrameHeader>(), 8);
    assert_eq!(offset_of!(FrameHeader, tick), 0);
    assert_eq!(offset_of!(FrameHeader, phase), 8);
    assert_eq!(offset_of!(FrameHeader, sender), 12);
    assert_eq!(offset_of!(FrameHeader, digest), 16);
    assert_eq!(offset_of!(FrameHeader, n_records), 24);
    assert_eq!(offset_of!(FrameHeader, _pad), 28);
}

#[test]
fn injection_layout() {
    assert_eq!(size_of::<Injection>(), 88);
    assert_eq!(offset_of!(Injection, kind), 0);
    assert_eq!(offset_of!(Injection, selector_len), 4);
    assert_eq!(offset_of!(Injection, selector), 8);
    assert_eq!(offset_of!(Injection, extra_delay_ms), 72);
    assert_eq!(offset_of!(Injection, loss), 80);
    let i = Injection::new(1, "G3", 0.0, 0.0).unwrap();
    assert_eq!(i.selector().unwrap(), "G3");
    assert!(Injection::new(1, "", 0.0, 0.0).is_err());
}

#[test]
fn injection_reply_layout() {
    use shared_types::InjectionReply;
    assert_eq!(size_of::<InjectionReply>(), 160);
    assert_eq!(align_of::<InjectionReply>(), 8);
    assert_eq!(offset_of!(InjectionReply, publisher_id), 0);
    assert_eq!(offset_of!(InjectionReply, tick), 16);
    assert_eq!(offset_of!(InjectionReply, status), 24);
    assert_eq!(offset_of!(InjectionReply, n_links), 28);
    assert_eq!(offset_of!(InjectionReply, message_len), 32);
    assert_eq!(offset_of!(InjectionReply, message), 40);
    let r = InjectionReply::new(u128::MAX - 5, 7, true, 3, "ok é");
    assert_eq!((r.id(), r.tick, r.n_links, r.message().as_str()), (u128::MAX - 5, 7, 3, "ok é"));
    let long = "é".repeat(100);
    assert!(InjectionReply::new(1, 0, false, 0, &long).message().len() <= 120);
}
