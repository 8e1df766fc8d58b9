//! `cargo xtask reproduce [--quick] [--check] [--runs N]`: the paper's
//! Figs 4–5 and Tables 1–2 into `docs/results/`.
//!
//! - default: seed-0 runs, a Monte Carlo over 100 seeds, tables (Markdown,
//!   CSV), every panel (a)–(j) as SVG and PNG, and `README.md` with the
//!   claims of section 5.1 checked, and the experiments of section 5.2
//!   (Figs 8–9, the settling and no-collision claims; `experiments`), and
//!   the robot-log study (`wmr estimate` and `wmr tune` on 10 exported
//!   `paper-line` logs per setting; `logs`), all written to `docs/results/`,
//!   then `docs/results/real/` (when the data is there) and
//!   `docs/results/physics/` (`cargo xtask physics`, when python3 >= 3.9
//!   is there; it says so when it skips);
//! - `--quick`: 8 seeds (2 robot logs per setting), written to
//!   `target/reproduce-quick/` (the CI smoke run; the committed results are
//!   not touched);
//! - `--check`: recompute the tables and the README in memory and fail if
//!   the committed ones differ (no figures are drawn); the MuJoCo results
//!   are left to `cargo xtask physics --check`, which says so.

use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use std::time::Instant;

use ukf_adaptive::AdaptTarget;
use unified_control::DetectionPolicy;
use wmr_scenario::output::{log_csv, write_atomic};
use wmr_scenario::{
    Estimator, Metrics, MonteCarlo, RunLog, Scenario, Summary, monte_carlo, simulate,
};
use wmr_viz::figures::{Drawn, draw_panels};
use wmr_viz::plots::{HLine, Series, chart, log_chart, palette};

use crate::paper::{PAPER_TABLE1, PAPER_TABLE2, PaperTable};
use crate::paths::project_root;
use crate::verdict::Verdict;
use crate::{claims, controllers, experiments, logs, safety, sensitivity};

struct Study {
    builtin: &'static str,
    figure: &'static str,
    fig_dir: &'static str,
    table: &'static str,
    paper: &'static PaperTable,
}

const STUDIES: [Study; 2] = [
    Study {
        builtin: "paper-line",
        figure: "Fig. 4",
        fig_dir: "fig4",
        table: "table1",
        paper: &PAPER_TABLE1,
    },
    Study {
        builtin: "paper-circle",
        figure: "Fig. 5",
        fig_dir: "fig5",
        table: "table2",
        paper: &PAPER_TABLE2,
    },
];

/// The paper's AUKF exactly as printed: Q and R both adapted (eq 19).
fn as_printed(sc: &Scenario) -> Scenario {
    let mut s = sc.clone();
    s.estimator.adaptive.target = AdaptTarget::Both;
    s
}

/// The label of the consistent split's arm (issue 26): Q and R both
/// adapted (the printed AUKF's `target = "both"`, as unguarded), Q from the
/// innovations (`Q = K C_ν Kᵀ`) and R from the residuals (`R = C_ε + H P⁺
/// Hᵀ`, without eq 19's bias, R8): Mohamed & Schwarz's residual-based
/// scheme, [`Estimator::Residual`].
const CONSISTENT: &str = "AUKF, consistent split (Q from innovations, R from residuals)";

/// Assumption 4 as printed: the reference frozen inside the detection region.
fn paper_freeze(sc: &Scenario) -> Scenario {
    let mut s = sc.clone();
    s.controller.detection_policy = DetectionPolicy::FreezeAndJump;
    s
}

/// One Monte-Carlo arm of a study.
struct Arm {
    label: &'static str,
    mc: MonteCarlo,
}

/// Everything computed for one study.
struct StudyResult {
    scenario: Scenario,
    ukf0: RunLog,
    aukf0: RunLog,
    printed0: RunLog,
    freeze0: RunLog,
    arms: Vec<Arm>,
}

fn err(e: impl std::fmt::Display) -> String {
    e.to_string()
}

fn compute(study: &Study, seeds: usize) -> Result<StudyResult, String> {
    let sc = Scenario::builtin(study.builtin).map_err(err)?;
    let printed = as_printed(&sc);
    let freeze = paper_freeze(&sc);
    let ukf0 = simulate(&sc, Estimator::Ukf, 0).map_err(err)?;
    let aukf0 = simulate(&sc, Estimator::Aukf, 0).map_err(err)?;
    let printed0 = simulate(&printed, Estimator::Aukf, 0).map_err(err)?;
    let freeze0 = simulate(&freeze, Estimator::Aukf, 0).map_err(err)?;
    let none = || {};
    let arms = vec![
        Arm {
            label: "UKF",
            mc: monte_carlo(&sc, Estimator::Ukf, 0, seeds, 0, &none).map_err(err)?,
        },
        Arm {
            label: "AUKF",
            mc: monte_carlo(&sc, Estimator::Aukf, 0, seeds, 0, &none).map_err(err)?,
        },
        Arm {
            label: "AUKF as printed (Q and R adapted)",
            mc: monte_carlo(&printed, Estimator::Aukf, 0, seeds, 0, &none).map_err(err)?,
        },
        Arm {
            label: CONSISTENT,
            mc: monte_carlo(&printed, Estimator::Residual, 0, seeds, 0, &none).map_err(err)?,
        },
    ];
    Ok(StudyResult {
        scenario: sc,
        ukf0,
        aukf0,
        printed0,
        freeze0,
        arms,
    })
}

type Pick = fn(&Metrics) -> f64;

