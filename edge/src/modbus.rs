//! Storage set-points over Modbus TCP: the register map, the request
//! codec (MBAP header, function codes 1, 3, 5, 15, 16, exception codes)
//! and a non-blocking server polled once per tick. Transport and run
//! logic apart: `Setpoints::handle` answers one request, `Server` only
//! moves bytes.
//!
//! The map, for generators G1..Gm:
//! - holding registers 2(i-1) and 2(i-1)+1: Gi's storage set-point, pu on
//!   the system base, an IEEE-754 float32, high word first; written whole
//!   (function 16 over both registers), checked against Gi's storage limit;
//! - coil i-1: Gi's unit enabled (its set-point drives its storage).
//!
//! A request the map cannot take gets an exception and changes nothing:
//! 1 an unsupported function, 2 an address outside the map or a write
//! that splits a float, 3 a value out of range (a set-point beyond the
//! storage limit or not finite, a bad count or coil value).

use std::io::{ErrorKind, Read, Write};
use std::net::{TcpListener, TcpStream};

/// The MBAP header's length: transaction, protocol, length, unit.
const MBAP: usize = 7;
/// The longest Modbus TCP frame (MBAP + 253 bytes of PDU).
pub const MAX_FRAME: usize = 260;

pub mod exception {
    pub const ILLEGAL_FUNCTION: u8 = 1;
    pub const ILLEGAL_DATA_ADDRESS: u8 = 2;
    pub const ILLEGAL_DATA_VALUE: u8 = 3;
}

/// What a request did, for the run's log.
#[derive(Debug, Clone, PartialEq)]
pub enum Outcome {
    /// Read registers or coils.
    Read,
    /// Set-points written: (generator index, value pu).
    Setpoints(Vec<(usize, f32)>),
    /// Coils written: (generator index, enabled).
    Enables(Vec<(usize, bool)>),
    /// Refused with this exception code, and why.
    Refused { function: u8, code: u8, why: String },
    /// Not a Modbus TCP frame (bad protocol id or length): dropped.
    Malformed(String),
}

/// The register map's state: every unit's set-point and enable.
#[derive(Debug, Clone, PartialEq)]
pub struct Setpoints {
    /// Each unit's limit, pu (|set-point| at most this).
    pub limit_pu: Vec<f64>,
    pub value_pu: Vec<f32>,
    pub enabled: Vec<bool>,
}

impl Setpoints {
    pub fn new(limit_pu: Vec<f64>) -> Setpoints {
        let n = limit_pu.len();
        Setpoints { limit_pu, value_pu: vec![0.0; n], enabled: vec![false; n] }
    }

    fn registers(&self) -> usize {
        2 * self.value_pu.len()
    }

    fn register(&self, r: usize) -> u16 {
        let bits = self.value_pu[r / 2].to_bits();
        if r.is_multiple_of(2) { (bits >> 16) as u16 } else { bits as u16 }
    }

