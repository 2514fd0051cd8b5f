//! The slave site's run: start-up, the real-time loop, a clean stop and the summary.
//!
//! Threads: the loop (this thread); Zenoh's threads, on which the command callback validates
//! and stores into the inbox's slots and the liveliness callback flips the peer flag; the
//! recorder's writer; the event logger. After start-up the loop never allocates, locks or
//! blocks on I/O with one exception it cannot avoid: publishing the state is a Zenoh `put`
//! (`CongestionControl::Drop`, so it never waits for queue room), whose internals copy the
//! payload and hand it to Zenoh's transmission pipeline; the time it takes is measured and
//! reported (`state_put_us` in the summary).

use std::sync::Arc;
use std::time::Instant;

use anyhow::Context as _;
use teleop_protocol::recorder::RecorderHandle;
use teleop_protocol::{
    EventKind, FaultCode, Recorder, RecorderConfig, RecordingMetadata, SiteName, Topic,
};
use teleop_site::cpu_latency::CpuLatency;
use teleop_site::events::{EventLogger, EventSink};
use teleop_site::histogram::Histogram;
use teleop_site::live::LiveServer;
use teleop_site::live_plot::LivePlot;
use teleop_site::playout::PlayoutSummary;
use teleop_site::qos::TopicPublisher;
use teleop_site::ros2_mirror::Ros2Mirror;
use teleop_site::zenoh::pubsub::Subscriber;
use teleop_site::zenoh::Session;
use teleop_site::{clock, session, PeerWatch, RtGuard, Scheduling, Shutdown, Ticker};

use crate::cli::{Cli, SlaveConfig};
use crate::device::{SimSlave, SlaveDevice};
use crate::device_ros2::Ros2Slave;
use crate::device_udp::UdpSlave;
use crate::inbox::{self, Inbox};
use crate::safety::{Safety, SafetyConfig};
use crate::summary::{RecorderSummary, Summary};
use crate::tick::{mode_name, LoopParams, SlaveLoop};
use crate::validate::{CommandValidator, Limits};
use teleop_site::device_udp::{DeviceChoice, DeviceLinkCounts};

/// Runs `slave-site` to the end: the whole program behind `main`.
pub fn run(cli: Cli) -> anyhow::Result<()> {
    let config = SlaveConfig::from_cli(cli)?;
    let shutdown = Shutdown::install()?;
    if config.cli.stop_on_stdin_eof {
        shutdown.stop_on_stdin_eof()?;
    }
    clock::init();
    let site = Site::start(&config)?;
    let summary = site.run(&config, &shutdown)?;
    let json = serde_json::to_string_pretty(&summary).context("formatting the summary")?;
    if let Some(path) = &config.cli.summary {
        std::fs::write(path, &json)
            .with_context(|| format!("writing the summary to {}", path.display()))?;
    }
    println!("{json}");
    Ok(())
}

fn site_name(name: &str) -> anyhow::Result<SiteName> {
    Ok(name.parse()?)
}

fn metadata(config: &SlaveConfig) -> RecordingMetadata {
    let mut extra = std::collections::BTreeMap::new();
    extra.insert("site".into(), "slave".into());
    if let Some(s) = &config.scenario {
        extra.insert("scenario".into(), toml::to_string(s).unwrap_or_default());
    }
    extra.insert("device".into(), config.device.choice.to_string());
    RecordingMetadata {
        controller_hash: String::new(),
        configuration: std::env::args().collect::<Vec<_>>().join(" "),
        host: std::fs::read_to_string("/etc/hostname")
            .map(|h| h.trim().to_owned())
            .unwrap_or_default(),
        versions: format!("slave-site {}", env!("CARGO_PKG_VERSION")),
        extra,
    }
}

/// Everything the site opened, in the order it is closed.
struct Site {
    subscriber: Subscriber<()>,
    inbox: Arc<Inbox>,
    state_pub: TopicPublisher,
    peer: PeerWatch,
    events: EventSink,
    logger: EventLogger,
    recorder: Option<Recorder>,
    /// Where the site's records go: the recorder's queue, and with `--live` the live view's.
    handle: Option<RecorderHandle>,
    live: Option<LiveServer>,
    ros2: Option<Ros2Mirror>,
    session: Session,
}

