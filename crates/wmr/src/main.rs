//! `wmr`: run the closed-loop scenarios of Cui et al. from the command line.
//!
//! ```text
//! wmr run <builtin|file.toml> [--filter F] [--seed N] [--out DIR] [--no-plots] [--force] [OVERRIDES]
//! wmr mc <builtin|file.toml> --runs N [--filter F] [--first-seed S] [--threads T] [--json FILE] [--force] [OVERRIDES]
//!   OVERRIDES: [--law L] [--form additive|square_root|augmented|dynamic]
//!              [--sigma paper|julier|simplex|cubature] [--cholesky fail|jitter|nearest_spd]
//! wmr scenarios
//! ```

use std::path::PathBuf;
use std::process::ExitCode;

use clap::{Args, Parser, Subcommand};
use indicatif::{ProgressBar, ProgressStyle};
use wmr_scenario::output::{
    GENERATOR, Overwrite, build_dir_atomically, check_file_target, write_atomic, write_json_atomic,
    write_log_csv,
};
use wmr_scenario::{
    BUILTINS, FilterForm, FilterKind, Metrics, Scenario, ScenarioError, monte_carlo, simulate,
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
    Run {
        /// A built-in name (see `wmr scenarios`) or a TOML file.
        scenario: String,
        /// Estimator: ukf, aukf, innovation, residual, forgetting, sage-husa, oracle, slip-blind.
        #[arg(long, default_value = "aukf")]
        filter: String,
        /// Seed of the noise.
        #[arg(long, default_value_t = 0)]
        seed: u64,
        /// Output directory (default: out/<scenario>-<filter>-<seed>).
        #[arg(long)]
        out: Option<PathBuf>,
        /// Skip the SVG/PNG plots.
        #[arg(long)]
        no_plots: bool,
        /// Replace an existing directory that wmr did not write (a file is
        /// never replaced).
        #[arg(long)]
        force: bool,
        #[command(flatten)]
        overrides: Overrides,
    },
    /// Monte Carlo over seeds: prints a summary table.
    Mc {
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
        /// Replace an existing --json file that wmr did not write.
        #[arg(long)]
        force: bool,
        #[command(flatten)]
        overrides: Overrides,
    },
    /// List the built-in scenarios.
    Scenarios,
}

fn io_err(path: &std::path::Path, e: impl std::fmt::Display) -> ScenarioError {
    ScenarioError::Io {
        path: path.display().to_string(),
        message: e.to_string(),
    }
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
}

fn unknown(flag: &str, value: &str, expected: &str) -> ScenarioError {
    ScenarioError::Invalid {
        field: flag.into(),
        problem: format!("unknown value `{value}` (expected {expected})"),
    }
}

/// Load a scenario, apply the overrides and validate the result.
fn load(scenario: &str, o: &Overrides) -> Result<Scenario, ScenarioError> {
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
    if let Some(name) = o.law.as_deref() {
        sc.controller.law = match name {
            "printed" => unified_control::Law::Printed,
            "feed_forward" | "feed-forward" => unified_control::Law::FeedForward,
            "kanayama" => unified_control::Law::Kanayama,
            other => return Err(unknown("--law", other, "printed, feed_forward or kanayama")),
        };
    }
    sc.validate()?;
    Ok(sc)
}

fn overwrite(force: bool) -> Overwrite {
    if force {
        Overwrite::Force
    } else {
        Overwrite::OwnOnly
    }
}

struct RunArgs<'a> {
    scenario: &'a str,
    filter: &'a str,
    seed: u64,
    out: Option<PathBuf>,
    no_plots: bool,
    force: bool,
}

