//! IEEE C37.118.2-2011 frames. Every frame starts with SYNC (0xAA, then
//! the frame type in bits 6-4 and the version, 2 for 2011, in bits 3-0),
//! FRAMESIZE, IDCODE, SOC (seconds since 1970, UTC), FRACSEC (time quality
//! in the top byte, the fraction of the second in TIME_BASE units below),
//! and ends with CHK, the CRC-CCITT of everything before it (polynomial
//! 0x1021, initial 0xFFFF, no reflection). All fields big-endian.

/// SYNC's second byte: frame type (bits 6-4) and version 2 (2011).
pub const VERSION: u8 = 2;

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum FrameType {
    Data = 0,
    Header = 1,
    Cfg1 = 2,
    Cfg2 = 3,
    Command = 4,
    Cfg3 = 5,
}

/// Why bytes are not a frame this codec takes.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum C37Error {
    #[error("frame of {0} bytes is shorter than the 16 of a header and CHK")]
    Short(usize),
    #[error("SYNC 0x{0:04x} is not 0xAA followed by a frame type and version")]
    Sync(u16),
    #[error("FRAMESIZE {said} does not match the {got} bytes received")]
    Size { said: usize, got: usize },
    #[error("CHK 0x{got:04x} does not match the frame's CRC 0x{want:04x}")]
    Crc { got: u16, want: u16 },
    #[error("frame type {0} where a command frame was expected")]
    NotCommand(u8),
    #[error("command frame of {0} bytes (a command frame is 18, or more with extended data)")]
    CommandSize(usize),
    #[error("unknown command {0} (1 off, 2 on, 3 header, 4 CFG-1, 5 CFG-2, 6 CFG-3, 8 extended)")]
    UnknownCommand(u16),
    #[error("{0}")]
    Config(String),
}

/// CRC-CCITT as C37.118.2 defines CHK (CRC-16/CCITT-FALSE).
pub fn crc_ccitt(bytes: &[u8]) -> u16 {
    let mut crc: u16 = 0xFFFF;
    for &b in bytes {
        crc ^= (b as u16) << 8;
        for _ in 0..8 {
            crc = if crc & 0x8000 != 0 { (crc << 1) ^ 0x1021 } else { crc << 1 };
        }
    }
    crc
}

/// A frame's time: SOC, the fraction of the second in TIME_BASE units,
/// and the time-quality byte (FRACSEC's top 8 bits: bit 7 reserved, bit 6
/// leap second direction, bit 5 leap second occurred, bit 4 pending, bits
/// 3-0 the time quality code, 0 locked to UTC, 15 a fault).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Stamp {
    pub soc: u32,
    pub fraction: u32,
    pub quality: u8,
}

impl Stamp {
    /// `t_s` seconds after `epoch_soc`, at `time_base` units per second
    /// (the fraction rounded to the nearest unit).
    pub fn at(epoch_soc: u32, t_s: f64, time_base: u32, quality: u8) -> Stamp {
        let units = (t_s * time_base as f64).round() as u64;
        let tb = time_base as u64;
        Stamp { soc: epoch_soc + (units / tb) as u32, fraction: (units % tb) as u32, quality }
    }

    pub fn fracsec(&self) -> u32 {
        ((self.quality as u32) << 24) | (self.fraction & 0x00FF_FFFF)
    }
}

/// A PMU's data format (FORMAT bits 0-3).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct Format {
    /// Phasors as magnitude and angle (else rectangular).
    pub polar: bool,
    /// Phasors as float32 (else int16 scaled by PHUNIT).
    pub phasor_float: bool,
    pub analog_float: bool,
    /// FREQ and DFREQ as float32 (else int16: mHz off nominal, and ROCOF x 100).
    pub freq_float: bool,
}

