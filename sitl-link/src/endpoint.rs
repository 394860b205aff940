//! Connection strings in rust-mavlink / pymavlink form: `udpin:HOST:PORT`, `udpout:HOST:PORT`.

use std::net::SocketAddr;

/// A UDP endpoint in rust-mavlink / pymavlink connection-string form.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Endpoint {
    /// `udpin:ADDR:PORT`: bind there and answer whoever speaks.
    In(SocketAddr),
    /// `udpout:ADDR:PORT`: bind an ephemeral port and send there (until a peer answers from
    /// elsewhere).
    Out(SocketAddr),
}

/// Why a connection string was refused.
#[derive(Debug, thiserror::Error, PartialEq)]
#[error("connection string {text:?}: {reason} (expected udpin:HOST:PORT or udpout:HOST:PORT)")]
pub struct EndpointError {
    pub text: String,
    pub reason: &'static str,
}

impl std::str::FromStr for Endpoint {
    type Err = EndpointError;

    fn from_str(text: &str) -> Result<Self, Self::Err> {
        let error = |reason| EndpointError {
            text: text.to_owned(),
            reason,
        };
        let (scheme, address) = text.split_once(':').ok_or_else(|| error("no scheme"))?;
        let address = address.trim_start_matches("//");
        let address: SocketAddr = address
            .parse()
            .map_err(|_| error("not an IP address and port"))?;
        match scheme {
            "udpin" => Ok(Endpoint::In(address)),
            "udpout" | "udp" => Ok(Endpoint::Out(address)),
            _ => Err(error("unknown scheme")),
        }
    }
}

impl std::fmt::Display for Endpoint {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Endpoint::In(a) => write!(f, "udpin:{a}"),
            Endpoint::Out(a) => write!(f, "udpout:{a}"),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn connection_strings() {
        assert_eq!(
            "udpin:0.0.0.0:14550".parse::<Endpoint>().unwrap(),
            Endpoint::In("0.0.0.0:14550".parse().unwrap())
        );
        assert_eq!(
            "udpout://127.0.0.1:4560".parse::<Endpoint>().unwrap(),
            Endpoint::Out("127.0.0.1:4560".parse().unwrap())
        );
        assert!("tcp:1.2.3.4:5".parse::<Endpoint>().is_err());
        assert!("udpin:localhost".parse::<Endpoint>().is_err());
    }
}
