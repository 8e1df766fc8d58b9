//! `wmr`: run the closed-loop scenarios of Cui et al. from the command line.
//!
//! ```text
//! wmr run <builtin|file.toml> [--filter F] [--seed N] [--out DIR] [--export-log DIR] [--mcap FILE] [--no-plots] [--force] [OVERRIDES]
//! wmr mc <builtin|file.toml> --runs N [--filter F] [--first-seed S] [--threads T] [--json FILE]
//!        [--shard I/N --out FILE.csv] [--force] [OVERRIDES]
//!   OVERRIDES: [--law L] [--form additive|square_root|augmented|dynamic]
//!              [--sigma paper|julier|simplex|cubature] [--cholesky fail|jitter|nearest_spd]
//!              [--factor sequential|pipelined]
//! wmr merge SHARD.csv... [--out FILE] [--force]
//! wmr sweep SWEEP.toml --out FILE.csv [--shard I/N] [--threads T] [--force]
//! wmr estimate LOG.csv|BAG --scenario S --out DIR [--filter F] [--truth truth.csv] [--bag-out DIR] [--no-plots] [--force] [OVERRIDES]
//! wmr tune LOG.csv --scenario S [--out FILE.toml] [--max-iterations N] [--force] [OVERRIDES]
//! wmr evaluate LOG.csv --scenario S --truth TRUTH.csv --out DIR [--holdout 1,3,10] [--every P]
//!        [--offset O] [--no-tune] [--no-plots] [--force] [OVERRIDES]
//! wmr log from-bag BAG (--wheels TOPIC:L,R | --body TOPIC) [--pose T] [--odom T] [--heading T]
//!        [--velocity T] [--receive-time] --out log.csv [--force]
//!   (estimate, tune and evaluate take a bag with the same topic flags)
//! wmr scenarios
//! ```
//!
//! The robot-log format is in `docs/robot-logs.md`; shards, merges and
//! sweeps in `docs/batch.md`. The command composes the workspace's crates:
//! `wmr-scenario` (scenarios, the closed loop, Monte Carlo), `wmr-logs`
//! (robot logs, estimate, tune), `wmr-batch` (shards, merge, sweeps) and
//! `wmr-viz` (figures, MCAP).

mod bag;

use std::path::PathBuf;
use std::process::ExitCode;

use clap::{Args, Parser, Subcommand};
use indicatif::{ProgressBar, ProgressStyle};
use wmr_batch::shard::{Shard, check_csv_target, manifest_path, run_shard};
use wmr_batch::sweep::{Sweep, SweepSpec};
use wmr_logs::estimate::TuneOptions;
use wmr_logs::evaluate::{EvaluateOptions, PoseTruth};
use wmr_logs::robotlog::{Channel, RobotLog, TruthRow};
use wmr_logs::simulate_with_log;
use wmr_logs::write::{write_estimate_csv, write_robot_log, write_truth_csv};
use wmr_scenario::output::{
    GENERATOR, Overwrite, TEXT_MARK, build_dir_atomically, check_dir_target, check_file_target,
    write_atomic, write_json_atomic, write_log_csv,
};
use wmr_scenario::{
    BUILTINS, Estimator, FilterForm, Metrics, Scenario, ScenarioError, monte_carlo, simulate,
    summary_text,
};

#[derive(Parser, Debug)]
#[command(
    name = "wmr",
    version,
    about = "Closed-loop AUKF + unified controller scenarios (Cui et al.)"
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand, Debug)]
enum Command {
    /// Run one scenario: writes log.csv, metrics.json, scenario.toml and
    /// plots/ into the output directory (atomically).
    Run(RunArgs),
    /// Estimate pose and slip from a robot log: the scenario's filter, then
    /// the unscented RTS smoother. Writes DIR/estimate.csv, DIR/summary.json
    /// and the slip estimates with ±3σ bands in DIR/plots/.
    Estimate(EstimateArgs),
    /// Fit diagonal Q and R to a robot log by maximum likelihood: prints
    /// them, and the TOML to put in the scenario file.
    Tune(TuneArgs),
    /// Does estimating slip pay on this robot? Holds the log's pose
    /// readings out in windows, runs every filter of the scenario and the
    /// slip-blind one (with the scenario's and the tuned noise), and scores
    /// their filtered poses against the truth inside the windows. Writes
    /// DIR/evaluation.csv, DIR/evaluation.md and DIR/plots/.
    Evaluate(EvaluateArgs),
    /// Monte Carlo over seeds: prints a summary table.
    Mc(McArgs),
    /// Merge the shards of one Monte Carlo (`wmr mc --shard i/n --out`):
    /// checks that their manifests agree and prints the summary `wmr mc`
    /// prints for the whole run, bit for bit.
    Merge(MergeArgs),
    /// Run a parameter sweep (a grid or a list over scenario fields by
    /// dotted path, times filters and seeds; docs/batch.md): one CSV row per
    /// run, with the parameters as columns.
    Sweep(SweepArgs),
    /// Robot logs from other formats: `wmr log from-bag BAG … --out log.csv`
    /// writes a ROS 2 bag's mapped topics as the CSV log (docs/ros2.md).
    #[command(subcommand)]
    Log(LogCommand),
    /// List the built-in scenarios.
    Scenarios,
}

