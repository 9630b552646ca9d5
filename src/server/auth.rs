//! Bearer tokens with scopes: the tokens file, the constant-time check of
//! a presented secret, and the tower layer that guards every RPC.
//!
//! Principal types: [`Tokens`] (a checked tokens file), [`AuthLayer`] (the
//! tower layer on the server builder, so it sees every path, reflection
//! included), [`Requirement`] (what a path needs) and [`TokenFileError`].
//!
//! The layer reads `authorization: Bearer <secret>`, compares the secret
//! with every configured one in constant time, and checks the scope the
//! path needs:
//!
//! | path | needs |
//! |---|---|
//! | `fwav.v1.PlanningService`, `FlatnessService`, `SimulationService`, `EvaluationService` (streaming methods included) | scope `plan` |
//! | `fwav.v1.ControlService` | scope `control` |
//! | `fwav.v1.FleetService` (list, watch, command, trajectory: they show and steer other callers' sessions) | scope `operator` |
//! | `fwav.v1.InfoService`, server reflection, any other path | any valid token |
//! | `grpc.health.v1.Health` | nothing |
//!
//! A call without a valid token is answered `UNAUTHENTICATED` "missing or
//! invalid credentials" (ErrorInfo reason `UNAUTHENTICATED`); a valid token
//! without the scope, `PERMISSION_DENIED` "this token may not call <rpc>"
//! (reason `SCOPE_MISSING`, metadata `scope` naming the scope); nothing else
//! (no token names). A call let through carries a [`Caller`] in its request
//! extensions. Without a tokens file every call is [`Caller::anonymous`].
//!
//! The tokens file (TOML):
//!
//! ```
//! let tokens = fwav::server::auth::Tokens::from_toml(r#"
//!     [[token]]
//!     name = "ground-station-1"
//!     secret = "c2f1e9a07b3d4e56a8b9c0d1e2f3a4b5"
//!     scopes = ["plan", "control"]
//!
//!     [[token]]
//!     name = "mission-planner"
//!     secret = "0e4f8a2b6c1d5e9f3a7b2c6d0e4f8a1b"
//!     scopes = ["plan"]
//! "#, "tokens.toml").unwrap();
//! let caller = tokens.authenticate(b"0e4f8a2b6c1d5e9f3a7b2c6d0e4f8a1b").unwrap();
//! assert_eq!(caller.name, "mission-planner");
//! assert!(caller.scopes.plan && !caller.scopes.control);
//! assert!(tokens.authenticate(b"0e4f8a2b6c1d5e9f3a7b2c6d0e4f8a1").is_none());
//! ```

use std::collections::BTreeMap;
use std::fmt;
use std::path::Path;
use std::sync::Arc;
use std::task::{Context, Poll};

use futures::future::Either;
use serde::Deserialize;
use subtle::{ConditionallySelectable, ConstantTimeEq};
use thiserror::Error;

use crate::api::{Caller, RPCS, Scopes, status};

/// Shortest secret accepted, bytes.
pub const MIN_SECRET_BYTES: usize = 16;
/// Longest secret accepted, bytes (every comparison covers this many
/// bytes, whatever the lengths involved).
pub const MAX_SECRET_BYTES: usize = 256;
/// The scope names a tokens file may use.
pub const SCOPE_NAMES: [&str; 3] = ["plan", "control", "operator"];

