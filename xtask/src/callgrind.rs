//! `cargo xtask callgrind`: instructions per predict+update, counted by
//! valgrind's callgrind on `crates/ukf-core/examples/step_loop.rs` (the
//! paper's slip model, n = 6, m = 3), and the adaptation overhead in
//! instructions on `crates/ukf-adaptive/examples/adapt_loop.rs`, and whole
//! passes (the 20 s closed loops, the robot-log passes of `wmr tune` and
//! `wmr estimate`) on `crates/wmr-logs/examples/pass_loop.rs`, and the
//! faer filter against the `DMatrix` baseline at n = 60 on
//! `crates/ukf-core/examples/dyn_loop.rs`. Two runs of
//! different lengths per case; the difference divided by the extra steps
//! (passes) removes the start-up cost, so the figure is the steady-state
//! count of one step (pass).

use std::process::Command;

use crate::paths::project_root;

/// The filter forms the example runs (`linear` and `linear_hooks`: the
/// additive filter with an unwrapped pose fix, on spaces declared
/// `Manifold::LINEAR` and through the default hooks; `sequential` and
/// `reuse_sequential`: `additive` and `reuse` with `FactorOrder::Sequential`,
/// the order before the default became `Pipelined`;
/// `selecting`: `additive` with a pose sensor declaring
/// `MeasurementModel::SELECTS`, the closed-form update).
pub(crate) const FORMS: [&str; 9] = [
    "additive",
    "reuse",
    "square_root",
    "augmented",
    "linear",
    "linear_hooks",
    "sequential",
    "reuse_sequential",
    "selecting",
];

/// The adaptation schemes of `adapt_loop` (`none` first: the baseline).
const SCHEMES: [&str; 6] = [
    "none",
    "paper",
    "innovation",
    "residual",
    "forgetting",
    "sage-husa",
];

/// The whole passes of `pass_loop`.
pub(crate) const PASSES: [&str; 7] = [
    "aukf_line",
    "aukf_line_m3",
    "aukf_line_sequential",
    "ukf_line",
    "oracle_line",
    "likelihood",
    "estimate",
];

/// The run-time-sized filter on faer and the nalgebra `DMatrix` baseline
/// on the scaling benchmark's chain at n = 60 (`dyn_loop`), in pairs: the
/// faer case, then the `DMatrix` one of the same model.
const DYNAMIC: [&str; 4] = [
    "faer_sine_60",
    "dmatrix_sine_60",
    "faer_rational_60",
    "dmatrix_rational_60",
];

/// Step counts of the short and the long run of `dyn_loop` (a step is about
/// a million instructions at n = 60).
const SHORT_DYNAMIC: u64 = 10;
const LONG_DYNAMIC: u64 = 60;

/// Step counts of the short and the long run.
const SHORT: u64 = 2_000;
const LONG: u64 = 12_000;

/// Pass counts of the short and the long run of `pass_loop`.
const SHORT_PASSES: u64 = 2;
const LONG_PASSES: u64 = 6;

/// One case's count.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Count {
    /// The filter form or adaptation scheme.
    pub form: &'static str,
    /// Instructions per predict+update.
    pub per_step: f64,
}

