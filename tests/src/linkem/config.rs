//! The emulator's configuration: the TOML file format, its validation, and the typed result.
//!
//! `example.toml` beside this file shows every key with a comment (a test parses it):
//!
//! ```toml
//! listen = "udp/127.0.0.1:17447"    # where the client (e.g. the master site) connects
//! target = "udp/127.0.0.1:7447"     # where linkem forwards to (e.g. the slave site)
//! outages = [{ start_s = 5, duration_s = 2 }]   # seconds since start, both directions
//!
//! [a_to_b]                          # client -> target
//! delay_ms = 20
//! jitter_ms = 5
//! loss = 0.1                        # UDP only
//!
//! [b_to_a]                          # target -> client
//! delay_ms = 20
//! ```
//!
//! Every key is optional except `listen` and `target`; unknown keys are refused. Errors name
//! the offending key ([`LinkemError::Config`]).

use std::net::SocketAddr;
use std::time::Duration;

use serde::Deserialize;

use super::endpoint::{parse_socket_addr, Endpoint, Proto};
use super::error::{LinkemError, Result};
use super::jitter::JitterDist;
use super::loss::{GilbertElliott, LossModel};
use super::realtime::DEFAULT_PRIORITY;

/// Largest accepted delay or jitter, in milliseconds (one hour): keeps `Duration` arithmetic
/// far from overflow.
pub const MAX_DELAY_MS: f64 = 3_600_000.0;
/// Default queue limit in bytes.
pub const DEFAULT_QUEUE_BYTES: usize = 16 * 1024 * 1024;

/// What a TCP connection sees during an outage.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Serialize)]
#[serde(rename_all = "lowercase")]
pub enum OutageMode {
    /// Forwarding stops; data read meanwhile is held and delivered when the outage ends.
    #[default]
    Stall,
    /// Connections are cut and new ones closed at once until the outage ends.
    Reset,
}

/// One scheduled outage, in seconds since the emulator started.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct OutageWindow {
    /// Start of the window.
    pub start: Duration,
    /// Its length (> 0).
    pub duration: Duration,
}

/// The impairments of one direction.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct DirectionConfig {
    /// Fixed delay.
    pub delay_ms: f64,
    /// Jitter scale (half-width for uniform, σ for normal).
    pub jitter_ms: f64,
    /// Jitter distribution.
    pub jitter: JitterDist,
    /// Whether a packet may overtake its predecessor (UDP only).
    pub reorder: bool,
    /// Loss model (UDP only).
    pub loss: LossModel,
    /// Duplication probability (UDP only).
    pub duplicate: f64,
}

impl Default for DirectionConfig {
    fn default() -> Self {
        Self {
            delay_ms: 0.0,
            jitter_ms: 0.0,
            jitter: JitterDist::Uniform,
            reorder: false,
            loss: LossModel::NONE,
            duplicate: 0.0,
        }
    }
}

/// A validated configuration.
#[derive(Debug, Clone, PartialEq)]
pub struct LinkConfig {
    /// Where clients connect.
    pub listen: Endpoint,
    /// Where traffic is forwarded.
    pub target: Endpoint,
    /// Optional control port (loopback TCP).
    pub control: Option<SocketAddr>,
    /// TCP outage behaviour.
    pub outage_mode: OutageMode,
    /// Seed of the random draws; `None` takes one from the clock.
    pub seed: Option<u64>,
    /// Queue limit in bytes (UDP: per direction, tail drop; TCP: per connection and
    /// direction, back-pressure).
    pub queue_bytes: usize,
    /// Scheduled outages.
    pub outages: Vec<OutageWindow>,
    /// SCHED_FIFO priority of the timing-critical threads (0: normal scheduling).
    pub rt_priority: u8,
    /// How long before each release the primary releaser stops sleeping and spins.
    pub spin: Duration,
    /// Client → target.
    pub a_to_b: DirectionConfig,
    /// Target → client.
    pub b_to_a: DirectionConfig,
}

