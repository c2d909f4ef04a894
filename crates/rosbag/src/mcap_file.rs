//! MCAP files (mcap.dev/spec), read front to back with the `mcap` crate's
//! sans-io `LinearReader`, so chunked files (zstd, lz4 or none), files with
//! or without a summary section and index, and files cut short all read the
//! same way. Schemas `ros2msg` / `ros1msg` give the definitions; channels'
//! `message_encoding` `cdr` / `ros1` the wire encoding.

use std::path::Path;

use crate::bag::{OnMessage, ScanEnd};
use crate::error::BagError;

/// The chunk compressions this build decodes.
#[cfg(feature = "mcap")]
pub const COMPRESSIONS: &str = "none, zstd, lz4";

/// Scan one MCAP file, appending its channels to `end.connections`.
#[cfg(feature = "mcap")]
pub fn scan(
    path: &Path,
    end: &mut ScanEnd,
    on_message: &mut OnMessage<'_>,
) -> Result<(), BagError> {
    let shown = path.display().to_string();
    let file = std::fs::File::open(path).map_err(|e| BagError::io(&shown, "open", e))?;
    scan_reader(file, &shown, end, on_message)
}

/// Scan an MCAP stream front to back (`name` for messages), appending its
/// channels to `end.connections`: the file's bytes in 64 KiB reads, one
/// chunk held at a time.
#[cfg(feature = "mcap")]
pub fn scan_reader(
    mut file: impl std::io::Read,
    name: &str,
    end: &mut ScanEnd,
    on_message: &mut OnMessage<'_>,
) -> Result<(), BagError> {
    use std::collections::HashMap;

    use mcap::records::Record;
    use mcap::sans_io::linear_reader::{LinearReadEvent, LinearReader};

    use crate::bag::{Connection, Cut};
    use crate::wire::Encoding;

    let shown = name.to_string();
    let mut reader = LinearReader::new();
    let mut fed: u64 = 0;
    let mut at_eof = false;
    let mut schemas: HashMap<u16, (String, String, String)> = HashMap::new();
    let mut channels: HashMap<u16, usize> = HashMap::new();
    let mcap_err = |e: mcap::McapError, fed: u64, at_eof: bool| -> Result<Cut, BagError> {
        match e {
            mcap::McapError::UnsupportedCompression(c) => Err(BagError::Compression {
                file: shown.clone(),
                offset: fed,
                compression: c,
                supported: COMPRESSIONS.into(),
                fix: "rewrite the file with zstd or lz4 chunks (`mcap compress`)".into(),
            }),
            e if at_eof => Ok(Cut {
                offset: fed,
                what: format!("the file ends inside a record ({e})"),
            }),
            e => Err(BagError::Corrupt {
                file: shown.clone(),
                offset: fed,
                message: format!("MCAP data damaged before this offset: {e}"),
            }),
        }
    };
    while let Some(event) = reader.next_event() {
        let event = match event {
            Ok(ev) => ev,
            Err(e) => {
                end.cut = Some(mcap_err(e, fed, at_eof)?);
                break;
            }
        };
        match event {
            LinearReadEvent::ReadRequest(need) => {
                let buf = reader.insert(need.max(1 << 16));
                let n = loop {
                    match file.read(buf) {
                        Ok(n) => break n,
                        Err(e) if e.kind() == std::io::ErrorKind::Interrupted => {}
                        Err(e) => return Err(BagError::io(&shown, "read", e)),
                    }
                };
                if n == 0 {
                    at_eof = true;
                }
                fed += n as u64;
                reader.notify_read(n);
            }
            LinearReadEvent::Record { opcode, data } => {
                let rec = match mcap::parse_record(opcode, data) {
                    Ok(r) => r,
                    Err(e) => {
                        end.cut = Some(mcap_err(e, fed, at_eof)?);
                        break;
                    }
                };
                match rec {
                    Record::Schema { header, data } => {
                        let text = String::from_utf8_lossy(&data).into_owned();
                        schemas.insert(header.id, (header.name, header.encoding, text));
                    }
                    Record::Channel(ch) => {
                        if channels.contains_key(&ch.id) {
                            continue;
                        }
                        let (type_name, definition) = match schemas.get(&ch.schema_id) {
                            Some((name, enc, text)) => (
                                name.clone(),
                                (matches!(enc.as_str(), "ros2msg" | "ros1msg")
                                    && !text.trim().is_empty())
                                .then(|| text.clone()),
                            ),
                            None => (String::new(), None),
                        };
                        let encoding = match ch.message_encoding.as_str() {
                            "cdr" => Encoding::Cdr,
                            "ros1" => Encoding::Ros1,
                            other => {
                                return Err(BagError::UnsupportedType {
                                    file: shown.clone(),
                                    topic: ch.topic.clone(),
                                    type_name: format!("{type_name} (message encoding '{other}')"),
                                    purpose: "this reader",
                                    supported: "message encodings cdr (ROS 2) and ros1".into(),
                                });
                            }
                        };
                        channels.insert(ch.id, end.connections.len());
                        end.connections.push(Connection {
                            topic: ch.topic,
                            type_name,
                            definition,
                            encoding,
                        });
                    }
                    Record::Message { header, data } => {
                        let Some(&ci) = channels.get(&header.channel_id) else {
                            return Err(BagError::Corrupt {
                                file: shown.clone(),
                                offset: fed,
                                message: format!(
                                    "a message on channel {} before its channel record",
                                    header.channel_id
                                ),
                            });
                        };
                        let conn = &end.connections[ci];
                        on_message(ci, conn, header.log_time, &data)?;
                    }
                    _ => {}
                }
            }
        }
    }
    end.bytes += fed;
    Ok(())
}

/// Without the `mcap` feature: say so.
#[cfg(not(feature = "mcap"))]
pub fn scan(
    path: &Path,
    _end: &mut ScanEnd,
    _on_message: &mut OnMessage<'_>,
) -> Result<(), BagError> {
    Err(BagError::Compression {
        file: path.display().to_string(),
        offset: 0,
        compression: "MCAP".into(),
        supported: "ROS 1 bags and ROS 2 sqlite3 bags".into(),
        fix: "build tagtwin with the `mcap` feature of tagtwin-rosbag (on by default)".into(),
    })
}
