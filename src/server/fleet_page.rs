//! The operator's fleet page on the admin listener, and the small HTTP
//! bridge it calls `fwav.v1.FleetService` through.
//!
//! Principal type: [`FleetPage`] (its [`FleetPage::routes`] are merged into
//! the admin router). Routes:
//!
//! | route | what |
//! |---|---|
//! | `GET /` | the page (HTML; `fleet.js` and `fleet.css` beside it) |
//! | `GET /api/sessions` | `ListSessions`' answer in proto3 JSON (`ListSessionsResponse`, proto field names as everywhere in fwav's JSON) |
//! | `GET /api/sessions/{id}/path` | the session's reference path, sampled for drawing (see [`ReferencePath`]) |
//! | `POST /api/sessions/{id}/command` | `CommandSession`: body a proto3 JSON `CommandSessionRequest` without (or with the same) `session_id`, e.g. `{"action": "OPERATOR_ACTION_HOLD", "reason": "from the page"}`; answer the `CommandSessionResponse` |
//!
//! The page, its script and its style are embedded in the binary (no CDN, no
//! front-end dependency): it polls `/api/sessions` five times a second,
//! draws a top view (x right, y up, inertial frame, metres) of every
//! session's reference path, its flown path (kept by the page from the
//! positions it has seen, so it starts when the page opens), its position
//! and heading, and a row per session with HOLD, RESUME and ABORT buttons.
//!
//! **The API routes call the same handlers as the gRPC service**
//! ([`FleetApi`]), after the same check: with a tokens file the request
//! needs `Authorization: Bearer <secret>` of a token with the `operator`
//! scope (`401` without a valid token, `403` without the scope; the page
//! asks for the token and keeps it in the tab's `sessionStorage`). A
//! `POST` must be `Content-Type: application/json` (a cross-site HTML form
//! cannot send that without a CORS preflight, which this listener never
//! grants). Errors are JSON `{"code": "<gRPC code>", "message": ...}` (plus
//! the ErrorInfo `reason` and `metadata` when the status has them) with the
//! HTTP status of that code ([`http_status`]). The admin listener has no
//! TLS: put it on loopback (the default) or behind a TLS proxy when tokens
//! cross a network.
//!
//! ```no_run
//! # async fn demo() -> Result<(), fwav::server::ServerError> {
//! use fwav::server::{RunningServer, ServerConfig};
//! let config = ServerConfig {
//!     admin: Some("127.0.0.1:9090".parse().unwrap()),
//!     ..ServerConfig::default()
//! };
//! let server = RunningServer::start(config).await?;
//! // open http://127.0.0.1:9090/ ; curl http://127.0.0.1:9090/api/sessions
//! # server.shutdown().await?;
//! # Ok(()) }
//! ```

use std::sync::Arc;

use axum::body::Bytes;
use axum::extract::{DefaultBodyLimit, Path};
use axum::http::{HeaderMap, StatusCode, header};
use axum::response::{IntoResponse, Response};
use axum::routing::{get, post};
use serde::Serialize;
use tonic::{Code, Request};

use super::auth::{Tokens, authorize};
use super::telemetry::code_name;
use crate::api::fleet::FleetApi;
use crate::api::pb;
use crate::api::pb::fleet_service_server::FleetService;
use crate::api::{ServiceContext, status};

/// The page (HTML).
const INDEX_HTML: &str = include_str!("page/index.html");
/// The page's script.
const FLEET_JS: &str = include_str!("page/fleet.js");
/// The page's style sheet.
const FLEET_CSS: &str = include_str!("page/fleet.css");

/// Points of a [`ReferencePath`] (uniform in time, ends included).
pub const PATH_SAMPLES: usize = 241;

/// Largest `POST` body, bytes (a command is well under 1 KiB).
pub const MAX_COMMAND_BODY_BYTES: usize = 8 * 1024;

/// `Content-Security-Policy` of the page: its own script, style and API only.
const PAGE_CSP: &str = "default-src 'none'; script-src 'self'; style-src 'self'; \
     connect-src 'self'; img-src 'self' data:; base-uri 'none'; form-action 'none'; \
     frame-ancestors 'none'";

