//! `cargo xtask bench-check`: no build setting is slower than the default.
//!
//! Builds `crates/ukf-core/examples/step_loop.rs` (n = 6, m = 3, the paper's
//! slip model, additive UKF, redraw) three ways — the default target,
//! `-C target-cpu=native` and `-C target-cpu=x86-64-v3`, each in its own
//! target directory — runs them interleaved, round after round, and keeps
//! each build's best time per predict+update. It fails if a build is more
//! than [`TOLERANCE`] slower than the default, or if the builds' checksums
//! differ (every build must compute the same numbers). The finding it
//! guards is in `docs/performance.md` (libm's legacy-SSE `sqrt`).
//!
//! The computation gives typed [`Timing`]s and [`Verdict`]s; [`markdown`]
//! only formats them.

use std::path::{Path, PathBuf};
use std::process::Command;

use crate::verdict::Verdict;

/// How much slower than the default a build may be (10 %).
pub const TOLERANCE: f64 = 0.10;

/// A build setting.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Build {
    /// `cargo build --release`, the default target (x86-64 baseline).
    Default,
    /// `RUSTFLAGS="-C target-cpu=native"`.
    Native,
    /// `RUSTFLAGS="-C target-cpu=x86-64-v3"` (AVX2, FMA).
    X86_64V3,
}

impl Build {
    /// Every build, the default first.
    pub const ALL: [Build; 3] = [Self::Default, Self::Native, Self::X86_64V3];

    /// Its `RUSTFLAGS` and target directory under `target/`.
    fn flags(self) -> (&'static str, &'static str) {
        match self {
            Self::Default => ("", "release"),
            Self::Native => ("-C target-cpu=native", "bench-native"),
            Self::X86_64V3 => ("-C target-cpu=x86-64-v3", "bench-x86-64-v3"),
        }
    }

    /// Its name in the table.
    pub fn label(self) -> &'static str {
        match self {
            Self::Default => "default target",
            Self::Native => "-C target-cpu=native",
            Self::X86_64V3 => "-C target-cpu=x86-64-v3",
        }
    }
}

/// `cargo xtask bench-check` flags.
#[derive(clap::Args, Debug, Clone, PartialEq, Eq)]
pub struct Args {
    /// Interleaved rounds (each build once per round).
    #[arg(long, default_value_t = 5, value_parser = clap::value_parser!(u32).range(1..))]
    pub rounds: u32,
    /// Predict+update steps per run.
    #[arg(long, default_value_t = 300_000, value_parser = clap::value_parser!(u64).range(1000..))]
    pub steps: u64,
}

/// One build's times.
#[derive(Clone, Debug, PartialEq)]
pub struct Timing {
    /// The build.
    pub build: Build,
    /// ns per predict+update, one per round.
    pub rounds_ns: Vec<f64>,
    /// The example's checksum (the sum of the NIS), as printed.
    pub checksum: String,
}

impl Timing {
    /// The best round (ns per step).
    pub fn best(&self) -> f64 {
        self.rounds_ns.iter().copied().fold(f64::INFINITY, f64::min)
    }
}

/// What is checked of a build.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Claim {
    /// At most [`TOLERANCE`] slower than the default (best of the rounds).
    NotSlower(Build),
    /// The same checksum as the default.
    SameResult(Build),
}

/// The evidence: the build's best and the default's best.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Evidence {
    /// The build's best ns per step.
    pub best_ns: f64,
    /// The default's best ns per step.
    pub default_ns: f64,
}

/// The verdicts on the timings: two per build other than the default (none
/// without the default's timing).
pub fn verdicts(timings: &[Timing]) -> Vec<Verdict<Claim, Evidence>> {
    let Some(base) = timings.iter().find(|t| t.build == Build::Default) else {
        return Vec::new();
    };
    let mut out = Vec::new();
    for t in timings.iter().filter(|t| t.build != Build::Default) {
        let e = Evidence {
            best_ns: t.best(),
            default_ns: base.best(),
        };
        let fast = e.best_ns <= (1.0 + TOLERANCE) * e.default_ns;
        out.push(Verdict::new(Claim::NotSlower(t.build), fast, e));
        let same = t.checksum == base.checksum;
        out.push(Verdict::new(Claim::SameResult(t.build), same, e));
    }
    out
}

/// The `(µs per step, checksum)` of a `step_loop` line such as
/// `additive: 300000 steps, 0.912 µs/step (checksum 178.850148)`.
pub fn parse(line: &str) -> Option<(f64, String)> {
    crate::ab::parse(line, crate::ab::Example::StepLoop.unit())
}

