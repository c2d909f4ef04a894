//! MCAP files (mcap.dev/spec), read front to back by their records
//! (`u8 opcode, u64 length, data`), so chunked files (zstd, lz4 or none),
//! files with or without a summary section and index, and files cut short
//! all read the same way. Records are framed here, bounds-checked, and
//! parsed with the `mcap` crate's `parse_record`; chunks are opened here
//! too (the crate's own readers overflow on a damaged length inside a
//! chunk, `linear_reader.rs:745` in 0.26). A file cut inside a chunk keeps
//! the complete records of the part of the chunk that decodes: for zstd
//! and lz4 frames, the streaming decoders give the blocks complete before
//! the cut. Schemas `ros2msg` / `ros1msg` give the definitions; channels'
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

/// MCAP's opening and closing magic.
#[cfg(feature = "mcap")]
const MAGIC: &[u8; 8] = b"\x89MCAP0\r\n";

/// The opcodes read here (the others go to `mcap::parse_record`).
#[cfg(feature = "mcap")]
mod op {
    pub const FOOTER: u8 = 0x02;
    pub const MESSAGE: u8 = 0x05;
    pub const CHUNK: u8 = 0x06;
}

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

/// The file's bytes, with the offset of the next one.
#[cfg(feature = "mcap")]
struct Input<R> {
    r: R,
    offset: u64,
}

#[cfg(feature = "mcap")]
impl<R: std::io::Read> Input<R> {
    /// Fill `buf` as far as the file goes; returns how many bytes came.
    fn fill(&mut self, buf: &mut [u8], file: &str) -> Result<usize, BagError> {
        let got = crate::stream::fill(&mut self.r, buf, file)?;
        self.offset += got as u64;
        Ok(got)
    }

    /// Read up to `len` bytes into `out` (cleared), as many as the file
    /// holds ([`crate::stream::take`]).
    fn take(&mut self, len: u64, out: &mut Vec<u8>, file: &str) -> Result<(), BagError> {
        out.clear();
        let n = crate::stream::take(&mut self.r, len, out, file)?;
        self.offset += n as u64;
        Ok(())
    }
}

/// Scan an MCAP stream front to back (`name` for messages), appending its
/// channels to `end.connections`: one record (a chunk) held at a time.
#[cfg(feature = "mcap")]
pub fn scan_reader(
    file: impl std::io::Read,
    name: &str,
    end: &mut ScanEnd,
    on_message: &mut OnMessage<'_>,
) -> Result<(), BagError> {
    let mut input = Input {
        r: std::io::BufReader::with_capacity(1 << 16, file),
        offset: 0,
    };
    let mut schemas: Schemas = std::collections::HashMap::new();
    let mut channels = std::collections::HashMap::new();
    let mut st = State {
        file: name,
        offset: 0,
        schemas: &mut schemas,
        channels: &mut channels,
        end: &mut *end,
        on_message: &mut *on_message,
    };
    let cut = st.records(&mut input)?;
    end.cut = cut;
    end.bytes += input.offset;
    Ok(())
}

/// Schema id -> (name, encoding, text).
#[cfg(feature = "mcap")]
type Schemas = std::collections::HashMap<u16, (String, String, String)>;

/// What a scan has seen, for the records of the data section.
#[cfg(feature = "mcap")]
struct State<'s, 'c, 'f> {
    file: &'s str,
    /// Where the record being read starts in the file (for errors).
    offset: u64,
    schemas: &'s mut Schemas,
    channels: &'s mut std::collections::HashMap<u16, usize>,
    end: &'s mut ScanEnd,
    on_message: &'c mut OnMessage<'f>,
}

/// A chunk record's fields before its records (mcap.dev/spec, Chunk op
/// 0x06): `u64 message_start_time, u64 message_end_time, u64
/// uncompressed_size, u32 uncompressed_crc, string compression, u64
/// records length`, then the records.
#[cfg(feature = "mcap")]
struct ChunkHead<'d> {
    uncompressed_size: u64,
    compression: String,
    /// The records length the chunk claims.
    records_len: u64,
    /// The records' bytes present (all of them in a whole chunk).
    records: &'d [u8],
}

