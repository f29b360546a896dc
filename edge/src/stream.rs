//! A C37.118.2 stream's transport: over TCP, a server that PDCs connect
//! to and command (start, stop, send CFG-1, CFG-2, header); over UDP,
//! spontaneous frames sent to one device's address (CFG-2 first and then
//! once a minute, as spontaneous streams repeat it). Polled without
//! blocking, once per tick; nothing is allocated per frame once the
//! clients are connected.

use crate::c37118::{self, C37Error, Command, FrameType, Stamp};
use std::io::{ErrorKind, Read, Write};
use std::net::{SocketAddr, TcpListener, TcpStream, UdpSocket};

/// Where a stream is served: `tcp:HOST:PORT` (listen there) or
/// `udp:HOST:PORT` (send there).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Serve {
    Tcp(SocketAddr),
    Udp(SocketAddr),
}

impl std::str::FromStr for Serve {
    type Err = String;
    fn from_str(s: &str) -> Result<Serve, String> {
        let bad = || format!("'{s}': give tcp:HOST:PORT or udp:HOST:PORT with HOST an IP, as tcp:127.0.0.1:4712");
        let (proto, addr) = s.split_once(':').ok_or_else(bad)?;
        let addr: SocketAddr = addr.parse().map_err(|_| bad())?;
        match proto {
            "tcp" => Ok(Serve::Tcp(addr)),
            "udp" if addr.port() == 0 => Err(format!("'{s}': a UDP stream needs the device's port (not 0)")),
            "udp" => Ok(Serve::Udp(addr)),
            _ => Err(bad()),
        }
    }
}

impl std::fmt::Display for Serve {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Serve::Tcp(a) => write!(f, "tcp:{a}"),
            Serve::Udp(a) => write!(f, "udp:{a}"),
        }
    }
}

/// What happened on the stream's control side, for the run's log.
#[derive(Debug, Clone, PartialEq)]
pub enum Event {
    Connected(SocketAddr),
    Closed(SocketAddr),
    /// A command obeyed (its answer sent, or the data turned on or off).
    Command(SocketAddr, Command),
    /// A command frame refused, with why (the connection stays open).
    Refused(SocketAddr, String),
    /// A client that could not take a whole frame without blocking the
    /// run (its receive buffer full): its connection is closed, since a
    /// TCP stream cannot skip part of a frame.
    Behind(SocketAddr),
}

struct Client {
    stream: TcpStream,
    peer: SocketAddr,
    inbuf: Vec<u8>,
    on: bool,
}

/// The stream's frames to answer with, built once.
pub struct Frames {
    pub config: c37118::Config,
    pub header: String,
    /// What CFG-3 adds (service class, window, group delay).
    pub cfg3: c37118::Cfg3Info,
}

enum Transport {
    Tcp { listener: TcpListener, clients: Vec<Client> },
    Udp { socket: UdpSocket, to: SocketAddr, cfg_sent_at: Option<u32> },
}

/// One stream's server (TCP) or sender (UDP).
pub struct StreamServer {
    transport: Transport,
    frames: Frames,
    scratch: Vec<u8>,
}

/// The longest command frame taken (extended frames carry at most 65518
/// bytes of data; a PDC's are 18).
const MAX_COMMAND: usize = 65_535;

impl StreamServer {
    /// Listen (TCP) or open a socket to send from (UDP).
    pub fn open(serve: Serve, frames: Frames) -> std::io::Result<StreamServer> {
        let transport = match serve {
            Serve::Tcp(a) => {
                let listener = TcpListener::bind(a)?;
                listener.set_nonblocking(true)?;
                Transport::Tcp { listener, clients: Vec::new() }
            }
            Serve::Udp(to) => {
                let any: SocketAddr = if to.is_ipv4() { "0.0.0.0:0" } else { "[::]:0" }.parse().expect("address");
                let socket = UdpSocket::bind(any)?;
                socket.set_nonblocking(true)?;
                Transport::Udp { socket, to, cfg_sent_at: None }
            }
        };
        Ok(StreamServer { transport, frames, scratch: Vec::with_capacity(1024) })
    }

    pub fn local_addr(&self) -> std::io::Result<SocketAddr> {
        match &self.transport {
            Transport::Tcp { listener, .. } => listener.local_addr(),
            Transport::Udp { socket, .. } => socket.local_addr(),
        }
    }

    /// Whether a device takes data now: a TCP client that sent start, or
    /// a UDP stream (always on).
    pub fn any_on(&self) -> bool {
        match &self.transport {
            Transport::Tcp { clients, .. } => clients.iter().any(|c| c.on),
            Transport::Udp { .. } => true,
        }
    }

