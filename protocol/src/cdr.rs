//! CDR encoding of the messages, as ROS 2 puts them on the wire and in MCAP.
//!
//! Layout (OMG CDR, the "plain CDR" of DDS-XTypes §7.4.1 that ROS 2's rmw layers write):
//! a 4-byte encapsulation header `00 01 00 00` (CDR, little-endian, no options), then the
//! fields in schema order, each primitive aligned to its own size (1, 4 or 8 bytes) **relative
//! to the first byte after the header**. A `string` is a `u32` length that counts a NUL
//! terminator, the UTF-8 bytes and the NUL. A sequence (`float64[]`, `SlaveState[<=1]`) is a
//! `u32` element count, then the elements (doubles aligned to 8). Padding is written as zeros.
//!
//! Decoding is a validation step. It rejects a wrong header, a field that runs past the end,
//! an axis array of 0 or more than 6 elements, arrays of one message that disagree on the axis
//! count, unknown enumeration values, strings that are not NUL-terminated UTF-8 or exceed their
//! capacity, invalid session and site names, and trailing bytes. Up to 3 trailing zero bytes
//! that pad the message to a multiple of 4 are accepted, since DDS pads serialized payloads
//! so. Every length field is checked against the bytes that remain before it is used, and
//! nothing is allocated: the decoded message is `Copy` and holds its data inline.
//!
//! [`CdrMessage::decode`] also rejects NaN and infinities (naming the field and axis);
//! [`CdrMessage::decode_allow_non_finite`] keeps them, for tools that read recordings, and
//! [`CdrMessage::first_non_finite`] reports them.

use crate::error::{ProtocolError, Result};
use crate::keys::{SessionName, SiteName};
use crate::messages::{
    Axes, CommandMode, DeviceStatus, Event, EventKind, FaultCode, MasterMode, MasterState, Message,
    Passivity, PortEnergy, Reason, SlaveCommand, SlaveMode, SlaveState, MAX_AXES,
};
use crate::schema;
use crate::text::InlineStr;

/// Encapsulation header: CDR little-endian (`CDR_LE`), options zero.
pub const CDR_LE_HEADER: [u8; 4] = [0x00, 0x01, 0x00, 0x00];
/// An upper bound of the encoded size of any message, in bytes: a buffer with this capacity
/// never reallocates in [`CdrMessage::encode_into`].
pub const MAX_ENCODED_LEN: usize = 1024;

/// A name and an axis for a non-finite value found in a message.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct NonFiniteField {
    /// Field name (nested fields as `slave_state.x_s`).
    pub field: &'static str,
    /// Axis index.
    pub axis: usize,
}

/// A message with a CDR encoding and a ros2msg schema.
pub trait CdrMessage: Sized {
    /// Schema name, e.g. `teleop_msgs/msg/SlaveCommand`.
    const SCHEMA_NAME: &'static str;
    /// ros2msg schema text.
    const SCHEMA: &'static str;

    /// Writes the encoding into `buf`, replacing its content. No allocation once `buf` has
    /// [`MAX_ENCODED_LEN`] capacity.
    fn encode_into(&self, buf: &mut Vec<u8>);

    /// Decodes and validates `bytes`, keeping NaN and infinities.
    fn decode_allow_non_finite(bytes: &[u8]) -> Result<Self>;

    /// The first NaN or infinite number in the message, if any.
    fn first_non_finite(&self) -> Option<NonFiniteField>;

    /// The encoding in a new vector.
    fn encode(&self) -> Vec<u8> {
        let mut buf = Vec::with_capacity(MAX_ENCODED_LEN);
        self.encode_into(&mut buf);
        buf
    }

    /// Decodes and validates `bytes`; NaN or infinity anywhere is an error.
    fn decode(bytes: &[u8]) -> Result<Self> {
        let msg = Self::decode_allow_non_finite(bytes)?;
        match msg.first_non_finite() {
            Some(NonFiniteField { field, axis }) => Err(ProtocolError::NonFinite { field, axis }),
            None => Ok(msg),
        }
    }
}

