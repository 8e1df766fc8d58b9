//! Monte Carlo beyond one machine: a deterministic slice of the seeds per
//! shard, one CSV row per run with a manifest beside it, and a merge that
//! gives the whole run's summary bit for bit (`wmr mc --shard`, `wmr
//! merge`; `docs/batch.md`).

use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};
use sha2::{Digest, Sha256};

use wmr_scenario::output::{GENERATOR, stream_csv_atomic, write_json_atomic};
use wmr_scenario::{Estimator, MonteCarlo, SUMMARISED, Scenario, Summary, check_runs};

use crate::error::BatchError;
use crate::problem::{MergeProblem, RowProblem, SweepProblem};

/// Shard `index` of `count` (0-based): a contiguous slice of the seeds.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct Shard {
    /// Which shard, `0 ≤ index < count`.
    pub index: usize,
    /// How many shards.
    pub count: usize,
}

impl Shard {
    /// The whole run as one shard.
    pub const WHOLE: Shard = Shard { index: 0, count: 1 };

    /// Parse `i/n`.
    ///
    /// # Errors
    ///
    /// [`BatchError::Invalid`] for anything but `i/n` with `0 ≤ i < n`.
    ///
    /// # Example
    ///
    /// ```
    /// use wmr_batch::shard::Shard;
    /// let s = Shard::parse("1/4")?;
    /// assert_eq!(s.seeds(0, 10), 2..5);
    /// assert!(Shard::parse("4/4").is_err());
    /// // The shards cover every seed once.
    /// let all: Vec<u64> = (0..4).flat_map(|i| Shard { index: i, count: 4 }.seeds(0, 10)).collect();
    /// assert_eq!(all, (0..10).collect::<Vec<_>>());
    /// # Ok::<(), wmr_batch::BatchError>(())
    /// ```
    pub fn parse(text: &str) -> Result<Self, BatchError> {
        let bad = || BatchError::Invalid {
            field: "--shard".into(),
            problem: SweepProblem::BadShard,
        };
        let (i, n) = text.split_once('/').ok_or_else(bad)?;
        let index: usize = i.trim().parse().map_err(|_| bad())?;
        let count: usize = n.trim().parse().map_err(|_| bad())?;
        if count == 0 || index >= count {
            return Err(bad());
        }
        Ok(Self { index, count })
    }

    /// This shard's seeds of `first..first + runs`:
    /// `first + ⌊runs·i/n⌋ .. first + ⌊runs·(i+1)/n⌋`.
    pub fn seeds(&self, first: u64, runs: usize) -> std::ops::Range<u64> {
        let at = |k: usize| first + (runs as u128 * k as u128 / self.count as u128) as u64;
        at(self.index)..at(self.index + 1)
    }

    /// This shard's slice of `len` jobs (the same rule as [`seeds`](Self::seeds)).
    pub fn slice(&self, len: usize) -> std::ops::Range<usize> {
        let r = self.seeds(0, len);
        r.start as usize..r.end as usize
    }
}

/// A hex SHA-256 of bytes (scenarios and sweeps are identified by it).
pub fn sha256_hex(bytes: &[u8]) -> String {
    Sha256::digest(bytes)
        .iter()
        .map(|b| format!("{b:02x}"))
        .collect()
}

/// The fingerprint of a scenario: the SHA-256 of its canonical TOML (what
/// `wmr run` writes as `scenario.toml`), so equal settings hash equal
/// however the file was written.
///
/// # Errors
///
/// [`BatchError::Serialize`] if it cannot be serialised.
pub fn scenario_hash(sc: &Scenario) -> Result<String, BatchError> {
    let text = toml::to_string(sc).map_err(BatchError::Serialize)?;
    Ok(sha256_hex(text.as_bytes()))
}

/// The manifest written beside a shard's CSV (`FILE.csv.manifest.json`).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Manifest {
    /// `wmr-scenario <version>`.
    pub generator: String,
    /// The scenario's name.
    pub scenario: String,
    /// [`scenario_hash`] of the scenario run (after any overrides).
    pub scenario_hash: String,
    /// The estimator.
    pub filter: String,
    /// The whole run's first seed.
    pub first_seed: u64,
    /// The whole run's number of seeds.
    pub runs: usize,
    /// This file's shard.
    pub shard: Shard,
    /// The columns of the CSV.
    pub columns: Vec<String>,
}

