//! The plots of `--plot` (`fwav plan`, `flatness`, `simulate`, `evaluate`):
//! one style and the helpers they share.
//!
//! Every figure is [`SIZE`] pixels with a title line naming the command, the
//! input (trajectory or request file), the conditions (perturbation, or
//! "nominal") and the seed where there is one ([`Title`]). Paths in space are
//! drawn to scale ([`equal_aspect`]: the same metres per pixel on both
//! axes), with a start marker (green circle) and an end marker (red square)
//! ([`start_end`]). Time axes of a tracking evaluation shade the span the
//! statistics cover, labelled "evaluated window" ([`shade_window`]).
//!
//! The figure is drawn as SVG by plotters; a path ending in `.png` gets it
//! rasterised by resvg at the same size ([`Format`]). PNG output is the
//! cargo feature `png` (off by default: resvg and its font stack are about a
//! fifth of a fresh build); without it a `.png` name is refused before any
//! work, with a message saying how to build it. Text needs a font: system
//! fonts are loaded through fontdb; without any, the PNG still has every line
//! and marker, only no text.
//!
//! ```
//! use fwav::cli::plot::equal_aspect;
//! // A path 4 m long and 0.2 m wide in a 600 x 400 pixel plotting area.
//! let (x, y) = equal_aspect((0.0, 4.0), (0.0, 0.2), (600, 400));
//! let (mx, my) = ((x.end - x.start) / 600.0, (y.end - y.start) / 400.0);
//! assert!((mx - my).abs() < 1e-12);
//! ```

use std::error::Error;
use std::ops::Range;
use std::path::Path;

use plotters::coord::Shift;
use plotters::coord::types::RangedCoordf64;
use plotters::prelude::*;

use super::CliError;
use crate::control::flight::Disturbances;

/// Width and height of every figure, pixels (also the PNG's size).
pub const SIZE: (u32, u32) = (1200, 900);
/// Font family of all text.
pub const FONT: &str = "sans-serif";
/// Title line font size, pixels.
pub const TITLE_PX: u32 = 20;
/// Panel caption font size, pixels.
pub const CAPTION_PX: u32 = 17;
/// Axis and legend font size, pixels.
pub const LABEL_PX: u32 = 13;
/// Margin around each chart, pixels.
pub const MARGIN_PX: u32 = 10;
/// Height of the x label area (tick labels and axis name), pixels.
pub const X_LABEL_AREA_PX: u32 = 40;
/// Width of the y label area, pixels.
pub const Y_LABEL_AREA_PX: u32 = 64;

/// Reference / planned path.
pub const REFERENCE: RGBColor = RGBColor(31, 119, 180);
/// Flown / recorded path.
pub const FLOWN: RGBColor = RGBColor(255, 127, 14);
/// A second quantity in the same panel.
pub const SECOND: RGBColor = RGBColor(148, 103, 189);
/// Error curves.
pub const ERROR: RGBColor = RGBColor(40, 40, 40);
/// Limits (dashed).
pub const LIMIT: RGBColor = RGBColor(214, 39, 40);
/// Obstacles (filled, translucent).
pub const OBSTACLE: RGBColor = RGBColor(140, 86, 75);
/// Start marker (circle).
pub const START: RGBColor = RGBColor(44, 160, 44);
/// End marker (square).
pub const END: RGBColor = RGBColor(214, 39, 40);
/// Evaluated window shading (drawn at [`WINDOW_ALPHA`]).
pub const WINDOW: RGBColor = RGBColor(120, 120, 200);
/// Opacity of the evaluated window shading.
pub const WINDOW_ALPHA: f64 = 0.18;
/// Legend text of the shading.
pub const WINDOW_LABEL: &str = "evaluated window";

/// The result of drawing.
pub type DrawResult = Result<(), Box<dyn Error>>;
/// A drawing area of a figure.
pub type Area<'a> = DrawingArea<SVGBackend<'a>, Shift>;
/// A chart with two `f64` axes.
pub type Chart<'a> = ChartContext<'a, SVGBackend<'a>, Cartesian2d<RangedCoordf64, RangedCoordf64>>;

/// File formats of `--plot`, by extension.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Format {
    /// `.svg`, as plotters draws it.
    Svg,
    /// `.png`, the SVG rasterised at [`SIZE`] (cargo feature `png`).
    Png,
}

