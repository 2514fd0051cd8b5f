//! The live view (`--live ADDR`): a Foxglove WebSocket server (the `foxglove` crate, the
//! Foxglove SDK) serving a running site to Foxglove, or to any client of the Foxglove
//! WebSocket protocol.
//!
//! **What it serves.** One raw channel per topic of the session, named and typed as the
//! recording's (`teleop/<session>/cmd`, …, `ros2msg` schemas, `cdr`), carrying the very bytes
//! the recorder writes — the same records, through the same encoder — so a panel shows what
//! the MCAP will hold — at most `--live-rate-hz` messages a second per topic (every event), a
//! downsampling that costs the view a tenth of serving all 3000 a second (measured: 10 % of a
//! core for all, BENCHMARKS.md "The live view's cost"); and the site's plot channel ([`crate::live_plot`]: `/live/master` or
//! `/live/slave`, JSON, downsampled to `--live-rate-hz`), which Foxglove's Plot and State
//! panels read without configuration (`deploy/foxglove/teleop-layout.json`).
//!
//! **Never in the loop's way.** The site hands every record it records to a [`Tap`] — the
//! recorder's lock-free path ([`RecorderHandle::with_tap`]; without `--record`, a tap-only
//! handle): a bounded queue whose push never blocks or allocates. This module's thread drains
//! it, encodes and logs to the server, whose own (tokio) threads send to the clients. A tap
//! the thread cannot keep up with drops records (counted: `live.dropped`); a slow client's
//! backlog is the SDK's, bounded by [`CLIENT_BACKLOG`], and drops there too — neither ever
//! delays a tick.

use std::net::SocketAddr;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{mpsc, Arc};
use std::time::Duration;

use foxglove::{ChannelBuilder, Context, PartialMetadata, RawChannel, Schema, WebSocketServer};
use serde::Serialize;
use teleop_protocol::recorder::{RecorderHandle, Tap, SCHEMAS};
use teleop_protocol::schema::{MESSAGE_ENCODING, SCHEMA_ENCODING};
use teleop_protocol::{SessionName, Topic, MAX_ENCODED_LEN};

use crate::error::{Result, SiteError};
use crate::live_plot::{LivePlot, MASTER_SCHEMA, MASTER_TOPIC, SLAVE_SCHEMA, SLAVE_TOPIC};
use crate::tap_thread::TapThread;

/// Records the tap holds for the live thread: 8 s of a 1 kHz site's ~4 records per tick.
pub const TAP_CAPACITY: usize = 32_768;

/// Messages the SDK queues per client before it drops (a stalled client's backlog).
pub const CLIENT_BACKLOG: usize = 4096;

/// How long the live thread sleeps when the tap is empty: the view is at most 5 ms behind, and
/// the thread wakes 200 times a second rather than the loop's 1000 (a screen refreshes at 60).
const IDLE: Duration = Duration::from_millis(5);

/// The live view's flags, one definition flattened into both sites' command lines.
#[derive(clap::Args, Clone, Copy, Debug, PartialEq)]
pub struct LiveArgs {
    /// Serve a live view of this site on IP:PORT: a Foxglove WebSocket (in Foxglove, "Open
    /// connection" → ws://IP:PORT; `deploy/foxglove/teleop-layout.json` has the plots). It
    /// serves the session's messages as the recording holds them and a downsampled plot
    /// channel; it never delays the loop (a slow viewer loses samples at its end; the view's
    /// own drops are counted in the summary). Off by default. See the README, "Watching a
    /// session".
    #[arg(long, value_name = "IP:PORT")]
    pub live: Option<SocketAddr>,

    /// Messages per second on the plot channel (/live/master or /live/slave) — served live
    /// and written into the recording, so the layout plots both — and at most on each raw
    /// topic of the live view (events are all served); the recording has every message.
    #[arg(long, value_name = "HZ", default_value_t = 100.0)]
    pub live_rate_hz: f64,
}

impl Default for LiveArgs {
    /// Off, as with no flag.
    fn default() -> Self {
        Self {
            live: None,
            live_rate_hz: 100.0,
        }
    }
}

impl LiveArgs {
    /// The view's configuration for a site (`master`, with its scalings), or `None` without
    /// `--live`; a bad rate names the flag.
    pub fn config(
        &self,
        session: SessionName,
        master: bool,
        n_p: f64,
        n_f: f64,
    ) -> Result<Option<LiveConfig>> {
        let rate_hz = self.plot_rate_hz()?;
        let Some(addr) = self.live else {
            return Ok(None);
        };
        Ok(Some(LiveConfig {
            addr,
            session,
            master,
            rate_hz,
            n_p,
            n_f,
        }))
    }

