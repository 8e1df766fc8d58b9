//! Figures with plotters: each chart is written as SVG and PNG.

use std::path::Path;
use std::sync::OnceLock;

use plotters::chart::SeriesAnno;
use plotters::coord::Shift;
use plotters::coord::types::RangedCoordf64;
use plotters::element::DashedPathElement;
use plotters::prelude::*;
use plotters::series::DashedLineSeries;

use wmr_scenario::ObstacleSpec;

use crate::error::VizError;

/// The chart font: DejaVu Sans 2.37, shipped inside the `dejavu` crate
/// (Bitstream Vera licence, permissive), so figures need no system font.
pub fn chart_font() -> &'static [u8] {
    dejavu::sans::regular()
}

static FONT: OnceLock<bool> = OnceLock::new();

fn plot_err(e: impl std::fmt::Display) -> VizError {
    VizError::Plot(e.to_string())
}

/// Register the chart font ([`chart_font`]) with plotters, once.
///
/// # Errors
///
/// [`VizError::Plot`] if plotters rejects the font (it never has for
/// the shipped file; the check keeps the error typed rather than a panic).
pub fn ensure_font() -> Result<(), VizError> {
    let ok = *FONT.get_or_init(|| {
        plotters::style::register_font("sans-serif", FontStyle::Normal, chart_font()).is_ok()
    });
    if ok {
        Ok(())
    } else {
        Err(VizError::Plot(
            "plotters rejected the shipped DejaVu Sans font".to_string(),
        ))
    }
}

/// The parts of a polyline inside the rectangle `x.0..=x.1` × `y.0..=y.1`
/// (Liang–Barsky clipping of each segment). A segment that leaves the
/// rectangle is cut where it crosses the edge, and a non-finite point breaks
/// the line, so every returned run lies inside the chart area.
///
/// # Example
///
/// ```
/// use wmr_viz::plots::clip_polyline;
/// let runs = clip_polyline(&[(0.0, 0.0), (2.0, 2.0)], (0.0, 1.0), (0.0, 1.0));
/// assert_eq!(runs, vec![vec![(0.0, 0.0), (1.0, 1.0)]]);
/// ```
pub fn clip_polyline(points: &[(f64, f64)], x: (f64, f64), y: (f64, f64)) -> Vec<Vec<(f64, f64)>> {
    let mut runs: Vec<Vec<(f64, f64)>> = Vec::new();
    let mut current: Vec<(f64, f64)> = Vec::new();
    let finite = |p: &(f64, f64)| p.0.is_finite() && p.1.is_finite();
    if points.len() == 1 && finite(&points[0]) {
        let p = points[0];
        if p.0 >= x.0 && p.0 <= x.1 && p.1 >= y.0 && p.1 <= y.1 {
            runs.push(vec![p]);
        }
        return runs;
    }
    for w in points.windows(2) {
        let (a, b) = (w[0], w[1]);
        let clipped = if finite(&a) && finite(&b) {
            clip_segment(a, b, x, y)
        } else {
            None
        };
        match clipped {
            Some((p, q)) => {
                if current.last() != Some(&p) {
                    if !current.is_empty() {
                        runs.push(std::mem::take(&mut current));
                    }
                    current.push(p);
                }
                current.push(q);
            }
            None => {
                if !current.is_empty() {
                    runs.push(std::mem::take(&mut current));
                }
            }
        }
    }
    if !current.is_empty() {
        runs.push(current);
    }
    runs
}

/// The plotting area's size in pixels, roughly (a 900 × 560 chart less its
/// margins), for judging turns as drawn.
const PLOT_PX: (f64, f64) = (800.0, 460.0);

