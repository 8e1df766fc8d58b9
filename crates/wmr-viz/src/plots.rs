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
    let mut runs = clip_polyline(points, xr, yr).into_iter();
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
    equal_aspect: bool,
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
    // Room above the data for the legend (upper right), so that it never
    // covers a curve: one 20 px row per entry and the box's padding, as a
    // share of the plotting area's height.
    let entries = series.len() + hlines.len() + bands.len() + 3 * obstacles.len().min(1);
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

/// The horizontal lines (dashed) and the series, with their legends.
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
        let anno = line(chart, &pts, (xr, yr), Some((8, 6)), c)?.label(h.label.clone());
        legend_sample(anno, true, c);
    }
    for s in series {
        let c = s.color;
        let dash = s.dashed.then_some((6, 4));
        let anno = line(chart, &s.points, (xr, yr), dash, c)?.label(s.label.clone());
        legend_sample(anno, s.dashed, c);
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
    equal_aspect: bool,
) -> Result<(), VizError>
where
    DB::ErrorType: 'static,
{
    root.fill(&WHITE).map_err(plot_err)?;
    let dims = root.dim_in_pixel();
    let (xr, yr) = ranges(dims, series, bands, hlines, obstacles, equal_aspect);
    let mut chart = ChartBuilder::on(&root)
        .caption(title, ("sans-serif", 22))
        .margin(12)
        .x_label_area_size(44)
        .y_label_area_size(64)
        .build_cartesian_2d(xr.0..xr.1, yr.0..yr.1)
        .map_err(plot_err)?;
    let (fx, fy) = (tick_format(xr.1 - xr.0), tick_format(yr.1 - yr.0));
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
        equal_aspect,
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
) -> Result<(), VizError> {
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

    proptest! {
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
