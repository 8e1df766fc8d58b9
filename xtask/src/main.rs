//! Workspace automation: `cargo xtask <task>`.
//!
//! Each task is a module; `main` dispatches on `env::args`.

use std::env;
use std::path::{Path, PathBuf};
use std::process::ExitCode;

mod bench_plot;
mod callgrind;
mod ci;
mod controllers;
mod experiments;
mod fuzz;
mod logs;
mod python;
mod reproduce;
mod sensitivity;

const USAGE: &str = "\
cargo xtask <task>

Tasks:
  reproduce [--quick] [--check] [--runs N]
            the paper's Figs 4-5 and Tables 1-2, the experiments' Figs 8-9
            and their settling table, the robot-log study (smoother and
            tune on 10 exported logs) and the sensitivity sweep against
            Tables 1-2 into docs/results/
            (--quick: 8 seeds into target/reproduce-quick/;
             --check: fail if the committed tables/README are stale)
  bench-plot
            after `cargo bench -p ukf-core --bench scaling`: docs/perf/scaling.{md,svg,png}
  callgrind instructions per ukf-core predict+update (valgrind), per filter form
  fuzz [--seconds N] [--target T]
            run the fuzz targets of fuzz/ (cargo fuzz; installs nightly and
            cargo-fuzz if missing), N seconds each (default 60)
  python [PYTEST ARGS...]
            pip install ./crates/wmr-py[test] into target/python-venv (made
            with python3 -m venv) and run its pytest suite (FilterPy
            agreement and timing included)
  ci        run the core of .ci/run: fmt --check, clippy -D warnings, tests,
            the Python tests, cargo doc -D warnings, no_std builds, cargo package
  help      print this message
";

fn main() -> ExitCode {
    let args: Vec<String> = env::args().skip(1).collect();
    let result = match args.first().map(String::as_str) {
        Some("ci") => ci::run(&args[1..]),
        Some("reproduce") => reproduce::run(&args[1..]),
        Some("bench-plot") => bench_plot::run(&args[1..]),
        Some("callgrind") => callgrind::run(&args[1..]),
        Some("fuzz") => fuzz::run(&args[1..]),
        Some("python") => python::run_task(&args[1..]),
        Some("help" | "--help" | "-h") | None => {
            print!("{USAGE}");
            Ok(())
        }
        Some(other) => Err(format!("unknown task `{other}`\n\n{USAGE}")),
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("xtask: {e}");
            ExitCode::FAILURE
        }
    }
}

/// The workspace root (the parent of this crate's manifest directory).
pub fn project_root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .ancestors()
        .nth(1)
        .map(Path::to_path_buf)
        .unwrap_or_else(|| PathBuf::from("."))
}

#[cfg(test)]
mod tests {
    /// The committed `docs/results/` tables and README must match what the
    /// code produces now (rust-analyzer's `ensure_file_contents` pattern).
    #[test]
    fn committed_results_are_fresh() {
        if let Err(e) = crate::reproduce::run(&["--check".to_string()]) {
            panic!("{e}");
        }
    }
}