/// Split a polyline at every vertex where it turns back by more than 120°
/// as drawn (in pixels of a chart over `(x, y)`), so that each piece is
/// drawn on its own.
///
/// plotters' bitmap backend joins the segments of a line wider than 1 px
/// with unbounded mitres, so a spike that turns back sharply overshoots
/// far past the chart (plotters issue #549). Pieces without such a turn
/// have mitres at most twice the width; the points are unchanged: the
/// pieces share their end points and together are the polyline.
///
/// # Example
///
/// ```
/// use wmr_viz::plots::split_at_sharp_turns;
/// // Up and straight back down: split at the peak.
/// let pieces = split_at_sharp_turns(vec![(0.0, 0.0), (0.01, 1.0), (0.02, 0.0)], ((0.0, 1.0), (0.0, 1.0)));
/// assert_eq!(pieces, vec![vec![(0.0, 0.0), (0.01, 1.0)], vec![(0.01, 1.0), (0.02, 0.0)]]);
/// ```
pub fn split_at_sharp_turns(
    run: Vec<(f64, f64)>,
    (x, y): ((f64, f64), (f64, f64)),
) -> Vec<Vec<(f64, f64)>> {
    let scale = (
        PLOT_PX.0 / (x.1 - x.0).max(f64::MIN_POSITIVE),
        PLOT_PX.1 / (y.1 - y.0).max(f64::MIN_POSITIVE),
    );
    let px = |a: (f64, f64), b: (f64, f64)| ((b.0 - a.0) * scale.0, (b.1 - a.1) * scale.1);
    let mut pieces = Vec::new();
    let mut current: Vec<(f64, f64)> = Vec::new();
    for (k, &p) in run.iter().enumerate() {
        current.push(p);
        if k == 0 || k + 1 == run.len() {
            continue;
        }
        let (u, v) = (px(run[k - 1], p), px(p, run[k + 1]));
        let dot = u.0 * v.0 + u.1 * v.1;
        let norms = u.0.hypot(u.1) * v.0.hypot(v.1);
        if dot < -0.5 * norms {
            pieces.push(std::mem::replace(&mut current, vec![p]));
        }
    }
    if !current.is_empty() {
        pieces.push(current);
    }
    pieces
}

