//! TLS on the gRPC port (rustls, through tonic's TLS support): the server's
//! certificate chain and private key, and optionally a client CA that turns
//! on mutual TLS, loaded from PEM files and checked before the server
//! starts, so that a wrong file is a precise start-up error rather than a
//! handshake failure later.
//!
//! Principal types: [`TlsConfig`] (the checked material) and [`TlsError`]
//! (what is wrong, naming the file).
//!
//! With a client CA, a client that presents no certificate, or one not
//! signed by that CA, is refused during the TLS handshake: it never reaches
//! an RPC. Handshakes that do not finish within [`HANDSHAKE_TIMEOUT`] are
//! dropped.
//!
//! ```no_run
//! use std::path::Path;
//! use fwav::server::tls::TlsConfig;
//! # fn demo() -> Result<(), fwav::server::tls::TlsError> {
//! let tls = TlsConfig::from_pem_files(
//!     Path::new("server.pem"),
//!     Path::new("server.key"),
//!     Some(Path::new("clients-ca.pem")), // None: TLS without client certificates
//! )?;
//! assert!(tls.mutual());
//! # Ok(()) }
//! ```

use std::fmt;
use std::path::Path;
use std::sync::Arc;
use std::time::Duration;

use rustls::pki_types::pem::PemObject;
use rustls::pki_types::{CertificateDer, PrivateKeyDer};
use thiserror::Error;
use tonic::transport::{Certificate, Identity, ServerTlsConfig};

/// A TLS handshake that takes longer than this is dropped.
pub const HANDSHAKE_TIMEOUT: Duration = Duration::from_secs(10);

/// Which file a [`TlsError`] is about.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum PemRole {
    /// The server's certificate chain (`--tls-cert`).
    Certificate,
    /// The server's private key (`--tls-key`).
    Key,
    /// The CA that signs client certificates (`--tls-client-ca`).
    ClientCa,
}

impl fmt::Display for PemRole {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(match self {
            PemRole::Certificate => "TLS certificate chain",
            PemRole::Key => "TLS private key",
            PemRole::ClientCa => "TLS client CA",
        })
    }
}

impl PemRole {
    /// The PEM label expected in the file.
    fn label(self) -> &'static str {
        match self {
            PemRole::Certificate | PemRole::ClientCa => "CERTIFICATE",
            PemRole::Key => "PRIVATE KEY (PKCS#8, RSA or EC)",
        }
    }
}

/// Why TLS material was refused. Every variant names the file (`file`: its
/// path, or `<memory>` for [`TlsConfig::from_pem`]) and never prints key
/// material.
#[derive(Debug, Error)]
pub enum TlsError {
    /// The file could not be read (missing, unreadable).
    #[error("{role} {file}: cannot read: {source}")]
    Read {
        /// Which file.
        role: PemRole,
        /// Its path.
        file: String,
        /// The cause.
        source: std::io::Error,
    },
    /// The file holds no PEM block of the expected kind.
    #[error("{role} {file}: not PEM: no `-----BEGIN {expected}-----` block found")]
    NotPem {
        /// Which file.
        role: PemRole,
        /// Its path.
        file: String,
        /// The expected PEM label.
        expected: &'static str,
    },
    /// A PEM block is damaged (bad base64, missing end line).
    #[error("{role} {file}: damaged PEM: {reason}")]
    BadPem {
        /// Which file.
        role: PemRole,
        /// Its path.
        file: String,
        /// What is wrong.
        reason: String,
    },
    /// A certificate is not a valid X.509 certificate.
    #[error("{role} {file}: certificate {index} is not a valid X.509 certificate: {reason}")]
    BadCertificate {
        /// Which file.
        role: PemRole,
        /// Its path.
        file: String,
        /// Position of the certificate in the file, from 1.
        index: usize,
        /// What is wrong.
        reason: String,
    },
    /// The private key is not one rustls can sign with.
    #[error("{role} {file}: unsupported private key: {reason}")]
    UnsupportedKey {
        /// Which file.
        role: PemRole,
        /// Its path.
        file: String,
        /// What is wrong.
        reason: String,
    },
    /// The private key is not the key of the chain's first certificate.
    #[error(
        "TLS private key {key_file} does not match the TLS certificate {cert_file} \
         (the key must belong to the first certificate in the chain)"
    )]
    KeyMismatch {
        /// The certificate chain's path.
        cert_file: String,
        /// The key's path.
        key_file: String,
    },
    /// rustls refused the configuration for another reason.
    #[error("TLS configuration refused: {0}")]
    Rejected(String),
}

