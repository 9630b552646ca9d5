//! The server's security settings and the loopback rule.
//!
//! Principal types: [`SecurityConfig`] (TLS, tokens, `--insecure`),
//! [`Exposure`] (what the loopback rule decided) and [`SecurityError`].
//!
//! The rule: on a loopback address plaintext without tokens is allowed
//! (local use stays one command); on any other address the server refuses
//! to start without both TLS and tokens, unless `insecure` is set, which
//! is logged as a warning.
//!
//! ```
//! use fwav::server::security::{Exposure, SecurityConfig};
//! let open = SecurityConfig::default();
//! assert_eq!(open.check_listen("127.0.0.1:50051".parse().unwrap()).unwrap(), Exposure::Loopback);
//! let e = open.check_listen("0.0.0.0:50051".parse().unwrap()).unwrap_err();
//! assert!(e.to_string().contains("--tls-cert"));
//! let insecure = SecurityConfig { insecure: true, ..SecurityConfig::default() };
//! assert_eq!(insecure.check_listen("0.0.0.0:50051".parse().unwrap()).unwrap(), Exposure::Insecure);
//! ```

use std::net::{IpAddr, SocketAddr};
use std::sync::Arc;

use thiserror::Error;
use tonic::transport::Server;
use tower::layer::util::{Identity, Stack};

use super::auth::{AuthLayer, Tokens};
use super::tls::TlsConfig;

/// Transport security and callers' credentials. `Default`: plaintext, no
/// tokens, not insecure (so only loopback addresses are allowed).
#[derive(Debug, Clone, Default)]
pub struct SecurityConfig {
    /// TLS on the gRPC port (with mutual TLS if it has a client CA).
    pub tls: Option<TlsConfig>,
    /// Bearer tokens required on every call but health.
    pub tokens: Option<Arc<Tokens>>,
    /// Allow a non-loopback address without TLS or without tokens.
    pub insecure: bool,
}

/// What the loopback rule decided for a listen address.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Exposure {
    /// A loopback address: allowed with or without TLS and tokens.
    Loopback,
    /// Another address, with TLS and tokens.
    Protected,
    /// Another address without TLS or tokens, allowed by `insecure`.
    Insecure,
}

/// Why the security settings do not allow the server to start.
#[derive(Debug, Error)]
pub enum SecurityError {
    /// A non-loopback address without TLS and tokens, and not `insecure`.
    #[error(
        "refusing to serve on {addr}, which is not a loopback address, without {missing}: \
         add {add}, or --insecure (FWAV_INSECURE=true) to serve it unprotected anyway"
    )]
    Unprotected {
        /// The listen address.
        addr: SocketAddr,
        /// What is missing (TLS, tokens or both).
        missing: &'static str,
        /// The flags that would supply it.
        add: &'static str,
    },
    /// tonic refused the TLS configuration.
    #[error("TLS setup: {0}")]
    Tls(String),
}

/// Whether `ip` is a loopback address (IPv4-mapped IPv6 included).
pub fn is_loopback(ip: IpAddr) -> bool {
    ip.to_canonical().is_loopback()
}

/// The server's tower layers, outermost first: the connection activity
/// layer ([`super::conn::ActivityLayer`], so every call, refused or not,
/// keeps its connection from the idle timeout), the metrics layer
/// ([`super::telemetry::GrpcMetricsLayer`], so refused calls are counted),
/// then the auth layer that [`SecurityConfig::server_builder`] adds.
pub type Layers = Stack<
    AuthLayer,
    Stack<super::telemetry::GrpcMetricsLayer, Stack<super::conn::ActivityLayer, Identity>>,
>;

impl SecurityConfig {
    /// The loopback rule for `addr` (see the module docs), logging what it
    /// decided.
    pub fn check_listen(&self, addr: SocketAddr) -> Result<Exposure, SecurityError> {
        let (tls, tokens) = (self.tls.is_some(), self.tokens.is_some());
        let exposure = if is_loopback(addr.ip()) {
            Exposure::Loopback
        } else if tls && tokens {
            Exposure::Protected
        } else if self.insecure {
            Exposure::Insecure
        } else {
            let (missing, add) = match (tls, tokens) {
                (false, false) => (
                    "TLS and tokens",
                    "--tls-cert FILE --tls-key FILE (FWAV_TLS_CERT, FWAV_TLS_KEY) and \
                     --tokens FILE (FWAV_TOKENS_FILE)",
                ),
                (false, true) => (
                    "TLS",
                    "--tls-cert FILE --tls-key FILE (FWAV_TLS_CERT, FWAV_TLS_KEY)",
                ),
                _ => ("tokens", "--tokens FILE (FWAV_TOKENS_FILE)"),
            };
            return Err(SecurityError::Unprotected { addr, missing, add });
        };
        match (exposure, tls, tokens) {
            (Exposure::Loopback, false, false) => {
                tracing::info!(%addr, "plaintext without tokens: loopback only")
            }
            (Exposure::Loopback, true, false) => {
                tracing::info!(%addr, "TLS without tokens: loopback only")
            }
            (Exposure::Loopback, false, true) => {
                tracing::info!(%addr, "plaintext with tokens: loopback only")
            }
            (Exposure::Insecure, _, _) => tracing::warn!(
                %addr,
                tls,
                tokens,
                "--insecure: serving a non-loopback address without TLS and tokens; \
                 anyone who can reach it may read the traffic or call what is unguarded"
            ),
            _ => {}
        }
        Ok(exposure)
    }

