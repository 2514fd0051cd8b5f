//! Endpoints written the way Zenoh writes them: `tcp/127.0.0.1:7447`, `udp/127.0.0.1:7447`.

use std::fmt;
use std::net::SocketAddr;

use super::error::{LinkemError, Result};

/// The transport of an endpoint.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "lowercase")]
pub enum Proto {
    /// A TCP byte stream.
    Tcp,
    /// UDP datagrams.
    Udp,
}

/// A transport and a socket address, as in Zenoh's locators.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Endpoint {
    /// TCP or UDP.
    pub proto: Proto,
    /// IP address and port.
    pub addr: SocketAddr,
}

impl Endpoint {
    /// Parses `tcp/IP:PORT` or `udp/IP:PORT`; `field` names the config key in the error.
    pub fn parse(field: &str, text: &str) -> Result<Self> {
        let bad = |reason: String| LinkemError::config(field, reason);
        let (proto, addr) = text.split_once('/').ok_or_else(|| {
            bad(format!(
                "`{text}` is not an endpoint: expected tcp/IP:PORT or udp/IP:PORT"
            ))
        })?;
        let proto = match proto {
            "tcp" => Proto::Tcp,
            "udp" => Proto::Udp,
            other => {
                return Err(bad(format!(
                    "unknown transport `{other}` in `{text}`: expected tcp or udp"
                )))
            }
        };
        let addr = parse_socket_addr(field, addr)?;
        Ok(Self { proto, addr })
    }
}

/// Parses `IP:PORT` (names only: no DNS look-up is made, so `localhost` is refused).
pub fn parse_socket_addr(field: &str, text: &str) -> Result<SocketAddr> {
    text.parse::<SocketAddr>()
        .map_err(|e| LinkemError::config(field, format!("cannot parse `{text}` as IP:PORT: {e}")))
}

impl fmt::Display for Endpoint {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let proto = match self.proto {
            Proto::Tcp => "tcp",
            Proto::Udp => "udp",
        };
        write!(f, "{proto}/{}", self.addr)
    }
}
