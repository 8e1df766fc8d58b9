//! Monte Carlo over seeds, in parallel (rayon), bit-identical for the same
//! seeds and scenario.

use rayon::prelude::*;
use serde::Serialize;

use crate::config::Scenario;
use crate::error::{Problem, Quantity, ScenarioError};
use crate::kind::Estimator;
use crate::metrics::{Metrics, Summary};
use crate::sim::simulate;

/// The per-seed metrics of a Monte-Carlo study and their summaries.
#[derive(Clone, Debug, Serialize)]
pub struct MonteCarlo {
    /// Estimator.
    pub filter: String,
    /// Seeds `first..first + runs`.
    pub seeds: Vec<u64>,
    /// One entry per seed, in seed order.
    pub runs: Vec<Metrics>,
}

/// A named scalar of [`Metrics`], for summaries.
pub type MetricFn = fn(&Metrics) -> f64;

/// The scalars summarised by [`MonteCarlo::summaries`].
pub const SUMMARISED: &[(&str, MetricFn)] = &[
    ("i_l.max_abs", |m| m.i_l.vs_nominal.max_abs),
    ("i_l.mean_abs", |m| m.i_l.vs_nominal.mean_abs),
    ("i_r.max_abs", |m| m.i_r.vs_nominal.max_abs),
    ("i_r.mean_abs", |m| m.i_r.vs_nominal.mean_abs),
    ("delta.max_abs", |m| m.delta.vs_nominal.max_abs),
    ("delta.mean_abs", |m| m.delta.vs_nominal.mean_abs),
    ("min_distance", |m| m.min_distance),
    ("time_in_detection", |m| m.time_in_detection),
    ("tracking_rmse_outside", |m| m.tracking_rmse_outside),
    ("final_position_error", |m| m.final_position_error),
    ("tracking_error_last_2s", |m| m.tracking_error_last_2s),
    ("control_effort", |m| m.control_effort),
    ("saturation_fraction", |m| m.saturation_fraction),
    ("wheel_mean_abs_step", |m| m.control.mean_abs_step),
    ("wheel_max_abs_step", |m| m.control.max_abs_step),
    ("wheel_total_variation", |m| {
        m.control.command_left.total_variation + m.control.command_right.total_variation
    }),
];

/// The most runs of one Monte Carlo (their metrics take about 500 bytes
/// each: 100 MB).
pub const MAX_RUNS: usize = 200_000;

/// Check a Monte-Carlo size before anything is allocated: `1 ≤ runs ≤`
/// [`MAX_RUNS`] and `first + runs` within `u64`.
///
/// # Errors
///
/// [`ScenarioError::TooLarge`], [`ScenarioError::Invalid`].
///
/// # Example
///
/// ```
/// assert!(wmr_scenario::check_runs(100, 0).is_ok());
/// assert!(wmr_scenario::check_runs(100_000_000_000, 0).is_err());
/// assert!(wmr_scenario::check_runs(2, u64::MAX).is_err());
/// ```
pub fn check_runs(runs: usize, first: u64) -> Result<(), ScenarioError> {
    if runs == 0 {
        return Err(ScenarioError::invalid("--runs", Problem::Zero));
    }
    if runs > MAX_RUNS {
        return Err(ScenarioError::TooLarge {
            what: Quantity::Runs,
            requested: runs as u128,
            limit: MAX_RUNS as u128,
        });
    }
    if first.checked_add(runs as u64).is_none() {
        return Err(ScenarioError::invalid(
            "--first-seed",
            Problem::SeedOverflow { first, runs },
        ));
    }
    Ok(())
}

/// Run `runs` seeds starting at `first` with `threads` worker threads
/// (`0`: rayon's default), calling `progress` after each run.
///
/// # Errors
///
/// The first failing run's error, with its step and time; the errors of
/// [`check_runs`].
///
/// # Example
///
/// ```
/// use wmr_scenario::{monte_carlo, Estimator, Scenario};
/// let sc = Scenario::builtin("paper-line")?;
/// let a = monte_carlo(&sc, Estimator::Ukf, 0, 3, 0, &|| {})?;
/// let b = monte_carlo(&sc, Estimator::Ukf, 0, 3, 1, &|| {})?;
/// assert_eq!(a.runs, b.runs); // bit-identical on 1 thread and on many
/// # Ok::<(), wmr_scenario::ScenarioError>(())
/// ```
pub fn monte_carlo(
    sc: &Scenario,
    kind: Estimator,
    first: u64,
    runs: usize,
    threads: usize,
    progress: &(dyn Fn() + Sync),
) -> Result<MonteCarlo, ScenarioError> {
    check_runs(runs, first)?;
    let seeds: Vec<u64> = (first..first + runs as u64).collect();
    let work = || -> Result<Vec<Metrics>, ScenarioError> {
        seeds
            .par_iter()
            .map(|&seed| {
                let log = simulate(sc, kind, seed)?;
                progress();
                Ok(Metrics::of(sc, &log))
            })
            .collect()
    };
    let runs = if threads == 0 {
        work()?
    } else {
        rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .map_err(|_| ScenarioError::ThreadPool { threads })?
            .install(work)?
    };
    Ok(MonteCarlo {
        filter: kind.name().to_string(),
        seeds,
        runs,
    })
}

impl MonteCarlo {
    /// Summaries of the [`SUMMARISED`] scalars.
    pub fn summaries(&self) -> Vec<(&'static str, Summary)> {
        SUMMARISED
            .iter()
            .map(|(name, f)| {
                (
                    *name,
                    Summary::of(&self.runs.iter().map(f).collect::<Vec<_>>()),
                )
            })
            .collect()
    }

    /// Number of runs with a collision.
    pub fn collisions(&self) -> usize {
        self.runs.iter().filter(|m| m.collided).count()
    }
}

/// The text `wmr mc` prints (and `wmr merge` prints for merged shards):
/// a title line with the seeds and collisions, then one row per
/// [`SUMMARISED`] scalar (mean, std, 95 % CI half-width, min, max).
///
/// # Example
///
/// ```
/// use wmr_scenario::{monte_carlo, summary_text, Estimator, Scenario};
/// let sc = Scenario::builtin("paper-line")?;
/// let mc = monte_carlo(&sc, Estimator::Ukf, 0, 2, 0, &|| {})?;
/// let t = summary_text(&sc.name, "ukf", 0, 2, mc.collisions(), &mc.summaries());
/// assert!(t.starts_with("paper-line with ukf: 2 runs (seeds 0..2), 0 collisions\n"));
/// # Ok::<(), wmr_scenario::ScenarioError>(())
/// ```
pub fn summary_text(
    scenario: &str,
    filter: &str,
    first: u64,
    runs: usize,
    collisions: usize,
    summaries: &[(&str, Summary)],
) -> String {
    use std::fmt::Write as _;
    let mut s = format!(
        "{scenario} with {filter}: {runs} runs (seeds {first}..{}), {collisions} collisions\n",
        first + runs as u64
    );
    let _ = writeln!(
        s,
        "{:<24} {:>12} {:>12} {:>12} {:>12} {:>12}",
        "metric", "mean", "std", "95% CI ±", "min", "max"
    );
    for (name, m) in summaries {
        let _ = writeln!(
            s,
            "{name:<24} {:>12.5} {:>12.5} {:>12.5} {:>12.5} {:>12.5}",
            m.mean, m.std, m.ci95, m.min, m.max
        );
    }
    s
}
