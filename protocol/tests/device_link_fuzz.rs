//! Random and mutated datagrams through the device link's decoders: none panics; whatever is
//! accepted re-encodes to the very bytes received; the mutations reach every rejection reason
//! that a single datagram can earn.
#![allow(clippy::unwrap_used, clippy::panic)]

use std::collections::BTreeMap;

use rand::rngs::StdRng;
use rand::{Rng, SeedableRng};
use teleop_protocol::device_link::*;

const INPUTS: usize = 100_000;

fn valid_reading(r: &mut StdRng) -> [u8; READING_LEN] {
    let axes = r.gen_range(1..=LINK_AXES);
    let mut v = [[0.0; LINK_AXES]; 3];
    for a in &mut v {
        for x in a.iter_mut().take(axes) {
            *x = r.gen_range(-10.0..10.0);
        }
    }
    DeviceReading {
        seq: r.gen_range(1..u32::MAX),
        device_time_ns: r.gen(),
        axes: axes as u8,
        enable: r.gen(),
        fault: r.gen(),
        position_m: v[0],
        velocity_m_per_s: v[1],
        force_n: v[2],
        applied_command_seq: r.gen(),
    }
    .encode()
}

fn valid_command(r: &mut StdRng) -> [u8; COMMAND_LEN] {
    let axes = r.gen_range(1..=LINK_AXES);
    let mut f = [0.0; LINK_AXES];
    for x in f.iter_mut().take(axes) {
        *x = r.gen_range(-50.0..50.0);
    }
    DeviceCommand {
        seq: r.gen_range(1..u32::MAX),
        site_time_ns: r.gen(),
        axes: axes as u8,
        mode: if r.gen() {
            DeviceMode::Apply
        } else {
            DeviceMode::HoldZero
        },
        force_n: f,
        reading_seq: r.gen(),
    }
    .encode()
}

/// A valid datagram of either kind, then one of: a few flipped bytes, a special value in one
/// f64 slot, a truncation or extension, a zero sequence number, or all-random bytes of the
/// same size.
fn input(r: &mut StdRng) -> Vec<u8> {
    let mut b = if r.gen() {
        valid_reading(r).to_vec()
    } else {
        valid_command(r).to_vec()
    };
    match r.gen_range(0..6) {
        0 => {
            for _ in 0..r.gen_range(1..4) {
                let i = r.gen_range(0..b.len());
                b[i] = r.gen();
            }
        }
        1 => {
            let slot = 24 + 8 * r.gen_range(0..(b.len() - 32) / 8);
            let special = [f64::NAN, f64::INFINITY, f64::NEG_INFINITY, 1.0, -0.0];
            let v = special[r.gen_range(0..special.len())];
            b[slot..slot + 8].copy_from_slice(&v.to_le_bytes());
        }
        2 => b.truncate(r.gen_range(0..b.len())),
        3 => b.extend((0..r.gen_range(1..16)).map(|_| r.gen::<u8>())),
        4 => b[4..8].fill(0),
        _ => r.fill(&mut b[..]),
    }
    b
}

#[test]
fn random_and_mutated_datagrams_never_panic_and_accepted_ones_are_exact() {
    let mut r = StdRng::seed_from_u64(0xde71_ce10);
    let mut outcomes: BTreeMap<&'static str, usize> = BTreeMap::new();
    for _ in 0..INPUTS {
        let b = input(&mut r);
        let key = match (DeviceReading::decode(&b), DeviceCommand::decode(&b)) {
            (Ok(m), Err(_)) => {
                assert_eq!(m.encode().as_slice(), b.as_slice());
                "accepted"
            }
            (Err(_), Ok(m)) => {
                assert_eq!(m.encode().as_slice(), b.as_slice());
                "accepted"
            }
            (Ok(_), Ok(_)) => panic!("one datagram decoded as both kinds: {b:02x?}"),
            (Err(a), Err(c)) => {
                // Only one of the two kinds has this size; its decoder says why.
                if b.len() == READING_LEN {
                    a.reason()
                } else if b.len() == COMMAND_LEN {
                    c.reason()
                } else {
                    assert_eq!((a, c), (Reject::WrongSize, Reject::WrongSize));
                    "wrong_size"
                }
            }
        };
        *outcomes.entry(key).or_default() += 1;
    }
    println!("outcomes over {INPUTS} datagrams: {outcomes:#?}");
    for why in Reject::ALL {
        if matches!(
            why,
            Reject::AxesMismatch | Reject::StaleSeq | Reject::OtherSource
        ) {
            continue; // stream rules: ReadingGate's unit tests
        }
        assert!(
            outcomes.contains_key(why.reason()),
            "no {why} among {outcomes:?}"
        );
    }
    assert!(outcomes["accepted"] > INPUTS / 20, "{outcomes:?}");
}
