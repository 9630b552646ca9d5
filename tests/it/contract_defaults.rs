//! The documented defaults are part of the fwav.v1 contract: GetServerInfo's
//! defaults must equal the checked-in table `proto/defaults.json`, and every
//! "Default <number>" written in a proto comment must equal the value the
//! server publishes for that field.
//!
//! A change of a default is a contract change: regenerate the table with
//! `FWAV_BLESS_DEFAULTS=1 cargo test --test it contract_defaults::`, and record
//! the change and its reason in `proto/CHANGES.md`.

use crate::util;

use std::collections::BTreeMap;
use std::path::PathBuf;

use fwav::api::pb;
use serde_json::{Value, json};

/// Limits that depend on the machine (its core count) rather than the
/// contract: left out of the table.
const MACHINE_DEPENDENT: &[&str] = &["max_concurrent_work", "max_queued_work"];

fn root() -> PathBuf {
    util::root()
}

/// The contract's view of GetServerInfo: its defaults, limits and features.
fn table(info: &pb::GetServerInfoResponse) -> Value {
    let mut limits = serde_json::to_value(info.limits.as_ref().expect("limits")).unwrap();
    for k in MACHINE_DEPENDENT {
        limits.as_object_mut().unwrap().remove(*k);
    }
    json!({
        "vehicle": info.default_vehicle,
        "gains": info.default_gains,
        "session_start": info.default_session_start,
        "plan_options": info.default_plan_options,
        "heading_rate_min_speed_m_per_s": info.default_heading_rate_min_speed_m_per_s,
        "limits": limits,
        "supported_features": info.supported_features,
    })
}

async fn server_info() -> pb::GetServerInfoResponse {
    let t = util::spawn_server().await;
    let info = t
        .info()
        .await
        .get_server_info(pb::GetServerInfoRequest {})
        .await
        .expect("GetServerInfo")
        .into_inner();
    t.server.shutdown().await.expect("clean shutdown");
    info
}

#[tokio::test]
async fn server_info_defaults_equal_the_checked_in_table() {
    let got = table(&server_info().await);
    let path = root().join("proto/defaults.json");
    if std::env::var_os("FWAV_BLESS_DEFAULTS").is_some() {
        std::fs::write(&path, serde_json::to_string_pretty(&got).unwrap() + "\n").unwrap();
    }
    let want: Value = serde_json::from_str(
        &std::fs::read_to_string(&path).expect("proto/defaults.json (the contract's defaults)"),
    )
    .expect("proto/defaults.json is JSON");
    let mut diffs = Vec::new();
    diff("", &want, &got, &mut diffs);
    assert!(
        diffs.is_empty(),
        "GetServerInfo's defaults differ from proto/defaults.json (a contract change: \
         bless with FWAV_BLESS_DEFAULTS=1 and record it in proto/CHANGES.md):\n{}",
        diffs.join("\n")
    );
    // The table is not trivially empty: every part is present.
    for part in [
        "vehicle",
        "gains",
        "session_start",
        "plan_options",
        "limits",
    ] {
        assert!(
            want[part].as_object().is_some_and(|o| o.len() >= 3),
            "{part} missing from the table"
        );
    }
}

fn diff(path: &str, want: &Value, got: &Value, out: &mut Vec<String>) {
    match (want, got) {
        (Value::Object(w), Value::Object(g)) => {
            for (k, wv) in w {
                let p = format!("{path}.{k}");
                match g.get(k) {
                    Some(gv) => diff(&p, wv, gv, out),
                    None => out.push(format!("{p}: table {wv}, server: absent")),
                }
            }
            for k in g.keys().filter(|k| !w.contains_key(*k)) {
                out.push(format!("{path}.{k}: not in the table, server {}", g[k]));
            }
        }
        (w, g) if w != g => out.push(format!("{path}: table {w}, server {g}")),
        _ => {}
    }
}

