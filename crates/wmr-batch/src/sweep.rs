//! Parameter sweeps: a grid or a list of points over any scenario fields,
//! named by dotted paths (`estimator.q[3]`, `sensors.pose_std`,
//! `controller.k1`), times filters and seeds, in parallel, in shards, one
//! tidy CSV row per run (`wmr sweep`; `docs/batch.md`).

use std::path::Path;

use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use wmr_scenario::{
    Estimator, MAX_RUNS, MetricFn, Metrics, Quantity, Scenario, ScenarioError, simulate,
};

use crate::error::BatchError;
use crate::problem::SweepProblem;
use crate::shard::Shard;

/// A sweep file (TOML).
///
/// ```toml
/// scenario = "paper-line"        # a built-in, or a file relative to the sweep file
/// filters = ["ukf", "aukf"]
/// seeds = 4                      # seeds first_seed .. first_seed + seeds
/// first_seed = 0                 # optional
///
/// [[grid]]                       # every combination (the first varies slowest) ...
/// path = "estimator.q[3]"
/// values = [1e-5, 1e-4, 1e-3]
///
/// [[grid]]
/// path = "sensors.pose_std"
/// values = [[0.01, 0.01, 0.005], [0.02, 0.02, 0.01]]
///
/// # ... or a list of points instead of a grid:
/// # points = [{ "controller.k1" = 5.0, "controller.k2" = 2.0 }, { "controller.k1" = 10.0 }]
/// ```
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SweepSpec {
    /// The base scenario: a built-in name, or a TOML file (a relative path
    /// is taken from the sweep file's directory).
    pub scenario: String,
    /// The estimators, by their command-line names.
    pub filters: Vec<String>,
    /// Seeds per point and filter.
    pub seeds: usize,
    /// The first seed.
    #[serde(default)]
    pub first_seed: u64,
    /// A grid: every combination of the parameters' values.
    #[serde(default)]
    pub grid: Vec<Param>,
    /// A list of points, each a table of paths to values.
    #[serde(default)]
    pub points: Vec<toml::Table>,
}

/// One swept parameter of a grid.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Param {
    /// The dotted path of a scenario field, with `[i]` for array entries.
    pub path: String,
    /// Its values.
    pub values: Vec<toml::Value>,
}

/// One point: each path and the value it gets.
pub type Point = Vec<(String, toml::Value)>;

fn invalid(field: impl Into<String>, problem: SweepProblem) -> BatchError {
    BatchError::Invalid {
        field: field.into(),
        problem,
    }
}

/// One step of a dotted path.
enum Step<'a> {
    Key(&'a str),
    Index(usize),
}

fn parse_path(path: &str) -> Result<Vec<Step<'_>>, SweepProblem> {
    let mut steps = Vec::new();
    for part in path.split('.') {
        let (name, mut rest) = part.split_at(part.find('[').unwrap_or(part.len()));
        if name.is_empty() {
            return Err(SweepProblem::EmptyName);
        }
        steps.push(Step::Key(name));
        while !rest.is_empty() {
            let close = rest.find(']').ok_or(SweepProblem::UnclosedIndex)?;
            let i: usize = rest[1..close]
                .parse()
                .map_err(|_| SweepProblem::NotAnIndex)?;
            steps.push(Step::Index(i));
            rest = &rest[close + 1..];
            if !rest.is_empty() && !rest.starts_with('[') {
                return Err(SweepProblem::AfterIndex);
            }
        }
    }
    Ok(steps)
}