/// The format of `path` given to `flag` (`.svg` or `.png`, any case); other
/// extensions, and `.png` in a build without the `png` feature, are refused
/// with a message naming the flag.
pub fn format_for(flag: &str, path: &Path) -> Result<Format, CliError> {
    let ext = path
        .extension()
        .and_then(|e| e.to_str())
        .map(str::to_ascii_lowercase);
    match ext.as_deref() {
        Some("svg") => Ok(Format::Svg),
        Some("png") if cfg!(feature = "png") => Ok(Format::Png),
        Some("png") => Err(CliError::Other(format!(
            "{flag} {}: this fwav was built without PNG output; build it with \
             `--features png` (e.g. `cargo run --release --features png -- ...`), \
             or give a name ending in .svg",
            path.display()
        ))),
        _ => Err(CliError::Other(format!(
            "{flag} {}: unknown plot format; the file name must end in .svg or .png",
            path.display()
        ))),
    }
}

/// The title line of a figure.
#[derive(Debug, Clone, PartialEq)]
pub struct Title {
    /// The command, e.g. `fwav simulate`.
    pub command: String,
    /// What was plotted: the input file names.
    pub subject: String,
    /// Conditions, e.g. "nominal" or "perturbed: ...", gains, window.
    pub conditions: Vec<String>,
    /// The random seed, where the result depends on one.
    pub seed: Option<u64>,
}

impl Title {
    /// The text: parts separated by ` | `.
    pub fn text(&self) -> String {
        let mut parts = vec![self.command.clone(), self.subject.clone()];
        parts.extend(self.conditions.iter().filter(|c| !c.is_empty()).cloned());
        if let Some(s) = self.seed {
            parts.push(format!("seed {s}"));
        }
        parts.join(" | ")
    }
}

/// How a file argument is named in a title: its file name, or `stdin` for `-`.
pub fn input_label(path: &Path) -> String {
    if path == Path::new("-") {
        return "stdin".into();
    }
    path.file_name().map_or_else(
        || path.display().to_string(),
        |n| n.to_string_lossy().into_owned(),
    )
}

/// A number with at most three decimals, trailing zeros dropped.
fn short(v: f64) -> String {
    let t = format!("{v:.3}");
    let t = t.trim_end_matches('0').trim_end_matches('.');
    t.to_string()
}

/// The disturbances of a flight in words: `nominal` when all are off, else
/// `perturbed: ...` listing those that are on.
pub fn disturbance_label(d: &Disturbances) -> String {
    let mut parts = Vec::new();
    if d.parameter_mismatch > 0.0 {
        parts.push(format!("{:.0}% params", 100.0 * d.parameter_mismatch));
    }
    if d.wind_m_per_s.norm() > 0.0 {
        parts.push(format!("wind {} m/s", short(d.wind_m_per_s.norm())));
    }
    if d.gust_amplitude_m_per_s > 0.0 {
        parts.push(format!("gusts {} m/s", short(d.gust_amplitude_m_per_s)));
    }
    if d.position_noise_m > 0.0 || d.attitude_noise_rad > 0.0 {
        parts.push(format!(
            "noise {} mm / {} deg",
            short(1e3 * d.position_noise_m),
            short(d.attitude_noise_rad.to_degrees())
        ));
    }
    if d.latency_s > 0.0 {
        parts.push(format!("latency {} ms", short(1e3 * d.latency_s)));
    }
    if parts.is_empty() {
        "nominal".into()
    } else {
        format!("perturbed: {}", parts.join(", "))
    }
}

