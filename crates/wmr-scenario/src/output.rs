//! Writing results: CSV logs, JSON metrics, and atomic output directories.

use std::fs;
use std::path::{Path, PathBuf};

use crate::error::ScenarioError;
use crate::sim::LogRow;

fn io(path: &Path, e: impl std::fmt::Display) -> ScenarioError {
    ScenarioError::Io {
        path: path.display().to_string(),
        message: e.to_string(),
    }
}

fn unique_suffix() -> String {
    let nanos = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map_or(0, |d| d.as_nanos());
    format!("{}-{nanos}", std::process::id())
}

/// Write `bytes` to `path` atomically: a temporary file in the same
/// directory, then a rename over the target.
///
/// # Errors
///
/// [`ScenarioError::Io`].
pub fn write_atomic(path: &Path, bytes: &[u8]) -> Result<(), ScenarioError> {
    let dir = path
        .parent()
        .filter(|p| !p.as_os_str().is_empty())
        .unwrap_or(Path::new("."));
    fs::create_dir_all(dir).map_err(|e| io(dir, e))?;
    let name = path
        .file_name()
        .map_or_else(|| "out".into(), |n| n.to_string_lossy().into_owned());
    let tmp = dir.join(format!(".{name}.tmp-{}", unique_suffix()));
    fs::write(&tmp, bytes).map_err(|e| io(&tmp, e))?;
    fs::rename(&tmp, path).map_err(|e| {
        let _ = fs::remove_file(&tmp);
        io(path, e)
    })
}

/// The CSV text of a log (one header row, one row per step).
///
/// # Errors
///
/// [`ScenarioError::Io`] if serialisation fails.
pub fn log_csv(rows: &[LogRow]) -> Result<Vec<u8>, ScenarioError> {
    let mut w = csv::Writer::from_writer(Vec::new());
    for r in rows {
        w.serialize(r).map_err(|e| io(Path::new("log.csv"), e))?;
    }
    w.into_inner().map_err(|e| io(Path::new("log.csv"), e))
}

/// Build an output directory atomically: `fill` writes into a fresh
/// temporary directory next to `out`; only if it succeeds does that
/// directory replace `out`. On failure nothing that looks like a result is
/// left behind.
///
/// # Errors
///
/// [`ScenarioError::Io`] or whatever `fill` returns.
pub fn build_dir_atomically<F>(out: &Path, fill: F) -> Result<(), ScenarioError>
where
    F: FnOnce(&Path) -> Result<(), ScenarioError>,
{
    let parent = out
        .parent()
        .filter(|p| !p.as_os_str().is_empty())
        .unwrap_or(Path::new("."));
    fs::create_dir_all(parent).map_err(|e| io(parent, e))?;
    let name = out
        .file_name()
        .map_or_else(|| "out".into(), |n| n.to_string_lossy().into_owned());
    let tmp: PathBuf = parent.join(format!(".{name}.partial-{}", unique_suffix()));
    fs::create_dir_all(&tmp).map_err(|e| io(&tmp, e))?;
    if let Err(e) = fill(&tmp) {
        let _ = fs::remove_dir_all(&tmp);
        return Err(e);
    }
    let old = parent.join(format!(".{name}.old-{}", unique_suffix()));
    let had_old = out.exists();
    if had_old {
        fs::rename(out, &old).map_err(|e| {
            let _ = fs::remove_dir_all(&tmp);
            io(out, e)
        })?;
    }
    if let Err(e) = fs::rename(&tmp, out) {
        if had_old {
            let _ = fs::rename(&old, out);
        }
        let _ = fs::remove_dir_all(&tmp);
        return Err(io(out, e));
    }
    if had_old {
        let _ = fs::remove_dir_all(&old);
    }
    Ok(())
}