/// Set the field at `path` of a scenario's TOML to `value`.
fn set_path(root: &mut toml::Value, path: &str, value: toml::Value) -> Result<(), SweepProblem> {
    let steps = parse_path(path)?;
    let mut at = root;
    let last = steps.len() - 1;
    for (k, step) in steps.iter().enumerate() {
        at = match (step, at) {
            (Step::Key(name), toml::Value::Table(t)) => {
                if k == last && !t.contains_key(*name) {
                    // A field left at its default (e.g. an unset option).
                    t.insert((*name).to_string(), value);
                    return Ok(());
                }
                t.get_mut(*name).ok_or_else(|| SweepProblem::NoField {
                    name: (*name).to_string(),
                })?
            }
            (Step::Index(i), toml::Value::Array(a)) => {
                let n = a.len();
                a.get_mut(*i)
                    .ok_or(SweepProblem::PastEnd { index: *i, len: n })?
            }
            (Step::Key(name), _) => {
                let name = (*name).to_string();
                return Err(SweepProblem::InsideValue { name });
            }
            (Step::Index(i), _) => return Err(SweepProblem::NotAnArray { index: *i }),
        };
    }
    *at = value;
    Ok(())
}

/// The scenario `base` with the point's values set.
///
/// # Errors
///
/// [`BatchError::Invalid`] naming the path: no such field, an index past
/// the end, a value of the wrong type, or a value the scenario's checks
/// refuse.
///
/// # Example
///
/// ```
/// use wmr_batch::sweep::apply;
/// let sc = wmr_scenario::Scenario::builtin("paper-line")?;
/// let p = vec![
///     ("estimator.q[3]".to_string(), toml::Value::Float(1e-3)),
///     ("controller.k1".to_string(), toml::Value::Float(5.0)),
/// ];
/// let s = apply(&sc, &p)?;
/// assert_eq!((s.estimator.q[3], s.controller.k1), (1e-3, 5.0));
/// let bad = vec![("controller.k9".to_string(), toml::Value::Float(1.0))];
/// assert!(apply(&sc, &bad).unwrap_err().to_string().contains("controller.k9"));
/// # Ok::<(), wmr_batch::BatchError>(())
/// ```
pub fn apply(base: &Scenario, point: &[(String, toml::Value)]) -> Result<Scenario, BatchError> {
    let mut doc = toml::Value::try_from(base).map_err(BatchError::Serialize)?;
    for (path, value) in point {
        set_path(&mut doc, path, value.clone()).map_err(|p| invalid(path.clone(), p))?;
    }
    let paths: Vec<&str> = point.iter().map(|(p, _)| p.as_str()).collect();
    let sc: Scenario = doc.try_into().map_err(|e: toml::de::Error| {
        invalid(paths.join(", "), SweepProblem::NotAScenario(Box::new(e)))
    })?;
    sc.validate()
        .map_err(|e| invalid(paths.join(", "), SweepProblem::Refused(Box::new(e))))?;
    Ok(sc)
}

impl SweepSpec {
    /// Parse a sweep file's text.
    ///
    /// # Errors
    ///
    /// [`ScenarioError::Parse`] naming the key.
    pub fn from_toml(text: &str) -> Result<Self, BatchError> {
        toml::from_str(text).map_err(|e| ScenarioError::Parse(e).into())
    }

    /// The points: the grid's combinations (the first parameter varies
    /// slowest), the list, or the base scenario alone.
    ///
    /// # Errors
    ///
    /// [`BatchError::Invalid`]: both a grid and points, a parameter
    /// without values, more points than [`MAX_RUNS`].
    pub fn points(&self) -> Result<Vec<Point>, BatchError> {
        if !self.grid.is_empty() && !self.points.is_empty() {
            return Err(invalid("grid, points", SweepProblem::GridAndPoints));
        }
        if !self.points.is_empty() {
            if self.points.len() > MAX_RUNS {
                return Err(BatchError::from(ScenarioError::TooLarge {
                    what: Quantity::SweepPoints,
                    requested: self.points.len() as u128,
                    limit: MAX_RUNS as u128,
                }));
            }
            return Ok(self
                .points
                .iter()
                .map(|t| t.iter().map(|(k, v)| (k.clone(), v.clone())).collect())
                .collect());
        }
        let mut total: u128 = 1;
        for (i, p) in self.grid.iter().enumerate() {
            if p.values.is_empty() {
                return Err(invalid(format!("grid[{i}].values"), SweepProblem::NoValues));
            }
            total = total.saturating_mul(p.values.len() as u128);
        }
        if total > MAX_RUNS as u128 {
            return Err(BatchError::from(ScenarioError::TooLarge {
                what: Quantity::SweepPoints,
                requested: total,
                limit: MAX_RUNS as u128,
            }));
        }
        let mut points: Vec<Point> = vec![Vec::new()];
        for p in &self.grid {
            points = points
                .into_iter()
                .flat_map(|pt| {
                    p.values.iter().map(move |v| {
                        let mut q = pt.clone();
                        q.push((p.path.clone(), v.clone()));
                        q
                    })
                })
                .collect();
        }
        Ok(points)
    }