/// `wmr log`.
#[derive(Subcommand, Debug)]
enum LogCommand {
    /// A ROS 2 bag (rosbag2 folder, .mcap or .db3) as the documented CSV
    /// log, through the topic flags of `wmr estimate`.
    FromBag(bag::FromBagArgs),
}

/// `wmr run`.
#[derive(Args, Debug)]
struct RunArgs {
    /// A built-in name (see `wmr scenarios`) or a TOML file.
    scenario: String,
    /// Estimator: ukf, aukf, innovation, residual, forgetting, sage-husa, oracle, slip-blind.
    #[arg(long, default_value = "aukf")]
    filter: String,
    /// Seed of the noise.
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// Output directory (default: out/SCENARIO-FILTER-SEED).
    #[arg(long)]
    out: Option<PathBuf>,
    /// Also write what the robot's sensors gave as a robot log:
    /// DIR/log.csv (the format `wmr estimate` reads), DIR/truth.csv and
    /// DIR/scenario.toml.
    #[arg(long, value_name = "DIR")]
    export_log: Option<PathBuf>,
    /// Also write the run as an MCAP file for Foxglove: true, estimated
    /// and reference poses, the obstacle regions and the slip estimates
    /// with ±3σ bounds, JSON-encoded on Foxglove's schemas.
    #[arg(long, value_name = "FILE")]
    mcap: Option<PathBuf>,
    /// Skip the SVG/PNG plots.
    #[arg(long)]
    no_plots: bool,
    /// Replace an existing directory that wmr did not write (a file is
    /// never replaced).
    #[arg(long)]
    force: bool,
    #[command(flatten)]
    overrides: Overrides,
}

/// `wmr estimate`.
#[derive(Args, Debug)]
struct EstimateArgs {
    /// The robot log: the CSV of docs/robot-logs.md, or a ROS 2 bag (a
    /// rosbag2 folder, .mcap or .db3) with its topics mapped (docs/ros2.md).
    log: PathBuf,
    /// The scenario that gives the robot, the filter and its noise (a
    /// built-in name or a TOML file).
    #[arg(long)]
    scenario: String,
    /// Estimator: ukf, aukf, innovation, residual, forgetting, sage-husa.
    #[arg(long, default_value = "ukf")]
    filter: String,
    /// Output directory.
    #[arg(long)]
    out: PathBuf,
    /// A simulated log's truth.csv, drawn beside the estimates.
    #[arg(long)]
    truth: Option<PathBuf>,
    /// Also write the estimate as a ROS 2 bag (rosbag2 MCAP, for `ros2 bag
    /// play`): nav_msgs/Odometry and wmr_msgs/SlipEstimate, filtered and
    /// smoothed (docs/ros2.md).
    #[arg(long, value_name = "DIR")]
    bag_out: Option<PathBuf>,
    /// With --bag-out, also copy the mapped input topics into that bag, as
    /// recorded.
    #[arg(long, requires = "bag_out")]
    bag_out_inputs: bool,
    /// Skip the SVG/PNG plots.
    #[arg(long)]
    no_plots: bool,
    /// Replace an existing directory that wmr did not write.
    #[arg(long)]
    force: bool,
    #[command(flatten)]
    bag: bag::BagArgs,
    #[command(flatten)]
    overrides: Overrides,
}

/// `wmr tune`.
#[derive(Args, Debug)]
struct TuneArgs {
    /// The robot log: the CSV of docs/robot-logs.md, or a ROS 2 bag (a
    /// rosbag2 folder, .mcap or .db3) with its topics mapped (docs/ros2.md).
    log: PathBuf,
    /// The scenario whose filter and noise to start from.
    #[arg(long)]
    scenario: String,
    /// Also write the TOML fragment to this file.
    #[arg(long)]
    out: Option<PathBuf>,
    /// The most Nelder–Mead iterations (default: the library's).
    #[arg(long)]
    max_iterations: Option<u64>,
    /// Replace an existing --out file that wmr did not write.
    #[arg(long)]
    force: bool,
    #[command(flatten)]
    bag: bag::BagArgs,
    #[command(flatten)]
    overrides: Overrides,
}

