//! MCAP files (mcap.dev/spec), read front to back with the `mcap` crate's
//! sans-io `LinearReader`, so chunked files (zstd, lz4 or none), files with
//! or without a summary section and index, and files cut short all read the
//! same way. Schemas `ros2msg` / `ros1msg` give the definitions; channels'
//! `message_encoding` `cdr` / `ros1` the wire encoding.

use std::path::Path;

use crate::bag::{OnMessage, ScanEnd};
use crate::error::BagError;

/// Largest record or chunk accepted, bytes.
#[cfg(feature = "mcap")]
const MAX_RECORD: usize = 1 << 30;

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

    use mcap::sans_io::linear_reader::{LinearReadEvent, LinearReader, LinearReaderOptions};

    use crate::bag::Cut;

    let shown = name.to_string();
    // A damaged length must not allocate what it claims: records and
    // chunks up to 1 GiB (as for ROS 1), and the buffer grows only by what
    // the file really holds (at most 1 MiB a read).
    // Chunks come whole (`emit_chunks`) and are opened here, their records
    // bounds-checked: a damaged record length inside a chunk is an error,
    // not an overflow in the reader.
    let mut reader = LinearReader::new_with_options(
        LinearReaderOptions::default()
            .with_record_length_limit(MAX_RECORD)
            .with_emit_chunks(true),
    );
    let mut fed: u64 = 0;
    let mut at_eof = false;
    let mut schemas: Schemas = HashMap::new();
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
                let buf = reader.insert(need.clamp(1 << 16, 1 << 20));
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
                let mut st = State {
                    file: &shown,
                    offset: fed,
                    schemas: &mut schemas,
                    channels: &mut channels,
                    end: &mut *end,
                    on_message: &mut *on_message,
                };
                if let mcap::records::Record::Chunk { header, data } = rec {
                    let inner = decompress_chunk(&shown, fed, &header, &data)?;
                    st.chunk_records(&inner)?;
                } else {
                    st.record(rec)?;
                }
            }
        }
    }
    end.bytes += fed;
    Ok(())
}

/// Schema id -> (name, encoding, text).
#[cfg(feature = "mcap")]
type Schemas = std::collections::HashMap<u16, (String, String, String)>;

/// What a scan has seen, for the records of the data section.
#[cfg(feature = "mcap")]
struct State<'s, 'c, 'f> {
    file: &'s str,
    /// Bytes fed to the reader when the record came (for errors).
    offset: u64,
    schemas: &'s mut Schemas,
    channels: &'s mut std::collections::HashMap<u16, usize>,
    end: &'s mut ScanEnd,
    on_message: &'c mut OnMessage<'f>,
}

