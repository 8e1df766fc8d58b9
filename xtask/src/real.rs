//! `cargo xtask real [--data DIR] [--check]`: does estimating slip pay on a
//! real robot? The UTIAS "Lost in the Woods" log
//! (`DIR/utias-lost-in-the-woods/`, by default `../shared/realdata/`
//! beside the project) through `wmr_logs::evaluate` for every slip model,
//! and a simulated `paper-line` log the same way, into
//! `docs/results/real/`.
//!
//! The computation gives typed rows and typed verdicts ([`verdicts`]);
//! [`markdown`] and the CSV writers only format them.

use std::path::{Path, PathBuf};

use wmr_logs::estimate::{Estimation, estimate};
use wmr_logs::evaluate::{EvaluateOptions, Evaluation, HoldOut, PoseTruth, Score, evaluate};
use wmr_logs::robotlog::{Channel, Input, RobotLog, Sample};
use wmr_logs::simulate_with_log;
use wmr_scenario::{Estimator, Scenario, SlipModel};

use crate::paths::project_root;
use data::kinematics_label;

mod data;
mod report;
mod skid;

pub use data::{Computed, Model, ModelResult, RealLog, SIM_SEED, STILL_SECONDS, baseline};
pub use report::{markdown, verdicts};

/// The folder of the log inside the data folder.
pub const LOG_DIR: &str = "utias-lost-in-the-woods";

/// The filter's scenario for the log (committed beside this module).
pub const SCENARIO: &str = include_str!("../real/utias-lost-in-the-woods.toml");

/// `cargo xtask real` flags.
#[derive(clap::Args, Debug, Clone, Default, PartialEq, Eq)]
pub struct Args {
    /// The data folder holding `utias-lost-in-the-woods/` (default:
    /// `../shared/realdata` from the project root).
    #[arg(long)]
    pub data: Option<PathBuf>,
    /// Recompute the tables in memory and fail if the committed ones
    /// differ (no figures are drawn).
    #[arg(long)]
    pub check: bool,
}

/// The default data folder.
pub fn default_data() -> PathBuf {
    project_root().join("../shared/realdata")
}

/// Where the results go.
pub fn out_dir() -> PathBuf {
    project_root().join("docs/results/real")
}

/// Read `lost_in_the_woods.csv` (`t, v, om, x_true, y_true, th_true,
/// true_valid`).
pub fn read_log(data: &Path) -> Result<RealLog, String> {
    let path = data.join(LOG_DIR).join("lost_in_the_woods.csv");
    let text = std::fs::read_to_string(&path).map_err(|e| format!("{}: {e}", path.display()))?;
    let mut log = RobotLog {
        input: Input::Body,
        channels: vec![Channel::Pose],
        samples: Vec::new(),
    };
    let mut truth = PoseTruth::default();
    for (i, line) in text.lines().enumerate().skip(1) {
        let at = || format!("{}:{}", path.display(), i + 1);
        let v: Vec<f64> = line
            .split(',')
            .map(str::parse)
            .collect::<Result<_, _>>()
            .map_err(|e| format!("{}: {e}", at()))?;
        let [t, speed, om, x, y, th, valid] = v[..] else {
            return Err(format!("{}: expected 7 fields", at()));
        };
        let mut s = Sample {
            t,
            wheels: Some([speed, om]),
            readings: [None; 4],
        };
        if valid == 1.0 {
            s.set_reading(Channel::Pose, [x, y, th]);
            truth.t.push(t);
            truth.pose.push([x, y, th]);
        }
        log.samples.push(s);
    }
    if truth.t.is_empty() {
        return Err(format!("{}: no Vicon sample", path.display()));
    }
    Ok(RealLog { log, truth })
}

/// The log's scenario, starting at the first Vicon pose.
pub fn base_scenario(real: &RealLog) -> Result<Scenario, String> {
    let mut sc = Scenario::from_toml(SCENARIO).map_err(|e| e.to_string())?;
    let p = real.truth.pose[0];
    sc.initial = wmr_slip::Pose {
        x: p[0],
        y: p[1],
        theta: p[2],
    };
    Ok(sc)
}

/// A simulated `paper-line` log (UKF closed loop, seed [`SIM_SEED`]) and
/// its truth.
pub fn simulated() -> Result<(Scenario, RealLog), String> {
    let sc = Scenario::builtin("paper-line").map_err(|e| e.to_string())?;
    let (run, log) = simulate_with_log(&sc, Estimator::Ukf, SIM_SEED).map_err(|e| e.to_string())?;
    let truth = PoseTruth {
        t: run.rows.iter().map(|r| r.t).collect(),
        pose: run.rows.iter().map(|r| [r.x, r.y, r.theta]).collect(),
    };
    Ok((sc, RealLog { log, truth }))
}

