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

/// The environment `target/python-venv` with the package and its test
/// extras (pytest, FilterPy, pandas, MuJoCo) installed: its interpreter.
pub fn venv() -> Result<PathBuf, String> {
    let root = project_root();
    let venv = root.join("target").join("python-venv");
    let py = venv_python(&venv);
    if !py.exists() {
        run(Command::new(host_python()).arg("-m").arg("venv").arg(&venv))?;
    }
    // pip builds a local directory every time (incrementally) and
    // reinstalls it; the test extras and numpy come from PyPI once.
    run(Command::new(&py)
        .args(["-m", "pip", "install", "--quiet"])
        .arg(format!("{}[test]", root.join("crates/wmr-py").display()))
        .current_dir(&root))?;
    Ok(py)
}

/// The FilterPy release beside the test extras' 1.4.5: the current one,
/// which redraws the sigma points after the prediction.
const FILTERPY_2: &str = "filterpy==2.0.0";

/// FilterPy 2.0.0 in its own directory of the environment (`pip install
/// --target`; one release per environment is all pip allows): the
/// directory, made once.
fn filterpy_2(py: &Path) -> Result<PathBuf, String> {
    let dir = project_root().join("target/python-venv/peers/filterpy-2.0.0");
    if !dir.join("filterpy").exists() {
        run(Command::new(py)
            .args(["-m", "pip", "install", "--quiet", "--no-deps", "--target"])
            .arg(&dir)
            .arg(FILTERPY_2))?;
    }
    Ok(dir)
}

pub fn run_task(pytest_args: &[String]) -> Result<(), String> {
    let root = project_root();
    let py = venv()?;
    let filterpy_2 = filterpy_2(&py)?;
    run(Command::new(&py)
        .args(["-m", "pytest", "-q"])
        .arg(root.join("crates/wmr-py/tests"))
        .args(pytest_args)
        .env("WMR_FILTERPY_2", filterpy_2)
        .current_dir(&root))
}