/// The errors of one parameter in a run's metrics.
fn param_errors(param: &str) -> fn(&Metrics) -> &wmr_scenario::ErrorStats {
    match param {
        "i_L" => |m| &m.i_l.vs_nominal,
        "i_R" => |m| &m.i_r.vs_nominal,
        _ => |m| &m.delta.vs_nominal,
    }
}

fn param_picks(param: &str) -> (Pick, Pick) {
    match param {
        "i_L" => (|m| m.i_l.vs_nominal.max_abs, |m| m.i_l.vs_nominal.mean_abs),
        "i_R" => (|m| m.i_r.vs_nominal.max_abs, |m| m.i_r.vs_nominal.mean_abs),
        _ => (
            |m| m.delta.vs_nominal.max_abs,
            |m| m.delta.vs_nominal.mean_abs,
        ),
    }
}

fn summary(mc: &MonteCarlo, f: Pick) -> Summary {
    Summary::of(&mc.runs.iter().map(f).collect::<Vec<_>>())
}

/// One row of a table.
struct Row {
    filter: &'static str,
    param: &'static str,
    seed0: (f64, f64),
    mc_max: Summary,
    mc_mean: Summary,
    /// |mean_k e_k| per run (the reading `sensitivity.md` finds closest
    /// to the paper's "absolute mean error").
    mc_abs_mean: Summary,
    mc_rmse: Summary,
    /// max_k (ê − s) and max_k (s − ê) per run.
    mc_over: Summary,
    mc_under: Summary,
    paper: (f64, f64),
}

fn rows(study: &Study, r: &StudyResult) -> Vec<Row> {
    study
        .paper
        .iter()
        .map(|&(filter, param, pmax, pmean)| {
            let (fmax, fmean) = param_picks(param);
            let (log, arm) = if filter == "UKF" {
                (&r.ukf0, &r.arms[0])
            } else {
                (&r.aukf0, &r.arms[1])
            };
            let m0 = Metrics::of(&r.scenario, log);
            let errs = param_errors(param);
            let over = |f: fn(&wmr_scenario::ErrorStats) -> f64| {
                Summary::of(&arm.mc.runs.iter().map(|m| f(errs(m))).collect::<Vec<_>>())
            };
            Row {
                filter,
                param,
                seed0: (fmax(&m0), fmean(&m0)),
                mc_max: summary(&arm.mc, fmax),
                mc_mean: summary(&arm.mc, fmean),
                mc_abs_mean: over(|e| e.signed_mean.abs()),
                mc_rmse: over(|e| e.rmse),
                mc_over: over(|e| e.max_over),
                mc_under: over(|e| e.max_under),
                paper: (pmax, pmean),
            }
        })
        .collect()
}

/// A reading of the paper's "absolute mean error" compared with its
/// table: ours over the paper's, as the geometric mean over the table's
/// entries and the largest factor either way, and for how many parameters
/// our AUKF is below our UKF (the paper's is for all three).
#[derive(Clone, Copy, Debug, PartialEq)]
struct MeanReading {
    name: &'static str,
    ratio: f64,
    worst: f64,
    order: usize,
}

/// A value of a table row.
type RowPick = fn(&Row) -> f64;

