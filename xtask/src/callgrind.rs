//! `cargo xtask callgrind`: instructions per predict+update, counted by
//! valgrind's callgrind on `crates/ukf-core/examples/step_loop.rs` (the
//! paper's slip model, n = 6, m = 3). Two runs of different lengths per
//! filter form; the difference divided by the extra steps removes the
//! start-up cost, so the figure is the steady-state count of one step.

use std::process::Command;

use crate::project_root;

/// The filter forms the example runs.
const FORMS: [&str; 4] = ["additive", "reuse", "square_root", "augmented"];

/// Step counts of the short and the long run.
const SHORT: u64 = 2_000;
const LONG: u64 = 12_000;

/// One form's count.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Count {
    /// The form.
    pub form: &'static str,
    /// Instructions per predict+update.
    pub per_step: f64,
}

/// Instructions per step from two totals.
pub fn per_step(short: u64, long: u64) -> Result<f64, String> {
    if long <= short {
        return Err(format!(
            "the long run ({long}) counted no more than the short one ({short})"
        ));
    }
    Ok((long - short) as f64 / (LONG - SHORT) as f64)
}

/// The `Collected : N` total of a callgrind run.
pub fn parse_total(stderr: &str) -> Result<u64, String> {
    stderr
        .lines()
        .find_map(|l| l.split("Collected :").nth(1))
        .and_then(|n| n.trim().replace(',', "").parse().ok())
        .ok_or_else(|| format!("no `Collected :` line in valgrind's output:\n{stderr}"))
}

fn count(exe: &std::path::Path, form: &str, steps: u64) -> Result<u64, String> {
    let out = Command::new("valgrind")
        .args(["--tool=callgrind", "--callgrind-out-file=/dev/null"])
        .arg(exe)
        .args([steps.to_string(), form.to_string()])
        .output()
        .map_err(|e| format!("valgrind: {e} (is valgrind installed?)"))?;
    if !out.status.success() {
        return Err(format!(
            "valgrind on {form} failed: {}",
            String::from_utf8_lossy(&out.stderr)
        ));
    }
    parse_total(&String::from_utf8_lossy(&out.stderr))
}

/// The markdown table.
pub fn markdown(counts: &[Count]) -> String {
    let mut s = String::from("| filter form | instructions per predict+update |\n|---|---|\n");
    for c in counts {
        s += &format!("| {} | {:.0} |\n", c.form, c.per_step);
    }
    s
}

pub fn run(_args: &[String]) -> Result<(), String> {
    let root = project_root();
    let status = Command::new(env!("CARGO"))
        .current_dir(&root)
        .args([
            "build",
            "--release",
            "-p",
            "ukf-core",
            "--example",
            "step_loop",
        ])
        .status()
        .map_err(|e| format!("cargo build: {e}"))?;
    if !status.success() {
        return Err("cargo build of the step_loop example failed".into());
    }
    let exe = root.join("target/release/examples/step_loop");
    let mut counts = Vec::new();
    for form in FORMS {
        let (a, b) = (count(&exe, form, SHORT)?, count(&exe, form, LONG)?);
        counts.push(Count {
            form,
            per_step: per_step(a, b)?,
        });
    }
    print!("{}", markdown(&counts));
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn totals_parse_and_difference() {
        let err = "==1== Events    : Ir\n==1== Collected : 215,922,741\n==1==\n";
        assert_eq!(parse_total(err).unwrap(), 215_922_741);
        assert!(parse_total("nothing").is_err());
        assert_eq!(per_step(1_000, 1_000 + 10 * 5_000).unwrap(), 5.0);
        assert!(per_step(5, 5).is_err());
    }
}
