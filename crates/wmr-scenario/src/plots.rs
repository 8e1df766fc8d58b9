//! Figures with plotters: each chart is written as SVG and PNG.

use std::path::Path;
use std::sync::OnceLock;

use plotters::coord::Shift;
use plotters::prelude::*;
use plotters::series::DashedLineSeries;

use crate::config::ObstacleSpec;
use crate::error::ScenarioError;

/// Font files tried, in order, for chart text (`ab_glyph` needs the bytes).
/// On Debian/Ubuntu they come from `fonts-dejavu-core`.
pub const FONT_CANDIDATES: &[&str] = &[
    "/usr/share/fonts/truetype/dejavu/DejaVuSans.ttf",
    "/usr/share/fonts/TTF/DejaVuSans.ttf",
    "/usr/share/fonts/dejavu/DejaVuSans.ttf",
    "/usr/share/fonts/truetype/liberation/LiberationSans-Regular.ttf",
    "/usr/share/fonts/truetype/freefont/FreeSans.ttf",
];

static FONT: OnceLock<Result<(), String>> = OnceLock::new();

fn plot_err(e: impl std::fmt::Display) -> ScenarioError {
    ScenarioError::Plot(e.to_string())
}

/// Register the chart font once (from `WMR_FONT` or [`FONT_CANDIDATES`]).
///
/// # Errors
///
/// [`ScenarioError::Plot`] naming the paths tried.
pub fn ensure_font() -> Result<(), ScenarioError> {
    FONT.get_or_init(|| {
        let env = std::env::var("WMR_FONT").ok();
        let paths: Vec<String> = env
            .into_iter()
            .chain(FONT_CANDIDATES.iter().map(|s| s.to_string()))
            .collect();
        for p in &paths {
            if let Ok(bytes) = std::fs::read(p) {
                let bytes: &'static [u8] = Box::leak(bytes.into_boxed_slice());
                if plotters::style::register_font("sans-serif", FontStyle::Normal, bytes).is_ok() {
                    return Ok(());
                }
            }
        }
        Err(format!(
            "no usable TrueType font; tried {} (install fonts-dejavu-core or set WMR_FONT)",
            paths.join(", ")
        ))
    })
    .clone()
    .map_err(ScenarioError::Plot)
}

/// One line of a chart.
#[derive(Clone, Debug)]
pub struct Series {
    /// Legend label.
    pub label: String,
    /// `(x, y)` points.
    pub points: Vec<(f64, f64)>,
    /// Colour.
    pub color: RGBColor,
    /// Dashed (for references and truths).
    pub dashed: bool,
}

/// A horizontal marker line (e.g. the radii l and L).
#[derive(Clone, Debug)]
pub struct HLine {
    /// Legend label.
    pub label: String,
    /// The y value.
    pub y: f64,
    /// Colour.
    pub color: RGBColor,
}

/// A shaded band between two curves (e.g. an estimate ± 3σ).
#[derive(Clone, Debug)]
pub struct Band {
    /// Legend label.
    pub label: String,
    /// `(x, lower, upper)` points.
    pub points: Vec<(f64, f64, f64)>,
    /// Colour (drawn translucent).
    pub color: RGBColor,
}

/// Colours used for filters and references.
pub mod palette {
    use plotters::style::RGBColor;
    /// The UKF.
    pub const UKF: RGBColor = RGBColor(214, 39, 40);
    /// The AUKF.
    pub const AUKF: RGBColor = RGBColor(31, 119, 180);
    /// Truth / reference.
    pub const TRUTH: RGBColor = RGBColor(40, 40, 40);
    /// A failing variant shown for comparison.
    pub const FAIL: RGBColor = RGBColor(255, 127, 14);
    /// A second failing variant.
    pub const FAIL2: RGBColor = RGBColor(148, 103, 189);
    /// Avoidance radius.
    pub const AVOID: RGBColor = RGBColor(110, 0, 60);
    /// Detection radius.
    pub const DETECT: RGBColor = RGBColor(230, 160, 0);
}