impl Format {
    pub fn bits(&self) -> u16 {
        (self.polar as u16)
            | (self.phasor_float as u16) << 1
            | (self.analog_float as u16) << 2
            | (self.freq_float as u16) << 3
    }
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum PhasorKind {
    Voltage,
    Current,
}

/// One PMU of a stream (a concentrator sends several in one frame).
#[derive(Debug, Clone, PartialEq)]
pub struct Pmu {
    /// STN, at most 16 bytes of ASCII.
    pub station: String,
    pub idcode: u16,
    pub format: Format,
    /// Phasor channels: name, kind, and for int16 phasors the scale
    /// (PHUNIT's 24-bit factor, in 10^-5 V or A per bit).
    pub phasors: Vec<(String, PhasorKind, u32)>,
    /// Analog channels: name, and for int16 analogs the scale (ANUNIT's
    /// signed 24-bit factor; type 0, single point-on-wave, per the standard's
    /// user-defined use here: a generator's speed).
    pub analogs: Vec<(String, i32)>,
    /// Digital words: the 16 bit names, the normal-state and valid masks.
    pub digitals: Vec<([String; 16], u16, u16)>,
    /// Nominal frequency, 50 or 60 Hz.
    pub fnom_hz: u32,
    pub cfgcnt: u16,
}

/// What a float32 FREQ holds. The standard's text gives the actual
/// frequency in Hz; some implementations (pyPMU among them, which refuses
/// a float FREQ outside +-32.767) read it as the deviation from nominal,
/// in Hz, like the int16 field. Both readings are offered.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum FloatFreq {
    #[default]
    Actual,
    Deviation,
}

/// A stream's configuration (CFG-1 and CFG-2 carry it).
#[derive(Debug, Clone, PartialEq)]
pub struct Config {
    /// The reading of a float32 FREQ (the frames do not say which).
    pub float_freq: FloatFreq,
    /// The stream's IDCODE (the data frames' and the commands').
    pub idcode: u16,
    /// TIME_BASE: units of FRACSEC per second (at most 2^24 - 1).
    pub time_base: u32,
    pub pmus: Vec<Pmu>,
    /// DATA_RATE: frames per second (> 0), or seconds per frame (< 0).
    pub data_rate: i16,
}

/// What CFG-3 says of the measurement beyond CFG-2 (every PMU of the
/// stream measures alike).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Cfg3Info {
    /// SVC_CLASS: b'P' (protection, short window) or b'M' (measurement).
    pub service_class: u8,
    /// WINDOW: the estimation window, microseconds.
    pub window_us: i32,
    /// GRP_DLY: the measurement's group delay, microseconds.
    pub group_delay_us: i32,
}

/// One PMU's values in a data frame.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct PmuValues {
    /// STAT (bit 15 data error, 14 PMU error, 13 sync lost, ... ; 0: good).
    pub stat: u16,
    /// Phasors as (magnitude, angle rad) in V or A (converted to the
    /// format's rectangular or polar form on the wire).
    pub phasors: Vec<(f64, f64)>,
    pub freq_hz: f64,
    pub rocof_hz_per_s: f64,
    pub analogs: Vec<f64>,
    pub digitals: Vec<u16>,
}

fn put16(out: &mut Vec<u8>, v: u16) {
    out.extend_from_slice(&v.to_be_bytes());
}

fn put32(out: &mut Vec<u8>, v: u32) {
    out.extend_from_slice(&v.to_be_bytes());
}

fn putf(out: &mut Vec<u8>, v: f64) {
    out.extend_from_slice(&(v as f32).to_be_bytes());
}

/// An int16 field, rounded and clamped to its range.
fn i16_of(v: f64) -> i16 {
    v.round().clamp(i16::MIN as f64, i16::MAX as f64) as i16
}

fn name16(out: &mut Vec<u8>, name: &str) {
    let mut b = [b' '; 16];
    for (i, c) in name.bytes().take(16).enumerate() {
        b[i] = c;
    }
    out.extend_from_slice(&b);
}

/// Start a frame of `kind` in `out` (cleared): SYNC, a FRAMESIZE to fill
/// in, IDCODE, SOC, FRACSEC.
fn begin(out: &mut Vec<u8>, kind: FrameType, idcode: u16, stamp: Stamp) {
    out.clear();
    out.push(0xAA);
    out.push(((kind as u8) << 4) | VERSION);
    put16(out, 0);
    put16(out, idcode);
    put32(out, stamp.soc);
    put32(out, stamp.fracsec());
}

/// Fill in FRAMESIZE and append CHK.
fn finish(out: &mut Vec<u8>) {
    let size = (out.len() + 2) as u16;
    out[2..4].copy_from_slice(&size.to_be_bytes());
    let crc = crc_ccitt(out);
    put16(out, crc);
}