/// `(message, field) -> number` for every field whose comment says
/// "Default <number>" (a plain number; expressions like 2*pi*8 are skipped).
fn documented_defaults() -> BTreeMap<(String, String), f64> {
    let mut out = BTreeMap::new();
    let dir = root().join("proto/fwav/v1");
    let mut files: Vec<_> = std::fs::read_dir(&dir)
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|e| e == "proto"))
        .collect();
    files.sort();
    for f in files {
        let text = std::fs::read_to_string(&f).unwrap();
        let mut message: Vec<String> = Vec::new();
        let mut comment = String::new();
        for line in text.lines() {
            let l = line.trim();
            if let Some(c) = l.strip_prefix("//") {
                comment.push(' ');
                comment.push_str(c.trim());
                continue;
            }
            if let Some(rest) = l.strip_prefix("message ") {
                message.push(rest.trim_end_matches(['{', ' ']).to_owned());
            } else if l.starts_with("enum ") {
                message.push("#enum".to_owned());
            } else if l.starts_with("oneof ") {
                message.push(String::new());
            } else if l == "}" {
                message.pop();
            } else if let Some(eq) = l.find(" = ")
                && l.ends_with(';')
                && let Some(name) = l[..eq].split_whitespace().last()
                && let Some(n) = default_in(&comment)
                && message.last().is_some_and(|m| m != "#enum")
                && let Some(m) = message.iter().rev().find(|m| !m.is_empty())
            {
                out.insert((m.clone(), name.to_owned()), n);
            }
            comment.clear();
        }
    }
    out
}

/// The number after the first "Default " in `comment`, if it is a plain
/// number (followed by a space, a period, a semicolon, a parenthesis or the end).
fn default_in(comment: &str) -> Option<f64> {
    let at = comment.find("Default ")? + "Default ".len();
    let rest = &comment[at..];
    let end = rest
        .find(|c: char| !(c.is_ascii_digit() || "+-.e".contains(c)))
        .unwrap_or(rest.len());
    let next = rest[end..].chars().next();
    if !matches!(next, None | Some(' ' | ';' | ')' | ',')) {
        return None;
    }
    rest[..end].trim_end_matches('.').parse().ok()
}

#[tokio::test]
async fn every_default_written_in_a_proto_comment_is_the_one_published() {
    let t = table(&server_info().await);
    // Where each message's published defaults are in the table.
    let at: BTreeMap<&str, &Value> = [
        ("VehicleParameters", &t["vehicle"]),
        ("ControllerGains", &t["gains"]),
        ("SessionStart", &t["session_start"]),
        ("StateEstimation", &t["session_start"]["state_estimation"]),
        ("OutputMapping", &t["session_start"]["output"]),
        ("PlanOptions", &t["plan_options"]),
    ]
    .into_iter()
    .collect();
    let mut checked = 0;
    let mut wrong = Vec::new();
    for ((message, field), documented) in documented_defaults() {
        let published = if message == "PlanLimits" && field == "heading_rate_min_speed_m_per_s" {
            t["heading_rate_min_speed_m_per_s"].as_f64()
        } else if let Some(v) = at.get(message.as_str()) {
            v[field.as_str()].as_f64()
        } else {
            continue;
        };
        let Some(published) = published else {
            wrong.push(format!(
                "{message}.{field}: documented {documented}, not published"
            ));
            continue;
        };
        checked += 1;
        if (published - documented).abs() > 1e-12 * documented.abs().max(1.0) {
            wrong.push(format!(
                "{message}.{field}: documented Default {documented}, published {published}"
            ));
        }
    }
    assert!(wrong.is_empty(), "{}", wrong.join("\n"));
    // The parser found the documented defaults (a broken parser must fail).
    assert!(checked >= 20, "only {checked} documented defaults checked");
}

#[test]
fn default_parser_reads_numbers_and_skips_expressions() {
    assert_eq!(default_in("x. Default 0.5."), Some(0.5));
    assert_eq!(default_in("Default 1e-3."), Some(1e-3));
    assert_eq!(default_in("Default 10 (as flown)"), Some(10.0));
    assert_eq!(default_in("Default 2*pi*8."), None);
    assert_eq!(default_in("Default: the first sample."), None);
    assert_eq!(default_in("no default here"), None);
}