fn bounds(series: &[Series], extra: &[(f64, f64)]) -> ((f64, f64), (f64, f64)) {
    let mut xs = (f64::INFINITY, f64::NEG_INFINITY);
    let mut ys = (f64::INFINITY, f64::NEG_INFINITY);
    for &(x, y) in series.iter().flat_map(|s| s.points.iter()).chain(extra) {
        if x.is_finite() && y.is_finite() {
            xs = (xs.0.min(x), xs.1.max(x));
            ys = (ys.0.min(y), ys.1.max(y));
        }
    }
    let pad = |(a, b): (f64, f64)| {
        if !a.is_finite() {
            return (0.0, 1.0);
        }
        let span = (b - a).max(1e-6);
        (a - 0.05 * span, b + 0.05 * span)
    };
    (pad(xs), pad(ys))
}

#[allow(clippy::too_many_arguments)]
fn draw<DB: DrawingBackend>(
    root: DrawingArea<DB, Shift>,
    title: &str,
    labels: (&str, &str),
    series: &[Series],
    bands: &[Band],
    hlines: &[HLine],
    obstacles: &[ObstacleSpec],
    equal_aspect: bool,
) -> Result<(), ScenarioError>
where
    DB::ErrorType: 'static,
{
    root.fill(&WHITE).map_err(plot_err)?;
    let mut extra: Vec<(f64, f64)> = hlines.iter().map(|h| (f64::NAN, h.y)).collect();
    for b in bands {
        extra.extend(b.points.iter().flat_map(|&(x, lo, hi)| [(x, lo), (x, hi)]));
    }
    for o in obstacles {
        extra.push((o.x - o.big_l * o.alpha_c, o.y - o.big_l * o.beta_c));
        extra.push((o.x + o.big_l * o.alpha_c, o.y + o.big_l * o.beta_c));
    }
    let (mut xr, mut yr) = bounds(series, &extra);
    if equal_aspect {
        let (w, h) = root.dim_in_pixel();
        let sx = (xr.1 - xr.0) / f64::from(w.max(1));
        let sy = (yr.1 - yr.0) / f64::from(h.max(1));
        if sx > sy {
            let c = 0.5 * (yr.0 + yr.1);
            let half = 0.5 * sx * f64::from(h);
            yr = (c - half, c + half);
        } else {
            let c = 0.5 * (xr.0 + xr.1);
            let half = 0.5 * sy * f64::from(w);
            xr = (c - half, c + half);
        }
    }
    let mut chart = ChartBuilder::on(&root)
        .caption(title, ("sans-serif", 22))
        .margin(12)
        .x_label_area_size(44)
        .y_label_area_size(64)
        .build_cartesian_2d(xr.0..xr.1, yr.0..yr.1)
        .map_err(plot_err)?;
    chart
        .configure_mesh()
        .x_desc(labels.0)
        .y_desc(labels.1)
        .label_style(("sans-serif", 14))
        .axis_desc_style(("sans-serif", 16))
        .light_line_style(RGBColor(235, 235, 235))
        .draw()
        .map_err(plot_err)?;
    for o in obstacles {
        for (radius, color, label) in [
            (o.l, palette::AVOID, "avoidance region l"),
            (o.big_l, palette::DETECT, "detection region L"),
        ] {
            let pts: Vec<(f64, f64)> = (0..=180)
                .map(|k| {
                    let a = k as f64 * std::f64::consts::TAU / 180.0;
                    (
                        o.x + radius * o.alpha_c * a.cos(),
                        o.y + radius * o.beta_c * a.sin(),
                    )
                })
                .collect();
            chart
                .draw_series(LineSeries::new(pts, color.stroke_width(2)))
                .map_err(plot_err)?
                .label(label)
                .legend(move |(x, y)| {
                    PathElement::new(vec![(x, y), (x + 20, y)], color.stroke_width(2))
                });
        }
        chart
            .draw_series(std::iter::once(Circle::new(
                (o.x, o.y),
                4,
                palette::AVOID.filled(),
            )))
            .map_err(plot_err)?;
    }
    for b in bands {
        let c = b.color;
        let outline: Vec<(f64, f64)> = b
            .points
            .iter()
            .map(|&(x, _, hi)| (x, hi))
            .chain(b.points.iter().rev().map(|&(x, lo, _)| (x, lo)))
            .collect();
        chart
            .draw_series(std::iter::once(Polygon::new(outline, c.mix(0.22).filled())))
            .map_err(plot_err)?
            .label(b.label.clone())
            .legend(move |(x, y)| {
                Rectangle::new([(x, y - 5), (x + 20, y + 5)], c.mix(0.22).filled())
            });
    }
    for h in hlines {
        let c = h.color;
        chart
            .draw_series(DashedLineSeries::new(
                vec![(xr.0, h.y), (xr.1, h.y)],
                8,
                6,
                c.stroke_width(2),
            ))
            .map_err(plot_err)?
            .label(h.label.clone())
            .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], c.stroke_width(2)));
    }
    for s in series {
        let c = s.color;
        let anno = if s.dashed {
            chart
                .draw_series(DashedLineSeries::new(
                    s.points.clone(),
                    6,
                    4,
                    c.stroke_width(2),
                ))
                .map_err(plot_err)?
        } else {
            chart
                .draw_series(LineSeries::new(s.points.clone(), c.stroke_width(2)))
                .map_err(plot_err)?
        };
        anno.label(s.label.clone())
            .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], c.stroke_width(2)));
    }
    chart
        .configure_series_labels()
        .background_style(WHITE.mix(0.85))
        .border_style(BLACK)
        .label_font(("sans-serif", 14))
        .position(SeriesLabelPosition::UpperRight)
        .draw()
        .map_err(plot_err)?;
    root.present().map_err(plot_err)?;
    Ok(())
}