/// Draws a figure (white background, the title line on top, `body` in the
/// rest) and returns the SVG text.
pub fn render(title: &Title, body: impl FnOnce(&Area<'_>) -> DrawResult) -> Result<String, String> {
    let mut svg = String::new();
    {
        let root = SVGBackend::with_string(&mut svg, SIZE).into_drawing_area();
        let run = || -> DrawResult {
            root.fill(&WHITE)?;
            let rest = root.titled(&title.text(), (FONT, TITLE_PX))?;
            body(&rest)?;
            root.present()?;
            Ok(())
        };
        run().map_err(|e| e.to_string())?;
    }
    Ok(svg)
}

/// Draws a figure (see [`render`]) and writes it to `path` in the format of
/// its extension (see [`format_for`]); errors name `flag` and the path.
pub fn write(
    flag: &str,
    path: &Path,
    title: &Title,
    body: impl FnOnce(&Area<'_>) -> DrawResult,
) -> Result<(), CliError> {
    let format = format_for(flag, path)?;
    let fail = |e: String| CliError::Other(format!("{flag} {}: {e}", path.display()));
    let svg = render(title, body).map_err(fail)?;
    let bytes = match format {
        Format::Svg => svg.into_bytes(),
        Format::Png => png_bytes(&svg).map_err(fail)?,
    };
    super::write_file_bytes(path, &bytes)
}

/// The figure rasterised with the system fonts.
#[cfg(feature = "png")]
fn png_bytes(svg: &str) -> Result<Vec<u8>, String> {
    to_png(svg, &system_fonts())
}

/// Without the `png` feature [`format_for`] never gives [`Format::Png`];
/// this answers an error rather than panicking should that change.
#[cfg(not(feature = "png"))]
fn png_bytes(_svg: &str) -> Result<Vec<u8>, String> {
    Err("this fwav was built without PNG output (feature `png`)".to_string())
}

/// The system fonts, with the generic families (`sans-serif`, the fallback
/// `serif`) pointed at a font that is installed. Empty when none is found:
/// a PNG then has no text, and a warning says so.
#[cfg(feature = "png")]
pub fn system_fonts() -> resvg::usvg::fontdb::Database {
    let mut db = resvg::usvg::fontdb::Database::new();
    db.load_system_fonts();
    choose_generic_families(&mut db);
    if db.is_empty() {
        tracing::warn!("no system fonts found: the PNG plot has no text");
    }
    db
}

/// Points the generic `sans-serif` and `serif` families at a common
/// sans-serif font if present, else at the first font there is (fontdb's
/// defaults, Arial and Times New Roman, are often missing on Linux).
#[cfg(feature = "png")]
fn choose_generic_families(db: &mut resvg::usvg::fontdb::Database) {
    const PREFERRED: [&str; 6] = [
        "DejaVu Sans",
        "Liberation Sans",
        "Noto Sans",
        "Arial",
        "Helvetica",
        "FreeSans",
    ];
    let has = |db: &resvg::usvg::fontdb::Database, name: &str| {
        db.faces()
            .any(|f| f.families.iter().any(|(n, _)| n == name))
    };
    let chosen = PREFERRED
        .iter()
        .find(|n| has(db, n))
        .map(|n| n.to_string())
        .or_else(|| {
            db.faces()
                .next()
                .and_then(|f| f.families.first().map(|(n, _)| n.clone()))
        });
    if let Some(name) = chosen {
        db.set_sans_serif_family(name.clone());
        db.set_serif_family(name);
    }
}

/// Rasterises an SVG to PNG bytes at its own size, with text from `fonts`
/// (text is left out where no font matches).
#[cfg(feature = "png")]
pub fn to_png(svg: &str, fonts: &resvg::usvg::fontdb::Database) -> Result<Vec<u8>, String> {
    use resvg::usvg;
    let db = fonts.clone();
    let resolver = usvg::FontdbResolver::new(move || db);
    let resolvers = usvg::Resolvers {
        font: &resolver,
        ..Default::default()
    };
    let tree = usvg::Tree::from_str(svg, &usvg::Options::default(), &resolvers)
        .map_err(|e| format!("cannot read the drawn SVG: {e}"))?;
    let size = tree.size().to_int_size();
    let mut pixmap = resvg::tiny_skia::Pixmap::new(size.width(), size.height())
        .ok_or_else(|| format!("cannot make a {}x{} image", size.width(), size.height()))?;
    resvg::render(
        &tree,
        resvg::tiny_skia::Transform::identity(),
        &mut pixmap.as_mut(),
    );
    pixmap
        .encode_png()
        .map_err(|e| format!("cannot encode PNG: {e}"))
}

/// Splits off a panel caption and returns the area below it.
pub fn captioned<'a>(area: &Area<'a>, caption: &str) -> Result<Area<'a>, Box<dyn Error>> {
    Ok(area.titled(caption, (FONT, CAPTION_PX))?)
}

/// The plotting area, pixels, of a chart built by [`chart`] on an area of
/// `area_px` pixels (the margins and label areas taken off).
pub fn plotting_px(area_px: (u32, u32)) -> (u32, u32) {
    (
        area_px
            .0
            .saturating_sub(2 * MARGIN_PX + Y_LABEL_AREA_PX)
            .max(1),
        area_px
            .1
            .saturating_sub(2 * MARGIN_PX + X_LABEL_AREA_PX)
            .max(1),
    )
}

