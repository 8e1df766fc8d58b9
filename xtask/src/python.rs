//! `cargo xtask python [PYTEST ARGS…]`: build the Python package
//! `crates/wmr-py` into a virtual environment under `target/python-venv`
//! (made with the machine's `python3 -m venv` if missing), with its test
//! extras (pytest, FilterPy and pandas, from PyPI), and run its pytest suite.
//!
//! FilterPy 2.0.0, the current release, goes beside the extras' 1.4.5 in
//! its own directory, so the agreement tests run against both.
//!
//! The install is exactly the README's `pip install ./crates/wmr-py`
//! (maturin as the PEP 517 backend, fetched by pip), so CI checks that a
//! fresh machine can install it. Later runs rebuild incrementally (the wheel
//! shares the workspace's `target/`).
//!
//! `--fma` runs the same suite against a wheel built with ukf-core's `fma`
//! feature for x86-64-v3 (fused multiply-adds; other last bits), in its own
//! environment (`target/python-venv-fma`) and target directory
//! (`target/python-fma`), where the CPU has FMA: the check that the FilterPy
//! agreement holds when the rounding changes. `WMR_EXPECT_FUSED=1` makes
//! the suite check that the wheel it imports fuses.

use std::path::{Path, PathBuf};
use std::process::Command;

use crate::paths::project_root;

/// The interpreter to make the environment with: `$PYTHON` or `python3`.
fn host_python() -> String {
    std::env::var("PYTHON").unwrap_or_else(|_| "python3".to_string())
}

pub fn run(cmd: &mut Command) -> Result<(), String> {
    let status = cmd
        .status()
        .map_err(|e| format!("could not run {cmd:?}: {e}"))?;
    if status.success() {
        Ok(())
    } else {
        Err(format!("{cmd:?} failed ({status})"))
    }
}

/// The environment's interpreter.
fn venv_python(venv: &Path) -> PathBuf {
    venv.join("bin").join("python")
}

/// Whether the machine's interpreter is Python 3.9 or later (what the
/// package needs).
pub fn host_python_usable() -> bool {
    Command::new(host_python())
        .args([
            "-c",
            "import sys; sys.exit(0 if sys.version_info >= (3, 9) else 1)",
        ])
        .status()
        .is_ok_and(|s| s.success())
}

/// Which wheel an environment holds.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Wheel {
    /// The README's install: default features, the default target.
    Default,
    /// ukf-core's `fma` feature, built for x86-64-v3.
    Fused,
}

impl Wheel {
    /// The environment's directory under `target/`.
    fn venv_dir(self) -> &'static str {
        match self {
            Wheel::Default => "python-venv",
            Wheel::Fused => "python-venv-fma",
        }
    }

    /// The build's environment variables (none for the default wheel; the
    /// fused one gets its own target directory, as other RUSTFLAGS rebuild
    /// every crate).
    fn build_env(self) -> Vec<(&'static str, String)> {
        match self {
            Wheel::Default => Vec::new(),
            Wheel::Fused => vec![
                ("RUSTFLAGS", "-C target-cpu=x86-64-v3".to_string()),
                ("MATURIN_PEP517_ARGS", "--features fma".to_string()),
                (
                    "CARGO_TARGET_DIR",
                    project_root()
                        .join("target/python-fma")
                        .display()
                        .to_string(),
                ),
            ],
        }
    }
}

/// The environment `target/python-venv` with the package and its test
/// extras (pytest, FilterPy, pandas, MuJoCo) installed: its interpreter.
pub fn venv() -> Result<PathBuf, String> {
    venv_of(Wheel::Default)
}

/// [`venv`] for either wheel (the fused one in `target/python-venv-fma`).
fn venv_of(wheel: Wheel) -> Result<PathBuf, String> {
    let root = project_root();
    let venv = root.join("target").join(wheel.venv_dir());
    let py = venv_python(&venv);
    if !py.exists() {
        run(Command::new(host_python()).arg("-m").arg("venv").arg(&venv))?;
    }
    // pip builds a local directory every time (incrementally) and
    // reinstalls it; the test extras and numpy come from PyPI once.
    run(Command::new(&py)
        .args(["-m", "pip", "install", "--quiet"])
        .arg(format!("{}[test]", root.join("crates/wmr-py").display()))
        .envs(wheel.build_env())
        .current_dir(&root))?;
    Ok(py)
}

/// Whether this CPU runs x86-64-v3 code (the fused wheel's target).
fn cpu_runs_fused_wheel() -> bool {
    #[cfg(target_arch = "x86_64")]
    {
        std::arch::is_x86_feature_detected!("avx2")
            && std::arch::is_x86_feature_detected!("fma")
            && std::arch::is_x86_feature_detected!("bmi2")
    }
    #[cfg(not(target_arch = "x86_64"))]
    {
        false
    }
}

/// The FilterPy release beside the test extras' 1.4.5: the current one,
/// which redraws the sigma points after the prediction.
const FILTERPY_2: &str = "filterpy==2.0.0";

/// FilterPy 2.0.0 in its own directory of the environment (`pip install
/// --target`; one release per environment is all pip allows): the
/// directory, made once.
fn filterpy_2(py: &Path, wheel: Wheel) -> Result<PathBuf, String> {
    let dir = project_root()
        .join("target")
        .join(wheel.venv_dir())
        .join("peers/filterpy-2.0.0");
    if !dir.join("filterpy").exists() {
        run(Command::new(py)
            .args(["-m", "pip", "install", "--quiet", "--no-deps", "--target"])
            .arg(&dir)
            .arg(FILTERPY_2))?;
    }
    Ok(dir)
}

pub fn run_task(wheel: Wheel, pytest_args: &[String]) -> Result<(), String> {
    if wheel == Wheel::Fused && !cpu_runs_fused_wheel() {
        return Err("--fma: this CPU cannot run x86-64-v3 code with FMA".into());
    }
    let root = project_root();
    let py = venv_of(wheel)?;
    let filterpy_2 = filterpy_2(&py, wheel)?;
    run(Command::new(&py)
        .args(["-m", "pytest", "-q"])
        .arg(root.join("crates/wmr-py/tests"))
        .args(pytest_args)
        .env("WMR_FILTERPY_2", filterpy_2)
        .env(
            "WMR_EXPECT_FUSED",
            if wheel == Wheel::Fused { "1" } else { "0" },
        )
        .current_dir(&root))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_fused_wheel_builds_apart_with_the_feature_for_x86_64_v3() {
        assert!(Wheel::Default.build_env().is_empty());
        let env = Wheel::Fused.build_env();
        let get = |k: &str| env.iter().find(|(n, _)| *n == k).map(|(_, v)| v.as_str());
        assert_eq!(get("RUSTFLAGS"), Some("-C target-cpu=x86-64-v3"));
        assert_eq!(get("MATURIN_PEP517_ARGS"), Some("--features fma"));
        // Its own target directory and environment: other RUSTFLAGS would
        // rebuild the default wheel's crates, and the two wheels must not
        // replace each other.
        assert!(get("CARGO_TARGET_DIR").is_some_and(|d| d.ends_with("target/python-fma")));
        assert_ne!(Wheel::Default.venv_dir(), Wheel::Fused.venv_dir());
    }
}
