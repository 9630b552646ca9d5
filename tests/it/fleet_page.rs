//! The fleet page on the admin listener and its HTTP bridge to
//! FleetService: the embedded page and its headers, `/api/sessions` against
//! ListSessions, the sampled reference path against the session's
//! trajectory and origin, commands reaching the owning stream, bad bodies,
//! and the operator scope. (The page itself is driven in headless Chromium
//! by `tests/browser/`, run by `.ci/run`.)

use crate::fleet::{TOKENS, fleet, list, session, state, station_session};
use crate::util;

use std::net::SocketAddr;
use std::sync::Arc;

use fwav::api::pb;
use fwav::server::auth::Tokens;
use fwav::server::fleet_page::PATH_SAMPLES;
use fwav::server::{SecurityConfig, ServerConfig};
use pb::track_control_request::Message as In;

async fn spawn(tokens: Option<&str>) -> (util::TestServer, SocketAddr) {
    let t = util::spawn_server_with(ServerConfig {
        admin: Some("127.0.0.1:0".parse().unwrap()),
        security: SecurityConfig {
            tokens: tokens.map(|s| Arc::new(Tokens::from_toml(s, "tokens.toml").unwrap())),
            ..SecurityConfig::default()
        },
        ..ServerConfig::default()
    })
    .await;
    let admin = t.server.admin_addr().expect("admin listener");
    (t, admin)
}

const JSON: (&str, &str) = ("Content-Type", "application/json");

