//! Writing results: CSV logs, JSON metrics, and atomic output directories
//! that never replace what `wmr` did not write.

use std::fs;
use std::path::{Path, PathBuf};

use crate::error::{IoCause, ScenarioError};
use crate::runlog::LogRow;

fn io(path: &Path, e: impl Into<IoCause>) -> ScenarioError {
    ScenarioError::io(path, e)
}

fn unique_suffix() -> String {
    let nanos = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map_or(0, |d| d.as_nanos());
    format!("{}-{nanos}", std::process::id())
}

/// The file that marks a directory as written by `wmr` (so a later run may
/// replace it).
pub const MANIFEST: &str = "wmr-manifest.json";

/// The `generator` value of a manifest and of `wmr mc --json` files.
pub const GENERATOR: &str = concat!("wmr-scenario ", env!("CARGO_PKG_VERSION"));

/// What may be replaced at an output path that already exists.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum Overwrite {
    /// Only what `wmr` wrote: a directory with its [`MANIFEST`], an empty
    /// directory, or a file whose JSON says `"generator": "wmr…"`. The
    /// default.
    #[default]
    OwnOnly,
    /// Anything of the same kind (`--force`): a directory by a directory, a
    /// file by a file. A file is never replaced by a directory, nor a
    /// directory by a file.
    Force,
}

/// The first line of a text file (a TOML fragment) that `wmr` wrote.
pub const TEXT_MARK: &str = "# generator: wmr";

/// The magic bytes that open an MCAP file.
const MCAP_MAGIC: &[u8] = b"\x89MCAP0\r\n";

fn generated_by_wmr(bytes: &[u8]) -> bool {
    if bytes.starts_with(TEXT_MARK.as_bytes()) {
        return true;
    }
    if bytes.starts_with(MCAP_MAGIC) {
        // The header record names the library that wrote the file.
        let head = &bytes[..bytes.len().min(256)];
        return head
            .windows(GENERATOR.len())
            .any(|w| w == GENERATOR.as_bytes());
    }
    serde_json::from_slice::<serde_json::Value>(bytes).is_ok_and(|v| {
        v.get("generator")
            .and_then(|g| g.as_str())
            .is_some_and(|g| g.starts_with("wmr"))
    })
}

/// Check that a directory may be written at `out`.
///
/// # Errors
///
/// [`ScenarioError::WouldOverwrite`] if `out` is a file (always), or a
/// non-empty directory without [`MANIFEST`] (unless [`Overwrite::Force`]).
pub fn check_dir_target(out: &Path, overwrite: Overwrite) -> Result<(), ScenarioError> {
    let refuse = |reason| ScenarioError::WouldOverwrite {
        path: out.display().to_string(),
        reason,
    };
    let Ok(meta) = fs::symlink_metadata(out) else {
        return Ok(()); // nothing there
    };
    if !meta.is_dir() {
        return Err(refuse(
            "it is a file (or a link), and an output directory never replaces a file; choose another --out",
        ));
    }
    let own = out.join(MANIFEST).is_file();
    let empty = fs::read_dir(out).map_err(|e| io(out, e))?.next().is_none();
    if own || empty || overwrite == Overwrite::Force {
        return Ok(());
    }
    Err(refuse(
        "it is a directory that wmr did not write (no wmr-manifest.json); choose another --out, or pass --force to replace it",
    ))
}

/// Check that a file may be written at `path`.
///
/// # Errors
///
/// [`ScenarioError::WouldOverwrite`] if `path` is a directory (always), or
/// a file that `wmr` did not write (unless [`Overwrite::Force`]).
pub fn check_file_target(path: &Path, overwrite: Overwrite) -> Result<(), ScenarioError> {
    let refuse = |reason| ScenarioError::WouldOverwrite {
        path: path.display().to_string(),
        reason,
    };
    let Ok(meta) = fs::symlink_metadata(path) else {
        return Ok(());
    };
    if meta.is_dir() {
        return Err(refuse("it is a directory, which a file never replaces"));
    }
    if overwrite == Overwrite::Force {
        return Ok(());
    }
    let bytes = fs::read(path).map_err(|e| io(path, e))?;
    if generated_by_wmr(&bytes) {
        return Ok(());
    }
    Err(refuse(
        "it is a file that wmr did not write; choose another path, or pass --force to replace it",
    ))
}