    /// The plot channel's rate (`--live-rate-hz`), checked: the live view's and the
    /// recording's.
    pub fn plot_rate_hz(&self) -> Result<f64> {
        let r = self.live_rate_hz;
        if !(r.is_finite() && r > 0.0 && r <= 1000.0) {
            return Err(SiteError::config(
                "--live-rate-hz",
                format!("{r}: must be above 0 and at most 1000 (the loop's own rate)"),
            ));
        }
        Ok(r)
    }

    /// The flags that give these values (for a site the demo starts).
    pub fn to_argv(&self) -> Vec<String> {
        let mut v = Vec::new();
        if let Some(a) = self.live {
            v.extend(["--live".to_owned(), a.to_string()]);
            v.extend(["--live-rate-hz".to_owned(), self.live_rate_hz.to_string()]);
        }
        v
    }
}

/// What the live view needs to know about its site.
#[derive(Clone, Copy, Debug)]
pub struct LiveConfig {
    /// Where to listen (a WebSocket on `ws://ADDR`).
    pub addr: SocketAddr,
    /// The session (the raw channels' names).
    pub session: SessionName,
    /// `true` on the master (plots `/live/master`), `false` on the slave (`/live/slave`).
    pub master: bool,
    /// Plot messages per second.
    pub rate_hz: f64,
    /// Motion and force scaling (the master's plot of n_p·x_s and n_f·f_e).
    pub n_p: f64,
    /// See `n_p`.
    pub n_f: f64,
}

/// What the live view did, for the site's summary.
#[derive(Clone, Copy, Debug, Default, Serialize)]
pub struct LiveCounts {
    /// The port it listened on.
    pub port: u16,
    /// Records served on the raw channels (at most `--live-rate-hz` per topic).
    pub records: u64,
    /// Plot messages served.
    pub plots: u64,
    /// Records the tap dropped (the live thread fell behind the loop).
    pub dropped: u64,
    /// Most clients connected at once (sampled by the live thread).
    pub clients_max: usize,
}

/// The running live view. See the module documentation.
#[derive(Debug)]
pub struct LiveServer {
    inner: TapThread<LiveCounts>,
    port: u16,
}

/// The server and its channels, owned by the live thread.
struct Channels {
    raw: [Arc<RawChannel>; 4],
    plot: Arc<RawChannel>,
}

fn sdk_err(what: &str, e: impl std::fmt::Display) -> SiteError {
    SiteError::config("--live", format!("{what}: {e}"))
}

fn channels(ctx: &Arc<Context>, cfg: &LiveConfig) -> Result<Channels> {
    let raw_channel = |topic: Topic| {
        let (name, text) = SCHEMAS[topic.index()];
        ChannelBuilder::new(topic.key(&cfg.session))
            .message_encoding(MESSAGE_ENCODING)
            .schema(Schema::new(name, SCHEMA_ENCODING, text.as_bytes()))
            .context(ctx)
            .build_raw()
            .map_err(|e| sdk_err("declaring a channel", e))
    };
    let [c, s, m, e] = Topic::ALL;
    let raw = [
        raw_channel(c)?,
        raw_channel(s)?,
        raw_channel(m)?,
        raw_channel(e)?,
    ];
    let (topic, schema) = if cfg.master {
        (MASTER_TOPIC, MASTER_SCHEMA)
    } else {
        (SLAVE_TOPIC, SLAVE_SCHEMA)
    };
    let plot = ChannelBuilder::new(topic)
        .message_encoding("json")
        .schema(Schema::new(topic, "jsonschema", schema.as_bytes()))
        .context(ctx)
        .build_raw()
        .map_err(|e| sdk_err("declaring the plot channel", e))?;
    Ok(Channels { raw, plot })
}

impl LiveServer {
    /// Starts the server on `cfg.addr` (an error names the address when it cannot listen
    /// there) and its thread.
    pub fn start(cfg: LiveConfig) -> Result<Self> {
        let (ready_tx, ready_rx) = mpsc::sync_channel(1);
        let inner = TapThread::spawn("teleop-live", TAP_CAPACITY, move |tap, stop| {
            serve(&cfg, tap, stop, &ready_tx)
        })
        .map_err(|e| sdk_err("starting the live thread", e))?;
        match ready_rx.recv() {
            Ok(Ok(port)) => Ok(Self { inner, port }),
            // The thread has returned after reporting the error (dropping `inner` joins it).
            Ok(Err(e)) => Err(e),
            Err(_) => Err(sdk_err("starting the live view", "its thread ended")),
        }
    }

