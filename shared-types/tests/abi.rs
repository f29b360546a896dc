//! The ABI is pinned: a change of size, alignment or offset breaks every
//! participant written against it (other languages too), so it must be a
//! new type_name version.

use shared_types::{Frame, MAX_RECORDS, Record};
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
fn frame_layout() {
    assert_eq!(offset_of!(Frame, tick), 0);
    assert_eq!(offset_of!(Frame, phase), 8);
    assert_eq!(offset_of!(Frame, sender), 12);
    assert_eq!(offset_of!(Frame, digest), 16);
    assert_eq!(offset_of!(Frame, n_records), 24);
    assert_eq!(offset_of!(Frame, _pad), 28);
    assert_eq!(offset_of!(Frame, records), 32);
    assert_eq!(size_of::<Frame>(), 32 + 56 * MAX_RECORDS);
    assert_eq!(align_of::<Frame>(), 8);
}

#[test]
fn a_forged_count_is_refused() {
    let mut f = Frame::default();
    f.n_records = (MAX_RECORDS + 1) as u32;
    assert!(f.records().is_err());
    f.n_records = 0;
    for _ in 0..MAX_RECORDS {
        f.push(Record::EMPTY).unwrap();
    }
    assert!(f.push(Record::EMPTY).is_err());
}
