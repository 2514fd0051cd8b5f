//! The teleop device link, version 1 (issue 10; `docs/device-link.md` is the same contract
//! for the people who write a device's side): how a device process — a haptic interface next
//! to its vendor SDK, a robot's driver — and a site exchange readings and actuator commands
//! over UDP, one fixed-size little-endian message per datagram, so that a C struct or
//! Python's `struct.pack` is the whole codec.
//!
//! Reading, device → site, [`READING_LEN`] = 176 bytes:
//!
//! | offset | type | field |
//! |---|---|---|
//! | 0 | 4 bytes | magic `TDR1` |
//! | 4 | u32 | seq, from 1 at device start, +1 per reading |
//! | 8 | u64 | device_time_ns (the device's own clock) |
//! | 16 | u8 | axes, 1–6 |
//! | 17 | u8 | flags: bit 0 `enable` (deadman/clutch pressed, or robot ready), bit 1 `fault` |
//! | 18 | u16 + u32 | reserved, 0 |
//! | 24 | f64 × 6 | position, m (unused axes 0) |
//! | 72 | f64 × 6 | velocity, m/s |
//! | 120 | f64 × 6 | measured force, N: f_h at the master, f_e at the slave; 0 if not sensed |
//! | 168 | u64 | seq of the newest command the device applied (0: none) |
//!
//! Command, site → device, [`COMMAND_LEN`] = 80 bytes:
//!
//! | offset | type | field |
//! |---|---|---|
//! | 0 | 4 bytes | magic `TDC1` |
//! | 4 | u32 | seq, +1 per command |
//! | 8 | u64 | site_time_ns |
//! | 16 | u8 | axes |
//! | 17 | u8 | mode: 0 = hold zero force, 1 = apply |
//! | 18 | u16 + u32 | reserved, 0 |
//! | 24 | f64 × 6 | actuator force, N |
//! | 72 | u64 | seq of the newest reading used |
//!
//! **Validation** is strict, because the version lives in the magic: a v1 receiver rejects a
//! datagram of another size, magic or version digit, an axis count outside 1–6, set reserved
//! bytes or undefined flag bits, an undefined mode, a non-finite value, a non-zero value on an
//! unused axis, and a sequence number of 0. A later version that needs any of these changes the
//! magic. Each rejection is a [`Reject`] value (`Copy`, with a static [`Reject::reason`] for
//! counters): decoding allocates nothing and builds no text, so a flood of garbage costs the
//! receiving loop only the check. The per-stream rules — one source address while the device
//! streams, the axis count the site expects, a sequence number above the last accepted — are
//! [`ReadingGate`]'s.

use std::net::SocketAddr;

/// Size of a reading datagram, bytes.
pub const READING_LEN: usize = 176;
/// Size of a command datagram, bytes.
pub const COMMAND_LEN: usize = 80;
/// Magic of a reading, version 1.
pub const READING_MAGIC: [u8; 4] = *b"TDR1";
/// Magic of a command, version 1.
pub const COMMAND_MAGIC: [u8; 4] = *b"TDC1";
/// Axes a message carries room for.
pub const LINK_AXES: usize = 6;
/// Reading flag: the operator's enable (deadman, clutch) is pressed, or the robot is ready.
pub const FLAG_ENABLE: u8 = 1 << 0;
/// Reading flag: the device reports a fault of its own.
pub const FLAG_FAULT: u8 = 1 << 1;
const KNOWN_FLAGS: u8 = FLAG_ENABLE | FLAG_FAULT;

/// Why a datagram was rejected.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Reject {
    /// Not [`READING_LEN`] (or [`COMMAND_LEN`]) bytes.
    WrongSize,
    /// The first three bytes are not `TDR` (`TDC`).
    BadMagic,
    /// The right kind of message, another version digit.
    WrongVersion,
    /// An axis count outside 1–6.
    BadAxes,
    /// Reserved bytes not zero.
    ReservedNonZero,
    /// A flag bit v1 does not define.
    UnknownFlags,
    /// A command mode other than 0 and 1.
    BadMode,
    /// NaN or an infinity in a value.
    NonFinite,
    /// A non-zero value on an axis beyond the message's count.
    UnusedAxisNonZero,
    /// Sequence number 0 (they start at 1).
    ZeroSeq,
    /// Not the axis count the site is configured for.
    AxesMismatch,
    /// A sequence number not above the last accepted one (replayed, duplicated, reordered).
    StaleSeq,
    /// From another address than the device's while it streams (not read further).
    OtherSource,
}

