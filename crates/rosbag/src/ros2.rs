//! ROS 2 bags in sqlite3 storage (rosbag2_storage_default_plugins): a folder
//! with `metadata.yaml` and `.db3` files, each with a `topics` table (`id`,
//! `name`, `type`, `serialization_format`), a `messages` table (`topic_id`,
//! `timestamp` in ns, `data`: the CDR message) and, since Iron, a
//! `message_definitions` table (`topic_type`, `encoding`,
//! `encoded_message_definition`).

#[cfg(feature = "sqlite")]
use std::collections::HashMap;
use std::path::{Path, PathBuf};

#[cfg(feature = "sqlite")]
use crate::bag::Connection;
use crate::bag::{OnMessage, ScanEnd};
use crate::error::BagError;
#[cfg(feature = "sqlite")]
use crate::wire::Encoding;

/// The `compression_format` of a rosbag2 `metadata.yaml`, when it names one
/// (rosbag2 compresses whole files or single messages with zstd).
fn metadata_compression(folder: &Path) -> Option<String> {
    let text = std::fs::read_to_string(folder.join("metadata.yaml")).ok()?;
    text.lines().find_map(|l| {
        let v = l.trim().strip_prefix("compression_format:")?.trim();
        let v = v.trim_matches(|c| c == '\'' || c == '"');
        (!v.is_empty()).then(|| v.to_string())
    })
}

/// Where a sqlite3 file is cut short: its header's page size (bytes 16-17,
/// big-endian; 1 means 65536) times its page count (bytes 28-31, valid when
/// the change counter at 24 equals the version-valid-for number at 92; see
/// sqlite.org/fileformat2.html, section 1.3) against the file's length.
/// `(file length, expected length)` when the file is shorter.
pub fn sqlite_truncation(path: &Path) -> Option<(u64, u64)> {
    use std::io::Read;
    let mut head = [0u8; 100];
    let mut f = std::fs::File::open(path).ok()?;
    f.read_exact(&mut head).ok()?;
    let len = f.metadata().ok()?.len();
    let be32 = |i: usize| u32::from_be_bytes([head[i], head[i + 1], head[i + 2], head[i + 3]]);
    let page = match u16::from_be_bytes([head[16], head[17]]) {
        1 => 65536u64,
        p => p as u64,
    };
    let pages = be32(28) as u64;
    if pages == 0 || be32(24) != be32(92) {
        return None;
    }
    let expected = page * pages;
    (len < expected).then_some((len, expected))
}

/// Scan a rosbag2 sqlite3 folder (or one `.db3` file). A `.db3` shorter
/// than its header says is read in row order up to the first page that is
/// not there: the messages before it are delivered (by timestamp, as
/// rosbag2 reads) and the scan ends with [`ScanEnd::cut`] at the file's
/// length.
#[cfg(feature = "sqlite")]
pub fn scan(
    path: &Path,
    files: &[PathBuf],
    on_message: &mut OnMessage<'_>,
) -> Result<ScanEnd, BagError> {
    if path.is_dir()
        && let Some(c) = metadata_compression(path)
    {
        return Err(BagError::Compression {
            file: path.join("metadata.yaml").display().to_string(),
            offset: 0,
            compression: c,
            supported: "uncompressed sqlite3 storage".into(),
            fix: "decompress the bag first (`ros2 bag convert` with compression_mode none)".into(),
        });
    }
    let mut end = ScanEnd::default();
    let mut by_topic: HashMap<String, usize> = HashMap::new();
    for f in files {
        let truncated = sqlite_truncation(f);
        let res = scan_db3(f, truncated.is_some(), &mut end, &mut by_topic, on_message);
        match (res, truncated) {
            (Ok(()), _) => {}
            (Err(BagError::Corrupt { message, .. }), Some((len, expected))) => {
                end.cut = Some(crate::bag::Cut {
                    offset: len,
                    what: format!(
                        "{}: the sqlite file ends at byte {len} but its header gives {expected} bytes; rows were read up to the first missing page ({message})",
                        f.display()
                    ),
                    chunk_messages: None,
                });
                break;
            }
            (Err(e), _) => return Err(e),
        }
    }
    Ok(end)
}

