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

/// `--factor` reaches the scenario the run writes (and so its filter).
#[test]
fn the_factor_flag_overrides_the_scenario() {
    for (flag, written) in [
        ("pipelined", "factor = \"pipelined\""),
        ("sequential", "factor = \"sequential\""),
    ] {
        let dir =
            std::env::temp_dir().join(format!("wmr-cli-factor-{flag}-{}", std::process::id()));
        let out = wmr()
            .args([
                "run",
                "paper-line",
                "--filter",
                "ukf",
                "--factor",
                flag,
                "--no-plots",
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
        let sc = std::fs::read_to_string(dir.join("scenario.toml")).unwrap();
        assert!(sc.contains(written), "{flag}: {sc}");
        std::fs::remove_dir_all(&dir).unwrap();
    }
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
    let out = wmr()
        .args(["run", "paper-line", "--factor", "fast", "--no-plots"])
        .output()
        .unwrap();
    assert!(!out.status.success());
    let e = String::from_utf8_lossy(&out.stderr);
    assert!(
        e.contains("unknown --factor `fast`") && e.contains("pipelined"),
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
    // Tests run in parallel in one process: each call needs its own directory.
    static CALLS: std::sync::atomic::AtomicUsize = std::sync::atomic::AtomicUsize::new(0);
    let n = CALLS.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
    let p = std::env::temp_dir().join(format!("wmr-src-{}-{n}", std::process::id()));
    let out = wmr()
        .args(["run", "paper-line", "--no-plots", "--out"])
        .arg(&p)
        .output()
        .unwrap();
    assert!(out.status.success());
    let t = std::fs::read_to_string(p.join("scenario.toml")).unwrap();
    std::fs::remove_dir_all(p).unwrap();
    t
}

fn scratch(tag: &str) -> std::path::PathBuf {
    let d = std::env::temp_dir().join(format!("wmr-{tag}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

fn fails_with(args: &[&std::ffi::OsStr], needle: &str) {
    let out = wmr().args(args).output().unwrap();
    let e = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success(), "succeeded: {args:?}");
    assert!(e.contains(needle), "{args:?}: {e}");
}

#[test]
fn run_never_replaces_a_users_file_with_a_directory() {
    // The first case of the hardening issue: `--out paper-line.toml`, the
    // user's own scenario file.
    let d = scratch("keep-file");
    let mine = d.join("paper-line.toml");
    std::fs::write(&mine, "name = \"my own\"\n").unwrap();
    for force in [false, true] {
        let mut args: Vec<&std::ffi::OsStr> = vec![
            "run".as_ref(),
            "paper-line".as_ref(),
            "--no-plots".as_ref(),
            "--out".as_ref(),
            mine.as_os_str(),
        ];
        if force {
            args.push("--force".as_ref());
        }
        fails_with(&args, "never replaces a file");
        assert_eq!(
            std::fs::read_to_string(&mine).unwrap(),
            "name = \"my own\"\n"
        );
    }
    std::fs::remove_dir_all(&d).unwrap();
}

#[test]
fn run_replaces_only_its_own_directories_unless_forced() {
    let d = scratch("own-dir");
    let theirs = d.join("results");
    std::fs::create_dir_all(&theirs).unwrap();
    std::fs::write(theirs.join("thesis.tex"), "chapter 1").unwrap();
    let args = |dir: &std::path::Path, force: bool| -> Vec<std::ffi::OsString> {
        let mut a: Vec<std::ffi::OsString> = ["run", "paper-line", "--no-plots", "--out"]
            .iter()
            .map(Into::into)
            .collect();
        a.push(dir.into());
        if force {
            a.push("--force".into());
        }
        a
    };
    let refuse = args(&theirs, false);
    let refs: Vec<&std::ffi::OsStr> = refuse.iter().map(|s| s.as_os_str()).collect();
    fails_with(&refs, "--force");
    assert_eq!(
        std::fs::read_to_string(theirs.join("thesis.tex")).unwrap(),
        "chapter 1"
    );
    // A directory wmr wrote is written again without --force.
    let own = d.join("own");
    for _ in 0..2 {
        let out = wmr().args(args(&own, false)).output().unwrap();
        assert!(
            out.status.success(),
            "{}",
            String::from_utf8_lossy(&out.stderr)
        );
        assert!(own.join("wmr-manifest.json").is_file());
    }
    // --force replaces the other directory (the user asked for it).
    let out = wmr().args(args(&theirs, true)).output().unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(!theirs.join("thesis.tex").exists() && theirs.join("log.csv").is_file());
    std::fs::remove_dir_all(&d).unwrap();
}

#[test]
fn mc_json_replaces_only_its_own_files_unless_forced() {
    let d = scratch("mc-json");
    let json = d.join("runs.json");
    std::fs::write(&json, "{\"mine\": true}").unwrap();
    let base = ["mc", "paper-line", "--runs", "2", "--json"];
    let mut args: Vec<&std::ffi::OsStr> = base.iter().map(|s| s.as_ref()).collect();
    args.push(json.as_os_str());
    fails_with(&args, "wmr did not write");
    assert_eq!(std::fs::read_to_string(&json).unwrap(), "{\"mine\": true}");
    args.push("--force".as_ref());
    assert!(wmr().args(&args).output().unwrap().status.success());
    args.pop();
    // Now it is wmr's own file: rewritten without --force.
    let out = wmr().args(&args).output().unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let text = std::fs::read_to_string(&json).unwrap();
    assert!(
        text.contains("\"generator\": \"wmr-scenario"),
        "{}",
        &text[..200]
    );
    std::fs::remove_dir_all(&d).unwrap();
}

#[test]
fn sizes_above_the_limits_are_refused_before_anything_is_allocated() {
    // The second case of the hardening issue: 10^11 runs used to abort with
    // "memory allocation of 800000000000 bytes failed".
    let out = wmr()
        .args(["mc", "paper-line", "--runs", "100000000000"])
        .output()
        .unwrap();
    assert!(!out.status.success());
    let e = String::from_utf8_lossy(&out.stderr);
    assert!(
        e.contains("--runs = 100000000000 is above the limit of 200000"),
        "{e}"
    );
    assert!(!e.contains("memory allocation"), "{e}");
    let out = wmr()
        .args([
            "mc",
            "paper-line",
            "--runs",
            "2",
            "--first-seed",
            "18446744073709551615",
        ])
        .output()
        .unwrap();
    assert!(!out.status.success());
    // duration = 1e12 ran until memory ran out.
    let d = scratch("long");
    let long = d.join("long.toml");
    std::fs::write(
        &long,
        wmr_scenario_text().replace("duration = 20.0", "duration = 1e12"),
    )
    .unwrap();
    fails_with(
        &["run".as_ref(), long.as_os_str(), "--no-plots".as_ref()],
        "duration / ts (steps) = 50000000000000 is above the limit of 360000",
    );
    std::fs::remove_dir_all(&d).unwrap();
}

#[test]
fn a_robot_that_starts_inside_an_avoidance_region_is_rejected() {
    // The third case of the hardening issue: it used to run and exit 0.
    let d = scratch("inside");
    let f = d.join("inside.toml");
    let text = wmr_scenario_text().replace("x = 8.0\ny = 10.0", "x = -1.0\ny = -1.0");
    assert!(text.contains("x = -1.0\ny = -1.0"));
    std::fs::write(&f, text).unwrap();
    fails_with(
        &["run".as_ref(), f.as_os_str(), "--no-plots".as_ref()],
        "scenario field `initial`: starts at (-2, -2), inside the avoidance region of obstacles[0]",
    );
    std::fs::remove_dir_all(&d).unwrap();
}

/// Peak resident set of a `wmr` run in kB (from `WMR_REPORT_PEAK_RSS`).
fn peak_kb(args: &[&std::ffi::OsStr]) -> u64 {
    let out = wmr()
        .args(args)
        .env("WMR_REPORT_PEAK_RSS", "1")
        .output()
        .unwrap();
    let e = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "{e}");
    let line = e.lines().find(|l| l.starts_with("peak RSS:")).unwrap();
    line.trim_start_matches("peak RSS:")
        .trim()
        .trim_end_matches("kB")
        .trim()
        .parse()
        .unwrap()
}

#[test]
#[ignore = "memory bound: a one-hour run; CI runs it optimised (--profile optimized)"]
fn a_one_hour_run_stays_within_200_mb() {
    let d = scratch("hour");
    let f = d.join("hour.toml");
    std::fs::write(
        &f,
        wmr_scenario_text().replace("duration = 20.0", "duration = 3600.0"),
    )
    .unwrap();
    let out = d.join("out");
    let kb = peak_kb(&[
        "run".as_ref(),
        f.as_os_str(),
        "--out".as_ref(),
        out.as_os_str(),
    ]);
    println!("one-hour run (180 000 steps, with plots): peak RSS {kb} kB");
    let rows = std::fs::read_to_string(out.join("log.csv"))
        .unwrap()
        .lines()
        .count();
    assert_eq!(rows, 1 + 180_000);
    assert!(kb < 200 * 1024, "{kb} kB");
    std::fs::remove_dir_all(&d).unwrap();
}

#[test]
#[ignore = "memory bound: 100 000 runs (a minute); CI runs it optimised (--profile optimized)"]
fn a_100000_run_monte_carlo_stays_within_200_mb() {
    // paper-line cut to 2 s: what a Monte Carlo keeps per run (its metrics
    // and seed) does not depend on the run's length, and 100 000 runs of
    // 100 steps take a tenth of the time of 1000 steps.
    let dir = scratch("mc100k");
    let text = wmr_scenario_text();
    let short: String = text
        .lines()
        .map(|l| {
            if l.starts_with("duration =") {
                "duration = 2.0"
            } else {
                l
            }
        })
        .collect::<Vec<_>>()
        .join("\n");
    assert!(
        text.lines().any(|l| l.starts_with("duration =")),
        "the scenario has a duration line"
    );
    let sc = dir.join("short.toml");
    std::fs::write(&sc, short).unwrap();
    let kb = peak_kb(&[
        "mc".as_ref(),
        sc.as_os_str(),
        "--runs".as_ref(),
        "100000".as_ref(),
    ]);
    println!("100 000-run Monte Carlo (2 s runs): peak RSS {kb} kB");
    std::fs::remove_dir_all(&dir).unwrap();
    assert!(kb < 200 * 1024, "{kb} kB");
}

#[test]
#[ignore = "memory bound: a log of the largest size (360 000 rows); CI runs it optimised (--profile optimized)"]
fn estimating_the_largest_log_stays_within_400_mb() {
    let d = scratch("biglog");
    let f = d.join("long.toml");
    std::fs::write(
        &f,
        wmr_scenario_text().replace("duration = 20.0", "duration = 7200.0"),
    )
    .unwrap();
    let (sim, est) = (d.join("sim"), d.join("est"));
    succeed(&[
        "run".as_ref(),
        f.as_os_str(),
        "--filter".as_ref(),
        "ukf".as_ref(),
        "--no-plots".as_ref(),
        "--out".as_ref(),
        d.join("run").as_os_str(),
        "--export-log".as_ref(),
        sim.as_os_str(),
    ]);
    let kb = peak_kb(&[
        "estimate".as_ref(),
        sim.join("log.csv").as_os_str(),
        "--scenario".as_ref(),
        f.as_os_str(),
        "--no-plots".as_ref(),
        "--out".as_ref(),
        est.as_os_str(),
    ]);
    println!("estimate of a 360 000-row log: peak RSS {kb} kB");
    let rows = std::fs::read_to_string(est.join("estimate.csv"))
        .unwrap()
        .lines()
        .count();
    assert_eq!(rows, 1 + 360_000);
    assert!(kb < 400 * 1024, "{kb} kB");
    std::fs::remove_dir_all(&d).unwrap();
}

/// Run `wmr` with `args`, assert that it succeeds, and return its stdout.
fn succeed(args: &[&std::ffi::OsStr]) -> String {
    let out = wmr().args(args).output().unwrap();
    assert!(
        out.status.success(),
        "{args:?}: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    String::from_utf8(out.stdout).unwrap()
}

#[test]
fn export_estimate_and_tune_a_log_end_to_end() {
    let d = scratch("logs");
    let p = |rel: &str| d.join(rel).into_os_string();
    let a = |s: &'static str| std::ffi::OsStr::new(s);
    let (run, sim, est, short, tuned) = (
        p("run"),
        p("sim"),
        p("est"),
        p("short.csv"),
        p("tuned.toml"),
    );
    let (log_csv, truth) = (p("sim/log.csv"), p("sim/truth.csv"));
    succeed(&[
        a("run"),
        a("paper-line"),
        a("--filter"),
        a("ukf"),
        a("--no-plots"),
        a("--out"),
        &run,
        a("--export-log"),
        &sim,
    ]);
    let log = std::fs::read_to_string(&log_csv).unwrap();
    assert!(log.starts_with("t,omega_l,omega_r,x,y,theta,vx,vy,vtheta\n"));
    assert_eq!(log.lines().count(), 1 + 1000);
    assert!(d.join("sim/truth.csv").is_file() && d.join("sim/scenario.toml").is_file());
    succeed(&[
        a("estimate"),
        &log_csv,
        a("--scenario"),
        a("paper-line"),
        a("--out"),
        &est,
        a("--truth"),
        &truth,
    ]);
    let csv = std::fs::read_to_string(d.join("est/estimate.csv")).unwrap();
    assert_eq!(csv.lines().count(), 1 + 1000);
    assert!(csv.starts_with("t,filtered_x,filtered_y,filtered_theta,filtered_i_r,"));
    for stem in ["slip_i_l", "slip_i_r", "slip_delta"] {
        for ext in ["svg", "png"] {
            assert!(
                d.join(format!("est/plots/{stem}.{ext}")).is_file(),
                "{stem}.{ext}"
            );
        }
    }
    let summary = std::fs::read_to_string(d.join("est/summary.json")).unwrap();
    assert!(summary.contains("\"readings_fused\": 2000"), "{summary}");
    // The same log estimated again replaces the directory wmr wrote.
    succeed(&[
        a("estimate"),
        &log_csv,
        a("--scenario"),
        a("paper-line"),
        a("--no-plots"),
        a("--filter"),
        a("aukf"),
        a("--out"),
        &est,
    ]);
    // tune, on a short log, writes a fragment it may replace later.
    let head: String = log.lines().take(120).map(|l| format!("{l}\n")).collect();
    std::fs::write(&short, head).unwrap();
    for _ in 0..2 {
        let text = succeed(&[
            a("tune"),
            &short,
            a("--scenario"),
            a("paper-line"),
            a("--max-iterations"),
            a("20"),
            a("--out"),
            &tuned,
        ]);
        assert!(
            text.contains("Q diagonal") && text.contains("R diagonal (x, y, theta)"),
            "{text}"
        );
    }
    let fragment = std::fs::read_to_string(&tuned).unwrap();
    assert!(
        fragment.starts_with("# generator: wmr-scenario"),
        "{fragment}"
    );
    assert!(fragment.contains("[estimator]\nq = [") && fragment.contains("pose_std = ["));
    // A user's file is not replaced without --force.
    let mine = d.join("mine.toml");
    std::fs::write(&mine, "name = \"mine\"\n").unwrap();
    let o = wmr()
        .arg("tune")
        .arg(&short)
        .args(["--scenario", "paper-line", "--max-iterations", "5", "--out"])
        .arg(&mine)
        .output()
        .unwrap();
    assert!(!o.status.success());
    assert!(String::from_utf8_lossy(&o.stderr).contains("pass --force"));
    assert_eq!(std::fs::read_to_string(&mine).unwrap(), "name = \"mine\"\n");
    std::fs::remove_dir_all(&d).unwrap();
}

#[test]
fn a_bad_log_is_refused_with_its_line_and_nothing_is_written() {
    let d = scratch("badlog");
    let cases = [
        (
            "t,omega_l,omega_r\n0,0,0\n0.02,1,1\n0.02,1,1\n",
            "bad.csv:4: t = 0.02 does not increase",
        ),
        (
            "t,omega_l,omega_r\n0,0,0\n0.02,NaN,1\n",
            "bad.csv:3: `omega_l` = NaN is not finite",
        ),
        (
            "t,omega_l,omega_r,speed\n0,0,0,1\n",
            "bad.csv:1: unknown column `speed`",
        ),
    ];
    for (text, want) in cases {
        let log = d.join("bad.csv");
        std::fs::write(&log, text).unwrap();
        for cmd in ["estimate", "tune"] {
            let out = d.join(format!("{cmd}-out"));
            let mut c = wmr();
            c.arg(cmd)
                .arg(&log)
                .args(["--scenario", "paper-line", "--out"])
                .arg(&out);
            let o = c.output().unwrap();
            let err = String::from_utf8_lossy(&o.stderr);
            assert!(!o.status.success(), "{cmd}: {text}");
            assert!(err.contains(want), "{cmd}: {err}");
            assert!(!out.exists(), "{cmd} wrote {}", out.display());
        }
    }
    // Only the log itself is left: no output, no temporary files.
    let left: Vec<_> = std::fs::read_dir(&d).unwrap().collect();
    assert_eq!(left.len(), 1, "{left:?}");
    std::fs::remove_dir_all(&d).unwrap();
}

/// The columns of a `log.csv`, by name.
fn log_columns(path: &std::path::Path) -> std::collections::HashMap<String, Vec<f64>> {
    let mut r = csv::Reader::from_path(path).unwrap();
    let names: Vec<String> = r.headers().unwrap().iter().map(str::to_string).collect();
    let mut cols: std::collections::HashMap<String, Vec<f64>> =
        names.iter().map(|n| (n.clone(), Vec::new())).collect();
    for rec in r.records() {
        for (n, v) in names.iter().zip(rec.unwrap().iter()) {
            let x = match v {
                "true" => 1.0,
                "false" => 0.0,
                _ => v.parse().unwrap_or(f64::NAN),
            };
            cols.get_mut(n).unwrap().push(x);
        }
    }
    cols
}

#[test]
fn run_writes_an_mcap_that_reads_back_as_the_run() {
    let dir = scratch("mcap");
    let file = dir.join("run.mcap");
    let out = dir.join("out");
    let run_args = |out: &std::path::Path, file: &std::path::Path| -> Vec<std::ffi::OsString> {
        ["run", "paper-line", "--no-plots", "--out"]
            .iter()
            .map(|a| a.into())
            .chain([
                out.as_os_str().to_owned(),
                "--mcap".into(),
                file.as_os_str().to_owned(),
            ])
            .collect()
    };
    let args = run_args(&out, &file);
    succeed(&args.iter().map(|a| a.as_os_str()).collect::<Vec<_>>());
    let log = log_columns(&out.join("log.csv"));
    let rows = log["t"].len();
    let bytes = std::fs::read(&file).unwrap();

    // Channels, schemas and encodings as Foxglove expects them.
    let summary = mcap::Summary::read(&bytes).unwrap().expect("a summary");
    let mut topics: Vec<(String, String, String, String)> = summary
        .channels
        .values()
        .map(|c| {
            let s = c.schema.as_ref().unwrap();
            (
                c.topic.clone(),
                s.name.clone(),
                s.encoding.clone(),
                c.message_encoding.clone(),
            )
        })
        .collect();
    topics.sort();
    let mut want: Vec<(String, String, String, String)> = [
        ("/obstacles", "foxglove.SceneUpdate"),
        ("/reference/pose", "foxglove.PoseInFrame"),
        ("/robot/estimate", "foxglove.PoseInFrame"),
        ("/robot/pose", "foxglove.PoseInFrame"),
        ("/slip", "wmr.SlipEstimate"),
    ]
    .iter()
    .map(|(t, s)| {
        (
            t.to_string(),
            s.to_string(),
            "jsonschema".into(),
            "json".into(),
        )
    })
    .collect();
    want.sort();
    assert_eq!(topics, want);
    for s in summary.schemas.values() {
        let schema: serde_json::Value = serde_json::from_slice(&s.data).unwrap();
        assert_eq!(schema["title"], s.name.as_str());
    }

    // Every message against the run's log.
    let mut count = std::collections::HashMap::<String, usize>::new();
    for m in mcap::MessageStream::new(&bytes).unwrap() {
        let m = m.unwrap();
        let v: serde_json::Value = serde_json::from_slice(&m.data).unwrap();
        let topic = m.channel.topic.as_str();
        let k = *count.get(topic).unwrap_or(&0);
        *count.entry(topic.to_string()).or_default() += 1;
        if topic == "/obstacles" {
            assert_eq!(m.log_time, 0);
            let lines = v["entities"][0]["lines"].as_array().unwrap();
            assert_eq!(lines.len(), 2, "the avoidance and detection regions");
            // paper-line: a circle of l = 2 m about (8, 10), L = 4 m.
            for (line, rho) in lines.iter().zip([2.0, 4.0]) {
                assert_eq!(line["type"], 1, "a closed loop");
                for p in line["points"].as_array().unwrap() {
                    let (x, y) = (p["x"].as_f64().unwrap(), p["y"].as_f64().unwrap());
                    assert!(((x - 8.0).hypot(y - 10.0) - rho).abs() < 1e-9);
                }
            }
            continue;
        }
        let t = log["t"][k];
        assert_eq!(m.log_time, (t * 1e9).round() as u64, "{topic} row {k}");
        let ns = v["timestamp"]["sec"].as_u64().unwrap() * 1_000_000_000
            + v["timestamp"]["nsec"].as_u64().unwrap();
        assert_eq!(ns, m.log_time);
        let num = |p: &str| v.pointer(p).and_then(serde_json::Value::as_f64).unwrap();
        let close = |a: f64, b: f64| {
            assert!(
                (a - b).abs() <= 1e-12 * (1.0 + b.abs()),
                "{topic} row {k}: {a} vs {b}"
            )
        };
        let yaw = |v: &serde_json::Value| {
            2.0 * v
                .pointer("/pose/orientation/z")
                .unwrap()
                .as_f64()
                .unwrap()
                .atan2(v.pointer("/pose/orientation/w").unwrap().as_f64().unwrap())
        };
        match topic {
            "/robot/pose" => {
                close(num("/pose/position/x"), log["x"][k]);
                close(num("/pose/position/y"), log["y"][k]);
                let d = yaw(&v) - log["theta"][k];
                assert!(d.sin().abs() < 1e-12 && d.cos() > 0.0);
                assert_eq!(v["frame_id"], "world");
            }
            "/robot/estimate" => {
                close(num("/pose/position/x"), log["est_x"][k]);
                close(num("/pose/position/y"), log["est_y"][k]);
            }
            "/reference/pose" => {
                close(num("/pose/position/x"), log["ref_x"][k]);
                close(num("/pose/position/y"), log["ref_y"][k]);
            }
            "/slip" => {
                for (name, est, var, truth) in [
                    ("i_l", "est_i_l", "var_i_l", "i_l"),
                    ("i_r", "est_i_r", "var_i_r", "i_r"),
                    ("delta", "est_delta", "var_delta", "delta"),
                ] {
                    let e = log[est][k];
                    let s3 = 3.0 * log[var][k].sqrt();
                    close(num(&format!("/{name}")), e);
                    close(
                        num(&format!("/{name}_upper")) - num(&format!("/{name}_lower")),
                        2.0 * s3,
                    );
                    close(num(&format!("/{name}_true")), log[truth][k]);
                }
            }
            other => panic!("unexpected topic {other}"),
        }
    }
    for t in ["/robot/pose", "/robot/estimate", "/reference/pose", "/slip"] {
        assert_eq!(count[t], rows, "{t}");
    }
    assert_eq!(count["/obstacles"], 1);

    // wmr may replace its own MCAP file; a user's file is refused, untouched.
    succeed(&args.iter().map(|a| a.as_os_str()).collect::<Vec<_>>());
    let user = dir.join("user.mcap");
    std::fs::write(&user, b"\x89MCAP0\r\nsomeone else's recording").unwrap();
    let refused = run_args(&dir.join("out2"), &user);
    fails_with(
        &refused.iter().map(|a| a.as_os_str()).collect::<Vec<_>>(),
        "did not write",
    );
    assert_eq!(
        std::fs::read(&user).unwrap(),
        b"\x89MCAP0\r\nsomeone else's recording"
    );
    assert!(!dir.join("out2").exists(), "refused before the run");
    std::fs::remove_dir_all(&dir).unwrap();
}