    /// The swept paths, in column order.
    pub fn paths(&self) -> Vec<String> {
        let mut out: Vec<String> = self.grid.iter().map(|p| p.path.clone()).collect();
        for t in &self.points {
            for k in t.keys() {
                if !out.contains(k) {
                    out.push(k.clone());
                }
            }
        }
        out
    }
}

/// The metrics of a sweep's rows: every reading of the slip errors (max,
/// mean |e|, signed mean, RMSE, against the nominal and the noisy slip),
/// then clearance, tracking and wheel-command quality.
pub const SWEPT: &[(&str, MetricFn)] = &[
    ("i_l.nominal.max_abs", |m| m.i_l.vs_nominal.max_abs),
    ("i_l.nominal.mean_abs", |m| m.i_l.vs_nominal.mean_abs),
    ("i_l.nominal.signed_mean", |m| m.i_l.vs_nominal.signed_mean),
    ("i_l.nominal.rmse", |m| m.i_l.vs_nominal.rmse),
    ("i_l.truth.max_abs", |m| m.i_l.vs_truth.max_abs),
    ("i_l.truth.mean_abs", |m| m.i_l.vs_truth.mean_abs),
    ("i_l.truth.signed_mean", |m| m.i_l.vs_truth.signed_mean),
    ("i_l.truth.rmse", |m| m.i_l.vs_truth.rmse),
    ("i_r.nominal.max_abs", |m| m.i_r.vs_nominal.max_abs),
    ("i_r.nominal.mean_abs", |m| m.i_r.vs_nominal.mean_abs),
    ("i_r.nominal.signed_mean", |m| m.i_r.vs_nominal.signed_mean),
    ("i_r.nominal.rmse", |m| m.i_r.vs_nominal.rmse),
    ("i_r.truth.max_abs", |m| m.i_r.vs_truth.max_abs),
    ("i_r.truth.mean_abs", |m| m.i_r.vs_truth.mean_abs),
    ("i_r.truth.signed_mean", |m| m.i_r.vs_truth.signed_mean),
    ("i_r.truth.rmse", |m| m.i_r.vs_truth.rmse),
    ("delta.nominal.max_abs", |m| m.delta.vs_nominal.max_abs),
    ("delta.nominal.mean_abs", |m| m.delta.vs_nominal.mean_abs),
    ("delta.nominal.signed_mean", |m| {
        m.delta.vs_nominal.signed_mean
    }),
    ("delta.nominal.rmse", |m| m.delta.vs_nominal.rmse),
    ("delta.truth.max_abs", |m| m.delta.vs_truth.max_abs),
    ("delta.truth.mean_abs", |m| m.delta.vs_truth.mean_abs),
    ("delta.truth.signed_mean", |m| m.delta.vs_truth.signed_mean),
    ("delta.truth.rmse", |m| m.delta.vs_truth.rmse),
    ("min_distance", |m| m.min_distance),
    ("tracking_error_last_2s", |m| m.tracking_error_last_2s),
    ("saturation_fraction", |m| m.saturation_fraction),
    ("wheel_mean_abs_step", |m| m.control.mean_abs_step),
];