/// Writes CDR into a vector; offsets for alignment count from the end of the header.
pub(crate) struct Writer<'a> {
    buf: &'a mut Vec<u8>,
}

impl<'a> Writer<'a> {
    pub(crate) fn new(buf: &'a mut Vec<u8>) -> Self {
        buf.clear();
        buf.extend_from_slice(&CDR_LE_HEADER);
        Self { buf }
    }

    fn align(&mut self, n: usize) {
        let pos = self.buf.len() - CDR_LE_HEADER.len();
        let pad = (n - pos % n) % n;
        self.buf.extend_from_slice(&[0u8; 8][..pad]);
    }

    fn u8(&mut self, v: u8) {
        self.buf.push(v);
    }

    pub(crate) fn u32(&mut self, v: u32) {
        self.align(4);
        self.buf.extend_from_slice(&v.to_le_bytes());
    }

    pub(crate) fn u64(&mut self, v: u64) {
        self.align(8);
        self.buf.extend_from_slice(&v.to_le_bytes());
    }

    pub(crate) fn f64(&mut self, v: f64) {
        self.u64(v.to_bits());
    }

    /// A `float64[]` of any length (the plot channels' arrays). CDR aligns each element, so an
    /// empty sequence has no padding after its length (mcap_ros2 reads it so; found when a
    /// plot before the first slave state, with empty arrays, misaligned every field after).
    pub(crate) fn f64s(&mut self, values: &[f64]) {
        self.u32(u32::try_from(values.len()).unwrap_or(u32::MAX));
        for x in values {
            self.f64(*x);
        }
    }

    pub(crate) fn str(&mut self, s: &[u8]) {
        // Inline strings are at most a few hundred bytes, so the length fits in u32.
        self.u32(s.len() as u32 + 1);
        self.buf.extend_from_slice(s);
        self.buf.push(0);
    }

    /// A [`PortEnergy`] as its three `float64` fields.
    fn energy(&mut self, e: &PortEnergy) {
        self.f64(e.in_j);
        self.f64(e.out_j);
        self.f64(e.dissipated_j);
    }

    fn axes(&mut self, a: &Axes) {
        self.u32(a.len() as u32);
        self.align(8);
        for x in a.as_slice() {
            self.buf.extend_from_slice(&x.to_le_bytes());
        }
    }
}

/// Reads CDR from a byte slice, checking every length against what remains.
pub(crate) struct Reader<'a> {
    data: &'a [u8],
    pos: usize,
}

impl<'a> Reader<'a> {
    pub(crate) fn new(bytes: &'a [u8]) -> Result<Self> {
        let mut found = [0u8; 4];
        let n = bytes.len().min(4);
        found[..n].copy_from_slice(&bytes[..n]);
        if bytes.len() < 4 || found[..2] != CDR_LE_HEADER[..2] {
            return Err(ProtocolError::BadHeader { found });
        }
        Ok(Self {
            data: &bytes[4..],
            pos: 0,
        })
    }