/// Where the manifest of `csv` is.
pub fn manifest_path(csv: &Path) -> PathBuf {
    let mut name = csv.as_os_str().to_owned();
    name.push(".manifest.json");
    PathBuf::from(name)
}

/// The CSV columns of a shard: `seed`, `collided`, then [`SUMMARISED`].
pub fn columns() -> Vec<String> {
    ["seed", "collided"]
        .into_iter()
        .map(String::from)
        .chain(SUMMARISED.iter().map(|(n, _)| (*n).to_string()))
        .collect()
}

/// Check that a shard (or sweep) CSV may be written at `path`: new, or
/// written by `wmr` before (its manifest says so), or anything with
/// [`Overwrite::Force`](wmr_scenario::output::Overwrite::Force); the same for its
/// manifest.
///
/// # Errors
///
/// [`ScenarioError::WouldOverwrite`](wmr_scenario::ScenarioError::WouldOverwrite).
pub fn check_csv_target(
    path: &Path,
    overwrite: wmr_scenario::output::Overwrite,
) -> Result<(), BatchError> {
    let manifest = manifest_path(path);
    wmr_scenario::output::check_file_target(&manifest, overwrite)?;
    let own = manifest.is_file() && path.is_file();
    if own || overwrite == wmr_scenario::output::Overwrite::Force {
        let force = wmr_scenario::output::Overwrite::Force;
        return Ok(wmr_scenario::output::check_file_target(path, force)?);
    }
    Ok(wmr_scenario::output::check_file_target(path, overwrite)?)
}

/// Write a shard's runs as CSV (numbers in the shortest form that reads
/// back to the same `f64`) with its manifest, both atomically.
///
/// # Errors
///
/// [`ScenarioError::Io`](wmr_scenario::ScenarioError::Io).
pub fn write_shard(path: &Path, mc: &MonteCarlo, manifest: &Manifest) -> Result<(), BatchError> {
    stream_csv_atomic(path, |c| {
        c.write_record(columns())?;
        for (seed, m) in mc.seeds.iter().zip(&mc.runs) {
            let mut rec = vec![seed.to_string(), m.collided.to_string()];
            rec.extend(SUMMARISED.iter().map(|(_, f)| f(m).to_string()));
            c.write_record(&rec)?;
        }
        Ok(())
    })?;
    Ok(write_json_atomic(&manifest_path(path), manifest)?)
}

/// The runs of every shard of one Monte Carlo, in seed order.
#[derive(Clone, Debug, PartialEq)]
pub struct Merged {
    /// The manifest they share (its `shard` is the first file's).
    pub manifest: Manifest,
    /// Seeds, in order: `first_seed..first_seed + runs`.
    pub seeds: Vec<u64>,
    /// Per run, whether it collided.
    pub collided: Vec<bool>,
    /// Per [`SUMMARISED`] scalar, its value in each run.
    pub values: Vec<Vec<f64>>,
}

impl Merged {
    /// Summaries of the [`SUMMARISED`] scalars, as
    /// [`MonteCarlo::summaries`] gives them for the whole run.
    pub fn summaries(&self) -> Vec<(&'static str, Summary)> {
        SUMMARISED
            .iter()
            .zip(&self.values)
            .map(|((name, _), v)| (*name, Summary::of(v)))
            .collect()
    }

    /// Runs with a collision.
    pub fn collisions(&self) -> usize {
        self.collided.iter().filter(|c| **c).count()
    }
}

/// What the CSV reader's error says of a shard file.
fn csv_problem(e: csv::Error) -> MergeProblem {
    match e.kind() {
        csv::ErrorKind::Io(io) => MergeProblem::Unreadable(io.into()),
        _ => MergeProblem::NotCsv,
    }
}

fn merge_err(path: &Path, problem: MergeProblem) -> BatchError {
    BatchError::Merge {
        path: path.display().to_string(),
        problem,
    }
}

