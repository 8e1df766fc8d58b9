//! `cargo xtask ab --base <rev>`: the working tree against another revision,
//! in time, on this machine, with the two builds interleaved.
//!
//! Builds `crates/ukf-core/examples/step_loop.rs` and
//! `crates/wmr-logs/examples/pass_loop.rs` twice: from the working tree
//! (uncommitted changes included) into `target/`, and from `<rev>`, checked
//! out as a detached git worktree under `target/ab/`, into
//! `target/ab/target/` (kept, so the next comparison builds incrementally).
//! Then it runs every case once per tree per round, the tree that goes first
//! alternating from round to round, so a slow minute on a noisy machine
//! costs both trees alike. Each case is a `step_loop` form (timed per
//! predict+update) or a `pass_loop` case (timed per pass), as `cargo xtask
//! callgrind` names them.
//!
//! This is the command behind the "interleaved with the tree before it"
//! timings of `docs/performance.md`. It reports the best, third-best and
//! median round of each tree, the ratio of the bests, and whether the two
//! trees printed the same checksum (the same numbers, to the printed
//! digits). The rows are typed ([`Row`]); [`markdown`] only formats them.

use std::path::{Path, PathBuf};
use std::process::Command;

use crate::callgrind::{FORMS, PASSES};
use crate::paths::project_root;

/// `cargo xtask ab` flags.
#[derive(clap::Args, Debug, Clone, PartialEq, Eq)]
pub struct Args {
    /// The revision to compare the working tree against (anything
    /// `git rev-parse` reads: a commit, a branch, `HEAD~2`).
    #[arg(long, default_value = "HEAD")]
    pub base: String,
    /// Interleaved rounds (each tree runs each case once per round).
    #[arg(long, default_value_t = 12, value_parser = clap::value_parser!(u32).range(1..))]
    pub rounds: u32,
    /// Predict+update steps per run of a `step_loop` form.
    #[arg(long, default_value_t = 200_000, value_parser = clap::value_parser!(u64).range(1000..))]
    pub steps: u64,
    /// Passes per run of a `pass_loop` case.
    #[arg(long, default_value_t = 40, value_parser = clap::value_parser!(u64).range(1..))]
    pub passes: u64,
    /// The cases, comma-separated: `step_loop` forms (`additive`, `reuse`,
    /// …) and `pass_loop` cases (`likelihood`, `aukf_line`, …).
    #[arg(long, value_delimiter = ',', default_values_t = ["additive".to_string(), "reuse".to_string(), "likelihood".to_string(), "aukf_line".to_string()])]
    pub cases: Vec<String>,
}

/// Which example runs a case.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Example {
    /// `ukf-core`'s `step_loop`: one predict+update, in µs.
    StepLoop,
    /// `wmr-logs`'s `pass_loop`: one whole pass, in ms.
    PassLoop,
}

impl Example {
    /// The example a case name belongs to, or an error naming the known
    /// cases.
    ///
    /// # Errors
    ///
    /// A case neither example runs.
    pub fn of(case: &str) -> Result<Self, String> {
        if FORMS.contains(&case) {
            Ok(Self::StepLoop)
        } else if PASSES.contains(&case) {
            Ok(Self::PassLoop)
        } else {
            Err(format!(
                "unknown case `{case}`: step_loop forms {}; pass_loop cases {}",
                FORMS.join(", "),
                PASSES.join(", ")
            ))
        }
    }

    /// The unit the example prints its time in.
    pub fn unit(self) -> &'static str {
        match self {
            Self::StepLoop => "µs/step",
            Self::PassLoop => "ms/pass",
        }
    }
}

/// The best, third-best and median of a case's rounds.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Spread {
    /// The fastest round.
    pub best: f64,
    /// The third-fastest round (the slowest, with fewer than three).
    pub third: f64,
    /// The median round (the mean of the middle two for an even count).
    pub median: f64,
}

/// The [`Spread`] of `rounds`, or `None` for no rounds (or a NaN one).
pub fn spread(rounds: &[f64]) -> Option<Spread> {
    if rounds.is_empty() || rounds.iter().any(|r| r.is_nan()) {
        return None;
    }
    let mut v = rounds.to_vec();
    v.sort_by(f64::total_cmp);
    let n = v.len();
    let median = if n % 2 == 1 {
        v[n / 2]
    } else {
        0.5 * (v[n / 2 - 1] + v[n / 2])
    };
    Some(Spread {
        best: v[0],
        third: v[2.min(n - 1)],
        median,
    })
}

/// One case's rounds on both trees.
#[derive(Clone, Debug, PartialEq)]
pub struct Sample {
    /// The case.
    pub case: String,
    /// Its example.
    pub example: Example,
    /// The base revision's time per round.
    pub base: Vec<f64>,
    /// The working tree's time per round.
    pub head: Vec<f64>,
    /// The checksums each tree printed (the last round's).
    pub checksums: (String, String),
}

