//! What every container gives: its connections (topic, type, definition,
//! encoding) and its messages in file order, with the point where a file
//! cut short stops.

use std::path::{Path, PathBuf};

use crate::error::BagError;
use crate::wire::Encoding;

/// One publisher's topic as the container declares it (a ROS 1
/// connection, an MCAP channel, a rosbag2 topic).
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Connection {
    /// The topic name.
    pub topic: String,
    /// The message type, as the container names it
    /// (`geometry_msgs/PoseStamped`, `geometry_msgs/msg/PoseStamped`).
    pub type_name: String,
    /// The message definition the container carries (ROS 1 connection
    /// header, MCAP schema, rosbag2 `message_definitions`), if any.
    pub definition: Option<String>,
    /// The wire encoding of its messages.
    pub encoding: Encoding,
}

/// Where a file that was cut short (or damaged) stops: everything before it
/// was read and delivered.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Cut {
    /// Byte offset in the file where the data stops being usable.
    pub offset: u64,
    /// What was cut (e.g. "a chunk's records", "a record header").
    pub what: String,
    /// When the cut falls inside a chunk (ROS 1, MCAP): how many messages
    /// of that chunk were recovered (the complete records of the part that
    /// decodes), already delivered with the rest.
    pub chunk_messages: Option<u64>,
}

/// What a cut inside a chunk says, the same for ROS 1 and MCAP: where the
/// chunk starts, its compression, how much of its records decoded from the
/// part present, and how many messages that held.
pub(crate) fn partial_chunk_text(
    chunk_at: u64,
    compression: &str,
    decoded: usize,
    messages: u64,
) -> String {
    format!(
        "the chunk at byte {chunk_at} ({compression}) is cut short; {decoded} bytes of its records decode from the part present, and the {messages} message(s) complete in them were read"
    )
}

/// The container kinds.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Container {
    /// ROS 1 bag, format 2.0.
    Ros1,
    /// A rosbag2 folder with sqlite3 `.db3` files.
    Ros2Sqlite,
    /// An MCAP file (or a rosbag2 folder of them).
    Mcap,
}

impl std::fmt::Display for Container {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(match self {
            Container::Ros1 => "ROS 1 bag (format 2.0)",
            Container::Ros2Sqlite => "ROS 2 bag (sqlite3)",
            Container::Mcap => "MCAP",
        })
    }
}

/// How a scan ended.
#[derive(Clone, Debug, Default)]
pub struct ScanEnd {
    /// Every connection seen (index = the `conn` passed to the callback).
    pub connections: Vec<Connection>,
    /// Where the file was cut short, if it was.
    pub cut: Option<Cut>,
    /// Bytes read from the container files.
    pub bytes: u64,
}

/// The callback of a scan: connection index, its connection, the log (receive)
/// time in nanoseconds, and the serialized message.
pub type OnMessage<'f> = dyn FnMut(usize, &Connection, u64, &[u8]) -> Result<(), BagError> + 'f;

/// An opened robot log.
#[derive(Clone, Debug)]
pub struct Bag {
    /// The path given.
    pub path: PathBuf,
    /// What kind it is.
    pub container: Container,
    /// The files holding the data (one for ROS 1 and MCAP; a rosbag2 folder's
    /// storage files in order).
    pub files: Vec<PathBuf>,
}

const ROS1_MAGIC: &[u8] = b"#ROSBAG V2.0\n";
const MCAP_MAGIC: &[u8] = b"\x89MCAP0\r\n";
const SQLITE_MAGIC: &[u8] = b"SQLite format 3\0";