    pub(crate) fn take(&mut self, n: usize, field: &'static str) -> Result<&'a [u8]> {
        let available = self.data.len() - self.pos;
        if n > available {
            return Err(ProtocolError::Truncated {
                field,
                offset: self.pos,
                needed: n,
                available,
            });
        }
        let out = &self.data[self.pos..self.pos + n];
        self.pos += n;
        Ok(out)
    }

    pub(crate) fn align(&mut self, n: usize, field: &'static str) -> Result<()> {
        let pad = (n - self.pos % n) % n;
        self.take(pad, field).map(|_| ())
    }

    fn u8(&mut self, field: &'static str) -> Result<u8> {
        Ok(self.take(1, field)?[0])
    }

    /// A CDR `bool`: one byte, 0 or 1 (anything else is not a bool).
    fn bool(&mut self, field: &'static str) -> Result<bool> {
        match self.u8(field)? {
            0 => Ok(false),
            1 => Ok(true),
            value => Err(ProtocolError::InvalidEnum { field, value }),
        }
    }

    fn array<const N: usize>(&mut self, field: &'static str) -> Result<[u8; N]> {
        self.align(N, field)?;
        let mut out = [0u8; N];
        out.copy_from_slice(self.take(N, field)?);
        Ok(out)
    }

    pub(crate) fn u32(&mut self, field: &'static str) -> Result<u32> {
        self.array::<4>(field).map(u32::from_le_bytes)
    }

    pub(crate) fn u64(&mut self, field: &'static str) -> Result<u64> {
        self.array::<8>(field).map(u64::from_le_bytes)
    }

    fn f64(&mut self, field: &'static str) -> Result<f64> {
        self.u64(field).map(f64::from_bits)
    }

    fn energy(&mut self) -> Result<PortEnergy> {
        Ok(PortEnergy {
            in_j: self.f64("energy_in_j")?,
            out_j: self.f64("energy_out_j")?,
            dissipated_j: self.f64("energy_dissipated_j")?,
        })
    }

    /// A CDR string without its NUL, as bytes; the length is checked before slicing.
    pub(crate) fn str(&mut self, field: &'static str) -> Result<&'a str> {
        let len = self.u32(field)? as usize;
        // Some writers encode the empty string with length 0 instead of a lone NUL.
        if len == 0 {
            return Ok("");
        }
        let bytes = self.take(len, field)?;
        let (text, nul) = bytes.split_at(len - 1);
        if nul != [0] {
            return Err(invalid_string(field, "not NUL-terminated"));
        }
        std::str::from_utf8(text).map_err(|_| invalid_string(field, "not UTF-8"))
    }

    fn inline_str<const N: usize>(&mut self, field: &'static str) -> Result<InlineStr<N>> {
        let s = self.str(field)?;
        InlineStr::new(s).ok_or_else(|| invalid_string(field, "longer than its capacity"))
    }

    fn session(&mut self, field: &'static str) -> Result<SessionName> {
        SessionName::new(self.str(field)?)
    }

    fn axes(&mut self, field: &'static str) -> Result<Axes> {
        let count = self.u32(field)?;
        if count == 0 || count as usize > MAX_AXES {
            return Err(ProtocolError::AxisCount {
                field,
                count: u64::from(count),
            });
        }
        self.align(8, field)?;
        let mut values = [0.0; MAX_AXES];
        let raw = self.take(count as usize * 8, field)?;
        for (v, chunk) in values.iter_mut().zip(raw.chunks_exact(8)) {
            let mut b = [0u8; 8];
            b.copy_from_slice(chunk);
            *v = f64::from_le_bytes(b);
        }
        Axes::from_slice(&values[..count as usize])
    }

    /// Accepts the end of input, or up to 3 zero bytes padding the whole to a multiple of 4.
    pub(crate) fn finish(self) -> Result<()> {
        let rest = &self.data[self.pos..];
        let padding_ok = rest.len() <= 3
            && rest.iter().all(|&b| b == 0)
            && (CDR_LE_HEADER.len() + self.data.len()).is_multiple_of(4);
        if rest.is_empty() || padding_ok {
            Ok(())
        } else {
            Err(ProtocolError::TrailingBytes { count: rest.len() })
        }
    }
}

fn invalid_string(field: &'static str, reason: &'static str) -> ProtocolError {
    ProtocolError::InvalidString { field, reason }
}

/// Checks that every axis array of a message has the length of the first.
fn same_axes(first: &Axes, others: &[(&'static str, &Axes)]) -> Result<()> {
    for (field, a) in others {
        if a.len() != first.len() {
            return Err(ProtocolError::AxesMismatch {
                field,
                expected: first.len(),
                got: a.len(),
            });
        }
    }
    Ok(())
}

/// The first non-finite value among named arrays.
fn first_non_finite(arrays: &[(&'static str, &Axes)]) -> Option<NonFiniteField> {
    arrays.iter().find_map(|(field, a)| {
        a.first_non_finite()
            .map(|axis| NonFiniteField { field, axis })
    })
}

/// The first non-finite energy (axis 0: the energies are one number per port).
fn first_non_finite_energy(e: &PortEnergy) -> Option<NonFiniteField> {
    e.named()
        .into_iter()
        .find(|(_, v)| !v.is_finite())
        .map(|(field, _)| NonFiniteField { field, axis: 0 })
}

impl CdrMessage for SlaveCommand {
    const SCHEMA_NAME: &'static str = schema::SLAVE_COMMAND_NAME;
    const SCHEMA: &'static str = schema::SLAVE_COMMAND;

    fn encode_into(&self, buf: &mut Vec<u8>) {
        let mut w = Writer::new(buf);
        w.str(self.session.as_str().as_bytes());
        w.u64(self.seq);
        w.u64(self.send_time_ns);
        w.u8(self.mode.to_u8());
        w.axes(&self.f_sa);
        w.u8(self.passivity.to_u8());
        w.energy(&self.energy);
    }

    fn decode_allow_non_finite(bytes: &[u8]) -> Result<Self> {
        let mut r = Reader::new(bytes)?;
        let msg = SlaveCommand {
            session: r.session("session")?,
            seq: r.u64("seq")?,
            send_time_ns: r.u64("send_time_ns")?,
            mode: CommandMode::from_u8(r.u8("mode")?)?,
            f_sa: r.axes("f_sa")?,
            passivity: Passivity::from_u8(r.u8("passivity")?)?,
            energy: r.energy()?,
        };
        r.finish()?;
        Ok(msg)
    }

    fn first_non_finite(&self) -> Option<NonFiniteField> {
        first_non_finite(&[("f_sa", &self.f_sa)]).or_else(|| first_non_finite_energy(&self.energy))
    }
}

fn write_slave_state(w: &mut Writer<'_>, s: &SlaveState) {
    w.str(s.session.as_str().as_bytes());
    w.u64(s.seq);
    w.u64(s.slave_time_ns);
    w.u64(s.applied_cmd_seq);
    w.axes(&s.x_s);
    w.axes(&s.v_s);
    w.axes(&s.f_e);
    w.axes(&s.f_sa_applied);
    w.u8(s.mode.to_u8());
    w.u8(s.fault.to_u8());
    w.energy(&s.energy);
}

fn read_slave_state(r: &mut Reader<'_>) -> Result<SlaveState> {
    let s = SlaveState {
        session: r.session("session")?,
        seq: r.u64("seq")?,
        slave_time_ns: r.u64("slave_time_ns")?,
        applied_cmd_seq: r.u64("applied_cmd_seq")?,
        x_s: r.axes("x_s")?,
        v_s: r.axes("v_s")?,
        f_e: r.axes("f_e")?,
        f_sa_applied: r.axes("f_sa_applied")?,
        mode: SlaveMode::from_u8(r.u8("mode")?)?,
        fault: FaultCode::from_u8(r.u8("fault")?)?,
        energy: r.energy()?,
    };
    same_axes(
        &s.x_s,
        &[
            ("v_s", &s.v_s),
            ("f_e", &s.f_e),
            ("f_sa_applied", &s.f_sa_applied),
        ],
    )?;
    Ok(s)
}

fn slave_state_arrays(s: &SlaveState) -> [(&'static str, &Axes); 4] {
    [
        ("x_s", &s.x_s),
        ("v_s", &s.v_s),
        ("f_e", &s.f_e),
        ("f_sa_applied", &s.f_sa_applied),
    ]
}

impl CdrMessage for SlaveState {
    const SCHEMA_NAME: &'static str = schema::SLAVE_STATE_NAME;
    const SCHEMA: &'static str = schema::SLAVE_STATE;

    fn encode_into(&self, buf: &mut Vec<u8>) {
        write_slave_state(&mut Writer::new(buf), self);
    }

    fn decode_allow_non_finite(bytes: &[u8]) -> Result<Self> {
        let mut r = Reader::new(bytes)?;
        let msg = read_slave_state(&mut r)?;
        r.finish()?;
        Ok(msg)
    }

    fn first_non_finite(&self) -> Option<NonFiniteField> {
        first_non_finite(&slave_state_arrays(self))
            .or_else(|| first_non_finite_energy(&self.energy))
    }
}

impl CdrMessage for MasterState {
    const SCHEMA_NAME: &'static str = schema::MASTER_STATE_NAME;
    const SCHEMA: &'static str = schema::MASTER_STATE;

    fn encode_into(&self, buf: &mut Vec<u8>) {
        let mut w = Writer::new(buf);
        w.str(self.session.as_str().as_bytes());
        w.u64(self.seq);
        w.u64(self.master_time_ns);
        w.axes(&self.x_m);
        w.axes(&self.f_h);
        w.axes(&self.f_ma);
        w.u8(self.mode.to_u8());
        match &self.slave_state {
            Some(s) => {
                w.u32(1);
                write_slave_state(&mut w, s);
            }
            None => w.u32(0),
        }
        w.u64(self.slave_state_age_ns);
        w.u8(self.device.to_u8());
        w.u8(self.device_axis);
        w.u8(u8::from(self.peer_alive));
        w.u32(self.deadlines_skipped);
        w.u8(u8::from(self.stopping));
        w.energy(&self.energy);
    }

    fn decode_allow_non_finite(bytes: &[u8]) -> Result<Self> {
        let mut r = Reader::new(bytes)?;
        let session = r.session("session")?;
        let seq = r.u64("seq")?;
        let master_time_ns = r.u64("master_time_ns")?;
        let x_m = r.axes("x_m")?;
        let f_h = r.axes("f_h")?;
        let f_ma = r.axes("f_ma")?;
        let mode = MasterMode::from_u8(r.u8("mode")?)?;
        let slave_state = match r.u32("slave_state")? {
            0 => None,
            1 => Some(read_slave_state(&mut r)?),
            n => {
                return Err(ProtocolError::SequenceLength {
                    field: "slave_state",
                    count: u64::from(n),
                    max: 1,
                })
            }
        };
        let msg = MasterState {
            session,
            seq,
            master_time_ns,
            x_m,
            f_h,
            f_ma,
            mode,
            slave_state,
            slave_state_age_ns: r.u64("slave_state_age_ns")?,
            device: DeviceStatus::from_u8(r.u8("device")?)?,
            device_axis: r.u8("device_axis")?,
            peer_alive: r.bool("peer_alive")?,
            deadlines_skipped: r.u32("deadlines_skipped")?,
            stopping: r.bool("stopping")?,
            energy: r.energy()?,
        };
        r.finish()?;
        same_axes(&msg.x_m, &[("f_h", &msg.f_h), ("f_ma", &msg.f_ma)])?;
        if let Some(s) = &msg.slave_state {
            same_axes(&msg.x_m, &[("slave_state.x_s", &s.x_s)])?;
        }
        Ok(msg)
    }

    fn first_non_finite(&self) -> Option<NonFiniteField> {
        let own = first_non_finite(&[("x_m", &self.x_m), ("f_h", &self.f_h), ("f_ma", &self.f_ma)])
            .or_else(|| first_non_finite_energy(&self.energy));
        own.or_else(|| {
            let s = self.slave_state.as_ref()?;
            let nested = [
                ("slave_state.x_s", &s.x_s),
                ("slave_state.v_s", &s.v_s),
                ("slave_state.f_e", &s.f_e),
                ("slave_state.f_sa_applied", &s.f_sa_applied),
            ];
            first_non_finite(&nested).or_else(|| {
                first_non_finite_energy(&s.energy).map(|f| NonFiniteField {
                    field: nested_energy_field(f.field),
                    ..f
                })
            })
        })
    }
}

/// The name of a nested slave state's energy field.
fn nested_energy_field(field: &'static str) -> &'static str {
    match field {
        "energy_in_j" => "slave_state.energy_in_j",
        "energy_out_j" => "slave_state.energy_out_j",
        _ => "slave_state.energy_dissipated_j",
    }
}

impl CdrMessage for Event {
    const SCHEMA_NAME: &'static str = schema::EVENT_NAME;
    const SCHEMA: &'static str = schema::EVENT;

    fn encode_into(&self, buf: &mut Vec<u8>) {
        let mut w = Writer::new(buf);
        w.str(self.session.as_str().as_bytes());
        w.str(self.site.as_str().as_bytes());
        w.u64(self.time_ns);
        w.u8(self.kind.to_u8());
        w.u8(self.fault.to_u8());
        w.str(self.reason.as_bytes());
    }

    fn decode_allow_non_finite(bytes: &[u8]) -> Result<Self> {
        let mut r = Reader::new(bytes)?;
        let msg = Event {
            session: r.session("session")?,
            site: SiteName::new(r.str("site")?)?,
            time_ns: r.u64("time_ns")?,
            kind: EventKind::from_u8(r.u8("kind")?)?,
            fault: FaultCode::from_u8(r.u8("fault")?)?,
            reason: r.inline_str::<{ Reason::CAPACITY }>("reason")?,
        };
        r.finish()?;
        Ok(msg)
    }

    fn first_non_finite(&self) -> Option<NonFiniteField> {
        None
    }
}

impl Message {
    /// Schema name of this kind of message.
    pub const fn schema_name(&self) -> &'static str {
        match self {
            Message::SlaveCommand(_) => SlaveCommand::SCHEMA_NAME,
            Message::SlaveState(_) => SlaveState::SCHEMA_NAME,
            Message::MasterState(_) => MasterState::SCHEMA_NAME,
            Message::Event(_) => Event::SCHEMA_NAME,
        }
    }

    /// Writes the CDR encoding into `buf`, replacing its content.
    pub fn encode_into(&self, buf: &mut Vec<u8>) {
        match self {
            Message::SlaveCommand(m) => m.encode_into(buf),
            Message::SlaveState(m) => m.encode_into(buf),
            Message::MasterState(m) => m.encode_into(buf),
            Message::Event(m) => m.encode_into(buf),
        }
    }

    /// Decodes `bytes` as the message whose schema is `schema_name`, keeping non-finite
    /// numbers (this is what a recording reader wants).
    pub fn decode_by_schema(schema_name: &str, bytes: &[u8]) -> Option<Result<Message>> {
        Some(match schema_name {
            schema::SLAVE_COMMAND_NAME => {
                SlaveCommand::decode_allow_non_finite(bytes).map(Message::SlaveCommand)
            }
            schema::SLAVE_STATE_NAME => {
                SlaveState::decode_allow_non_finite(bytes).map(Message::SlaveState)
            }
            schema::MASTER_STATE_NAME => {
                MasterState::decode_allow_non_finite(bytes).map(Message::MasterState)
            }
            schema::EVENT_NAME => Event::decode_allow_non_finite(bytes).map(Message::Event),
            _ => return None,
        })
    }

    /// The first non-finite number in the message, if any.
    pub fn first_non_finite(&self) -> Option<NonFiniteField> {
        match self {
            Message::SlaveCommand(m) => m.first_non_finite(),
            Message::SlaveState(m) => m.first_non_finite(),
            Message::MasterState(m) => m.first_non_finite(),
            Message::Event(m) => m.first_non_finite(),
        }
    }
}