fn mean_readings(rows: &[Row]) -> Vec<MeanReading> {
    let picks: [(&'static str, RowPick); 3] = [
        ("mean |e|", |r| r.mc_mean.mean),
        ("|mean e|", |r| r.mc_abs_mean.mean),
        ("RMSE", |r| r.mc_rmse.mean),
    ];
    picks
        .iter()
        .map(|&(name, f)| {
            let logs: Vec<f64> = rows.iter().map(|r| (f(r) / r.paper.1).ln()).collect();
            let n = logs.len().max(1) as f64;
            let order = rows
                .iter()
                .filter(|a| a.filter == "AUKF")
                .filter(|a| {
                    rows.iter()
                        .any(|u| u.filter == "UKF" && u.param == a.param && f(a) < f(u))
                })
                .count();
            MeanReading {
                name,
                ratio: (logs.iter().sum::<f64>() / n).exp(),
                worst: logs.iter().map(|l| l.abs()).fold(0.0, f64::max).exp(),
                order,
            }
        })
        .collect()
}

/// i_R's max over i_L's, per filter, under each reading of "max", and the
/// paper's: `(reading, [UKF, AUKF])`. Both steps are 0.15 in size, so a
/// reading symmetric in the wheels gives about 1 (the paper's is 0.26–0.35).
fn max_asymmetry(rows: &[Row]) -> Vec<(&'static str, [f64; 2])> {
    let picks: [(&'static str, RowPick); 4] = [
        ("the paper's", |r| r.paper.0),
        ("max |e|", |r| r.mc_max.mean),
        ("max (ê − s)", |r| r.mc_over.mean),
        ("max (s − ê)", |r| r.mc_under.mean),
    ];
    let of = |filter: &str, p: &str| rows.iter().find(|r| r.filter == filter && r.param == p);
    picks
        .iter()
        .map(|&(name, f)| {
            let ratio = |filter| match (of(filter, "i_R"), of(filter, "i_L")) {
                (Some(r), Some(l)) => f(r) / f(l),
                _ => f64::NAN,
            };
            (name, [ratio("UKF"), ratio("AUKF")])
        })
        .collect()
}

fn table_md(study: &Study, rows: &[Row], seeds: usize) -> String {
    let mut s = String::new();
    let _ = writeln!(
        s,
        "# {} — estimation errors of the slip parameters ({})\n",
        study.table.replace("table", "Table "),
        study.builtin
    );
    let _ = writeln!(
        s,
        "Errors are against the noise-free nominal slip, over every step of the run: **max** = max_k |ê_k − s_k|, \
         **mean |e|** = mean_k |ê_k − s_k|, **|mean e|** = |mean_k (ê_k − s_k)|, **RMSE** = √(mean_k (ê_k − s_k)²), each \
         per run. \"seed 0\" is one run; \"MC\" is the mean ± 95 % CI (Student t) over {seeds} seeds (0..{seeds}). The \
         last two columns are the paper's printed values, for comparison only.\n"
    );
    let _ = writeln!(
        s,
        "| filter | parameter | max, seed 0 | mean \\|e\\|, seed 0 | max, MC | mean \\|e\\|, MC | \\|mean e\\|, MC | RMSE, MC | max (paper) | mean (paper) |"
    );
    let _ = writeln!(s, "|---|---|---|---|---|---|---|---|---|---|");
    let pm = |x: &Summary| format!("{:.4} ± {:.4}", x.mean, x.ci95);
    for r in rows {
        let _ = writeln!(
            s,
            "| {} | {} | {:.4} | {:.4} | {} | {} | {} | {} | {:.4} | {:.4} |",
            r.filter,
            r.param,
            r.seed0.0,
            r.seed0.1,
            pm(&r.mc_max),
            pm(&r.mc_mean),
            pm(&r.mc_abs_mean),
            pm(&r.mc_rmse),
            r.paper.0,
            r.paper.1
        );
    }
    let _ = writeln!(
        s,
        "\nEach reading of the paper's \"absolute mean error\" against its column (ours over the paper's: the geometric \
         mean over the {} entries, and the largest factor either way; order: for how many parameters our AUKF is below our \
         UKF, as the paper's is for all three):\n\n| reading | ratio | worst factor | order |\n|---|---|---|---|",
        rows.len()
    );
    for m in mean_readings(rows) {
        let _ = writeln!(
            s,
            "| {} | {:.2} | {:.2} | {}/3 |",
            m.name.replace('|', "\\|"),
            m.ratio,
            m.worst,
            m.order
        );
    }
    let _ = writeln!(
        s,
        "\nThe paper's i_R max is below i_R's 0.15 step. Both parameters step by 0.15 at the abrupt change (i_L up, \
         i_R down), so a reading symmetric in the wheels gives i_R's max about equal to i_L's; the paper's is a \
         quarter to a third of it. i_R max over i_L max (MC means):\n\n| reading | UKF | AUKF |\n|---|---|---|"
    );
    for (name, [u, a]) in max_asymmetry(rows) {
        let _ = writeln!(s, "| {} | {u:.2} | {a:.2} |", name.replace('|', "\\|"));
    }
    s
}

fn table_csv(rows: &[Row], seeds: usize) -> String {
    let mut s = String::from(
        "filter,parameter,max_seed0,mean_seed0,max_mc_mean,max_mc_ci95,mean_mc_mean,mean_mc_ci95,abs_mean_mc_mean,abs_mean_mc_ci95,rmse_mc_mean,rmse_mc_ci95,mc_seeds,max_paper,mean_paper\n",
    );
    for r in rows {
        let _ = writeln!(
            s,
            "{},{},{:.6},{:.6},{:.6},{:.6},{:.6},{:.6},{:.6},{:.6},{:.6},{:.6},{},{},{}",
            r.filter,
            r.param,
            r.seed0.0,
            r.seed0.1,
            r.mc_max.mean,
            r.mc_max.ci95,
            r.mc_mean.mean,
            r.mc_mean.ci95,
            r.mc_abs_mean.mean,
            r.mc_abs_mean.ci95,
            r.mc_rmse.mean,
            r.mc_rmse.ci95,
            seeds,
            r.paper.0,
            r.paper.1
        );
    }
    s
}

fn fmt_opt(v: Option<f64>) -> String {
    v.map_or_else(|| "never".to_string(), |t| format!("{t:.2} s"))
}

type Results<'a> = [(&'a Study, StudyResult, Vec<Row>)];

/// `docs/results/README.md`'s section 5.1 part: the three claims, decided
/// in [`claims`], and the failing paper settings.
fn readme(results: &Results<'_>, seeds: usize) -> String {
    let mut s = readme_header(seeds);
    let arms = outcomes(results);
    let c1 = claims::no_collision(&arms);
    let c2 = claims::bounded_tracking(&arms);
    let entries = entries(results);
    let plain: Vec<claims::Entry> = entries.iter().map(|e| e.3).collect();
    let c3 = claims::aukf_beats_ukf(&plain);
    s += &claim1_section(results, &c1);
    s += &claim2_section(results, &c2);
    let split = consistent_entries(results);
    let c3_split = claims::aukf_beats_ukf(&split);
    s += &claim3_section(&entries, &c3, (&split, &c3_split));
    let held = usize::from(c1.holds) + usize::from(c2.holds) + usize::from(c3.holds);
    let _ = writeln!(s, "## Summary\n");
    let _ = writeln!(
        s,
        "{held} of 3 claims hold as stated (claim 2 only as a bounded error, see above).\n"
    );
    s + &failures_section(results)
}

fn holds_word(holds: bool) -> &'static str {
    if holds { "Holds" } else { "Does not hold" }
}

