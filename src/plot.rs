//! Small plotting helper on `plotters`: panels of line and point series to a
//! PNG or SVG file.
//!
//! Purpose: one place that knows about backends and fonts, shared by
//! `analyze poles --plot` and the simulator's trajectory and time-series
//! plots. Callers describe [`Panel`]s of [`Series`] and call [`render`].
//!
//! Algorithm: the file extension picks the backend (`.png` → bitmap, `.svg`
//! → SVG). Text needs a TrueType font, which plotters' `ab_glyph` backend
//! takes as `'static` bytes: [`ensure_font`] loads the first readable file of
//! `$PHONOTAXIS_FONT` and [`FONT_PATHS`] once per process (leaking it, a few
//! hundred kB, on purpose) and registers it as `sans-serif`. Axis ranges are
//! the data's bounds plus 5 % unless given; `equal_aspect` widens one range
//! so a metre is as long on both axes (for trajectories).
//!
//! Invariants: I/O lives here, not in the pure cores; errors name the file
//! or the font paths tried; nothing panics on empty or non-finite data
//! (non-finite points are skipped).

use plotters::coord::Shift;
use plotters::prelude::*;
use std::path::Path;
use std::sync::OnceLock;

/// Font files tried, in order, after `$PHONOTAXIS_FONT`. `scripts/setup`
/// installs the first (Debian's fonts-dejavu-core).
pub(crate) const FONT_PATHS: &[&str] = &[
    "/usr/share/fonts/truetype/dejavu/DejaVuSans.ttf",
    "/usr/share/fonts/dejavu/DejaVuSans.ttf",
    "/usr/share/fonts/TTF/DejaVuSans.ttf",
    "/usr/share/fonts/dejavu-sans-fonts/DejaVuSans.ttf",
    "/usr/share/fonts/truetype/liberation/LiberationSans-Regular.ttf",
    "/usr/share/fonts/liberation-sans/LiberationSans-Regular.ttf",
    "/usr/share/fonts/truetype/freefont/FreeSans.ttf",
    "/usr/share/fonts/noto/NotoSans-Regular.ttf",
    "/usr/share/fonts/truetype/noto/NotoSans-Regular.ttf",
];

/// Why a plot could not be drawn.
#[derive(Debug, Clone, thiserror::Error)]
pub(crate) enum PlotError {
    /// No usable TrueType font was found.
    #[error(
        "no TrueType font for plot text: tried {tried} (install fonts-dejavu-core, or set PHONOTAXIS_FONT to a .ttf file)"
    )]
    NoFont {
        /// The paths tried, comma-separated.
        tried: String,
    },
    /// The output file's extension is neither `.png` nor `.svg`.
    #[error("plot file {path}: the extension must be .png or .svg")]
    Extension {
        /// The file.
        path: String,
    },
    /// The backend failed (I/O or drawing).
    #[error("cannot draw plot {path}: {message}")]
    Draw {
        /// The file.
        path: String,
        /// The backend's message.
        message: String,
    },
}

/// How a series is drawn.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) enum Style {
    /// Connected line of the given width, px.
    Line(u32),
    /// Filled circles of the given radius, px.
    Dots(u32),
    /// Crosses of the given half-size, px.
    Crosses(u32),
}

/// One data series.
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct Series<'a> {
    /// Legend text (empty: not in the legend).
    pub label: &'a str,
    /// The points `(x, y)`.
    pub points: &'a [(f64, f64)],
    /// How to draw it.
    pub style: Style,
    /// Index into the palette.
    pub color: usize,
}

impl<'a> Series<'a> {
    /// A series of `points` drawn in `style` and palette `color`.
    pub(crate) const fn new(
        label: &'a str,
        points: &'a [(f64, f64)],
        style: Style,
        color: usize,
    ) -> Series<'a> {
        Series {
            label,
            points,
            style,
            color,
        }
    }
}

/// Where the legend goes.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub(crate) enum Legend {
    /// Upper right corner.
    #[default]
    UpperRight,
    /// Upper left corner.
    UpperLeft,
    /// Lower right corner.
    LowerRight,
}

impl Legend {
    fn position(self) -> SeriesLabelPosition {
        match self {
            Legend::UpperRight => SeriesLabelPosition::UpperRight,
            Legend::UpperLeft => SeriesLabelPosition::UpperLeft,
            Legend::LowerRight => SeriesLabelPosition::LowerRight,
        }
    }
}

/// One chart.
#[derive(Debug, Clone, PartialEq, Default)]
pub(crate) struct Panel<'a> {
    /// Caption.
    pub title: &'a str,
    /// X axis label.
    pub x_label: &'a str,
    /// Y axis label.
    pub y_label: &'a str,
    /// X range (default: the data's).
    pub x_range: Option<(f64, f64)>,
    /// Y range (default: the data's).
    pub y_range: Option<(f64, f64)>,
    /// Same scale on both axes.
    pub equal_aspect: bool,
    /// Legend position (shown when a series has a label).
    pub legend: Legend,
    /// The series.
    pub series: Vec<Series<'a>>,
}