/// Why a tokens file was refused. Messages name the file and the entry
/// (its position and name), never a secret.
#[derive(Debug, Error)]
pub enum TokenFileError {
    /// The file could not be read.
    #[error("tokens file {file}: cannot read: {source}")]
    Read {
        /// The file.
        file: String,
        /// The cause.
        source: std::io::Error,
    },
    /// The file is not TOML of the expected shape.
    #[error("tokens file {file}: line {line}: {message}")]
    Syntax {
        /// The file.
        file: String,
        /// Line of the error, from 1 (0: unknown).
        line: usize,
        /// What is wrong.
        message: String,
    },
    /// The file has no `[[token]]` entry.
    #[error("tokens file {file}: no [[token]] entries (every call would be refused)")]
    Empty {
        /// The file.
        file: String,
    },
    /// One entry is invalid.
    #[error("tokens file {file}: token {index} ({name:?}): {problem}")]
    Entry {
        /// The file.
        file: String,
        /// Position of the entry, from 1.
        index: usize,
        /// Its name, as written.
        name: String,
        /// What is wrong.
        problem: String,
    },
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct TokenFile {
    #[serde(default)]
    token: Vec<TokenEntry>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct TokenEntry {
    name: String,
    secret: String,
    scopes: Vec<String>,
}

/// A secret zero-padded to [`MAX_SECRET_BYTES`], with its length, so that
/// comparing two of them takes the same time whatever their contents and
/// lengths.
struct Padded {
    bytes: [u8; MAX_SECRET_BYTES],
    len: u64,
}

impl Padded {
    /// `None` if `secret` is longer than [`MAX_SECRET_BYTES`].
    fn new(secret: &[u8]) -> Option<Self> {
        if secret.len() > MAX_SECRET_BYTES {
            return None;
        }
        let mut bytes = [0u8; MAX_SECRET_BYTES];
        bytes[..secret.len()].copy_from_slice(secret);
        Some(Self {
            bytes,
            len: secret.len() as u64,
        })
    }

    /// Equal contents and equal lengths, in constant time.
    fn ct_eq(&self, other: &Self) -> subtle::Choice {
        self.bytes[..].ct_eq(&other.bytes[..]) & self.len.ct_eq(&other.len)
    }
}

/// Whether two byte strings are equal, in time that depends on neither
/// their contents nor their lengths (up to [`MAX_SECRET_BYTES`]; longer
/// strings are never equal to a valid secret and are refused at once).
pub fn constant_time_eq(a: &[u8], b: &[u8]) -> bool {
    match (Padded::new(a), Padded::new(b)) {
        (Some(a), Some(b)) => bool::from(a.ct_eq(&b)),
        _ => false,
    }
}

struct Token {
    name: String,
    scopes: Scopes,
    secret: Padded,
}

/// A checked set of bearer tokens: unique names, unique secrets of
/// [`MIN_SECRET_BYTES`]..=[`MAX_SECRET_BYTES`] visible ASCII characters,
/// known scopes. `Debug` shows names and scopes only.
pub struct Tokens {
    tokens: Vec<Token>,
}

impl fmt::Debug for Tokens {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.debug_map()
            .entries(self.tokens.iter().map(|t| (&t.name, &t.scopes)))
            .finish()
    }
}

impl Tokens {
    /// Reads and checks a tokens file.
    pub fn from_file(path: &Path) -> Result<Self, TokenFileError> {
        let file = path.display().to_string();
        let text = std::fs::read_to_string(path).map_err(|source| TokenFileError::Read {
            file: file.clone(),
            source,
        })?;
        Self::from_toml(&text, &file)
    }

    /// Parses and checks tokens-file text; `file` names it in errors.
    pub fn from_toml(text: &str, file: &str) -> Result<Self, TokenFileError> {
        // The parser's own Display quotes the offending line, which may hold
        // a secret: report its message and the line number only.
        let parsed: TokenFile = toml::from_str(text).map_err(|e| TokenFileError::Syntax {
            file: file.to_string(),
            line: e
                .span()
                .map(|s| {
                    let before = &text.as_bytes()[..s.start.min(text.len())];
                    before.iter().filter(|&&b| b == b'\n').count() + 1
                })
                .unwrap_or(0),
            message: e.message().trim().to_string(),
        })?;
        if parsed.token.is_empty() {
            return Err(TokenFileError::Empty {
                file: file.to_string(),
            });
        }
        let mut names: BTreeMap<String, usize> = BTreeMap::new();
        let mut tokens: Vec<Token> = Vec::with_capacity(parsed.token.len());
        for (i, entry) in parsed.token.into_iter().enumerate() {
            let index = i + 1;
            let refuse = |problem: String| TokenFileError::Entry {
                file: file.to_string(),
                index,
                name: entry.name.clone(),
                problem,
            };
            if entry.name.trim().is_empty() {
                return Err(refuse("name is empty".into()));
            }
            if let Some(first) = names.get(&entry.name) {
                return Err(refuse(format!("name is also used by token {first}")));
            }
            let secret = entry.secret.as_bytes();
            if secret.is_empty() {
                return Err(refuse("secret is empty".into()));
            }
            if secret.len() < MIN_SECRET_BYTES {
                return Err(refuse(format!(
                    "secret has {} bytes; at least {MIN_SECRET_BYTES} are required",
                    secret.len()
                )));
            }
            if secret.len() > MAX_SECRET_BYTES {
                return Err(refuse(format!(
                    "secret has {} bytes; at most {MAX_SECRET_BYTES} are allowed",
                    secret.len()
                )));
            }
            if !secret.iter().all(|b| b.is_ascii_graphic()) {
                return Err(refuse(
                    "secret must be visible ASCII without spaces (it travels in an HTTP header)"
                        .into(),
                ));
            }
            let padded = Padded::new(secret).expect("length checked above");
            // Load-time check on local data: timing does not matter here.
            if let Some(other) = tokens
                .iter()
                .position(|t| bool::from(t.secret.ct_eq(&padded)))
            {
                return Err(refuse(format!(
                    "secret is the same as token {}'s",
                    other + 1
                )));
            }
            let mut scopes = Scopes::default();
            for scope in &entry.scopes {
                match scope.as_str() {
                    "plan" => scopes.plan = true,
                    "control" => scopes.control = true,
                    "operator" => scopes.operator = true,
                    other => {
                        return Err(refuse(format!(
                            "unknown scope {other:?} (known: {})",
                            SCOPE_NAMES.join(", ")
                        )));
                    }
                }
            }
            names.insert(entry.name.clone(), index);
            tokens.push(Token {
                name: entry.name,
                scopes,
                secret: padded,
            });
        }
        Ok(Self { tokens })
    }