/// A session's reference path for drawing: positions at [`PATH_SAMPLES`]
/// times uniform over the trajectory, with the session's origin applied
/// (reference = trajectory + origin, as the controller flies it).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ReferencePath {
    /// The session id.
    pub session_id: String,
    /// Duration of the trajectory, s.
    pub duration_s: f64,
    /// The translation applied, m (inertial); `None` before the session
    /// tracked (the points are then the trajectory as given).
    pub origin_m: Option<[f64; 3]>,
    /// Positions, m (inertial, z up).
    pub points_m: Vec<[f64; 3]>,
}

/// The fleet page and its bridge over one server's fleet registry.
#[derive(Debug, Clone)]
pub struct FleetPage {
    ctx: Arc<ServiceContext>,
    api: FleetApi,
    tokens: Option<Arc<Tokens>>,
}

impl FleetPage {
    /// A page over the server's context (its registry is `ctx.fleet`),
    /// checking `tokens` as the gRPC server does (`None`: no tokens, every
    /// caller is anonymous with every scope).
    pub fn new(ctx: Arc<ServiceContext>, tokens: Option<Arc<Tokens>>) -> Self {
        Self {
            api: FleetApi::new(ctx.clone()),
            ctx,
            tokens,
        }
    }

    /// Whether the bridge checks tokens (a tokens file is configured).
    pub fn checks_tokens(&self) -> bool {
        self.tokens.is_some()
    }

    /// The page's routes (see the module docs).
    pub fn routes(self) -> axum::Router {
        let page = Arc::new(self);
        let (list, path, command) = (page.clone(), page.clone(), page);
        axum::Router::new()
            .route("/", get(index))
            .route("/index.html", get(index))
            .route("/fleet.js", get(script))
            .route("/fleet.css", get(style))
            .route(
                "/api/sessions",
                get(move |headers: HeaderMap| async move { list.list(&headers).await }),
            )
            .route(
                "/api/sessions/{id}/path",
                get(
                    move |Path(id): Path<String>, headers: HeaderMap| async move {
                        path.path(&id, &headers)
                    },
                ),
            )
            .route(
                "/api/sessions/{id}/command",
                post(
                    move |Path(id): Path<String>, headers: HeaderMap, body: Bytes| async move {
                        command.command(&id, &headers, &body).await
                    },
                )
                .layer(DefaultBodyLimit::max(MAX_COMMAND_BODY_BYTES)),
            )
    }

    /// `GET /api/sessions`.
    async fn list(&self, headers: &HeaderMap) -> Response {
        let caller = match authorize(
            self.tokens.as_deref(),
            "/fwav.v1.FleetService/ListSessions",
            headers,
        ) {
            Ok(c) => c,
            Err(s) => return error_response(&s),
        };
        let mut request = Request::new(pb::ListSessionsRequest {});
        request.extensions_mut().insert(caller);
        match self.api.list_sessions(request).await {
            Ok(r) => json_response(StatusCode::OK, &r.into_inner()),
            Err(s) => error_response(&s),
        }
    }

    /// `GET /api/sessions/{id}/path`.
    fn path(&self, id: &str, headers: &HeaderMap) -> Response {
        if let Err(s) = authorize(
            self.tokens.as_deref(),
            "/fwav.v1.FleetService/GetSessionTrajectory",
            headers,
        ) {
            return error_response(&s);
        }
        match self.ctx.fleet.get(id) {
            Some(record) => {
                let trajectory = &record.info.trajectory;
                let origin = record.origin();
                let shift = origin.unwrap_or_else(nalgebra::Vector3::zeros);
                let duration = trajectory.duration();
                let points_m = (0..PATH_SAMPLES)
                    .map(|i| {
                        let t = duration * i as f64 / (PATH_SAMPLES - 1) as f64;
                        let p = trajectory.position(t) + shift;
                        [p.x, p.y, p.z]
                    })
                    .collect();
                json_response(
                    StatusCode::OK,
                    &ReferencePath {
                        session_id: record.info.id.clone(),
                        duration_s: duration,
                        origin_m: origin.map(|o| [o.x, o.y, o.z]),
                        points_m,
                    },
                )
            }
            None => error_response(&status::session_not_found(
                id,
                &crate::fleet::CommandError::NotFound(id.to_owned()).to_string(),
            )),
        }
    }