/// The file's schema before validation (every key optional so that CLI flags can fill in).
#[derive(Debug, Clone, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RawConfig {
    /// `listen`.
    pub listen: Option<String>,
    /// `target`.
    pub target: Option<String>,
    /// `control`.
    pub control: Option<String>,
    /// `outage_mode`.
    pub outage_mode: Option<String>,
    /// `seed`.
    pub seed: Option<u64>,
    /// `queue_bytes`.
    pub queue_bytes: Option<i64>,
    /// `rt_priority`.
    pub rt_priority: Option<i64>,
    /// `spin_us`.
    pub spin_us: Option<i64>,
    /// `outages`.
    #[serde(default)]
    pub outages: Vec<RawOutage>,
    /// `[a_to_b]`.
    #[serde(default)]
    pub a_to_b: RawDirection,
    /// `[b_to_a]`.
    #[serde(default)]
    pub b_to_a: RawDirection,
}

/// One `outages` entry before validation.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RawOutage {
    /// Seconds since start.
    pub start_s: f64,
    /// Length in seconds.
    pub duration_s: f64,
}

/// One direction's table before validation.
#[derive(Debug, Clone, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RawDirection {
    /// `delay_ms`.
    pub delay_ms: Option<f64>,
    /// `jitter_ms`.
    pub jitter_ms: Option<f64>,
    /// `jitter`.
    pub jitter: Option<String>,
    /// `reorder`.
    pub reorder: Option<bool>,
    /// `loss`.
    pub loss: Option<f64>,
    /// `duplicate`.
    pub duplicate: Option<f64>,
    /// `gilbert_elliott`.
    pub gilbert_elliott: Option<RawGilbertElliott>,
}

/// `gilbert_elliott` before validation.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RawGilbertElliott {
    /// Good → Bad transition probability.
    pub p_good_to_bad: f64,
    /// Bad → Good transition probability.
    pub p_bad_to_good: f64,
    /// Loss probability in Good (default 0).
    pub loss_good: Option<f64>,
    /// Loss probability in Bad (default 1).
    pub loss_bad: Option<f64>,
}

impl RawConfig {
    /// Parses TOML text; `origin` names it in errors.
    pub fn from_toml(origin: &str, text: &str) -> Result<Self> {
        toml::from_str(text).map_err(|e| LinkemError::ConfigFile {
            path: origin.to_owned(),
            reason: e.to_string(),
        })
    }

    /// Reads and parses a TOML file.
    pub fn from_file(path: &std::path::Path) -> Result<Self> {
        let origin = path.display().to_string();
        let text = std::fs::read_to_string(path).map_err(|e| LinkemError::ConfigFile {
            path: origin.clone(),
            reason: e.to_string(),
        })?;
        Self::from_toml(&origin, &text)
    }

    /// Checks every value and builds the typed configuration.
    pub fn validate(&self) -> Result<LinkConfig> {
        let listen = Endpoint::parse("listen", required("listen", &self.listen)?)?;
        let target = Endpoint::parse("target", required("target", &self.target)?)?;
        if listen.proto != target.proto {
            return Err(LinkemError::config(
                "target",
                format!("transport differs from listen ({listen} vs {target})"),
            ));
        }
        let tcp = listen.proto == Proto::Tcp;
        Ok(LinkConfig {
            listen,
            target,
            control: self.control.as_deref().map(parse_control).transpose()?,
            outage_mode: parse_outage_mode(self.outage_mode.as_deref())?,
            seed: self.seed,
            queue_bytes: parse_queue_bytes(self.queue_bytes)?,
            rt_priority: parse_rt_priority(self.rt_priority)?,
            spin: parse_spin_us(self.spin_us)?,
            outages: self
                .outages
                .iter()
                .enumerate()
                .map(|(i, w)| w.validate(i))
                .collect::<Result<_>>()?,
            a_to_b: self.a_to_b.validate("a_to_b", tcp)?,
            b_to_a: self.b_to_a.validate("b_to_a", tcp)?,
        })
    }
}

