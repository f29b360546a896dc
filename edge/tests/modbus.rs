//! The set-point map over Modbus TCP: requests built by the protocol's
//! rules by hand, every refusal with its exception code and no change,
//! malformed frames dropped; and pymodbus (PyPI), a client this project
//! did not write, writing and reading through the non-blocking server.

use edge::modbus::*;

fn mbap(tid: u16, pdu: &[u8]) -> Vec<u8> {
    let mut v = tid.to_be_bytes().to_vec();
    v.extend_from_slice(&[0, 0]);
    v.extend_from_slice(&((pdu.len() + 1) as u16).to_be_bytes());
    v.push(1);
    v.extend_from_slice(pdu);
    v
}

fn write_float(start: u16, v: f32) -> Vec<u8> {
    let b = v.to_bits();
    let mut pdu = vec![16];
    pdu.extend_from_slice(&start.to_be_bytes());
    pdu.extend_from_slice(&2u16.to_be_bytes());
    pdu.push(4);
    pdu.extend_from_slice(&((b >> 16) as u16).to_be_bytes());
    pdu.extend_from_slice(&(b as u16).to_be_bytes());
    pdu
}

#[test]
fn set_points_are_whole_floats_within_their_limits() {
    let mut map = Setpoints::new(vec![0.5, 0.5, 0.3]);
    let mut reply = Vec::new();
    // G2's set-point, registers 2 and 3.
    let o = map.handle(&mbap(7, &write_float(2, -0.125)), &mut reply);
    assert_eq!(o, Outcome::Setpoints(vec![(1, -0.125)]));
    assert_eq!(reply, mbap(7, &[16, 0, 2, 0, 2]));
    assert_eq!(map.value_pu, vec![0.0, -0.125, 0.0]);
    // Read all six registers back: G2's float, high word first.
    let o = map.handle(&mbap(8, &[3, 0, 0, 0, 6]), &mut reply);
    assert_eq!(o, Outcome::Read);
    let b = (-0.125f32).to_bits();
    let mut want = vec![3, 12, 0, 0, 0, 0];
    want.extend_from_slice(&((b >> 16) as u16).to_be_bytes());
    want.extend_from_slice(&(b as u16).to_be_bytes());
    want.extend_from_slice(&[0, 0, 0, 0]);
    assert_eq!(reply, mbap(8, &want));
    // Refusals change nothing and answer function | 0x80 with the code.
    let before = map.clone();
    for (pdu, code) in [
        (write_float(4, 0.31), exception::ILLEGAL_DATA_VALUE), // beyond G3's 0.3
        (write_float(4, f32::NAN), exception::ILLEGAL_DATA_VALUE),
        (write_float(3, 0.1), exception::ILLEGAL_DATA_ADDRESS), // splits a float
        (write_float(6, 0.1), exception::ILLEGAL_DATA_ADDRESS), // no G4
        (vec![3, 0, 4, 0, 3], exception::ILLEGAL_DATA_ADDRESS), // past the map
        (vec![3, 0, 0, 0, 0], exception::ILLEGAL_DATA_VALUE),   // count 0
        (vec![4, 0, 0, 0, 2], exception::ILLEGAL_FUNCTION),     // input registers
        (vec![6, 0, 0, 0, 1], exception::ILLEGAL_FUNCTION),     // single register
        (vec![5, 0, 0, 0x12, 0x34], exception::ILLEGAL_DATA_VALUE), // coil value
        (vec![3, 0], exception::ILLEGAL_DATA_VALUE),            // truncated
    ] {
        let o = map.handle(&mbap(9, &pdu), &mut reply);
        assert!(matches!(o, Outcome::Refused { code: c, .. } if c == code), "{pdu:?}: {o:?}");
        assert_eq!(reply, mbap(9, &[pdu[0] | 0x80, code]), "{pdu:?}");
        assert_eq!(map, before, "{pdu:?} changed the map");
    }
    // Coils: enable G1 and G3, read them.
    assert_eq!(
        map.handle(&mbap(10, &[15, 0, 0, 0, 3, 1, 0b101]), &mut reply),
        Outcome::Enables(vec![(0, true), (1, false), (2, true)])
    );
    assert_eq!(map.handle(&mbap(11, &[1, 0, 0, 0, 3]), &mut reply), Outcome::Read);
    assert_eq!(reply, mbap(11, &[1, 1, 0b101]));
    // Not Modbus TCP: dropped without an answer.
    let mut bad = mbap(12, &[3, 0, 0, 0, 2]);
    bad[3] = 1; // protocol id 1
    assert!(matches!(map.handle(&bad, &mut reply), Outcome::Malformed(_)));
    assert!(reply.is_empty());
    let mut short = mbap(13, &[3, 0, 0, 0, 2]);
    short[5] += 1; // length says one byte more
    assert!(matches!(map.handle(&short, &mut reply), Outcome::Malformed(_)));
}

/// pymodbus writes G3's set-point, enables its unit and meets every
/// refusal with the exception code the map documents, through the
/// non-blocking server polled as a run would poll it.
#[test]
#[cfg_attr(no_python_pymodbus, ignore = "python3 has no pymodbus module (pip install pymodbus)")]
fn pymodbus_writes_and_reads_through_the_server() {
    let mut server = Server::bind("127.0.0.1:0").unwrap();
    let port = server.local_addr().unwrap().port();
    let python = std::env::var("COSIM_PYTHON").unwrap_or_else(|_| "python3".into());
    let script = concat!(env!("CARGO_MANIFEST_DIR"), "/tests/pymodbus_client.py");
    let mut child = std::process::Command::new(python)
        .arg(script)
        .arg(port.to_string())
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    let mut map = Setpoints::new(vec![0.5, 0.5, 0.5, 0.5]);
    let mut outcomes = Vec::new();
    // Poll until the client is done (it exits): the run's tick loop.
    let started = std::time::Instant::now();
    while child.try_wait().unwrap().is_none() {
        server.poll(&mut map, &mut outcomes);
        assert!(started.elapsed() < std::time::Duration::from_secs(60), "the client did not finish");
        std::thread::sleep(std::time::Duration::from_millis(1));
    }
    let o = child.wait_with_output().unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(v["write_g3"], false);
    assert_eq!(v["read_g3"].as_f64(), Some(0.25));
    assert_eq!(v["coil"], false);
    assert_eq!(v["coils"], serde_json::json!([false, false, true, false]));
    assert_eq!(v["too_big"].as_u64(), Some(3));
    assert_eq!(v["half"].as_u64(), Some(2));
    assert_eq!(v["beyond"].as_u64(), Some(2));
    assert_eq!(v["function"].as_u64(), Some(1));
    assert_eq!(v["after"].as_f64(), Some(0.25), "a refused write changed nothing");
    assert_eq!(map.value_pu, vec![0.0, 0.0, 0.25, 0.0]);
    assert_eq!(map.enabled, vec![false, false, true, false]);
    let refused = outcomes.iter().filter(|o| matches!(o, Outcome::Refused { .. })).count();
    assert_eq!(refused, 4, "{outcomes:?}");
}