/// Axis ranges showing the boxes `x` and `y` (m; 5 % padding, at least
/// 5 cm) with the same metres per pixel on both axes in a plotting area of
/// `px` pixels: the shorter range is padded symmetrically.
pub fn equal_aspect(x: (f64, f64), y: (f64, f64), px: (u32, u32)) -> (Range<f64>, Range<f64>) {
    let span = (x.1 - x.0).max(y.1 - y.0).max(0.0);
    let pad = (0.05 * span).max(0.05);
    let (x0, x1, y0, y1) = (x.0 - pad, x.1 + pad, y.0 - pad, y.1 + pad);
    let (pw, ph) = (f64::from(px.0.max(1)), f64::from(px.1.max(1)));
    let mpp = ((x1 - x0) / pw).max((y1 - y0) / ph);
    let (cx, cy) = (0.5 * (x0 + x1), 0.5 * (y0 + y1));
    let (hx, hy) = (0.5 * mpp * pw, 0.5 * mpp * ph);
    (cx - hx..cx + hx, cy - hy..cy + hy)
}

/// Bounds `(lo, hi)` of values (NaN and infinities skipped; `(0, 1)` when
/// none), widened to at least `min_span`.
pub fn bounds(values: impl IntoIterator<Item = f64>, min_span: f64) -> (f64, f64) {
    let (lo, hi) = values
        .into_iter()
        .filter(|v| v.is_finite())
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), v| {
            (a.min(v), b.max(v))
        });
    if lo > hi {
        return (0.0, 1.0);
    }
    if hi - lo < min_span {
        let c = 0.5 * (lo + hi);
        return (c - 0.5 * min_span, c + 0.5 * min_span);
    }
    (lo, hi)
}

/// `(lo, hi)` padded by 5 % of the span on each side.
pub fn padded((lo, hi): (f64, f64)) -> Range<f64> {
    let pad = 0.05 * (hi - lo);
    lo - pad..hi + pad
}

/// A chart on `area` with the shared margins, label areas and mesh style;
/// `x_desc`, `y_desc` name the axes with their units.
pub fn chart<'a>(
    area: &Area<'a>,
    x: Range<f64>,
    y: Range<f64>,
    x_desc: &str,
    y_desc: &str,
) -> Result<Chart<'a>, Box<dyn Error>> {
    let mut c = ChartBuilder::on(area)
        .margin(MARGIN_PX)
        .x_label_area_size(X_LABEL_AREA_PX)
        .y_label_area_size(Y_LABEL_AREA_PX)
        .build_cartesian_2d(x, y)?;
    c.configure_mesh()
        .x_desc(x_desc)
        .y_desc(y_desc)
        .label_style((FONT, LABEL_PX))
        .axis_desc_style((FONT, LABEL_PX))
        .light_line_style(RGBColor(235, 235, 235))
        .bold_line_style(RGBColor(205, 205, 205))
        .draw()?;
    Ok(c)
}

/// A to-scale chart of points in the plane (`x_desc`, `y_desc` name the
/// axes): the ranges cover every point and are equalised by
/// [`equal_aspect`] for the chart's plotting area.
pub fn chart_to_scale<'a>(
    area: &Area<'a>,
    points: impl IntoIterator<Item = (f64, f64)> + Clone,
    x_desc: &str,
    y_desc: &str,
) -> Result<Chart<'a>, Box<dyn Error>> {
    let bx = bounds(points.clone().into_iter().map(|p| p.0), 0.0);
    let by = bounds(points.into_iter().map(|p| p.1), 0.0);
    let (x, y) = equal_aspect(bx, by, plotting_px(area.dim_in_pixel()));
    chart(area, x, y, x_desc, y_desc)
}

/// Draws a line series with a legend entry.
pub fn line(
    c: &mut Chart<'_>,
    points: impl IntoIterator<Item = (f64, f64)>,
    color: RGBColor,
    label: &str,
) -> DrawResult {
    let style = color.stroke_width(2);
    let s = c.draw_series(LineSeries::new(points, style))?;
    if !label.is_empty() {
        s.label(label)
            .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], style));
    }
    Ok(())
}