#[cfg(feature = "mcap")]
impl State<'_, '_, '_> {
    fn corrupt(&self, message: String) -> BagError {
        BagError::Corrupt {
            file: self.file.into(),
            offset: self.offset,
            message,
        }
    }

    /// The records of a decompressed chunk: `u8 opcode, u64 length, data`.
    fn chunk_records(&mut self, buf: &[u8]) -> Result<(), BagError> {
        let mut i = 0usize;
        while i < buf.len() {
            let Some(head) = buf.get(i..i + 9) else {
                return Err(self.corrupt(format!(
                    "the chunk read before this offset has a record header cut at byte {i} of its {} bytes",
                    buf.len()
                )));
            };
            let opcode = head[0];
            let mut len = [0u8; 8];
            len.copy_from_slice(&head[1..]);
            let len = u64::from_le_bytes(len);
            let start = i + 9;
            let Some(stop) = usize::try_from(len)
                .ok()
                .and_then(|l| start.checked_add(l))
                .filter(|&e| e <= buf.len())
            else {
                return Err(self.corrupt(format!(
                    "the chunk read before this offset has a record of {len} bytes at byte {i}, past its end ({} bytes)",
                    buf.len()
                )));
            };
            let rec = mcap::parse_record(opcode, &buf[start..stop]).map_err(|e| {
                self.corrupt(format!(
                    "the chunk read before this offset has a damaged record at byte {i}: {e}"
                ))
            })?;
            self.record(rec)?;
            i = stop;
        }
        Ok(())
    }

    /// One schema, channel or message record (others are skipped).
    fn record(&mut self, rec: mcap::records::Record<'_>) -> Result<(), BagError> {
        use mcap::records::Record;

        use crate::bag::Connection;
        use crate::wire::Encoding;
        match rec {
            Record::Schema { header, data } => {
                let text = String::from_utf8_lossy(&data).into_owned();
                self.schemas
                    .insert(header.id, (header.name, header.encoding, text));
            }
            Record::Channel(ch) => {
                if self.channels.contains_key(&ch.id) {
                    return Ok(());
                }
                let (type_name, definition) = match self.schemas.get(&ch.schema_id) {
                    Some((name, enc, text)) => (
                        name.clone(),
                        (matches!(enc.as_str(), "ros2msg" | "ros1msg") && !text.trim().is_empty())
                            .then(|| text.clone()),
                    ),
                    None => (String::new(), None),
                };
                let encoding = match ch.message_encoding.as_str() {
                    "cdr" => Encoding::Cdr,
                    "ros1" => Encoding::Ros1,
                    other => {
                        return Err(BagError::UnsupportedType {
                            file: self.file.into(),
                            topic: ch.topic.clone(),
                            type_name: format!("{type_name} (message encoding '{other}')"),
                            purpose: "this reader",
                            supported: "message encodings cdr (ROS 2) and ros1".into(),
                        });
                    }
                };
                self.channels.insert(ch.id, self.end.connections.len());
                self.end.connections.push(Connection {
                    topic: ch.topic,
                    type_name,
                    definition,
                    encoding,
                });
            }
            Record::Message { header, data } => {
                let Some(&ci) = self.channels.get(&header.channel_id) else {
                    return Err(self.corrupt(format!(
                        "a message on channel {} before its channel record",
                        header.channel_id
                    )));
                };
                let conn = &self.end.connections[ci];
                (self.on_message)(ci, conn, header.log_time, &data)?;
            }
            _ => {}
        }
        Ok(())
    }
}

/// A chunk's records, decompressed (`""` none, `zstd`, `lz4` frames).
#[cfg(feature = "mcap")]
fn decompress_chunk<'d>(
    file: &str,
    offset: u64,
    header: &mcap::records::ChunkHeader,
    data: &'d [u8],
) -> Result<std::borrow::Cow<'d, [u8]>, BagError> {
    use std::io::Read;
    let corrupt = |message: String| BagError::Corrupt {
        file: file.into(),
        offset,
        message,
    };
    let size = usize::try_from(header.uncompressed_size)
        .ok()
        .filter(|&s| s <= MAX_RECORD)
        .ok_or_else(|| {
            corrupt(format!(
                "a chunk claims {} uncompressed bytes (at most {MAX_RECORD} are read)",
                header.uncompressed_size
            ))
        })?;
    let out = match header.compression.as_str() {
        "" => return Ok(std::borrow::Cow::Borrowed(data)),
        "zstd" => zstd::bulk::decompress(data, size)
            .map_err(|e| corrupt(format!("a zstd chunk does not decompress: {e}")))?,
        "lz4" => {
            let mut out = Vec::with_capacity(size);
            lz4_flex::frame::FrameDecoder::new(data)
                .take(size as u64)
                .read_to_end(&mut out)
                .map_err(|e| corrupt(format!("an lz4 chunk does not decompress: {e}")))?;
            out
        }
        other => {
            return Err(BagError::Compression {
                file: file.into(),
                offset,
                compression: other.into(),
                supported: COMPRESSIONS.into(),
                fix: "rewrite the file with zstd or lz4 chunks (`mcap compress`)".into(),
            });
        }
    };
    if out.len() != size {
        return Err(corrupt(format!(
            "a chunk decompresses to {} bytes, its header says {size}",
            out.len()
        )));
    }
    Ok(std::borrow::Cow::Owned(out))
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