    /// Number of tokens.
    pub fn len(&self) -> usize {
        self.tokens.len()
    }

    /// Whether there are none (never, for a checked file).
    pub fn is_empty(&self) -> bool {
        self.tokens.is_empty()
    }

    /// The caller whose secret is `presented`, if any. Every configured
    /// secret is compared, in constant time, whatever matches.
    pub fn authenticate(&self, presented: &[u8]) -> Option<Caller> {
        let presented = Padded::new(presented)?;
        let mut found = u32::MAX;
        for (i, token) in self.tokens.iter().enumerate() {
            found.conditional_assign(&(i as u32), token.secret.ct_eq(&presented));
        }
        self.tokens.get(found as usize).map(|t| Caller {
            name: t.name.clone(),
            scopes: t.scopes,
        })
    }
}

/// What a request path needs to get through.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Requirement {
    /// Nothing (health checks).
    Nothing,
    /// Any valid token (GetServerInfo, reflection, unknown paths).
    AnyToken,
    /// A token with the `plan` scope.
    Plan,
    /// A token with the `control` scope.
    Control,
    /// A token with the `operator` scope.
    Operator,
}

impl Requirement {
    /// The requirement of a gRPC path such as
    /// `/fwav.v1.PlanningService/PlanTrajectory`.
    pub fn of(path: &str) -> Self {
        let service = service_of(path);
        match service {
            "grpc.health.v1.Health" => Requirement::Nothing,
            "fwav.v1.PlanningService"
            | "fwav.v1.FlatnessService"
            | "fwav.v1.SimulationService"
            | "fwav.v1.EvaluationService" => Requirement::Plan,
            "fwav.v1.ControlService" => Requirement::Control,
            "fwav.v1.FleetService" => Requirement::Operator,
            _ => Requirement::AnyToken,
        }
    }

    /// The scope it needs, as a tokens file names it (`""` for none).
    pub fn scope(self) -> &'static str {
        match self {
            Requirement::Nothing | Requirement::AnyToken => "",
            Requirement::Plan => "plan",
            Requirement::Control => "control",
            Requirement::Operator => "operator",
        }
    }

    /// Whether `scopes` meet it.
    pub fn allows(self, scopes: &Scopes) -> bool {
        match self {
            Requirement::Nothing | Requirement::AnyToken => true,
            Requirement::Plan => scopes.plan,
            Requirement::Control => scopes.control,
            Requirement::Operator => scopes.operator,
        }
    }
}

/// `fwav.v1.PlanningService` of `/fwav.v1.PlanningService/PlanTrajectory`.
fn service_of(path: &str) -> &str {
    let path = path.strip_prefix('/').unwrap_or(path);
    path.split_once('/').map_or(path, |(service, _)| service)
}

