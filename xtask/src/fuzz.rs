//! `cargo xtask fuzz [--seconds N] [--target T]`: run the coverage-guided
//! fuzz targets of `fuzz/` (cargo fuzz, libFuzzer) for N seconds each
//! (default 60), from their committed corpora. Installs what it needs: the
//! nightly toolchain (minimal profile) and cargo-fuzz, if missing. CI runs
//! it with `--seconds 5`, in the background while the other checks build.

use std::process::Command;

use crate::project_root;

/// The targets, in `fuzz/Cargo.toml`.
pub const TARGETS: [&str; 3] = ["scenario_toml", "filter_steps", "robot_log"];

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
    if !have_fuzz && !status(Command::new("cargo").args(["install", "cargo-fuzz", "--locked"]))? {
        return Err("could not install cargo-fuzz".into());
    }
    Ok(())
}

/// Parse `--seconds N` and `--target T`.
fn parse(args: &[String]) -> Result<(u64, Vec<&'static str>), String> {
    let mut seconds = 60;
    let mut targets: Vec<&'static str> = TARGETS.to_vec();
    let mut it = args.iter();
    while let Some(a) = it.next() {
        match a.as_str() {
            "--seconds" => {
                let v = it.next().ok_or("--seconds needs a number")?;
                seconds = v
                    .parse::<u64>()
                    .ok()
                    .filter(|s| *s > 0)
                    .ok_or_else(|| format!("--seconds {v}: expected a whole number > 0"))?;
            }
            "--target" => {
                let v = it.next().ok_or("--target needs a name")?;
                let t = TARGETS.iter().find(|t| **t == v.as_str()).ok_or_else(|| {
                    format!("unknown target `{v}` (one of {})", TARGETS.join(", "))
                })?;
                targets = vec![t];
            }
            other => {
                return Err(format!(
                    "unknown argument `{other}` (expected --seconds N, --target T)"
                ));
            }
        }
    }
    Ok((seconds, targets))
}

pub fn run(args: &[String]) -> Result<(), String> {
    let (seconds, targets) = parse(args)?;
    ensure_tools()?;
    let dir = project_root().join("fuzz");
    for t in targets {
        println!("== cargo +nightly fuzz run {t} ({seconds} s)");
        let ok = status(
            Command::new("cargo")
                .current_dir(&dir)
                .env_remove("RUSTUP_TOOLCHAIN")
                .args(["+nightly", "fuzz", "run", "-O", t])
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

    #[test]
    fn arguments_parse_and_bad_ones_are_refused() {
        let s = |v: &[&str]| v.iter().map(|x| x.to_string()).collect::<Vec<_>>();
        assert_eq!(parse(&[]).unwrap(), (60, TARGETS.to_vec()));
        assert_eq!(
            parse(&s(&["--seconds", "30", "--target", "filter_steps"])).unwrap(),
            (30, vec!["filter_steps"])
        );
        assert!(parse(&s(&["--seconds", "0"])).is_err());
        assert!(parse(&s(&["--target", "nope"])).is_err());
        assert!(parse(&s(&["--fast"])).is_err());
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
