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
    assert_eq!(offset_of!(FrameHeader, compute_ns), 28);
}

#[test]
fn injection_layout() {
    assert_eq!(size_of::<Injection>(), 104);
    assert_eq!(offset_of!(Injection, kind), 0);
    assert_eq!(offset_of!(Injection, selector_len), 4);
    assert_eq!(offset_of!(Injection, selector), 8);
    assert_eq!(offset_of!(Injection, extra_delay_ms), 72);
    assert_eq!(offset_of!(Injection, loss), 80);
    assert_eq!(offset_of!(Injection, value), 88);
    assert_eq!(offset_of!(Injection, fields), 96);
    assert_eq!(offset_of!(Injection, packet_bytes), 100);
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

/// The C header: its table matches the Rust layout, the committed file is
/// the generator's output, and the C compiler agrees on every offset.
#[test]
fn c_header_matches_the_rust_layout() {
    use shared_types::c_header::{STRUCTS, c_layout, header};
    use shared_types::{InjectionReply, kind, phase};
    let rust: [(usize, Vec<usize>); 4] = [
        (
            size_of::<FrameHeader>(),
            vec![
                offset_of!(FrameHeader, tick),
                offset_of!(FrameHeader, phase),
                offset_of!(FrameHeader, sender),
                offset_of!(FrameHeader, digest),
                offset_of!(FrameHeader, n_records),
                offset_of!(FrameHeader, compute_ns),
            ],
        ),
        (
            size_of::<Record>(),
            vec![
                offset_of!(Record, link),
                offset_of!(Record, kind),
                offset_of!(Record, sample_tick),
                offset_of!(Record, generator),
                offset_of!(Record, version),
                offset_of!(Record, f),
            ],
        ),
        (
            size_of::<Injection>(),
            vec![
                offset_of!(Injection, kind),
                offset_of!(Injection, selector_len),
                offset_of!(Injection, selector),
                offset_of!(Injection, extra_delay_ms),
                offset_of!(Injection, loss),
                offset_of!(Injection, value),
                offset_of!(Injection, fields),
                offset_of!(Injection, packet_bytes),
            ],
        ),
        (
            size_of::<InjectionReply>(),
            vec![
                offset_of!(InjectionReply, publisher_id),
                offset_of!(InjectionReply, tick),
                offset_of!(InjectionReply, status),
                offset_of!(InjectionReply, n_links),
                offset_of!(InjectionReply, message_len),
                offset_of!(InjectionReply, _pad),
                offset_of!(InjectionReply, message),
            ],
        ),
    ];
    for ((name, _, fields), (size, offs)) in STRUCTS.iter().zip(&rust) {
        let (c_offs, c_size) = c_layout(fields);
        assert_eq!((&c_offs, c_size), (offs, *size), "{name}");
    }
    assert_eq!((kind::INPUT, phase::REFERENCES, phase::STOP), (6, 8, 7));
    let path = concat!(env!("CARGO_MANIFEST_DIR"), "/include/cosim_wire.h");
    let committed = std::fs::read_to_string(path).unwrap_or_default();
    assert!(
        committed == header(),
        "include/cosim_wire.h is not the generator's output: write shared_types::c_header::header() to it"
    );
    // The C compiler's own offsets (cc is what Rust links with).
    let dir = std::env::temp_dir().join(format!("cosim-abi-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let mut c = format!("#include <stddef.h>\n#include \"{path}\"\n");
    for ((name, _, fields), (size, offs)) in STRUCTS.iter().zip(&rust) {
        c.push_str(&format!("_Static_assert(sizeof(struct {name}) == {size}, \"{name} size\");\n"));
        for ((_, field, _), off) in fields.iter().zip(offs) {
            c.push_str(&format!("_Static_assert(offsetof(struct {name}, {field}) == {off}, \"{name}.{field}\");\n"));
        }
    }
    c.push_str("int main(void) { return 0; }\n");
    std::fs::write(dir.join("abi.c"), c).unwrap();
    let o = std::process::Command::new("cc")
        .args(["-std=c11", "-fsyntax-only"])
        .arg(dir.join("abi.c"))
        .output()
        .expect("cc (the C compiler Rust links with) runs");
    let _ = std::fs::remove_dir_all(&dir);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
}