/// Liang–Barsky: the part of segment `a`–`b` inside the rectangle, if any.
fn clip_segment(
    a: (f64, f64),
    b: (f64, f64),
    x: (f64, f64),
    y: (f64, f64),
) -> Option<((f64, f64), (f64, f64))> {
    let (dx, dy) = (b.0 - a.0, b.1 - a.1);
    let (mut t0, mut t1) = (0.0_f64, 1.0_f64);
    for (p, q) in [
        (-dx, a.0 - x.0),
        (dx, x.1 - a.0),
        (-dy, a.1 - y.0),
        (dy, y.1 - a.1),
    ] {
        if p == 0.0 {
            if q < 0.0 {
                return None;
            }
        } else {
            let r = q / p;
            if p < 0.0 {
                t0 = t0.max(r);
            } else {
                t1 = t1.min(r);
            }
            if t0 > t1 {
                return None;
            }
        }
    }
    let at = |t: f64| {
        if t == 0.0 {
            a
        } else if t == 1.0 {
            b
        } else {
            (
                (a.0 + t * dx).clamp(x.0, x.1),
                (a.1 + t * dy).clamp(y.0, y.1),
            )
        }
    };
    Some((at(t0), at(t1)))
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

/// Colours used for filters and references: the Okabe–Ito palette, which
/// stays distinct under the common colour-vision deficiencies and in print.
pub mod palette {
    use plotters::style::RGBColor;
    /// The UKF (vermillion).
    pub const UKF: RGBColor = RGBColor(213, 94, 0);
    /// The AUKF (blue).
    pub const AUKF: RGBColor = RGBColor(0, 114, 178);
    /// Truth / reference (near black).
    pub const TRUTH: RGBColor = RGBColor(40, 40, 40);
    /// A failing variant shown for comparison (orange).
    pub const FAIL: RGBColor = RGBColor(230, 159, 0);
    /// A second failing variant (reddish purple).
    pub const FAIL2: RGBColor = RGBColor(204, 121, 167);
    /// Avoidance radius (dark wine).
    pub const AVOID: RGBColor = RGBColor(110, 0, 60);
    /// Detection radius (bluish green).
    pub const DETECT: RGBColor = RGBColor(0, 158, 115);
    /// Seven distinct colours for curves of their own (one per filter).
    pub const CYCLE: [RGBColor; 7] = [
        TRUTH,
        UKF,
        AUKF,
        FAIL,
        FAIL2,
        DETECT,
        RGBColor(86, 180, 233),
    ];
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
    // A horizontal line (x = NaN) widens the y range only.
    for &(x, y) in extra {
        if x.is_nan() && y.is_finite() {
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

/// A tick label formatter for an axis spanning `span`: as many decimals as
/// a tenth of the span needs, and never "-0".
///
/// # Example
///
/// ```
/// let f = wmr_viz::plots::tick_format(2.0);
/// assert_eq!((f(&0.4), f(&-0.00001)), ("0.4".to_string(), "0.0".to_string()));
/// assert_eq!(wmr_viz::plots::tick_format(0.05)(&0.0125), "0.013");
/// ```
pub fn tick_format(span: f64) -> impl Fn(&f64) -> String {
    let step = (span / 10.0).abs().max(1e-12);
    let decimals = (-step.log10().floor()).clamp(0.0, 12.0) as usize;
    move |v: &f64| {
        let s = format!("{v:.decimals$}");
        match s.strip_prefix('-') {
            Some(rest) if rest.chars().all(|c| c == '0' || c == '.') => rest.to_string(),
            _ => s,
        }
    }
}

/// How the y axis maps values to heights.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Scale {
    /// Linear: the value itself.
    Linear,
    /// Base-10 logarithmic: for errors spanning decades (a 0.7 mm band
    /// beside a 1 m detour). Values at or below zero are drawn at the floor
    /// [`LOG_FLOOR`].
    Log10,
}

/// The width (px) of the legend beside a [`Scale::Log10`] chart: a log
/// axis has no empty decade above the data to hold it.
const LEGEND_PX: u32 = 340;

/// The smallest value a [`Scale::Log10`] axis shows.
pub const LOG_FLOOR: f64 = 1e-5;

/// A tick label formatter for a [`Scale::Log10`] axis, whose coordinate is
/// `log10(value)`: the value, "1e-3" at a decade and two significant digits
/// between.
///
/// # Example
///
/// ```
/// let f = wmr_viz::plots::log_tick_format();
/// assert_eq!((f(&-3.0), f(&0.0), f(&-2.5)), ("1e-3".into(), "1e0".into(), "3.2e-3".into()));
/// ```
pub fn log_tick_format() -> impl Fn(&f64) -> String {
    |v: &f64| {
        if (v - v.round()).abs() < 1e-9 {
            format!("1e{}", v.round() as i64)
        } else {
            format!("{:.1e}", 10f64.powf(*v))
        }
    }
}

fn log10_floored(y: f64) -> f64 {
    if y.is_nan() {
        y
    } else {
        y.max(LOG_FLOOR).log10()
    }
}

type Chart<'a, DB> = ChartContext<'a, DB, Cartesian2d<RangedCoordf64, RangedCoordf64>>;

/// Draw `points` clipped to the chart ([`clip_polyline`]), solid or with
/// `(dash, gap)` dashes, 2 px wide. The returned annotation (for the legend)
/// belongs to the first visible run, or to an empty series if none is.
fn line<'a, 'b, DB: DrawingBackend + 'a>(
    chart: &'b mut Chart<'a, DB>,
    points: &[(f64, f64)],
    (xr, yr): ((f64, f64), (f64, f64)),
    dash: Option<(u32, u32)>,
    color: RGBColor,
) -> Result<&'b mut SeriesAnno<'a, DB>, VizError>
where
    DB::ErrorType: 'static,
{
    let clipped = clip_polyline(points, xr, yr);
    let mut runs: Box<dyn Iterator<Item = Vec<(f64, f64)>>> = match dash {
        Some(_) => Box::new(clipped.into_iter()),
        None => Box::new(
            clipped
                .into_iter()
                .flat_map(|run| split_at_sharp_turns(run, (xr, yr))),
        ),
    };
    let first = runs.next().unwrap_or_default();
    let style = color.stroke_width(2);
    for run in runs {
        match dash {
            Some((d, g)) => chart.draw_series(DashedLineSeries::new(run, d, g, style)),
            None => chart.draw_series(LineSeries::new(run, style)),
        }
        .map_err(plot_err)?;
    }
    match dash {
        Some((d, g)) => chart.draw_series(DashedLineSeries::new(first, d, g, style)),
        None => chart.draw_series(LineSeries::new(first, style)),
    }
    .map_err(plot_err)
}

type Range2 = ((f64, f64), (f64, f64));

/// The axes' ranges: every series, band, line and obstacle region shown,
/// widened to equal scales when asked.
fn ranges(
    (w, h): (u32, u32),
    series: &[Series],
    bands: &[Band],
    hlines: &[HLine],
    obstacles: &[ObstacleSpec],
    (equal_aspect, scale): (bool, Scale),
) -> Range2 {
    let mut extra: Vec<(f64, f64)> = hlines.iter().map(|h| (f64::NAN, h.y)).collect();
    for b in bands {
        extra.extend(b.points.iter().flat_map(|&(x, lo, hi)| [(x, lo), (x, hi)]));
    }
    for o in obstacles {
        extra.push((o.x - o.big_l * o.alpha_c, o.y - o.big_l * o.beta_c));
        extra.push((o.x + o.big_l * o.alpha_c, o.y + o.big_l * o.beta_c));
    }
    let (mut xr, mut yr) = bounds(series, &extra);
    if scale == Scale::Log10 {
        // The legend stands beside the chart ([`LEGEND_PX`]).
        return (xr, yr);
    }
    // Room above the data for the legend (upper right), so that it never
    // covers a curve: one 20 px row per entry and the box's padding, as a
    // share of the plotting area's height.
    let labelled = |l: &str| usize::from(!l.is_empty());
    let entries = series.iter().map(|s| labelled(&s.label)).sum::<usize>()
        + hlines.iter().map(|h| labelled(&h.label)).sum::<usize>()
        + bands.len()
        + 3 * obstacles.len().min(1);
    let plot_h = f64::from(h.saturating_sub(110).max(1));
    let share = ((20.0 * entries as f64 + 24.0) / plot_h).min(0.6);
    yr.1 += (yr.1 - yr.0) * share / (1.0 - share);
    if equal_aspect {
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
    (xr, yr)
}

/// Each obstacle's avoidance and detection regions and its centre.
fn draw_obstacles<'a, DB: DrawingBackend + 'a>(
    chart: &mut Chart<'a, DB>,
    obstacles: &[ObstacleSpec],
    r: Range2,
) -> Result<(), VizError>
where
    DB::ErrorType: 'static,
{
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
            line(chart, &pts, r, None, color)?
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
    Ok(())
}

/// Each band as a filled polygon clamped to the chart.
fn draw_bands<'a, DB: DrawingBackend + 'a>(
    chart: &mut Chart<'a, DB>,
    bands: &[Band],
    (xr, yr): Range2,
) -> Result<(), VizError>
where
    DB::ErrorType: 'static,
{
    for b in bands {
        let c = b.color;
        let finite = |p: &&(f64, f64, f64)| p.0.is_finite() && p.1.is_finite() && p.2.is_finite();
        let outline: Vec<(f64, f64)> = b
            .points
            .iter()
            .filter(finite)
            .map(|&(x, _, hi)| (x.clamp(xr.0, xr.1), hi.clamp(yr.0, yr.1)))
            .chain(
                b.points
                    .iter()
                    .rev()
                    .filter(finite)
                    .map(|&(x, lo, _)| (x.clamp(xr.0, xr.1), lo.clamp(yr.0, yr.1))),
            )
            .collect();
        chart
            .draw_series(std::iter::once(Polygon::new(outline, c.mix(0.22).filled())))
            .map_err(plot_err)?
            .label(b.label.clone())
            .legend(move |(x, y)| {
                Rectangle::new([(x, y - 5), (x + 20, y + 5)], c.mix(0.22).filled())
            });
    }
    Ok(())
}

/// Give a line's legend entry a sample drawn as the line is: dashed or
/// solid, 20 px.
fn legend_sample<DB: DrawingBackend>(anno: &mut SeriesAnno<'_, DB>, dashed: bool, c: RGBColor) {
    let style = c.stroke_width(2);
    if dashed {
        anno.legend(move |(x, y)| DashedPathElement::new(vec![(x, y), (x + 20, y)], 5, 3, style));
    } else {
        anno.legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], style));
    }
}