/// Checked TLS material for the server: certificate chain and key, and
/// optionally a client CA (mutual TLS). `Debug` never prints the key.
#[derive(Clone)]
pub struct TlsConfig {
    identity: Identity,
    client_ca: Option<Certificate>,
    cert_file: String,
    client_ca_file: Option<String>,
}

impl fmt::Debug for TlsConfig {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.debug_struct("TlsConfig")
            .field("cert_file", &self.cert_file)
            .field("client_ca_file", &self.client_ca_file)
            .finish_non_exhaustive()
    }
}

impl TlsConfig {
    /// Reads and checks the PEM files: `cert` (the server's chain, leaf
    /// first), `key` (its private key) and, for mutual TLS, `client_ca`.
    pub fn from_pem_files(
        cert: &Path,
        key: &Path,
        client_ca: Option<&Path>,
    ) -> Result<Self, TlsError> {
        let read = |role: PemRole, path: &Path| {
            std::fs::read(path).map_err(|source| TlsError::Read {
                role,
                file: path.display().to_string(),
                source,
            })
        };
        let cert_pem = read(PemRole::Certificate, cert)?;
        let key_pem = read(PemRole::Key, key)?;
        let ca_pem = client_ca
            .map(|p| read(PemRole::ClientCa, p).map(|pem| (pem, p.display().to_string())))
            .transpose()?;
        Self::check(
            (cert_pem, cert.display().to_string()),
            (key_pem, key.display().to_string()),
            ca_pem,
        )
    }

    /// Checks PEM text held in memory (errors name the file `<memory>`).
    pub fn from_pem(cert: &[u8], key: &[u8], client_ca: Option<&[u8]>) -> Result<Self, TlsError> {
        let memory = || "<memory>".to_string();
        Self::check(
            (cert.to_vec(), memory()),
            (key.to_vec(), memory()),
            client_ca.map(|ca| (ca.to_vec(), memory())),
        )
    }

    fn check(
        (cert_pem, cert_file): (Vec<u8>, String),
        (key_pem, key_file): (Vec<u8>, String),
        client_ca: Option<(Vec<u8>, String)>,
    ) -> Result<Self, TlsError> {
        let chain = certificates(PemRole::Certificate, &cert_file, &cert_pem)?;
        let key = private_key(&key_file, &key_pem)?;
        // The ring provider, as tonic's `tls-ring` uses (rustls deprecates
        // it for lacking post-quantum key exchange, which a check of the
        // key against the certificate does not involve).
        #[allow(deprecated)]
        let provider = Arc::new(rustls::crypto::ring::default_provider());
        rustls::sign::CertifiedKey::from_der(chain, key, &provider).map_err(|e| match e {
            rustls::Error::InconsistentKeys(rustls::InconsistentKeys::KeyMismatch) => {
                TlsError::KeyMismatch {
                    cert_file: cert_file.clone(),
                    key_file: key_file.clone(),
                }
            }
            rustls::Error::InvalidCertificate(reason) => TlsError::BadCertificate {
                role: PemRole::Certificate,
                file: cert_file.clone(),
                index: 1,
                reason: reason.to_string(),
            },
            other => TlsError::UnsupportedKey {
                role: PemRole::Key,
                file: key_file.clone(),
                reason: other.to_string(),
            },
        })?;
        let client_ca = match client_ca {
            None => None,
            Some((pem, file)) => {
                let mut roots = rustls::RootCertStore::empty();
                for (i, der) in certificates(PemRole::ClientCa, &file, &pem)?
                    .into_iter()
                    .enumerate()
                {
                    roots.add(der).map_err(|e| TlsError::BadCertificate {
                        role: PemRole::ClientCa,
                        file: file.clone(),
                        index: i + 1,
                        reason: e.to_string(),
                    })?;
                }
                rustls::server::WebPkiClientVerifier::builder_with_provider(
                    Arc::new(roots),
                    provider,
                )
                .build()
                .map_err(|e| TlsError::BadCertificate {
                    role: PemRole::ClientCa,
                    file: file.clone(),
                    index: 1,
                    reason: e.to_string(),
                })?;
                Some((Certificate::from_pem(pem), file))
            }
        };
        let config = Self {
            identity: Identity::from_pem(cert_pem, key_pem),
            client_ca_file: client_ca.as_ref().map(|(_, f)| f.clone()),
            client_ca: client_ca.map(|(c, _)| c),
            cert_file,
        };
        // What tonic builds from it must be accepted too (it parses the
        // same PEM again); anything left is reported rather than found at
        // the first handshake.
        tonic::transport::Server::builder()
            .tls_config(config.server_tls_config())
            .map_err(|e| TlsError::Rejected(error_chain(&e)))?;
        Ok(config)
    }