impl Config {
    /// Check what the frames can carry: names of at most 16 bytes of
    /// ASCII, a TIME_BASE below 2^24, a nominal frequency of 50 or 60 Hz,
    /// scales within 24 bits, a frame within 65535 bytes.
    pub fn check(&self) -> Result<(), C37Error> {
        let bad = |s: String| Err(C37Error::Config(s));
        if self.time_base == 0 || self.time_base >= 1 << 24 {
            return bad(format!("TIME_BASE {} must be 1 to 2^24 - 1", self.time_base));
        }
        if self.pmus.is_empty() {
            return bad("a stream needs at least one PMU".into());
        }
        let ascii = |n: &str| n.len() <= 16 && n.is_ascii();
        for p in &self.pmus {
            if !ascii(&p.station) {
                return bad(format!("station name '{}' must be at most 16 ASCII bytes", p.station));
            }
            if p.fnom_hz != 50 && p.fnom_hz != 60 {
                return bad(format!("{}: nominal frequency {} Hz must be 50 or 60", p.station, p.fnom_hz));
            }
            for (n, _, s) in &p.phasors {
                if !ascii(n) || *s >= 1 << 24 {
                    return bad(format!(
                        "{}: phasor '{n}' needs a name of at most 16 ASCII bytes and a scale below 2^24",
                        p.station
                    ));
                }
            }
            for (n, s) in &p.analogs {
                if !ascii(n) || !(-(1 << 23)..(1 << 23)).contains(s) {
                    return bad(format!(
                        "{}: analog '{n}' needs a name of at most 16 ASCII bytes and a 24-bit scale",
                        p.station
                    ));
                }
            }
            for (names, _, _) in &p.digitals {
                if let Some(n) = names.iter().find(|n| !ascii(n)) {
                    return bad(format!("{}: digital bit '{n}' needs a name of at most 16 ASCII bytes", p.station));
                }
            }
        }
        if self.data_frame_size() > 65_535 || self.config_frame_size().max(self.config3_frame_size()) > 65_535 {
            return bad("the stream's frames would exceed 65535 bytes".into());
        }
        Ok(())
    }

    /// Bytes of one data frame.
    pub fn data_frame_size(&self) -> usize {
        let per = |p: &Pmu| {
            let f = p.format;
            2 + p.phasors.len() * if f.phasor_float { 8 } else { 4 }
                + 2 * if f.freq_float { 4 } else { 2 }
                + p.analogs.len() * if f.analog_float { 4 } else { 2 }
                + 2 * p.digitals.len()
        };
        16 + self.pmus.iter().map(per).sum::<usize>()
    }

    fn config_frame_size(&self) -> usize {
        let per = |p: &Pmu| {
            let names = p.phasors.len() + p.analogs.len() + 16 * p.digitals.len();
            16 + 2 + 2 + 6 + 16 * names + 4 * (p.phasors.len() + p.analogs.len() + p.digitals.len()) + 4
        };
        14 + 4 + 2 + self.pmus.iter().map(per).sum::<usize>() + 2 + 2
    }

    /// Bytes of a CFG-3 frame (names of at most 16 bytes each, as checked).
    fn config3_frame_size(&self) -> usize {
        let per = |p: &Pmu| {
            let names: usize = p.phasors.iter().map(|n| 1 + n.0.len()).sum::<usize>()
                + p.analogs.iter().map(|n| 1 + n.0.len()).sum::<usize>()
                + p.digitals.iter().flat_map(|d| d.0.iter()).map(|n| 1 + n.trim().len()).sum::<usize>();
            1 + p.station.len()
                + 2
                + 16
                + 8
                + names
                + 12 * p.phasors.len()
                + 8 * p.analogs.len()
                + 4 * p.digitals.len()
                + 12
                + 1
                + 8
                + 4
        };
        14 + 2 + 4 + 2 + self.pmus.iter().map(per).sum::<usize>() + 2 + 2
    }