/// A chart as `base.svg` and `base.png` (900 × 560 px).
///
/// # Errors
///
/// [`ScenarioError::Plot`] (no font, a drawing error).
#[allow(clippy::too_many_arguments)]
pub fn chart(
    base: &Path,
    title: &str,
    x_label: &str,
    y_label: &str,
    series: &[Series],
    hlines: &[HLine],
    obstacles: &[ObstacleSpec],
    equal_aspect: bool,
) -> Result<(), ScenarioError> {
    both(
        base,
        title,
        (x_label, y_label),
        series,
        &[],
        hlines,
        obstacles,
        equal_aspect,
    )
}

/// A chart of curves over shaded bands, as `base.svg` and `base.png`.
///
/// # Errors
///
/// [`ScenarioError::Plot`] (no font, a drawing error).
pub fn band_chart(
    base: &Path,
    title: &str,
    labels: (&str, &str),
    series: &[Series],
    bands: &[Band],
) -> Result<(), ScenarioError> {
    both(base, title, labels, series, bands, &[], &[], false)
}

#[allow(clippy::too_many_arguments)]
fn both(
    base: &Path,
    title: &str,
    labels: (&str, &str),
    series: &[Series],
    bands: &[Band],
    hlines: &[HLine],
    obstacles: &[ObstacleSpec],
    equal_aspect: bool,
) -> Result<(), ScenarioError> {
    ensure_font()?;
    let size = (900, 560);
    let svg = base.with_extension("svg");
    draw(
        SVGBackend::new(&svg, size).into_drawing_area(),
        title,
        labels,
        series,
        bands,
        hlines,
        obstacles,
        equal_aspect,
    )?;
    let png = base.with_extension("png");
    draw(
        BitMapBackend::new(&png, size).into_drawing_area(),
        title,
        labels,
        series,
        bands,
        hlines,
        obstacles,
        equal_aspect,
    )
}
