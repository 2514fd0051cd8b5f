//! The hot paths allocate nothing: encoding into a reused buffer, decoding (valid or hostile
//! input), and pushing into the recorder once it runs. A counting global allocator counts the
//! allocations made by the calling thread only.

#![allow(clippy::unwrap_used)]

mod common;

use std::io::Cursor;

use teleop_protocol::*;

testkit::counting_allocator!();
use testkit::counting_alloc;

use counting_alloc::allocations;

#[test]
fn the_counter_sees_allocations() {
    let (n, v) = allocations(|| vec![1u8; 10]);
    assert_eq!(v.len(), 10);
    assert!(n >= 1);
}

#[test]
fn encode_into_a_reused_buffer_does_not_allocate() {
    let mut r = common::rng(21);
    let msgs: Vec<Message> = (0..2_000).map(|_| common::message(&mut r)).collect();
    let mut buf = Vec::with_capacity(MAX_ENCODED_LEN);
    let (n, total) = allocations(|| {
        msgs.iter()
            .map(|m| {
                m.encode_into(&mut buf);
                buf.len()
            })
            .sum::<usize>()
    });
    assert!(total > 0);
    assert_eq!(n, 0);
}

#[test]
fn decoding_does_not_allocate_even_on_hostile_input() {
    let mut r = common::rng(22);
    let inputs: Vec<Vec<u8>> = (0..20_000).map(|_| common::input(&mut r)).collect();
    let (n, accepted) = allocations(|| {
        let mut accepted = 0usize;
        for b in &inputs {
            accepted += usize::from(SlaveCommand::decode(b).is_ok());
            accepted += usize::from(SlaveState::decode(b).is_ok());
            accepted += usize::from(MasterState::decode_allow_non_finite(b).is_ok());
            accepted += usize::from(Event::decode(b).is_ok());
        }
        accepted
    });
    assert!(
        accepted > 0,
        "some inputs must decode for this to test the success path"
    );
    assert_eq!(n, 0, "allocations while decoding 80,000 inputs");
}

#[test]
fn recorder_push_does_not_allocate() {
    let session = SessionName::new("alloc").unwrap();
    let config = RecorderConfig {
        queue_capacity: 1 << 14,
        ..RecorderConfig::default()
    };
    let rec = Recorder::new(
        Cursor::new(Vec::new()),
        &session,
        &RecordingMetadata::default(),
        config,
    )
    .unwrap();
    let mut r = common::rng(23);
    let msgs: Vec<Message> = (0..10_000).map(|_| common::message(&mut r)).collect();
    let (n, pushed) = allocations(|| {
        msgs.iter()
            .enumerate()
            .filter(|(i, m)| rec.push(*i as u64, **m))
            .count()
    });
    assert_eq!(n, 0);
    let stats = rec.finish().unwrap();
    assert_eq!(stats.written + stats.dropped, 10_000);
    assert_eq!(stats.written, pushed as u64);
}
