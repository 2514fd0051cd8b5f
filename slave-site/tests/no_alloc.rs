//! The slave's tick allocates nothing: through engaging, following commands, a watchdog trip,
//! the ramp, a rejection, disengaging and re-engaging, with events emitted and recorded. A
//! counting global allocator counts the allocations of the calling thread.

// Helpers outside #[test] functions may unwrap too: a failure there is a failed test.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

use std::io::Cursor;
use std::time::Duration;

use slave_site::device::SimSlave;
use slave_site::inbox::{Inbox, Received, RejectionNote};
use slave_site::safety::SafetyConfig;
use slave_site::tick::{LoopParams, SlaveLoop};
use slave_site::validate::Rejection;
use teleop_protocol::{
    Axes, CommandMode, Recorder, RecorderConfig, RecordingMetadata, SessionName, SlaveCommand,
    SlaveMode,
};
use teleop_site::clock::{LocalNs, PeerNs};
use teleop_site::events::EventSink;
use teleop_site::playout::{PlayoutCounts, Sample};
use teleop_site::Ticker;
use teleop_synth::sim::{Device, Environment};

testkit::counting_allocator!();
use testkit::counting_alloc;

use counting_alloc::allocations;

const MS: u64 = 1_000_000;

#[test]
fn the_counter_sees_allocations() {
    let (n, v) = allocations(|| vec![0u8; 8]);
    assert!(n >= 1 && v.len() == 8);
}

/// The command the fake callback delivers before tick `k` of the script, if any.
fn scripted_mode(k: u64) -> Option<CommandMode> {
    match k {
        0..=199 => Some(CommandMode::Engage),
        // 200..=299: silence: the watchdog trips at 250 and the force ramps down.
        300..=349 => Some(CommandMode::Disengage),
        350..=599 => Some(CommandMode::Engage),
        // 600: a rejection note puts it in safe mode.
        650..=699 => Some(CommandMode::Disengage),
        700..=999 => Some(CommandMode::Engage),
        _ => None,
    }
}

/// Runs the script through `lp`; returns the allocations made inside `step` and the modes.
fn run_script(
    lp: &mut SlaveLoop<'_, SimSlave>,
    inbox: &Inbox,
    session: SessionName,
) -> (u64, Vec<SlaveMode>) {
    let mut seq = 0;
    let mut modes = Vec::with_capacity(1000);
    let mut total = 0;
    for k in 0..1000u64 {
        let now = 1_000 * MS + k * MS;
        // What the Zenoh callback would do between ticks (outside the counted region).
        if let Some(mode) = scripted_mode(k) {
            seq += 1;
            let f = 10.0 + (k % 7) as f64;
            let received = Received {
                msg: SlaveCommand {
                    passivity: teleop_protocol::Passivity::Observe,
                    energy: teleop_protocol::PortEnergy::default(),
                    session,
                    seq,
                    // The master's clock, 7 s ahead; 3 ms of transit.
                    send_time_ns: now + 7_000 * MS - 3 * MS,
                    mode,
                    f_sa: Axes::from_slice(&[f, -f, 0.5 * f]).unwrap(),
                },
                received_ns: now - 100_000,
                arrival: seq,
            };
            inbox.feed.push(Sample {
                seq,
                sent_ns: PeerNs(received.msg.send_time_ns),
                arrival_ns: LocalNs(received.received_ns),
                value: received,
            });
        }
        if k == 600 {
            inbox.rejection.store(RejectionNote {
                reason: Rejection::NonFinite,
                arrival: seq + 1,
            });
        }
        let (n, state) = allocations(|| lp.step(k, now));
        total += n;
        modes.push(state.mode);
    }
    (total, modes)
}

#[test]
fn a_tick_allocates_nothing_in_any_mode() {
    check(None);
}

/// With the playout buffer (`--playout-ms 2`): commands reach the loop 2 ms later, which the
/// script's checkpoints leave room for.
#[test]
fn a_tick_with_the_playout_buffer_allocates_nothing_in_any_mode() {
    let counts = check(Some(2 * MS)).unwrap();
    // 850 commands in the script; the last two are not due when it ends.
    assert_eq!(counts.released, 848, "{counts:?}");
    assert_eq!(
        counts.late + counts.overflowed + counts.resets,
        0,
        "{counts:?}"
    );
}

fn check(playout_margin_ns: Option<u64>) -> Option<PlayoutCounts> {
    let session: SessionName = "noalloc".parse().unwrap();
    let recorder = Recorder::new(
        Cursor::new(Vec::new()),
        &session,
        &RecordingMetadata::default(),
        RecorderConfig::default(),
    )
    .unwrap();
    let events = EventSink::new(session, "slave".parse().unwrap(), Some(recorder.handle()));
    let inbox = Inbox::default();
    let wall = Environment::Wall {
        position_m: 0.001,
        stiffness_n_per_m: 3000.0,
        damping_n_s_per_m: 2.0,
    };
    let device = SimSlave::new(Device::PAPER_SLAVE, wall, Some(40.0), 3, 1e-3, 4);
    let params = LoopParams {
        session,
        axes: 3,
        ts_s: 1e-3,
        max_age_ns: 100 * MS,
        playout_margin_ns,
        safety: SafetyConfig {
            watchdog_ns: 50 * MS,
            ramp_ns: 20 * MS,
        },
    };
    let mut lp = SlaveLoop::new(params, device, &inbox, &events, None).unwrap();
    let (total, modes) = run_script(&mut lp, &inbox, session);
    assert_eq!(total, 0, "the tick allocated {total} times");
    // The run went through every mode it was meant to.
    for (k, mode) in [
        (100, SlaveMode::Engaged),
        (260, SlaveMode::Safe),
        (320, SlaveMode::Idle),
        (500, SlaveMode::Engaged),
        (620, SlaveMode::Safe),
        (680, SlaveMode::Idle),
        (900, SlaveMode::Engaged),
    ] {
        assert_eq!(modes[k], mode, "tick {k}");
    }
    assert_eq!(lp.safety().watchdog_trips(), 1);

    // The ticker's wait allocates nothing either.
    let mut t = Ticker::new(Duration::from_micros(250));
    let (n, _) = allocations(|| {
        for _ in 0..200 {
            t.wait();
        }
    });
    assert_eq!(n, 0);
    let counts = lp.playout().map(|p| p.counts);
    drop(lp);
    let stats = recorder.finish().unwrap();
    assert_eq!(stats.dropped, 0);
    counts
}
