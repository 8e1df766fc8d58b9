//! The `wmr` binary end to end.

use std::process::Command;

fn wmr() -> Command {
    Command::new(env!("CARGO_BIN_EXE_wmr"))
}

#[test]
fn scenarios_lists_the_builtins() {
    let out = wmr().arg("scenarios").output().unwrap();
    assert!(out.status.success());
    let s = String::from_utf8(out.stdout).unwrap();
    for name in ["paper-line", "paper-circle", "exp-line", "exp-circle"] {
        assert!(s.contains(name), "{name}: {s}");
    }
}

#[test]
fn the_line_experiment_runs_and_its_written_scenario_reruns_identically() {
    let dir = std::env::temp_dir().join(format!("wmr-cli-exp-{}", std::process::id()));
    let out = wmr()
        .args(["run", "exp-line", "--no-plots", "--out"])
        .arg(&dir)
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let csv = std::fs::read_to_string(dir.join("log.csv")).unwrap();
    assert_eq!(csv.lines().count(), 1 + 1500, "header + one row per step");
    // The written scenario (terrain, streams, ultrasonic, drive) parses back
    // to the same run, bit for bit.
    let again = wmr()
        .args(["run"])
        .arg(dir.join("scenario.toml"))
        .args(["--no-plots", "--out"])
        .arg(dir.join("again"))
        .output()
        .unwrap();
    assert!(
        again.status.success(),
        "{}",
        String::from_utf8_lossy(&again.stderr)
    );
    let a = std::fs::read_to_string(dir.join("metrics.json")).unwrap();
    let b = std::fs::read_to_string(dir.join("again/metrics.json")).unwrap();
    assert_eq!(a, b);
    assert_eq!(
        csv,
        std::fs::read_to_string(dir.join("again/log.csv")).unwrap()
    );
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn run_writes_log_metrics_and_plots() {
    let dir = std::env::temp_dir().join(format!("wmr-cli-{}", std::process::id()));
    let out = wmr()
        .args([
            "run",
            "paper-line",
            "--filter",
            "ukf",
            "--seed",
            "1",
            "--out",
        ])
        .arg(&dir)
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    for f in [
        "log.csv",
        "metrics.json",
        "scenario.toml",
        "plots/a_trajectory.svg",
        "plots/j_omega_r.svg",
    ] {
        assert!(dir.join(f).exists(), "missing {f}");
    }
    let csv = std::fs::read_to_string(dir.join("log.csv")).unwrap();
    assert_eq!(csv.lines().count(), 1 + 1000, "header + one row per step");
    let json = std::fs::read_to_string(dir.join("metrics.json")).unwrap();
    assert!(
        json.contains("\"filter\": \"ukf\"") && json.contains("\"seed\": 1"),
        "{json}"
    );
    // The written scenario is a valid scenario file.
    let again = wmr()
        .args(["run"])
        .arg(dir.join("scenario.toml"))
        .args(["--no-plots", "--out"])
        .arg(dir.join("again"))
        .output()
        .unwrap();
    assert!(
        again.status.success(),
        "{}",
        String::from_utf8_lossy(&again.stderr)
    );
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn errors_exit_non_zero_with_a_message() {
    let out = wmr()
        .args(["run", "paper-line", "--filter", "kalman"])
        .output()
        .unwrap();
    assert!(!out.status.success());
    let e = String::from_utf8_lossy(&out.stderr);
    assert!(
        e.contains("unknown filter `kalman`") && e.contains("aukf"),
        "{e}"
    );
    let bad = std::env::temp_dir().join(format!("wmr-bad-{}.toml", std::process::id()));
    std::fs::write(&bad, wmr_scenario_text().replace("ts = 0.02", "ts = -0.02")).unwrap();
    let out = wmr()
        .arg("run")
        .arg(&bad)
        .arg("--no-plots")
        .output()
        .unwrap();
    assert!(!out.status.success());
    let e = String::from_utf8_lossy(&out.stderr);
    assert!(e.contains("`ts`"), "{e}");
    std::fs::remove_file(&bad).unwrap();
    let out = wmr()
        .args(["mc", "paper-line", "--runs", "0"])
        .output()
        .unwrap();
    assert!(!out.status.success());
}

#[test]
fn mc_prints_a_summary() {
    let out = wmr()
        .args(["mc", "paper-line", "--runs", "3", "--filter", "ukf"])
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let s = String::from_utf8(out.stdout).unwrap();
    assert!(
        s.contains("3 runs") && s.contains("i_l.mean_abs") && s.contains("0 collisions"),
        "{s}"
    );
}

fn wmr_scenario_text() -> String {
    let out = wmr()
        .args(["run", "paper-line", "--no-plots", "--out"])
        .arg(std::env::temp_dir().join(format!("wmr-src-{}", std::process::id())))
        .output()
        .unwrap();
    assert!(out.status.success());
    let p = std::env::temp_dir().join(format!("wmr-src-{}", std::process::id()));
    let t = std::fs::read_to_string(p.join("scenario.toml")).unwrap();
    std::fs::remove_dir_all(p).unwrap();
    t
}