/// One case's comparison.
#[derive(Clone, Debug, PartialEq)]
pub struct Row {
    /// The case.
    pub case: String,
    /// Its example.
    pub example: Example,
    /// The base revision's rounds.
    pub base: Spread,
    /// The working tree's rounds.
    pub head: Spread,
    /// The working tree's best over the base's best (below 1: faster now).
    pub ratio: f64,
    /// Whether both trees printed the same checksum.
    pub same_numbers: bool,
}

/// The rows of the samples that have rounds on both trees.
pub fn rows(samples: &[Sample]) -> Vec<Row> {
    samples
        .iter()
        .filter_map(|s| {
            let (base, head) = (spread(&s.base)?, spread(&s.head)?);
            Some(Row {
                case: s.case.clone(),
                example: s.example,
                base,
                head,
                ratio: head.best / base.best,
                same_numbers: s.checksums.0 == s.checksums.1,
            })
        })
        .collect()
}

/// The `(time, checksum)` of an example's line such as
/// `additive: 300000 steps, 0.912 µs/step (checksum 178.85)` or
/// `likelihood: 40 passes, 1.260 ms/pass (checksum 1069.4)`, in the unit
/// `unit` it is printed in.
pub fn parse(line: &str, unit: &str) -> Option<(f64, String)> {
    let time = line
        .split(&format!(" {unit}"))
        .next()?
        .rsplit(' ')
        .next()?
        .parse()
        .ok()?;
    let sum = line.split("(checksum ").nth(1)?.trim_end();
    Some((time, sum.trim_end_matches(')').to_string()))
}

/// Whether round `r` runs the base tree first (every other round).
pub fn base_first(r: u32) -> bool {
    r.is_multiple_of(2)
}

/// The two trees' example binaries: `(step_loop, pass_loop)`.
type Binaries = (PathBuf, PathBuf);

/// Build both examples of the tree at `root` into `target` (cargo's
/// default when `None`), without the caller's `RUSTFLAGS`.
fn build_tree(root: &Path, target: Option<&Path>) -> Result<Binaries, String> {
    let mut cmd = Command::new(env!("CARGO"));
    cmd.current_dir(root)
        .args(["build", "--release", "-p", "ukf-core", "--example"])
        .args(["step_loop", "-p", "wmr-logs", "--example", "pass_loop"])
        .env_remove("CARGO_ENCODED_RUSTFLAGS")
        .env_remove("RUSTFLAGS")
        .env_remove("CARGO_TARGET_DIR");
    if let Some(t) = target {
        cmd.env("CARGO_TARGET_DIR", t);
    }
    let status = cmd.status().map_err(|e| format!("cargo build: {e}"))?;
    if !status.success() {
        return Err(format!("the build of {} failed", root.display()));
    }
    let dir = target.map_or_else(|| root.join("target"), Path::to_path_buf);
    let ex = dir.join("release/examples");
    Ok((ex.join("step_loop"), ex.join("pass_loop")))
}

fn git(root: &Path, args: &[&str]) -> Result<String, String> {
    let out = Command::new("git")
        .current_dir(root)
        .args(args)
        .output()
        .map_err(|e| format!("git {}: {e}", args.join(" ")))?;
    if !out.status.success() {
        return Err(format!(
            "git {}: {}",
            args.join(" "),
            String::from_utf8_lossy(&out.stderr).trim()
        ));
    }
    Ok(String::from_utf8_lossy(&out.stdout).trim().to_string())
}

/// Check `rev` out as a detached worktree under `target/ab/`, build it,
/// and remove the worktree again (its target directory stays).
fn build_base(root: &Path, rev: &str) -> Result<(String, Binaries), String> {
    let sha = git(
        root,
        &["rev-parse", "--verify", &format!("{rev}^{{commit}}")],
    )?;
    let ab = root.join("target/ab");
    let tree = ab.join(format!("tree-{}", &sha[..12.min(sha.len())]));
    let tree_s = tree.display().to_string();
    if !tree.exists() {
        git(root, &["worktree", "add", "--detach", &tree_s, &sha])?;
    }
    let built = build_tree(&tree, Some(&ab.join("target")));
    git(root, &["worktree", "remove", "--force", &tree_s])?;
    Ok((sha, built?))
}

/// One run of `case` on `exe`: its time and checksum.
fn run_once(exe: &Path, example: Example, case: &str, a: &Args) -> Result<(f64, String), String> {
    let count = match example {
        Example::StepLoop => a.steps,
        Example::PassLoop => a.passes,
    };
    let out = Command::new(exe)
        .args([count.to_string(), case.to_string()])
        .output()
        .map_err(|e| format!("{}: {e}", exe.display()))?;
    let text = String::from_utf8_lossy(&out.stdout);
    if !out.status.success() {
        return Err(format!("{} {case} failed: {text}", exe.display()));
    }
    parse(&text, example.unit()).ok_or_else(|| format!("no timing in `{text}`"))
}