    /// Answer one whole frame (`request`, MBAP header included) into
    /// `reply` (cleared; empty for a malformed frame, which gets no answer).
    pub fn handle(&mut self, request: &[u8], reply: &mut Vec<u8>) -> Outcome {
        reply.clear();
        if request.len() < MBAP + 1 {
            return Outcome::Malformed(format!("{} bytes: shorter than a header and a function code", request.len()));
        }
        let protocol = u16::from_be_bytes([request[2], request[3]]);
        let length = u16::from_be_bytes([request[4], request[5]]) as usize;
        if protocol != 0 || length + 6 != request.len() {
            return Outcome::Malformed(format!("protocol {protocol}, length {length} for {} bytes", request.len()));
        }
        let pdu = &request[MBAP..];
        let function = pdu[0];
        let be = |i: usize| pdu.get(i..i + 2).map(|b| u16::from_be_bytes([b[0], b[1]]) as usize);
        // The answer's header: the request's transaction and unit.
        reply.extend_from_slice(&request[..MBAP]);
        let refuse = |reply: &mut Vec<u8>, code: u8, why: String| {
            reply.truncate(MBAP);
            reply.push(function | 0x80);
            reply.push(code);
            Outcome::Refused { function, code, why }
        };
        let outcome = match function {
            // Read holding registers.
            3 => {
                let (Some(start), Some(count)) = (be(1), be(3)) else {
                    return self.finish(refuse(reply, exception::ILLEGAL_DATA_VALUE, "truncated read".into()), reply);
                };
                if !(1..=125).contains(&count) {
                    return self.finish(refuse(reply, exception::ILLEGAL_DATA_VALUE, format!("count {count}")), reply);
                }
                if start + count > self.registers() {
                    let why =
                        format!("registers {start}..{} beyond the {} of the map", start + count, self.registers());
                    return self.finish(refuse(reply, exception::ILLEGAL_DATA_ADDRESS, why), reply);
                }
                reply.push(3);
                reply.push((2 * count) as u8);
                for r in start..start + count {
                    reply.extend_from_slice(&self.register(r).to_be_bytes());
                }
                Outcome::Read
            }
            // Write multiple registers: whole floats only.
            16 => {
                let (Some(start), Some(count)) = (be(1), be(3)) else {
                    return self.finish(refuse(reply, exception::ILLEGAL_DATA_VALUE, "truncated write".into()), reply);
                };
                let bytes = pdu.get(5).copied().unwrap_or(0) as usize;
                if !(1..=123).contains(&count) || bytes != 2 * count || pdu.len() != 6 + bytes {
                    let why = format!("count {count} with {bytes} bytes in a PDU of {}", pdu.len());
                    return self.finish(refuse(reply, exception::ILLEGAL_DATA_VALUE, why), reply);
                }
                if !start.is_multiple_of(2) || !count.is_multiple_of(2) || start + count > self.registers() {
                    let why = format!(
                        "registers {start}..{}: set-points are whole float32 pairs at even addresses below {}",
                        start + count,
                        self.registers()
                    );
                    return self.finish(refuse(reply, exception::ILLEGAL_DATA_ADDRESS, why), reply);
                }
                let mut new = Vec::with_capacity(count / 2);
                for k in 0..count / 2 {
                    let hi = u16::from_be_bytes([pdu[6 + 4 * k], pdu[7 + 4 * k]]) as u32;
                    let lo = u16::from_be_bytes([pdu[8 + 4 * k], pdu[9 + 4 * k]]) as u32;
                    let v = f32::from_bits((hi << 16) | lo);
                    let g = start / 2 + k;
                    if !(v.is_finite() && (v as f64).abs() <= self.limit_pu[g]) {
                        let why =
                            format!("G{} set-point {v} pu beyond its storage limit of {} pu", g + 1, self.limit_pu[g]);
                        return self.finish(refuse(reply, exception::ILLEGAL_DATA_VALUE, why), reply);
                    }
                    new.push((g, v));
                }
                for &(g, v) in &new {
                    self.value_pu[g] = v;
                }
                reply.push(16);
                reply.extend_from_slice(&(start as u16).to_be_bytes());
                reply.extend_from_slice(&(count as u16).to_be_bytes());
                Outcome::Setpoints(new)
            }
            // Read coils.
            1 => {
                let (Some(start), Some(count)) = (be(1), be(3)) else {
                    return self.finish(refuse(reply, exception::ILLEGAL_DATA_VALUE, "truncated read".into()), reply);
                };
                if !(1..=2000).contains(&count) {
                    return self.finish(refuse(reply, exception::ILLEGAL_DATA_VALUE, format!("count {count}")), reply);
                }
                if start + count > self.enabled.len() {
                    let why = format!("coils {start}..{} beyond the {} units", start + count, self.enabled.len());
                    return self.finish(refuse(reply, exception::ILLEGAL_DATA_ADDRESS, why), reply);
                }
                reply.push(1);
                reply.push(count.div_ceil(8) as u8);
                let at = reply.len();
                reply.resize(at + count.div_ceil(8), 0);
                for i in 0..count {
                    if self.enabled[start + i] {
                        reply[at + i / 8] |= 1 << (i % 8);
                    }
                }
                Outcome::Read
            }
            // Write single coil.
            5 => {
                let (Some(addr), Some(value)) = (be(1), be(3)) else {
                    return self.finish(refuse(reply, exception::ILLEGAL_DATA_VALUE, "truncated write".into()), reply);
                };
                if addr >= self.enabled.len() {
                    let why = format!("coil {addr} beyond the {} units", self.enabled.len());
                    return self.finish(refuse(reply, exception::ILLEGAL_DATA_ADDRESS, why), reply);
                }
                let on = match value {
                    0xFF00 => true,
                    0x0000 => false,
                    v => {
                        let why = format!("coil value 0x{v:04x} (0xFF00 on, 0x0000 off)");
                        return self.finish(refuse(reply, exception::ILLEGAL_DATA_VALUE, why), reply);
                    }
                };
                self.enabled[addr] = on;
                reply.extend_from_slice(&pdu[..5]);
                Outcome::Enables(vec![(addr, on)])
            }
            // Write multiple coils.
            15 => {
                let (Some(start), Some(count)) = (be(1), be(3)) else {
                    return self.finish(refuse(reply, exception::ILLEGAL_DATA_VALUE, "truncated write".into()), reply);
                };
                let bytes = pdu.get(5).copied().unwrap_or(0) as usize;
                if !(1..=1968).contains(&count) || bytes != count.div_ceil(8) || pdu.len() != 6 + bytes {
                    let why = format!("count {count} with {bytes} bytes");
                    return self.finish(refuse(reply, exception::ILLEGAL_DATA_VALUE, why), reply);
                }
                if start + count > self.enabled.len() {
                    let why = format!("coils {start}..{} beyond the {} units", start + count, self.enabled.len());
                    return self.finish(refuse(reply, exception::ILLEGAL_DATA_ADDRESS, why), reply);
                }
                let new: Vec<(usize, bool)> =
                    (0..count).map(|i| (start + i, pdu[6 + i / 8] & (1 << (i % 8)) != 0)).collect();
                for &(g, on) in &new {
                    self.enabled[g] = on;
                }
                reply.push(15);
                reply.extend_from_slice(&pdu[1..5]);
                Outcome::Enables(new)
            }
            f => refuse(reply, exception::ILLEGAL_FUNCTION, format!("function {f} (served: 1, 3, 5, 15, 16)")),
        };
        self.finish(outcome, reply)
    }

