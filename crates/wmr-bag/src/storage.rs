//! The two rosbag2 storages, read message by message: MCAP (uncompressed,
//! zstd- or lz4-chunked; the `mcap` crate) and sqlite3 (`rusqlite`, with
//! SQLite bundled).

use std::path::{Path, PathBuf};

use crate::error::BagError;

/// The largest bag file read (256 MiB): a file is read whole, and a robot
/// log of [`MAX_LOG_ROWS`](wmr_logs::robotlog::MAX_LOG_ROWS) rows is a few
/// tens of MB of messages.
pub const MAX_BAG_BYTES: u64 = 256 << 20;

/// One message as stored.
#[derive(Clone, Copy, Debug)]
pub struct Raw<'a> {
    /// Its topic.
    pub topic: &'a str,
    /// Its type (`pkg/msg/Type`).
    pub type_name: &'a str,
    /// The schema's text, where the storage keeps one (MCAP's `ros2msg`).
    pub schema: Option<&'a [u8]>,
    /// The time the recorder received it (ns since the epoch).
    pub log_time: u64,
    /// The CDR bytes.
    pub data: &'a [u8],
}

/// A bag's topics and their types, in the order first seen.
pub type Topics = Vec<(String, String)>;

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Format {
    Mcap,
    Sqlite,
}

fn io(path: &Path) -> impl Fn(std::io::Error) -> BagError + '_ {
    move |cause| BagError::Io {
        path: path.to_path_buf(),
        cause,
    }
}

fn format_of(path: &Path) -> Result<Format, BagError> {
    let mut head = [0u8; 16];
    let n = {
        use std::io::Read;
        let mut f = std::fs::File::open(path).map_err(io(path))?;
        f.read(&mut head).map_err(io(path))?
    };
    if head[..n].starts_with(b"\x89MCAP") {
        Ok(Format::Mcap)
    } else if head[..n].starts_with(b"SQLite format 3\0") {
        Ok(Format::Sqlite)
    } else {
        match path.extension().and_then(|e| e.to_str()) {
            Some("mcap") | Some("db3") => Err(BagError::Corrupt {
                path: path.to_path_buf(),
                detail: "it does not start as an MCAP or SQLite file does".into(),
            }),
            _ => Err(BagError::NotABag {
                path: path.to_path_buf(),
            }),
        }
    }
}

/// The storage files of a bag: a folder's `.mcap` and `.db3` files in name
/// order (a split bag), or the file itself.
pub fn files(bag: &Path) -> Result<Vec<PathBuf>, BagError> {
    if !bag.is_dir() {
        if !bag.exists() {
            return Err(io(bag)(std::io::ErrorKind::NotFound.into()));
        }
        return Ok(vec![bag.to_path_buf()]);
    }
    let mut out: Vec<PathBuf> = std::fs::read_dir(bag)
        .map_err(io(bag))?
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| matches!(p.extension().and_then(|e| e.to_str()), Some("mcap" | "db3")))
        .collect();
    out.sort();
    if out.is_empty() {
        return Err(BagError::NotABag {
            path: bag.to_path_buf(),
        });
    }
    Ok(out)
}

/// Hand every message of the bag to `f`, file by file in storage order;
/// returns the bag's topics.
///
/// # Errors
///
/// [`BagError::Io`], [`BagError::NotABag`], [`BagError::TooLarge`],
/// [`BagError::Corrupt`]; and whatever `f` returns.
pub fn for_each(
    bag: &Path,
    f: &mut dyn FnMut(Raw<'_>) -> Result<(), BagError>,
) -> Result<Topics, BagError> {
    let mut topics = Topics::new();
    for file in files(bag)? {
        let bytes = std::fs::metadata(&file).map_err(io(&file))?.len();
        if bytes > MAX_BAG_BYTES {
            return Err(BagError::TooLarge {
                path: file,
                bytes,
                limit: MAX_BAG_BYTES,
            });
        }
        match format_of(&file)? {
            Format::Mcap => read_mcap(&file, &mut topics, f)?,
            Format::Sqlite => read_sqlite(&file, &mut topics, f)?,
        }
    }
    Ok(topics)
}

fn note(topics: &mut Topics, topic: &str, type_name: &str) {
    if !topics.iter().any(|(t, _)| t == topic) {
        topics.push((topic.to_string(), type_name.to_string()));
    }
}

fn read_mcap(
    path: &Path,
    topics: &mut Topics,
    f: &mut dyn FnMut(Raw<'_>) -> Result<(), BagError>,
) -> Result<(), BagError> {
    let buf = std::fs::read(path).map_err(io(path))?;
    let corrupt = |e: mcap::McapError| BagError::Corrupt {
        path: path.to_path_buf(),
        detail: e.to_string(),
    };
    for m in mcap::MessageStream::new(&buf).map_err(corrupt)? {
        let m = m.map_err(corrupt)?;
        let schema = m.channel.schema.as_deref();
        let type_name = schema.map_or("", |s| s.name.as_str());
        note(topics, &m.channel.topic, type_name);
        f(Raw {
            topic: &m.channel.topic,
            type_name,
            schema: schema.map(|s| &s.data[..]),
            log_time: m.log_time,
            data: &m.data,
        })?;
    }
    Ok(())
}

fn read_sqlite(
    path: &Path,
    topics: &mut Topics,
    f: &mut dyn FnMut(Raw<'_>) -> Result<(), BagError>,
) -> Result<(), BagError> {
    use rusqlite::{Connection, OpenFlags};
    let corrupt = |e: rusqlite::Error| BagError::Corrupt {
        path: path.to_path_buf(),
        detail: e.to_string(),
    };
    let flags = OpenFlags::SQLITE_OPEN_READ_ONLY | OpenFlags::SQLITE_OPEN_NO_MUTEX;
    let db = Connection::open_with_flags(path, flags).map_err(corrupt)?;
    let mut names = db
        .prepare("SELECT id, name, type FROM topics ORDER BY id")
        .map_err(corrupt)?;
    let rows = names
        .query_map([], |r| {
            Ok((
                r.get::<_, i64>(0)?,
                r.get::<_, String>(1)?,
                r.get::<_, String>(2)?,
            ))
        })
        .map_err(corrupt)?;
    let mut by_id = Vec::new();
    for r in rows {
        let (id, name, ty) = r.map_err(corrupt)?;
        note(topics, &name, &ty);
        by_id.push((id, name, ty));
    }
    let mut q = db
        .prepare("SELECT topic_id, timestamp, data FROM messages ORDER BY timestamp, id")
        .map_err(corrupt)?;
    let mut rows = q.query([]).map_err(corrupt)?;
    while let Some(row) = rows.next().map_err(corrupt)? {
        let id: i64 = row.get(0).map_err(corrupt)?;
        let time: i64 = row.get(1).map_err(corrupt)?;
        let data = row
            .get_ref(2)
            .map_err(corrupt)?
            .as_blob()
            .map_err(|e| BagError::Corrupt {
                path: path.to_path_buf(),
                detail: e.to_string(),
            })?;
        let Some((_, name, ty)) = by_id.iter().find(|(i, _, _)| *i == id) else {
            return Err(BagError::Corrupt {
                path: path.to_path_buf(),
                detail: format!("a message of topic id {id}, which the topics table lacks"),
            });
        };
        f(Raw {
            topic: name,
            type_name: ty,
            schema: None,
            log_time: u64::try_from(time).unwrap_or(0),
            data,
        })?;
    }
    Ok(())
}
