//! Random valid messages and mutated byte strings, shared by the fuzz and allocation tests.

#![allow(dead_code, clippy::unwrap_used)]

use rand::rngs::StdRng;
use rand::{Rng, SeedableRng};
use teleop_protocol::*;

/// A seeded generator, so that a failure reproduces.
pub fn rng(seed: u64) -> StdRng {
    StdRng::seed_from_u64(seed)
}

const NAME_CHARS: &[u8] = b"abcdefghijklmnopqrstuvwxyzABCDEFGHIJKLMNOPQRSTUVWXYZ0123456789_-";

pub fn name(r: &mut StdRng) -> String {
    let n = r.gen_range(1..=64);
    (0..n)
        .map(|_| NAME_CHARS[r.gen_range(0..NAME_CHARS.len())] as char)
        .collect()
}

pub fn axes(r: &mut StdRng, n: usize) -> Axes {
    let v: Vec<f64> = (0..n)
        .map(|_| match r.gen_range(0..10) {
            0 => 0.0,
            1 => -0.0,
            _ => r.gen_range(-1e3..1e3),
        })
        .collect();
    Axes::from_slice(&v).unwrap()
}

pub fn slave_state(r: &mut StdRng, n: usize) -> SlaveState {
    SlaveState {
        energy: teleop_protocol::PortEnergy::default(),
        session: SessionName::new(&name(r)).unwrap(),
        seq: r.gen(),
        slave_time_ns: r.gen(),
        applied_cmd_seq: r.gen(),
        x_s: axes(r, n),
        v_s: axes(r, n),
        f_e: axes(r, n),
        f_sa_applied: axes(r, n),
        mode: SlaveMode::from_u8(r.gen_range(0..3)).unwrap(),
        fault: FaultCode::from_u8(r.gen_range(0..11)).unwrap(),
    }
}

/// A random valid message of a random kind with 1 to 6 axes.
pub fn message(r: &mut StdRng) -> Message {
    let n = r.gen_range(1..=MAX_AXES);
    match r.gen_range(0..4) {
        0 => Message::SlaveCommand(SlaveCommand {
            passivity: teleop_protocol::Passivity::Observe,
            energy: teleop_protocol::PortEnergy::default(),
            session: SessionName::new(&name(r)).unwrap(),
            seq: r.gen(),
            send_time_ns: r.gen(),
            mode: CommandMode::from_u8(r.gen_range(0..2)).unwrap(),
            f_sa: axes(r, n),
        }),
        1 => Message::SlaveState(slave_state(r, n)),
        2 => Message::MasterState(MasterState {
            energy: teleop_protocol::PortEnergy::default(),
            session: SessionName::new(&name(r)).unwrap(),
            seq: r.gen(),
            master_time_ns: r.gen(),
            x_m: axes(r, n),
            f_h: axes(r, n),
            f_ma: axes(r, n),
            mode: MasterMode::from_u8(r.gen_range(0..4)).unwrap(),
            slave_state: r.gen_bool(0.8).then(|| slave_state(r, n)),
            slave_state_age_ns: r.gen(),
            device: DeviceStatus::from_u8(r.gen_range(0..6)).unwrap(),
            device_axis: r.gen_range(0..6),
            peer_alive: r.gen(),
            deadlines_skipped: r.gen(),
            stopping: r.gen(),
        }),
        _ => {
            let reason: String = (0..r.gen_range(0..80))
                .map(|_| char::from_u32(r.gen_range(0x20..0x3000)).unwrap_or('?'))
                .collect();
            Message::Event(Event {
                session: SessionName::new(&name(r)).unwrap(),
                site: SiteName::new(&name(r)).unwrap(),
                time_ns: r.gen(),
                kind: EventKind::from_u8(r.gen_range(0..3)).unwrap(),
                fault: FaultCode::from_u8(r.gen_range(0..11)).unwrap(),
                reason: Reason::truncated(&reason),
            })
        }
    }
}

const INTERESTING_U32: [u32; 10] = [0, 1, 2, 6, 7, 64, 65, 255, 0x7FFF_FFFF, u32::MAX];

/// Applies one random mutation: bit flip, byte overwrite, truncation, length-field corruption,
/// appended bytes, inserted bytes, or a removed range.
pub fn mutate(r: &mut StdRng, b: &mut Vec<u8>) {
    if b.is_empty() {
        b.push(r.gen());
        return;
    }
    let at = r.gen_range(0..b.len());
    match r.gen_range(0..8) {
        0 => b[at] ^= 1 << r.gen_range(0..8),
        1 => b[at] = r.gen(),
        2 => b.truncate(at),
        3 | 4 => {
            // A 4-aligned u32 in the payload: where every length and count field sits.
            let slots = b.len().saturating_sub(4) / 4;
            if slots > 0 {
                let pos = 4 + 4 * r.gen_range(0..slots);
                let v = if r.gen_bool(0.7) {
                    INTERESTING_U32[r.gen_range(0..INTERESTING_U32.len())]
                } else {
                    r.gen()
                };
                if pos + 4 <= b.len() {
                    b[pos..pos + 4].copy_from_slice(&v.to_le_bytes());
                }
            }
        }
        5 => {
            let n = r.gen_range(1..=16);
            b.extend((0..n).map(|_| if r.gen_bool(0.5) { 0 } else { r.gen() }));
        }
        6 => {
            let n = r.gen_range(1..=8);
            for _ in 0..n {
                b.insert(at, r.gen());
            }
        }
        _ => {
            let end = r.gen_range(at..=b.len());
            b.drain(at..end);
        }
    }
}

/// A byte string: one in five fully random (half of those with a valid header), the rest
/// valid encodings with 1 to 4 mutations.
pub fn input(r: &mut StdRng) -> Vec<u8> {
    if r.gen_range(0..5) == 0 {
        let n = r.gen_range(0..300);
        let mut b: Vec<u8> = (0..n).map(|_| r.gen()).collect();
        if r.gen_bool(0.5) && b.len() >= 4 {
            b[..4].copy_from_slice(&teleop_protocol::cdr::CDR_LE_HEADER);
        }
        return b;
    }
    let mut b = Vec::new();
    message(r).encode_into(&mut b);
    for _ in 0..r.gen_range(1..=4) {
        mutate(r, &mut b);
    }
    b
}