/// The legend in the strip right of the chart, from pixel column `x0`:
/// the lines (dashed), then the labelled series, one 20 px row each.
fn side_legend<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    x0: u32,
    hlines: &[HLine],
    series: &[Series],
) -> Result<(), VizError>
where
    DB::ErrorType: 'static,
{
    let x = i32::try_from(x0).unwrap_or(0) + 4;
    let entries = hlines
        .iter()
        .map(|h| (h.label.as_str(), true, h.color))
        .chain(series.iter().map(|s| (s.label.as_str(), s.dashed, s.color)))
        .filter(|e| !e.0.is_empty());
    for (k, (label, dashed, c)) in entries.enumerate() {
        let y = 52 + 20 * i32::try_from(k).unwrap_or(0);
        let style = c.stroke_width(2);
        let ends = vec![(x, y), (x + 20, y)];
        if dashed {
            root.draw(&DashedPathElement::new(ends, 5, 3, style))
        } else {
            root.draw(&PathElement::new(ends, style))
        }
        .map_err(plot_err)?;
        root.draw(&Text::new(
            label.to_string(),
            (x + 28, y - 8),
            ("sans-serif", 14).into_font(),
        ))
        .map_err(plot_err)?;
    }
    Ok(())
}

/// A legend entry for a line, unless its label is empty (a line that
/// another entry names, such as a time mark).
fn labelled<DB: DrawingBackend>(
    anno: &mut SeriesAnno<'_, DB>,
    label: &str,
    dashed: bool,
    c: RGBColor,
) {
    if !label.is_empty() {
        legend_sample(anno.label(label), dashed, c);
    }
}

