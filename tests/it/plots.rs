//! `--plot` of `fwav plan`, `flatness`, `simulate` and `evaluate`, run as a
//! user would on the examples and the shared flight logs: SVG by default,
//! PNG for `.png` (the figure's size; with the `png` feature, else a clear
//! error before any work), a clear error for other extensions, and a title
//! line naming what was plotted.

use crate::util;

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

/// The figure size, pixels (`fwav::cli::plot::SIZE`).
const SIZE: (u32, u32) = fwav::cli::plot::SIZE;

fn example(name: &str) -> PathBuf {
    util::root().join("examples").join(name)
}

fn fwav(args: &[&str]) -> Command {
    let mut c = Command::new(env!("CARGO_BIN_EXE_fwav"));
    c.args(args).env("FWAV_LOG", "warn");
    c
}

fn run(mut c: Command) -> Output {
    let out = c.output().unwrap();
    assert!(
        out.status.success(),
        "{c:?}: exit {:?}: {}",
        out.status.code(),
        String::from_utf8_lossy(&out.stderr)
    );
    out
}

fn s(p: &Path) -> &str {
    p.to_str().unwrap()
}

/// `fwav plan` of an example request, saved to `dir/NAME.plan.json`.
fn planned(dir: &Path, name: &str) -> PathBuf {
    let out = run(fwav(&["plan", "--request", s(&example(name))]));
    let path = dir.join(format!("{name}.plan.json"));
    std::fs::write(&path, out.stdout).unwrap();
    path
}