/// One `.db3` file of a scan, in time order (a `truncated` file: the rows
/// before its first missing page, sorted by time).
#[cfg(feature = "sqlite")]
fn scan_db3(
    f: &Path,
    truncated: bool,
    end: &mut ScanEnd,
    by_topic: &mut HashMap<String, usize>,
    on_message: &mut OnMessage<'_>,
) -> Result<(), BagError> {
    use rusqlite::{Connection as Db, OpenFlags};
    {
        let shown = f.display().to_string();
        let sql = |e: rusqlite::Error| BagError::Corrupt {
            file: shown.clone(),
            offset: 0,
            message: format!("sqlite: {e}"),
        };
        end.bytes += std::fs::metadata(f).map(|m| m.len()).unwrap_or(0);
        let db = Db::open_with_flags(f, OpenFlags::SQLITE_OPEN_READ_ONLY).map_err(sql)?;
        if truncated {
            // SQLite refuses a file shorter than its header's page count
            // unless the schema is "writable" (nothing is written: the
            // connection is read-only); the pages there are then readable.
            db.execute_batch("PRAGMA writable_schema = ON")
                .map_err(sql)?;
        }
        let mut defs: HashMap<String, String> = HashMap::new();
        let has_defs: bool = db
            .query_row(
                "SELECT count(*) FROM sqlite_master WHERE type = 'table' AND name = 'message_definitions'",
                [],
                |r| r.get::<_, i64>(0),
            )
            .map_err(sql)?
            > 0;
        if has_defs {
            let mut st = db
                .prepare("SELECT topic_type, encoding, encoded_message_definition FROM message_definitions")
                .map_err(sql)?;
            let rows = st
                .query_map([], |r| {
                    Ok((
                        r.get::<_, String>(0)?,
                        r.get::<_, String>(1)?,
                        r.get::<_, String>(2)?,
                    ))
                })
                .map_err(sql)?;
            for row in rows {
                let (t, enc, d) = row.map_err(sql)?;
                if enc == "ros2msg" && !d.trim().is_empty() {
                    defs.insert(t, d);
                }
            }
        }
        let mut local: HashMap<i64, usize> = HashMap::new();
        {
            let mut st = db
                .prepare("SELECT id, name, type, serialization_format FROM topics")
                .map_err(sql)?;
            let rows = st
                .query_map([], |r| {
                    Ok((
                        r.get::<_, i64>(0)?,
                        r.get::<_, String>(1)?,
                        r.get::<_, String>(2)?,
                        r.get::<_, String>(3)?,
                    ))
                })
                .map_err(sql)?;
            for row in rows {
                let (id, name, type_name, format) = row.map_err(sql)?;
                if format != "cdr" {
                    return Err(BagError::Corrupt {
                        file: shown.clone(),
                        offset: 0,
                        message: format!(
                            "topic '{name}' is serialized as '{format}'; only 'cdr' is read"
                        ),
                    });
                }
                let ci = *by_topic.entry(name.clone()).or_insert_with(|| {
                    end.connections.push(Connection {
                        topic: name,
                        definition: defs.get(&type_name).cloned(),
                        type_name,
                        encoding: Encoding::Cdr,
                    });
                    end.connections.len() - 1
                });
                local.insert(id, ci);
            }
        }
        let lookup = |tid: i64| -> Result<usize, BagError> {
            local.get(&tid).copied().ok_or_else(|| BagError::Corrupt {
                file: shown.clone(),
                offset: 0,
                message: format!("a message of topic id {tid}, which the topics table lacks"),
            })
        };
        if truncated {
            // A cut file: the rows up to the first missing page, in row
            // order (the timestamp index may sit in a missing page), then
            // delivered in rosbag2's reading order, by timestamp (ties by
            // id). They are held in memory: at most the file's size.
            let mut st = db
                .prepare("SELECT id, topic_id, timestamp, data FROM messages ORDER BY id")
                .map_err(sql)?;
            let mut rows = st.query([]).map_err(sql)?;
            let mut held: Vec<(i64, i64, usize, Vec<u8>)> = Vec::new();
            let mut stop = None;
            loop {
                let row = match rows.next() {
                    Ok(Some(row)) => row,
                    Ok(None) => break,
                    Err(e) => {
                        stop = Some(sql(e));
                        break;
                    }
                };
                let got = (|| -> Result<(i64, i64, i64, Vec<u8>), rusqlite::Error> {
                    let data = row.get_ref(3)?.as_blob()?.to_vec();
                    Ok((row.get(0)?, row.get(1)?, row.get(2)?, data))
                })();
                match got {
                    Ok((id, tid, t, data)) => held.push((t, id, lookup(tid)?, data)),
                    Err(e) => {
                        stop = Some(sql(e));
                        break;
                    }
                }
            }
            held.sort_by_key(|r| (r.0, r.1));
            for (t, _, ci, data) in &held {
                on_message(*ci, &end.connections[*ci], (*t).max(0) as u64, data)?;
            }
            if let Some(e) = stop {
                return Err(e);
            }
        } else {
            let mut st = db
                .prepare("SELECT topic_id, timestamp, data FROM messages ORDER BY timestamp, id")
                .map_err(sql)?;
            let mut rows = st.query([]).map_err(sql)?;
            while let Some(row) = rows.next().map_err(sql)? {
                let tid: i64 = row.get(0).map_err(sql)?;
                let t: i64 = row.get(1).map_err(sql)?;
                let data = row
                    .get_ref(2)
                    .map_err(sql)?
                    .as_blob()
                    .map_err(|e| sql(e.into()))?;
                let ci = lookup(tid)?;
                on_message(ci, &end.connections[ci], t.max(0) as u64, data)?;
            }
        }
    }
    Ok(())
}

/// Without the `sqlite` feature: say so.
#[cfg(not(feature = "sqlite"))]
pub fn scan(
    path: &Path,
    _files: &[PathBuf],
    _on_message: &mut OnMessage<'_>,
) -> Result<ScanEnd, BagError> {
    let _ = metadata_compression(path);
    Err(BagError::Compression {
        file: path.display().to_string(),
        offset: 0,
        compression: "sqlite3 storage".into(),
        supported: "ROS 1 bags and MCAP".into(),
        fix: "build tagtwin with the `sqlite` feature of tagtwin-rosbag (on by default)".into(),
    })
}