/// One run of a sweep.
#[derive(Clone, Debug, PartialEq)]
pub struct SweepRun {
    /// The point's index.
    pub point: usize,
    /// The estimator.
    pub filter: Estimator,
    /// The seed.
    pub seed: u64,
    /// The run's metrics.
    pub metrics: Metrics,
}

/// A sweep ready to run: its points' scenarios, filters and seeds.
#[derive(Clone, Debug)]
pub struct Sweep {
    /// The spec.
    pub spec: SweepSpec,
    /// The swept paths (the CSV's parameter columns).
    pub paths: Vec<String>,
    /// The points.
    pub points: Vec<Point>,
    /// Each point's scenario.
    pub scenarios: Vec<Scenario>,
    /// The filters.
    pub filters: Vec<Estimator>,
}

impl Sweep {
    /// Build every point's scenario (so a bad path or value is found before
    /// anything runs). `dir` is where a relative `scenario` path is read
    /// from.
    ///
    /// # Errors
    ///
    /// As [`SweepSpec::points`] and [`apply`]; an unknown filter; no
    /// filters or no seeds; more runs than [`MAX_RUNS`].
    pub fn new(spec: SweepSpec, dir: &Path) -> Result<Self, BatchError> {
        let base = if wmr_scenario::BUILTINS
            .iter()
            .any(|(n, _)| *n == spec.scenario)
        {
            Scenario::builtin(&spec.scenario)?
        } else {
            Scenario::load(&dir.join(&spec.scenario).display().to_string())?
        };
        if spec.filters.is_empty() {
            return Err(invalid("filters", SweepProblem::NoFilters));
        }
        let filters = spec
            .filters
            .iter()
            .map(|f| {
                Estimator::parse(f).map_err(|_| {
                    let name = f.clone();
                    invalid("filters", SweepProblem::UnknownFilter { name })
                })
            })
            .collect::<Result<Vec<_>, _>>()?;
        if spec.seeds == 0 {
            return Err(invalid("seeds", SweepProblem::NoSeeds));
        }
        let points = spec.points()?;
        let runs = (points.len() as u128) * (filters.len() as u128) * (spec.seeds as u128);
        if runs > MAX_RUNS as u128 {
            return Err(BatchError::from(ScenarioError::TooLarge {
                what: Quantity::SweepRuns,
                requested: runs,
                limit: MAX_RUNS as u128,
            }));
        }
        wmr_scenario::check_runs(spec.seeds, spec.first_seed)?;
        let scenarios = points
            .iter()
            .map(|p| apply(&base, p))
            .collect::<Result<Vec<_>, _>>()?;
        Ok(Self {
            paths: spec.paths(),
            spec,
            points,
            scenarios,
            filters,
        })
    }

    /// Every run's `(point, filter, seed)`, points slowest, seeds fastest.
    pub fn jobs(&self) -> Vec<(usize, Estimator, u64)> {
        let mut out = Vec::with_capacity(self.points.len() * self.filters.len() * self.spec.seeds);
        for p in 0..self.points.len() {
            for &f in &self.filters {
                for k in 0..self.spec.seeds as u64 {
                    out.push((p, f, self.spec.first_seed + k));
                }
            }
        }
        out
    }

    /// Run shard `shard` of the jobs in parallel (rayon), calling `progress`
    /// after each run; results in job order, bit-identical however many
    /// threads.
    ///
    /// # Errors
    ///
    /// The first failing run's error.
    pub fn run(
        &self,
        shard: Shard,
        progress: &(dyn Fn() + Sync),
    ) -> Result<Vec<SweepRun>, BatchError> {
        let jobs = self.jobs();
        jobs[shard.slice(jobs.len())]
            .par_iter()
            .map(|&(point, filter, seed)| {
                let sc = &self.scenarios[point];
                let log = simulate(sc, filter, seed)?;
                progress();
                Ok(SweepRun {
                    point,
                    filter,
                    seed,
                    metrics: Metrics::of(sc, &log),
                })
            })
            .collect()
    }