fn readme_header(seeds: usize) -> String {
    let mut s = String::new();
    let _ = writeln!(
        s,
        "# Reproduction of sections 5.1 and 5.2 (Figs 4–5, Tables 1–2, Figs 8–9)\n"
    );
    let _ = writeln!(
        s,
        "Generated by `cargo xtask reproduce` ({seeds} Monte-Carlo seeds); `cargo xtask reproduce --check` fails when this \
         file or the tables are stale. Every number below comes from that command. The interpretation of every setting the \
         paper leaves open is in [`docs/reproduction.md`](../reproduction.md); the scenario files are \
         [`paper-line.toml`](../../scenarios/paper-line.toml), [`paper-circle.toml`](../../scenarios/paper-circle.toml), \
         [`exp-line.toml`](../../scenarios/exp-line.toml) and [`exp-circle.toml`](../../scenarios/exp-circle.toml).\n"
    );
    let _ = writeln!(
        s,
        "- Table 1 (straight line): [`table1.md`](table1.md), [`table1.csv`](table1.csv); Fig. 4 panels (a)–(j): [`fig4/`](fig4/)."
    );
    let _ = writeln!(
        s,
        "- Table 2 (circle): [`table2.md`](table2.md), [`table2.csv`](table2.csv); Fig. 5 panels (a)–(j): [`fig5/`](fig5/)."
    );
    let _ = writeln!(
        s,
        "- Failing paper settings, shown next to the repaired defaults: [`failures/`](failures/)."
    );
    let _ = writeln!(
        s,
        "- The experiments of section 5.2 as simulated testbeds: Fig. 8 (line) and Fig. 9 (circle) panels (a) trajectory, (b) position errors, (c) heading error and (d) ‖e‖ on a log axis with claim (d)'s bands: \
         [`fig8/`](fig8/), [`fig9/`](fig9/); settling and collisions: the last section below, [`experiments.csv`](experiments.csv).\n"
    );
    let _ = writeln!(
        s,
        "\"AUKF\" is the paper's covariance matching (eqs 19–20, window 100, mean over the window, residual signal) adapting **R**; \
         \"AUKF as printed\" also adapts **Q** by `Q = K C Kᵀ`, which diverges (R18 in `docs/reproduction.md`); \
         \"consistent split\" adapts both, Q from the innovations (`Q = K C_ν Kᵀ`) and R from the residuals \
         (`R = C_ε + H P⁺ Hᵀ`, eq 19 without its bias, R8), equally unguarded.\n"
    );
    s
}

/// Every Monte-Carlo arm of every study, as the claims read it.
fn outcomes<'a>(results: &'a Results<'_>) -> Vec<claims::ArmOutcome<'a>> {
    let mut out = Vec::new();
    for (_, r, _) in results {
        for arm in &r.arms {
            let runs = &arm.mc.runs;
            out.push(claims::ArmOutcome {
                label: arm.label,
                runs: runs.len(),
                collisions: arm.mc.collisions(),
                final_error: summary(&arm.mc, |m| m.final_position_error).mean,
                settled: runs
                    .iter()
                    .filter(|m| m.settling_time_abs.is_some())
                    .count(),
            });
        }
    }
    out
}

fn claim1_section(results: &Results<'_>, v: &Verdict<claims::Claim>) -> String {
    let mut s = String::new();
    let _ = writeln!(s, "## Claim 1 — no collision, in every run\n");
    let _ = writeln!(
        s,
        "| study | filter | runs with a collision | min d_ro over all runs (m) | l (m) |"
    );
    let _ = writeln!(s, "|---|---|---|---|---|");
    for (study, r, _) in results {
        let l = r.scenario.obstacles.first().map_or(f64::NAN, |o| o.l);
        for arm in &r.arms {
            let c = arm.mc.collisions();
            let dmin = arm
                .mc
                .runs
                .iter()
                .map(|m| m.min_distance)
                .fold(f64::INFINITY, f64::min);
            let _ = writeln!(
                s,
                "| {} | {} | {c} of {} | {dmin:.3} | {l} |",
                study.builtin,
                arm.label,
                arm.mc.runs.len()
            );
        }
    }
    let _ = writeln!(
        s,
        "\n**{}** for the UKF and the AUKF (the defaults).\n",
        holds_word(v.holds)
    );
    s
}

fn claim2_section(results: &Results<'_>, v: &Verdict<claims::Claim>) -> String {
    let mut s = String::new();
    let _ = writeln!(
        s,
        "## Claim 2 — the tracking errors converge outside the detection region\n"
    );
    let _ = writeln!(
        s,
        "The paper says the errors converge to zero; for its eq 33 eq 45 only proves a bound, because eq 33 has no \
         feed-forward: a lag k₁‖e‖ = v_r (= 2/50 = 0.04 m) remains (R16; the printed law's rows in the control-quality table \
         below). The default controller is the repaired law (R23), which feeds the reference velocity forward. Position \
         error ‖(e₁, e₂)‖ of the true robot at the end of the run and settling times (first time after which the error \
         stays inside the band whenever the robot is outside the detection region; the 0.5 % band is 0.5 % of the initial \
         error):\n"
    );
    let _ = writeln!(
        s,
        "| study | filter | final error, MC mean ± 95% CI (m) | RMSE outside detection, MC mean (m) | settled to 0.1 m (runs) | settled to 0.5 % (runs) | seed 0: settling to 0.1 m |"
    );
    let _ = writeln!(s, "|---|---|---|---|---|---|---|");
    for (study, r, _) in results {
        for arm in &r.arms {
            s += &claim2_row(study, arm);
        }
    }
    let _ = writeln!(
        s,
        "\n**{}** as a bounded error (within 0.1 m at the end of every UKF and AUKF run, mean over the runs); how close to \
         zero is in the control-quality table (the last-2-s error), and the 0.5 % band is reached late or not at all because \
         the band (1.4 cm on the line) is of the order of the estimation error.\n",
        holds_word(v.holds)
    );
    s
}

