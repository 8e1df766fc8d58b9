//! Seed 0's figures of each MuJoCo study: the trajectories, the physics'
//! slip against the AUKF's estimate with its ±3σ band, the tracking error.

use std::collections::BTreeMap;
use std::path::Path;

use plotters::style::RGBColor;
use wmr_scenario::Scenario;
use wmr_viz::plots::{Band, Series, band_chart, chart, palette};

use crate::paths::project_root;
use crate::physics::data::Trace;

/// The arms drawn, with their colours.
const DRAWN: [(&str, RGBColor); 4] = [
    ("aukf", palette::AUKF),
    ("ukf", palette::UKF),
    ("slip-blind ukf", palette::FAIL),
    ("aukf, paper's slip model", palette::FAIL2),
];

/// The scenario of a study.
pub fn scenario(study: &str) -> Result<Scenario, String> {
    let spec = if study == "slip-rich" {
        project_root()
            .join("xtask/physics/slip-rich.toml")
            .display()
            .to_string()
    } else {
        study.to_string()
    };
    Scenario::load(&spec).map_err(|e| e.to_string())
}

fn pts(tr: &Trace, x: &str, y: &str) -> Vec<(f64, f64)> {
    tr[x].iter().zip(&tr[y]).map(|(a, b)| (*a, *b)).collect()
}

fn e<E: std::fmt::Display>(e: E) -> String {
    e.to_string()
}

/// `dir/<study>_{trajectory,error,i_l,i_r,delta}.{svg,png}`.
pub fn draw(dir: &Path, study: &str, traces: &BTreeMap<String, Trace>) -> Result<(), String> {
    let sc = scenario(study)?;
    let mut paths = Vec::new();
    let mut errors = Vec::new();
    for (arm, color) in DRAWN {
        let Some(tr) = traces.get(arm) else { continue };
        paths.push(Series {
            label: arm.into(),
            points: pts(tr, "x", "y"),
            color,
            dashed: false,
        });
        errors.push(Series {
            label: arm.into(),
            points: pts(tr, "t", "e"),
            color,
            dashed: false,
        });
    }
    if let Some(tr) = traces.get("aukf") {
        let reference = pts(tr, "ref_x", "ref_y");
        paths.push(Series {
            label: "reference".into(),
            points: reference,
            color: palette::TRUTH,
            dashed: true,
        });
    }
    let title = format!("MuJoCo {study}, seed 0");
    chart(
        &dir.join(format!("{study}_trajectory")),
        &format!("{title}: trajectories"),
        "x (m)",
        "y (m)",
        &paths,
        &[],
        &sc.obstacles,
        true,
    )
    .map_err(e)?;
    chart(
        &dir.join(format!("{study}_error")),
        &format!("{title}: position error to the reference"),
        "t (s)",
        "‖e‖ (m)",
        &errors,
        &[],
        &[],
        false,
    )
    .map_err(e)?;
    match traces.get("aukf") {
        Some(tr) => draw_slip(dir, &title, study, tr),
        None => Ok(()),
    }
}

/// The physics' slip against the AUKF's estimate and its ±3σ band.
fn draw_slip(dir: &Path, title: &str, study: &str, tr: &Trace) -> Result<(), String> {
    for (name, truth, est, sd) in [
        ("i_l", "i_l", "est_i_l", "sd_i_l"),
        ("i_r", "i_r", "est_i_r", "sd_i_r"),
        ("delta", "delta", "est_delta", "sd_delta"),
    ] {
        let t = &tr["t"];
        let band = Band {
            label: "AUKF ± 3σ".into(),
            points: (0..t.len())
                .map(|k| {
                    (
                        t[k],
                        tr[est][k] - 3.0 * tr[sd][k],
                        tr[est][k] + 3.0 * tr[sd][k],
                    )
                })
                .collect(),
            color: palette::AUKF,
        };
        let series = [
            Series {
                label: "AUKF estimate".into(),
                points: pts(tr, "t", est),
                color: palette::AUKF,
                dashed: false,
            },
            Series {
                label: "physics (hub velocities)".into(),
                points: pts(tr, "t", truth),
                color: palette::TRUTH,
                dashed: true,
            },
        ];
        band_chart(
            &dir.join(format!("{study}_{name}")),
            &format!("{title}: {name}"),
            ("t (s)", name),
            &series,
            &[band],
        )
        .map_err(e)?;
    }
    Ok(())
}