    /// `POST /api/sessions/{id}/command`.
    async fn command(&self, id: &str, headers: &HeaderMap, body: &[u8]) -> Response {
        let caller = match authorize(
            self.tokens.as_deref(),
            "/fwav.v1.FleetService/CommandSession",
            headers,
        ) {
            Ok(c) => c,
            Err(s) => return error_response(&s),
        };
        let mut r = match command_request(id, headers, body) {
            Ok(r) => r,
            Err(s) => return error_response(&s),
        };
        r.session_id = id.to_owned();
        let mut request = Request::new(r);
        request.extensions_mut().insert(caller);
        match self.api.command_session(request).await {
            Ok(r) => json_response(StatusCode::OK, &r.into_inner()),
            Err(s) => error_response(&s),
        }
    }
}

/// The `CommandSessionRequest` of a `POST` body (JSON, at most
/// [`MAX_COMMAND_BODY_BYTES`]), whose `session_id`, if given, must be `id`.
fn command_request(
    id: &str,
    headers: &HeaderMap,
    body: &[u8],
) -> Result<pb::CommandSessionRequest, tonic::Status> {
    let json = headers
        .get(header::CONTENT_TYPE)
        .and_then(|v| v.to_str().ok())
        .and_then(|v| v.split(';').next())
        .is_some_and(|v| v.trim().eq_ignore_ascii_case("application/json"));
    if !json {
        return Err(tonic::Status::invalid_argument(
            "the body must be JSON: send Content-Type: application/json",
        ));
    }
    if body.len() > MAX_COMMAND_BODY_BYTES {
        return Err(tonic::Status::invalid_argument(format!(
            "the body has {} bytes; at most {MAX_COMMAND_BODY_BYTES}",
            body.len()
        )));
    }
    let bad = |m: String| tonic::Status::invalid_argument(m);
    let value: serde_json::Value =
        serde_json::from_slice(body).map_err(|e| bad(format!("the body is not JSON: {e}")))?;
    let Some(fields) = value.as_object() else {
        return Err(bad(
            "the body must be a JSON object (a CommandSessionRequest)".into(),
        ));
    };
    let mut r = pb::CommandSessionRequest::default();
    for (name, v) in fields {
        // proto3 JSON: the proto field name or its lowerCamelCase form
        match name.as_str() {
            "session_id" | "sessionId" => {
                r.session_id = v
                    .as_str()
                    .ok_or_else(|| bad(format!("session_id: must be a string, got {v}")))?
                    .to_owned();
            }
            "action" => {
                let a: pb::OperatorAction =
                    serde_json::from_value(v.clone()).map_err(|e| bad(format!("action: {e}")))?;
                r.action = a as i32;
            }
            "reason" => {
                r.reason = v
                    .as_str()
                    .ok_or_else(|| bad(format!("reason: must be a string, got {v}")))?
                    .to_owned();
            }
            other => {
                return Err(bad(format!(
                    "{other:?}: unknown field; a CommandSessionRequest has session_id, action and reason"
                )));
            }
        }
    }
    if !r.session_id.is_empty() && r.session_id != id {
        return Err(bad(format!(
            "session_id: {:?} differs from the path's session {id:?}",
            r.session_id
        )));
    }
    Ok(r)
}

/// The HTTP status of a gRPC code, as the page's bridge answers it.
pub fn http_status(code: Code) -> StatusCode {
    match code {
        Code::Ok => StatusCode::OK,
        Code::InvalidArgument | Code::OutOfRange | Code::FailedPrecondition => {
            StatusCode::BAD_REQUEST
        }
        Code::Unauthenticated => StatusCode::UNAUTHORIZED,
        Code::PermissionDenied => StatusCode::FORBIDDEN,
        Code::NotFound => StatusCode::NOT_FOUND,
        Code::AlreadyExists | Code::Aborted => StatusCode::CONFLICT,
        Code::ResourceExhausted => StatusCode::TOO_MANY_REQUESTS,
        Code::Unavailable => StatusCode::SERVICE_UNAVAILABLE,
        Code::DeadlineExceeded => StatusCode::GATEWAY_TIMEOUT,
        Code::Unimplemented => StatusCode::NOT_IMPLEMENTED,
        Code::Cancelled | Code::Unknown | Code::Internal | Code::DataLoss => {
            StatusCode::INTERNAL_SERVER_ERROR
        }
    }
}