fn claim2_row(study: &Study, arm: &Arm) -> String {
    let fin = summary(&arm.mc, |m| m.final_position_error);
    let rmse = summary(&arm.mc, |m| m.tracking_rmse_outside);
    let runs = &arm.mc.runs;
    let s_abs = runs
        .iter()
        .filter(|m| m.settling_time_abs.is_some())
        .count();
    let s_frac = runs
        .iter()
        .filter(|m| m.settling_time_fraction.is_some())
        .count();
    // Seed 0 is the Monte Carlo's first run (the same run as the figures').
    let seed0 = runs.first().and_then(|m| m.settling_time_abs);
    format!(
        "| {} | {} | {:.4} ± {:.4} | {:.4} | {s_abs} of {n} | {s_frac} of {n} | {} |\n",
        study.builtin,
        arm.label,
        fin.mean,
        fin.ci95,
        rmse.mean,
        fmt_opt(seed0),
        n = runs.len()
    )
}

/// Every entry of Tables 1–2: the study, the parameter, max or mean, and
/// both filters' Monte-Carlo summaries.
fn entries<'a>(
    results: &'a Results<'_>,
) -> Vec<(&'a str, &'static str, &'static str, claims::Entry)> {
    let mut out = Vec::new();
    for (study, _, rows) in results {
        for p in ["i_L", "i_R", "delta"] {
            let u = rows.iter().find(|r| r.filter == "UKF" && r.param == p);
            let a = rows.iter().find(|r| r.filter == "AUKF" && r.param == p);
            if let (Some(u), Some(a)) = (u, a) {
                for (entry, ukf, aukf) in
                    [("max", u.mc_max, a.mc_max), ("mean", u.mc_mean, a.mc_mean)]
                {
                    out.push((study.builtin, p, entry, claims::Entry { ukf, aukf }));
                }
            }
        }
    }
    out
}

type Entries<'a> = [(&'a str, &'static str, &'static str, claims::Entry)];

/// The entries of claim 3 with the consistent split in the AUKF's place
/// (in the order of [`entries`]).
fn consistent_entries(results: &Results<'_>) -> Vec<claims::Entry> {
    let mut out = Vec::new();
    for (_, r, rows) in results {
        let Some(arm) = r.arms.iter().find(|a| a.label == CONSISTENT) else {
            continue;
        };
        for p in ["i_L", "i_R", "delta"] {
            let (fmax, fmean) = param_picks(p);
            if let Some(u) = rows.iter().find(|r| r.filter == "UKF" && r.param == p) {
                for (ukf, pick) in [(u.mc_max, fmax), (u.mc_mean, fmean)] {
                    let aukf = summary(&arm.mc, pick);
                    out.push(claims::Entry { ukf, aukf });
                }
            }
        }
    }
    out
}

type Judged<'a> = (
    &'a [claims::Entry],
    &'a Verdict<claims::Claim, claims::Wins>,
);

fn claim3_section(
    entries: &Entries<'_>,
    v: &Verdict<claims::Claim, claims::Wins>,
    (split, vs): Judged<'_>,
) -> String {
    let mut s = String::new();
    let _ = writeln!(
        s,
        "## Claim 3 — the AUKF beats the UKF on every max and mean entry of both tables\n"
    );
    let _ = writeln!(
        s,
        "Compared on the Monte-Carlo means (seed-0 values in the tables):\n"
    );
    let _ = writeln!(
        s,
        "| study | parameter | entry | UKF | AUKF | AUKF smaller | CIs separate | consistent split | split smaller | CIs separate |"
    );
    let _ = writeln!(s, "|---|---|---|---|---|---|---|---|---|---|");
    let yes = |b: bool| if b { "yes" } else { "no" };
    for (k, (study, p, entry, e)) in entries.iter().enumerate() {
        let c = split.get(k).map_or("— | — | —".to_string(), |c| {
            format!(
                "{:.4} | {} | {}",
                c.aukf.mean,
                yes(c.aukf_smaller()),
                yes(c.separate())
            )
        });
        let _ = writeln!(
            s,
            "| {study} | {p} | {entry} | {:.4} | {:.4} | {} | {} | {c} |",
            e.ukf.mean,
            e.aukf.mean,
            yes(e.aukf_smaller()),
            yes(e.separate())
        );
    }
    let claims::Wins { wins, total } = v.evidence;
    let _ = writeln!(
        s,
        "\n**{}**: the AUKF is smaller on {wins} of {total} entries.\n",
        holds_word(v.holds)
    );
    let claims::Wins { wins, total } = vs.evidence;
    let _ = writeln!(
        s,
        "The consistent split ({CONSISTENT}; shown, not judged: the AUKF of the claim is our default) is smaller than \
         the UKF on {wins} of {total} entries ({}); its collisions and final errors are in claims 1 and 2.\n",
        if vs.holds {
            "it would hold"
        } else {
            "it would not hold either"
        }
    );
    s
}

fn failures_section(results: &Results<'_>) -> String {
    let mut s = String::new();
    // Failures.
    let _ = writeln!(s, "## Paper settings that make the loop fail (seed 0)\n");
    let _ = writeln!(
        s,
        "| study | variant | distance to the time-indexed reference at the end (m) | min d_ro (m) | collided | time in detection (s) | reference frozen (s) |"
    );
    let _ = writeln!(s, "|---|---|---|---|---|---|---|");
    for (study, r, _) in results {
        for (label, log) in [
            ("AUKF (default)", &r.aukf0),
            ("AUKF as printed: Q and R adapted", &r.printed0),
            ("Assumption 4 as printed: reference frozen", &r.freeze0),
        ] {
            let m = Metrics::of(&r.scenario, log);
            let gap = log.rows.last().map_or(f64::NAN, |row| {
                use unified_control::Trajectory;
                let rs = r.scenario.timed_reference().sample(row.t);
                (row.x - rs.x).hypot(row.y - rs.y)
            });
            let _ = writeln!(
                s,
                "| {} | {label} | {gap:.3} | {:.3} | {} | {:.2} | {:.2} |",
                study.builtin, m.min_distance, m.collided, m.time_in_detection, m.time_frozen
            );
        }
    }
    let _ = writeln!(
        s,
        "\nWith both noises adapted the slip variance collapses (Q = K C Kᵀ shrinks while the slip is constant), the jump then \
         inflates R, the filter stops following the measurements and the pose estimate drifts off; freezing the reference parks \
         the robot at the zero of E = e + ∇V_ob inside the detection region. Trajectories: `failures/`.\n"
    );
    s
}