fn required<'a>(field: &str, value: &'a Option<String>) -> Result<&'a str> {
    value
        .as_deref()
        .ok_or_else(|| LinkemError::config(field, "missing (give it in the file or as a flag)"))
}

/// Parses the control address (`tcp/IP:PORT` or `IP:PORT`), which must be loopback: the port
/// has no authentication.
pub fn parse_control(text: &str) -> Result<SocketAddr> {
    let addr = match text.split_once('/') {
        Some(("tcp", rest)) => parse_socket_addr("control", rest)?,
        Some(_) => {
            return Err(LinkemError::config(
                "control",
                format!("`{text}`: the control port is TCP (tcp/IP:PORT or IP:PORT)"),
            ))
        }
        None => parse_socket_addr("control", text)?,
    };
    if !addr.ip().is_loopback() {
        return Err(LinkemError::config(
            "control",
            format!("{addr} is not a loopback address (the control port has no authentication)"),
        ));
    }
    Ok(addr)
}

fn parse_outage_mode(text: Option<&str>) -> Result<OutageMode> {
    match text {
        None | Some("stall") => Ok(OutageMode::Stall),
        Some("reset") => Ok(OutageMode::Reset),
        Some(other) => Err(LinkemError::config(
            "outage_mode",
            format!("`{other}`: expected \"stall\" or \"reset\""),
        )),
    }
}

fn parse_rt_priority(value: Option<i64>) -> Result<u8> {
    let v = value.unwrap_or(i64::from(DEFAULT_PRIORITY));
    match u8::try_from(v) {
        Ok(p) if p <= teleop_site::realtime::MAX_PRIORITY => Ok(p),
        _ => Err(LinkemError::config(
            "rt_priority",
            format!(
                "{v}: must be 0 (normal scheduling) or a SCHED_FIFO priority 1..={}",
                teleop_site::realtime::MAX_PRIORITY
            ),
        )),
    }
}

/// Longest spin margin accepted: a whole 1 kHz period.
const MAX_SPIN_US: i64 = 1000;

fn parse_spin_us(value: Option<i64>) -> Result<Duration> {
    let Some(v) = value else {
        return Ok(super::clock::DEFAULT_SPIN);
    };
    match u64::try_from(v) {
        Ok(us) if v <= MAX_SPIN_US => Ok(Duration::from_micros(us)),
        _ => Err(LinkemError::config(
            "spin_us",
            format!("{v}: must be 0..={MAX_SPIN_US} µs (0: sleep only)"),
        )),
    }
}

fn parse_queue_bytes(value: Option<i64>) -> Result<usize> {
    let Some(v) = value else {
        return Ok(DEFAULT_QUEUE_BYTES);
    };
    if v < 65_536 {
        return Err(LinkemError::config(
            "queue_bytes",
            format!("{v}: must be at least 65536 (one datagram)"),
        ));
    }
    usize::try_from(v)
        .map_err(|_| LinkemError::config("queue_bytes", format!("{v}: too large for this machine")))
}

impl RawOutage {
    fn validate(&self, index: usize) -> Result<OutageWindow> {
        let start_s = seconds(&format!("outages[{index}].start_s"), self.start_s, true)?;
        let duration_s = seconds(
            &format!("outages[{index}].duration_s"),
            self.duration_s,
            false,
        )?;
        Ok(OutageWindow {
            start: Duration::from_secs_f64(start_s),
            duration: Duration::from_secs_f64(duration_s),
        })
    }
}

/// A time in seconds: finite, at most [`MAX_DELAY_MS`], and `>= 0` (or `> 0`).
fn seconds(field: &str, v: f64, zero_ok: bool) -> Result<f64> {
    let ok = v.is_finite() && v * 1e3 <= MAX_DELAY_MS && (v > 0.0 || (zero_ok && v == 0.0));
    if ok {
        Ok(v)
    } else {
        let need = if zero_ok { ">= 0" } else { "> 0" };
        Err(LinkemError::config(
            field,
            format!(
                "{v}: must be finite, {need} and at most {} s",
                MAX_DELAY_MS / 1e3
            ),
        ))
    }
}