/// `wmr evaluate`.
#[derive(Args, Debug)]
struct EvaluateArgs {
    /// The robot log: the CSV of docs/robot-logs.md, or a ROS 2 bag (a
    /// rosbag2 folder, .mcap or .db3) with its topics mapped (docs/ros2.md).
    log: PathBuf,
    /// The scenario that gives the robot, the filters and their noise.
    #[arg(long)]
    scenario: String,
    /// The truth: the truth.csv of `wmr run --export-log`, or any CSV with
    /// the columns t, x, y, theta.
    #[arg(long)]
    truth: PathBuf,
    /// Output directory.
    #[arg(long)]
    out: PathBuf,
    /// The hold-out lengths H (s), comma-separated.
    #[arg(long, value_delimiter = ',', default_values_t = [1.0, 3.0, 10.0])]
    holdout: Vec<f64>,
    /// A window every this many seconds (default: the library's, 20).
    #[arg(long)]
    every: Option<f64>,
    /// The first window this many seconds after the log's start (default:
    /// the library's, 10).
    #[arg(long)]
    offset: Option<f64>,
    /// Only the scenario's noise (no `wmr tune` fit).
    #[arg(long)]
    no_tune: bool,
    /// Skip the SVG/PNG plots.
    #[arg(long)]
    no_plots: bool,
    /// Replace an existing directory that wmr did not write.
    #[arg(long)]
    force: bool,
    #[command(flatten)]
    bag: bag::BagArgs,
    #[command(flatten)]
    overrides: Overrides,
}

/// `wmr mc`.
#[derive(Args, Debug)]
struct McArgs {
    /// A built-in name or a TOML file.
    scenario: String,
    /// Number of seeds.
    #[arg(long)]
    runs: usize,
    /// Estimator.
    #[arg(long, default_value = "aukf")]
    filter: String,
    /// First seed.
    #[arg(long, default_value_t = 0)]
    first_seed: u64,
    /// Worker threads (0: all cores).
    #[arg(long, default_value_t = 0)]
    threads: usize,
    /// Also write every run's metrics as JSON here.
    #[arg(long)]
    json: Option<PathBuf>,
    /// Run only shard i of n (0-based): the seeds
    /// first + ⌊runs·i/n⌋ .. first + ⌊runs·(i+1)/n⌋. Needs --out.
    #[arg(long, value_name = "I/N")]
    shard: Option<String>,
    /// Write one CSV row per run (seed, collided, the summarised
    /// metrics) here, with FILE.manifest.json beside it, for `wmr merge`.
    #[arg(long, value_name = "FILE.csv")]
    out: Option<PathBuf>,
    /// Replace an existing --json or --out file that wmr did not write.
    #[arg(long)]
    force: bool,
    #[command(flatten)]
    overrides: Overrides,
}

/// `wmr merge`.
#[derive(Args, Debug)]
struct MergeArgs {
    /// The shards' CSV files (their manifests are read beside them).
    #[arg(required = true)]
    files: Vec<PathBuf>,
    /// Also write the summary text here.
    #[arg(long)]
    out: Option<PathBuf>,
    /// Replace an existing --out file that wmr did not write.
    #[arg(long)]
    force: bool,
}

/// `wmr sweep`.
#[derive(Args, Debug)]
struct SweepArgs {
    /// The sweep file (TOML).
    sweep: PathBuf,
    /// The CSV to write (FILE.manifest.json beside it).
    #[arg(long, value_name = "FILE.csv")]
    out: PathBuf,
    /// Run only shard i of n of the runs (0-based).
    #[arg(long, value_name = "I/N")]
    shard: Option<String>,
    /// Worker threads (0: all cores).
    #[arg(long, default_value_t = 0)]
    threads: usize,
    /// Replace an existing --out file that wmr did not write.
    #[arg(long)]
    force: bool,
}

/// Any library crate's error, as the command reports it.
type Error = Box<dyn std::error::Error>;

fn io_err(path: &std::path::Path, e: impl Into<wmr_scenario::IoCause>) -> ScenarioError {
    ScenarioError::io(path, e)
}

/// Settings that override the scenario file's.
#[derive(Args, Debug, Default)]
struct Overrides {
    /// Tracking law: printed, feed_forward or kanayama.
    #[arg(long)]
    law: Option<String>,
    /// Filter form: additive, square_root, augmented or dynamic.
    #[arg(long)]
    form: Option<String>,
    /// Sigma points: paper (α = 1, β = 2, κ = 0), julier (n + κ = 3),
    /// simplex or cubature.
    #[arg(long)]
    sigma: Option<String>,
    /// Cholesky failure policy: fail, jitter or nearest_spd.
    #[arg(long)]
    cholesky: Option<String>,
    /// Cholesky order of the additive and augmented filters: pipelined
    /// (the default) or sequential (slower, other last bits).
    #[arg(long)]
    factor: Option<String>,
}