/// The file is an SVG document of the figure size whose text includes
/// every one of `texts`.
fn check_svg(path: &Path, texts: &[&str]) {
    let svg = std::fs::read_to_string(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    let body = svg.trim();
    assert!(body.starts_with("<svg"), "{}", &body[..body.len().min(200)]);
    assert!(body.ends_with("</svg>"));
    let (w, h) = SIZE;
    assert!(
        body.contains(&format!("width=\"{w}\"")) && body.contains(&format!("height=\"{h}\"")),
        "size"
    );
    // XML-ish: tags balance, no stray text outside elements
    assert_eq!(svg.matches("<text").count(), svg.matches("</text>").count());
    assert_eq!(svg.matches("<svg").count(), 1);
    for t in texts {
        assert!(svg.contains(t), "{}: no {t:?}", path.display());
    }
}

/// The file is a PNG whose IHDR says the figure size.
fn check_png(path: &Path) {
    let png = std::fs::read(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    assert_eq!(&png[..8], b"\x89PNG\r\n\x1a\n", "PNG signature");
    assert_eq!(&png[12..16], b"IHDR");
    let be = |i: usize| u32::from_be_bytes(png[i..i + 4].try_into().unwrap());
    assert_eq!((be(16), be(20)), SIZE);
    assert!(png.len() > 10_000, "{} bytes: an empty image?", png.len());
}

/// Runs `args` with `--plot` to an SVG and (with the `png` feature) a PNG
/// in `dir` and checks both.
fn plot_both(dir: &Path, stem: &str, args: &[&str], texts: &[&str]) {
    let svg = dir.join(format!("{stem}.svg"));
    let mut c = fwav(args);
    c.arg("--plot").arg(&svg);
    run(c);
    check_svg(&svg, texts);
    if cfg!(feature = "png") {
        let png = dir.join(format!("{stem}.png"));
        let mut c = fwav(args);
        c.arg("--plot").arg(&png);
        run(c);
        check_png(&png);
    }
}

#[test]
fn plan_plots_name_the_request_and_mark_start_and_end() {
    let dir = tempfile::tempdir().unwrap();
    let req = example("case-b-wall.json");
    plot_both(
        dir.path(),
        "plan",
        &["plan", "--request", s(&req)],
        &[
            "fwav plan | case-b-wall.json",
            "to scale",
            "obstacle",
            "start",
            "end",
        ],
    );
}

#[test]
fn flatness_plots_name_the_trajectory() {
    let dir = tempfile::tempdir().unwrap();
    let traj = planned(dir.path(), "line.json");
    plot_both(
        dir.path(),
        "flatness",
        &["flatness", "--format", "summary", "--trajectory", s(&traj)],
        &[
            "fwav flatness | line.json.plan.json",
            "limit",
            "flapping frequency",
        ],
    );
}

#[test]
fn simulate_plots_name_perturbation_and_seed_and_shade_the_window() {
    let dir = tempfile::tempdir().unwrap();
    let traj = planned(dir.path(), "line.json");
    plot_both(
        dir.path(),
        "simulate",
        &[
            "simulate",
            "--perturbed",
            "--seed",
            "7",
            "--stabilise",
            "1",
            "--trajectory",
            s(&traj),
        ],
        &[
            "fwav simulate | line.json.plan.json | perturbed: 20% params, gusts 0.5 m/s",
            "latency 20 ms",
            "seed 7",
            "evaluated window",
            "top view, to scale",
            "start",
            "end",
        ],
    );
    // nominal flights say so
    let svg = dir.path().join("nominal.svg");
    run({
        let mut c = fwav(&["simulate", "--stabilise", "1", "--trajectory", s(&traj)]);
        c.arg("--plot").arg(&svg);
        c
    });
    check_svg(&svg, &["| nominal | gains paper | seed 0"]);
}

#[test]
fn evaluate_plots_a_recorded_flight_with_its_window() {
    let dir = tempfile::tempdir().unwrap();
    let traj = util::shared_data("trajectories/line-0p4mps.json");
    let log = util::shared_data("flights/line-2023-10-02-0659.csv");
    let args = [
        "evaluate",
        "--trajectory",
        s(&traj),
        "--log",
        s(&log),
        "--from",
        "3",
        "--to",
        "7",
    ];
    plot_both(
        dir.path(),
        "evaluate",
        &args,
        &[
            "fwav evaluate | line-0p4mps.json vs line-2023-10-02-0659.csv",
            "window 3..7 s",
            "evaluated window",
            "RMS",
        ],
    );
    // the plot does not change the printed report
    let plain = run(fwav(&args));
    let mut c = fwav(&args);
    c.arg("--plot").arg(dir.path().join("again.svg"));
    assert_eq!(run(c).stdout, plain.stdout);
}

#[test]
fn unknown_plot_extensions_are_refused_before_any_work() {
    let dir = tempfile::tempdir().unwrap();
    let req = example("line.json");
    let traj = planned(dir.path(), "line.json");
    let pdf = dir.path().join("plot.pdf");
    for args in [
        vec!["plan", "--request", s(&req)],
        vec!["flatness", "--trajectory", s(&traj)],
        vec!["simulate", "--trajectory", s(&traj)],
    ] {
        let mut c = fwav(&args);
        c.arg("--plot").arg(&pdf);
        let out = c.output().unwrap();
        assert!(!out.status.success(), "{args:?}");
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(
            err.contains("--plot") && err.contains(".svg") && err.contains(".png"),
            "{args:?}: {err}"
        );
        assert!(out.stdout.is_empty(), "{args:?}: printed a result");
        assert!(!pdf.exists());
    }
}

#[test]
#[cfg(not(feature = "png"))]
fn without_the_png_feature_a_png_name_is_refused_before_any_work() {
    let dir = tempfile::tempdir().unwrap();
    let req = example("line.json");
    let png = dir.path().join("plan.png");
    let mut c = fwav(&["plan", "--request", s(&req)]);
    c.arg("--plot").arg(&png);
    let out = c.output().unwrap();
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("--plot") && err.contains("--features png") && err.contains(".svg"),
        "{err}"
    );
    assert!(out.stdout.is_empty(), "printed a result");
    assert!(!png.exists());
}