/// The horizontal lines (dashed) and the series, with their legends (a
/// line with an empty label has none).
fn draw_lines<'a, DB: DrawingBackend + 'a>(
    chart: &mut Chart<'a, DB>,
    hlines: &[HLine],
    series: &[Series],
    (xr, yr): Range2,
) -> Result<(), VizError>
where
    DB::ErrorType: 'static,
{
    for h in hlines {
        let c = h.color;
        let pts = [(xr.0, h.y), (xr.1, h.y)];
        let anno = line(chart, &pts, (xr, yr), Some((8, 6)), c)?;
        labelled(anno, &h.label, true, c);
    }
    for s in series {
        let c = s.color;
        let dash = s.dashed.then_some((6, 4));
        let anno = line(chart, &s.points, (xr, yr), dash, c)?;
        labelled(anno, &s.label, s.dashed, c);
    }
    Ok(())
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
    (equal_aspect, scale): (bool, Scale),
) -> Result<(), VizError>
where
    DB::ErrorType: 'static,
{
    root.fill(&WHITE).map_err(plot_err)?;
    let dims = root.dim_in_pixel();
    let (xr, yr) = ranges(
        dims,
        series,
        bands,
        hlines,
        obstacles,
        (equal_aspect, scale),
    );
    let beside = if scale == Scale::Log10 { LEGEND_PX } else { 0 };
    let mut chart = ChartBuilder::on(&root)
        .caption(title, ("sans-serif", 22))
        .margin(12)
        .margin_right(12 + beside)
        .x_label_area_size(44)
        .y_label_area_size(64)
        .build_cartesian_2d(xr.0..xr.1, yr.0..yr.1)
        .map_err(plot_err)?;
    let fx = tick_format(xr.1 - xr.0);
    let fy: Box<dyn Fn(&f64) -> String> = match scale {
        Scale::Linear => Box::new(tick_format(yr.1 - yr.0)),
        Scale::Log10 => Box::new(log_tick_format()),
    };
    chart
        .configure_mesh()
        .x_label_formatter(&fx)
        .y_label_formatter(&fy)
        .x_desc(labels.0)
        .y_desc(labels.1)
        .label_style(("sans-serif", 14))
        .axis_desc_style(("sans-serif", 16))
        .light_line_style(RGBColor(235, 235, 235))
        .draw()
        .map_err(plot_err)?;
    draw_obstacles(&mut chart, obstacles, (xr, yr))?;
    draw_bands(&mut chart, bands, (xr, yr))?;
    draw_lines(&mut chart, hlines, series, (xr, yr))?;
    if beside > 0 {
        side_legend(&root, dims.0.saturating_sub(beside), hlines, series)?;
    } else {
        chart
            .configure_series_labels()
            .background_style(WHITE.mix(0.85))
            .border_style(BLACK)
            .label_font(("sans-serif", 14))
            .position(SeriesLabelPosition::UpperRight)
            .draw()
            .map_err(plot_err)?;
    }
    root.present().map_err(plot_err)?;
    Ok(())
}

/// A chart as `base.svg` and `base.png` (900 × 560 px).
///
/// # Errors
///
/// [`VizError::Plot`] (no font, a drawing error).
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
) -> Result<(), VizError> {
    both(
        base,
        title,
        (x_label, y_label),
        series,
        &[],
        hlines,
        obstacles,
        (equal_aspect, Scale::Linear),
    )
}

