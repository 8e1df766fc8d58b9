//! Workspace automation: `cargo xtask <task>`, one module per task, with
//! typed flags (clap derive, as rust-analyzer's xtask).

use std::process::ExitCode;

use clap::{Parser, Subcommand};

mod ab;
mod bench_check;
mod bench_plot;
mod callgrind;
mod ci;
mod claims;
mod controllers;
mod experiments;
mod fuzz;
mod logs;
mod paper;
mod paths;
mod physics;
#[cfg(test)]
mod provenance;
mod python;
mod real;
mod reproduce;
mod safety;
mod sensitivity;
mod settling;
mod structure;
mod verdict;

/// Workspace automation.
#[derive(Parser, Debug)]
#[command(name = "cargo xtask", bin_name = "cargo xtask")]
struct Cli {
    #[command(subcommand)]
    task: Task,
}

#[derive(Subcommand, Debug)]
enum Task {
    /// The paper's Figs 4-5 and Tables 1-2, the experiments' Figs 8-9 and
    /// their settling table, the robot-log study and the sensitivity sweep
    /// against Tables 1-2, into docs/results/.
    Reproduce(reproduce::Args),
    /// The default, native and x86-64-v3 builds of a predict+update side by
    /// side; fails if one is over 10 % slower than the default.
    BenchCheck(bench_check::Args),
    /// The working tree against another revision in time: the static
    /// steps and whole passes of both builds, interleaved round by round.
    Ab(ab::Args),
    /// After `cargo bench -p ukf-core --bench scaling`: docs/perf/scaling.{md,svg,png}.
    BenchPlot,
    /// Instructions per ukf-core predict+update (valgrind), per filter form.
    Callgrind,
    /// Run the fuzz targets of fuzz/ (cargo fuzz; installs nightly and
    /// cargo-fuzz if missing).
    Fuzz(fuzz::Args),
    /// pip install ./crates/wmr-py[test] into target/python-venv and run its
    /// pytest suite (FilterPy agreement and timing included).
    Python {
        /// Against a wheel with ukf-core's `fma` feature, built for
        /// x86-64-v3 (its own venv, target/python-venv-fma).
        #[arg(long)]
        fma: bool,
        /// Arguments passed on to pytest.
        #[arg(trailing_var_arg = true, allow_hyphen_values = true)]
        pytest: Vec<String>,
    },
    /// The core of .ci/run: fmt --check, clippy -D warnings, tests, the
    /// Python tests, cargo doc -D warnings, no_std builds, cargo package.
    Ci,
    /// The shape rules: no function over 80 lines, no import circle.
    Structure(structure::Args),
    /// Does estimating slip pay on a real robot's log? The UTIAS log
    /// through `wmr evaluate` for every slip model, into docs/results/real/.
    Real(real::Args),
    /// The closed loop on MuJoCo (a plant nobody here wrote): builds the
    /// venv with MuJoCo 4.0.1, runs the studies, writes docs/results/physics/.
    Physics(physics::Args),
    /// Every law with and without the safety filter on four drives, on
    /// both paper studies and both experiments, into docs/results/safety/.
    Safety(safety::Args),
}

fn main() -> ExitCode {
    let result = match Cli::parse().task {
        Task::Reproduce(a) => reproduce::run(&a),
        Task::BenchCheck(a) => bench_check::run(&a),
        Task::Ab(a) => ab::run(&a),
        Task::BenchPlot => bench_plot::run(),
        Task::Callgrind => callgrind::run(),
        Task::Fuzz(a) => fuzz::run(&a),
        Task::Python { fma, pytest } => python::run_task(
            if fma {
                python::Wheel::Fused
            } else {
                python::Wheel::Default
            },
            &pytest,
        ),
        Task::Ci => ci::run(),
        Task::Structure(a) => structure::run(&a),
        Task::Real(a) => real::run(&a),
        Task::Physics(a) => physics::run(&a),
        Task::Safety(a) => safety::run(&a),
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("xtask: {e}");
            ExitCode::FAILURE
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The committed `docs/results/` tables and README must match what the
    /// code produces now (rust-analyzer's `ensure_file_contents` pattern).
    #[test]
    fn committed_results_are_fresh() {
        let check = reproduce::Args {
            check: true,
            ..reproduce::Args::default()
        };
        if let Err(e) = reproduce::run(&check) {
            panic!("{e}");
        }
    }

    #[test]
    fn the_flags_parse_and_bad_ones_are_refused() {
        <Cli as clap::CommandFactory>::command().debug_assert();
        let cli = Cli::try_parse_from(["xtask", "reproduce", "--quick", "--runs", "4"]).unwrap();
        match cli.task {
            Task::Reproduce(a) => assert_eq!((a.quick, a.check, a.runs), (true, false, Some(4))),
            other => panic!("{other:?}"),
        }
        assert!(Cli::try_parse_from(["xtask", "reproduce", "--runs", "1"]).is_err());
        assert!(Cli::try_parse_from(["xtask", "bench-plot", "extra"]).is_err());
        let ab = Cli::try_parse_from([
            "xtask",
            "ab",
            "--base",
            "HEAD~1",
            "--cases",
            "additive,likelihood",
        ])
        .unwrap();
        match ab.task {
            Task::Ab(a) => assert_eq!(
                (a.base.as_str(), a.cases.len(), a.rounds),
                ("HEAD~1", 2, 12)
            ),
            other => panic!("{other:?}"),
        }
        assert!(Cli::try_parse_from(["xtask", "ab", "--rounds", "0"]).is_err());
        let py = Cli::try_parse_from(["xtask", "python", "-k", "filterpy"]).unwrap();
        assert!(
            matches!(py.task, Task::Python { fma: false, pytest } if pytest == ["-k", "filterpy"])
        );
        let fused = Cli::try_parse_from(["xtask", "python", "--fma", "-k", "filterpy"]).unwrap();
        assert!(
            matches!(fused.task, Task::Python { fma: true, pytest } if pytest == ["-k", "filterpy"])
        );
    }
}