impl Reject {
    /// Every reason, in [`Reject::index`] order.
    pub const ALL: [Reject; 13] = [
        Reject::WrongSize,
        Reject::BadMagic,
        Reject::WrongVersion,
        Reject::BadAxes,
        Reject::ReservedNonZero,
        Reject::UnknownFlags,
        Reject::BadMode,
        Reject::NonFinite,
        Reject::UnusedAxisNonZero,
        Reject::ZeroSeq,
        Reject::AxesMismatch,
        Reject::StaleSeq,
        Reject::OtherSource,
    ];

    /// The reason's name in summaries and logs.
    pub fn reason(self) -> &'static str {
        match self {
            Reject::WrongSize => "wrong_size",
            Reject::BadMagic => "bad_magic",
            Reject::WrongVersion => "wrong_version",
            Reject::BadAxes => "bad_axes",
            Reject::ReservedNonZero => "reserved_non_zero",
            Reject::UnknownFlags => "unknown_flags",
            Reject::BadMode => "bad_mode",
            Reject::NonFinite => "non_finite",
            Reject::UnusedAxisNonZero => "unused_axis_non_zero",
            Reject::ZeroSeq => "zero_seq",
            Reject::AxesMismatch => "axes_mismatch",
            Reject::StaleSeq => "stale_seq",
            Reject::OtherSource => "other_source",
        }
    }

    /// Position in [`Reject::ALL`], for counter arrays.
    pub fn index(self) -> usize {
        self as usize
    }
}

impl std::fmt::Display for Reject {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.reason())
    }
}

/// A device's reading.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct DeviceReading {
    /// From 1 at device start, +1 per reading.
    pub seq: u32,
    /// The device's own clock, ns.
    pub device_time_ns: u64,
    /// Axes in use, 1–6.
    pub axes: u8,
    /// Enable (deadman/clutch pressed, or robot ready).
    pub enable: bool,
    /// The device reports a fault.
    pub fault: bool,
    /// Positions, m.
    pub position_m: [f64; LINK_AXES],
    /// Velocities, m/s.
    pub velocity_m_per_s: [f64; LINK_AXES],
    /// Measured forces, N (f_h at the master, f_e at the slave; 0 if not sensed).
    pub force_n: [f64; LINK_AXES],
    /// Sequence number of the newest command the device applied (0: none).
    pub applied_command_seq: u64,
}

/// What a command asks of the device.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum DeviceMode {
    /// Hold zero force.
    #[default]
    HoldZero,
    /// Apply the forces.
    Apply,
}

/// A site's command to its device.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct DeviceCommand {
    /// +1 per command.
    pub seq: u32,
    /// The site's clock, ns.
    pub site_time_ns: u64,
    /// Axes in use, 1–6.
    pub axes: u8,
    /// Hold zero force, or apply.
    pub mode: DeviceMode,
    /// Actuator forces, N.
    pub force_n: [f64; LINK_AXES],
    /// Sequence number of the newest reading the command was computed from.
    pub reading_seq: u64,
}

fn u32_at(b: &[u8], at: usize) -> u32 {
    let mut w = [0u8; 4];
    w.copy_from_slice(&b[at..at + 4]);
    u32::from_le_bytes(w)
}

fn u64_at(b: &[u8], at: usize) -> u64 {
    let mut w = [0u8; 8];
    w.copy_from_slice(&b[at..at + 8]);
    u64::from_le_bytes(w)
}