    /// Whether clients must present a certificate signed by the client CA.
    pub fn mutual(&self) -> bool {
        self.client_ca.is_some()
    }

    /// The certificate chain's file (for logs).
    pub fn cert_file(&self) -> &str {
        &self.cert_file
    }

    /// The client CA's file, with mutual TLS (for logs).
    pub fn client_ca_file(&self) -> Option<&str> {
        self.client_ca_file.as_deref()
    }

    /// tonic's server TLS settings: this identity, the client CA if any
    /// (client certificates then required), and [`HANDSHAKE_TIMEOUT`].
    pub fn server_tls_config(&self) -> ServerTlsConfig {
        let config = ServerTlsConfig::new()
            .identity(self.identity.clone())
            .timeout(HANDSHAKE_TIMEOUT);
        match &self.client_ca {
            Some(ca) => config.client_ca_root(ca.clone()),
            None => config,
        }
    }
}

/// Every CERTIFICATE block of a PEM file, at least one.
fn certificates(
    role: PemRole,
    file: &str,
    pem: &[u8],
) -> Result<Vec<CertificateDer<'static>>, TlsError> {
    let certs = CertificateDer::pem_slice_iter(pem)
        .collect::<Result<Vec<_>, _>>()
        .map_err(|e| TlsError::BadPem {
            role,
            file: file.to_string(),
            reason: e.to_string(),
        })?;
    if certs.is_empty() {
        return Err(TlsError::NotPem {
            role,
            file: file.to_string(),
            expected: role.label(),
        });
    }
    Ok(certs)
}

/// The first private key of a PEM file.
fn private_key(file: &str, pem: &[u8]) -> Result<PrivateKeyDer<'static>, TlsError> {
    PrivateKeyDer::from_pem_slice(pem).map_err(|e| match e {
        rustls::pki_types::pem::Error::NoItemsFound => TlsError::NotPem {
            role: PemRole::Key,
            file: file.to_string(),
            expected: PemRole::Key.label(),
        },
        other => TlsError::BadPem {
            role: PemRole::Key,
            file: file.to_string(),
            reason: other.to_string(),
        },
    })
}

/// An error and its sources, joined by `: `.
fn error_chain(e: &dyn std::error::Error) -> String {
    let mut text = e.to_string();
    let mut source = e.source();
    while let Some(s) = source {
        text.push_str(": ");
        text.push_str(&s.to_string());
        source = s.source();
    }
    text
}

#[cfg(test)]
mod tests {
    use super::*;

    fn self_signed() -> (String, String) {
        let key = rcgen::KeyPair::generate().unwrap();
        let cert = rcgen::CertificateParams::new(vec!["localhost".into()])
            .unwrap()
            .self_signed(&key)
            .unwrap();
        (cert.pem(), key.serialize_pem())
    }

    #[test]
    fn accepts_a_matching_pair_and_hides_the_key() {
        let (cert, key) = self_signed();
        let (ca, _) = self_signed();
        let tls = TlsConfig::from_pem(cert.as_bytes(), key.as_bytes(), None).unwrap();
        assert!(!tls.mutual());
        let mutual =
            TlsConfig::from_pem(cert.as_bytes(), key.as_bytes(), Some(ca.as_bytes())).unwrap();
        assert!(mutual.mutual());
        let shown = format!("{mutual:?}");
        let key_body = key.lines().nth(1).unwrap();
        assert!(!shown.contains(key_body), "{shown}");
        assert!(!shown.contains("PRIVATE"), "{shown}");
    }