fn sniff(path: &Path) -> Result<Option<Container>, BagError> {
    use std::io::Read;
    let shown = path.display().to_string();
    let mut f = std::fs::File::open(path).map_err(|e| BagError::io(&shown, "open", e))?;
    let mut head = [0u8; 16];
    let mut n = 0;
    while n < head.len() {
        let k = f
            .read(&mut head[n..])
            .map_err(|e| BagError::io(&shown, "read", e))?;
        if k == 0 {
            break;
        }
        n += k;
    }
    let head = &head[..n];
    Ok(if head.starts_with(ROS1_MAGIC) {
        Some(Container::Ros1)
    } else if head.starts_with(MCAP_MAGIC) {
        Some(Container::Mcap)
    } else if head.starts_with(SQLITE_MAGIC) {
        Some(Container::Ros2Sqlite)
    } else {
        None
    })
}

fn describe_head(path: &Path) -> String {
    match std::fs::read(path) {
        Ok(b) if b.is_empty() => "the file is empty".into(),
        Ok(b) if b.starts_with(b"#ROSBAG V") => format!(
            "a ROS bag of another format version ({}); only 2.0 is read",
            String::from_utf8_lossy(&b[..b.len().min(13)]).trim()
        ),
        Ok(_) => "its first bytes are none of '#ROSBAG V2.0', MCAP's magic or SQLite's".into(),
        Err(e) => e.to_string(),
    }
}

impl Bag {
    /// Open a log by its content: a file starting with `#ROSBAG V2.0`, MCAP's
    /// magic, or SQLite's header; or a rosbag2 folder (its `.db3` / `.mcap`
    /// files in name order).
    pub fn open(path: impl AsRef<Path>) -> Result<Bag, BagError> {
        let path = path.as_ref();
        let shown = path.display().to_string();
        if !path.exists() {
            return Err(BagError::io(
                &shown,
                "open",
                std::io::Error::new(std::io::ErrorKind::NotFound, "no such file or folder"),
            ));
        }
        if path.is_dir() {
            let mut files: Vec<(PathBuf, Container)> = Vec::new();
            let entries = std::fs::read_dir(path).map_err(|e| BagError::io(&shown, "list", e))?;
            for e in entries {
                let p = e.map_err(|e| BagError::io(&shown, "list", e))?.path();
                if p.is_file()
                    && let Some(c) = sniff(&p)?
                    && c != Container::Ros1
                {
                    files.push((p, c));
                }
            }
            files.sort_by(|a, b| a.0.cmp(&b.0));
            let Some(container) = files.first().map(|f| f.1) else {
                return Err(BagError::UnknownContainer {
                    file: shown,
                    what: "a folder without .db3 or .mcap storage files".into(),
                });
            };
            if files.iter().any(|f| f.1 != container) {
                return Err(BagError::UnknownContainer {
                    file: shown,
                    what: "a folder that mixes sqlite3 and MCAP storage files".into(),
                });
            }
            return Ok(Bag {
                path: path.to_path_buf(),
                container,
                files: files.into_iter().map(|f| f.0).collect(),
            });
        }
        match sniff(path)? {
            Some(container) => Ok(Bag {
                path: path.to_path_buf(),
                container,
                files: vec![path.to_path_buf()],
            }),
            None => Err(BagError::UnknownContainer {
                file: shown,
                what: describe_head(path),
            }),
        }
    }

    /// Deliver every message in file order to `on_message`; connections are
    /// announced before their first message. A file cut short ends the scan
    /// with [`ScanEnd::cut`] set (what came before was delivered); damage
    /// that is not a cut, or an error from the callback, is an error.
    pub fn scan(&self, on_message: &mut OnMessage<'_>) -> Result<ScanEnd, BagError> {
        match self.container {
            Container::Ros1 => crate::ros1::scan(&self.files[0], on_message),
            Container::Ros2Sqlite => crate::ros2::scan(&self.path, &self.files, on_message),
            Container::Mcap => {
                let mut end = ScanEnd::default();
                for f in &self.files {
                    crate::mcap_file::scan(f, &mut end, on_message)?;
                    if end.cut.is_some() {
                        break;
                    }
                }
                Ok(end)
            }
        }
    }
}