/// Six f64 at `at`, checked: finite, and zero beyond `axes`.
fn axes_at(b: &[u8], at: usize, axes: usize) -> Result<[f64; LINK_AXES], Reject> {
    let mut out = [0.0; LINK_AXES];
    for (i, v) in out.iter_mut().enumerate() {
        *v = f64::from_bits(u64_at(b, at + 8 * i));
        if !v.is_finite() {
            return Err(Reject::NonFinite);
        }
        if i >= axes && *v != 0.0 {
            return Err(Reject::UnusedAxisNonZero);
        }
    }
    Ok(out)
}

fn put_axes(out: &mut [u8], at: usize, v: &[f64; LINK_AXES]) {
    for (i, x) in v.iter().enumerate() {
        out[at + 8 * i..at + 8 * i + 8].copy_from_slice(&x.to_le_bytes());
    }
}

/// The header both messages share: size, magic, version, seq, axes, reserved.
fn header(b: &[u8], len: usize, magic: [u8; 4]) -> Result<(u32, u64, usize), Reject> {
    if b.len() != len {
        return Err(Reject::WrongSize);
    }
    if b[..3] != magic[..3] {
        return Err(Reject::BadMagic);
    }
    if b[3] != magic[3] {
        return Err(Reject::WrongVersion);
    }
    let axes = usize::from(b[16]);
    if !(1..=LINK_AXES).contains(&axes) {
        return Err(Reject::BadAxes);
    }
    if b[18..24].iter().any(|&x| x != 0) {
        return Err(Reject::ReservedNonZero);
    }
    let seq = u32_at(b, 4);
    if seq == 0 {
        return Err(Reject::ZeroSeq);
    }
    Ok((seq, u64_at(b, 8), axes))
}

fn put_header(out: &mut [u8], magic: [u8; 4], seq: u32, time_ns: u64, axes: u8, byte17: u8) {
    out[..4].copy_from_slice(&magic);
    out[4..8].copy_from_slice(&seq.to_le_bytes());
    out[8..16].copy_from_slice(&time_ns.to_le_bytes());
    out[16] = axes;
    out[17] = byte17;
    out[18..24].fill(0);
}

impl DeviceReading {
    /// Decodes and validates one datagram (the stream rules are [`ReadingGate`]'s).
    pub fn decode(b: &[u8]) -> Result<Self, Reject> {
        let (seq, device_time_ns, axes) = header(b, READING_LEN, READING_MAGIC)?;
        let flags = b[17];
        if flags & !KNOWN_FLAGS != 0 {
            return Err(Reject::UnknownFlags);
        }
        Ok(Self {
            seq,
            device_time_ns,
            axes: axes as u8,
            enable: flags & FLAG_ENABLE != 0,
            fault: flags & FLAG_FAULT != 0,
            position_m: axes_at(b, 24, axes)?,
            velocity_m_per_s: axes_at(b, 72, axes)?,
            force_n: axes_at(b, 120, axes)?,
            applied_command_seq: u64_at(b, 168),
        })
    }

    /// The datagram of this reading (as given: encoding does not validate).
    pub fn encode(&self) -> [u8; READING_LEN] {
        let mut out = [0u8; READING_LEN];
        let flags = (u8::from(self.enable) * FLAG_ENABLE) | (u8::from(self.fault) * FLAG_FAULT);
        put_header(
            &mut out,
            READING_MAGIC,
            self.seq,
            self.device_time_ns,
            self.axes,
            flags,
        );
        put_axes(&mut out, 24, &self.position_m);
        put_axes(&mut out, 72, &self.velocity_m_per_s);
        put_axes(&mut out, 120, &self.force_n);
        out[168..176].copy_from_slice(&self.applied_command_seq.to_le_bytes());
        out
    }
}

impl DeviceCommand {
    /// Decodes and validates one datagram.
    pub fn decode(b: &[u8]) -> Result<Self, Reject> {
        let (seq, site_time_ns, axes) = header(b, COMMAND_LEN, COMMAND_MAGIC)?;
        let mode = match b[17] {
            0 => DeviceMode::HoldZero,
            1 => DeviceMode::Apply,
            _ => return Err(Reject::BadMode),
        };
        Ok(Self {
            seq,
            site_time_ns,
            axes: axes as u8,
            mode,
            force_n: axes_at(b, 24, axes)?,
            reading_seq: u64_at(b, 72),
        })
    }