/// The largest move of a slip estimate over the log's standstills (rows
/// whose input the scenario's deadband zeroes) of at least
/// [`STILL_SECONDS`], and their count.
pub fn still_move(sc: &Scenario, log: &RobotLog, est: &Estimation) -> (f64, usize) {
    let log = log.in_wheel_speeds(&sc.robot);
    let still = |s: &Sample| {
        s.wheels.is_some_and(|w| {
            wmr_slip::standstill(&sc.robot, w, sc.estimator.slip.standstill) == [0.0, 0.0]
        })
    };
    let (mut worst, mut count, mut start) = (0.0_f64, 0, None);
    for (j, s) in log.samples.iter().enumerate() {
        let end = j + 1 == log.samples.len();
        match (still(s), start) {
            (true, None) => start = Some(j),
            (true, Some(_)) if !end => {}
            (_, Some(a)) => {
                let b = if still(s) { j } else { j - 1 };
                if log.samples[b].t - log.samples[a].t >= STILL_SECONDS {
                    count += 1;
                    for i in 3..6 {
                        let v = est.rows[a..=b].iter().map(|r| r.filtered[i]);
                        let (lo, hi) =
                            v.fold((f64::MAX, f64::MIN), |(l, h), x| (l.min(x), h.max(x)));
                        worst = worst.max(hi - lo);
                    }
                }
                start = None;
            }
            (false, None) => {}
        }
    }
    (worst, count)
}

/// Evaluate one model on the UTIAS log.
fn real_model(real: &RealLog, base: &Scenario, model: Model) -> Result<ModelResult, String> {
    let sc = model.scenario(base, 0.5);
    let opts = EvaluateOptions::default();
    let evaluation = evaluate(&sc, &real.log, &real.truth, &opts, &mut |_| {})
        .map_err(|e| format!("{}: {e}", model.label()))?;
    let tuned = match &evaluation.tuned {
        Some((aware, _)) => aware.apply(&sc),
        None => sc.clone(),
    };
    let est = estimate(&tuned, Estimator::Ukf, &real.log, &mut |_| {})
        .map_err(|e| format!("{}: {e}", model.label()))?;
    Ok(ModelResult {
        model,
        still_move: still_move(&tuned, &real.log, &est),
        evaluation,
    })
}

/// The default model's tuned UKF over the whole log.
fn default_slip(real: &RealLog, base: &Scenario, r: &[ModelResult]) -> Result<Estimation, String> {
    let sc = Model::GaussMarkov.scenario(base, 0.5);
    let gm = r.iter().find(|m| m.model == Model::GaussMarkov);
    let sc = match gm.and_then(|m| m.evaluation.tuned.as_ref()) {
        Some((aware, _)) => aware.apply(&sc),
        None => sc,
    };
    estimate(&sc, Estimator::Ukf, &real.log, &mut |_| {}).map_err(|e| e.to_string())
}

/// Evaluate every model on both logs.
pub fn compute(real: &RealLog) -> Result<Computed, String> {
    let base = base_scenario(real)?;
    let results: Vec<Result<ModelResult, String>> = {
        use rayon::prelude::*;
        Model::ALL
            .par_iter()
            .map(|&m| real_model(real, &base, m))
            .collect()
    };
    let real_results = results.into_iter().collect::<Result<Vec<_>, _>>()?;
    let (sim_sc, sim_log) = simulated()?;
    let opts = EvaluateOptions {
        holdouts: vec![1.0, 3.0],
        windows: HoldOut {
            every: 5.0,
            offset: 2.0,
        },
        tune: None,
        ..EvaluateOptions::default()
    };
    let mut sim = Vec::new();
    for m in Model::ALL {
        let sc = m.scenario(&sim_sc, sim_sc.reference.v);
        let e = evaluate(&sc, &sim_log.log, &sim_log.truth, &opts, &mut |_| {})
            .map_err(|e| format!("simulated, {}: {e}", m.label()))?;
        sim.push((m, e));
    }
    let slip = default_slip(real, &base, &real_results)?;
    let plain = EvaluateOptions {
        tune: None,
        ..EvaluateOptions::default()
    };
    let baseline = evaluate(
        &baseline(&base),
        &real.log,
        &real.truth,
        &plain,
        &mut |_| {},
    )
    .map_err(|e| format!("baseline: {e}"))?;
    Ok(Computed {
        real: real_results,
        sim,
        slip,
        baseline,
        skid: skid_steer(&base)?,
    })
}