/// A flag's value that names nothing: the flag, the value and the names.
#[derive(Debug)]
struct Unknown {
    flag: &'static str,
    value: String,
    expected: &'static str,
}

impl std::fmt::Display for Unknown {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let Unknown {
            flag,
            value,
            expected,
        } = self;
        write!(f, "unknown {flag} `{value}`; one of: {expected}")
    }
}

impl std::error::Error for Unknown {}

fn unknown(flag: &'static str, value: &str, expected: &'static str) -> Error {
    Box::new(Unknown {
        flag,
        value: value.to_string(),
        expected,
    })
}

fn parse_filter(name: &str) -> Result<Estimator, Error> {
    Estimator::parse(name).map_err(|_| unknown("filter", name, Estimator::NAMES))
}

/// Load a scenario, apply the overrides and validate the result.
fn load(scenario: &str, o: &Overrides) -> Result<Scenario, Error> {
    let mut sc = Scenario::load(scenario)?;
    if let Some(name) = &o.form {
        sc.estimator.filter = FilterForm::parse(name)?;
    }
    if let Some(name) = &o.sigma {
        sc.estimator.sigma = match name.as_str() {
            "paper" => ukf_core::SigmaFamily::PAPER,
            "julier" => ukf_core::SigmaFamily::Julier { kappa: -3.0 },
            "simplex" => ukf_core::SigmaFamily::Simplex,
            "cubature" => ukf_core::SigmaFamily::SphericalCubature,
            other => {
                return Err(unknown(
                    "--sigma",
                    other,
                    "paper, julier, simplex or cubature",
                ));
            }
        };
    }
    if let Some(name) = &o.cholesky {
        sc.estimator.cholesky = match name.as_str() {
            "fail" => ukf_core::CholeskyPolicy::Fail,
            "jitter" => ukf_core::CholeskyPolicy::JITTER,
            "nearest_spd" => ukf_core::CholeskyPolicy::NEAREST_SPD,
            other => return Err(unknown("--cholesky", other, "fail, jitter or nearest_spd")),
        };
    }
    if let Some(name) = &o.factor {
        sc.estimator.factor = match name.as_str() {
            "sequential" => ukf_core::FactorOrder::Sequential,
            "pipelined" => ukf_core::FactorOrder::Pipelined,
            other => return Err(unknown("--factor", other, "sequential or pipelined")),
        };
    }
    if let Some(name) = o.law.as_deref() {
        sc.controller.law = match name {
            "printed" => unified_control::Law::Printed,
            "feed_forward" | "feed-forward" => unified_control::Law::FeedForward,
            "kanayama" => unified_control::Law::Kanayama,
            other => return Err(unknown("--law", other, "printed, feed_forward or kanayama")),
        };
    }
    sc.validate()?;
    for w in sc.warnings() {
        eprintln!("warning: {w}");
    }
    Ok(sc)
}

fn overwrite(force: bool) -> Overwrite {
    if force {
        Overwrite::Force
    } else {
        Overwrite::OwnOnly
    }
}

fn run(a: RunArgs) -> Result<(), Error> {
    let RunArgs {
        scenario,
        filter,
        seed,
        out,
        export_log,
        mcap,
        no_plots,
        force,
        overrides,
    } = a;
    let sc = load(&scenario, &overrides)?;
    let kind = parse_filter(&filter)?;
    let out =
        out.unwrap_or_else(|| PathBuf::from(format!("out/{}-{}-{seed}", sc.name, kind.name())));
    // Refuse a target we may not write before spending the simulation.
    check_dir_target(&out, overwrite(force))?;
    if let Some(dir) = &export_log {
        check_dir_target(dir, overwrite(force))?;
    }
    if let Some(file) = &mcap {
        check_file_target(file, overwrite(force))?;
    }
    let (log, robot_log) = match &export_log {
        Some(_) => {
            let (run, robot) = simulate_with_log(&sc, kind, seed)?;
            (run, Some(robot))
        }
        None => (simulate(&sc, kind, seed)?, None),
    };
    let metrics = Metrics::of(&sc, &log);
    let run = Run {
        sc: &sc,
        kind,
        log: &log,
        metrics: &metrics,
    };
    build_dir_atomically(&out, overwrite(force), |dir| run.write_dir(dir, !no_plots))?;
    if let (Some(dir), Some(robot)) = (&export_log, &robot_log) {
        build_dir_atomically(dir, overwrite(force), |d| run.write_export(d, robot))?;
        println!(
            "exported the robot log ({} rows; {}) to {}",
            robot.samples.len(),
            channel_names(&robot.channels),
            dir.display()
        );
    }
    if let Some(file) = &mcap {
        wmr_viz::foxglove::write_mcap(file, &sc, &log)?;
        println!(
            "wrote the run for Foxglove ({} topics, {} rows) to {}",
            wmr_viz::foxglove::TOPICS.len(),
            log.rows.len(),
            file.display()
        );
    }
    run.report(seed, &out);
    Ok(())
}