    /// `builder` with TLS (if configured) and the auth layer added (inside
    /// the layers `builder` already has).
    pub fn server_builder<L>(
        &self,
        builder: Server<L>,
    ) -> Result<Server<Stack<AuthLayer, L>>, SecurityError> {
        let mut builder = builder;
        if let Some(tls) = &self.tls {
            builder = builder
                .tls_config(tls.server_tls_config())
                .map_err(|e| SecurityError::Tls(e.to_string()))?;
            tracing::info!(
                cert = tls.cert_file(),
                client_ca = tls.client_ca_file().unwrap_or("none"),
                mutual = tls.mutual(),
                "TLS on"
            );
        }
        if let Some(tokens) = &self.tokens {
            tracing::info!(tokens = tokens.len(), "bearer tokens required");
        }
        Ok(builder.layer(AuthLayer::new(self.tokens.clone())))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn tokens() -> Arc<Tokens> {
        Arc::new(
            Tokens::from_toml(
                "[[token]]\nname = \"a\"\nsecret = \"aaaaaaaaaaaaaaaaaaaa\"\nscopes = [\"plan\"]\n",
                "t.toml",
            )
            .unwrap(),
        )
    }

    fn tls() -> TlsConfig {
        let key = rcgen::KeyPair::generate().unwrap();
        let cert = rcgen::CertificateParams::new(vec!["localhost".into()])
            .unwrap()
            .self_signed(&key)
            .unwrap();
        TlsConfig::from_pem(cert.pem().as_bytes(), key.serialize_pem().as_bytes(), None).unwrap()
    }

    #[test]
    fn loopback_rule() {
        let open = SecurityConfig::default();
        let protected = SecurityConfig {
            tls: Some(tls()),
            tokens: Some(tokens()),
            insecure: false,
        };
        let tls_only = SecurityConfig {
            tls: Some(tls()),
            ..Default::default()
        };
        let tokens_only = SecurityConfig {
            tokens: Some(tokens()),
            ..Default::default()
        };
        let insecure = SecurityConfig {
            insecure: true,
            ..Default::default()
        };
        let addr = |s: &str| s.parse::<SocketAddr>().unwrap();
        for a in [
            "127.0.0.1:0",
            "127.3.4.5:50051",
            "[::1]:50051",
            "[::ffff:127.0.0.1]:1",
        ] {
            for c in [&open, &protected, &tls_only, &tokens_only, &insecure] {
                assert_eq!(c.check_listen(addr(a)).unwrap(), Exposure::Loopback, "{a}");
            }
        }
        for a in [
            "0.0.0.0:50051",
            "[::]:50051",
            "192.168.1.20:50051",
            "[::ffff:10.0.0.1]:1",
        ] {
            assert_eq!(
                protected.check_listen(addr(a)).unwrap(),
                Exposure::Protected
            );
            assert_eq!(insecure.check_listen(addr(a)).unwrap(), Exposure::Insecure);
            let with_tls = SecurityConfig {
                insecure: true,
                ..tls_only.clone()
            };
            assert_eq!(with_tls.check_listen(addr(a)).unwrap(), Exposure::Insecure);
            for (c, says, adds, not) in [
                (&open, "without TLS and tokens", "--tls-cert", ""),
                (&tls_only, "without tokens", "--tokens FILE", "--tls-cert"),
                (&tokens_only, "without TLS", "--tls-key FILE", "--tokens"),
            ] {
                let e = c.check_listen(addr(a)).unwrap_err().to_string();
                assert!(
                    e.contains(&format!("refusing to serve on {}", addr(a))),
                    "{e}"
                );
                assert!(e.contains(says), "{e}");
                assert!(e.contains(adds), "{e}");
                assert!(e.contains("--insecure"), "{e}");
                if !not.is_empty() {
                    assert!(!e.contains(not), "{e}");
                }
            }
        }
    }
}
