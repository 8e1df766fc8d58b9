//! The rows `python -m wmr.physics_study` writes: one per MuJoCo run
//! (`runs.csv`) and seed 0's traces (`trace_<study>.csv`).

use std::collections::BTreeMap;
use std::path::Path;

/// The studies, in table order.
pub const STUDIES: [&str; 5] = [
    "paper-line",
    "paper-circle",
    "exp-line",
    "exp-circle",
    "slip-rich",
];

/// The arms (filter and controller), in table order.
pub const ARMS: [&str; 8] = [
    "aukf",
    "ukf",
    "slip-blind ukf",
    "aukf, paper's slip model",
    "aukf, printed law",
    "aukf, kanayama",
    "aukf, drive known: motors",
    "aukf, drive known: motors on ice",
];

/// One MuJoCo run's summary.
#[derive(Clone, Debug, PartialEq)]
pub struct Run {
    pub study: String,
    pub arm: String,
    pub seed: u64,
    /// `wmr.physics.summary`'s numbers by name.
    pub values: BTreeMap<String, f64>,
    /// Its wall time (s): machine-dependent, never committed.
    pub wall: f64,
}

impl Run {
    /// A number of the summary (NaN if absent).
    pub fn get(&self, key: &str) -> f64 {
        self.values.get(key).copied().unwrap_or(f64::NAN)
    }
}

fn err(path: &Path, e: impl std::fmt::Display) -> String {
    format!("{}: {e}", path.display())
}

/// A CSV file and its header.
fn open(path: &Path) -> Result<(csv::Reader<std::fs::File>, Vec<String>), String> {
    let mut r = csv::Reader::from_path(path).map_err(|e| err(path, e))?;
    let head = r.headers().map_err(|e| err(path, e))?;
    let head = head.iter().map(str::to_string).collect();
    Ok((r, head))
}

/// `runs.csv` (the study's, with `wall_s`, or the committed one without).
pub fn read_runs(path: &Path) -> Result<Vec<Run>, String> {
    let (mut r, head) = open(path)?;
    let mut out = Vec::new();
    for rec in r.records() {
        let rec = rec.map_err(|e| err(path, e))?;
        let num = |i: usize| -> Result<f64, String> {
            rec[i]
                .parse::<f64>()
                .map_err(|e| err(path, format!("{}: {e}", head[i])))
        };
        let mut values = BTreeMap::new();
        let mut wall = f64::NAN;
        for (i, name) in head.iter().enumerate().skip(3) {
            match name.as_str() {
                "wall_s" => wall = num(i)?,
                _ => {
                    values.insert(name.clone(), num(i)?);
                }
            }
        }
        out.push(Run {
            study: rec[0].to_string(),
            arm: rec[1].to_string(),
            seed: rec[2].parse().map_err(|e| err(path, e))?,
            values,
            wall,
        });
    }
    Ok(out)
}

/// One arm's trace: column name to values.
pub type Trace = BTreeMap<String, Vec<f64>>;

/// `trace_<study>.csv`: each arm's columns.
pub fn read_trace(path: &Path) -> Result<BTreeMap<String, Trace>, String> {
    let (mut r, head) = open(path)?;
    let mut out: BTreeMap<String, Trace> = BTreeMap::new();
    for rec in r.records() {
        let rec = rec.map_err(|e| err(path, e))?;
        let arm = out.entry(rec[0].to_string()).or_default();
        for (i, name) in head.iter().enumerate().skip(1) {
            let v = rec[i].parse::<f64>().map_err(|e| err(path, e))?;
            arm.entry(name.clone()).or_default().push(v);
        }
    }
    Ok(out)
}
