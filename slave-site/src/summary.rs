//! The JSON summary `slave-site` prints on exit.

use std::collections::BTreeMap;

use serde::Serialize;
use teleop_site::cpu_latency::CpuLatency;
use teleop_site::histogram::Quantiles;
use teleop_site::playout::PlayoutSummary;
use teleop_site::{LoopTiming, Scheduling};

/// Counts and timing of a run. `rejected` has one entry per reason (see `validate`).
#[derive(Clone, Debug, Serialize)]
pub struct Summary {
    /// `"slave"`.
    pub site: &'static str,
    /// Session name.
    pub session: String,
    /// Why the run ended: `duration`, `stopped` (signal or stdin) or `device`.
    pub ended_by: &'static str,
    /// Loop run time, s.
    pub duration_s: f64,
    /// Payloads received on the command topic.
    pub commands_received: u64,
    /// Commands that passed validation.
    pub commands_accepted: u64,
    /// Engage commands applied to the actuator.
    pub commands_applied: u64,
    /// Rejections per reason.
    pub rejected: BTreeMap<&'static str, u64>,
    /// Sum of `rejected`.
    pub rejected_total: u64,
    /// Watchdog trips.
    pub watchdog_trips: u64,
    /// Entries into safe mode (any cause).
    pub safe_entries: u64,
    /// States published.
    pub states_sent: u64,
    /// States whose publication failed.
    pub state_publish_failures: u64,
    /// The loop's timing: periods, their error, deadline misses (the schema the master's
    /// summary shares; see `teleop_site::ticker`).
    pub loop_timing: LoopTiming,
    /// Time spent in Zenoh's `put` of the state, µs.
    pub state_put_us: Quantiles,
    /// Time from wake-up to the end of the tick's work, µs.
    pub tick_work_us: Quantiles,
    /// Records written and dropped by the recorder (absent without `--record`).
    pub recorder: Option<RecorderSummary>,
    /// Events that did not fit the log queue (still recorded).
    pub events_not_logged: u64,
    /// Times the master's liveliness token appeared.
    pub peer_appearances: u64,
    /// Times the master's liveliness token disappeared.
    pub peer_disappearances: u64,
    /// Mode at the end: `idle`, `engaged` or `safe`.
    pub final_mode: &'static str,
    /// How the loop thread was scheduled (`--rt-priority`).
    pub scheduling: Scheduling,
    /// The CPU latency request held while the loop ran (`--cpu-latency-us`).
    pub cpu_latency: CpuLatency,
    /// The playout buffer's counts (`--playout-ms`; null when off).
    pub playout: Option<PlayoutSummary>,
    /// The device link's counts (`--device udp`; null with the simulated device).
    pub device_link: Option<teleop_site::device_udp::DeviceLinkCounts>,
    /// The ROS 2 robot link's counts (`--device ros2`; null with another device).
    pub robot: Option<teleop_site::ros2_robot::RobotLinkCounts>,
    /// The live view's counts (`--live`; null without).
    pub live: Option<teleop_site::live::LiveCounts>,
    /// The ROS 2 mirror's counts (`--ros2`; null without).
    pub ros2: Option<teleop_site::ros2_mirror::Ros2Counts>,
}

/// The recorder's counts.
#[derive(Clone, Copy, Debug, Serialize)]
pub struct RecorderSummary {
    /// Records written.
    pub written: u64,
    /// Records dropped (queue full).
    pub dropped: u64,
}
