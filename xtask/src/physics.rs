//! `cargo xtask physics [--seeds N] [--check]`: the closed loop on MuJoCo,
//! a plant nobody here wrote (`docs/physics.md`).
//!
//! It builds `target/python-venv` with the local package and the pinned
//! MuJoCo 4.0.1 (`cargo xtask python`'s environment), runs
//! `python -m wmr.physics_study` (five studies, five arms, N seeds) into
//! `target/physics/`, and writes `docs/results/physics/`: `runs.csv` (one
//! row per run), `README.md` (the table and the verdicts) and the figures
//! of seed 0.
//!
//! `--check` reruns the studies and compares every number of `runs.csv`
//! with the committed one to a relative 1e-9 (see [`TOLERANCE`]), then the
//! README's bytes.

use std::path::{Path, PathBuf};
use std::process::Command;

use crate::paths::project_root;

mod data;
mod figures;
mod report;

use data::{Run, STUDIES};
use report::{Cell, Claim, cells, pays, verdicts, wins};

/// `--check`'s relative tolerance on every number of `runs.csv`. MuJoCo
/// and the filter are deterministic, so one machine gives the same bytes;
/// the tolerance only forgives the last digits of a float printed and read
/// back. On another CPU the closed loop's swerves are chaotic (a 1e-15
/// difference can decide a manoeuvre) and some runs differ by much more:
/// the check then names them.
pub const TOLERANCE: f64 = 1e-9;

/// `cargo xtask physics` flags.
#[derive(clap::Args, Debug, Clone, Default, PartialEq, Eq)]
pub struct Args {
    /// Seeds per study and arm (default 20).
    #[arg(long)]
    pub seeds: Option<u64>,
    /// Rerun and fail if the committed docs/results/physics differ.
    #[arg(long)]
    pub check: bool,
}

fn out_dir() -> PathBuf {
    project_root().join("docs/results/physics")
}

/// The studies through `python -m wmr.physics_study` into `dir`.
fn simulate(seeds: u64, dir: &Path) -> Result<f64, String> {
    let py = crate::python::venv()?;
    let start = std::time::Instant::now();
    crate::python::run(
        Command::new(&py)
            .args(["-m", "wmr.physics_study", "--out"])
            .arg(dir)
            .args(["--seeds", &seeds.to_string(), "--jobs", "2"])
            .current_dir(project_root()),
    )?;
    Ok(start.elapsed().as_secs_f64())
}

pub fn run(args: &Args) -> Result<(), String> {
    let seeds = args.seeds.unwrap_or(20);
    let work = project_root().join("target/physics");
    let wall = simulate(seeds, &work)?;
    let runs = data::read_runs(&work.join("runs.csv"))?;
    let out = out_dir();
    let files = vec![
        (out.join("runs.csv"), runs_csv(&runs)),
        (out.join("README.md"), readme(&runs, seeds)),
    ];
    if args.check {
        let old = data::read_runs(&out.join("runs.csv"))?;
        let differ = compare(&old, &runs);
        if !differ.is_empty() {
            return Err(format!(
                "docs/results/physics differs: {}",
                differ.join("; ")
            ));
        }
        let stale = crate::paths::stale(&files);
        if !stale.is_empty() {
            return Err(format!(
                "stale (run `cargo xtask physics`): {}",
                stale.join(", ")
            ));
        }
        println!(
            "docs/results/physics is up to date ({} runs in {wall:.1} s)",
            runs.len()
        );
        return Ok(());
    }
    for (path, text) in &files {
        wmr_scenario::output::write_atomic(path, text.as_bytes()).map_err(|e| e.to_string())?;
    }
    for study in STUDIES {
        let trace = data::read_trace(&work.join(format!("trace_{study}.csv")))?;
        figures::draw(&out, study, &trace)?;
    }
    print_speed(&runs);
    println!(
        "wrote {} ({} MuJoCo runs in {wall:.1} s)",
        out.display(),
        runs.len()
    );
    Ok(())
}

/// The runs' wall times (machine-dependent: printed, never committed).
fn print_speed(runs: &[Run]) {
    let pl: Vec<f64> = runs
        .iter()
        .filter(|r| r.study == "paper-line")
        .map(|r| r.wall)
        .collect();
    if let (Some(lo), Some(hi)) = (
        pl.iter().copied().reduce(f64::min),
        pl.iter().copied().reduce(f64::max),
    ) {
        println!(
            "paper-line (20 s at 1 kHz physics, 50 Hz control): {lo:.3}-{hi:.3} s wall per run"
        );
    }
}

