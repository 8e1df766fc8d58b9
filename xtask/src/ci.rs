//! `cargo xtask ci`: the checks of `.ci/run`, for running locally: fmt,
//! clippy, the tests, the Python tests, `cargo doc` with warnings as
//! errors, the `no_std` builds and `cargo package` (not the reproduction,
//! the ignored statistical tests or the fuzzing).

use std::process::Command;

use crate::paths::project_root;

/// Run `cargo <args>` in the workspace root, failing on a non-zero exit.
pub fn cargo(args: &[&str]) -> Result<(), String> {
    let cargo = std::env::var("CARGO").unwrap_or_else(|_| "cargo".to_string());
    let status = Command::new(&cargo)
        .args(args)
        .current_dir(project_root())
        .status()
        .map_err(|e| format!("could not run {cargo}: {e}"))?;
    if status.success() {
        Ok(())
    } else {
        Err(format!("`cargo {}` failed ({status})", args.join(" ")))
    }
}

pub fn run() -> Result<(), String> {
    cargo(&["fmt", "--all", "--", "--check"])?;
    cargo(&[
        "clippy",
        "--workspace",
        "--all-targets",
        "--",
        "-D",
        "warnings",
    ])?;
    cargo(&["test", "--workspace"])?;
    crate::python::run_task(crate::python::Wheel::Default, &[])?;
    let status = Command::new(std::env::var("CARGO").unwrap_or_else(|_| "cargo".to_string()))
        .args(["doc", "--workspace", "--no-deps"])
        .env("RUSTDOCFLAGS", "-D warnings")
        .current_dir(project_root())
        .status()
        .map_err(|e| format!("could not run cargo doc: {e}"))?;
    if !status.success() {
        return Err(format!(
            "`cargo doc --workspace --no-deps` failed ({status})"
        ));
    }
    for c in NO_STD {
        cargo(&["check", "-q", "-p", c, "--no-default-features"])?;
    }
    cargo(&[
        "package",
        "--workspace",
        "--exclude",
        "wmr-py",
        "--exclude",
        "xtask",
        "--exclude",
        "integration-tests",
    ])
}

/// The crates that build without `std` (`--no-default-features`).
pub const NO_STD: [&str; 5] = [
    "ukf-core",
    "ukf-adaptive",
    "wmr-slip",
    "avoidance-potential",
    "unified-control",
];
