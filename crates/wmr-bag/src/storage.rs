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

/// Whether a record's `strings` string or byte fields (each a `u32`
/// length, then that many bytes), after `fixed` leading bytes, fit in its
/// body. The `mcap` crate allocates a string's length
/// before it checks it, so a corrupt length is caught here first.
fn fits(body: &[u8], fixed: usize, strings: usize) -> bool {
    let mut at = fixed;
    for _ in 0..strings {
        let Some(len) = body.get(at..at + 4) else {
            return false;
        };
        let len = u32::from_le_bytes([len[0], len[1], len[2], len[3]]) as usize;
        at += 4;
        if len > body.len().saturating_sub(at) {
            return false;
        }
        at += len;
    }
    true
}

/// A channel record: its two strings, then its metadata map's byte length
/// and `u32`-length-prefixed keys and values within it.
fn channel_fits(body: &[u8]) -> bool {
    if !fits(body, 4, 2) {
        return false;
    }
    let mut at = 4;
    for _ in 0..2 {
        at += 4 + u32::from_le_bytes([body[at], body[at + 1], body[at + 2], body[at + 3]]) as usize;
    }
    let Some(map_len) = body.get(at..at + 4) else {
        return false;
    };
    let map_len = u32::from_le_bytes([map_len[0], map_len[1], map_len[2], map_len[3]]) as usize;
    let map = &body[at + 4..];
    if map_len > map.len() {
        return false;
    }
    let map = &map[..map_len];
    let mut k = 0;
    while k < map.len() {
        if !fits(&map[k..], 0, 2) {
            return false;
        }
        for _ in 0..2 {
            k += 4 + u32::from_le_bytes([map[k], map[k + 1], map[k + 2], map[k + 3]]) as usize;
        }
    }
    true
}

/// One step of MCAP's linear reader (chunks decompressed) over `rest`:
/// a record's opcode and body, `Ok(None)` at the end.
fn next_record(
    reader: &mut mcap::sans_io::LinearReader,
    rest: &mut &[u8],
) -> Result<Option<(u8, Vec<u8>)>, String> {
    use mcap::sans_io::LinearReadEvent;
    loop {
        // mcap 0.26 panics on some malformed chunk records (an index past
        // a record's end) instead of returning an error: that is a corrupt
        // file, not a crash. Only the reader's own step is guarded.
        let step =
            std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| match reader.next_event() {
                None => Ok(None),
                Some(Err(e)) => Err(e.to_string()),
                Some(Ok(LinearReadEvent::ReadRequest(need))) => {
                    let n = need.min(rest.len());
                    reader.insert(n).copy_from_slice(&rest[..n]);
                    reader.notify_read(n);
                    *rest = &rest[n..];
                    Ok(Some(None))
                }
                Some(Ok(LinearReadEvent::Record { data, opcode })) => {
                    Ok(Some(Some((opcode, data.to_vec()))))
                }
            }));
        match step {
            Err(_) => return Err("a malformed record (the MCAP reader failed on it)".into()),
            Ok(Err(e)) => return Err(e),
            Ok(Ok(None)) => return Ok(None),
            Ok(Ok(Some(None))) => {}
            Ok(Ok(Some(Some(r)))) => return Ok(Some(r)),
        }
    }
}

/// An MCAP file's schemas and channels so far.
#[derive(Default)]
struct McapIds {
    /// Schema id → (name, text).
    schemas: std::collections::BTreeMap<u16, (String, Vec<u8>)>,
    /// Channel id → (topic, schema id).
    channels: std::collections::BTreeMap<u16, (String, u16)>,
}

impl McapIds {
    /// Take in one parsed record; a message goes to `f`.
    fn record(
        &mut self,
        record: mcap::records::Record<'_>,
        topics: &mut Topics,
        f: &mut dyn FnMut(Raw<'_>) -> Result<(), BagError>,
    ) -> Result<(), Result<BagError, String>> {
        use mcap::records::Record;
        match record {
            Record::Schema { header, data } => {
                self.schemas
                    .insert(header.id, (header.name, data.into_owned()));
            }
            Record::Channel(c) => {
                let type_name = self.schemas.get(&c.schema_id).map_or("", |s| s.0.as_str());
                note(topics, &c.topic, type_name);
                self.channels.insert(c.id, (c.topic, c.schema_id));
            }
            Record::Message { header, data } => {
                let Some((topic, sid)) = self.channels.get(&header.channel_id) else {
                    let id = header.channel_id;
                    return Err(Err(format!(
                        "a message on channel {id}, which is not defined"
                    )));
                };
                let schema = self.schemas.get(sid);
                let type_name = schema.map_or("", |s| s.0.as_str());
                f(Raw {
                    topic,
                    type_name,
                    schema: schema.map(|s| &s.1[..]),
                    log_time: header.log_time,
                    data: &data,
                })
                .map_err(Ok)?;
            }
            _ => {}
        }
        Ok(())
    }
}

/// The records a log needs, from MCAP's linear reader (chunks
/// decompressed): schemas, channels and messages. Index, attachment,
/// metadata and statistics records are skipped unparsed.
fn read_mcap(
    path: &Path,
    topics: &mut Topics,
    f: &mut dyn FnMut(Raw<'_>) -> Result<(), BagError>,
) -> Result<(), BagError> {
    use mcap::records::op;
    let buf = std::fs::read(path).map_err(io(path))?;
    let corrupt = |detail: String| BagError::Corrupt {
        path: path.to_path_buf(),
        detail,
    };
    let options = mcap::sans_io::LinearReaderOptions::default().with_record_length_limit(buf.len());
    let mut reader = mcap::sans_io::LinearReader::new_with_options(options);
    let mut rest = &buf[..];
    let mut ids = McapIds::default();
    while let Some((opcode, body)) = next_record(&mut reader, &mut rest).map_err(corrupt)? {
        let ok = match opcode {
            op::SCHEMA => fits(&body, 2, 3),
            op::CHANNEL => channel_fits(&body),
            op::MESSAGE => body.len() >= 22,
            _ => continue,
        };
        if !ok {
            return Err(corrupt(format!(
                "record {opcode:#04x}: a length past its end"
            )));
        }
        let record = mcap::parse_record(opcode, &body).map_err(|e| corrupt(e.to_string()))?;
        ids.record(record, topics, f)
            .map_err(|e| e.unwrap_or_else(corrupt))?;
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
