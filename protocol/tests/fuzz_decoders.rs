//! Feeds 120,000 random and mutated byte strings through every decoder: none may panic, and
//! whatever a decoder accepts must be a valid message that re-encodes to an accepted string.
//! (That decoding never allocates, even on hostile input, is checked in `no_alloc.rs`.)

// Helpers outside #[test] functions unwrap too: a failed unwrap is a failed test (clippy.toml).
#![allow(clippy::unwrap_used, clippy::panic)]

mod common;

use std::collections::BTreeMap;

use teleop_protocol::*;

const INPUTS: usize = 120_000;

/// Decodes with one decoder; if it accepts, checks the message is self-consistent.
fn check<M: CdrMessage + PartialEq + std::fmt::Debug>(
    bytes: &[u8],
    outcomes: &mut BTreeMap<String, usize>,
) {
    let result = M::decode_allow_non_finite(bytes);
    let key = match &result {
        Ok(m) => {
            let again = M::decode_allow_non_finite(&m.encode()).unwrap();
            // NaN != NaN, so compare encodings rather than values.
            assert_eq!(again.encode(), m.encode(), "re-encoding of {bytes:02x?}");
            "accepted".to_owned()
        }
        Err(e) => format!("{e:?}")
            .split([' ', '{', '('])
            .next()
            .unwrap()
            .to_owned(),
    };
    *outcomes.entry(key).or_default() += 1;
    // The strict decoder agrees with the lenient one up to finiteness.
    match (M::decode(bytes), result) {
        (Ok(a), Ok(b)) => assert_eq!(a, b),
        (Err(ProtocolError::NonFinite { .. }), Ok(b)) => assert!(b.first_non_finite().is_some()),
        (Err(_), Err(_)) => {}
        (a, b) => panic!("strict {a:?} vs lenient {b:?}"),
    }
}

#[test]
fn random_and_mutated_inputs_never_panic() {
    let mut r = common::rng(0x7e1e_0b5e);
    let mut outcomes = BTreeMap::new();
    for _ in 0..INPUTS {
        let b = common::input(&mut r);
        check::<SlaveCommand>(&b, &mut outcomes);
        check::<SlaveState>(&b, &mut outcomes);
        check::<MasterState>(&b, &mut outcomes);
        check::<Event>(&b, &mut outcomes);
    }
    println!("outcomes over {INPUTS} inputs × 4 decoders: {outcomes:#?}");
    assert_eq!(outcomes.values().sum::<usize>(), 4 * INPUTS);
    // The inputs reach every kind of check, and some survive mutation.
    for kind in [
        "accepted",
        "BadHeader",
        "Truncated",
        "AxisCount",
        "AxesMismatch",
        "TrailingBytes",
        "InvalidEnum",
        "InvalidString",
        "InvalidName",
        "SequenceLength",
    ] {
        assert!(
            outcomes.get(kind).copied().unwrap_or(0) > 0,
            "no {kind} among {outcomes:?}"
        );
    }
}

#[test]
fn unmutated_encodings_are_accepted() {
    let mut r = common::rng(1);
    for _ in 0..10_000 {
        let m = common::message(&mut r);
        let b = {
            let mut b = Vec::new();
            m.encode_into(&mut b);
            b
        };
        let decoded = Message::decode_by_schema(m.schema_name(), &b)
            .unwrap()
            .unwrap();
        assert_eq!(decoded, m);
    }
}