    /// Fill in the answer's MBAP length.
    fn finish(&self, outcome: Outcome, reply: &mut [u8]) -> Outcome {
        if reply.len() >= MBAP {
            let len = (reply.len() - 6) as u16;
            reply[4..6].copy_from_slice(&len.to_be_bytes());
        }
        outcome
    }
}

/// A Modbus TCP server polled without blocking: each `poll` accepts new
/// clients, answers every whole request received, and returns what they
/// did. Connections that send a malformed frame or go away are closed.
pub struct Server {
    listener: TcpListener,
    clients: Vec<(TcpStream, Vec<u8>)>,
    reply: Vec<u8>,
}

impl Server {
    pub fn bind(addr: &str) -> std::io::Result<Server> {
        let listener = TcpListener::bind(addr)?;
        listener.set_nonblocking(true)?;
        Ok(Server { listener, clients: Vec::new(), reply: Vec::with_capacity(MAX_FRAME) })
    }

    pub fn local_addr(&self) -> std::io::Result<std::net::SocketAddr> {
        self.listener.local_addr()
    }

    /// Serve what has arrived; the outcomes in order.
    pub fn poll(&mut self, map: &mut Setpoints, outcomes: &mut Vec<Outcome>) {
        while let Ok((s, _)) = self.listener.accept() {
            if s.set_nonblocking(true).is_ok() {
                let _ = s.set_nodelay(true);
                self.clients.push((s, Vec::with_capacity(MAX_FRAME)));
            }
        }
        let mut i = 0;
        while i < self.clients.len() {
            let (s, buf) = &mut self.clients[i];
            if serve(s, buf, map, &mut self.reply, outcomes) {
                i += 1;
            } else {
                self.clients.swap_remove(i);
            }
        }
    }
}

/// Read what a client sent and answer every whole request; whether the
/// connection stays open. Nothing is allocated unless a request comes.
fn serve(
    s: &mut TcpStream,
    buf: &mut Vec<u8>,
    map: &mut Setpoints,
    reply: &mut Vec<u8>,
    outcomes: &mut Vec<Outcome>,
) -> bool {
    let mut chunk = [0u8; MAX_FRAME];
    loop {
        match s.read(&mut chunk) {
            Ok(0) => return false,
            Ok(n) => buf.extend_from_slice(&chunk[..n]),
            Err(e) if e.kind() == ErrorKind::WouldBlock => break,
            Err(_) => return false,
        }
    }
    while buf.len() >= 6 {
        let len = u16::from_be_bytes([buf[4], buf[5]]) as usize;
        if !(2..=MAX_FRAME - 6).contains(&len) {
            outcomes.push(Outcome::Malformed(format!("MBAP length {len}")));
            return false;
        }
        if buf.len() < 6 + len {
            break;
        }
        let o = map.handle(&buf[..6 + len], reply);
        buf.drain(..6 + len);
        let malformed = matches!(o, Outcome::Malformed(_));
        outcomes.push(o);
        if malformed || (!reply.is_empty() && s.write_all(reply).is_err()) {
            return false;
        }
    }
    true
}