    /// The CSV header: `point`, the paths, `filter`, `seed`, `collided`,
    /// then [`SWEPT`].
    pub fn header(&self) -> Vec<String> {
        let mut h = vec!["point".to_string()];
        h.extend(self.paths.iter().cloned());
        h.extend(["filter", "seed", "collided"].map(String::from));
        h.extend(SWEPT.iter().map(|(n, _)| (*n).to_string()));
        h
    }

    /// One run's CSV record (a parameter a point leaves out is empty).
    pub fn record(&self, r: &SweepRun) -> Vec<String> {
        let point = &self.points[r.point];
        let mut rec = vec![r.point.to_string()];
        for p in &self.paths {
            rec.push(
                point
                    .iter()
                    .find(|(k, _)| k == p)
                    .map_or_else(String::new, |(_, v)| v.to_string()),
            );
        }
        rec.push(r.filter.name().to_string());
        rec.push(r.seed.to_string());
        rec.push(r.metrics.collided.to_string());
        rec.extend(SWEPT.iter().map(|(_, f)| f(&r.metrics).to_string()));
        rec
    }

    /// Write runs as CSV to `path`, with a manifest beside it (the sweep's
    /// hash and the shard), atomically.
    ///
    /// # Errors
    ///
    /// [`ScenarioError::Io`].
    pub fn write(&self, path: &Path, shard: Shard, runs: &[SweepRun]) -> Result<(), BatchError> {
        wmr_scenario::output::stream_csv_atomic(path, |c| {
            c.write_record(self.header())?;
            for r in runs {
                c.write_record(self.record(r))?;
            }
            Ok(())
        })?;
        let spec = toml::to_string(&self.spec).map_err(BatchError::Serialize)?;
        let manifest = serde_json::json!({
            "generator": wmr_scenario::output::GENERATOR,
            "sweep_hash": crate::shard::sha256_hex(spec.as_bytes()),
            "scenario_hashes": self
                .scenarios
                .iter()
                .map(crate::shard::scenario_hash)
                .collect::<Result<Vec<_>, _>>()?,
            "jobs": self.jobs().len(),
            "shard": shard,
            "columns": self.header(),
        });
        let manifest_file = crate::shard::manifest_path(path);
        Ok(wmr_scenario::output::write_json_atomic(
            &manifest_file,
            &manifest,
        )?)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn bad_paths_name_the_rule_they_break() {
        let sc = Scenario::builtin("paper-line").unwrap();
        let one = |path: &str| vec![(path.to_string(), toml::Value::Float(1.0))];
        let problem = |path: &str| match apply(&sc, &one(path)) {
            Err(BatchError::Invalid { field, problem }) => {
                assert_eq!(field, path);
                problem
            }
            other => panic!("{path}: {other:?}"),
        };
        assert_eq!(
            problem("estimator.q[9]"),
            SweepProblem::PastEnd { index: 9, len: 6 }
        );
        assert_eq!(problem("estimator..q"), SweepProblem::EmptyName);
        assert_eq!(problem("estimator.q[1"), SweepProblem::UnclosedIndex);
        assert_eq!(problem("estimator.q[x]"), SweepProblem::NotAnIndex);
        assert_eq!(
            problem("ts.x"),
            SweepProblem::InsideValue { name: "x".into() }
        );
        let negative = vec![("estimator.r_scale".to_string(), toml::Value::Float(-1.0))];
        assert!(matches!(
            apply(&sc, &negative),
            Err(BatchError::Invalid {
                problem: SweepProblem::Refused(_),
                ..
            })
        ));
        assert!(matches!(
            problem("controller.k9"),
            SweepProblem::NotAScenario(_)
        ));
    }
}