impl Site {
    fn start(config: &SlaveConfig) -> anyhow::Result<Self> {
        let common = &config.cli.common;
        let name = common.session;
        let session = session::open(common)?;
        let recorder = match &common.record {
            None => None,
            Some(path) => {
                // The plot channel the live view serves, recorded too (the layout opens it).
                let plots = Box::new(LivePlot::slave(config.cli.live.plot_rate_hz()?));
                let meta = metadata(config);
                let config = RecorderConfig::default();
                Some(
                    Recorder::create_with_plots(path, &name, &meta, config, plots)
                        .with_context(|| format!("--record {}", path.display()))?,
                )
            }
        };
        let live = LiveServer::start_announced(config.cli.live.config(name, false, 1.0, 1.0)?)?;
        let handle = LiveServer::feed_opt(live.as_ref(), recorder.as_ref().map(Recorder::handle));
        let ros2 = Ros2Mirror::start_opt(
            &session,
            common.ros2,
            &name,
            "slave",
            &[Topic::State, Topic::Events],
        )?;
        let handle = Ros2Mirror::feed_opt(ros2.as_ref(), handle);
        let (me, master) = (site_name("slave")?, site_name("master")?);
        let peer = PeerWatch::start(&session, &name, &me, &master)?;
        let events = EventSink::new(name, me, handle.clone());
        let logger = EventLogger::start(
            &events,
            Some(TopicPublisher::declare(&session, &name, Topic::Events)?),
        )?;
        let state_pub = TopicPublisher::declare(&session, &name, Topic::State)?;
        let inbox = Arc::new(Inbox::default());
        let validator = CommandValidator::new(Limits {
            session: name,
            axes: common.axes,
            force_limit_n: config.cli.force_limit_n,
            sequence_reset_ns: config.watchdog_ns,
        });
        let subscriber = inbox::subscribe(
            &session,
            &name,
            validator,
            Arc::clone(&inbox),
            handle.clone(),
            events.clone(),
        )?;
        Ok(Self {
            subscriber,
            inbox,
            state_pub,
            peer,
            events,
            logger,
            recorder,
            handle,
            live,
            ros2,
            session,
        })
    }

    /// Runs the loop on the configured device.
    fn run(self, config: &SlaveConfig, shutdown: &Shutdown) -> anyhow::Result<Summary> {
        let common = &config.cli.common;
        match (config.device.choice, &config.scenario) {
            (DeviceChoice::Udp(bind), _) => {
                let device =
                    UdpSlave::start(bind, config.device.map.clone(), config.device.timeout_ns)?;
                eprintln!(
                    "slave-site: waiting for the device's readings on udp:{bind} (docs/device-link.md)"
                );
                self.run_with(device, config, shutdown)
            }
            (DeviceChoice::Ros2, _) => {
                // `DeviceArgs::checked` reads the file for `ros2` (or fails naming the flag).
                let robot = config.device.robot.clone().ok_or_else(|| {
                    teleop_site::SiteError::config(
                        "--device-config",
                        "--device ros2 needs the robot's file",
                    )
                })?;
                let domain = robot.domain_id;
                let device = Ros2Slave::start(robot, &self.session, config.device.timeout_ns)?;
                eprintln!(
                    "slave-site: waiting for the robot's joint states (--device ros2, domain {domain})"
                );
                self.run_with(device, config, shutdown)
            }
            (DeviceChoice::Sim, Some(s)) => {
                let device = SimSlave::for_scenario(
                    s,
                    common.axes,
                    common.ts_s,
                    config.cli.substeps as usize,
                );
                self.run_with(device, config, shutdown)
            }
            (DeviceChoice::Sim, None) => Err(teleop_site::SiteError::config(
                "--scenario",
                "the simulated device needs a scenario",
            )
            .into()),
        }
    }