/// Draws a horizontal dashed limit line at `y` over `x`.
pub fn limit(c: &mut Chart<'_>, x: &Range<f64>, y: f64, label: &str) -> DrawResult {
    let style = LIMIT.stroke_width(1);
    let s = c.draw_series(DashedLineSeries::new(
        vec![(x.start, y), (x.end, y)],
        6,
        4,
        style,
    ))?;
    if !label.is_empty() {
        s.label(label)
            .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], style));
    }
    Ok(())
}

/// Marks the start (green circle) and end (red square) of a path; with
/// `legend`, adds the two legend entries (once per chart).
pub fn start_end(
    c: &mut Chart<'_>,
    start: (f64, f64),
    end: (f64, f64),
    legend: bool,
) -> DrawResult {
    let s = c.draw_series(std::iter::once(Circle::new(start, 6, START.filled())))?;
    if legend {
        s.label("start")
            .legend(|(x, y)| Circle::new((x + 10, y), 5, START.filled()));
    }
    let square =
        |p: (f64, f64)| EmptyElement::at(p) + Rectangle::new([(-5, -5), (5, 5)], END.filled());
    let s = c.draw_series(std::iter::once(square(end)))?;
    if legend {
        s.label("end")
            .legend(|(x, y)| Rectangle::new([(x + 5, y - 5), (x + 15, y + 5)], END.filled()));
    }
    Ok(())
}

/// Marks the start and end of a path of points (nothing when empty).
pub fn path_ends(c: &mut Chart<'_>, points: &[(f64, f64)], legend: bool) -> DrawResult {
    match (points.first(), points.last()) {
        (Some(&a), Some(&b)) => start_end(c, a, b, legend),
        _ => Ok(()),
    }
}

/// Shades the time span `window` (s) over the chart's whole height, with
/// the legend entry [`WINDOW_LABEL`]; draw it before the curves.
pub fn shade_window(c: &mut Chart<'_>, window: Option<(f64, f64)>) -> DrawResult {
    let Some((t0, t1)) = window else {
        return Ok(());
    };
    let y = c.y_range();
    let style = WINDOW.mix(WINDOW_ALPHA).filled();
    c.draw_series(std::iter::once(Rectangle::new(
        [(t0, y.start), (t1, y.end)],
        style,
    )))?
    .label(WINDOW_LABEL)
    .legend(move |(x, y)| Rectangle::new([(x, y - 6), (x + 20, y + 6)], style));
    Ok(())
}

/// Clips a convex polygon to the box `x` by `y` (Sutherland-Hodgman), so
/// that filled shapes (obstacles) stay inside the plotting area.
pub fn clip_polygon(poly: &[(f64, f64)], x: &Range<f64>, y: &Range<f64>) -> Vec<(f64, f64)> {
    // each edge: keep points with s * coord(p) >= s * bound
    let edges: [(usize, f64, f64); 4] = [
        (0, x.start, 1.0),
        (0, x.end, -1.0),
        (1, y.start, 1.0),
        (1, y.end, -1.0),
    ];
    let coord = |p: (f64, f64), axis: usize| if axis == 0 { p.0 } else { p.1 };
    let mut out = poly.to_vec();
    for (axis, bound, sign) in edges {
        let input = std::mem::take(&mut out);
        let inside = |p: (f64, f64)| sign * (coord(p, axis) - bound) >= 0.0;
        for (k, &p) in input.iter().enumerate() {
            let q = input[(k + 1) % input.len()];
            if inside(p) {
                out.push(p);
            }
            if inside(p) != inside(q) {
                let (a, b) = (coord(p, axis), coord(q, axis));
                let f = (bound - a) / (b - a);
                out.push((p.0 + f * (q.0 - p.0), p.1 + f * (q.1 - p.1)));
            }
        }
    }
    out
}

/// Draws the legend of the chart's labelled series.
pub fn legend(c: &mut Chart<'_>) -> DrawResult {
    c.configure_series_labels()
        .position(SeriesLabelPosition::UpperRight)
        .background_style(WHITE.mix(0.85))
        .border_style(RGBColor(150, 150, 150))
        .label_font((FONT, LABEL_PX))
        .draw()?;
    Ok(())
}

