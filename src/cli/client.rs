//! The connection every client command (`info`, `health`, `load`,
//! `quickstart`) makes to a server: plaintext for `http://` addresses, TLS
//! for `https://` (verifying the server against `--ca-cert`, presenting
//! `--client-cert`/`--client-key` for mutual TLS), and a bearer token from
//! `--token`, `FWAV_TOKEN` or `--token-file` on every call.
//!
//! Principal types: [`ClientArgs`] (the flags), [`BearerToken`] (the
//! interceptor) and [`AuthChannel`] (a channel that adds the token).
//!
//! ```no_run
//! # async fn demo() -> Result<(), fwav::cli::CliError> {
//! use clap::Parser;
//! use fwav::api::pb::info_service_client::InfoServiceClient;
//! #[derive(Parser)]
//! struct Cmd {
//!     #[command(flatten)]
//!     client: fwav::cli::client::ClientArgs,
//! }
//! let cmd = Cmd::parse_from(["x", "--ca-cert", "ca.pem", "--token-file", "token.txt"]);
//! let channel = cmd.client.connect("https://fwav.example:50051").await?;
//! let info = InfoServiceClient::new(channel)
//!     .get_server_info(fwav::api::pb::GetServerInfoRequest {})
//!     .await?;
//! # Ok(()) }
//! ```

use std::fmt;
use std::path::{Path, PathBuf};

use tonic::metadata::{AsciiMetadataValue, MetadataValue};
use tonic::service::Interceptor;
use tonic::service::interceptor::InterceptedService;
use tonic::transport::{Certificate, Channel, ClientTlsConfig, Endpoint, Identity};

use super::CliError;

/// A channel whose every call carries the bearer token (if any).
pub type AuthChannel = InterceptedService<Channel, BearerToken>;

/// How to reach a server: TLS material and credentials (each flag also
/// settable from the environment).
#[derive(Debug, Clone, Default, clap::Args)]
pub struct ClientArgs {
    /// CA certificate (PEM) that signed the server's certificate; needed
    /// for `https://` addresses (this build trusts no system roots).
    #[arg(long, env = "FWAV_CA_CERT")]
    pub ca_cert: Option<PathBuf>,
    /// Bearer token sent as `authorization: Bearer <token>`. Prefer
    /// FWAV_TOKEN or --token-file: a command-line argument is visible to
    /// other local users.
    #[arg(
        long,
        env = "FWAV_TOKEN",
        hide_env_values = true,
        conflicts_with = "token_file"
    )]
    pub token: Option<String>,
    /// File holding the bearer token (surrounding whitespace ignored).
    #[arg(long, env = "FWAV_TOKEN_FILE")]
    pub token_file: Option<PathBuf>,
    /// Client certificate (PEM) for mutual TLS.
    #[arg(long, env = "FWAV_CLIENT_CERT", requires = "client_key")]
    pub client_cert: Option<PathBuf>,
    /// Private key (PEM) of --client-cert.
    #[arg(long, env = "FWAV_CLIENT_KEY", requires = "client_cert")]
    pub client_key: Option<PathBuf>,
    /// Name to verify the server's certificate against, when it differs
    /// from the address's host (e.g. `localhost` for `https://127.0.0.1:50051`
    /// with a certificate only for `localhost`).
    #[arg(long, env = "FWAV_TLS_SERVER_NAME")]
    pub tls_server_name: Option<String>,
}

/// Adds `authorization: Bearer <token>` to every request (nothing without
/// a token). `Debug` never shows the token.
#[derive(Clone, Default)]
pub struct BearerToken(Option<AsciiMetadataValue>);

impl fmt::Debug for BearerToken {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(if self.0.is_some() {
            "BearerToken(<redacted>)"
        } else {
            "BearerToken(none)"
        })
    }
}

impl BearerToken {
    /// An interceptor sending `token`, which must be visible ASCII.
    pub fn new(token: &str) -> Result<Self, CliError> {
        let token = token.trim();
        if token.is_empty() || !token.bytes().all(|b| b.is_ascii_graphic()) {
            return Err(CliError::Other(
                "the bearer token must be non-empty visible ASCII without spaces".into(),
            ));
        }
        let mut value: AsciiMetadataValue = MetadataValue::try_from(format!("Bearer {token}"))
            .map_err(|_| CliError::Other("the bearer token is not a valid header value".into()))?;
        // Never indexed by HPACK (kept out of compression tables).
        value.set_sensitive(true);
        Ok(Self(Some(value)))
    }