#[tokio::test]
async fn the_page_its_script_and_style_are_served_from_the_binary() {
    let (t, admin) = spawn(None).await;
    let page = util::http(admin, "GET", "/", &[], "").await;
    assert_eq!(page.status, 200);
    assert_eq!(
        page.header("content-type"),
        Some("text/html; charset=utf-8")
    );
    assert!(
        page.body
            .contains(r#"<script src="fleet.js" defer></script>"#)
    );
    assert!(page.body.contains(r#"<table id="sessions">"#));
    let csp = page.header("content-security-policy").expect("a CSP");
    assert!(csp.contains("script-src 'self'") && csp.contains("default-src 'none'"));
    // Nothing from outside: no absolute URL in the page.
    assert!(!page.body.contains("http://") && !page.body.contains("https://"));
    let js = util::http(admin, "GET", "/fleet.js", &[], "").await;
    assert_eq!(js.status, 200);
    assert!(
        js.header("content-type")
            .unwrap()
            .starts_with("text/javascript")
    );
    assert!(js.body.contains("api/sessions"));
    assert!(
        !js.body.contains("innerHTML"),
        "server values go in as text"
    );
    let css = util::http(admin, "GET", "/fleet.css", &[], "").await;
    assert_eq!(css.status, 200);
    assert!(css.header("content-type").unwrap().starts_with("text/css"));
    assert_eq!(util::http(admin, "GET", "/nope", &[], "").await.status, 404);
    t.server.shutdown().await.unwrap();
}

/// A state on the line at `t` whose attitude is a yaw of `psi` rad.
fn yawed_state(seq: u64, t: f64, psi: f64) -> In {
    let In::State(mut s) = state(seq, t) else {
        unreachable!()
    };
    s.attitude = Some(pb::Quaternion {
        w: (psi / 2.0).cos(),
        x: 0.0,
        y: 0.0,
        z: (psi / 2.0).sin(),
    });
    In::State(s)
}

#[tokio::test]
async fn api_sessions_is_list_sessions_in_json_and_the_path_is_the_placed_trajectory() {
    let (t, admin) = spawn(None).await;
    let empty = util::http(admin, "GET", "/api/sessions", &[], "").await;
    assert_eq!(empty.status, 200);
    assert_eq!(empty.header("cache-control"), Some("no-store"));
    assert!(
        empty.json()["sessions"]
            .as_array()
            .is_none_or(|a| a.is_empty())
    );

    let mut c = t.control().await;
    let (mut s, id) = session(&mut c, "page-1", 3).await;
    s.send(yawed_state(4, 0.08, 0.5)).await;
    s.command().await;

    let j = util::http(admin, "GET", "/api/sessions", &[], "")
        .await
        .json();
    let grpc = list(&mut fleet(&t).await).await;
    let rows = j["sessions"].as_array().expect("sessions");
    assert_eq!(rows.len(), 1);
    assert_eq!(grpc.len(), 1);
    let (r, g) = (&rows[0], &grpc[0]);
    assert_eq!(r["session_id"], id.as_str());
    assert_eq!(r["session_label"], "page-1");
    assert_eq!(r["mode"], "CONTROL_MODE_TRACKING");
    assert_eq!(g.mode(), pb::ControlMode::Tracking);
    // proto3 JSON writes uint64 as a string
    assert_eq!(r["commands_sent"], g.commands_sent.to_string().as_str());
    assert_eq!(g.commands_sent, 4);
    let x = r["position_m"]["x"].as_f64().unwrap();
    assert!((x - 0.4 * 0.08).abs() < 1e-9, "{r}");
    // the heading of the last state (yaw 0.5 rad), in JSON and on gRPC
    let psi = r["heading_rad"].as_f64().expect("heading_rad");
    assert!((psi - 0.5).abs() < 1e-9, "{psi}");
    assert!((g.heading_rad.unwrap() - 0.5).abs() < 1e-9);

    // The path: the line from its origin (the first state's place,
    // (0.008, 0.01, 0)), PATH_SAMPLES points uniform over 10 s.
    let p = util::http(admin, "GET", &format!("/api/sessions/{id}/path"), &[], "").await;
    assert_eq!(p.status, 200);
    let p = p.json();
    assert_eq!(p["session_id"], id.as_str());
    assert_eq!(p["duration_s"], 10.0);
    let o: Vec<f64> = p["origin_m"]
        .as_array()
        .unwrap()
        .iter()
        .map(|v| v.as_f64().unwrap())
        .collect();
    assert!((o[0] - 0.008).abs() < 1e-9 && (o[1] - 0.01).abs() < 1e-9 && o[2].abs() < 1e-9);
    let pts = p["points_m"].as_array().unwrap();
    assert_eq!(pts.len(), PATH_SAMPLES);
    for (i, q) in pts.iter().enumerate() {
        let tt = 10.0 * i as f64 / (PATH_SAMPLES - 1) as f64;
        let want = [0.4 * tt + o[0], o[1], o[2]];
        for k in 0..3 {
            let got = q[k].as_f64().unwrap();
            assert!((got - want[k]).abs() < 1e-9, "point {i}: {q} vs {want:?}");
        }
    }
    let missing = util::http(admin, "GET", "/api/sessions/s999/path", &[], "").await;
    assert_eq!(missing.status, 404);
    assert_eq!(missing.json()["code"], "NOT_FOUND");
    drop(s);
    t.server.shutdown().await.unwrap();
}

#[tokio::test]
async fn a_command_from_the_page_reaches_the_owning_stream() {
    let (t, admin) = spawn(None).await;
    let mut c = t.control().await;
    let (mut s, id) = session(&mut c, "page-2", 2).await;
    let path = format!("/api/sessions/{id}/command");

    // Refused before anything reaches the session.
    let form = util::http(
        admin,
        "POST",
        &path,
        &[("Content-Type", "application/x-www-form-urlencoded")],
        "action=OPERATOR_ACTION_HOLD",
    )
    .await;
    assert_eq!(form.status, 400);
    assert_eq!(form.json()["code"], "INVALID_ARGUMENT");
    let bad = util::http(admin, "POST", &path, &[JSON], r#"{"action": 7}"#).await;
    assert_eq!(bad.status, 400);
    assert!(
        bad.json()["message"].as_str().unwrap().contains("action"),
        "{}",
        bad.body
    );
    let other = util::http(
        admin,
        "POST",
        &path,
        &[JSON],
        r#"{"session_id": "s77", "action": "OPERATOR_ACTION_HOLD"}"#,
    )
    .await;
    assert_eq!(other.status, 400);
    let unknown = util::http(
        admin,
        "POST",
        "/api/sessions/s999/command",
        &[JSON],
        r#"{"action": "OPERATOR_ACTION_HOLD"}"#,
    )
    .await;
    assert_eq!(unknown.status, 404);
    let get = util::http(admin, "GET", &path, &[], "").await;
    assert_eq!(get.status, 405);

    let a = util::http(
        admin,
        "POST",
        &path,
        &[JSON],
        r#"{"action": "OPERATOR_ACTION_HOLD", "reason": "from the page"}"#,
    )
    .await;
    assert_eq!(a.status, 200, "{}", a.body);
    assert_eq!(a.json()["status"], "COMMAND_SESSION_STATUS_ACCEPTED");
    s.send(state(3, 0.06)).await;
    let cmd = s.command().await;
    assert_eq!(cmd.mode(), pb::ControlMode::Holding);
    let o = cmd.operator_override.expect("the operator's override");
    assert_eq!(o.reason, "from the page");
    assert_eq!(o.operator, "anonymous");
    let j = util::http(admin, "GET", "/api/sessions", &[], "")
        .await
        .json();
    assert_eq!(j["sessions"][0]["mode"], "CONTROL_MODE_HOLDING");
    t.server.shutdown().await.unwrap();
}

#[tokio::test]
async fn the_bridge_needs_the_operator_scope_the_page_does_not() {
    let (t, admin) = spawn(Some(TOKENS)).await;
    let (mut s, id) = station_session(&t).await;

    assert_eq!(util::http(admin, "GET", "/", &[], "").await.status, 200);
    let cmd_path = format!("/api/sessions/{id}/command");
    let hold = r#"{"action": "OPERATOR_ACTION_HOLD", "reason": "ops"}"#;
    let none = util::http(admin, "GET", "/api/sessions", &[], "").await;
    assert_eq!(none.status, 401);
    assert_eq!(none.json()["code"], "UNAUTHENTICATED");
    let bogus = [("Authorization", "Bearer not-a-real-secret-000000")];
    assert_eq!(
        util::http(admin, "POST", &cmd_path, &[JSON, bogus[0]], hold)
            .await
            .status,
        401
    );
    for secret in ["planner-secret-0123456789", "station-secret-0123456789"] {
        let auth = format!("Bearer {secret}");
        let h = [("Authorization", auth.as_str())];
        let l = util::http(admin, "GET", "/api/sessions", &h, "").await;
        assert_eq!(l.status, 403, "{secret}");
        let e = l.json();
        assert_eq!(e["code"], "PERMISSION_DENIED");
        assert_eq!(e["reason"], "SCOPE_MISSING");
        assert_eq!(e["metadata"]["scope"], "operator");
        let p = util::http(admin, "GET", &format!("/api/sessions/{id}/path"), &h, "").await;
        assert_eq!(p.status, 403, "{secret}");
        let h = [JSON, ("Authorization", auth.as_str())];
        assert_eq!(
            util::http(admin, "POST", &cmd_path, &h, hold).await.status,
            403
        );
    }
    let ops = [("Authorization", "Bearer operator-secret-0123456789")];
    let l = util::http(admin, "GET", "/api/sessions", &ops, "").await;
    assert_eq!(l.status, 200);
    assert_eq!(l.json()["sessions"][0]["owner"], "token:station");
    let a = util::http(admin, "POST", &cmd_path, &[JSON, ops[0]], hold).await;
    assert_eq!(a.status, 200, "{}", a.body);
    s.send(state(2, 0.04)).await;
    let cmd = s.command().await;
    assert_eq!(cmd.mode(), pb::ControlMode::Holding);
    assert_eq!(cmd.operator_override.unwrap().operator, "ops");
    t.server.shutdown().await.unwrap();
}