/// The JSON error body: the gRPC code's name, its message, and the
/// `google.rpc.ErrorInfo` reason and metadata when the status has them
/// (e.g. `SCOPE_MISSING` with `scope: operator`).
#[derive(Serialize)]
struct ErrorBody<'a> {
    code: &'static str,
    message: &'a str,
    #[serde(skip_serializing_if = "Option::is_none")]
    reason: Option<String>,
    #[serde(skip_serializing_if = "Option::is_none")]
    metadata: Option<std::collections::BTreeMap<String, String>>,
}

fn error_response(s: &tonic::Status) -> Response {
    let info = status::error_info(s);
    json_response(
        http_status(s.code()),
        &ErrorBody {
            code: code_name(s.code()),
            message: s.message(),
            reason: info.as_ref().map(|(r, _, _)| r.clone()),
            metadata: info
                .map(|(_, _, m)| m.into_iter().collect())
                .filter(|m: &std::collections::BTreeMap<_, _>| !m.is_empty()),
        },
    )
}

fn json_response<T: Serialize>(code: StatusCode, value: &T) -> Response {
    match serde_json::to_vec(value) {
        Ok(body) => (
            code,
            [
                (header::CONTENT_TYPE, "application/json"),
                (header::CACHE_CONTROL, "no-store"),
            ],
            body,
        )
            .into_response(),
        Err(e) => (
            StatusCode::INTERNAL_SERVER_ERROR,
            format!("cannot encode the answer: {e}\n"),
        )
            .into_response(),
    }
}

/// An embedded file with its content type (and the page's CSP when
/// `csp`), revalidated on every load.
fn asset(content_type: &'static str, body: &'static str, csp: bool) -> Response {
    let mut r = (
        [
            (header::CONTENT_TYPE, content_type),
            (header::X_CONTENT_TYPE_OPTIONS, "nosniff"),
            (header::CACHE_CONTROL, "no-cache"),
        ],
        body,
    )
        .into_response();
    if csp {
        r.headers_mut().insert(
            header::CONTENT_SECURITY_POLICY,
            header::HeaderValue::from_static(PAGE_CSP),
        );
    }
    r
}

async fn index() -> Response {
    asset("text/html; charset=utf-8", INDEX_HTML, true)
}

async fn script() -> Response {
    asset("text/javascript; charset=utf-8", FLEET_JS, false)
}

async fn style() -> Response {
    asset("text/css; charset=utf-8", FLEET_CSS, false)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_code_maps_to_an_error_status_except_ok() {
        for c in 1..=16 {
            let code = Code::from_i32(c);
            assert!(http_status(code).as_u16() >= 400, "{code:?}");
            assert_ne!(code_name(code), "OK");
        }
        assert_eq!(http_status(Code::NotFound), StatusCode::NOT_FOUND);
    }

    #[test]
    fn a_command_body_must_be_json_naming_the_same_session() {
        let mut h = HeaderMap::new();
        let body = br#"{"action":"OPERATOR_ACTION_HOLD","reason":"r"}"#;
        let e = command_request("s1", &h, body).unwrap_err();
        assert!(e.message().contains("Content-Type"), "{e:?}");
        h.insert(
            header::CONTENT_TYPE,
            "application/json; charset=utf-8".parse().unwrap(),
        );
        let r = command_request("s1", &h, body).unwrap();
        assert_eq!(r.action, pb::OperatorAction::Hold as i32);
        assert_eq!(r.reason, "r");
        let other = br#"{"session_id":"s2","action":"OPERATOR_ACTION_HOLD"}"#;
        let e = command_request("s1", &h, other).unwrap_err();
        assert!(e.message().contains("s2"), "{e:?}");
        let e = command_request("s1", &h, b"{not json").unwrap_err();
        assert_eq!(e.code(), Code::InvalidArgument);
        let big = vec![b' '; MAX_COMMAND_BODY_BYTES + 1];
        let e = command_request("s1", &h, &big).unwrap_err();
        assert!(e.message().contains("at most"), "{e:?}");
    }
}