    /// Accept clients and obey their commands (answers stamped `now`).
    pub fn poll(&mut self, now: Stamp, events: &mut Vec<Event>) {
        let Transport::Tcp { listener, clients } = &mut self.transport else { return };
        while let Ok((s, peer)) = listener.accept() {
            if s.set_nonblocking(true).is_ok() {
                let _ = s.set_nodelay(true);
                // An answer (CFG, header) is written blocking, but never
                // for long: a client that does not read is dropped.
                let _ = s.set_write_timeout(Some(std::time::Duration::from_millis(200)));
                events.push(Event::Connected(peer));
                clients.push(Client { stream: s, peer, inbuf: Vec::with_capacity(64), on: false });
            }
        }
        let mut i = 0;
        while i < clients.len() {
            if serve(&mut clients[i], &self.frames, now, &mut self.scratch, events) {
                i += 1;
            } else {
                events.push(Event::Closed(clients[i].peer));
                clients.swap_remove(i);
            }
        }
    }

    /// Send a data frame (whole) to every device that takes data: how many
    /// took it. A UDP stream sends CFG-2 first, and again at every whole
    /// minute of `now` (SOC).
    pub fn send_data(&mut self, frame: &[u8], now: Stamp, events: &mut Vec<Event>) -> usize {
        match &mut self.transport {
            Transport::Tcp { clients, .. } => {
                let mut took = 0;
                let mut i = 0;
                while i < clients.len() {
                    let c = &mut clients[i];
                    if !c.on {
                        i += 1;
                        continue;
                    }
                    match c.stream.write(frame) {
                        Ok(n) if n == frame.len() => {
                            took += 1;
                            i += 1;
                        }
                        Ok(_) | Err(_) => {
                            // Part of a frame (or none, buffer full) cannot
                            // be taken back: the client is dropped.
                            events.push(Event::Behind(c.peer));
                            clients.swap_remove(i);
                        }
                    }
                }
                took
            }
            Transport::Udp { socket, to, cfg_sent_at } => {
                let minute = now.soc / 60;
                if *cfg_sent_at != Some(minute) {
                    self.frames.config.config_frame(FrameType::Cfg2, now, &mut self.scratch);
                    let _ = socket.send_to(&self.scratch, *to);
                    *cfg_sent_at = Some(minute);
                }
                // A datagram the kernel refuses (no buffer, nobody
                // listening yet) is gone, as on a real network.
                usize::from(socket.send_to(frame, *to).map(|n| n == frame.len()).unwrap_or(false))
            }
        }
    }
}

/// Read a client's bytes and obey every whole command frame; whether the
/// connection stays open.
fn serve(c: &mut Client, frames: &Frames, now: Stamp, out: &mut Vec<u8>, events: &mut Vec<Event>) -> bool {
    let mut chunk = [0u8; 512];
    loop {
        match c.stream.read(&mut chunk) {
            Ok(0) => return false,
            Ok(n) => c.inbuf.extend_from_slice(&chunk[..n]),
            Err(e) if e.kind() == ErrorKind::WouldBlock => break,
            Err(_) => return false,
        }
    }
    while c.inbuf.len() >= 4 {
        let size = u16::from_be_bytes([c.inbuf[2], c.inbuf[3]]) as usize;
        if c.inbuf[0] != 0xAA || !(16..=MAX_COMMAND).contains(&size) {
            // Not a frame's start: what follows cannot be delimited.
            events
                .push(Event::Refused(c.peer, C37Error::Sync(u16::from_be_bytes([c.inbuf[0], c.inbuf[1]])).to_string()));
            return false;
        }
        if c.inbuf.len() < size {
            break;
        }
        let answer = match c37118::parse_command(&c.inbuf[..size]) {
            Err(e) => Err(e.to_string()),
            Ok((id, _)) if id != frames.config.idcode => {
                Err(format!("command for IDCODE {id}: this stream is IDCODE {}", frames.config.idcode))
            }
            Ok((_, cmd)) => Ok(cmd),
        };
        c.inbuf.drain(..size);
        match answer {
            Err(why) => events.push(Event::Refused(c.peer, why)),
            Ok(cmd) => {
                let reply = match cmd {
                    Command::On => {
                        c.on = true;
                        None
                    }
                    Command::Off => {
                        c.on = false;
                        None
                    }
                    Command::SendCfg1 => Some(FrameType::Cfg1),
                    Command::SendCfg2 => Some(FrameType::Cfg2),
                    Command::SendHeader => Some(FrameType::Header),
                    Command::SendCfg3 => Some(FrameType::Cfg3),
                    Command::Extended => {
                        events.push(Event::Refused(c.peer, "extended frames are not served".into()));
                        continue;
                    }
                };
                if let Some(kind) = reply {
                    match kind {
                        FrameType::Header => c37118::header_frame(frames.config.idcode, now, &frames.header, out),
                        FrameType::Cfg3 => frames.config.config3_frame(now, &frames.cfg3, out),
                        _ => frames.config.config_frame(kind, now, out),
                    }
                    // Blocking for an answer is fine: it is small and rare.
                    let _ = c.stream.set_nonblocking(false);
                    let ok = c.stream.write_all(out).is_ok();
                    let _ = c.stream.set_nonblocking(true);
                    if !ok {
                        return false;
                    }
                }
                events.push(Event::Command(c.peer, cmd));
            }
        }
    }
    true
}