    /// An interceptor that adds nothing.
    pub fn none() -> Self {
        Self(None)
    }
}

impl Interceptor for BearerToken {
    fn call(
        &mut self,
        mut request: tonic::Request<()>,
    ) -> Result<tonic::Request<()>, tonic::Status> {
        if let Some(value) = &self.0 {
            request
                .metadata_mut()
                .insert("authorization", value.clone());
        }
        Ok(request)
    }
}

fn read(what: &str, path: &Path) -> Result<Vec<u8>, CliError> {
    std::fs::read(path).map_err(|e| CliError::Other(format!("{what} {}: {e}", path.display())))
}

impl ClientArgs {
    /// The endpoint for `addr` (`http://host:port` or `https://host:port`),
    /// with TLS settings for `https://`. A TLS flag with an `http://`
    /// address, or `https://` without `--ca-cert`, is an error rather than
    /// a silent downgrade.
    pub fn endpoint(&self, addr: &str) -> Result<Endpoint, CliError> {
        let endpoint = Endpoint::from_shared(addr.to_string())
            .map_err(|e| CliError::Other(format!("bad address {addr}: {e}")))?;
        let https = endpoint.uri().scheme_str() == Some("https");
        let tls_flags =
            self.ca_cert.is_some() || self.client_cert.is_some() || self.tls_server_name.is_some();
        if !https {
            if tls_flags {
                return Err(CliError::Other(format!(
                    "{addr} is not an https:// address, but TLS flags (--ca-cert, --client-cert, \
                     --tls-server-name) were given; use https://"
                )));
            }
            return Ok(endpoint);
        }
        let Some(ca) = &self.ca_cert else {
            return Err(CliError::Other(format!(
                "{addr} is an https:// address: give --ca-cert (FWAV_CA_CERT), the CA that \
                 signed the server's certificate"
            )));
        };
        let mut tls =
            ClientTlsConfig::new().ca_certificate(Certificate::from_pem(read("--ca-cert", ca)?));
        if let (Some(cert), Some(key)) = (&self.client_cert, &self.client_key) {
            tls = tls.identity(Identity::from_pem(
                read("--client-cert", cert)?,
                read("--client-key", key)?,
            ));
        }
        if let Some(name) = &self.tls_server_name {
            tls = tls.domain_name(name.clone());
        }
        endpoint
            .tls_config(tls)
            .map_err(|e| CliError::Other(format!("TLS settings for {addr}: {}", chain(&e))))
    }

    /// The token interceptor from `--token` / `FWAV_TOKEN` / `--token-file`.
    pub fn bearer(&self) -> Result<BearerToken, CliError> {
        match (&self.token, &self.token_file) {
            (Some(token), _) => BearerToken::new(token),
            (None, Some(path)) => {
                let text = String::from_utf8(read("--token-file", path)?).map_err(|_| {
                    CliError::Other(format!("--token-file {}: not UTF-8 text", path.display()))
                })?;
                BearerToken::new(&text)
                    .map_err(|e| CliError::Other(format!("--token-file {}: {e}", path.display())))
            }
            (None, None) => Ok(BearerToken::none()),
        }
    }

    /// Connects to `addr` and wraps the channel with the token.
    pub async fn connect(&self, addr: &str) -> Result<AuthChannel, CliError> {
        let bearer = self.bearer()?;
        let channel = connect_endpoint(self.endpoint(addr)?, addr).await?;
        Ok(InterceptedService::new(channel, bearer))
    }
}

/// Connects an endpoint made by [`ClientArgs::endpoint`] (after any further
/// settings), naming `addr` and the causes in errors.
pub async fn connect_endpoint(endpoint: Endpoint, addr: &str) -> Result<Channel, CliError> {
    endpoint
        .connect()
        .await
        .map_err(|e| CliError::Other(format!("cannot connect to {addr}: {}", chain(&e))))
}

/// An error and its sources, joined by `: ` (tonic's transport errors say
/// only "transport error" at the top).
fn chain(e: &dyn std::error::Error) -> String {
    let mut text = e.to_string();
    let mut source = e.source();
    while let Some(s) = source {
        text.push_str(": ");
        text.push_str(&s.to_string());
        source = s.source();
    }
    text
}