/// Write `bytes` to `path` atomically: a temporary file in the same
/// directory, then a rename over the target.
///
/// # Errors
///
/// [`ScenarioError::Io`].
pub fn write_atomic(path: &Path, bytes: &[u8]) -> Result<(), ScenarioError> {
    stream_atomic(path, |w, tmp| {
        std::io::Write::write_all(w, bytes).map_err(|e| io(tmp, e))
    })
}

/// Stream a file to `path` atomically: `write` fills a buffered temporary
/// file in the same directory, which is synced and then renamed over
/// `path`; on failure the temporary file is removed and `path` untouched.
fn stream_atomic<W, E>(path: &Path, write: W) -> Result<(), E>
where
    W: FnOnce(&mut std::io::BufWriter<fs::File>, &Path) -> Result<(), E>,
    E: From<ScenarioError>,
{
    let dir = path
        .parent()
        .filter(|p| !p.as_os_str().is_empty())
        .unwrap_or(Path::new("."));
    fs::create_dir_all(dir).map_err(|e| io(dir, e))?;
    let name = path
        .file_name()
        .map_or_else(|| "out".into(), |n| n.to_string_lossy().into_owned());
    let tmp = dir.join(format!(".{name}.tmp-{}", unique_suffix()));
    let fill = || -> Result<(), E> {
        let file = fs::File::create(&tmp).map_err(|e| io(&tmp, e))?;
        let mut w = std::io::BufWriter::new(file);
        write(&mut w, &tmp)?;
        let file = w.into_inner().map_err(|e| io(&tmp, e.error()))?;
        Ok(file.sync_all().map_err(|e| io(&tmp, e))?)
    };
    let renamed = |()| fs::rename(&tmp, path).map_err(|e| io(path, e).into());
    if let Err(e) = fill().and_then(renamed) {
        let _ = fs::remove_file(&tmp);
        return Err(e);
    }
    Ok(())
}

/// Stream any file to `path` atomically: `write` fills a buffered (and
/// seekable) temporary file in the same directory, which is synced and
/// renamed over `path`; on failure `path` is untouched.
///
/// # Errors
///
/// [`ScenarioError::Io`], or `write`'s error.
pub fn stream_file_atomic<W, E>(path: &Path, write: W) -> Result<(), E>
where
    W: FnOnce(&mut std::io::BufWriter<fs::File>) -> Result<(), E>,
    E: From<ScenarioError>,
{
    stream_atomic(path, |w, _| write(w))
}

/// Write a log as CSV to `path` atomically, streaming the rows to a
/// temporary file (the text is never held in memory whole).
///
/// # Errors
///
/// [`ScenarioError::Io`].
pub fn write_log_csv(path: &Path, rows: &[LogRow]) -> Result<(), ScenarioError> {
    stream_atomic(path, |w, tmp| {
        let mut c = csv::Writer::from_writer(w);
        for r in rows {
            c.serialize(r).map_err(|e| io(tmp, e))?;
        }
        c.flush().map_err(|e| io(tmp, e))
    })
}

/// Stream a CSV to `path` atomically: `fill` writes the records.
///
/// # Errors
///
/// [`ScenarioError::Io`].
pub fn stream_csv_atomic<F>(path: &Path, fill: F) -> Result<(), ScenarioError>
where
    F: FnOnce(&mut csv::Writer<&mut std::io::BufWriter<fs::File>>) -> Result<(), csv::Error>,
{
    stream_atomic(path, |w, tmp| {
        let mut c = csv::Writer::from_writer(w);
        fill(&mut c).map_err(|e| io(tmp, e))?;
        c.flush().map_err(|e| io(tmp, e))
    })
}

