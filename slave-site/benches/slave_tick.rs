//! The slave's tick (`SlaveLoop::step`: the receive path's command, the core, the simulated
//! device with a wall, the state), engaged and following a command every tick — what one
//! period of `slave-site` costs besides the ticker and the put. Rounds of `TICKS` ticks; the
//! median and the spread of ns per tick over `ROUNDS` rounds.
//!
//! `cargo bench -p slave-site --bench slave_tick` (issue 15 §1: the tick before and after the
//! pure core, BENCHMARKS.md "The slave's pure core").
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

use std::time::Instant;

use slave_site::device::SimSlave;
use slave_site::inbox::{Inbox, Received};
use slave_site::safety::SafetyConfig;
use slave_site::tick::{LoopParams, SlaveLoop};
use teleop_protocol::{Axes, CommandMode, SessionName, SlaveCommand};
use teleop_site::clock::{LocalNs, PeerNs};
use teleop_site::events::EventSink;
use teleop_site::playout::Sample;
use teleop_synth::sim::{Device, Environment};

const MS: u64 = 1_000_000;
const TICKS: u64 = 200_000;
const ROUNDS: usize = 9;

fn round(lp: &mut SlaveLoop<'_, SimSlave>, inbox: &Inbox, session: SessionName, k0: u64) -> f64 {
    let start = Instant::now();
    for k in k0..k0 + TICKS {
        let now = 1_000 * MS + k * MS;
        let received = Received {
            msg: SlaveCommand {
                passivity: teleop_protocol::Passivity::Observe,
                energy: teleop_protocol::PortEnergy::default(),
                session,
                seq: k + 1,
                send_time_ns: now - 3 * MS,
                mode: CommandMode::Engage,
                f_sa: Axes::from_slice(&[2.0, -1.0, 0.5]).unwrap(),
            },
            received_ns: now - 100_000,
            arrival: k + 1,
        };
        inbox.feed.push(Sample {
            seq: k + 1,
            sent_ns: PeerNs(received.msg.send_time_ns),
            arrival_ns: LocalNs(received.received_ns),
            value: received,
        });
        std::hint::black_box(lp.step(k, now));
    }
    start.elapsed().as_nanos() as f64 / TICKS as f64
}

fn main() {
    let session: SessionName = "bench".parse().unwrap();
    let events = EventSink::new(session, "slave".parse().unwrap(), None);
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
        playout_margin_ns: None,
        safety: SafetyConfig {
            watchdog_ns: 50 * MS,
            ramp_ns: 20 * MS,
        },
    };
    let mut lp = SlaveLoop::new(params, device, &inbox, &events, None).unwrap();
    let mut ns: Vec<f64> = (0..ROUNDS)
        .map(|r| round(&mut lp, &inbox, session, r as u64 * TICKS))
        .collect();
    ns.sort_by(f64::total_cmp);
    println!(
        "slave tick (engaged, 3 axes, a command each tick): median {:.1} ns, min {:.1}, max {:.1} over {ROUNDS} rounds of {TICKS}",
        ns[ROUNDS / 2],
        ns[0],
        ns[ROUNDS - 1]
    );
}