/// The simulated skid-steer log through `evaluate` with each parameter
/// model.
fn skid_steer(base: &Scenario) -> Result<Vec<(SlipModel, Evaluation)>, String> {
    use rayon::prelude::*;
    let log = skid::log(SIM_SEED);
    let gm = Model::GaussMarkov.scenario(base, 0.6);
    let results: Vec<Result<(SlipModel, Evaluation), String>> =
        [SlipModel::SlipRatios, SlipModel::Icr]
            .par_iter()
            .map(|&m| {
                let sc = skid::scenario(&gm, m);
                let opts = EvaluateOptions::default();
                evaluate(&sc, &log.log, &log.truth, &opts, &mut |_| {})
                    .map(|e| (m, e))
                    .map_err(|e| format!("skid-steer, {}: {e}", kinematics_label(m)))
            })
            .collect();
    results.into_iter().collect()
}

/// One CSV row of `holdout.csv`.
#[derive(serde::Serialize)]
struct CsvRow<'a> {
    log: &'a str,
    model: &'a str,
    filter: &'a str,
    noise: &'a str,
    holdout: f64,
    windows: usize,
    steps: usize,
    mean: String,
    end: String,
    max: String,
    consistent: String,
    fused: String,
}

impl<'a> CsvRow<'a> {
    fn new(log: &'a str, model: &'a str, s: &'a Score) -> Self {
        let f = |x: f64| format!("{x:.6}");
        Self {
            log,
            model,
            filter: s.filter.name(),
            noise: s.noise.name(),
            holdout: s.holdout,
            windows: s.windows,
            steps: s.steps,
            mean: f(s.mean),
            end: f(s.end),
            max: f(s.max),
            consistent: f(s.consistent),
            fused: f(s.fused),
        }
    }
}

impl Computed {
    /// `holdout.csv`: every score of both logs.
    pub fn holdout_csv(&self) -> Result<String, String> {
        let mut w = csv::Writer::from_writer(Vec::new());
        let real = self.real.iter().map(|m| ("utias", m.model, &m.evaluation));
        let sim = self.sim.iter().map(|(m, e)| ("paper-line-sim", *m, e));
        for (log, model, e) in real.chain(sim) {
            for score in &e.scores {
                w.serialize(CsvRow::new(log, model.slug(), score))
                    .map_err(|e| e.to_string())?;
            }
        }
        for (m, e) in &self.skid {
            let model = match m {
                SlipModel::Icr => "icr_gauss_markov",
                _ => "gauss_markov",
            };
            for score in &e.scores {
                w.serialize(CsvRow::new("skid-steer-sim", model, score))
                    .map_err(|e| e.to_string())?;
            }
        }
        String::from_utf8(w.into_inner().map_err(|e| e.to_string())?).map_err(|e| e.to_string())
    }

    /// `slip.csv`: the default model's filtered and smoothed slip with
    /// their standard deviations, every 10th row.
    pub fn slip_csv(&self) -> String {
        let mut s = String::from(
            "t,filtered_i_r,filtered_i_l,filtered_delta,filtered_sd_i_r,filtered_sd_i_l,filtered_sd_delta,smoothed_i_r,smoothed_i_l,smoothed_delta,smoothed_sd_i_r,smoothed_sd_i_l,smoothed_sd_delta\n",
        );
        for r in self.slip.rows.iter().step_by(10) {
            let v: Vec<String> = [r.filtered, r.filtered_sd, r.smoothed, r.smoothed_sd]
                .iter()
                .flat_map(|b| b[3..].iter().map(|x| format!("{x:.6}")))
                .collect();
            s.push_str(&format!("{:.1},{}\n", r.t, v.join(",")));
        }
        s
    }

    /// The files and their text.
    pub fn files(&self, out: &Path) -> Result<Vec<(PathBuf, String)>, String> {
        let v = verdicts(self);
        Ok(vec![
            (out.join("README.md"), markdown(self, &v)),
            (out.join("holdout.csv"), self.holdout_csv()?),
            (out.join("slip.csv"), self.slip_csv()),
        ])
    }
}

/// Run the task.
pub fn run(args: &Args) -> Result<(), String> {
    let data = args.data.clone().unwrap_or_else(default_data);
    let real = read_log(&data)?;
    let c = compute(&real)?;
    let out = out_dir();
    let files = c.files(&out)?;
    if args.check {
        let stale = crate::paths::stale(&files);
        if !stale.is_empty() {
            return Err(format!(
                "stale results (run `cargo xtask real` and commit): {}",
                stale.join(", ")
            ));
        }
        println!("docs/results/real is up to date");
        return Ok(());
    }
    for (path, text) in &files {
        wmr_scenario::output::write_atomic(path, text.as_bytes()).map_err(|e| e.to_string())?;
    }
    wmr_viz::figures::draw_slip_estimates(
        &out,
        "UTIAS Lost in the Woods: slip (UKF, Gauss-Markov slip, tuned noise)",
        &c.slip,
        None,
    )
    .map_err(|e| e.to_string())?;
    let v = verdicts(&c);
    println!(
        "wrote {}: {} of {} targets hold",
        out.display(),
        crate::verdict::held(&v),
        v.len()
    );
    Ok(())
}