/// The RPC named in a PERMISSION_DENIED message: the full name when it is
/// one of this API's RPCs, else only the service (the method part comes
/// from the client and is not echoed).
fn rpc_name(path: &str) -> &str {
    let full = path.strip_prefix('/').unwrap_or(path);
    if RPCS.contains(&full) {
        full
    } else {
        service_of(path)
    }
}

/// The secret of an `authorization: Bearer <secret>` header (scheme
/// case-insensitive). `None` if absent, repeated or of another scheme.
fn bearer(headers: &http::HeaderMap) -> Option<&[u8]> {
    let mut values = headers.get_all(http::header::AUTHORIZATION).iter();
    let value = values.next()?;
    if values.next().is_some() {
        return None;
    }
    let value = value.as_bytes();
    let space = value.iter().position(|&b| b == b' ')?;
    let (scheme, rest) = value.split_at(space);
    if !scheme.eq_ignore_ascii_case(b"bearer") {
        return None;
    }
    let secret = rest.trim_ascii();
    (!secret.is_empty()).then_some(secret)
}

/// The caller let through for a path, or the status that refuses it.
/// Without tokens (`None`) everyone is [`Caller::anonymous`].
pub fn authorize(
    tokens: Option<&Tokens>,
    path: &str,
    headers: &http::HeaderMap,
) -> Result<Caller, tonic::Status> {
    let Some(tokens) = tokens else {
        return Ok(Caller::anonymous());
    };
    let need = Requirement::of(path);
    let caller = bearer(headers).and_then(|secret| tokens.authenticate(secret));
    match (need, caller) {
        (Requirement::Nothing, caller) => Ok(caller.unwrap_or_else(|| Caller {
            name: "unauthenticated".into(),
            scopes: Scopes::default(),
        })),
        (_, None) => {
            tracing::debug!(path, "call without valid credentials refused");
            Err(status::unauthenticated())
        }
        (need, Some(caller)) if need.allows(&caller.scopes) => Ok(caller),
        (_, Some(caller)) => {
            let rpc = rpc_name(path);
            tracing::info!(caller = %caller.name, rpc, "call outside the token's scopes refused");
            Err(status::permission_denied(rpc, need.scope()))
        }
    }
}

/// The tower layer that checks bearer tokens on every request (see the
/// module docs). Put it on `tonic::transport::Server::builder().layer(..)`.
#[derive(Debug, Clone, Default)]
pub struct AuthLayer {
    tokens: Option<Arc<Tokens>>,
}

impl AuthLayer {
    /// A layer requiring `tokens`; `None` lets everyone through as
    /// [`Caller::anonymous`].
    pub fn new(tokens: Option<Arc<Tokens>>) -> Self {
        Self { tokens }
    }
}

impl<S> tower::Layer<S> for AuthLayer {
    type Service = Auth<S>;

    fn layer(&self, inner: S) -> Self::Service {
        Auth {
            inner,
            tokens: self.tokens.clone(),
        }
    }
}

/// The service [`AuthLayer`] makes: refuses or forwards each request.
#[derive(Debug, Clone)]
pub struct Auth<S> {
    inner: S,
    tokens: Option<Arc<Tokens>>,
}