fn build(b: Build) -> Result<PathBuf, String> {
    crate::callgrind::build_example("ukf-core", "step_loop", b.flags())
}

fn time(exe: &Path, steps: u64) -> Result<(f64, String), String> {
    let out = Command::new(exe)
        .args([steps.to_string(), "additive".into()])
        .output()
        .map_err(|e| format!("{}: {e}", exe.display()))?;
    let text = String::from_utf8_lossy(&out.stdout);
    if !out.status.success() {
        return Err(format!("{} failed: {text}", exe.display()));
    }
    let (us, sum) = parse(&text).ok_or_else(|| format!("no timing in `{text}`"))?;
    Ok((us * 1e3, sum))
}

/// Build every setting and time them interleaved.
pub fn measure(a: &Args) -> Result<Vec<Timing>, String> {
    let exes: Vec<(Build, PathBuf)> = Build::ALL
        .iter()
        .map(|&b| Ok((b, build(b)?)))
        .collect::<Result<_, String>>()?;
    let mut timings: Vec<Timing> = Build::ALL
        .iter()
        .map(|&build| Timing {
            build,
            rounds_ns: Vec::new(),
            checksum: String::new(),
        })
        .collect();
    for _ in 0..a.rounds {
        for (t, (_, exe)) in timings.iter_mut().zip(&exes) {
            let (ns, sum) = time(exe, a.steps)?;
            t.rounds_ns.push(ns);
            t.checksum = sum;
        }
    }
    Ok(timings)
}

/// The table of the timings and the verdicts.
pub fn markdown(timings: &[Timing], verdicts: &[Verdict<Claim, Evidence>]) -> String {
    let mut s = String::from(
        "| build | ns per predict+update (rounds) | best | best / default's | checksum |\n|---|---|---|---|---|\n",
    );
    let base = timings
        .iter()
        .find(|t| t.build == Build::Default)
        .map_or(f64::NAN, Timing::best);
    for t in timings {
        let rounds: Vec<String> = t.rounds_ns.iter().map(|n| format!("{n:.0}")).collect();
        s += &format!(
            "| {} | {} | {:.0} | {:.2} | {} |\n",
            t.build.label(),
            rounds.join(", "),
            t.best(),
            t.best() / base,
            t.checksum
        );
    }
    s += "\n";
    for v in verdicts {
        let what = match v.claim {
            Claim::NotSlower(b) => {
                format!("{} at most {:.0} % slower", b.label(), 100.0 * TOLERANCE)
            }
            Claim::SameResult(b) => format!("{} computes the default's numbers", b.label()),
        };
        s += &format!(
            "- {what}: {}\n",
            if v.holds { "holds" } else { "**fails**" }
        );
    }
    s
}

/// `cargo xtask bench-check`.
pub fn run(a: &Args) -> Result<(), String> {
    let timings = measure(a)?;
    let v = verdicts(&timings);
    print!("{}", markdown(&timings, &v));
    let failed = v.iter().filter(|v| !v.holds).count();
    if failed > 0 {
        return Err(format!("bench-check: {failed} of {} checks fail", v.len()));
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn timing(build: Build, rounds_ns: &[f64], checksum: &str) -> Timing {
        Timing {
            build,
            rounds_ns: rounds_ns.to_vec(),
            checksum: checksum.into(),
        }
    }

    #[test]
    fn a_step_loop_line_parses() {
        let line = "additive: 300000 steps, 0.912 µs/step (checksum 178.850148)\n";
        assert_eq!(parse(line), Some((0.912, "178.850148".into())));
        assert_eq!(parse("no timing"), None);
    }

    #[test]
    fn a_build_slower_by_more_than_the_tolerance_fails_and_one_within_holds() {
        let t = [
            timing(Build::Default, &[900.0, 880.0], "1.5"),
            timing(Build::Native, &[2300.0, 2100.0], "1.5"),
            timing(Build::X86_64V3, &[960.0, 950.0], "1.6"),
        ];
        let v = verdicts(&t);
        let holds = |c: Claim| v.iter().find(|v| v.claim == c).map(|v| v.holds);
        assert_eq!(holds(Claim::NotSlower(Build::Native)), Some(false));
        // 950 / 880 = 1.08: within 10 %.
        assert_eq!(holds(Claim::NotSlower(Build::X86_64V3)), Some(true));
        assert_eq!(holds(Claim::SameResult(Build::Native)), Some(true));
        assert_eq!(holds(Claim::SameResult(Build::X86_64V3)), Some(false));
        assert_eq!(v.len(), 4);
    }
}