/// One finished run and what `wmr run` writes of it.
struct Run<'a> {
    sc: &'a Scenario,
    kind: Estimator,
    log: &'a wmr_scenario::RunLog,
    metrics: &'a Metrics,
}

impl Run<'_> {
    /// The output directory: log.csv, metrics.json, scenario.toml, plots/.
    fn write_dir(&self, dir: &std::path::Path, plots: bool) -> Result<(), Error> {
        let (sc, log) = (self.sc, self.log);
        write_log_csv(&dir.join("log.csv"), &log.rows)?;
        let json = serde_json::to_vec_pretty(self.metrics)
            .map_err(|e| io_err(&dir.join("metrics.json"), e))?;
        write_atomic(&dir.join("metrics.json"), &json)?;
        let toml = toml::to_string(sc).map_err(ScenarioError::Serialize)?;
        write_atomic(&dir.join("scenario.toml"), toml.as_bytes())?;
        if plots {
            let plots = dir.join("plots");
            std::fs::create_dir_all(&plots).map_err(|e| io_err(&plots, e))?;
            let drawn = [wmr_viz::figures::Drawn {
                label: self.kind.name(),
                log,
                color: wmr_viz::plots::palette::AUKF,
            }];
            wmr_viz::figures::draw_panels(&plots, &sc.name, sc, &drawn)?;
        }
        Ok(())
    }

    /// `--export-log`: the robot log, the truth and the scenario.
    fn write_export(&self, d: &std::path::Path, robot: &RobotLog) -> Result<(), Error> {
        write_robot_log(&d.join("log.csv"), robot)?;
        write_truth_csv(&d.join("truth.csv"), &self.log.rows)?;
        let toml = toml::to_string(self.sc).map_err(ScenarioError::Serialize)?;
        Ok(write_atomic(&d.join("scenario.toml"), toml.as_bytes())?)
    }

    /// The one-line summary.
    fn report(&self, seed: u64, out: &std::path::Path) {
        let (sc, kind, metrics) = (self.sc, self.kind, self.metrics);
        println!(
            "{} with {} ({} filter, seed {seed}): min d_ro {:.3} m, collided {}, last-2-s error {:.4} m, mean |Δω| {:.3} rad/s per step, saturated {:.1} %, i_L/i_R/δ mean |err| {:.4}/{:.4}/{:.4}; wrote {}",
            sc.name,
            kind.name(),
            sc.estimator.filter.name(),
            metrics.min_distance,
            metrics.collided,
            metrics.tracking_error_last_2s,
            metrics.control.mean_abs_step,
            100.0 * metrics.saturation_fraction,
            metrics.i_l.vs_nominal.mean_abs,
            metrics.i_r.vs_nominal.mean_abs,
            metrics.delta.vs_nominal.mean_abs,
            out.display()
        );
    }
}

fn channel_names(channels: &[Channel]) -> String {
    channels
        .iter()
        .map(|c| c.columns().join(" "))
        .collect::<Vec<_>>()
        .join("; ")
}

fn bar(len: u64, unit: &str) -> ProgressBar {
    let bar = ProgressBar::new(len);
    bar.set_style(
        ProgressStyle::with_template(&format!(
            "{{spinner}} [{{elapsed_precise}}] {{bar:40}} {{pos}}/{{len}} {unit} ({{eta}})"
        ))
        .unwrap_or_else(|_| ProgressStyle::default_bar()),
    );
    bar
}

/// `summary.json` of `wmr estimate`.
#[derive(serde::Serialize)]
struct EstimateSummary<'a> {
    generator: &'static str,
    log: String,
    scenario: &'a str,
    filter: &'static str,
    form: &'static str,
    rows: usize,
    channels: &'a [Channel],
    readings_fused: usize,
    readings_gated: usize,
    log_likelihood: f64,
}