/// Instructions per repetition from the totals of two runs `extra`
/// repetitions apart.
pub fn per_extra(short: u64, long: u64, extra: u64) -> Result<f64, String> {
    if long <= short || extra == 0 {
        return Err(format!(
            "the long run ({long}) counted no more than the short one ({short})"
        ));
    }
    Ok((long - short) as f64 / extra as f64)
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

/// The markdown table of the filter forms.
pub fn markdown(counts: &[Count]) -> String {
    let mut s = String::from("| filter form | instructions per predict+update |\n|---|---|\n");
    for c in counts {
        s += &format!("| {} | {:.0} |\n", c.form, c.per_step);
    }
    s
}

/// The overhead of each scheme over the first count (`none`), in percent.
pub fn overheads(counts: &[Count]) -> Vec<(&'static str, f64, f64)> {
    let Some(base) = counts.first().map(|c| c.per_step) else {
        return Vec::new();
    };
    counts
        .iter()
        .map(|c| (c.form, c.per_step, 100.0 * (c.per_step - base) / base))
        .collect()
}

/// The markdown table of the adaptation overheads.
pub fn markdown_overheads(counts: &[Count]) -> String {
    let mut s =
        String::from("| scheme | instructions per step | overhead vs. none |\n|---|---|---|\n");
    for (name, per, pct) in overheads(counts) {
        s += &format!("| {name} | {per:.0} | {pct:+.1} % |\n");
    }
    s
}

/// Build an example of a package in release with `rustflags` (empty: the
/// default target), into `target/` or, with flags, `target/<dir>/`; its
/// path. The caller's own `RUSTFLAGS` are not passed on, so the default
/// build is the default whatever the shell sets.
pub(crate) fn build_example(
    package: &str,
    example: &str,
    (rustflags, dir): (&str, &str),
) -> Result<std::path::PathBuf, String> {
    let root = project_root();
    let mut cmd = Command::new(env!("CARGO"));
    cmd.current_dir(&root)
        .args(["build", "--release", "-p", package, "--example", example])
        .env_remove("CARGO_ENCODED_RUSTFLAGS")
        .env_remove("RUSTFLAGS");
    let target = if rustflags.is_empty() {
        root.join("target")
    } else {
        let t = root.join("target").join(dir);
        cmd.env("RUSTFLAGS", rustflags).env("CARGO_TARGET_DIR", &t);
        t
    };
    let status = cmd.status().map_err(|e| format!("cargo build: {e}"))?;
    if !status.success() {
        return Err(format!("cargo build of the {example} example failed"));
    }
    Ok(target.join("release/examples").join(example))
}

fn build(package: &str, example: &str) -> Result<std::path::PathBuf, String> {
    build_example(package, example, ("", ""))
}

/// Count every case of an example, stepped `SHORT` and `LONG` times.
fn counts(exe: &std::path::Path, cases: &[&'static str]) -> Result<Vec<Count>, String> {
    counts_over(exe, cases, (SHORT, LONG))
}

/// Count every case of an example run `short` and `long` times.
fn counts_over(
    exe: &std::path::Path,
    cases: &[&'static str],
    (short, long): (u64, u64),
) -> Result<Vec<Count>, String> {
    cases
        .iter()
        .map(|&form| {
            let (a, b) = (count(exe, form, short)?, count(exe, form, long)?);
            Ok(Count {
                form,
                per_step: per_extra(a, b, long - short)?,
            })
        })
        .collect()
}

/// The markdown table of the whole passes, in millions of instructions.
pub fn markdown_passes(counts: &[Count]) -> String {
    let mut s = String::from(
        "| pass (paper-line, 1000 steps or rows) | million instructions per pass |\n|---|---|\n",
    );
    for c in counts {
        s += &format!("| {} | {:.2} |\n", c.form, c.per_step / 1e6);
    }
    s
}

/// `(case, faer, DMatrix, DMatrix / faer)` for each faer–`DMatrix` pair
/// of [`DYNAMIC`]'s order; the case is the faer one without its `faer_`.
pub fn pair_ratios(counts: &[Count]) -> Vec<(&'static str, f64, f64, f64)> {
    counts
        .chunks_exact(2)
        .map(|p| {
            let case = p[0].form.strip_prefix("faer_").unwrap_or(p[0].form);
            (
                case,
                p[0].per_step,
                p[1].per_step,
                p[1].per_step / p[0].per_step,
            )
        })
        .collect()
}

/// The markdown table of the faer–`DMatrix` pairs.
pub fn markdown_dynamic(counts: &[Count]) -> String {
    let mut s = String::from(
        "| chain model, n = 60 | faer `DynUkf` | nalgebra `DMatrix` | DMatrix / faer |\n|---|---|---|---|\n",
    );
    for (case, faer, dmatrix, ratio) in pair_ratios(counts) {
        s += &format!("| {case} | {faer:.0} | {dmatrix:.0} | {ratio:.2}× |\n");
    }
    s
}

pub fn run() -> Result<(), String> {
    let steps = build("ukf-core", "step_loop")?;
    print!("{}", markdown(&counts(&steps, &FORMS)?));
    println!();
    let rts = build("ukf-core", "rts_loop")?;
    let with = counts(&rts, &["additive_rts"])?;
    if let (Some(s), Some(a)) = (with.first(), counts(&steps, &["additive"])?.first()) {
        println!(
            "| additive + unscented RTS smoother (rts_loop) | {:.0} |\n| the smoother's backward step (the difference) | {:.0} |",
            s.per_step,
            s.per_step - a.per_step
        );
    }
    println!();
    let adapt = build("ukf-adaptive", "adapt_loop")?;
    print!("{}", markdown_overheads(&counts(&adapt, &SCHEMES)?));
    println!();
    let dynamic = build("ukf-core", "dyn_loop")?;
    let pairs = counts_over(&dynamic, &DYNAMIC, (SHORT_DYNAMIC, LONG_DYNAMIC))?;
    print!("{}", markdown_dynamic(&pairs));
    println!();
    let passes = build("wmr-logs", "pass_loop")?;
    print!(
        "{}",
        markdown_passes(&counts_over(&passes, &PASSES, (SHORT_PASSES, LONG_PASSES))?)
    );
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
        assert_eq!(per_extra(1_000, 1_000 + 10 * 5_000, 10).unwrap(), 5_000.0);
        assert!(per_extra(5, 5, LONG - SHORT).is_err());
        assert_eq!(per_extra(1_000_000, 5_000_000, 4).unwrap(), 1e6);
        assert!(per_extra(1, 2, 0).is_err());
        let pass = markdown_passes(&[Count {
            form: "likelihood",
            per_step: 18_197_998.0,
        }]);
        assert!(pass.contains("| likelihood | 18.20 |"), "{pass}");
        let c = |form, per_step| Count { form, per_step };
        let o = overheads(&[c("none", 1000.0), c("paper", 1250.0)]);
        assert_eq!(o[1], ("paper", 1250.0, 25.0));
        assert!(markdown_overheads(&[c("none", 1000.0), c("paper", 1250.0)]).contains("+25.0 %"));
        let pairs = [c("faer_sine_60", 1.0e6), c("dmatrix_sine_60", 2.5e6)];
        assert_eq!(pair_ratios(&pairs), vec![("sine_60", 1.0e6, 2.5e6, 2.5)]);
        let table = markdown_dynamic(&pairs);
        assert!(
            table.contains("| sine_60 | 1000000 | 2500000 | 2.50× |"),
            "{table}"
        );
        assert_eq!(pair_ratios(&pairs[..1]), vec![]);
    }
}
