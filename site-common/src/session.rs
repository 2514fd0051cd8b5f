//! Opening a site's one Zenoh session from the common flags.
//!
//! The configuration is the `--config` file, or the embedded `deploy/peer-loopback.json5` (peer
//! mode, multicast scouting and gossip off, no endpoint of its own); `--listen` and `--connect`
//! replace its endpoint lists when given; `--no-multicast-scouting` forces multicast scouting
//! off. Endpoints are checked before Zenoh sees them, so a malformed one is a usage error that
//! names the flag. In peer mode an unreachable `--connect` endpoint is not an error: Zenoh keeps
//! retrying in the background (every 100 ms to 1 s with the default config), so either site may
//! start first. A `--listen` endpoint that cannot be bound fails [`open`], naming the endpoint and
//! the operating system's reason.

use std::net::{TcpListener, ToSocketAddrs, UdpSocket};
use std::str::FromStr;

use zenoh::config::EndPoint;
use zenoh::{Config, Session, Wait};

use crate::args::CommonArgs;
use crate::error::{Result, SiteError};

/// The default Zenoh configuration, `deploy/peer-loopback.json5`.
pub const DEFAULT_CONFIG_JSON5: &str = include_str!("../../deploy/peer-loopback.json5");

/// Checks each endpoint of `flag` and returns them as a JSON array.
fn endpoints_json(flag: &str, endpoints: &[String]) -> Result<String> {
    for e in endpoints {
        EndPoint::from_str(e).map_err(|err| {
            SiteError::config(flag, format!("{e:?} is not a Zenoh endpoint: {err}"))
        })?;
    }
    serde_json::to_string(endpoints).map_err(|e| SiteError::config(flag, e.to_string()))
}

/// The Zenoh configuration the flags describe (without opening anything).
pub fn config(args: &CommonArgs) -> Result<Config> {
    args.validate()?;
    let mut config = match &args.config {
        None => Config::from_json5(DEFAULT_CONFIG_JSON5)
            .map_err(|e| SiteError::config("--config", format!("embedded default: {e}")))?,
        Some(path) => {
            let text = std::fs::read_to_string(path).map_err(|e| {
                SiteError::config("--config", format!("cannot read {}: {e}", path.display()))
            })?;
            Config::from_json5(&text)
                .map_err(|e| SiteError::config("--config", format!("{}: {e}", path.display())))?
        }
    };
    let insert = |config: &mut Config, flag: &str, key: &str, value: &str| {
        config
            .insert_json5(key, value)
            .map_err(|e| SiteError::config(flag, format!("{key} = {value}: {e}")))
    };
    if !args.listen.is_empty() {
        let v = endpoints_json("--listen", &args.listen)?;
        insert(&mut config, "--listen", "listen/endpoints", &v)?;
    }
    if !args.connect.is_empty() {
        let v = endpoints_json("--connect", &args.connect)?;
        insert(&mut config, "--connect", "connect/endpoints", &v)?;
    }
    if args.no_multicast_scouting {
        insert(
            &mut config,
            "--no-multicast-scouting",
            "scouting/multicast/enabled",
            "false",
        )?;
    }
    Ok(config)
}

/// Opens the site's Zenoh session. Errors name the flag of a bad value, or the listen endpoint
/// that could not be bound and why.
pub fn open(args: &CommonArgs) -> Result<Session> {
    let config = config(args)?;
    zenoh::open(config).wait().map_err(|e| {
        listen_failure(&args.listen).unwrap_or_else(|| {
            SiteError::zenoh(
                format!(
                    "opening the session (listen {:?}, connect {:?})",
                    args.listen, args.connect
                ),
                e,
            )
        })
    })
}

/// After a failed open: the first `--listen` endpoint that the operating system refuses to
/// bind, with its reason (Zenoh's own message does not always say which endpoint failed).
fn listen_failure(listen: &[String]) -> Option<SiteError> {
    listen.iter().find_map(|e| {
        let reason = bind_check(e)?;
        Some(SiteError::Endpoint {
            role: "listen",
            endpoint: e.clone(),
            reason,
        })
    })
}

/// Tries to bind `endpoint` (tcp, tls: TCP; udp: UDP) and returns why it failed, if it did.
fn bind_check(endpoint: &str) -> Option<String> {
    let ep = EndPoint::from_str(endpoint).ok()?;
    let addr = ep.address();
    let addrs: Vec<_> = match addr.as_str().to_socket_addrs() {
        Ok(a) => a.collect(),
        Err(e) => return Some(format!("cannot resolve {}: {e}", addr.as_str())),
    };
    let first = addrs.first()?;
    let result = match ep.protocol().as_str() {
        "tcp" | "tls" => TcpListener::bind(first).map(drop),
        "udp" => UdpSocket::bind(first).map(drop),
        _ => return None,
    };
    result.err().map(|e| e.to_string())
}
