//! A flood of garbage and hostile payloads on the command key from a separate process
//! (`teleop-flood`, see `teleop_tests::flood`): random bytes, truncated CDR, oversized
//! payloads, non-finite forces, another session, a wrong axis count, forces beyond any limit,
//! replayed old sequence numbers — at 10 kHz for 2 s, against a slave alone and against a
//! slave engaged with a real master. Outcomes:
//!
//! - no crash: slave-site (and master-site) run on and stop cleanly with status 0;
//! - nothing hostile applied: alone, the slave never engages and applies zero force; with the
//!   master, every force it applies is the master's command it echoes;
//! - every rejection counted, per reason, reconciled with what the flood sent. The flood
//!   publishes with `CongestionControl::Block`, so Zenoh should drop nothing; what it did drop
//!   is measured as the payloads sent minus those the slave's subscriber received
//!   (`commands_received` less the commands it accepted: the baseline's, or the master's), and
//!   that is the only slack: each reason's count is at most what was sent for it, and the
//!   shortfalls add up exactly to the measured drops. Each rejection is also an event in the
//!   slave's recording.

// Test helpers fail by panicking, with the reason.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

mod common;

use std::collections::{BTreeMap, HashMap};
use std::process::Command;
use std::time::Duration;

use common::pair::{run_pair, Law, Link, PairSpec};
use common::*;
use teleop_protocol::{CommandMode, EventKind, SlaveMode};

const RATE_HZ: &str = "10000";
const FLOOD_S: &str = "2";
/// The reasons slave-site's subscriber gives (its `too_old` is the loop's, for commands the
/// subscriber accepted).
const SUBSCRIBER_REASONS: [&str; 6] = [
    "decode",
    "wrong_session",
    "axis_count",
    "non_finite",
    "force_limit",
    "stale_sequence",
];