    /// A CFG-1 or CFG-2 frame (they share the layout) into `out`.
    pub fn config_frame(&self, kind: FrameType, stamp: Stamp, out: &mut Vec<u8>) {
        begin(out, kind, self.idcode, stamp);
        put32(out, self.time_base);
        put16(out, self.pmus.len() as u16);
        for p in &self.pmus {
            name16(out, &p.station);
            put16(out, p.idcode);
            put16(out, p.format.bits());
            put16(out, p.phasors.len() as u16);
            put16(out, p.analogs.len() as u16);
            put16(out, p.digitals.len() as u16);
            for (n, _, _) in &p.phasors {
                name16(out, n);
            }
            for (n, _) in &p.analogs {
                name16(out, n);
            }
            for (names, _, _) in &p.digitals {
                for n in names {
                    name16(out, n);
                }
            }
            for (_, kind, scale) in &p.phasors {
                let k = match kind {
                    PhasorKind::Voltage => 0u32,
                    PhasorKind::Current => 1,
                };
                put32(out, (k << 24) | (scale & 0x00FF_FFFF));
            }
            for (_, scale) in &p.analogs {
                // Type 0 in the top byte, the signed 24-bit scale below.
                put32(out, (*scale as u32) & 0x00FF_FFFF);
            }
            for (_, normal, valid) in &p.digitals {
                put16(out, *normal);
                put16(out, *valid);
            }
            // FNOM: bit 0 set for 50 Hz.
            put16(out, (p.fnom_hz == 50) as u16);
            put16(out, p.cfgcnt);
        }
        put16(out, self.data_rate as u16);
        finish(out);
    }

    /// A CFG-3 frame (C37.118.2-2011's extended configuration) into
    /// `out`, in one piece (CONT_IDX 0): names as a length byte and the
    /// name, a global PMU id (16 bytes: zeros, then the PMU's IDCODE),
    /// PHSCALE per phasor (modification flags 0, the phasor type:
    /// positive sequence, voltage or current; the scale in V or A per bit
    /// and an angle offset of 0), ANSCALE per analog (scale 1, offset 0),
    /// DIGUNIT, the location as unspecified (+infinity), the service
    /// class, WINDOW and GRP_DLY (us), FNOM and CFGCNT.
    pub fn config3_frame(&self, stamp: Stamp, info: &Cfg3Info, out: &mut Vec<u8>) {
        begin(out, FrameType::Cfg3, self.idcode, stamp);
        put16(out, 0);
        put32(out, self.time_base);
        put16(out, self.pmus.len() as u16);
        let name = |out: &mut Vec<u8>, n: &str| {
            let b = &n.as_bytes()[..n.len().min(255)];
            out.push(b.len() as u8);
            out.extend_from_slice(b);
        };
        for p in &self.pmus {
            name(out, &p.station);
            put16(out, p.idcode);
            let mut g = [0u8; 16];
            g[14..].copy_from_slice(&p.idcode.to_be_bytes());
            out.extend_from_slice(&g);
            put16(out, p.format.bits());
            put16(out, p.phasors.len() as u16);
            put16(out, p.analogs.len() as u16);
            put16(out, p.digitals.len() as u16);
            for (n, _, _) in &p.phasors {
                name(out, n);
            }
            for (n, _) in &p.analogs {
                name(out, n);
            }
            for (names, _, _) in &p.digitals {
                for n in names {
                    name(out, n.trim());
                }
            }
            for (_, kind, scale) in &p.phasors {
                put16(out, 0);
                // Bit 3: current; bits 2-0: 1, positive sequence.
                out.push(match kind {
                    PhasorKind::Voltage => 0x01,
                    PhasorKind::Current => 0x09,
                });
                out.push(0);
                putf(out, *scale as f64 * 1e-5);
                putf(out, 0.0);
            }
            for _ in &p.analogs {
                putf(out, 1.0);
                putf(out, 0.0);
            }
            for (_, normal, valid) in &p.digitals {
                put16(out, *normal);
                put16(out, *valid);
            }
            for _ in 0..3 {
                putf(out, f64::INFINITY);
            }
            out.push(info.service_class);
            put32(out, info.window_us as u32);
            put32(out, info.group_delay_us as u32);
            put16(out, (p.fnom_hz == 50) as u16);
            put16(out, p.cfgcnt);
        }
        put16(out, self.data_rate as u16);
        finish(out);
    }