    /// The datagram of this command (as given: encoding does not validate).
    pub fn encode(&self) -> [u8; COMMAND_LEN] {
        let mut out = [0u8; COMMAND_LEN];
        let mode = match self.mode {
            DeviceMode::HoldZero => 0,
            DeviceMode::Apply => 1,
        };
        put_header(
            &mut out,
            COMMAND_MAGIC,
            self.seq,
            self.site_time_ns,
            self.axes,
            mode,
        );
        put_axes(&mut out, 24, &self.force_n);
        out[72..80].copy_from_slice(&self.reading_seq.to_le_bytes());
        out
    }
}

/// The site's rules for one device's stream of readings: valid datagrams of the configured
/// axis count, with sequence numbers rising, from one source address. While the stream is live
/// (a reading accepted within the restart quiet time) datagrams from any other address are
/// rejected unread, so a second sender cannot take the device over with higher sequence
/// numbers; after that much silence another address may (a device restarted on another
/// port). A device that restarts (its numbering starts again at 1) is accepted as a new epoch
/// once its old stream has been silent for the quiet time — no sooner, so a replayed early
/// datagram cannot reset the stream while the real device is streaming. Rejections are counted
/// per reason.
#[derive(Clone, Debug)]
pub struct ReadingGate {
    axes: u8,
    restart_quiet_ns: u64,
    /// The last accepted reading's seq, receipt time and source.
    last: Option<(u32, u64, SocketAddr)>,
    rejected: [u64; Reject::ALL.len()],
    accepted: u64,
    epochs: u64,
}

impl ReadingGate {
    /// A gate for `axes` axes; a restarted device (seq 1 again) is accepted after its old
    /// stream has been silent `restart_quiet_ns` (the site's device timeout).
    pub fn new(axes: u8, restart_quiet_ns: u64) -> Self {
        Self {
            axes,
            restart_quiet_ns,
            last: None,
            rejected: [0; Reject::ALL.len()],
            accepted: 0,
            epochs: 0,
        }
    }

    /// Decodes `datagram`, received from `from` at `now_ns`, against the stream's rules.
    pub fn admit(
        &mut self,
        datagram: &[u8],
        from: SocketAddr,
        now_ns: u64,
    ) -> Result<DeviceReading, Reject> {
        let r = self.check(datagram, from, now_ns);
        match &r {
            Ok(reading) => {
                self.accepted += 1;
                self.last = Some((reading.seq, now_ns, from));
            }
            Err(why) => self.rejected[why.index()] += 1,
        }
        r
    }

    fn check(
        &mut self,
        datagram: &[u8],
        from: SocketAddr,
        now_ns: u64,
    ) -> Result<DeviceReading, Reject> {
        let quiet = |at: u64| now_ns >= at.saturating_add(self.restart_quiet_ns);
        if let Some((_, at, source)) = self.last {
            if source != from && !quiet(at) {
                return Err(Reject::OtherSource);
            }
        }
        let reading = DeviceReading::decode(datagram)?;
        if reading.axes != self.axes {
            return Err(Reject::AxesMismatch);
        }
        match self.last {
            None => self.epochs = 1,
            Some((seq, _, _)) if reading.seq > seq => {}
            Some((_, at, _)) if reading.seq == 1 && quiet(at) => self.epochs += 1,
            Some(_) => return Err(Reject::StaleSeq),
        }
        Ok(reading)
    }

    /// Readings accepted.
    pub fn accepted(&self) -> u64 {
        self.accepted
    }

    /// Streams seen: 1 after the first reading, +1 per accepted restart.
    pub fn epochs(&self) -> u64 {
        self.epochs
    }

    /// Rejections of one reason.
    pub fn rejected(&self, why: Reject) -> u64 {
        self.rejected[why.index()]
    }