impl<S, B, R> tower::Service<http::Request<B>> for Auth<S>
where
    S: tower::Service<http::Request<B>, Response = http::Response<R>>,
    R: Default,
{
    type Response = S::Response;
    type Error = S::Error;
    type Future = Either<S::Future, std::future::Ready<Result<Self::Response, Self::Error>>>;

    fn poll_ready(&mut self, cx: &mut Context<'_>) -> Poll<Result<(), Self::Error>> {
        self.inner.poll_ready(cx)
    }

    fn call(&mut self, mut request: http::Request<B>) -> Self::Future {
        match authorize(
            self.tokens.as_deref(),
            request.uri().path(),
            request.headers(),
        ) {
            Ok(caller) => {
                request.extensions_mut().insert(caller);
                Either::Left(self.inner.call(request))
            }
            Err(status) => Either::Right(std::future::ready(Ok(status.into_http()))),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const FILE: &str = r#"
        [[token]]
        name = "planner"
        secret = "plan-secret-0123456789"
        scopes = ["plan"]

        [[token]]
        name = "station"
        secret = "station-secret-0123456789"
        scopes = ["plan", "control"]

        [[token]]
        name = "viewer"
        secret = "viewer-secret-0123456789"
        scopes = []
    "#;

    fn headers(value: &str) -> http::HeaderMap {
        let mut h = http::HeaderMap::new();
        h.insert(http::header::AUTHORIZATION, value.parse().unwrap());
        h
    }

    #[tokio::test]
    async fn the_layer_inserts_the_caller_or_answers_the_refusal() {
        use tower::{Layer, ServiceExt};
        // The inner service answers with the caller's name it sees.
        let inner = tower::service_fn(|req: http::Request<()>| async move {
            let name = req
                .extensions()
                .get::<Caller>()
                .map(|c| c.name.clone())
                .unwrap_or_else(|| "no caller".into());
            Ok::<_, std::convert::Infallible>(http::Response::new(name))
        });
        let tokens = Arc::new(Tokens::from_toml(FILE, "t.toml").unwrap());
        let guarded = AuthLayer::new(Some(tokens)).layer(inner);
        let open = AuthLayer::new(None).layer(inner);
        let call = |svc: Auth<_>, path: &str, token: Option<&str>| {
            let mut req = http::Request::builder().uri(path);
            if let Some(t) = token {
                req = req.header("authorization", format!("Bearer {t}"));
            }
            svc.oneshot(req.body(()).unwrap())
        };
        let plan = "/fwav.v1.PlanningService/PlanTrajectory";
        let track = "/fwav.v1.ControlService/TrackControl";
        let r = call(guarded.clone(), plan, Some("plan-secret-0123456789"))
            .await
            .unwrap();
        assert_eq!(r.body(), "planner");
        assert!(tonic::Status::from_header_map(r.headers()).is_none());
        let r = call(open.clone(), track, None).await.unwrap();
        assert_eq!(r.body(), "anonymous");
        for (path, token, code, message) in [
            (
                plan,
                None,
                tonic::Code::Unauthenticated,
                "missing or invalid credentials",
            ),
            (
                track,
                Some("plan-secret-0123456789"),
                tonic::Code::PermissionDenied,
                "this token may not call fwav.v1.ControlService/TrackControl",
            ),
        ] {
            let r = call(guarded.clone(), path, token).await.unwrap();
            // refused before the inner service: empty body, status in headers
            assert_eq!(r.body(), "");
            let s = tonic::Status::from_header_map(r.headers()).expect("a grpc-status");
            assert_eq!((s.code(), s.message()), (code, message));
        }
    }

    #[test]
    fn constant_time_eq_is_equality() {
        assert!(constant_time_eq(b"", b""));
        assert!(constant_time_eq(b"abcdefgh", b"abcdefgh"));
        assert!(!constant_time_eq(b"abcdefgh", b"abcdefgX"));
        assert!(!constant_time_eq(b"Xbcdefgh", b"abcdefgh"));
        // different lengths, and one a prefix of the other (either way)
        assert!(!constant_time_eq(b"abcdefgh", b"abcdefghi"));
        assert!(!constant_time_eq(b"abcdefghi", b"abcdefgh"));
        assert!(!constant_time_eq(b"abc", b"abcdefgh"));
        assert!(!constant_time_eq(b"", b"a"));
        // zero padding cannot make a shorter string equal a longer one
        assert!(!constant_time_eq(b"abc", b"abc\0"));
        // at the length limit and beyond it
        let max = [b'x'; MAX_SECRET_BYTES];
        assert!(constant_time_eq(&max, &max));
        let over = [b'x'; MAX_SECRET_BYTES + 1];
        assert!(!constant_time_eq(&over, &over));
        assert!(!constant_time_eq(&max, &over));
    }

    #[test]
    fn authenticate_finds_exactly_the_matching_token() {
        let t = Tokens::from_toml(FILE, "t.toml").unwrap();
        assert_eq!(t.len(), 3);
        let c = t.authenticate(b"station-secret-0123456789").unwrap();
        assert_eq!(c.name, "station");
        assert_eq!(
            c.scopes,
            Scopes {
                plan: true,
                control: true,
                operator: false
            }
        );
        assert_eq!(
            t.authenticate(b"plan-secret-0123456789").unwrap().name,
            "planner"
        );
        assert_eq!(
            t.authenticate(b"viewer-secret-0123456789").unwrap().scopes,
            Scopes::default()
        );
        for bogus in [
            &b"plan-secret-012345678"[..], // prefix
            b"plan-secret-01234567890",    // extension
            b"plan-secret-0123456788",     // last byte differs
            b"",
            &[b'p'; MAX_SECRET_BYTES + 10], // too long
        ] {
            assert!(t.authenticate(bogus).is_none(), "{bogus:?}");
        }
    }

    #[test]
    fn debug_never_shows_secrets() {
        let t = Tokens::from_toml(FILE, "t.toml").unwrap();
        let shown = format!("{t:?}");
        assert!(shown.contains("planner"), "{shown}");
        assert!(!shown.contains("secret-0123"), "{shown}");
    }

    #[test]
    fn tokens_file_errors_name_the_entry() {
        let entry = |name: &str, secret: &str, scopes: &str| {
            format!("[[token]]\nname = {name:?}\nsecret = {secret:?}\nscopes = {scopes}\n")
        };
        let good = entry("a", "aaaaaaaaaaaaaaaaaaaa", r#"["plan"]"#);
        let cases = [
            (
                good.clone() + &entry("a", "bbbbbbbbbbbbbbbbbbbb", "[]"),
                "token 2 (\"a\"): name is also used by token 1",
            ),
            (
                good.clone() + &entry("b", "short", "[]"),
                "token 2 (\"b\"): secret has 5 bytes; at least 16 are required",
            ),
            (entry("c", "", "[]"), "token 1 (\"c\"): secret is empty"),
            (
                entry(" ", "cccccccccccccccccccc", "[]"),
                "token 1 (\" \"): name is empty",
            ),
            (
                good.clone() + &entry("d", "dddddddddddddddddddd", r#"["plan", "fly"]"#),
                "token 2 (\"d\"): unknown scope \"fly\" (known: plan, control, operator)",
            ),
            (
                good.clone() + &entry("e", "aaaaaaaaaaaaaaaaaaaa", "[]"),
                "token 2 (\"e\"): secret is the same as token 1's",
            ),
            (
                entry("f", "has spaces in the secret", "[]"),
                "token 1 (\"f\"): secret must be visible ASCII",
            ),
            (
                entry("g", &"g".repeat(MAX_SECRET_BYTES + 1), "[]"),
                "token 1 (\"g\"): secret has 257 bytes; at most 256 are allowed",
            ),
            (String::new(), "t.toml: no [[token]] entries"),
        ];
        for (text, expected) in cases {
            let e = Tokens::from_toml(&text, "t.toml").unwrap_err().to_string();
            assert!(e.starts_with("tokens file t.toml"), "{e}");
            assert!(e.contains(expected), "{e:?} lacks {expected:?}");
        }
    }

    #[test]
    fn syntax_errors_give_the_line_but_not_the_text() {
        let text = "[[token]]\nname = \"a\"\nsecret = \"topsecret-value-123\nscopes = []\n";
        let e = Tokens::from_toml(text, "t.toml").unwrap_err();
        let shown = e.to_string();
        assert!(
            matches!(e, TokenFileError::Syntax { line: 3, .. }),
            "{shown}"
        );
        assert!(!shown.contains("topsecret"), "{shown}");
        let unknown = "[[token]]\nname = \"a\"\nsecret = \"aaaaaaaaaaaaaaaaaaaa\"\nscopes = []\nrole = \"x\"\n";
        let shown = Tokens::from_toml(unknown, "t.toml")
            .unwrap_err()
            .to_string();
        assert!(shown.contains("role"), "{shown}");
    }

    #[test]
    fn paths_map_to_their_scope() {
        use Requirement::*;
        for (path, need) in [
            ("/grpc.health.v1.Health/Check", Nothing),
            ("/grpc.health.v1.Health/Watch", Nothing),
            ("/fwav.v1.PlanningService/PlanTrajectory", Plan),
            ("/fwav.v1.FlatnessService/EvaluateFlatness", Plan),
            ("/fwav.v1.FlatnessService/StreamFlatness", Plan),
            ("/fwav.v1.SimulationService/SimulateFlight", Plan),
            ("/fwav.v1.SimulationService/StreamSimulation", Plan),
            ("/fwav.v1.EvaluationService/EvaluateTracking", Plan),
            ("/fwav.v1.ControlService/TrackControl", Control),
            ("/fwav.v1.FleetService/ListSessions", Operator),
            ("/fwav.v1.FleetService/WatchSessions", Operator),
            ("/fwav.v1.FleetService/CommandSession", Operator),
            ("/fwav.v1.FleetService/GetSessionTrajectory", Operator),
            ("/fwav.v1.InfoService/GetServerInfo", AnyToken),
            (
                "/grpc.reflection.v1.ServerReflection/ServerReflectionInfo",
                AnyToken,
            ),
            (
                "/grpc.reflection.v1alpha.ServerReflection/ServerReflectionInfo",
                AnyToken,
            ),
            ("/fwav.v2.PlanningService/PlanTrajectory", AnyToken),
            ("/grpc.health.v1.HealthX/Check", AnyToken),
            ("/", AnyToken),
            ("", AnyToken),
        ] {
            assert_eq!(Requirement::of(path), need, "{path}");
        }
    }

    #[test]
    fn authorize_refuses_without_detail() {
        let t = Tokens::from_toml(FILE, "t.toml").unwrap();
        let track = "/fwav.v1.ControlService/TrackControl";
        let plan = "/fwav.v1.PlanningService/PlanTrajectory";
        let info = "/fwav.v1.InfoService/GetServerInfo";
        let none = http::HeaderMap::new();
        for (headers, path) in [
            (none.clone(), plan),
            (none.clone(), info),
            (headers("Bearer nope-nope-nope-nope-nope"), plan),
            (headers("Basic plan-secret-0123456789"), plan),
            (headers("Bearer"), plan),
            (headers("Bearer "), plan),
            (headers("plan-secret-0123456789"), plan),
        ] {
            let s = authorize(Some(&t), path, &headers).unwrap_err();
            assert_eq!(s.code(), tonic::Code::Unauthenticated);
            assert_eq!(s.message(), "missing or invalid credentials");
            let (reason, _, meta) = status::error_info(&s).unwrap();
            assert_eq!((reason.as_str(), meta.len()), ("UNAUTHENTICATED", 0));
        }
        let mut twice = headers("Bearer plan-secret-0123456789");
        twice.append(
            http::header::AUTHORIZATION,
            "Bearer station-secret-0123456789".parse().unwrap(),
        );
        assert_eq!(
            authorize(Some(&t), plan, &twice).unwrap_err().code(),
            tonic::Code::Unauthenticated
        );
        let planner = headers("Bearer plan-secret-0123456789");
        let s = authorize(Some(&t), track, &planner).unwrap_err();
        assert_eq!(s.code(), tonic::Code::PermissionDenied);
        assert_eq!(
            s.message(),
            "this token may not call fwav.v1.ControlService/TrackControl"
        );
        assert!(!s.message().contains("planner"));
        let (reason, _, meta) = status::error_info(&s).unwrap();
        assert_eq!(reason, "SCOPE_MISSING");
        assert_eq!(meta.get("scope").map(String::as_str), Some("control"));
        // an unknown method is not echoed
        let s = authorize(Some(&t), "/fwav.v1.ControlService/<script>", &planner).unwrap_err();
        assert_eq!(
            s.message(),
            "this token may not call fwav.v1.ControlService"
        );
        assert_eq!(authorize(Some(&t), plan, &planner).unwrap().name, "planner");
        assert_eq!(
            authorize(Some(&t), plan, &headers("bearer  plan-secret-0123456789"))
                .unwrap()
                .name,
            "planner"
        );
        let viewer = headers("Bearer viewer-secret-0123456789");
        assert_eq!(authorize(Some(&t), info, &viewer).unwrap().name, "viewer");
        assert_eq!(
            authorize(Some(&t), plan, &viewer).unwrap_err().code(),
            tonic::Code::PermissionDenied
        );
        let station = headers("Bearer station-secret-0123456789");
        assert_eq!(
            authorize(Some(&t), track, &station).unwrap().name,
            "station"
        );
        // health needs nothing, and a caller without a token there has no scope
        let health = "/grpc.health.v1.Health/Check";
        assert_eq!(
            authorize(Some(&t), health, &none).unwrap().scopes,
            Scopes::default()
        );
        assert_eq!(
            authorize(Some(&t), health, &station).unwrap().name,
            "station"
        );
        // without tokens: everyone is anonymous
        assert_eq!(authorize(None, track, &none).unwrap(), Caller::anonymous());
    }
}