/// Checks a delay or jitter in milliseconds: finite, `0 ..= MAX_DELAY_MS`.
pub fn check_delay_ms(field: &str, v: f64) -> Result<f64> {
    if v.is_finite() && (0.0..=MAX_DELAY_MS).contains(&v) {
        Ok(v)
    } else {
        Err(LinkemError::config(
            field,
            format!("{v}: must be finite, >= 0 and at most {MAX_DELAY_MS} ms"),
        ))
    }
}

/// Checks a probability: finite, `0 ..= 1`.
pub fn check_probability(field: &str, v: f64) -> Result<f64> {
    if v.is_finite() && (0.0..=1.0).contains(&v) {
        Ok(v)
    } else {
        Err(LinkemError::config(
            field,
            format!("{v}: must be a probability in [0, 1]"),
        ))
    }
}

impl RawDirection {
    fn validate(&self, dir: &str, tcp: bool) -> Result<DirectionConfig> {
        let f = |key: &str| format!("{dir}.{key}");
        let jitter = match self.jitter.as_deref() {
            None => JitterDist::Uniform,
            Some(t) => JitterDist::parse(t).ok_or_else(|| {
                LinkemError::config(
                    f("jitter"),
                    format!("`{t}`: expected \"uniform\" or \"normal\""),
                )
            })?,
        };
        let loss = self.loss_model(dir)?;
        let config = DirectionConfig {
            delay_ms: check_delay_ms(&f("delay_ms"), self.delay_ms.unwrap_or(0.0))?,
            jitter_ms: check_delay_ms(&f("jitter_ms"), self.jitter_ms.unwrap_or(0.0))?,
            jitter,
            reorder: self.reorder.unwrap_or(false),
            loss,
            duplicate: check_probability(&f("duplicate"), self.duplicate.unwrap_or(0.0))?,
        };
        if tcp {
            check_tcp_direction(dir, &config)?;
        }
        Ok(config)
    }

    fn loss_model(&self, dir: &str) -> Result<LossModel> {
        let loss = check_probability(&format!("{dir}.loss"), self.loss.unwrap_or(0.0))?;
        let Some(ge) = &self.gilbert_elliott else {
            return Ok(LossModel::Bernoulli { p: loss });
        };
        if loss > 0.0 {
            return Err(LinkemError::config(
                format!("{dir}.loss"),
                format!("cannot be combined with {dir}.gilbert_elliott (choose one loss model)"),
            ));
        }
        let f = |key: &str| format!("{dir}.gilbert_elliott.{key}");
        Ok(LossModel::gilbert_elliott(GilbertElliott {
            p_good_to_bad: check_probability(&f("p_good_to_bad"), ge.p_good_to_bad)?,
            p_bad_to_good: check_probability(&f("p_bad_to_good"), ge.p_bad_to_good)?,
            loss_good: check_probability(&f("loss_good"), ge.loss_good.unwrap_or(0.0))?,
            loss_bad: check_probability(&f("loss_bad"), ge.loss_bad.unwrap_or(1.0))?,
        }))
    }
}

/// TCP is a byte stream: losing, duplicating or reordering chunks of it would corrupt the
/// stream rather than emulate a link, so those settings are refused instead of ignored.
pub fn check_tcp_direction(dir: &str, config: &DirectionConfig) -> Result<()> {
    let refuse = |key: &str| {
        Err(LinkemError::config(
            format!("{dir}.{key}"),
            "not supported on a TCP link (only delay, jitter and outages apply to a byte stream)",
        ))
    };
    if !config.loss.is_lossless() {
        return refuse(match config.loss {
            LossModel::Bernoulli { .. } => "loss",
            LossModel::GilbertElliott { .. } => "gilbert_elliott",
        });
    }
    if config.duplicate > 0.0 {
        return refuse("duplicate");
    }
    if config.reorder {
        return refuse("reorder");
    }
    Ok(())
}