/// The runs whose numbers differ beyond [`TOLERANCE`].
fn compare(old: &[Run], new: &[Run]) -> Vec<String> {
    let mut out = Vec::new();
    if old.len() != new.len() {
        out.push(format!("{} runs committed, {} now", old.len(), new.len()));
    }
    for (a, b) in old.iter().zip(new) {
        let same_keys = a.values.keys().eq(b.values.keys());
        let close = |x: f64, y: f64| {
            (x.is_nan() && y.is_nan()) || (x - y).abs() <= TOLERANCE * x.abs().max(y.abs()).max(1.0)
        };
        let bad: Vec<&String> = a
            .values
            .iter()
            .filter(|(k, x)| !close(**x, b.get(k)))
            .map(|(k, _)| k)
            .collect();
        let same_run = (&a.study, &a.arm, a.seed) == (&b.study, &b.arm, b.seed);
        if !same_run || !same_keys || !bad.is_empty() {
            out.push(format!(
                "{} / {} / seed {}: {:?}",
                a.study, a.arm, a.seed, bad
            ));
        }
    }
    out
}

/// `runs.csv` without the wall times.
fn runs_csv(runs: &[Run]) -> String {
    let Some(first) = runs.first() else {
        return String::new();
    };
    let keys: Vec<&String> = first.values.keys().collect();
    let mut s = format!(
        "study,arm,seed,{}\n",
        keys.iter()
            .map(|k| k.as_str())
            .collect::<Vec<_>>()
            .join(",")
    );
    for r in runs {
        let vals: Vec<String> = keys.iter().map(|k| format!("{:?}", r.get(k))).collect();
        s += &format!("{},\"{}\",{},{}\n", r.study, r.arm, r.seed, vals.join(","));
    }
    s
}

fn row(c: &Cell) -> String {
    let (m, sd, max) = c.final_error;
    let [il, ir, de] = c.slip_rmse;
    format!(
        "| {} | {} | {} of {} | {:.3} | {:.3} ± {:.3} (max {:.3}) | {} | {:.4} | {:.4} | {:.3} | {:.3} / {:.3} / {:.3} | {:.0} % | {:.0} % | {:.0} % | {:.2} |\n",
        c.study,
        c.arm,
        c.collisions,
        c.runs,
        c.min_clearance,
        m,
        sd,
        max,
        c.within_2cm,
        c.last_error,
        c.pose_rmse,
        c.slip_rms,
        il,
        ir,
        de,
        100.0 * c.nees_in,
        100.0 * c.nis_in,
        100.0 * c.torque_saturated,
        c.smoothness,
    )
}

fn readme(runs: &[Run], seeds: u64) -> String {
    let mut s = include_str!("physics/header.md").replace("{seeds}", &seeds.to_string());
    s += "| study | arm | collisions | min d − l (m) | final error (m) | seeds ≤ 2 cm | last 2 s (m) | pose RMSE (m) | physics slip RMS | slip RMSE i_L / i_R / δ | NEES in 95 % | NIS in 95 % | torque-limited steps | mean \\|Δω\\| (rad/s per step) |\n";
    s += "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|\n";
    for c in cells(runs) {
        s += &row(&c);
    }
    s += "\n## Verdicts\n\n";
    for v in verdicts(runs) {
        let word = if v.holds { "holds" } else { "does not hold" };
        s += &format!("- **{}**: {word}.", v.claim.text());
        if v.claim == Claim::NoCollision {
            let per: Vec<String> = STUDIES
                .iter()
                .map(|st| {
                    let n: Vec<String> = ["aukf", "ukf", "slip-blind ukf"]
                        .iter()
                        .filter_map(|a| report::cell(runs, st, a))
                        .map(|c| format!("{}", c.collisions))
                        .collect();
                    format!("{st} {}", n.join("/"))
                })
                .collect();
            s += &format!(
                " Runs that collided (AUKF/UKF/slip-blind, of {seeds} each): {}.",
                per.join(", ")
            );
        }
        if v.claim == Claim::SlipAwarePays {
            let per: Vec<String> = STUDIES
                .iter()
                .map(|st| {
                    let (w, n) = wins(runs, st);
                    let (present, better) = pays(runs, st);
                    let slip = if present {
                        "slip present"
                    } else {
                        "no slip to speak of"
                    };
                    let mean = if better { "lower" } else { "not lower" };
                    format!("{st} ({slip}): mean {mean}, {w} of {n} seeds lower")
                })
                .collect();
            s += &format!(
                " The AUKF's pose RMSE against the slip-blind UKF's: {}.",
                per.join("; ")
            );
        }
        s += "\n";
    }
    s + include_str!("physics/footer.md")
}