fn estimate(a: EstimateArgs) -> Result<(), Error> {
    // Everything that can be refused is refused before anything is written.
    check_dir_target(&a.out, overwrite(a.force))?;
    if let Some(b) = &a.bag_out {
        check_dir_target(b, overwrite(a.force))?;
    }
    let sc = load(&a.scenario, &a.overrides)?;
    let kind = parse_filter(&a.filter)?;
    let (log, origin) = bag::read_log_with_origin(&a.log, &a.bag)?;
    let inputs = bag::inputs(&a.log, &a.bag, a.bag_out_inputs)?;
    let truth = a.truth.as_deref().map(TruthRow::read).transpose()?;
    let bar = bar(log.samples.len() as u64, "rows");
    let est = wmr_logs::estimate::estimate(&sc, kind, &log, &mut |n| bar.set_position(n as u64));
    bar.finish_and_clear();
    let est = est?;
    let summary = EstimateSummary {
        generator: GENERATOR,
        log: a.log.display().to_string(),
        scenario: &sc.name,
        filter: kind.name(),
        form: sc.estimator.filter.name(),
        rows: est.rows.len(),
        channels: &est.channels,
        readings_fused: est.rows.iter().map(|r| r.fused).sum(),
        readings_gated: est.rows.iter().map(|r| r.gated).sum(),
        log_likelihood: est.log_likelihood,
    };
    build_dir_atomically(&a.out, overwrite(a.force), |dir| -> Result<(), Error> {
        write_estimate_csv(&dir.join("estimate.csv"), &est)?;
        write_json_atomic(&dir.join("summary.json"), &summary)?;
        if !a.no_plots {
            let plots = dir.join("plots");
            std::fs::create_dir_all(&plots).map_err(|e| io_err(&plots, e))?;
            wmr_viz::figures::draw_slip_estimates(&plots, &sc.name, &est, truth.as_deref())?;
        }
        Ok(())
    })?;
    if let Some(b) = &a.bag_out {
        wmr_bag::write::write_estimate(
            b,
            overwrite(a.force),
            &est,
            &log,
            &sc.robot,
            origin,
            &inputs,
        )?;
    }
    let last = est.rows.last();
    println!(
        "{} rows ({}), {} with the {} filter: {} readings fused, {} gated, log-likelihood {:.3}; final slip i_L/i_R/δ smoothed {}; wrote {}",
        est.rows.len(),
        channel_names(&est.channels),
        kind.name(),
        sc.estimator.filter.name(),
        summary.readings_fused,
        summary.readings_gated,
        est.log_likelihood,
        last.map_or_else(String::new, |r| format!(
            "{:.4} ± {:.4} / {:.4} ± {:.4} / {:.4} ± {:.4}",
            r.smoothed[4],
            r.smoothed_sd[4],
            r.smoothed[3],
            r.smoothed_sd[3],
            r.smoothed[5],
            r.smoothed_sd[5]
        )),
        a.out.display()
    );
    Ok(())
}

fn evaluate_options(a: &EvaluateArgs) -> Result<EvaluateOptions, Error> {
    let mut o = EvaluateOptions::default();
    let bad = |flag: &str, p| Box::new(ScenarioError::invalid(flag, p)) as Error;
    if let Some(&h) = a.holdout.iter().find(|h| !(h.is_finite() && **h > 0.0)) {
        return Err(bad("--holdout", wmr_scenario::Problem::NotPositive(h)));
    }
    o.holdouts.clone_from(&a.holdout);
    if let Some(p) = a.every {
        if !(p.is_finite() && p > 0.0) {
            return Err(bad("--every", wmr_scenario::Problem::NotPositive(p)));
        }
        o.windows.every = p;
    }
    if let Some(t) = a.offset {
        if !(t.is_finite() && t >= 0.0) {
            return Err(bad("--offset", wmr_scenario::Problem::Negative(t)));
        }
        o.windows.offset = t;
    }
    if a.no_tune {
        o.tune = None;
    }
    Ok(o)
}

fn evaluate(a: EvaluateArgs) -> Result<(), Error> {
    check_dir_target(&a.out, overwrite(a.force))?;
    let options = evaluate_options(&a)?;
    let sc = load(&a.scenario, &a.overrides)?;
    let log = bag::read_log(&a.log, &a.bag)?;
    let truth = PoseTruth::read(&a.truth)?;
    let spinner = ProgressBar::new_spinner();
    spinner.set_style(
        ProgressStyle::with_template("{spinner} [{elapsed_precise}] {pos} runs and filter passes")
            .unwrap_or_else(|_| ProgressStyle::default_spinner()),
    );
    let e = wmr_logs::evaluate::evaluate(&sc, &log, &truth, &options, &mut |n| {
        spinner.set_position(n as u64);
    });
    spinner.finish_and_clear();
    let e = e?;
    let table = format!(
        "# wmr evaluate: {} on {}\n\n{}",
        sc.name,
        a.log.display(),
        e.markdown()
    );
    build_dir_atomically(&a.out, overwrite(a.force), |dir| -> Result<(), Error> {
        let mut csv = Vec::new();
        e.write_csv(&mut csv)?;
        write_atomic(&dir.join("evaluation.csv"), &csv)?;
        write_atomic(&dir.join("evaluation.md"), table.as_bytes())?;
        if !a.no_plots {
            let plots = dir.join("plots");
            std::fs::create_dir_all(&plots).map_err(|err| io_err(&plots, err))?;
            wmr_viz::figures::draw_evaluation(&plots, &sc.name, &e)?;
        }
        Ok(())
    })?;
    println!("{table}\nwrote {}", a.out.display());
    Ok(())
}