    /// A data frame with `values` (one per PMU, in order) into `out`,
    /// reusing its capacity. Values beyond a 16-bit field's range are
    /// clamped to it.
    pub fn data_frame(&self, stamp: Stamp, values: &[PmuValues], out: &mut Vec<u8>) {
        begin(out, FrameType::Data, self.idcode, stamp);
        for (p, v) in self.pmus.iter().zip(values) {
            let f = p.format;
            put16(out, v.stat);
            for (i, &(mag, ang)) in v.phasors.iter().enumerate().take(p.phasors.len()) {
                let (a, b) = if f.polar { (mag, ang) } else { (mag * ang.cos(), mag * ang.sin()) };
                if f.phasor_float {
                    putf(out, a);
                    putf(out, b);
                } else {
                    // int16: units of scale x 10^-5; polar angles in 10^-4 rad.
                    let unit = p.phasors[i].2 as f64 * 1e-5;
                    if f.polar {
                        put16(out, (mag / unit).round().clamp(0.0, u16::MAX as f64) as u16);
                        put16(out, i16_of(ang * 1e4) as u16);
                    } else {
                        put16(out, i16_of(a / unit) as u16);
                        put16(out, i16_of(b / unit) as u16);
                    }
                }
            }
            if f.freq_float {
                putf(
                    out,
                    match self.float_freq {
                        FloatFreq::Actual => v.freq_hz,
                        FloatFreq::Deviation => v.freq_hz - p.fnom_hz as f64,
                    },
                );
                putf(out, v.rocof_hz_per_s);
            } else {
                put16(out, i16_of((v.freq_hz - p.fnom_hz as f64) * 1e3) as u16);
                put16(out, i16_of(v.rocof_hz_per_s * 100.0) as u16);
            }
            for (i, &a) in v.analogs.iter().enumerate().take(p.analogs.len()) {
                if f.analog_float {
                    putf(out, a);
                } else {
                    put16(out, i16_of(a / p.analogs[i].1 as f64) as u16);
                }
            }
            for &d in v.digitals.iter().take(p.digitals.len()) {
                put16(out, d);
            }
        }
        finish(out);
    }
}

/// A header frame: human-readable text about the stream.
pub fn header_frame(idcode: u16, stamp: Stamp, text: &str, out: &mut Vec<u8>) {
    begin(out, FrameType::Header, idcode, stamp);
    out.extend_from_slice(text.as_bytes());
    finish(out);
}

/// What a command frame asks.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Command {
    Off,
    On,
    SendHeader,
    SendCfg1,
    SendCfg2,
    SendCfg3,
    Extended,
}

/// A command frame checked (sync, size, CRC) and read: the IDCODE it is
/// for and the command.
pub fn parse_command(bytes: &[u8]) -> Result<(u16, Command), C37Error> {
    let (kind, idcode) = check_frame(bytes)?;
    if kind != FrameType::Command as u8 {
        return Err(C37Error::NotCommand(kind));
    }
    if bytes.len() < 18 {
        return Err(C37Error::CommandSize(bytes.len()));
    }
    let cmd = u16::from_be_bytes([bytes[14], bytes[15]]);
    let c = match cmd {
        1 => Command::Off,
        2 => Command::On,
        3 => Command::SendHeader,
        4 => Command::SendCfg1,
        5 => Command::SendCfg2,
        6 => Command::SendCfg3,
        8 => Command::Extended,
        other => return Err(C37Error::UnknownCommand(other)),
    };
    Ok((idcode, c))
}

/// A command frame (as a PDC sends one).
pub fn command_frame(idcode: u16, stamp: Stamp, command: u16, out: &mut Vec<u8>) {
    begin(out, FrameType::Command, idcode, stamp);
    put16(out, command);
    finish(out);
}

/// Check a frame's SYNC, FRAMESIZE and CHK: its type and IDCODE.
pub fn check_frame(bytes: &[u8]) -> Result<(u8, u16), C37Error> {
    if bytes.len() < 16 {
        return Err(C37Error::Short(bytes.len()));
    }
    let sync = u16::from_be_bytes([bytes[0], bytes[1]]);
    let kind = (bytes[1] >> 4) & 0x7;
    if bytes[0] != 0xAA || bytes[1] & 0x80 != 0 || kind > 5 || bytes[1] & 0x0F == 0 {
        return Err(C37Error::Sync(sync));
    }
    let said = u16::from_be_bytes([bytes[2], bytes[3]]) as usize;
    if said != bytes.len() {
        return Err(C37Error::Size { said, got: bytes.len() });
    }
    let n = bytes.len();
    let got = u16::from_be_bytes([bytes[n - 2], bytes[n - 1]]);
    let want = crc_ccitt(&bytes[..n - 2]);
    if got != want {
        return Err(C37Error::Crc { got, want });
    }
    Ok((kind, u16::from_be_bytes([bytes[4], bytes[5]])))
}
