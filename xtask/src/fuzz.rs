//! `cargo xtask fuzz [--seconds N] [--target T]`: run the coverage-guided
//! fuzz targets of `fuzz/` (cargo fuzz, libFuzzer) for N seconds each
//! (default 60), from their committed corpora. Installs what it needs: the
//! nightly toolchain (minimal profile) and cargo-fuzz, if missing. CI runs
//! it with `--seconds 5 --dev`, in the background while the other checks
//! build: the unoptimised build (still with debug assertions and the
//! address sanitizer) compiles in a fraction of the optimised one's time,
//! which on a 2-core machine competed with every other step; five seconds
//! of fuzzing need no speed.

use std::process::Command;

use crate::paths::project_root;

/// The targets, in `fuzz/Cargo.toml`.
pub const TARGETS: [&str; 4] = ["scenario_toml", "filter_steps", "robot_log", "bag"];

fn status(cmd: &mut Command) -> Result<bool, String> {
    cmd.status()
        .map(|s| s.success())
        .map_err(|e| format!("could not run {cmd:?}: {e}"))
}

fn ensure_tools() -> Result<(), String> {
    let nightly = Command::new("rustup")
        .args(["run", "nightly", "rustc", "--version"])
        .output()
        .is_ok_and(|o| o.status.success());
    if !nightly
        && !status(Command::new("rustup").args([
            "toolchain",
            "install",
            "nightly",
            "--profile",
            "minimal",
        ]))?
    {
        return Err("could not install the nightly toolchain".into());
    }
    let have_fuzz = Command::new("cargo")
        .args(["fuzz", "--version"])
        .output()
        .is_ok_and(|o| o.status.success());
    // A debug build of the tool: it only drives cargo, so it need not be
    // optimised (its release build took 88 s on 2 cores in CI; the debug
    // build's time is not measured yet).
    if !have_fuzz
        && !status(Command::new("cargo").args(["install", "cargo-fuzz", "--locked", "--debug"]))?
    {
        return Err("could not install cargo-fuzz".into());
    }
    Ok(())
}

/// `cargo xtask fuzz` flags.
#[derive(clap::Args, Debug, Clone, PartialEq, Eq)]
pub struct Args {
    /// Seconds per target.
    #[arg(long, default_value_t = 60, value_parser = clap::value_parser!(u64).range(1..))]
    pub seconds: u64,
    /// Run only this target (default: every target).
    #[arg(long, value_parser = clap::builder::PossibleValuesParser::new(TARGETS))]
    pub target: Option<String>,
    /// Build the targets unoptimised (`cargo fuzz run --dev`): a much
    /// cheaper build, slower fuzzing. The default is the optimised build.
    #[arg(long)]
    pub dev: bool,
}

impl Args {
    /// The build flag handed to `cargo fuzz run`.
    pub fn build_flag(&self) -> &'static str {
        if self.dev { "--dev" } else { "-O" }
    }

    /// The targets to run.
    pub fn targets(&self) -> Vec<&'static str> {
        match &self.target {
            Some(t) => TARGETS.iter().copied().filter(|x| x == t).collect(),
            None => TARGETS.to_vec(),
        }
    }
}

pub fn run(args: &Args) -> Result<(), String> {
    let (seconds, targets, build) = (args.seconds, args.targets(), args.build_flag());
    ensure_tools()?;
    let dir = project_root().join("fuzz");
    for t in targets {
        println!("== cargo +nightly fuzz run {build} {t} ({seconds} s)");
        let ok = status(
            Command::new("cargo")
                .current_dir(&dir)
                .env_remove("RUSTUP_TOOLCHAIN")
                .args(["+nightly", "fuzz", "run", build, t])
                .arg(format!("corpus/{t}"))
                .args(["--", &format!("-max_total_time={seconds}")]),
        )?;
        if !ok {
            return Err(format!(
                "fuzz target `{t}` failed: the crashing input is under fuzz/artifacts/{t}/"
            ));
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[derive(clap::Parser)]
    struct Cli {
        #[command(flatten)]
        args: Args,
    }

    fn parse(v: &[&str]) -> Result<Args, clap::Error> {
        use clap::Parser;
        Cli::try_parse_from(std::iter::once("fuzz").chain(v.iter().copied())).map(|c| c.args)
    }

    #[test]
    fn arguments_parse_and_bad_ones_are_refused() {
        let all = parse(&[]).unwrap();
        assert_eq!((all.seconds, all.targets()), (60, TARGETS.to_vec()));
        assert_eq!(all.build_flag(), "-O");
        assert_eq!(parse(&["--dev"]).unwrap().build_flag(), "--dev");
        let one = parse(&["--seconds", "30", "--target", "filter_steps"]).unwrap();
        assert_eq!((one.seconds, one.targets()), (30, vec!["filter_steps"]));
        assert!(parse(&["--seconds", "0"]).is_err());
        assert!(parse(&["--target", "nope"]).is_err());
        assert!(parse(&["--fast"]).is_err());
    }

    #[test]
    fn every_target_has_a_source_and_a_corpus() {
        let root = project_root().join("fuzz");
        let manifest = std::fs::read_to_string(root.join("Cargo.toml")).unwrap();
        for t in TARGETS {
            assert!(manifest.contains(&format!("name = \"{t}\"")), "{t}");
            assert!(root.join(format!("fuzz_targets/{t}.rs")).is_file(), "{t}");
            let n = std::fs::read_dir(root.join(format!("corpus/{t}")))
                .unwrap()
                .count();
            assert!(n > 0, "{t}: empty corpus");
        }
    }
}