    fn run_with<D: SlaveDevice>(
        mut self,
        device: D,
        config: &SlaveConfig,
        shutdown: &Shutdown,
    ) -> anyhow::Result<Summary> {
        let common = &config.cli.common;
        let params = LoopParams {
            session: common.session,
            axes: common.axes,
            ts_s: common.ts_s,
            max_age_ns: config.max_age_ns,
            playout_margin_ns: common.playout_ms.margin_ns(),
            safety: SafetyConfig {
                watchdog_ns: config.watchdog_ns,
                ramp_ns: config.ramp_ns,
            },
        };
        let mut lp = SlaveLoop::new(params, device, &self.inbox, &self.events, Some(&self.peer))?;
        let recorder = self.handle.clone();
        let mut stats = LoopStats::new();
        self.events.emit(
            clock::now_ns(),
            EventKind::Transition,
            FaultCode::None,
            format_args!("started: idle, waiting for an engage command"),
        );
        // Every helper thread exists by now (they must not inherit the real-time policy).
        let rt = RtGuard::enter("slave-site", common.realtime());
        stats.scheduling = rt.scheduling().clone();
        stats.cpu_latency = rt.cpu_latency().clone();
        let mut ticker = Ticker::new(common.period());
        let started = Instant::now();
        let ended_by = loop {
            let tick = ticker.wait();
            if shutdown.requested() {
                break "stopped";
            }
            if config.duration.is_some_and(|d| tick.woke_at - started >= d) {
                break "duration";
            }
            // The tick's time is its deadline (see `tick`); the recording logs the send time.
            let state = lp.step(tick.index, clock::instant_ns(tick.deadline));
            let before = Instant::now();
            let sent = self.state_pub.put(&state);
            let after = Instant::now();
            stats.put.record(after - before);
            match sent {
                Ok(()) => stats.states_sent += 1,
                Err(_) => stats.put_failures += 1,
            }
            if let Some(r) = &recorder {
                r.push(clock::instant_ns(after), state);
            }
            stats.work.record(tick.woke_at.elapsed());
        };
        let duration_s = started.elapsed().as_secs_f64();
        drop(rt);
        lp.stop();
        let safety = lp.safety().clone();
        stats.playout = lp.playout();
        stats.device_link = lp.device().link_counts();
        stats.robot = lp.device().robot_counts();
        drop(lp);
        let name = common.session.to_string();
        self.finish(&name, ended_by, duration_s, &ticker, &safety, stats)
    }

    fn finish(
        self,
        session: &str,
        ended_by: &'static str,
        duration_s: f64,
        ticker: &Ticker,
        safety: &Safety,
        stats: LoopStats,
    ) -> anyhow::Result<Summary> {
        // No more commands: then drain the events, then close the recording.
        drop(self.subscriber);
        self.events.emit(
            clock::now_ns(),
            EventKind::Transition,
            FaultCode::None,
            format_args!("stopping ({ended_by}) in mode {}", mode_name(safety.mode())),
        );
        self.logger.finish();
        let live = self.live.map(LiveServer::finish);
        let ros2 = self.ros2.map(Ros2Mirror::finish);
        let recorder = match self.recorder {
            None => None,
            Some(r) => {
                let s = r.finish().context("finishing the recording")?;
                Some(RecorderSummary {
                    written: s.written,
                    dropped: s.dropped,
                })
            }
        };
        let rejected: std::collections::BTreeMap<_, _> =
            self.inbox.rejected_by_reason().into_iter().collect();
        let summary = Summary {
            site: "slave",
            session: session.to_owned(),
            ended_by,
            duration_s,
            commands_received: load(&self.inbox.received),
            commands_accepted: load(&self.inbox.accepted),
            commands_applied: safety.commands_applied(),
            rejected_total: self.inbox.rejected_total(),
            rejected,
            watchdog_trips: safety.watchdog_trips(),
            safe_entries: safety.safe_entries(),
            states_sent: stats.states_sent,
            state_publish_failures: stats.put_failures,
            loop_timing: ticker.timing(),
            state_put_us: stats.put.quantiles_us(),
            tick_work_us: stats.work.quantiles_us(),
            recorder,
            events_not_logged: self.events.dropped(),
            peer_appearances: self.peer.appearances(),
            peer_disappearances: self.peer.disappearances(),
            final_mode: mode_name(safety.mode()),
            scheduling: stats.scheduling,
            cpu_latency: stats.cpu_latency,
            playout: stats.playout,
            device_link: stats.device_link,
            robot: stats.robot,
            live,
            ros2,
        };
        drop(self.peer);
        drop(self.state_pub);
        teleop_site::session::close_bounded(self.session, "slave-site")?;
        Ok(summary)
    }
}

fn load(a: &std::sync::atomic::AtomicU64) -> u64 {
    a.load(std::sync::atomic::Ordering::Relaxed)
}

/// Counters and histograms the loop keeps (allocated before it starts).
struct LoopStats {
    states_sent: u64,
    put_failures: u64,
    put: Histogram,
    work: Histogram,
    scheduling: Scheduling,
    cpu_latency: CpuLatency,
    playout: Option<PlayoutSummary>,
    device_link: Option<DeviceLinkCounts>,
    robot: Option<teleop_site::ros2_robot::RobotLinkCounts>,
}

impl LoopStats {
    fn new() -> Self {
        Self {
            states_sent: 0,
            put_failures: 0,
            put: Histogram::new(),
            work: Histogram::new(),
            scheduling: Scheduling::Normal,
            cpu_latency: CpuLatency::NotRequested,
            playout: None,
            device_link: None,
            robot: None,
        }
    }
}
