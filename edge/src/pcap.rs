//! Frames as a capture file (pcap, link type 101: raw IPv4) of UDP
//! datagrams to C37.118's port 4713, for Wireshark and tshark to read: the
//! way to put the stream in front of their dissector (and a record of it).

/// C37.118's UDP port, where Wireshark's dissector looks.
pub const C37118_UDP_PORT: u16 = 4713;

/// `frames`, one datagram each, from 127.0.0.1:40000 to
/// 127.0.0.1:4713, one second apart from `t0_s`.
pub fn udp_capture(frames: &[Vec<u8>], t0_s: u32) -> Vec<u8> {
    let mut f = Vec::new();
    f.extend_from_slice(&0xa1b2_c3d4u32.to_le_bytes());
    f.extend_from_slice(&2u16.to_le_bytes());
    f.extend_from_slice(&4u16.to_le_bytes());
    f.extend_from_slice(&0i32.to_le_bytes());
    f.extend_from_slice(&0u32.to_le_bytes());
    f.extend_from_slice(&65_535u32.to_le_bytes());
    f.extend_from_slice(&101u32.to_le_bytes());
    for (i, frame) in frames.iter().enumerate() {
        let udp_len = 8 + frame.len();
        let mut ip = vec![0x45, 0, 0, 0, 0, 0, 0x40, 0, 64, 17, 0, 0, 127, 0, 0, 1, 127, 0, 0, 1];
        ip[2..4].copy_from_slice(&((20 + udp_len) as u16).to_be_bytes());
        // The header checksum: the ones' complement of the ones' complement sum.
        let sum: u32 = ip.chunks(2).map(|w| u16::from_be_bytes([w[0], w[1]]) as u32).sum();
        let folded = (sum & 0xFFFF) + (sum >> 16);
        ip[10..12].copy_from_slice(&(!(folded as u16)).to_be_bytes());
        ip.extend_from_slice(&40_000u16.to_be_bytes());
        ip.extend_from_slice(&C37118_UDP_PORT.to_be_bytes());
        ip.extend_from_slice(&(udp_len as u16).to_be_bytes());
        ip.extend_from_slice(&0u16.to_be_bytes()); // no UDP checksum
        ip.extend_from_slice(frame);
        f.extend_from_slice(&(t0_s + i as u32).to_le_bytes());
        f.extend_from_slice(&0u32.to_le_bytes());
        f.extend_from_slice(&(ip.len() as u32).to_le_bytes());
        f.extend_from_slice(&(ip.len() as u32).to_le_bytes());
        f.extend_from_slice(&ip);
    }
    f
}