/// Read and merge shard files.
///
/// # Errors
///
/// [`BatchError::Merge`] naming the file: a missing or unreadable
/// manifest, manifests that disagree (scenario hash, filter, seeds, shard
/// count, columns), a shard given twice or missing, rows that are not the
/// shard's seeds, a field that does not parse.
///
/// # Example
///
/// ```
/// use wmr_batch::shard::{Shard, merge, run_shard};
/// use wmr_scenario::{Estimator, Scenario, monte_carlo};
/// let sc = Scenario::builtin("paper-line")?;
/// let dir = std::env::temp_dir().join(format!("wmr-shard-doc-{}", std::process::id()));
/// let files: Vec<_> = (0..2).map(|i| dir.join(format!("s{i}.csv"))).collect();
/// for (i, f) in files.iter().enumerate() {
///     run_shard(&sc, Estimator::Ukf, 0, 4, Shard { index: i, count: 2 }, 0, f, &|| {})?;
/// }
/// let whole = monte_carlo(&sc, Estimator::Ukf, 0, 4, 0, &|| {})?;
/// assert_eq!(merge(&files)?.summaries(), whole.summaries());
/// # std::fs::remove_dir_all(&dir).unwrap();
/// # Ok::<(), wmr_batch::BatchError>(())
/// ```
pub fn merge(paths: &[PathBuf]) -> Result<Merged, BatchError> {
    let first_path = paths
        .first()
        .ok_or_else(|| merge_err(Path::new("(none)"), MergeProblem::NoFiles))?;
    let mut manifests = read_manifests(paths)?;
    let base = manifests[0].1.clone();
    check_runs(base.runs, base.first_seed)
        .map_err(|e| merge_err(first_path, MergeProblem::Runs(Box::new(e))))?;
    if base.columns != columns() {
        return Err(merge_err(first_path, MergeProblem::ForeignColumns));
    }
    check_shards(first_path, &base, &manifests)?;
    let n = base.runs;
    let mut merged = Merged {
        manifest: base.clone(),
        seeds: Vec::with_capacity(n),
        collided: vec![false; n],
        values: vec![vec![0.0; n]; SUMMARISED.len()],
    };
    manifests.sort_by_key(|(_, m)| m.shard.index);
    for (p, m) in &manifests {
        read_shard(p, m, &mut merged)?;
    }
    Ok(merged)
}

fn read_manifests(paths: &[PathBuf]) -> Result<Vec<(PathBuf, Manifest)>, BatchError> {
    let mut manifests: Vec<(PathBuf, Manifest)> = Vec::with_capacity(paths.len());
    for p in paths {
        let mp = manifest_path(p);
        let bytes = std::fs::read(&mp).map_err(|e| {
            let manifest = mp.display().to_string();
            merge_err(
                p,
                MergeProblem::ManifestUnreadable {
                    manifest,
                    cause: e.into(),
                },
            )
        })?;
        let m: Manifest = serde_json::from_slice(&bytes)
            .map_err(|_| merge_err(&mp, MergeProblem::NotAManifest))?;
        manifests.push((p.clone(), m));
    }
    Ok(manifests)
}

/// The manifests agree with the first one, and give every shard once.
fn check_shards(
    first_path: &Path,
    base: &Manifest,
    manifests: &[(PathBuf, Manifest)],
) -> Result<(), BatchError> {
    let mut seen = vec![false; base.shard.count];
    for (p, m) in manifests {
        let same = |what: &'static str, ok: bool| {
            if ok {
                Ok(())
            } else {
                let first = first_path.display().to_string();
                Err(merge_err(p, MergeProblem::Differs { what, first }))
            }
        };
        same("scenario (hash)", m.scenario_hash == base.scenario_hash)?;
        same("filter", m.filter == base.filter)?;
        same(
            "seeds (first_seed, runs)",
            (m.first_seed, m.runs) == (base.first_seed, base.runs),
        )?;
        same("shard count", m.shard.count == base.shard.count)?;
        same("columns", m.columns == base.columns)?;
        let (index, count) = (m.shard.index, m.shard.count);
        if index >= seen.len() {
            return Err(merge_err(p, MergeProblem::OutOfRange { index, count }));
        }
        if seen[index] {
            return Err(merge_err(p, MergeProblem::Twice { index, count }));
        }
        seen[index] = true;
    }
    if let Some(index) = seen.iter().position(|s| !s) {
        let count = base.shard.count;
        return Err(merge_err(
            first_path,
            MergeProblem::Missing { index, count },
        ));
    }
    Ok(())
}