    #[test]
    fn refuses_what_is_wrong_naming_the_file() {
        let dir = tempfile::tempdir().unwrap();
        let (cert, key) = self_signed();
        let (_, other_key) = self_signed();
        let write = |name: &str, text: &str| {
            let p = dir.path().join(name);
            std::fs::write(&p, text).unwrap();
            p
        };
        let cert_p = write("server.pem", &cert);
        let key_p = write("server.key", &key);
        let other_key_p = write("other.key", &other_key);
        let text_p = write("notes.txt", "hello\n");
        // PEM with its end line cut off
        let cut_p = write("cut.pem", &cert[..cert.len() - 30]);
        let missing = dir.path().join("missing.pem");

        let ok = TlsConfig::from_pem_files(&cert_p, &key_p, Some(&cert_p)).unwrap();
        assert_eq!(ok.cert_file(), cert_p.display().to_string());

        let e = TlsConfig::from_pem_files(&missing, &key_p, None).unwrap_err();
        assert!(
            matches!(&e, TlsError::Read { role: PemRole::Certificate, file, .. } if *file == missing.display().to_string()),
            "{e}"
        );
        let e = TlsConfig::from_pem_files(&cert_p, &missing, None).unwrap_err();
        assert!(
            matches!(
                e,
                TlsError::Read {
                    role: PemRole::Key,
                    ..
                }
            ),
            "{e}"
        );
        let e = TlsConfig::from_pem_files(&cert_p, &key_p, Some(&missing)).unwrap_err();
        assert!(
            matches!(
                e,
                TlsError::Read {
                    role: PemRole::ClientCa,
                    ..
                }
            ),
            "{e}"
        );

        // key and certificate swapped: neither file is what it should be
        let e = TlsConfig::from_pem_files(&key_p, &cert_p, None).unwrap_err();
        assert!(
            matches!(
                e,
                TlsError::NotPem {
                    role: PemRole::Certificate,
                    ..
                }
            ),
            "{e}"
        );
        assert!(e.to_string().contains("server.key: not PEM"), "{e}");
        assert!(e.to_string().contains("BEGIN CERTIFICATE"), "{e}");
        let e = TlsConfig::from_pem_files(&cert_p, &text_p, None).unwrap_err();
        assert!(
            matches!(
                e,
                TlsError::NotPem {
                    role: PemRole::Key,
                    ..
                }
            ),
            "{e}"
        );
        let e = TlsConfig::from_pem_files(&cert_p, &key_p, Some(&text_p)).unwrap_err();
        assert!(
            matches!(
                e,
                TlsError::NotPem {
                    role: PemRole::ClientCa,
                    ..
                }
            ),
            "{e}"
        );
        let e = TlsConfig::from_pem_files(&cut_p, &key_p, None).unwrap_err();
        assert!(
            matches!(
                e,
                TlsError::BadPem {
                    role: PemRole::Certificate,
                    ..
                }
            ),
            "{e}"
        );

        let e = TlsConfig::from_pem_files(&cert_p, &other_key_p, None).unwrap_err();
        assert!(matches!(e, TlsError::KeyMismatch { .. }), "{e}");
        let text = e.to_string();
        assert!(text.contains("other.key does not match"), "{text}");
        assert!(text.contains("server.pem"), "{text}");
        assert!(!text.contains(other_key.lines().nth(1).unwrap()), "{text}");
    }

    #[test]
    fn refuses_garbage_inside_pem() {
        let (_, key) = self_signed();
        let garbage = "-----BEGIN CERTIFICATE-----\nAAECAwQFBgcICQ==\n-----END CERTIFICATE-----\n";
        let e = TlsConfig::from_pem(garbage.as_bytes(), key.as_bytes(), None).unwrap_err();
        assert!(
            matches!(
                e,
                TlsError::BadCertificate {
                    role: PemRole::Certificate,
                    index: 1,
                    ..
                }
            ),
            "{e}"
        );
    }
}
