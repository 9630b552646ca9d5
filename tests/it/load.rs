//! `fwav load --rpc track --rate-hz R` (`fwav::cli::paced`): the paced
//! mode's schedule and report, at a small scale against an in-process
//! server. Bounds are generous: the machine is shared and slow (dev
//! profile), so only the schedule's counts are asserted tightly.

use crate::util;

use std::time::Duration;

use clap::Parser;
use fwav::cli::{Cli, Command, load, paced};

/// The `fwav load` arguments of `flags` against `server`.
fn load_args(server: &util::TestServer, flags: &[&str]) -> load::LoadArgs {
    let addr = format!("http://{}", server.addr);
    let mut argv = vec!["fwav", "load", "--addr", &addr, "--rpc", "track"];
    argv.extend_from_slice(flags);
    match Cli::try_parse_from(argv).expect("flags parse").command {
        Command::Load(a) => a,
        other => panic!("not a load command: {other:?}"),
    }
}

/// Runs the paced mode as `fwav load` does.
async fn run_paced(args: &load::LoadArgs) -> paced::PacedReport {
    let mut cfg = load::paced_config(args, args.rate_hz.unwrap()).expect("valid flags");
    // The server runs in this process: its memory is ours.
    cfg.server_pid = Some(std::process::id());
    let channels = load::connect(args, load::connections(args))
        .await
        .expect("connects");
    paced::run(cfg, channels, Some(load::watch_connector(args)))
        .await
        .expect("runs")
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn paced_sessions_send_on_schedule_and_report_late_and_percentiles() {
    let server = util::spawn_server().await;
    let args = load_args(
        &server,
        &[
            "--concurrency",
            "4",
            "--rate-hz",
            "50",
            "--duration-s",
            "1",
            "--warmup-s",
            "0.2",
            "--connections",
            "2",
        ],
    );
    let r = run_paced(&args).await;
    let json = serde_json::to_value(&r).unwrap();
    assert_eq!(r.sessions_accepted, 4, "{json:#}");
    assert_eq!(r.connections, 2);
    assert!(r.errors.is_empty(), "{json:#}");
    assert_eq!(r.unexpected, 0, "{json:#}");
    assert_eq!(r.sessions_drained, 0);
    // The schedule: 50 states per session due in the 1 s window (each
    // session's phase is a fraction of a period; rounding at the edges
    // moves at most one state per session).
    assert!((4 * 49..=4 * 51).contains(&r.states_scheduled), "{json:#}");
    assert_eq!(r.states_sent + r.states_skipped, r.states_scheduled);
    assert_eq!(r.states_skipped, 0, "a 64-state queue at 50 Hz: {json:#}");
    // Every state sent is answered (the answer timeout is 2 s).
    assert_eq!(r.commands + r.unanswered, r.states_sent, "{json:#}");
    assert_eq!(r.unanswered, 0, "{json:#}");
    assert_eq!(r.answered_after_timeout, 0, "{json:#}");
    assert!(r.late <= r.commands);
    assert!(
        (r.throughput_per_s - r.commands as f64).abs() < 1e-9,
        "1 s window"
    );
    // The report's fields, as printed.
    for key in ["late", "unanswered", "states_scheduled", "throughput_per_s"] {
        assert!(json.get(key).is_some(), "{key} missing: {json:#}");
    }
    for p in ["p50", "p90", "p99", "p999", "max"] {
        assert!(json["latency_us"][p].is_number(), "{p}: {json:#}");
    }
    let l = &r.latency_us;
    assert!(0.0 < l.p50 && l.p50 <= l.p90 && l.p90 <= l.p99 && l.p99 <= l.p999 && l.p999 <= l.max);
    // Round trips on loopback: far below a second even on a loaded machine.
    assert!(l.p50 < 1e6, "{json:#}");
    let m = r.memory.as_ref().expect("memory with a server pid");
    assert!(m.before_kib > 0 && m.sessions_open_kib > 0 && m.after_run_kib > 0);
    assert!(m.per_session_kib.is_finite());
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_drained_paced_session_is_counted_drained_not_unexpected_or_failed() {
    let server = util::spawn_server().await;
    let args = load_args(
        &server,
        &[
            "--concurrency",
            "3",
            "--rate-hz",
            "50",
            "--duration-s",
            "4",
            "--warmup-s",
            "0",
        ],
    );
    let shutdown = server.server.shutdown_signal();
    let stopper = tokio::spawn(async move {
        tokio::time::sleep(Duration::from_millis(1500)).await;
        shutdown.trigger();
    });
    let r = run_paced(&args).await;
    stopper.await.unwrap();
    let json = serde_json::to_value(&r).unwrap();
    assert_eq!(r.sessions_drained, 3, "{json:#}");
    assert_eq!(
        r.unexpected, 0,
        "the shutdown command answers no state: {json:#}"
    );
    assert!(r.errors.is_empty(), "a drain is not an error: {json:#}");
    assert!(
        r.commands > 0 && r.commands <= r.states_scheduled,
        "{json:#}"
    );
    // It stopped at the drain, not at the end of the 4 s schedule.
    assert!(r.states_scheduled < 3 * 200, "{json:#}");
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn fleet_watchers_run_beside_the_paced_sessions_and_are_counted() {
    let server = util::spawn_server().await;
    let args = load_args(
        &server,
        &[
            "--concurrency",
            "3",
            "--rate-hz",
            "50",
            "--duration-s",
            "1",
            "--warmup-s",
            "0.2",
            "--watchers",
            "2",
            "--watch-rate-hz",
            "10",
        ],
    );
    let r = run_paced(&args).await;
    let json = serde_json::to_value(&r).unwrap();
    assert_eq!(r.sessions_accepted, 3, "{json:#}");
    assert!(r.errors.is_empty(), "{json:#}");
    let w = r.watch.as_ref().expect("a watch report");
    assert_eq!((w.watchers, w.opened), (2, 2), "{json:#}");
    assert!(w.errors.is_empty(), "{json:#}");
    // 1.3 s at 10 Hz, a snapshot at once: about 14 each; generous bounds.
    assert!(
        (2 * 5..=2 * 16).contains(&(w.snapshots + w.missed_snapshots)),
        "{json:#}"
    );
    // Every session was open for the whole watch: 3 records a snapshot
    // (but for a snapshot or two per watcher taken at the schedule's end,
    // as the sessions close).
    assert!(w.records <= 3 * w.snapshots, "{json:#}");
    assert!(w.records + 2 * 3 * 2 >= 3 * w.snapshots, "{json:#}");
    assert!(json["watch"]["missed_events"].is_number());

    // Without watchers there is no watch report; out-of-range flags are refused.
    let plain = load_args(&server, &["--rate-hz", "50"]);
    assert_eq!(load::paced_config(&plain, 50.0).unwrap().watchers, 0);
    for bad in [["--watchers", "65"], ["--watch-rate-hz", "0.5"]] {
        let a = load_args(&server, &["--rate-hz", "50", bad[0], bad[1]]);
        let e = load::paced_config(&a, 50.0).unwrap_err().to_string();
        assert!(e.contains(bad[0]), "{e}");
    }
}