const PALETTE: [RGBColor; 8] = [
    RGBColor(31, 119, 180),
    RGBColor(214, 39, 40),
    RGBColor(44, 160, 44),
    RGBColor(255, 127, 14),
    RGBColor(148, 103, 189),
    RGBColor(140, 86, 75),
    RGBColor(23, 190, 207),
    RGBColor(80, 80, 80),
];

/// A palette colour.
pub(crate) fn color(index: usize) -> RGBColor {
    PALETTE[index % PALETTE.len()]
}

static FONT: OnceLock<Result<String, PlotError>> = OnceLock::new();

/// Loads and registers the plot font once; returns the file used.
pub(crate) fn ensure_font() -> Result<String, PlotError> {
    FONT.get_or_init(|| {
        let candidates: Vec<String> = std::env::var("PHONOTAXIS_FONT")
            .ok()
            .into_iter()
            .chain(FONT_PATHS.iter().map(|s| (*s).to_owned()))
            .collect();
        register_first(&candidates)
    })
    .clone()
}

/// Registers the first file of `candidates` that reads and parses as a font.
fn register_first(candidates: &[String]) -> Result<String, PlotError> {
    for path in candidates {
        let Ok(bytes) = std::fs::read(path) else {
            continue;
        };
        // plotters keeps `'static` font bytes; one font per process.
        let bytes: &'static [u8] = Box::leak(bytes.into_boxed_slice());
        if plotters::style::register_font("sans-serif", FontStyle::Normal, bytes).is_ok() {
            return Ok(path.clone());
        }
    }
    Err(PlotError::NoFont {
        tried: candidates.join(", "),
    })
}

fn bounds<'a>(points: impl Iterator<Item = &'a (f64, f64)>) -> Option<((f64, f64), (f64, f64))> {
    let mut b: Option<((f64, f64), (f64, f64))> = None;
    for &(x, y) in points.filter(|(x, y)| x.is_finite() && y.is_finite()) {
        b = Some(match b {
            None => ((x, x), (y, y)),
            Some(((x0, x1), (y0, y1))) => ((x0.min(x), x1.max(x)), (y0.min(y), y1.max(y))),
        });
    }
    b
}

fn padded((lo, hi): (f64, f64)) -> (f64, f64) {
    let span = hi - lo;
    if span > 0.0 {
        (lo - 0.05 * span, hi + 0.05 * span)
    } else {
        let m = lo.abs().max(1.0) * 0.1;
        (lo - m, hi + m)
    }
}

/// Widens one range so both axes have the same units per pixel.
fn equalize(x: (f64, f64), y: (f64, f64), w_px: f64, h_px: f64) -> ((f64, f64), (f64, f64)) {
    let (sx, sy) = ((x.1 - x.0) / w_px, (y.1 - y.0) / h_px);
    if sx > sy {
        let half = sx * h_px / 2.0;
        let c = (y.0 + y.1) / 2.0;
        (x, (c - half, c + half))
    } else {
        let half = sy * w_px / 2.0;
        let c = (x.0 + x.1) / 2.0;
        ((c - half, c + half), y)
    }
}

fn draw_err<E: std::fmt::Debug>(path: &Path) -> impl Fn(E) -> PlotError + '_ {
    move |e| PlotError::Draw {
        path: path.display().to_string(),
        message: format!("{e:?}"),
    }
}

const X_LABEL_PX: u32 = 40;
const Y_LABEL_PX: u32 = 60;
const MARGIN_PX: u32 = 12;