/// Time every case on both trees, interleaved.
fn measure(a: &Args, base: &Binaries, head: &Binaries) -> Result<Vec<Sample>, String> {
    let mut samples: Vec<Sample> = a
        .cases
        .iter()
        .map(|c| {
            Ok(Sample {
                case: c.clone(),
                example: Example::of(c)?,
                base: Vec::new(),
                head: Vec::new(),
                checksums: (String::new(), String::new()),
            })
        })
        .collect::<Result<_, String>>()?;
    let pick = |b: &Binaries, e: Example| match e {
        Example::StepLoop => b.0.clone(),
        Example::PassLoop => b.1.clone(),
    };
    for r in 0..a.rounds {
        for s in &mut samples {
            let (e, case) = (s.example, s.case.clone());
            for on_base in [base_first(r), !base_first(r)] {
                let exe = pick(if on_base { base } else { head }, e);
                let (t, sum) = run_once(&exe, e, &case, a)?;
                if on_base {
                    s.base.push(t);
                    s.checksums.0 = sum;
                } else {
                    s.head.push(t);
                    s.checksums.1 = sum;
                }
            }
        }
    }
    Ok(samples)
}

/// The table of the rows.
pub fn markdown(base: &str, rows: &[Row], rounds: u32) -> String {
    let mut s = format!(
        "{rounds} interleaved rounds; base {base}, head the working tree\n\n\
         | case | unit | base best / 3rd / median | head best / 3rd / median | head / base (best) | same numbers |\n\
         |---|---|---|---|---|---|\n"
    );
    for r in rows {
        let f = |x: &Spread| format!("{:.3} / {:.3} / {:.3}", x.best, x.third, x.median);
        s += &format!(
            "| {} | {} | {} | {} | {:.3} | {} |\n",
            r.case,
            r.example.unit(),
            f(&r.base),
            f(&r.head),
            r.ratio,
            if r.same_numbers { "yes" } else { "no" }
        );
    }
    s
}

/// `cargo xtask ab`.
pub fn run(a: &Args) -> Result<(), String> {
    for c in &a.cases {
        Example::of(c)?;
    }
    let root = project_root();
    let (sha, base) = build_base(&root, &a.base)?;
    let head = build_tree(&root, None)?;
    let samples = measure(a, &base, &head)?;
    print!(
        "{}",
        markdown(&sha[..12.min(sha.len())], &rows(&samples), a.rounds)
    );
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use approx::assert_relative_eq;

    #[test]
    fn the_spread_is_the_best_the_third_and_the_median() {
        let s = spread(&[5.0, 1.0, 4.0, 2.0, 3.0]).unwrap();
        assert_eq!((s.best, s.third, s.median), (1.0, 3.0, 3.0));
        let even = spread(&[4.0, 1.0, 3.0, 2.0]).unwrap();
        assert_relative_eq!(even.median, 2.5);
        assert_eq!(even.third, 3.0);
        let two = spread(&[2.0, 1.0]).unwrap();
        assert_eq!((two.best, two.third), (1.0, 2.0));
        assert_eq!(spread(&[]), None);
        assert_eq!(spread(&[1.0, f64::NAN]), None);
    }

    #[test]
    fn both_examples_lines_parse_in_their_units() {
        let step = "additive: 300000 steps, 0.912 µs/step (checksum 178.850148)\n";
        assert_eq!(parse(step, "µs/step"), Some((0.912, "178.850148".into())));
        let pass = "likelihood: 40 passes, 1.260 ms/pass (checksum 1069430.8114836917)\n";
        assert_eq!(
            parse(pass, Example::PassLoop.unit()),
            Some((1.26, "1069430.8114836917".into()))
        );
        assert_eq!(parse(step, "ms/pass"), None);
        assert_eq!(parse("no timing", "µs/step"), None);
    }

    #[test]
    fn cases_go_to_their_example_and_unknown_ones_are_refused() {
        assert_eq!(Example::of("additive"), Ok(Example::StepLoop));
        assert_eq!(Example::of("reuse_sequential"), Ok(Example::StepLoop));
        assert_eq!(Example::of("likelihood"), Ok(Example::PassLoop));
        let e = Example::of("additve").unwrap_err();
        assert!(e.contains("additve") && e.contains("likelihood"), "{e}");
    }

    #[test]
    fn rows_compare_the_bests_and_the_checksums() {
        let s = Sample {
            case: "additive".into(),
            example: Example::StepLoop,
            base: vec![1.0, 0.9, 1.2],
            head: vec![0.8, 0.85, 1.1],
            checksums: ("1.5".into(), "1.5".into()),
        };
        let mut other = s.clone();
        other.checksums.1 = "1.6".into();
        other.head.clear();
        let r = rows(&[s.clone(), other.clone()]);
        assert_eq!(r.len(), 1, "a case without rounds on a tree has no row");
        assert_relative_eq!(r[0].ratio, 0.8 / 0.9);
        assert!(r[0].same_numbers);
        other.head = vec![1.0];
        assert!(!rows(&[other])[0].same_numbers);
        let table = markdown("abc", &r, 3);
        assert!(
            table.contains("| additive | µs/step | 0.900 / 1.200 / 1.000 |"),
            "{table}"
        );
    }

    #[test]
    fn the_tree_that_goes_first_alternates() {
        let firsts: Vec<bool> = (0..4).map(base_first).collect();
        assert_eq!(firsts, [true, false, true, false]);
    }
}