/// The top view of a reference and a flown path, to scale, in `area`
/// (captioned "top view, to scale"): both lines with their labels, start and
/// end markers on each (legend entries once) and the legend. Points are
/// `(x, y)` in m.
pub fn top_view_flown(
    area: &Area<'_>,
    reference: &[(f64, f64)],
    reference_label: &str,
    flown: &[(f64, f64)],
    flown_label: &str,
) -> DrawResult {
    let area = captioned(area, "top view, to scale")?;
    let mut c = chart_to_scale(
        &area,
        reference.iter().chain(flown).copied(),
        "x, m",
        "y, m",
    )?;
    line(
        &mut c,
        reference.iter().copied(),
        REFERENCE,
        reference_label,
    )?;
    line(&mut c, flown.iter().copied(), FLOWN, flown_label)?;
    path_ends(&mut c, reference, false)?;
    path_ends(&mut c, flown, true)?;
    legend(&mut c)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn title(seed: Option<u64>) -> Title {
        Title {
            command: "fwav simulate".into(),
            subject: "line.json".into(),
            conditions: vec![disturbance_label(&Disturbances::perturbed())],
            seed,
        }
    }

    fn mpp(x: &Range<f64>, y: &Range<f64>, px: (u32, u32)) -> (f64, f64) {
        (
            (x.end - x.start) / f64::from(px.0),
            (y.end - y.start) / f64::from(px.1),
        )
    }

    #[test]
    fn equal_aspect_gives_equal_metres_per_pixel_for_wide_and_tall_paths() {
        for px in [(580, 380), (300, 700), (1, 1)] {
            // wide (4 m by 0.1 m), tall (0.1 m by 4 m), and a single point
            for (bx, by) in [
                ((0.0, 4.0), (0.0, 0.1)),
                ((-1.0, -0.9), (2.0, 6.0)),
                ((1.0, 1.0), (1.0, 1.0)),
            ] {
                let (x, y) = equal_aspect(bx, by, px);
                let (mx, my) = mpp(&x, &y, px);
                assert!(
                    (mx - my).abs() <= 1e-12 * mx,
                    "{bx:?} {by:?} {px:?}: {mx} {my}"
                );
                // the boxes are inside the ranges
                assert!(x.start < bx.0 && bx.1 < x.end, "{x:?} {bx:?}");
                assert!(y.start < by.0 && by.1 < y.end, "{y:?} {by:?}");
            }
        }
        // the longer side keeps its 5 % padding, the shorter one is widened
        let (x, y) = equal_aspect((0.0, 4.0), (0.0, 0.1), (400, 400));
        assert!((x.end - x.start - 4.4).abs() < 1e-12);
        assert!((y.end - y.start - 4.4).abs() < 1e-12);
    }

    #[test]
    fn plotting_px_is_the_plotting_area_of_a_built_chart() {
        let mut svg = String::new();
        let root = SVGBackend::with_string(&mut svg, SIZE).into_drawing_area();
        let (left, _) = root.split_horizontally(590);
        let area = captioned(&left, "top view").unwrap();
        let c = chart_to_scale(&area, [(0.0, 0.0), (4.0, 0.3)], "x, m", "y, m").unwrap();
        let px = c.plotting_area().dim_in_pixel();
        assert_eq!(px, plotting_px(area.dim_in_pixel()));
        let (mx, my) = mpp(&c.x_range(), &c.y_range(), px);
        assert!((mx - my).abs() <= 1e-12 * mx, "{mx} {my}");
    }

    #[test]
    fn window_shading_and_markers_appear_in_the_svg() {
        let svg = render(&title(Some(3)), |area| {
            let mut c = chart(area, 0.0..10.0, 0.0..1.0, "t, s", "m")?;
            shade_window(&mut c, Some((3.0, 7.0)))?;
            line(&mut c, [(0.0, 0.0), (10.0, 1.0)], ERROR, "error")?;
            start_end(&mut c, (0.0, 0.0), (10.0, 1.0), true)?;
            legend(&mut c)
        })
        .unwrap();
        let fill = |c: RGBColor| format!("fill=\"#{:02X}{:02X}{:02X}\"", c.0, c.1, c.2);
        let shade = svg
            .lines()
            .find(|l| l.contains("<rect") && l.contains(&fill(WINDOW)))
            .expect("a shaded rectangle");
        assert!(
            shade.contains(&format!("opacity=\"{WINDOW_ALPHA}\"")),
            "{shade}"
        );
        assert!(svg.contains(WINDOW_LABEL));
        assert!(svg.contains("<circle") && svg.contains(&fill(START)));
        assert!(svg.contains(&fill(END)));
        // no window: no shading
        let svg = render(&title(None), |area| {
            let mut c = chart(area, 0.0..10.0, 0.0..1.0, "t, s", "m")?;
            shade_window(&mut c, None)
        })
        .unwrap();
        assert!(!svg.contains(&fill(WINDOW)));
    }

    #[test]
    fn title_names_trajectory_perturbation_and_seed() {
        let t = title(Some(42)).text();
        assert_eq!(
            t,
            "fwav simulate | line.json | perturbed: 20% params, gusts 0.5 m/s, \
             noise 2 mm / 0.5 deg, latency 20 ms | seed 42"
        );
        assert!(!title(None).text().contains("seed"));
        assert_eq!(disturbance_label(&Disturbances::default()), "nominal");
        let svg = render(&title(Some(42)), |_| Ok(())).unwrap();
        assert!(svg.contains("seed 42"), "{svg}");
        assert_eq!(input_label(Path::new("-")), "stdin");
        assert_eq!(input_label(Path::new("a/b/line.json")), "line.json");
    }

    #[test]
    fn polygons_are_clipped_to_the_box() {
        let square = [(-1.0, -1.0), (3.0, -1.0), (3.0, 3.0), (-1.0, 3.0)];
        let c = clip_polygon(&square, &(0.0..2.0), &(0.0..1.0));
        assert!(!c.is_empty());
        for p in &c {
            assert!(
                (0.0..=2.0).contains(&p.0) && (0.0..=1.0).contains(&p.1),
                "{p:?}"
            );
        }
        let bx = bounds(c.iter().map(|p| p.0), 0.0);
        let by = bounds(c.iter().map(|p| p.1), 0.0);
        assert_eq!((bx, by), ((0.0, 2.0), (0.0, 1.0)));
        // entirely outside: nothing left
        let far = [(5.0, 5.0), (6.0, 5.0), (6.0, 6.0)];
        assert!(clip_polygon(&far, &(0.0..2.0), &(0.0..1.0)).is_empty());
    }

    #[test]
    fn format_by_extension() {
        assert_eq!(
            format_for("--plot", Path::new("a.svg")).unwrap(),
            Format::Svg
        );
        let png = format_for("--plot", Path::new("a.PNG"));
        if cfg!(feature = "png") {
            assert_eq!(png.unwrap(), Format::Png);
        } else {
            let e = png.unwrap_err().to_string();
            assert!(
                e.contains("--plot a.PNG") && e.contains("--features png"),
                "{e}"
            );
        }
        for bad in ["a.pdf", "a", "svg"] {
            let e = format_for("--plot", Path::new(bad))
                .unwrap_err()
                .to_string();
            assert!(
                e.contains("--plot") && e.contains(".svg") && e.contains(".png"),
                "{e}"
            );
        }
    }

    #[cfg(feature = "png")]
    fn png_size(png: &[u8]) -> (u32, u32) {
        assert_eq!(&png[..8], b"\x89PNG\r\n\x1a\n");
        assert_eq!(&png[12..16], b"IHDR");
        let be = |i: usize| u32::from_be_bytes(png[i..i + 4].try_into().unwrap());
        (be(16), be(20))
    }

    #[test]
    #[cfg(feature = "png")]
    fn png_without_fonts_still_has_the_shapes() {
        let svg = render(&title(Some(1)), |area| {
            let mut c = chart(area, 0.0..10.0, 0.0..1.0, "t, s", "m")?;
            shade_window(&mut c, Some((3.0, 7.0)))
        })
        .unwrap();
        let empty = resvg::usvg::fontdb::Database::new();
        let png = to_png(&svg, &empty).unwrap();
        assert_eq!(png_size(&png), SIZE);
        // the shading and the axes are there: pixels that are not white
        let img = resvg::tiny_skia::Pixmap::decode_png(&png).unwrap();
        let coloured = img
            .pixels()
            .iter()
            .filter(|p| (p.red(), p.green(), p.blue()) != (255, 255, 255))
            .count();
        assert!(coloured > 10_000, "{coloured} non-white pixels");
        let mut db = resvg::usvg::fontdb::Database::new();
        choose_generic_families(&mut db); // no font: no change, no panic
        assert_eq!(png_size(&to_png(&svg, &db).unwrap()), SIZE);
    }
}
