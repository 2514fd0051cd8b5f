//! Opening a site's one Zenoh session from the common flags.
//!
//! The configuration is the `--config` file, or the embedded `deploy/peer-loopback.json5` (peer
//! mode, multicast scouting and gossip off, no endpoint of its own); `--listen` and `--connect`
//! replace its endpoint lists when given; `--no-multicast-scouting` forces multicast scouting
//! off. Endpoints are checked before Zenoh sees them, so a malformed one is a usage error that
//! names the flag. In peer mode an unreachable `--connect` endpoint is not an error: Zenoh keeps
//! retrying in the background (every 100 ms to 1 s with the default config), so either site may
//! start first. A `--listen` endpoint that cannot be bound fails [`open`], naming the endpoint and
//! the operating system's reason. Every session gets the transmission-queue settings of
//! [`crate::qos::TRANSPORT_QUEUE`], whatever the file says.
//!
//! Certificate and key paths in a config file's `transport/link/tls` section that are relative
//! are taken relative to the directory of that file (not the working directory), so
//! `--config /etc/teleop/master-tls.json5` finds `certs/ca.pem` in `/etc/teleop/certs/`
//! wherever the site is started from (see `deploy/README.md`).

use std::net::{TcpListener, ToSocketAddrs, UdpSocket};
use std::path::{Path, PathBuf};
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

/// The `transport/link/tls` entries that name files.
const TLS_FILE_KEYS: [&str; 5] = [
    "root_ca_certificate",
    "listen_private_key",
    "listen_certificate",
    "connect_private_key",
    "connect_certificate",
];

/// Sets `key` to `value` (json5) in `config`; an error names `flag`.
pub(crate) fn insert(config: &mut Config, flag: &str, key: &str, value: &str) -> Result<()> {
    config
        .insert_json5(key, value)
        .map_err(|e| SiteError::config(flag, format!("{key} = {value}: {e}")))
}

/// Gives `config` the sites' transmission-queue settings ([`crate::qos::TRANSPORT_QUEUE`]).
pub(crate) fn insert_transport_queue(config: &mut Config) -> Result<()> {
    for (key, value) in crate::qos::TRANSPORT_QUEUE {
        insert(config, "--config", key, value)?;
    }
    Ok(())
}

/// Reads the json5 configuration file `path` (the `--config` flag); relative TLS certificate
/// and key paths in it are made relative to the file's directory, and each must be readable.
pub fn load_config_file(path: &Path) -> Result<Config> {
    let text = std::fs::read_to_string(path).map_err(|e| {
        SiteError::config("--config", format!("cannot read {}: {e}", path.display()))
    })?;
    let mut config = Config::from_json5(&text)
        .map_err(|e| SiteError::config("--config", format!("{}: {e}", path.display())))?;
    let dir = path.parent().unwrap_or(Path::new(""));
    for name in TLS_FILE_KEYS {
        let key = format!("transport/link/tls/{name}");
        let Ok(json) = config.get_json(&key) else {
            continue;
        };
        let Ok(Some(file)) = serde_json::from_str::<Option<String>>(&json) else {
            continue;
        };
        let resolved = if Path::new(&file).is_relative() {
            dir.join(&file)
        } else {
            PathBuf::from(&file)
        };
        // Zenoh reads these files only when a link opens, and a client retries a failing link
        // without saying why: a missing or unreadable file is better reported now.
        if let Err(e) = std::fs::File::open(&resolved) {
            return Err(SiteError::config(
                "--config",
                format!(
                    "{}: {key}: cannot read {}: {e}",
                    path.display(),
                    resolved.display()
                ),
            ));
        }
        let value = serde_json::to_string(&resolved.to_string_lossy())
            .map_err(|e| SiteError::config("--config", e.to_string()))?;
        insert(&mut config, "--config", &key, &value)?;
    }
    Ok(config)
}

/// Replaces the config's `listen` (`flag` = `--listen`) or `connect` (`--connect`) endpoints
/// with `endpoints`, checked first; nothing changes when `endpoints` is empty.
pub fn set_endpoints(config: &mut Config, flag: &str, endpoints: &[String]) -> Result<()> {
    if endpoints.is_empty() {
        return Ok(());
    }
    let key = match flag {
        "--listen" => "listen/endpoints",
        "--connect" => "connect/endpoints",
        _ => return Err(SiteError::config(flag, "not an endpoint flag")),
    };
    let v = endpoints_json(flag, endpoints)?;
    insert(config, flag, key, &v)
}

/// The Zenoh configuration the flags describe (without opening anything).
pub fn config(args: &CommonArgs) -> Result<Config> {
    args.validate()?;
    let mut config = match &args.config {
        None => Config::from_json5(DEFAULT_CONFIG_JSON5)
            .map_err(|e| SiteError::config("--config", format!("embedded default: {e}")))?,
        Some(path) => load_config_file(path)?,
    };
    set_endpoints(&mut config, "--listen", &args.listen)?;
    set_endpoints(&mut config, "--connect", &args.connect)?;
    insert_transport_queue(&mut config)?;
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
    crate::logging::init_from_env();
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
pub fn listen_failure(listen: &[String]) -> Option<SiteError> {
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

/// Longest wait for Zenoh's `close` at the end of a run. Zenoh bounds its own close at 10 s
/// (`CloseBuilder`'s default), and a `teleop-router` told to stop by SIGINT once took longer than
/// that to exit (under `tests/scripts/under-steal.sh` 5 %; not reproduced in 50 stops outside the
/// suite; eclipse-zenoh/zenoh#2675 reports the same symptom): a process that was asked to stop
/// should not hang that long. Everything the run owes is done before the close (the recording
/// finished, the summary made, tokens undeclared), and the sockets close with the process.
pub const CLOSE_LIMIT: std::time::Duration = std::time::Duration::from_secs(2);

/// Closes `session` on a helper thread and waits at most [`CLOSE_LIMIT`]; past it, says so on
/// stderr and returns (the close goes on until the process exits). `who` names the program.
pub fn close_bounded(session: Session, who: &str) -> Result<()> {
    let (tx, rx) = std::sync::mpsc::channel();
    let spawned = std::thread::Builder::new()
        .name("zenoh-close".into())
        .spawn(move || {
            let _ = tx.send(session.close().wait()); // the receiver may have given up
        });
    if spawned.is_err() {
        return Ok(()); // no thread for it: the process's exit closes the sockets
    }
    match rx.recv_timeout(CLOSE_LIMIT) {
        Ok(r) => r.map_err(|e| SiteError::zenoh("closing the Zenoh session", e)),
        Err(_) => {
            eprintln!(
                "{who}: Zenoh's close did not return within {CLOSE_LIMIT:?}; exiting without \
                 waiting for it (its sockets close with the process)"
            );
            Ok(())
        }
    }
}