fn draw_failures(dir: &Path, study: &Study, r: &StudyResult) -> Result<(), String> {
    let rf = r.scenario.reference;
    use unified_control::Trajectory;
    let reference: Vec<(f64, f64)> = r
        .aukf0
        .rows
        .iter()
        .map(|row| {
            let s = rf.sample(row.t);
            (s.x, s.y)
        })
        .collect();
    let path = |log: &RunLog| {
        log.rows
            .iter()
            .map(|row| (row.x, row.y))
            .collect::<Vec<_>>()
    };
    let series = vec![
        Series {
            label: "reference".into(),
            points: reference,
            color: palette::TRUTH,
            dashed: true,
        },
        Series {
            label: "AUKF (default: R adapted)".into(),
            points: path(&r.aukf0),
            color: palette::AUKF,
            dashed: false,
        },
        Series {
            label: "AUKF as printed (Q and R adapted)".into(),
            points: path(&r.printed0),
            color: palette::FAIL2,
            dashed: false,
        },
        Series {
            label: "reference frozen inside detection (Assumption 4)".into(),
            points: path(&r.freeze0),
            color: palette::FAIL,
            dashed: false,
        },
    ];
    chart(
        &dir.join(format!("{}_trajectories", study.fig_dir)),
        &format!(
            "{}: failing paper settings against the defaults (seed 0)",
            study.figure
        ),
        "x (m)",
        "y (m)",
        &series,
        &[],
        &r.scenario.obstacles,
        true,
    )
    .map_err(err)?;
    draw_estimation_errors(dir, study, r)
}

/// The position estimation error of the default AUKF and the printed one.
fn draw_estimation_errors(dir: &Path, study: &Study, r: &StudyResult) -> Result<(), String> {
    let est_err = |log: &RunLog| {
        log.rows
            .iter()
            .map(|row| (row.t, (row.est_x - row.x).hypot(row.est_y - row.y)))
            .collect::<Vec<_>>()
    };
    // The default drawn last, over the printed one until that parts.
    let series = vec![
        Series {
            label: "AUKF as printed".into(),
            points: est_err(&r.printed0),
            color: palette::FAIL2,
            dashed: false,
        },
        Series {
            label: "AUKF (default)".into(),
            points: est_err(&r.aukf0),
            color: palette::AUKF,
            dashed: false,
        },
    ];
    // A log axis: the default's millimetres beside the printed one's metres.
    log_chart(
        &dir.join(format!("{}_estimation_error", study.fig_dir)),
        &format!(
            "{}: position estimation error, default vs as printed (log axis)",
            study.figure
        ),
        ("t (s)", "|estimated - true position| (m)"),
        &series,
        &[HLine {
            label: "1 cm".into(),
            y: 0.01,
            color: palette::TRUTH,
        }],
    )
    .map_err(err)
}

/// The results README's section on robot logs: the verdicts, and where the
/// tables are.
fn logs_section(verdicts: &[logs::LogVerdict], seeds: u64) -> String {
    let mut s = format!(
        "\n## Robot logs: `wmr estimate` and `wmr tune` on simulated logs\n\n\
         {seeds} exported `paper-line` logs per setting; every seed and the fitted variances are in \
         [robot-logs.md](robot-logs.md) and `robot-logs.csv`, the slip estimates with ±3σ bands in `logs/`.\n\n\
         | claim | verdict | evidence |\n|---|---|---|\n"
    );
    for v in verdicts {
        let verdict = if v.holds { "**holds**" } else { "**fails**" };
        let _ = writeln!(s, "| {} | {verdict} | {} |", v.claim, v.evidence);
    }
    s
}

/// `cargo xtask reproduce` flags.
#[derive(clap::Args, Debug, Clone, Default, PartialEq, Eq)]
pub struct Args {
    /// 8 seeds (2 robot logs and sweep seeds per setting) into
    /// `target/reproduce-quick/`; the committed results are not touched.
    #[arg(long)]
    pub quick: bool,
    /// Recompute the tables and READMEs in memory and fail if the committed
    /// ones differ (no figures are drawn).
    #[arg(long)]
    pub check: bool,
    /// Monte-Carlo seeds (default 100, or 8 with `--quick`); at least 2,
    /// for a confidence interval.
    #[arg(long, value_parser = clap::value_parser!(u64).range(2..))]
    pub runs: Option<u64>,
}

pub fn run(args: &Args) -> Result<(), String> {
    let quick = args.quick;
    let seeds = args
        .runs
        .map_or(if quick { 8 } else { 100 }, |n| n as usize);
    let root = project_root();
    let out: PathBuf = if quick {
        root.join("target/reproduce-quick")
    } else {
        root.join("docs/results")
    };
    let start = Instant::now();
    let c = compute_all(quick, seeds)?;
    let computed = start.elapsed();
    let files = c.files(&out);
    if args.check {
        let stale = crate::paths::stale(&files);
        if !stale.is_empty() {
            return Err(format!(
                "stale results (run `cargo xtask reproduce` and commit): {}",
                stale.join(", ")
            ));
        }
        println!(
            "docs/results is up to date ({seeds} seeds, computed in {:.1} s)",
            computed.as_secs_f64()
        );
        real_too(true)?;
        println!(
            "docs/results/physics not checked here: `cargo xtask physics --check` reruns the \
             MuJoCo studies (a Python venv with MuJoCo, about 2 minutes)"
        );
        return Ok(());
    }
    for (path, text) in &files {
        write_atomic(path, text.as_bytes()).map_err(err)?;
    }
    c.draw(&out, quick)?;
    println!(
        "wrote {} ({} seeds): simulations {:.1} s, total {:.1} s",
        out.display(),
        seeds,
        computed.as_secs_f64(),
        start.elapsed().as_secs_f64()
    );
    if quick {
        return Ok(());
    }
    real_too(false)?;
    physics_too()
}