fn tune(a: TuneArgs) -> Result<(), Error> {
    if let Some(path) = &a.out {
        check_file_target(path, overwrite(a.force))?;
    }
    let sc = load(&a.scenario, &a.overrides)?;
    let log = bag::read_log(&a.log, &a.bag)?;
    let mut options = TuneOptions::default();
    if let Some(n) = a.max_iterations {
        options.max_iterations = n;
    }
    let spinner = ProgressBar::new_spinner();
    spinner.set_style(
        ProgressStyle::with_template("{spinner} [{elapsed_precise}] {pos} filter passes")
            .unwrap_or_else(|_| ProgressStyle::default_spinner()),
    );
    let tuned = wmr_logs::estimate::tune(&sc, &log, options, &mut |n| {
        spinner.set_position(n as u64);
    });
    spinner.finish_and_clear();
    let tuned = tuned?;
    println!(
        "log-likelihood {:.3} with the scenario's noise -> {:.3} fitted ({} filter passes)",
        tuned.before, tuned.after, tuned.evaluations
    );
    let list = |v: &[f64]| {
        v.iter()
            .map(|x| format!("{x:.4e}"))
            .collect::<Vec<_>>()
            .join(", ")
    };
    println!(
        "Q diagonal ({}): [{}]",
        wmr_logs::estimate::STATE_NAMES.join(", "),
        list(&tuned.q)
    );
    for (c, var) in &tuned.variances() {
        println!("R diagonal ({}): [{}]", c.columns().join(", "), list(var));
    }
    let fragment = format!(
        "{TEXT_MARK}-scenario {}\n{}",
        env!("CARGO_PKG_VERSION"),
        tuned.toml_fragment(&sc)
    );
    println!("\n{fragment}");
    if let Some(path) = &a.out {
        check_file_target(path, overwrite(a.force))?;
        write_atomic(path, fragment.as_bytes())?;
        println!("wrote {}", path.display());
    }
    Ok(())
}

/// `wmr mc --json`: the Monte Carlo with its generator's mark.
#[derive(serde::Serialize)]
struct McJson<'a> {
    generator: &'static str,
    #[serde(flatten)]
    result: &'a wmr_scenario::MonteCarlo,
}

fn mc(a: McArgs) -> Result<(), Error> {
    let McArgs {
        scenario,
        runs,
        filter,
        first_seed: first,
        threads,
        json,
        shard,
        out,
        force,
        overrides,
    } = a;
    wmr_scenario::check_runs(runs, first)?;
    if let Some(path) = &json {
        check_file_target(path, overwrite(force))?;
    }
    let shard = shard.as_deref().map(Shard::parse).transpose()?;
    if shard.is_some() && out.is_none() {
        let needs =
            wmr_scenario::Problem::Needs("--out FILE.csv (the shard's runs, for wmr merge)");
        return Err(ScenarioError::invalid("--shard", needs).into());
    }
    if let Some(path) = &out {
        check_csv_target(path, overwrite(force))?;
    }
    let sc = load(&scenario, &overrides)?;
    let kind = parse_filter(&filter)?;
    let result = if let Some(path) = &out {
        let shard = shard.unwrap_or(Shard::WHOLE);
        let seeds = shard.seeds(first, runs);
        let bar = bar(seeds.end - seeds.start, "runs");
        let r = run_shard(&sc, kind, first, runs, shard, threads, path, &|| bar.inc(1));
        bar.finish_and_clear();
        let r = r?;
        println!(
            "shard {}/{}: seeds {}..{}; wrote {} and {}",
            shard.index,
            shard.count,
            seeds.start,
            seeds.end,
            path.display(),
            manifest_path(path).display()
        );
        r
    } else {
        let bar = bar(runs as u64, "runs");
        let r = monte_carlo(&sc, kind, first, runs, threads, &|| bar.inc(1));
        bar.finish_and_clear();
        r?
    };
    let (start, n) = (
        result.seeds.first().copied().unwrap_or(first),
        result.seeds.len(),
    );
    print!(
        "{}",
        summary_text(
            &sc.name,
            kind.name(),
            start,
            n,
            result.collisions(),
            &result.summaries()
        )
    );
    if let Some(path) = json {
        let doc = McJson {
            generator: GENERATOR,
            result: &result,
        };
        check_file_target(&path, overwrite(force))?;
        write_json_atomic(&path, &doc)?;
    }
    Ok(())
}

