//! Monte Carlo beyond one machine: shards, `wmr merge`, GNU parallel and
//! sweeps, end to end.

use std::path::{Path, PathBuf};
use std::process::Command;

fn wmr() -> Command {
    Command::new(env!("CARGO_BIN_EXE_wmr"))
}

fn scratch(tag: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("wmr-batch-{tag}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// Run `wmr` in `dir`; its stdout, or its stderr as the error.
fn run_in(dir: &Path, args: &[&str]) -> Result<String, String> {
    let out = wmr().current_dir(dir).args(args).output().unwrap();
    if out.status.success() {
        Ok(String::from_utf8(out.stdout).unwrap())
    } else {
        Err(String::from_utf8_lossy(&out.stderr).into_owned())
    }
}

fn ok(dir: &Path, args: &[&str]) -> String {
    run_in(dir, args).unwrap_or_else(|e| panic!("{args:?}: {e}"))
}

#[test]
fn two_merged_shards_print_exactly_what_the_whole_run_prints() {
    let d = scratch("shards");
    let whole = ok(&d, &["mc", "paper-line", "--runs", "40"]);
    ok(
        &d,
        &[
            "mc",
            "paper-line",
            "--runs",
            "40",
            "--shard",
            "0/2",
            "--out",
            "s0.csv",
        ],
    );
    ok(
        &d,
        &[
            "mc",
            "paper-line",
            "--runs",
            "40",
            "--shard",
            "1/2",
            "--out",
            "s1.csv",
        ],
    );
    let merged = ok(&d, &["merge", "s0.csv", "s1.csv", "--out", "summary.txt"]);
    assert_eq!(merged, whole);
    let written = std::fs::read_to_string(d.join("summary.txt")).unwrap();
    assert!(written.ends_with(&whole) && written.starts_with("# generator: wmr"));
    // The order of the files does not matter; the summary file is wmr's own.
    assert_eq!(
        ok(&d, &["merge", "s1.csv", "s0.csv", "--out", "summary.txt"]),
        whole
    );
    // Each shard's CSV has a header and its 20 runs.
    let s0 = std::fs::read_to_string(d.join("s0.csv")).unwrap();
    assert_eq!(s0.lines().count(), 1 + 20);
    assert!(s0.starts_with("seed,collided,i_l.max_abs,"));
    std::fs::remove_dir_all(&d).unwrap();
}

#[test]
fn shards_that_do_not_make_one_run_are_refused_by_name() {
    let d = scratch("badshards");
    let mc = |args: &[&str]| {
        let mut a = vec!["mc", "paper-line", "--filter", "ukf"];
        a.extend_from_slice(args);
        ok(&d, &a);
    };
    mc(&["--runs", "6", "--shard", "0/3", "--out", "a0.csv"]);
    mc(&["--runs", "6", "--shard", "1/3", "--out", "a1.csv"]);
    mc(&["--runs", "6", "--shard", "2/3", "--out", "a2.csv"]);
    mc(&[
        "--runs",
        "6",
        "--shard",
        "1/3",
        "--out",
        "other-runs.csv",
        "--first-seed",
        "1",
    ]);
    mc(&[
        "--runs",
        "6",
        "--shard",
        "1/3",
        "--out",
        "other-sc.csv",
        "--form",
        "square_root",
    ]);
    let fail = |files: &[&str], needle: &str| {
        let mut a = vec!["merge"];
        a.extend_from_slice(files);
        let e = run_in(&d, &a).expect_err(needle);
        assert!(e.contains(needle), "{files:?}: {e}");
    };
    ok(&d, &["merge", "a0.csv", "a1.csv", "a2.csv"]);
    fail(&["a0.csv", "a2.csv"], "shard 1/3 is missing");
    fail(
        &["a0.csv", "a1.csv", "a1.csv", "a2.csv"],
        "shard 1/3 is given twice",
    );
    fail(
        &["a0.csv", "other-runs.csv", "a2.csv"],
        "its seeds (first_seed, runs) differs",
    );
    fail(
        &["a0.csv", "other-sc.csv", "a2.csv"],
        "its scenario (hash) differs",
    );
    // A row edited out of its shard, and a missing manifest.
    let text = std::fs::read_to_string(d.join("a1.csv")).unwrap();
    std::fs::write(d.join("a1.csv"), text.replacen("\n3,", "\n7,", 1)).unwrap();
    fail(
        &["a0.csv", "a1.csv", "a2.csv"],
        "seed 7 is not the next seed of shard 1/3",
    );
    std::fs::remove_file(d.join("a2.csv.manifest.json")).unwrap();
    fail(&["a0.csv", "a1.csv", "a2.csv"], "a2.csv: its manifest");
    // --shard needs --out; a user's file is not replaced.
    let e = run_in(&d, &["mc", "paper-line", "--runs", "4", "--shard", "0/2"]).unwrap_err();
    assert!(e.contains("needs --out"), "{e}");
    let e = run_in(
        &d,
        &[
            "mc",
            "paper-line",
            "--runs",
            "4",
            "--shard",
            "2/2",
            "--out",
            "x.csv",
        ],
    )
    .unwrap_err();
    assert!(e.contains("not i/n with 0 ≤ i < n"), "{e}");
    std::fs::write(d.join("mine.csv"), "my data\n").unwrap();
    let e = run_in(
        &d,
        &["mc", "paper-line", "--runs", "2", "--out", "mine.csv"],
    )
    .unwrap_err();
    assert!(e.contains("refusing to write"), "{e}");
    assert_eq!(
        std::fs::read_to_string(d.join("mine.csv")).unwrap(),
        "my data\n"
    );
    std::fs::remove_dir_all(&d).unwrap();
}

#[test]
#[ignore = "needs GNU parallel (Debian's `parallel`); .ci/run installs it and runs this"]
fn gnu_parallel_fans_the_shards_out() {
    let d = scratch("parallel");
    let whole = ok(&d, &["mc", "paper-line", "--runs", "24", "--filter", "ukf"]);
    // The command of docs/batch.md.
    let status = Command::new("parallel")
        .current_dir(&d)
        .args(["--halt", "now,fail=1", env!("CARGO_BIN_EXE_wmr")])
        .args([
            "mc",
            "paper-line",
            "--runs",
            "24",
            "--filter",
            "ukf",
            "--threads",
            "1",
        ])
        .args([
            "--shard",
            "{}/4",
            "--out",
            "shard-{}.csv",
            ":::",
            "0",
            "1",
            "2",
            "3",
        ])
        .status()
        .expect("GNU parallel is not installed (apt-get install parallel)");
    assert!(status.success());
    let files: Vec<String> = (0..4).map(|i| format!("shard-{i}.csv")).collect();
    let mut args = vec!["merge"];
    args.extend(files.iter().map(String::as_str));
    assert_eq!(ok(&d, &args), whole);
    std::fs::remove_dir_all(&d).unwrap();
}

const GRID: &str = r#"
scenario = "paper-line"
filters = ["ukf"]
seeds = 4

[[grid]]
path = "estimator.q[3]"
values = [1e-5, 1e-4, 1e-3]

[[grid]]
path = "sensors.pose_std"
values = [[0.01, 0.01, 0.005], [0.02, 0.02, 0.01], [0.04, 0.04, 0.02]]
"#;

#[test]
fn a_three_by_three_grid_times_four_seeds_writes_36_rows() {
    let d = scratch("sweep");
    std::fs::write(d.join("grid.toml"), GRID).unwrap();
    let out = ok(&d, &["sweep", "grid.toml", "--out", "grid.csv"]);
    assert!(
        out.contains("9 points × 1 filters × 4 seeds = 36 runs"),
        "{out}"
    );
    let csv = std::fs::read_to_string(d.join("grid.csv")).unwrap();
    let lines: Vec<&str> = csv.lines().collect();
    assert_eq!(lines.len(), 1 + 36);
    assert!(lines[0].starts_with("point,estimator.q[3],sensors.pose_std,filter,seed,collided,"));
    // The grid's first parameter varies slowest, the seeds fastest.
    assert!(
        lines[1].starts_with("0,0.00001,\"[0.01, 0.01, 0.005]\",ukf,0,"),
        "{}",
        lines[1]
    );
    assert!(
        lines[36].starts_with("8,0.001,\"[0.04, 0.04, 0.02]\",ukf,3,"),
        "{}",
        lines[36]
    );
    // Three shards concatenate to the whole sweep, row for row.
    let mut rows = Vec::new();
    for i in 0..3 {
        let f = format!("part{i}.csv");
        ok(
            &d,
            &[
                "sweep",
                "grid.toml",
                "--shard",
                &format!("{i}/3"),
                "--out",
                &f,
            ],
        );
        let text = std::fs::read_to_string(d.join(&f)).unwrap();
        rows.extend(text.lines().skip(1).map(String::from));
    }
    assert_eq!(
        rows,
        lines[1..].iter().map(|s| s.to_string()).collect::<Vec<_>>()
    );
    std::fs::remove_dir_all(&d).unwrap();
}

#[test]
fn a_list_of_points_and_bad_sweeps() {
    let d = scratch("sweeplist");
    let list = r#"
scenario = "paper-line"
filters = ["ukf", "aukf"]
seeds = 1
points = [{ "controller.k1" = 5.0, "controller.k2" = 2.0 }, { "controller.k1" = 10.0 }]
"#;
    std::fs::write(d.join("list.toml"), list).unwrap();
    ok(&d, &["sweep", "list.toml", "--out", "list.csv"]);
    let csv = std::fs::read_to_string(d.join("list.csv")).unwrap();
    let lines: Vec<&str> = csv.lines().collect();
    assert_eq!(lines.len(), 1 + 4);
    assert!(lines[0].starts_with("point,controller.k1,controller.k2,filter,"));
    // A point that leaves a parameter out has an empty cell.
    assert!(lines[3].starts_with("1,10.0,,ukf,0,"), "{}", lines[3]);
    let bad = [
        (
            GRID.replace("estimator.q[3]", "estimator.q[9]"),
            "index 9 is past the end",
        ),
        (
            GRID.replace("estimator.q[3]", "estimator.qq"),
            "unknown field `qq`",
        ),
        (
            GRID.replace("[1e-5, 1e-4, 1e-3]", "[-1.0]"),
            "estimator.q[3]",
        ),
        (
            GRID.replace("[\"ukf\"]", "[\"kalman\"]"),
            "unknown filter `kalman`",
        ),
        (GRID.replace("seeds = 4", "seeds = 0"), "seeds"),
        (
            GRID.replace("seeds = 4", "seeds = 400000"),
            "above the limit of 200000",
        ),
        (
            format!("{list}\n[[grid]]\npath = \"controller.k1\"\nvalues = [1.0]\n"),
            "not both",
        ),
    ];
    for (text, needle) in bad {
        std::fs::write(d.join("bad.toml"), &text).unwrap();
        let e = run_in(&d, &["sweep", "bad.toml", "--out", "bad.csv"]).unwrap_err();
        assert!(e.contains(needle), "{needle}: {e}");
        assert!(!d.join("bad.csv").exists());
    }
    std::fs::remove_dir_all(&d).unwrap();
}