#[cfg(feature = "mcap")]
impl<'d> ChunkHead<'d> {
    /// Parse the fields; `None` when `buf` ends before the records start.
    /// A compression name that is not UTF-8 is an error.
    fn parse(buf: &'d [u8]) -> Result<Option<ChunkHead<'d>>, String> {
        let u64_at = |i: usize| -> Option<u64> {
            let b: [u8; 8] = buf.get(i..i + 8)?.try_into().ok()?;
            Some(u64::from_le_bytes(b))
        };
        let Some(uncompressed_size) = u64_at(16) else {
            return Ok(None);
        };
        let Some(clen) = buf
            .get(28..32)
            .map(|b| u32::from_le_bytes([b[0], b[1], b[2], b[3]]) as usize)
        else {
            return Ok(None);
        };
        let Some(name) = 32usize.checked_add(clen).and_then(|e| buf.get(32..e)) else {
            return Ok(None);
        };
        let compression = std::str::from_utf8(name)
            .map_err(|_| "a chunk's compression name is not UTF-8".to_string())?
            .to_string();
        let at = 32 + clen;
        let Some(records_len) = u64_at(at) else {
            return Ok(None);
        };
        let rest = &buf[at + 8..];
        let present = usize::try_from(records_len).map_or(rest.len(), |l| l.min(rest.len()));
        Ok(Some(ChunkHead {
            uncompressed_size,
            compression,
            records_len,
            records: &rest[..present],
        }))
    }

    fn shown_compression(&self) -> &str {
        if self.compression.is_empty() {
            "none"
        } else {
            &self.compression
        }
    }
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

    /// Every record from the opening magic to the closing one; the cut, if
    /// the file ends before its footer and closing magic.
    fn records<R: std::io::Read>(
        &mut self,
        input: &mut Input<R>,
    ) -> Result<Option<crate::bag::Cut>, BagError> {
        use crate::bag::Cut;
        let cut = |offset: u64, what: String| Cut {
            offset,
            what,
            chunk_messages: None,
        };
        let mut magic = [0u8; 8];
        let got = input.fill(&mut magic, self.file)?;
        if magic[..got] != MAGIC[..got] {
            return Err(BagError::UnknownContainer {
                file: self.file.into(),
                what: "it does not start with MCAP's magic".into(),
            });
        }
        if got < MAGIC.len() {
            return Ok(Some(cut(
                input.offset,
                "the file ends inside its opening magic".into(),
            )));
        }
        let mut buf = Vec::new();
        loop {
            let start = input.offset;
            self.offset = start;
            let mut head = [0u8; 9];
            let got = input.fill(&mut head, self.file)?;
            if got < head.len() {
                return Ok(Some(cut(
                    input.offset,
                    if got == 0 {
                        format!(
                            "the file ends at byte {start}, after a whole record, before its footer"
                        )
                    } else {
                        format!("the record header at byte {start} is cut short")
                    },
                )));
            }
            let opcode = head[0];
            let mut len = [0u8; 8];
            len.copy_from_slice(&head[1..]);
            let len = u64::from_le_bytes(len);
            if len > MAX_RECORD as u64 {
                return Err(self.corrupt(format!(
                    "the record at byte {start} (opcode 0x{opcode:02x}) claims {len} bytes (at most {MAX_RECORD} are read): not a record"
                )));
            }
            input.take(len, &mut buf, self.file)?;
            if (buf.len() as u64) < len {
                let at = input.offset;
                if opcode == op::CHUNK {
                    return self.partial_chunk(&buf, at).map(Some);
                }
                return Ok(Some(cut(
                    at,
                    format!(
                        "the record at byte {start} (opcode 0x{opcode:02x}, {len} bytes) is cut short after {} bytes",
                        buf.len()
                    ),
                )));
            }
            match opcode {
                op::CHUNK => self.chunk(&buf)?,
                op::FOOTER => {
                    let got = input.fill(&mut magic, self.file)?;
                    if magic[..got] != MAGIC[..got] {
                        return Err(self.corrupt(format!(
                            "the footer at byte {start} is not followed by MCAP's closing magic"
                        )));
                    }
                    if got < MAGIC.len() {
                        return Ok(Some(cut(
                            input.offset,
                            "the file ends inside its closing magic".into(),
                        )));
                    }
                    return Ok(None);
                }
                _ => {
                    let rec = mcap::parse_record(opcode, &buf).map_err(|e| {
                        self.corrupt(format!(
                            "the record at byte {start} (opcode 0x{opcode:02x}) is damaged: {e}"
                        ))
                    })?;
                    self.record(rec)?;
                }
            }
        }
    }

    /// A whole chunk record: its records, decompressed.
    fn chunk(&mut self, buf: &[u8]) -> Result<(), BagError> {
        let at = self.offset;
        let head = match ChunkHead::parse(buf) {
            Ok(Some(h)) if h.records_len == h.records.len() as u64 => h,
            Ok(_) => {
                return Err(self.corrupt(format!(
                    "the chunk at byte {at}: its fields run past the record's {} bytes",
                    buf.len()
                )));
            }
            Err(m) => return Err(self.corrupt(format!("the chunk at byte {at}: {m}"))),
        };
        let inner = decompress_chunk(self.file, at, &head)?;
        self.chunk_records(&inner, false)?;
        Ok(())
    }

    /// A chunk record the file ends inside (`cut_at`): the complete records
    /// of the part of its records that decodes.
    fn partial_chunk(&mut self, buf: &[u8], cut_at: u64) -> Result<crate::bag::Cut, BagError> {
        let at = self.offset;
        let head = match ChunkHead::parse(buf) {
            Ok(Some(h)) => h,
            Ok(None) => {
                return Ok(crate::bag::Cut {
                    offset: cut_at,
                    what: format!(
                        "the chunk at byte {at} is cut short inside its header; none of its messages were read"
                    ),
                    chunk_messages: Some(0),
                });
            }
            Err(m) => return Err(self.corrupt(format!("the chunk at byte {at}: {m}"))),
        };
        let inner = decompress_prefix(self.file, at, &head)?;
        let messages = self.chunk_records(&inner, true)?;
        Ok(crate::bag::Cut {
            offset: cut_at,
            what: crate::bag::partial_chunk_text(
                at,
                head.shown_compression(),
                inner.len(),
                messages,
            ),
            chunk_messages: Some(messages),
        })
    }

    /// The records of a decompressed chunk: `u8 opcode, u64 length, data`;
    /// returns how many were messages. With `partial` (the chunk's data
    /// ends at a cut) an incomplete last record ends the records; else it
    /// is damage.
    fn chunk_records(&mut self, buf: &[u8], partial: bool) -> Result<u64, BagError> {
        let at = self.offset;
        let mut messages = 0u64;
        let mut i = 0usize;
        while i < buf.len() {
            let head = buf.get(i..i + 9);
            let len = head.map(|h| {
                let mut len = [0u8; 8];
                len.copy_from_slice(&h[1..]);
                u64::from_le_bytes(len)
            });
            let start = i + 9;
            let stop = len
                .and_then(|l| usize::try_from(l).ok())
                .and_then(|l| start.checked_add(l))
                .filter(|&e| e <= buf.len());
            let (Some(head), Some(stop)) = (head, stop) else {
                if partial {
                    break;
                }
                return Err(self.corrupt(match len {
                    None => format!(
                        "the chunk at byte {at} has a record header cut at byte {i} of its {} bytes",
                        buf.len()
                    ),
                    Some(len) => format!(
                        "the chunk at byte {at} has a record of {len} bytes at byte {i}, past its end ({} bytes)",
                        buf.len()
                    ),
                }));
            };
            let opcode = head[0];
            let rec = mcap::parse_record(opcode, &buf[start..stop]).map_err(|e| {
                self.corrupt(format!(
                    "the chunk at byte {at} has a damaged record at byte {i}: {e}"
                ))
            })?;
            self.record(rec)?;
            messages += u64::from(opcode == op::MESSAGE);
            i = stop;
        }
        Ok(messages)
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

/// The uncompressed size a chunk claims, if it is within the cap.
#[cfg(feature = "mcap")]
fn claimed_size(file: &str, offset: u64, head: &ChunkHead<'_>) -> Result<usize, BagError> {
    usize::try_from(head.uncompressed_size)
        .ok()
        .filter(|&s| s <= MAX_RECORD)
        .ok_or_else(|| BagError::Corrupt {
            file: file.into(),
            offset,
            message: format!(
                "the chunk at byte {offset} claims {} uncompressed bytes (at most {MAX_RECORD} are read)",
                head.uncompressed_size
            ),
        })
}

#[cfg(feature = "mcap")]
fn no_compression(file: &str, offset: u64, name: &str) -> BagError {
    BagError::Compression {
        file: file.into(),
        offset,
        compression: name.into(),
        supported: COMPRESSIONS.into(),
        fix: "rewrite the file with zstd or lz4 chunks (`mcap compress`)".into(),
    }
}

/// A chunk's records, decompressed (`""` none, `zstd`, `lz4` frames).
#[cfg(feature = "mcap")]
fn decompress_chunk<'d>(
    file: &str,
    offset: u64,
    head: &ChunkHead<'d>,
) -> Result<std::borrow::Cow<'d, [u8]>, BagError> {
    use std::io::Read;
    let corrupt = |message: String| BagError::Corrupt {
        file: file.into(),
        offset,
        message,
    };
    let size = claimed_size(file, offset, head)?;
    let data = head.records;
    let out = match head.compression.as_str() {
        "" => return Ok(std::borrow::Cow::Borrowed(data)),
        "zstd" => zstd::bulk::decompress(data, size).map_err(|e| {
            corrupt(format!(
                "the zstd chunk at byte {offset} does not decompress: {e}"
            ))
        })?,
        "lz4" => {
            let mut out = Vec::with_capacity(size);
            lz4_flex::frame::FrameDecoder::new(data)
                .take(size as u64)
                .read_to_end(&mut out)
                .map_err(|e| {
                    corrupt(format!(
                        "the lz4 chunk at byte {offset} does not decompress: {e}"
                    ))
                })?;
            out
        }
        other => return Err(no_compression(file, offset, other)),
    };
    if out.len() != size {
        return Err(corrupt(format!(
            "the chunk at byte {offset} decompresses to {} bytes, its header says {size}",
            out.len()
        )));
    }
    Ok(std::borrow::Cow::Owned(out))
}

/// The part of a cut chunk's records that decodes: for none, the bytes
/// present; for zstd and lz4, what their streaming decoders give from the
/// bytes present (the blocks complete before the cut), at most the
/// chunk's claimed uncompressed size.
#[cfg(feature = "mcap")]
fn decompress_prefix<'d>(
    file: &str,
    offset: u64,
    head: &ChunkHead<'d>,
) -> Result<std::borrow::Cow<'d, [u8]>, BagError> {
    use std::io::Read;
    let size = claimed_size(file, offset, head)?;
    let data = head.records;
    let out = match head.compression.as_str() {
        "" => return Ok(std::borrow::Cow::Borrowed(data)),
        "zstd" => zstd_prefix(data, size).map_err(|e| BagError::Corrupt {
            file: file.into(),
            offset,
            message: format!("the zstd chunk at byte {offset}, cut short: {e}"),
        })?,
        "lz4" => {
            // The frame decoder hands out each block once it is whole; at
            // the cut it fails, keeping what it gave.
            let mut out = Vec::new();
            let _incomplete = lz4_flex::frame::FrameDecoder::new(data)
                .take(size as u64)
                .read_to_end(&mut out);
            out
        }
        other => return Err(no_compression(file, offset, other)),
    };
    Ok(std::borrow::Cow::Owned(out))
}

/// Decode a zstd stream cut short: the bytes its blocks complete in `data`
/// give (zstd's streaming decoder emits a block once it has all of it, and
/// a raw block's bytes as they come), at most `cap` of them.
#[cfg(feature = "mcap")]
fn zstd_prefix(data: &[u8], cap: usize) -> std::io::Result<Vec<u8>> {
    use zstd::stream::raw::{Decoder, Operation};
    let mut dec = Decoder::new()?;
    let mut out = Vec::new();
    let mut step = vec![0u8; 1 << 17];
    let mut input = data;
    loop {
        let st = dec.run_on_buffers(input, &mut step)?;
        input = &input[st.bytes_read..];
        if out.len() + st.bytes_written > cap {
            return Err(std::io::Error::other(format!(
                "it decompresses to more than the {cap} bytes its header says"
            )));
        }
        out.extend_from_slice(&step[..st.bytes_written]);
        let frame_done = st.remaining == 0 && input.is_empty();
        if frame_done || (st.bytes_read == 0 && st.bytes_written == 0) {
            return Ok(out);
        }
    }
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