fn run(a: RunArgs<'_>, overrides: &Overrides) -> Result<(), ScenarioError> {
    let RunArgs {
        scenario,
        filter,
        seed,
        out,
        no_plots,
        force,
    } = a;
    let sc = load(scenario, overrides)?;
    let kind = FilterKind::parse(filter)?;
    let out =
        out.unwrap_or_else(|| PathBuf::from(format!("out/{}-{}-{seed}", sc.name, kind.name())));
    // Refuse a target we may not write before spending the simulation.
    wmr_scenario::output::check_dir_target(&out, overwrite(force))?;
    let log = simulate(&sc, kind, seed)?;
    let metrics = Metrics::of(&sc, &log);
    build_dir_atomically(&out, overwrite(force), |dir| {
        write_log_csv(&dir.join("log.csv"), &log.rows)?;
        let json = serde_json::to_vec_pretty(&metrics)
            .map_err(|e| io_err(&dir.join("metrics.json"), e))?;
        write_atomic(&dir.join("metrics.json"), &json)?;
        let toml = toml::to_string(&sc).map_err(|e| io_err(&dir.join("scenario.toml"), e))?;
        write_atomic(&dir.join("scenario.toml"), toml.as_bytes())?;
        if !no_plots {
            let plots = dir.join("plots");
            std::fs::create_dir_all(&plots).map_err(|e| io_err(&plots, e))?;
            let drawn = [wmr_scenario::figures::Drawn {
                label: kind.name(),
                log: &log,
                color: wmr_scenario::plots::palette::AUKF,
            }];
            wmr_scenario::figures::draw_panels(&plots, &sc.name, &sc, &drawn)?;
        }
        Ok(())
    })?;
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
    Ok(())
}

struct McArgs<'a> {
    scenario: &'a str,
    runs: usize,
    filter: &'a str,
    first: u64,
    threads: usize,
    json: Option<PathBuf>,
    force: bool,
}

/// `wmr mc --json`: the Monte Carlo with its generator's mark.
#[derive(serde::Serialize)]
struct McJson<'a> {
    generator: &'static str,
    #[serde(flatten)]
    result: &'a wmr_scenario::MonteCarlo,
}

fn mc(a: McArgs<'_>, overrides: &Overrides) -> Result<(), ScenarioError> {
    let McArgs {
        scenario,
        runs,
        filter,
        first,
        threads,
        json,
        force,
    } = a;
    wmr_scenario::check_runs(runs, first)?;
    if let Some(path) = &json {
        check_file_target(path, overwrite(force))?;
    }
    let sc = load(scenario, overrides)?;
    let kind = FilterKind::parse(filter)?;
    let bar = ProgressBar::new(runs as u64);
    bar.set_style(
        ProgressStyle::with_template(
            "{spinner} [{elapsed_precise}] {bar:40} {pos}/{len} runs ({eta})",
        )
        .unwrap_or_else(|_| ProgressStyle::default_bar()),
    );
    let result = monte_carlo(&sc, kind, first, runs, threads, &|| bar.inc(1));
    bar.finish_and_clear();
    let result = result?;
    println!(
        "{} with {}: {} runs (seeds {}..{}), {} collisions",
        sc.name,
        kind.name(),
        runs,
        first,
        first + runs as u64,
        result.collisions()
    );
    println!(
        "{:<24} {:>12} {:>12} {:>12} {:>12} {:>12}",
        "metric", "mean", "std", "95% CI ±", "min", "max"
    );
    for (name, s) in result.summaries() {
        println!(
            "{name:<24} {:>12.5} {:>12.5} {:>12.5} {:>12.5} {:>12.5}",
            s.mean, s.std, s.ci95, s.min, s.max
        );
    }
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

fn main() -> ExitCode {
    let cli = Cli::parse();
    let result = match cli.command {
        Command::Run {
            scenario,
            filter,
            seed,
            out,
            no_plots,
            force,
            overrides,
        } => run(
            RunArgs {
                scenario: &scenario,
                filter: &filter,
                seed,
                out,
                no_plots,
                force,
            },
            &overrides,
        ),
        Command::Mc {
            scenario,
            runs,
            filter,
            first_seed,
            threads,
            json,
            force,
            overrides,
        } => mc(
            McArgs {
                scenario: &scenario,
                runs,
                filter: &filter,
                first: first_seed,
                threads,
                json,
                force,
            },
            &overrides,
        ),
        Command::Scenarios => {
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