/// Write `value` as pretty JSON to `path` atomically, streamed to a
/// temporary file.
///
/// # Errors
///
/// [`ScenarioError::Io`].
pub fn write_json_atomic<T: serde::Serialize>(path: &Path, value: &T) -> Result<(), ScenarioError> {
    stream_atomic(path, |w, tmp| {
        serde_json::to_writer_pretty(w, value).map_err(|e| io(tmp, e))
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
    w.into_inner()
        .map_err(|e| io(Path::new("log.csv"), e.error()))
}

/// Build an output directory atomically: `fill` writes into a fresh
/// temporary directory next to `out`, with a [`MANIFEST`]; only if it
/// succeeds does that directory replace `out`. On failure nothing that looks
/// like a result is left behind, and `out` is untouched.
///
/// `out` must be new, empty, or written by `wmr` before
/// ([`check_dir_target`]; with [`Overwrite::Force`], any directory).
///
/// # Errors
///
/// [`ScenarioError::WouldOverwrite`], [`ScenarioError::Io`] or whatever
/// `fill` returns.
///
/// # Example
///
/// ```
/// use wmr_scenario::output::{Overwrite, build_dir_atomically, write_atomic};
/// let base = std::env::temp_dir().join(format!("wmr-doc-{}", std::process::id()));
/// let mine = base.join("scenario.toml");
/// write_atomic(&mine, b"name = \"mine\"")?;
/// // A user's file is never replaced by an output directory ...
/// let nothing = |_: &std::path::Path| Ok::<(), wmr_scenario::ScenarioError>(());
/// assert!(build_dir_atomically(&mine, Overwrite::Force, nothing).is_err());
/// assert_eq!(std::fs::read(&mine).unwrap(), b"name = \"mine\"");
/// // ... but a directory wmr wrote may be written again.
/// let out = base.join("out");
/// build_dir_atomically(&out, Overwrite::OwnOnly, |d| write_atomic(&d.join("a"), b"1"))?;
/// build_dir_atomically(&out, Overwrite::OwnOnly, |d| write_atomic(&d.join("a"), b"2"))?;
/// assert_eq!(std::fs::read(out.join("a")).unwrap(), b"2");
/// # std::fs::remove_dir_all(&base).unwrap();
/// # Ok::<(), wmr_scenario::ScenarioError>(())
/// ```
pub fn build_dir_atomically<F, E>(out: &Path, overwrite: Overwrite, fill: F) -> Result<(), E>
where
    F: FnOnce(&Path) -> Result<(), E>,
    E: From<ScenarioError>,
{
    check_dir_target(out, overwrite)?;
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
    let manifest = serde_json::json!({
        "generator": GENERATOR,
        "note": "written by wmr; a later wmr run may replace this directory",
    });
    let filled = fill(&tmp).and_then(|()| {
        let bytes = serde_json::to_vec_pretty(&manifest).map_err(|e| io(&tmp.join(MANIFEST), e))?;
        Ok(write_atomic(&tmp.join(MANIFEST), &bytes)?)
    });
    if let Err(e) = filled {
        let _ = fs::remove_dir_all(&tmp);
        return Err(e);
    }
    let old = parent.join(format!(".{name}.old-{}", unique_suffix()));
    let had_old = out.exists();
    if had_old && let Err(e) = fs::rename(out, &old) {
        let _ = fs::remove_dir_all(&tmp);
        return Err(io(out, e).into());
    }
    if let Err(e) = fs::rename(&tmp, out) {
        if had_old {
            let _ = fs::rename(&old, out);
        }
        let _ = fs::remove_dir_all(&tmp);
        return Err(io(out, e).into());
    }
    if had_old {
        let _ = fs::remove_dir_all(&old);
    }
    Ok(())
}