/// A chart on a [`Scale::Log10`] y axis, as `base.svg` and `base.png`
/// (1240 × 560 px, the legend beside the data):
/// each series and line drawn at `log10(max(y, LOG_FLOOR))`.
///
/// # Errors
///
/// [`VizError::Plot`] (no font, a drawing error).
pub fn log_chart(
    base: &Path,
    title: &str,
    labels: (&str, &str),
    series: &[Series],
    hlines: &[HLine],
) -> Result<(), VizError> {
    let series: Vec<Series> = series
        .iter()
        .map(|s| Series {
            points: s
                .points
                .iter()
                .map(|&(x, y)| (x, log10_floored(y)))
                .collect(),
            ..s.clone()
        })
        .collect();
    let hlines: Vec<HLine> = hlines
        .iter()
        .map(|h| HLine {
            y: log10_floored(h.y),
            ..h.clone()
        })
        .collect();
    both(
        base,
        title,
        labels,
        &series,
        &[],
        &hlines,
        &[],
        (false, Scale::Log10),
    )
}

/// A chart of curves over shaded bands, as `base.svg` and `base.png`.
///
/// # Errors
///
/// [`VizError::Plot`] (no font, a drawing error).
pub fn band_chart(
    base: &Path,
    title: &str,
    labels: (&str, &str),
    series: &[Series],
    bands: &[Band],
) -> Result<(), VizError> {
    both(
        base,
        title,
        labels,
        series,
        bands,
        &[],
        &[],
        (false, Scale::Linear),
    )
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
    axes: (bool, Scale),
) -> Result<(), VizError> {
    ensure_font()?;
    // A log chart is wider by its legend beside it.
    let size = match axes.1 {
        Scale::Linear => (900, 560),
        Scale::Log10 => (900 + LEGEND_PX, 560),
    };
    let svg = base.with_extension("svg");
    draw(
        SVGBackend::new(&svg, size).into_drawing_area(),
        title,
        labels,
        series,
        bands,
        hlines,
        obstacles,
        axes,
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
        axes,
    )
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    const X: (f64, f64) = (0.0, 10.0);
    const Y: (f64, f64) = (-1.0, 1.0);

    fn inside(p: (f64, f64)) -> bool {
        p.0 >= X.0 && p.0 <= X.1 && p.1 >= Y.0 && p.1 <= Y.1
    }

    #[test]
    fn a_line_inside_the_chart_is_unchanged() {
        let pts = vec![(0.0, 0.0), (1.0, 0.5), (2.0, -0.5), (10.0, 1.0)];
        assert_eq!(clip_polyline(&pts, X, Y), vec![pts]);
    }

    #[test]
    fn a_spike_is_cut_at_the_edge_and_the_line_resumes() {
        // Up from 0 to 3 and back down: crosses y = 1 at x = 4/3 and x = 8/3.
        let pts = [(1.0, 0.0), (2.0, 3.0), (3.0, 0.0)];
        let runs = clip_polyline(&pts, X, Y);
        assert_eq!(runs.len(), 2);
        approx::assert_abs_diff_eq!(runs[0][1].0, 1.0 + 1.0 / 3.0, epsilon = 1e-12);
        approx::assert_abs_diff_eq!(runs[0][1].1, 1.0, epsilon = 1e-12);
        approx::assert_abs_diff_eq!(runs[1][0].0, 3.0 - 1.0 / 3.0, epsilon = 1e-12);
        approx::assert_abs_diff_eq!(runs[1][0].1, 1.0, epsilon = 1e-12);
        assert_eq!(runs[0][0], (1.0, 0.0));
        assert_eq!(runs[1][1], (3.0, 0.0));
    }

    #[test]
    fn a_segment_that_passes_through_the_chart_is_kept_between_its_crossings() {
        let runs = clip_polyline(&[(-1.0, -3.0), (11.0, 3.0)], X, Y);
        assert_eq!(runs.len(), 1);
        for p in &runs[0] {
            assert!(inside(*p), "{p:?}");
        }
        approx::assert_abs_diff_eq!(runs[0][0].1, -1.0, epsilon = 1e-12);
        approx::assert_abs_diff_eq!(runs[0][1].1, 1.0, epsilon = 1e-12);
    }

    #[test]
    fn non_finite_points_break_the_line_and_outside_lines_vanish() {
        let runs = clip_polyline(
            &[
                (1.0, 0.0),
                (2.0, 0.1),
                (3.0, f64::NAN),
                (4.0, 0.0),
                (5.0, 0.2),
            ],
            X,
            Y,
        );
        assert_eq!(
            runs,
            vec![vec![(1.0, 0.0), (2.0, 0.1)], vec![(4.0, 0.0), (5.0, 0.2)]]
        );
        assert!(clip_polyline(&[(1.0, 5.0), (2.0, 6.0)], X, Y).is_empty());
        assert!(clip_polyline(&[(20.0, 0.0)], X, Y).is_empty());
    }

    #[test]
    fn horizontal_lines_widen_the_y_range_so_they_are_not_clipped_away() {
        // Fig. 4 (e): the distance stays above 3 m but l = 2 m must show.
        let s = Series {
            label: "d".into(),
            points: vec![(0.0, 3.0), (1.0, 15.0)],
            color: palette::UKF,
            dashed: false,
        };
        let (_, (y0, y1)) = bounds(&[s], &[(f64::NAN, 2.0)]);
        assert!(y0 < 2.0 && y1 > 15.0, "{y0} {y1}");
    }

    /// The turn between consecutive segments as drawn (cosine).
    fn turn_cos(a: (f64, f64), b: (f64, f64), c: (f64, f64)) -> f64 {
        let u = (
            (b.0 - a.0) * PLOT_PX.0 / 10.0,
            (b.1 - a.1) * PLOT_PX.1 / 2.0,
        );
        let v = (
            (c.0 - b.0) * PLOT_PX.0 / 10.0,
            (c.1 - b.1) * PLOT_PX.1 / 2.0,
        );
        (u.0 * v.0 + u.1 * v.1) / (u.0.hypot(u.1) * v.0.hypot(v.1))
    }

    proptest! {
        /// The pieces are the polyline: joined at their shared ends they
        /// give back every point in order; no piece turns back by more
        /// than 120°, and a split happens only where the line does.
        #[test]
        fn pieces_rejoin_to_the_line_and_have_no_sharp_turn(
            ys in proptest::collection::vec(-1.0f64..1.0, 1..60),
        ) {
            let pts: Vec<(f64, f64)> =
                ys.iter().enumerate().map(|(i, &y)| (i as f64 * 0.1, y)).collect();
            let pieces = split_at_sharp_turns(pts.clone(), (X, Y));
            let mut joined = pieces[0].clone();
            for w in pieces.windows(2) {
                prop_assert_eq!(w[0].last(), w[1].first());
                joined.extend_from_slice(&w[1][1..]);
            }
            prop_assert_eq!(&joined, &pts);
            for piece in &pieces {
                for w in piece.windows(3) {
                    prop_assert!(turn_cos(w[0], w[1], w[2]) >= -0.5 - 1e-12);
                }
            }
            for w in pieces.windows(2) {
                let k = w[0].len();
                let n = w[0].len() + w[1].len();
                prop_assert!(k >= 2 && n >= 4);
                let (a, b, c) = (w[0][k - 2], w[0][k - 1], w[1][1]);
                prop_assert!(turn_cos(a, b, c) < -0.5);
            }
        }

        /// Every clipped point is inside the chart and on the original
        /// polyline, and a polyline wholly inside comes back unchanged.
        #[test]
        fn clipped_runs_stay_inside_and_on_the_line(
            ys in proptest::collection::vec(-3.0f64..3.0, 2..40),
        ) {
            let pts: Vec<(f64, f64)> =
                ys.iter().enumerate().map(|(i, &y)| (i as f64 * 0.25, y)).collect();
            let runs = clip_polyline(&pts, X, Y);
            for run in &runs {
                prop_assert!(!run.is_empty());
                for &p in run {
                    prop_assert!(inside(p), "{p:?} outside");
                    // On the original polyline: interpolate at p.0.
                    let k = ((p.0 / 0.25).floor() as usize).min(pts.len() - 2);
                    let (a, b) = (pts[k], pts[k + 1]);
                    let t = (p.0 - a.0) / (b.0 - a.0);
                    prop_assert!((a.1 + t * (b.1 - a.1) - p.1).abs() < 1e-9);
                }
            }
            if pts.iter().all(|&p| inside(p)) {
                prop_assert_eq!(runs, vec![pts]);
            }
        }
    }
}
