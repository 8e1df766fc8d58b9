//! `cargo xtask bench-plot`: after `cargo bench -p ukf-core --bench scaling`,
//! read criterion's medians, estimate the flops of one predict+update, and
//! write `docs/perf/scaling.{svg,png}` (time per step against n, log-log,
//! one line per backend) and `docs/perf/scaling.md` (the table).

use std::fmt::Write as _;
use std::path::Path;

use plotters::prelude::*;

use crate::paths::project_root;

const SIZES: [usize; 6] = [6, 12, 30, 60, 120, 240];
const BACKENDS: [(&str, &str, RGBColor); 3] = [
    (
        "static",
        "static SMatrix (ukf-core)",
        RGBColor(31, 119, 180),
    ),
    (
        "faer",
        "dynamic faer (ukf-core DynUkf)",
        RGBColor(44, 160, 44),
    ),
    (
        "nalgebra_dmatrix",
        "nalgebra DMatrix baseline",
        RGBColor(214, 39, 40),
    ),
];

/// One plotted line: label, colour, `(n, µs)` points.
type Line = (&'static str, RGBColor, Vec<(f64, f64)>);

/// Median time (ns) of a criterion benchmark, if it was run.
fn median_ns(root: &Path, backend: &str, n: usize) -> Option<f64> {
    let p = root.join(format!(
        "target/criterion/ukf_scaling/{backend}/{n}/new/estimates.json"
    ));
    let text = std::fs::read_to_string(p).ok()?;
    let v: serde_json::Value = serde_json::from_str(&text).ok()?;
    v["median"]["point_estimate"].as_f64()
}

/// Floating-point operations of one additive-UKF predict+update with 2n+1
/// sigma points and m = n/2, counting the dense kernels: two Cholesky of
/// P (n³/3 each), the lower halves of P⁻ = Σ w d dᵀ and P_yy, the full P_xy,
/// the Cholesky of P_yy, the solve for Kᵀ and the lower half of
/// P⁺ = P⁻ − P_xy Kᵀ (a multiply-add counts 2).
pub fn flops(n: usize) -> f64 {
    let (n, m) = (n as f64, (n / 2) as f64);
    let s = 2.0 * n + 1.0;
    2.0 * n * n * n / 3.0
        + n * (n + 1.0) * s
        + m * (m + 1.0) * s
        + 2.0 * n * m * s
        + m * m * m / 3.0
        + 2.0 * m * m * n
        + n * (n + 1.0) * m
}

pub fn run() -> Result<(), String> {
    let root = project_root();
    let mut table = String::new();
    let _ = writeln!(
        table,
        "| n | m | flops (est.) | static | faer | nalgebra DMatrix | faer GFLOP/s | DMatrix GFLOP/s | DMatrix / faer |\n|---|---|---|---|---|---|---|---|---|"
    );
    let mut series: Vec<Line> = Vec::new();
    for (key, label, color) in BACKENDS {
        let pts: Vec<(f64, f64)> = SIZES
            .iter()
            .filter_map(|&n| median_ns(&root, key, n).map(|t| (n as f64, t / 1e3)))
            .collect();
        series.push((label, color, pts));
    }
    if series.iter().all(|s| s.2.is_empty()) {
        return Err(
            "no criterion results: run `cargo bench -p ukf-core --bench scaling` first".into(),
        );
    }
    let fmt = |t: Option<f64>| {
        t.map_or("—".to_string(), |t| {
            if t >= 1e6 {
                format!("{:.2} ms", t / 1e6)
            } else {
                format!("{:.2} µs", t / 1e3)
            }
        })
    };
    for n in SIZES {
        let (s, f, d) = (
            median_ns(&root, "static", n),
            median_ns(&root, "faer", n),
            median_ns(&root, "nalgebra_dmatrix", n),
        );
        let fl = flops(n);
        let gf = |t: Option<f64>| t.map_or("—".to_string(), |t| format!("{:.2}", fl / t));
        let ratio = match (f, d) {
            (Some(f), Some(d)) => format!("{:.2}×", d / f),
            _ => "—".into(),
        };
        let _ = writeln!(
            table,
            "| {n} | {} | {:.3e} | {} | {} | {} | {} | {} | {ratio} |",
            n / 2,
            fl,
            fmt(s),
            fmt(f),
            fmt(d),
            gf(f),
            gf(d)
        );
    }
    let dir = root.join("docs/perf");
    std::fs::create_dir_all(&dir).map_err(|e| e.to_string())?;
    std::fs::write(dir.join("scaling.md"), &table).map_err(|e| e.to_string())?;
    wmr_viz::plots::ensure_font().map_err(|e| e.to_string())?;
    draw(
        &series,
        SVGBackend::new(&dir.join("scaling.svg"), (900, 600)).into_drawing_area(),
    )?;
    draw(
        &series,
        BitMapBackend::new(&dir.join("scaling.png"), (900, 600)).into_drawing_area(),
    )?;
    print!("{table}");
    println!("wrote docs/perf/scaling.md, docs/perf/scaling.svg, docs/perf/scaling.png");
    Ok(())
}

fn draw<DB: DrawingBackend>(
    series: &[Line],
    root: DrawingArea<DB, plotters::coord::Shift>,
) -> Result<(), String>
where
    DB::ErrorType: 'static,
{
    let e = |x: DrawingAreaErrorKind<DB::ErrorType>| x.to_string();
    root.fill(&WHITE).map_err(e)?;
    let (mut lo, mut hi) = (f64::INFINITY, 0.0f64);
    for (_, _, pts) in series {
        for &(_, t) in pts {
            lo = lo.min(t);
            hi = hi.max(t);
        }
    }
    let mut chart = ChartBuilder::on(&root)
        .caption(
            "UKF predict+update: time per step against n (m = n/2)",
            ("sans-serif", 22),
        )
        .margin(12)
        .x_label_area_size(44)
        .y_label_area_size(70)
        .build_cartesian_2d(
            (4.0f64..300.0).log_scale(),
            (lo * 0.7..hi * 1.4).log_scale(),
        )
        .map_err(e)?;
    chart
        .configure_mesh()
        .x_desc("state dimension n")
        .y_desc("time per step (µs)")
        .label_style(("sans-serif", 14))
        .axis_desc_style(("sans-serif", 16))
        .draw()
        .map_err(e)?;
    for (label, color, pts) in series {
        let c = *color;
        chart
            .draw_series(LineSeries::new(pts.clone(), c.stroke_width(2)))
            .map_err(e)?
            .label(*label)
            .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], c.stroke_width(2)));
        chart
            .draw_series(pts.iter().map(|&p| Circle::new(p, 4, c.filled())))
            .map_err(e)?;
    }
    chart
        .configure_series_labels()
        .background_style(WHITE.mix(0.85))
        .border_style(BLACK)
        .label_font(("sans-serif", 14))
        .position(SeriesLabelPosition::UpperLeft)
        .draw()
        .map_err(e)?;
    root.present().map_err(e)?;
    Ok(())
}

#[cfg(test)]
mod tests {
    #[test]
    fn flop_count_closed_form_at_n6() {
        // n = 6, m = 3, S = 13: 144 + 546 + 156 + 468 + 9 + 108 + 126.
        assert!((super::flops(6) - 1557.0).abs() < 1e-9);
    }
}