fn sweep(a: SweepArgs) -> Result<(), Error> {
    let shard = a
        .shard
        .as_deref()
        .map(Shard::parse)
        .transpose()?
        .unwrap_or(Shard::WHOLE);
    check_csv_target(&a.out, overwrite(a.force))?;
    let len = std::fs::metadata(&a.sweep)
        .map_err(|e| io_err(&a.sweep, e))?
        .len();
    if len > wmr_scenario::MAX_FILE_BYTES {
        return Err(ScenarioError::TooLarge {
            what: wmr_scenario::Quantity::FileBytes,
            requested: u128::from(len),
            limit: u128::from(wmr_scenario::MAX_FILE_BYTES),
        }
        .into());
    }
    let text = std::fs::read_to_string(&a.sweep).map_err(|e| io_err(&a.sweep, e))?;
    let spec = SweepSpec::from_toml(&text)?;
    let dir = a.sweep.parent().unwrap_or(std::path::Path::new("."));
    let sw = Sweep::new(spec, dir)?;
    let jobs = sw.jobs().len();
    let mine = shard.slice(jobs);
    let bar = bar((mine.end - mine.start) as u64, "runs");
    let work = || sw.run(shard, &|| bar.inc(1));
    let runs = if a.threads == 0 {
        work()
    } else {
        rayon::ThreadPoolBuilder::new()
            .num_threads(a.threads)
            .build()
            .map_err(|_| ScenarioError::ThreadPool { threads: a.threads })?
            .install(work)
    };
    bar.finish_and_clear();
    let runs = runs?;
    sw.write(&a.out, shard, &runs)?;
    println!(
        "{} points × {} filters × {} seeds = {jobs} runs; shard {}/{}: runs {}..{} ({} collisions); wrote {}",
        sw.points.len(),
        sw.filters.len(),
        sw.spec.seeds,
        shard.index,
        shard.count,
        mine.start,
        mine.end,
        runs.iter().filter(|r| r.metrics.collided).count(),
        a.out.display()
    );
    Ok(())
}

fn merge(a: MergeArgs) -> Result<(), Error> {
    let MergeArgs { files, out, force } = a;
    let (files, out) = (&files[..], out.as_deref());
    if let Some(path) = out {
        check_file_target(path, overwrite(force))?;
    }
    let m = wmr_batch::shard::merge(files)?;
    let text = summary_text(
        &m.manifest.scenario,
        &m.manifest.filter,
        m.manifest.first_seed,
        m.manifest.runs,
        m.collisions(),
        &m.summaries(),
    );
    print!("{text}");
    if let Some(path) = out {
        check_file_target(path, overwrite(force))?;
        write_atomic(
            path,
            format!("{TEXT_MARK}-scenario {}\n{text}", env!("CARGO_PKG_VERSION")).as_bytes(),
        )?;
    }
    Ok(())
}

/// With `WMR_REPORT_PEAK_RSS` set, print the process's peak resident set
/// (Linux `/proc/self/status`, `VmHWM`) to stderr: the memory-bound checks
/// of `docs/reliability.md` read it.
fn report_peak_rss() {
    let peak = std::fs::read_to_string("/proc/self/status")
        .ok()
        .and_then(|s| {
            s.lines()
                .find(|l| l.starts_with("VmHWM:"))
                .map(|l| l.trim_start_matches("VmHWM:").trim().to_string())
        });
    eprintln!("peak RSS: {}", peak.as_deref().unwrap_or("unknown"));
}

/// `wmr scenarios`.
fn scenarios() -> Result<(), Error> {
    for (name, text) in BUILTINS {
        match Scenario::from_toml(text) {
            Ok(s) => println!(
                "{name:<14} {} s at {} s: {}",
                s.duration, s.ts, s.description
            ),
            Err(e) => println!("{name:<14} (invalid: {e})"),
        }
    }
    Ok(())
}

fn main() -> ExitCode {
    let result = match Cli::parse().command {
        Command::Run(a) => run(a),
        Command::Estimate(a) => estimate(a),
        Command::Tune(a) => tune(a),
        Command::Evaluate(a) => evaluate(a),
        Command::Mc(a) => mc(a),
        Command::Merge(a) => merge(a),
        Command::Sweep(a) => sweep(a),
        Command::Log(LogCommand::FromBag(a)) => {
            let o = overwrite(a.force);
            bag::from_bag(a, o)
        }
        Command::Scenarios => scenarios(),
    };
    if std::env::var_os("WMR_REPORT_PEAK_RSS").is_some() {
        report_peak_rss();
    }
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {e}");
            ExitCode::FAILURE
        }
    }
}
