//! Where the workspace is.

use std::path::{Path, PathBuf};

/// The workspace root (the parent of this crate's manifest directory).
pub fn project_root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .ancestors()
        .nth(1)
        .map(Path::to_path_buf)
        .unwrap_or_else(|| PathBuf::from("."))
}

/// The files whose committed text differs from `files` (or is missing).
pub fn stale(files: &[(PathBuf, String)]) -> Vec<String> {
    files
        .iter()
        .filter(|(p, text)| std::fs::read_to_string(p).map_or(true, |old| old != *text))
        .map(|(p, _)| p.display().to_string())
        .collect()
}