/// `docs/results/physics/` (`cargo xtask physics`) when the machine has
/// Python 3.9 or later; otherwise say so.
fn physics_too() -> Result<(), String> {
    if !crate::python::host_python_usable() {
        println!("docs/results/physics not regenerated: no python3 >= 3.9 (`$PYTHON` or python3)");
        return Ok(());
    }
    crate::physics::run(&crate::physics::Args::default())
}

/// `docs/results/real/` (`cargo xtask real`) with the default data folder,
/// checked or regenerated, when the folder is there; otherwise say so.
fn real_too(check: bool) -> Result<(), String> {
    let data = crate::real::default_data();
    if !data.join(crate::real::LOG_DIR).is_dir() {
        println!(
            "docs/results/real not {}: no real-robot data at {}",
            if check { "checked" } else { "regenerated" },
            data.display()
        );
        return Ok(());
    }
    crate::real::run(&crate::real::Args {
        data: Some(data),
        check,
    })
}

/// Everything `reproduce` computes before it writes anything.
struct Computed {
    seeds: usize,
    results: Vec<(&'static Study, StudyResult, Vec<Row>)>,
    control_rows: Vec<controllers::Row>,
    traces: Vec<(&'static Study, controllers::Traces)>,
    checks: Vec<controllers::Check>,
    exp_rows: Vec<experiments::Row>,
    exp_traces: Vec<(&'static experiments::Experiment, experiments::Traces)>,
    exp_verdicts: Vec<Verdict<experiments::Claim>>,
    log_seeds: u64,
    log_rows: Vec<logs::Row>,
    log_trace: Option<logs::Trace>,
    log_verdicts: Vec<logs::LogVerdict>,
    sens_seeds: usize,
    sens_rows: Vec<sensitivity::Row>,
    safety_rows: Vec<safety::Row>,
}

fn compute_all(quick: bool, seeds: usize) -> Result<Computed, String> {
    let mut results = Vec::new();
    for study in &STUDIES {
        let r = compute(study, seeds)?;
        let rows = rows(study, &r);
        results.push((study, r, rows));
    }
    let mut control_rows = Vec::new();
    let mut traces = Vec::new();
    for study in &STUDIES {
        let (rows, t) = controllers::compute(study.builtin, seeds)?;
        control_rows.extend(rows);
        traces.push((study, t));
    }
    let checks = controllers::verdicts(&control_rows);
    let mut exp_rows = Vec::new();
    let mut exp_traces = Vec::new();
    for e in &experiments::EXPERIMENTS {
        let (rows, t) = experiments::compute(e.builtin, seeds)?;
        exp_rows.extend(rows);
        exp_traces.push((e, t));
    }
    let exp_verdicts = experiments::verdicts(&exp_rows);
    let log_seeds = if quick { 2 } else { 10 };
    let (log_rows, log_trace) = logs::compute(log_seeds)?;
    let log_verdicts = logs::verdicts(&log_rows);
    let sens_seeds = if quick { 2 } else { 10 };
    let mut sens_rows = sensitivity::compute("paper-line", &PAPER_TABLE1, sens_seeds)?;
    sens_rows.extend(sensitivity::compute(
        "paper-circle",
        &PAPER_TABLE2,
        sens_seeds,
    )?);
    let safety_rows = safety::compute_all(seeds)?;
    Ok(Computed {
        safety_rows,
        seeds,
        results,
        control_rows,
        traces,
        checks,
        exp_rows,
        exp_traces,
        exp_verdicts,
        log_seeds,
        log_rows,
        log_trace,
        log_verdicts,
        sens_seeds,
        sens_rows,
    })
}

impl Computed {
    /// Every table and README, with its path under `out`.
    fn files(&self, out: &Path) -> Vec<(PathBuf, String)> {
        let seeds = self.seeds;
        let mut files: Vec<(PathBuf, String)> = Vec::new();
        for (study, _, rows) in &self.results {
            let md = table_md(study, rows, seeds);
            files.push((out.join(format!("{}.md", study.table)), md));
            let csv = table_csv(rows, seeds);
            files.push((out.join(format!("{}.csv", study.table)), csv));
        }
        files.push((
            out.join("README.md"),
            readme(&self.results, seeds)
                + &controllers::markdown(&self.control_rows, &self.checks, seeds)
                + &experiments::markdown(&self.exp_rows, &self.exp_verdicts, seeds)
                + &logs_section(&self.log_verdicts, self.log_seeds)
                + "\n## Tables 1–2 explained by a sweep\n\n\
                   The settings the paper leaves open (the slip states' Q, the sensor noise, the slip \
                   noise) crossed with six readings of its \"mean\" error and six of its \"max\", against Tables \
                   1–2: [sensitivity.md](sensitivity.md); figures in `sensitivity/`.\n\
                   \n## Safe under real motors\n\n\
                   Every law with and without the safety filter on four drives from ideal to \
                   100 ms / 20 rad/s², on both paper studies and both experiments, with the targets \
                   of the safety issue: [safety/README.md](safety/README.md) (R29).\n\
                   \n## A real robot's log (UTIAS Lost in the Woods)\n\n\
                   Does estimating slip pay on a real robot? Every filter and slip model against \
                   slip-blind through camera outages of 1, 3 and 10 s, with the verdict in one line \
                   per filter: [real/README.md](real/README.md) (`cargo xtask real`; the data are a \
                   shared test input, not in this repository).\n",
        ));
        let robot_logs = logs::markdown(&self.log_rows, &self.log_verdicts, self.log_seeds);
        files.push((out.join("robot-logs.md"), robot_logs));
        files.push((out.join("robot-logs.csv"), logs::csv(&self.log_rows)));
        let sensitivity = sensitivity::markdown(&self.sens_rows, self.sens_seeds);
        files.push((out.join("sensitivity.md"), sensitivity));
        let control = controllers::csv(&self.control_rows);
        files.push((out.join("controllers.csv"), control));
        files.push((
            out.join("experiments.csv"),
            experiments::csv(&self.exp_rows),
        ));
        files.extend(safety::files(&out.join("safety"), &self.safety_rows, seeds));
        files
    }

    /// Every figure under `out` (and, with `quick`, seed 0's AUKF log).
    fn draw(&self, out: &Path, quick: bool) -> Result<(), String> {
        for (study, r, _) in &self.results {
            let dir = out.join(study.fig_dir);
            std::fs::create_dir_all(&dir).map_err(err)?;
            let drawn = [
                Drawn {
                    label: "UKF",
                    log: &r.ukf0,
                    color: palette::UKF,
                },
                Drawn {
                    label: "AUKF",
                    log: &r.aukf0,
                    color: palette::AUKF,
                },
            ];
            draw_panels(&dir, &format!("{} ", study.figure), &r.scenario, &drawn).map_err(err)?;
            let fails = out.join("failures");
            std::fs::create_dir_all(&fails).map_err(err)?;
            draw_failures(&fails, study, r)?;
            if quick {
                write_atomic(
                    &dir.join("aukf_seed0.csv"),
                    &log_csv(&r.aukf0.rows).map_err(err)?,
                )
                .map_err(err)?;
            }
        }
        let dir = out.join("controllers");
        std::fs::create_dir_all(&dir).map_err(err)?;
        for (study, t) in &self.traces {
            controllers::draw(&dir, study.figure, study.fig_dir, t)?;
        }
        for (e, t) in &self.exp_traces {
            let dir = out.join(e.fig_dir);
            std::fs::create_dir_all(&dir).map_err(err)?;
            experiments::draw(&dir, e.figure, t)?;
        }
        let dir = out.join("sensitivity");
        std::fs::create_dir_all(&dir).map_err(err)?;
        sensitivity::draw(&dir, &self.sens_rows)?;
        if let Some(t) = &self.log_trace {
            let dir = out.join("logs");
            std::fs::create_dir_all(&dir).map_err(err)?;
            logs::draw(&dir, t)?;
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn row(filter: &'static str, param: &'static str, ours: [f64; 3], paper: f64) -> Row {
        let s = |x: f64| Summary::of(&[x, x]);
        Row {
            filter,
            param,
            seed0: (0.0, 0.0),
            mc_max: s(0.0),
            mc_mean: s(ours[0]),
            mc_abs_mean: s(ours[1]),
            mc_rmse: s(ours[2]),
            mc_over: s(0.0),
            mc_under: s(0.0),
            paper: (0.0, paper),
        }
    }

    #[test]
    fn mean_readings_are_geometric_ratios_to_the_papers_column() {
        let rows = [
            row("UKF", "i_L", [2.0, 0.5, 4.0], 1.0),
            row("AUKF", "i_L", [8.0, 0.125, 4.0], 2.0),
        ];
        let m = mean_readings(&rows);
        assert_eq!(
            m.iter().map(|m| m.name).collect::<Vec<_>>(),
            ["mean |e|", "|mean e|", "RMSE"]
        );
        // mean |e|: factors 2 and 4: geometric mean √8, worst 4; the AUKF
        // is above the UKF.
        approx::assert_abs_diff_eq!(m[0].ratio, 8f64.sqrt(), epsilon = 1e-12);
        approx::assert_abs_diff_eq!(m[0].worst, 4.0, epsilon = 1e-12);
        assert_eq!(m[0].order, 0);
        // |mean e|: factors 1/2 and 1/16: worst is 16 either way; AUKF below.
        approx::assert_abs_diff_eq!(m[1].worst, 16.0, epsilon = 1e-9);
        assert_eq!(m[1].order, 1);
        // RMSE: equal, not below.
        assert_eq!(m[2].order, 0);
    }

    #[test]
    fn max_asymmetry_is_i_r_over_i_l_per_filter() {
        let mut rows = [
            row("UKF", "i_L", [0.0; 3], 1.0),
            row("UKF", "i_R", [0.0; 3], 1.0),
            row("AUKF", "i_L", [0.0; 3], 1.0),
        ];
        rows[0].paper.0 = 0.2;
        rows[1].paper.0 = 0.05;
        rows[0].mc_over = Summary::of(&[0.1, 0.1]);
        rows[1].mc_over = Summary::of(&[0.3, 0.3]);
        let a = max_asymmetry(&rows);
        assert_eq!(a[0].0, "the paper's");
        approx::assert_abs_diff_eq!(a[0].1[0], 0.25, epsilon = 1e-12);
        approx::assert_abs_diff_eq!(a[2].1[0], 3.0, epsilon = 1e-12);
        // No AUKF i_R row: no ratio, not a made-up one.
        assert!(a[0].1[1].is_nan());
    }
}