    /// Rejections of every reason.
    pub fn rejected_total(&self) -> u64 {
        self.rejected.iter().sum()
    }
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]
    use super::*;

    fn reading(seq: u32) -> DeviceReading {
        DeviceReading {
            seq,
            device_time_ns: 123_456_789,
            axes: 2,
            enable: true,
            fault: false,
            position_m: [0.01, -0.02, 0.0, 0.0, 0.0, 0.0],
            velocity_m_per_s: [0.1, 0.2, 0.0, 0.0, 0.0, 0.0],
            force_n: [1.5, -2.5, 0.0, 0.0, 0.0, 0.0],
            applied_command_seq: 41,
        }
    }

    #[test]
    fn the_layout_is_the_documented_one() {
        let b = reading(7).encode();
        assert_eq!(&b[..4], b"TDR1");
        assert_eq!(u32_at(&b, 4), 7);
        assert_eq!(u64_at(&b, 8), 123_456_789);
        assert_eq!((b[16], b[17]), (2, FLAG_ENABLE));
        assert_eq!(f64::from_bits(u64_at(&b, 24 + 8)), -0.02);
        assert_eq!(f64::from_bits(u64_at(&b, 72)), 0.1);
        assert_eq!(f64::from_bits(u64_at(&b, 120 + 8)), -2.5);
        assert_eq!(u64_at(&b, 168), 41);
        let c = DeviceCommand {
            seq: 9,
            site_time_ns: 5,
            axes: 1,
            mode: DeviceMode::Apply,
            force_n: [0.75, 0.0, 0.0, 0.0, 0.0, 0.0],
            reading_seq: 8,
        }
        .encode();
        assert_eq!(&c[..4], b"TDC1");
        assert_eq!((u32_at(&c, 4), u64_at(&c, 8), c[16], c[17]), (9, 5, 1, 1));
        assert_eq!(f64::from_bits(u64_at(&c, 24)), 0.75);
        assert_eq!(u64_at(&c, 72), 8);
    }

    #[test]
    fn round_trips() {
        let r = reading(3);
        assert_eq!(DeviceReading::decode(&r.encode()).unwrap(), r);
        let c = DeviceCommand {
            seq: 1,
            site_time_ns: u64::MAX,
            axes: 6,
            mode: DeviceMode::HoldZero,
            force_n: [1.0, 2.0, 3.0, 4.0, 5.0, -6.0],
            reading_seq: u64::MAX,
        };
        assert_eq!(DeviceCommand::decode(&c.encode()).unwrap(), c);
    }

    fn rejects(mutate: impl Fn(&mut [u8; READING_LEN]), why: Reject) {
        let mut b = reading(3).encode();
        mutate(&mut b);
        assert_eq!(DeviceReading::decode(&b), Err(why));
    }

    #[test]
    fn every_malformed_reading_is_rejected_by_its_reason() {
        let b = reading(3).encode();
        assert_eq!(DeviceReading::decode(&b[..175]), Err(Reject::WrongSize));
        assert_eq!(DeviceReading::decode(&[0; 177]), Err(Reject::WrongSize));
        rejects(|b| b[0] = b'X', Reject::BadMagic);
        rejects(|b| b[3] = b'2', Reject::WrongVersion);
        rejects(|b| b[16] = 0, Reject::BadAxes);
        rejects(|b| b[16] = 7, Reject::BadAxes);
        rejects(|b| b[17] = 0x80, Reject::UnknownFlags);
        rejects(|b| b[19] = 1, Reject::ReservedNonZero);
        rejects(|b| b[23] = 1, Reject::ReservedNonZero);
        rejects(|b| b[4..8].fill(0), Reject::ZeroSeq);
        let nan = f64::NAN.to_le_bytes();
        rejects(|b| b[24..32].copy_from_slice(&nan), Reject::NonFinite);
        let inf = f64::NEG_INFINITY.to_le_bytes();
        rejects(|b| b[160..168].copy_from_slice(&inf), Reject::NonFinite);
        let one = 1.0f64.to_le_bytes();
        rejects(
            |b| b[24 + 16..32 + 16].copy_from_slice(&one),
            Reject::UnusedAxisNonZero,
        );
        let c = DeviceCommand {
            seq: 1,
            axes: 1,
            ..Default::default()
        };
        let mut cb = c.encode();
        cb[17] = 2;
        assert_eq!(DeviceCommand::decode(&cb), Err(Reject::BadMode));
        assert_eq!(DeviceCommand::decode(&b), Err(Reject::WrongSize));
    }

    #[test]
    fn the_gate_wants_rising_seqs_of_its_axes_and_a_quiet_restart() {
        let mut g = ReadingGate::new(2, 20_000_000);
        let dev: SocketAddr = "127.0.0.1:9000".parse().unwrap();
        assert!(g.admit(&reading(5).encode(), dev, 0).is_ok());
        assert_eq!(g.admit(&reading(5).encode(), dev, 1), Err(Reject::StaleSeq));
        assert_eq!(g.admit(&reading(4).encode(), dev, 2), Err(Reject::StaleSeq));
        assert!(g.admit(&reading(9).encode(), dev, 3).is_ok());
        let mut one_axis = reading(10);
        one_axis.axes = 1;
        one_axis.position_m[1] = 0.0;
        one_axis.velocity_m_per_s[1] = 0.0;
        one_axis.force_n[1] = 0.0;
        assert_eq!(
            g.admit(&one_axis.encode(), dev, 4),
            Err(Reject::AxesMismatch)
        );
        // seq 1 while the stream is live: a replay, not a restart.
        assert_eq!(
            g.admit(&reading(1).encode(), dev, 5_000_000),
            Err(Reject::StaleSeq)
        );
        // After the quiet time: a new epoch.
        assert!(g.admit(&reading(1).encode(), dev, 3 + 20_000_000).is_ok());
        assert!(g.admit(&reading(2).encode(), dev, 3 + 20_000_001).is_ok());
        assert_eq!((g.accepted(), g.epochs()), (4, 2));
        assert_eq!(g.rejected(Reject::StaleSeq), 3);
        assert_eq!(g.rejected(Reject::AxesMismatch), 1);
        assert_eq!(g.rejected_total(), 4);
        assert_eq!(g.admit(&[1, 2, 3], dev, 0), Err(Reject::WrongSize));
        assert_eq!(g.rejected(Reject::WrongSize), 1);
    }

    #[test]
    fn a_second_source_is_refused_while_the_device_streams_and_may_take_over_after() {
        let mut g = ReadingGate::new(2, 20_000_000);
        let (dev, other): (SocketAddr, SocketAddr) = (
            "127.0.0.1:9000".parse().unwrap(),
            "127.0.0.1:9001".parse().unwrap(),
        );
        assert!(g.admit(&reading(1).encode(), dev, 0).is_ok());
        // Refused unread, whatever it holds: a higher seq, or garbage.
        assert_eq!(
            g.admit(&reading(99).encode(), other, 1),
            Err(Reject::OtherSource)
        );
        assert_eq!(g.admit(&[0; 3], other, 2), Err(Reject::OtherSource));
        assert!(g.admit(&reading(2).encode(), dev, 3).is_ok());
        // After the device's silence, another address may take over.
        assert!(g
            .admit(&reading(99).encode(), other, 3 + 20_000_000)
            .is_ok());
        assert_eq!(
            g.admit(&reading(100).encode(), dev, 3 + 20_000_001),
            Err(Reject::OtherSource)
        );
        assert_eq!(g.rejected(Reject::OtherSource), 3);
    }

    #[test]
    fn reasons_are_distinct_and_indexed_in_order() {
        for (i, r) in Reject::ALL.iter().enumerate() {
            assert_eq!(r.index(), i);
        }
        let names: std::collections::BTreeSet<_> = Reject::ALL.iter().map(|r| r.reason()).collect();
        assert_eq!(names.len(), Reject::ALL.len());
    }
}