/// Runs `teleop-flood` against `endpoint` until it finishes; returns its report.
fn flood(session: &str, endpoint: &str, baseline: bool) -> serde_json::Value {
    let mut c = Command::new(flood_bin());
    c.args(["--connect", endpoint, "--session", session]).args([
        "--rate-hz",
        RATE_HZ,
        "--duration-s",
        FLOOD_S,
    ]);
    if baseline {
        c.arg("--baseline");
    }
    let out = c.output().unwrap();
    assert!(
        out.status.success(),
        "teleop-flood failed: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    serde_json::from_slice(&out.stdout).unwrap()
}

/// Reconciles the slave's counts with the flood's report and the rejection events of its
/// recording. Returns how many of the flood's payloads Zenoh dropped.
fn reconcile(
    report: &serde_json::Value,
    slave: &serde_json::Value,
    events: &BTreeMap<String, u64>,
) -> u64 {
    let n = |v: &serde_json::Value| v.as_u64().unwrap();
    let received = n(&slave["commands_received"]);
    let accepted = n(&slave["commands_accepted"]);
    let rejected: HashMap<&str, u64> = SUBSCRIBER_REASONS
        .iter()
        .map(|r| (*r, n(&slave["rejected"][r])))
        .collect();
    let rejected_sum: u64 = rejected.values().sum();
    // Every payload the subscriber received was accepted or rejected for one of its reasons.
    assert_eq!(rejected_sum, received - accepted, "slave: {slave}");
    // No flood payload was accepted, so the flood's payloads received are exactly the
    // rejections; the rest of what it sent Zenoh dropped.
    let sent = n(&report["sent_total"]);
    assert!(
        rejected_sum <= sent,
        "{rejected_sum} rejections of {sent} sent"
    );
    let dropped = sent - rejected_sum;
    let mut shortfall = 0;
    for r in SUBSCRIBER_REASONS {
        let want = report["expected_rejections"][r].as_u64().unwrap_or(0);
        let got = rejected[r];
        assert!(got <= want, "{r}: {got} counted, only {want} sent");
        shortfall += want - got;
        // Each rejection is an event in the recording (unless its queue overflowed).
        let ev = events.get(r).copied().unwrap_or(0);
        if slave["recorder"]["dropped"] == 0 {
            assert_eq!(ev, got, "{r}: {ev} events for {got} rejections");
        } else {
            assert!(ev <= got);
        }
    }
    assert_eq!(
        shortfall, dropped,
        "the per-reason shortfalls must be Zenoh's drops"
    );
    eprintln!(
        "flood: {sent} sent at {:.0} Hz, {rejected_sum} received and rejected, {dropped} dropped \
         by Zenoh; per reason {rejected:?}",
        report["rate_hz"].as_f64().unwrap()
    );
    dropped
}

/// Rejection events per reason in a slave recording.
fn rejection_events(s: &SlaveData) -> BTreeMap<String, u64> {
    let mut out = BTreeMap::new();
    for e in s.events.iter().filter(|e| e.msg.kind == EventKind::Warning) {
        let r = e.msg.reason.as_str();
        let Some(rest) = r.strip_prefix("rejected command") else {
            continue;
        };
        let name = rest.split_once("): ").map_or(rest, |(_, a)| a);
        let name = name.split(':').next().unwrap().trim();
        *out.entry(name.to_owned()).or_insert(0) += 1;
    }
    out
}

#[test]
fn flood_against_a_slave_alone_applies_nothing_and_counts_every_rejection() {
    retry_if_host_stole(
        "flood_against_a_slave_alone_applies_nothing_and_counts_every_rejection",
        |_| flood_against_a_slave_alone_applies_nothing_and_counts_every_rejection_once(),
    );
}

fn flood_against_a_slave_alone_applies_nothing_and_counts_every_rejection_once() {
    let _guard = serial();
    let dir = test_dir("flood-alone");
    let name = session("floodalone");
    let ep = format!("tcp/127.0.0.1:{}", free_port());
    scenario_file(&dir, 60.0);
    let mut slave = spawn_slave(&name, &[ep.as_str()], &dir, "slave", &[]);
    let report = flood(&name, &ep, true);
    assert!(
        interrupt(&mut slave, Duration::from_secs(10), "slave-site").success(),
        "no crash"
    );
    let summary = json(&dir.join("slave.json"));
    let s = slave_data(&dir, "slave.mcap").unwrap();
    // Nothing applied: never engaged, zero force, only baseline Disengages echoed.
    assert!(s.states.iter().all(|x| x.msg.mode != SlaveMode::Engaged));
    assert!(s
        .states
        .iter()
        .all(|x| x.msg.f_sa_applied.as_slice().iter().all(|f| *f == 0.0)));
    assert!(s
        .states
        .iter()
        .all(|x| x.msg.applied_cmd_seq == 0 || x.msg.applied_cmd_seq >= 1 << 50));
    assert_eq!(summary["commands_applied"], 0);
    // The accepted commands are the flood's harmless baseline.
    let baseline = report["baseline_sent"].as_u64().unwrap();
    let accepted = summary["commands_accepted"].as_u64().unwrap();
    assert!(
        accepted <= baseline && accepted > 0,
        "{accepted} accepted of {baseline}"
    );
    let dropped = reconcile(&report, &summary, &rejection_events(&s));
    // Whatever did not arrive of both kinds is what Zenoh dropped.
    let sent_all = report["sent_total"].as_u64().unwrap() + baseline;
    let received = summary["commands_received"].as_u64().unwrap();
    assert_eq!(sent_all - received, dropped + (baseline - accepted));
    assert_eq!(summary["rejected"]["too_old"], 0);
    eprintln!(
        "slave deadline misses during the flood: {}",
        summary["loop_timing"]["deadline_misses"]
    );
}

#[test]
fn flood_beside_a_real_master_applies_only_the_masters_commands() {
    retry_if_host_stole(
        "flood_beside_a_real_master_applies_only_the_masters_commands",
        |_| flood_beside_a_real_master_applies_only_the_masters_commands_once(),
    );
}

fn flood_beside_a_real_master_applies_only_the_masters_commands_once() {
    let _guard = serial();
    let spec = PairSpec::new("flood-master", Law::demo_design(0.0), Link::Direct, 8.0);
    let (run, (report, t0, t1)) = run_pair(&spec, |live| {
        live.wait_engaged(1000);
        let t0 = wall_ns();
        let r = flood(live.session, live.slave_endpoint, false);
        (r, t0, wall_ns())
    });
    assert!(
        run.master_status.success(),
        "master exit {:?}",
        run.master_status
    );
    let (m, s) = (&run.m, &run.s);
    // Nothing hostile applied: every engaged state applies the master's command it echoes.
    let cmds: HashMap<u64, (CommandMode, f64)> = m
        .commands
        .iter()
        .map(|c| (c.msg.seq, (c.msg.mode, c.msg.f_sa.as_slice()[0])))
        .collect();
    for x in s.states.iter().filter(|x| x.msg.mode == SlaveMode::Engaged) {
        let (mode, f) = *cmds.get(&x.msg.applied_cmd_seq).unwrap_or_else(|| {
            panic!("applied seq {} is no master command", x.msg.applied_cmd_seq)
        });
        assert_eq!(mode, CommandMode::Engage);
        assert_eq!(x.msg.f_sa_applied.as_slice()[0], f);
    }
    // The flood knocked the slave into safe mode; the master faded, and re-engaged after it.
    assert!(run.slave["safe_entries"].as_u64().unwrap() >= 1);
    assert!(run.report.master_faults >= 1);
    assert!(
        m.ticks
            .iter()
            .any(|t| t.log_ns > t1 && t.msg.mode == teleop_protocol::MasterMode::Engaged),
        "no re-engage after the flood"
    );
    reconcile(&report, &run.slave, &rejection_events(s));
    let accepted = run.slave["commands_accepted"].as_u64().unwrap();
    assert!(accepted <= run.master["commands_sent"].as_u64().unwrap());
    eprintln!(
        "master: {} faults, {} engagements; flood from +{:.1} s for {:.1} s",
        run.report.master_faults,
        run.master["engagements"],
        (t0 as f64 - m.ticks[0].log_ns as f64) * 1e-9,
        (t1 - t0) as f64 * 1e-9
    );
}