fn draw_panel<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    panel: &Panel<'_>,
    path: &Path,
) -> Result<(), PlotError> {
    let err = draw_err(path);
    let data = bounds(panel.series.iter().flat_map(|s| s.points.iter()));
    let (dx, dy) = data.unwrap_or(((0.0, 1.0), (0.0, 1.0)));
    let mut x = panel.x_range.unwrap_or_else(|| padded(dx));
    let mut y = panel.y_range.unwrap_or_else(|| padded(dy));
    if panel.equal_aspect {
        let (w, h) = area.dim_in_pixel();
        let w = f64::from(w.saturating_sub(Y_LABEL_PX + 2 * MARGIN_PX).max(1));
        let h = f64::from(h.saturating_sub(X_LABEL_PX + 2 * MARGIN_PX + 30).max(1));
        (x, y) = equalize(x, y, w, h);
    }
    let mut chart = ChartBuilder::on(area)
        .caption(panel.title, ("sans-serif", 18))
        .margin(MARGIN_PX)
        .x_label_area_size(X_LABEL_PX)
        .y_label_area_size(Y_LABEL_PX)
        .build_cartesian_2d(x.0..x.1, y.0..y.1)
        .map_err(&err)?;
    chart
        .configure_mesh()
        .x_desc(panel.x_label)
        .y_desc(panel.y_label)
        .label_style(("sans-serif", 13))
        .draw()
        .map_err(&err)?;
    let mut legend = false;
    for s in &panel.series {
        let c = color(s.color);
        let pts = s
            .points
            .iter()
            .copied()
            .filter(|(x, y)| x.is_finite() && y.is_finite());
        let anno = match s.style {
            Style::Line(w) => chart
                .draw_series(LineSeries::new(pts, c.stroke_width(w)))
                .map_err(&err)?,
            Style::Dots(r) => chart
                .draw_series(pts.map(|p| Circle::new(p, r, c.filled())))
                .map_err(&err)?,
            Style::Crosses(r) => chart
                .draw_series(pts.map(|p| Cross::new(p, r, c.stroke_width(2))))
                .map_err(&err)?,
        };
        if !s.label.is_empty() {
            legend = true;
            anno.label(s.label).legend(move |(x, y)| {
                PathElement::new(vec![(x, y), (x + 18, y)], c.stroke_width(3))
            });
        }
    }
    if legend {
        chart
            .configure_series_labels()
            .position(panel.legend.position())
            .background_style(WHITE.mix(0.85))
            .border_style(BLACK)
            .label_font(("sans-serif", 13))
            .draw()
            .map_err(&err)?;
    }
    Ok(())
}

fn draw_all<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    panels: &[Panel<'_>],
    columns: usize,
    path: &Path,
) -> Result<(), PlotError> {
    root.fill(&WHITE).map_err(draw_err(path))?;
    let cols = columns.clamp(1, panels.len().max(1));
    let rows = panels.len().div_ceil(cols).max(1);
    let areas = root.split_evenly((rows, cols));
    for (area, panel) in areas.iter().zip(panels) {
        draw_panel(area, panel, path)?;
    }
    root.present().map_err(draw_err(path))?;
    Ok(())
}

/// Draws `panels` in a grid of `columns` columns into `path` (`.png` or
/// `.svg`), `size_px` = (width, height) of the whole image.
pub(crate) fn render(
    path: &Path,
    panels: &[Panel<'_>],
    columns: usize,
    size_px: (u32, u32),
) -> Result<(), PlotError> {
    let ext = path
        .extension()
        .and_then(|e| e.to_str())
        .map(str::to_ascii_lowercase);
    match ext.as_deref() {
        Some("png") => {
            ensure_font()?;
            draw_all(
                &BitMapBackend::new(path, size_px).into_drawing_area(),
                panels,
                columns,
                path,
            )
        }
        Some("svg") => {
            ensure_font()?;
            draw_all(
                &SVGBackend::new(path, size_px).into_drawing_area(),
                panels,
                columns,
                path,
            )
        }
        _ => Err(PlotError::Extension {
            path: path.display().to_string(),
        }),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn bounds_skip_non_finite_points() {
        let p = [
            (0.0, 1.0),
            (f64::NAN, 5.0),
            (2.0, -1.0),
            (1.0, f64::INFINITY),
        ];
        assert_eq!(bounds(p.iter()), Some(((0.0, 2.0), (-1.0, 1.0))));
        assert_eq!(bounds([].iter()), None);
    }

    #[test]
    fn equalize_gives_equal_units_per_pixel() {
        let (x, y) = equalize((0.0, 10.0), (0.0, 1.0), 500.0, 250.0);
        assert!(((x.1 - x.0) / 500.0 - (y.1 - y.0) / 250.0).abs() < 1e-12);
        assert_eq!(x, (0.0, 10.0));
        let (x, y) = equalize((0.0, 1.0), (0.0, 10.0), 500.0, 250.0);
        assert!(((x.1 - x.0) / 500.0 - (y.1 - y.0) / 250.0).abs() < 1e-12);
        assert_eq!(y, (0.0, 10.0));
    }

    #[test]
    fn padded_handles_degenerate_ranges() {
        assert_eq!(padded((0.0, 10.0)), (-0.5, 10.5));
        let (lo, hi) = padded((3.0, 3.0));
        assert!(lo < 3.0 && hi > 3.0);
    }

    #[test]
    fn missing_or_invalid_fonts_give_a_clear_error() {
        let tried = vec!["/nonexistent/font.ttf".to_owned(), "Cargo.toml".to_owned()];
        let e = register_first(&tried).unwrap_err().to_string();
        assert!(
            e.contains("/nonexistent/font.ttf") && e.contains("Cargo.toml"),
            "{e}"
        );
        assert!(
            e.contains("fonts-dejavu-core") && e.contains("PHONOTAXIS_FONT"),
            "{e}"
        );
    }

    #[test]
    fn unknown_extension_is_an_error() {
        let e = render(Path::new("/tmp/x.jpg"), &[], 1, (100, 100)).unwrap_err();
        assert!(matches!(e, PlotError::Extension { .. }), "{e}");
    }
}