/// One shard's CSV into `merged`, its seeds checked against its manifest.
fn read_shard(p: &Path, m: &Manifest, merged: &mut Merged) -> Result<(), BatchError> {
    let columns = &merged.manifest.columns;
    let first_seed = merged.manifest.first_seed;
    let mut r = csv::Reader::from_path(p).map_err(|e| merge_err(p, csv_problem(e)))?;
    let want = m.shard.seeds(m.first_seed, m.runs);
    let mut expect = want.clone();
    for rec in r.records() {
        let rec = rec.map_err(|e| merge_err(p, csv_problem(e)))?;
        let line = rec.position().map_or(0, |q| q.line());
        let at = |problem: RowProblem| merge_err(p, MergeProblem::Line { line, problem });
        if rec.len() != columns.len() {
            let (got, expected) = (rec.len(), columns.len());
            return Err(at(RowProblem::FieldCount { got, expected }));
        }
        let seed: u64 = rec[0].parse().map_err(|_| at(RowProblem::BadSeed))?;
        if Some(seed) != expect.next() {
            let (index, count) = (m.shard.index, m.shard.count);
            let seeds = (want.start, want.end);
            return Err(at(RowProblem::SeedOrder {
                seed,
                index,
                count,
                seeds,
            }));
        }
        let j = (seed - first_seed) as usize;
        merged.seeds.push(seed);
        merged.collided[j] = rec[1].parse().map_err(|_| at(RowProblem::BadCollided))?;
        for (k, v) in merged.values.iter_mut().enumerate() {
            v[j] = rec[k + 2].parse().map_err(|_| {
                let column = columns[k + 2].clone();
                at(RowProblem::BadValue { column })
            })?;
        }
    }
    if let Some(next) = expect.next() {
        return Err(merge_err(p, MergeProblem::EndsEarly { next }));
    }
    Ok(())
}

/// Run shard `shard` of the `runs` seeds from `first` and write it to
/// `path` (CSV and manifest); returns the shard's Monte Carlo.
///
/// # Errors
///
/// As [`monte_carlo`](wmr_scenario::monte_carlo), [`write_shard`].
#[allow(clippy::too_many_arguments)]
pub fn run_shard(
    sc: &Scenario,
    kind: Estimator,
    first: u64,
    runs: usize,
    shard: Shard,
    threads: usize,
    path: &Path,
    progress: &(dyn Fn() + Sync),
) -> Result<MonteCarlo, BatchError> {
    check_runs(runs, first)?;
    let seeds = shard.seeds(first, runs);
    let n = (seeds.end - seeds.start) as usize;
    let mc = if n == 0 {
        MonteCarlo {
            filter: kind.name().to_string(),
            seeds: Vec::new(),
            runs: Vec::new(),
        }
    } else {
        wmr_scenario::monte_carlo(sc, kind, seeds.start, n, threads, progress)?
    };
    let manifest = Manifest {
        generator: GENERATOR.to_string(),
        scenario: sc.name.clone(),
        scenario_hash: scenario_hash(sc)?,
        filter: kind.name().to_string(),
        first_seed: first,
        runs,
        shard,
        columns: columns(),
    };
    write_shard(path, &mc, &manifest)?;
    Ok(mc)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn bad_shards_and_missing_manifests_are_typed() {
        for text in ["4/4", "1", "a/2", "0/0"] {
            assert_eq!(
                Shard::parse(text),
                Err(BatchError::Invalid {
                    field: "--shard".into(),
                    problem: SweepProblem::BadShard
                }),
                "{text}"
            );
        }
        assert!(matches!(
            merge(&[]),
            Err(BatchError::Merge {
                problem: MergeProblem::NoFiles,
                ..
            })
        ));
        let nowhere = std::env::temp_dir().join(format!("wmr-no-shard-{}.csv", std::process::id()));
        match merge(&[nowhere]) {
            Err(BatchError::Merge {
                problem: MergeProblem::ManifestUnreadable { cause, .. },
                ..
            }) => assert_eq!(cause.kind, std::io::ErrorKind::NotFound),
            other => panic!("{other:?}"),
        }
    }
}