    /// The view `cfg` asks for (none without `--live`), started and announced on stderr.
    pub fn start_announced(cfg: Option<LiveConfig>) -> Result<Option<Self>> {
        let Some(cfg) = cfg else {
            return Ok(None);
        };
        let server = Self::start(cfg)?;
        let topic = if cfg.master {
            MASTER_TOPIC
        } else {
            SLAVE_TOPIC
        };
        eprintln!(
            "{}: live view on ws://{}:{} (Foxglove: Open connection; plots on {topic})",
            site_name(&cfg),
            cfg.addr.ip(),
            server.port()
        );
        Ok(Some(server))
    }

    /// The port it listens on.
    pub fn port(&self) -> u16 {
        self.port
    }

    /// `handle` (the recorder's) also feeding this view, or a tap-only handle without one.
    pub fn feed(&self, handle: Option<RecorderHandle>) -> RecorderHandle {
        self.inner.feed(handle)
    }

    /// Where a site's records go: the recorder's `handle`, also feeding `live` when there is
    /// one (the recorder's lock-free path; see the module documentation).
    pub fn feed_opt(live: Option<&Self>, handle: Option<RecorderHandle>) -> Option<RecorderHandle> {
        TapThread::feed_opt(live.map(|l| &l.inner), handle)
    }

    /// Serves what is left in the tap, stops the server and returns the counts.
    pub fn finish(self) -> LiveCounts {
        let (counts, dropped) = self.inner.finish();
        LiveCounts { dropped, ..counts }
    }
}

/// The live thread: starts the server (reporting the port or the error), then drains the tap
/// into the channels until stopped.
fn serve(
    cfg: &LiveConfig,
    tap: &Tap,
    stop: &AtomicBool,
    ready: &mpsc::SyncSender<Result<u16>>,
) -> LiveCounts {
    let ctx = Context::new();
    let started = WebSocketServer::new()
        .name(format!("teleop {} {}", site_name(cfg), cfg.session))
        .bind(cfg.addr.ip().to_string(), cfg.addr.port())
        .message_backlog_size(CLIENT_BACKLOG)
        .context(&ctx)
        .start_blocking()
        .map_err(|e| sdk_err(&format!("listening on ws://{}", cfg.addr), e))
        .and_then(|server| Ok((channels(&ctx, cfg)?, server)));
    let (chans, server) = match started {
        Ok(v) => v,
        Err(e) => {
            let _ = ready.send(Err(e)); // the starter waits for exactly this
            return LiveCounts::default();
        }
    };
    let mut counts = LiveCounts {
        port: server.port(),
        ..LiveCounts::default()
    };
    let _ = ready.send(Ok(counts.port)); // the starter waits for it and only then returns
    let mut plot = if cfg.master {
        LivePlot::master(cfg.rate_hz, cfg.n_p, cfg.n_f)
    } else {
        LivePlot::slave(cfg.rate_hz)
    };
    let mut buf = Vec::with_capacity(MAX_ENCODED_LEN);
    let interval_ns = (1e9 / cfg.rate_hz) as u64;
    let mut due_ns = [0u64; 4];
    loop {
        // Read the flag before draining: records pushed before the stop are all served.
        let stopping = stop.load(Ordering::Acquire);
        while let Some(r) = tap.pop() {
            let i = r.message.topic().index();
            // Each topic at most at the rate (by log time); events all.
            if i == Topic::Events.index() || r.log_time_ns >= due_ns[i] {
                due_ns[i] = r.log_time_ns.saturating_add(interval_ns);
                r.message.encode_into(&mut buf);
                let meta = PartialMetadata {
                    log_time: Some(r.log_time_ns),
                };
                chans.raw[i].log_with_meta(&buf, meta);
                counts.records += 1;
            }
            if let Some((t_ns, msg)) = plot.on_record(&r) {
                // Plain numbers, strings and vectors: serde_json cannot fail on them.
                let text = serde_json::to_vec(&msg).unwrap_or_default();
                let meta = PartialMetadata {
                    log_time: Some(t_ns),
                };
                chans.plot.log_with_meta(&text, meta);
                counts.plots += 1;
            }
        }
        counts.clients_max = counts.clients_max.max(server.client_count());
        if stopping {
            break;
        }
        std::thread::sleep(IDLE);
    }
    // The shutdown handle completes in the SDK's runtime; nothing is left to wait for.
    drop(server.stop());
    counts
}

fn site_name(cfg: &LiveConfig) -> &'static str {
    if cfg.master {
        "master"
    } else {
        "slave"
    }
}
