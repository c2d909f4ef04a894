//! ROS 1 bags, format 2.0 (wiki.ros.org/Bags/Format/2.0): records of a
//! `u32` header length, header fields `u32 len, name=value`, a `u32` data
//! length and the data. Ops: 0x03 bag header, 0x05 chunk (`compression`
//! none / bz2 / lz4, the LZ4 frame format of roslz4), 0x07 connection
//! (data: the connection header with `topic`, `type`, `message_definition`),
//! 0x02 message data (`conn`, `time` as u32 sec + u32 nsec), 0x04 index
//! data, 0x06 chunk info. The file is read front to back without the index,
//! so a bag cut short still gives every message before the cut.

use std::collections::HashMap;
use std::fs::File;
use std::io::{BufReader, Read};
use std::path::Path;

use crate::bag::{Connection, Cut, OnMessage, ScanEnd};
use crate::error::BagError;
use crate::wire::Encoding;

/// The op codes of format 2.0.
pub mod op {
    /// Message data.
    pub const MSG_DATA: u8 = 0x02;
    /// Bag header.
    pub const BAG_HEADER: u8 = 0x03;
    /// Index data.
    pub const INDEX_DATA: u8 = 0x04;
    /// Chunk.
    pub const CHUNK: u8 = 0x05;
    /// Chunk info.
    pub const CHUNK_INFO: u8 = 0x06;
    /// Connection.
    pub const CONNECTION: u8 = 0x07;
}

/// Largest record header or data accepted (guards against garbage lengths).
const MAX_RECORD: u32 = 1 << 30;

/// The fields of a record header (or a connection header).
pub fn header_fields(buf: &[u8]) -> Result<Vec<(&str, &[u8])>, String> {
    let mut out = Vec::new();
    let mut i = 0;
    while i < buf.len() {
        if buf.len() - i < 4 {
            return Err(format!("header field length cut short at byte {i}"));
        }
        let n = u32::from_le_bytes([buf[i], buf[i + 1], buf[i + 2], buf[i + 3]]) as usize;
        i += 4;
        if n > buf.len() - i {
            return Err(format!(
                "header field of {n} bytes at byte {} overruns the header",
                i - 4
            ));
        }
        let f = &buf[i..i + n];
        i += n;
        let Some(eq) = f.iter().position(|&b| b == b'=') else {
            return Err(format!("header field without '=' at byte {}", i - n));
        };
        let name = std::str::from_utf8(&f[..eq]).map_err(|_| "a non-UTF-8 field name")?;
        out.push((name, &f[eq + 1..]));
    }
    Ok(out)
}

fn field<'a>(fields: &[(&str, &'a [u8])], name: &str) -> Option<&'a [u8]> {
    fields.iter().find(|f| f.0 == name).map(|f| f.1)
}

fn u32_field(fields: &[(&str, &[u8])], name: &str) -> Option<u32> {
    field(fields, name)
        .filter(|v| v.len() == 4)
        .map(|v| u32::from_le_bytes([v[0], v[1], v[2], v[3]]))
}

fn text_field(fields: &[(&str, &[u8])], name: &str) -> Option<String> {
    field(fields, name).map(|v| String::from_utf8_lossy(v).into_owned())
}

/// Reads records from a stream, counting the offset.
struct Records<R> {
    r: R,
    offset: u64,
}

enum Next {
    Record {
        op: u8,
        header: Vec<u8>,
        data: Vec<u8>,
        start: u64,
    },
    End,
    Cut(Cut, Option<(u8, Vec<u8>, Vec<u8>, u64)>),
}

impl<R: Read> Records<R> {
    /// Read up to `n` bytes; returns how many arrived.
    fn fill(&mut self, buf: &mut [u8], file: &str) -> Result<usize, BagError> {
        let got = crate::stream::fill(&mut self.r, buf, file)?;
        self.offset += got as u64;
        Ok(got)
    }

    /// Up to `len` bytes, as many as the file holds ([`crate::stream::take`]).
    fn take(&mut self, len: u32, file: &str) -> Result<Vec<u8>, BagError> {
        let mut out = Vec::new();
        let n = crate::stream::take(&mut self.r, u64::from(len), &mut out, file)?;
        self.offset += n as u64;
        Ok(out)
    }

    fn next(&mut self, file: &str) -> Result<Next, BagError> {
        let start = self.offset;
        let mut len = [0u8; 4];
        let k = self.fill(&mut len, file)?;
        if k == 0 {
            return Ok(Next::End);
        }
        let cut = |what: &str, at: u64| Cut {
            offset: at,
            what: format!("the record at byte {start}: {what}"),
            chunk_messages: None,
        };
        if k < 4 {
            return Ok(Next::Cut(cut("its header length", self.offset), None));
        }
        let hlen = u32::from_le_bytes(len);
        if hlen > MAX_RECORD {
            return Err(BagError::Corrupt {
                file: file.into(),
                offset: start,
                message: format!("a record header length of {hlen} bytes: not a record"),
            });
        }
        let header = self.take(hlen, file)?;
        if header.len() < hlen as usize {
            return Ok(Next::Cut(cut("its header", self.offset), None));
        }
        let fields = header_fields(&header).map_err(|m| BagError::Corrupt {
            file: file.into(),
            offset: start,
            message: m,
        })?;
        let Some(op) = field(&fields, "op").filter(|v| v.len() == 1).map(|v| v[0]) else {
            return Err(BagError::Corrupt {
                file: file.into(),
                offset: start,
                message: "a record header without a one-byte 'op' field".into(),
            });
        };
        if self.fill(&mut len, file)? < 4 {
            return Ok(Next::Cut(cut("its data length", self.offset), None));
        }
        let dlen = u32::from_le_bytes(len);
        if dlen > MAX_RECORD {
            return Err(BagError::Corrupt {
                file: file.into(),
                offset: start,
                message: format!("a record data length of {dlen} bytes: not a record"),
            });
        }
        let data = self.take(dlen, file)?;
        if data.len() < dlen as usize {
            return Ok(Next::Cut(
                cut("its data", self.offset),
                Some((op, header, data, start)),
            ));
        }
        Ok(Next::Record {
            op,
            header,
            data,
            start,
        })
    }
}

/// The compressions this build decodes.
pub const COMPRESSIONS: &str = "none, bz2, lz4";

/// Decompress a chunk's data; a stream cut short gives what it held and
/// `false`.
fn decompress(
    compression: &str,
    data: &[u8],
    size_hint: usize,
    file: &str,
    offset: u64,
) -> Result<(Vec<u8>, bool), BagError> {
    let mut out = Vec::with_capacity(size_hint);
    let res = match compression {
        "none" => {
            out.extend_from_slice(data);
            Ok(0)
        }
        "bz2" => bzip2::read::BzDecoder::new(data).read_to_end(&mut out),
        "lz4" => lz4_flex::frame::FrameDecoder::new(data).read_to_end(&mut out),
        other => {
            return Err(BagError::Compression {
                file: file.into(),
                offset,
                compression: other.into(),
                supported: COMPRESSIONS.into(),
                fix: "ROS 1 bags use none, bz2 or lz4; recompress with `rosbag compress --lz4`"
                    .into(),
            });
        }
    };
    Ok((out, res.is_ok()))
}

struct State<'c, 'f> {
    file: String,
    by_id: HashMap<u32, usize>,
    end: ScanEnd,
    on_message: &'c mut OnMessage<'f>,
}

impl State<'_, '_> {
    fn connection(&mut self, header: &[u8], data: &[u8], at: u64) -> Result<(), BagError> {
        let corrupt = |m: String| BagError::Corrupt {
            file: self.file.clone(),
            offset: at,
            message: m,
        };
        let h = header_fields(header).map_err(corrupt)?;
        let id = u32_field(&h, "conn")
            .ok_or_else(|| corrupt("a connection record without 'conn'".into()))?;
        if self.by_id.contains_key(&id) {
            return Ok(());
        }
        let d = header_fields(data).map_err(corrupt)?;
        let topic = text_field(&h, "topic")
            .or_else(|| text_field(&d, "topic"))
            .ok_or_else(|| corrupt("a connection record without 'topic'".into()))?;
        let conn = Connection {
            topic,
            type_name: text_field(&d, "type").unwrap_or_default(),
            definition: text_field(&d, "message_definition"),
            encoding: Encoding::Ros1,
        };
        self.by_id.insert(id, self.end.connections.len());
        self.end.connections.push(conn);
        Ok(())
    }

    fn message(&mut self, header: &[u8], data: &[u8], at: u64) -> Result<(), BagError> {
        let corrupt = |m: String| BagError::Corrupt {
            file: self.file.clone(),
            offset: at,
            message: m,
        };
        let h = header_fields(header).map_err(corrupt)?;
        let id = u32_field(&h, "conn")
            .ok_or_else(|| corrupt("a message record without 'conn'".into()))?;
        let t = field(&h, "time")
            .filter(|v| v.len() == 8)
            .ok_or_else(|| corrupt("a message record without an 8-byte 'time'".into()))?;
        let sec = u32::from_le_bytes([t[0], t[1], t[2], t[3]]) as u64;
        let nsec = u32::from_le_bytes([t[4], t[5], t[6], t[7]]) as u64;
        let Some(&ci) = self.by_id.get(&id) else {
            return Err(corrupt(format!(
                "a message of connection {id}, which no connection record before it declares"
            )));
        };
        let conn = &self.end.connections[ci];
        (self.on_message)(ci, conn, sec * 1_000_000_000 + nsec, data)
    }

    /// The records inside a (decompressed) chunk; returns the offset in the
    /// chunk where an incomplete record starts, if one does, and how many
    /// messages were delivered.
    fn chunk_records(
        &mut self,
        buf: &[u8],
        chunk_at: u64,
    ) -> Result<(Option<usize>, u64), BagError> {
        let mut i = 0usize;
        let mut messages = 0u64;
        let rd = |i: usize| -> Option<u32> {
            buf.get(i..i + 4)
                .map(|b| u32::from_le_bytes([b[0], b[1], b[2], b[3]]))
        };
        while i < buf.len() {
            let Some(hl) = rd(i) else {
                return Ok((Some(i), messages));
            };
            let hs = i + 4;
            let Some(he) = hs.checked_add(hl as usize).filter(|&e| e <= buf.len()) else {
                return Ok((Some(i), messages));
            };
            let Some(dl) = rd(he) else {
                return Ok((Some(i), messages));
            };
            let ds = he + 4;
            let Some(de) = ds.checked_add(dl as usize).filter(|&e| e <= buf.len()) else {
                return Ok((Some(i), messages));
            };
            let header = &buf[hs..he];
            let data = &buf[ds..de];
            let h = header_fields(header).map_err(|m| BagError::Corrupt {
                file: self.file.clone(),
                offset: chunk_at,
                message: format!("in the chunk, record at byte {i} of its data: {m}"),
            })?;
            match field(&h, "op").and_then(|v| v.first()).copied() {
                Some(op::CONNECTION) => self.connection(header, data, chunk_at)?,
                Some(op::MSG_DATA) => {
                    self.message(header, data, chunk_at)?;
                    messages += 1;
                }
                _ => {}
            }
            i = de;
        }
        Ok((None, messages))
    }

    fn chunk(
        &mut self,
        header: &[u8],
        data: &[u8],
        at: u64,
        cut_at: Option<u64>,
    ) -> Result<Option<Cut>, BagError> {
        let h = header_fields(header).map_err(|m| BagError::Corrupt {
            file: self.file.clone(),
            offset: at,
            message: m,
        })?;
        let compression = text_field(&h, "compression").unwrap_or_else(|| "none".into());
        let size = u32_field(&h, "size").unwrap_or(0) as usize;
        let (buf, complete) = decompress(&compression, data, size, &self.file, at)?;
        let (partial, messages) = self.chunk_records(&buf, at)?;
        if cut_at.is_none() && complete && partial.is_none() {
            return Ok(None);
        }
        let offset = cut_at.unwrap_or(at);
        let what = match (cut_at, complete) {
            (Some(_), _) => crate::bag::partial_chunk_text(at, &compression, buf.len(), messages),
            (None, false) => format!(
                "the chunk at byte {at} ({compression}) does not decompress to its end; the {messages} message(s) before the damage were read"
            ),
            (None, true) => format!(
                "the chunk at byte {at} ({compression}) ends inside a record (at byte {} of its data); the {messages} message(s) before it were read",
                partial.unwrap_or(0)
            ),
        };
        Ok(Some(Cut {
            offset,
            what,
            chunk_messages: Some(messages),
        }))
    }
}

/// Scan a ROS 1 bag (see [`crate::Bag::scan`]).
pub fn scan(path: &Path, on_message: &mut OnMessage<'_>) -> Result<ScanEnd, BagError> {
    let shown = path.display().to_string();
    let f = File::open(path).map_err(|e| BagError::io(&shown, "open", e))?;
    let mut rec = Records {
        r: BufReader::with_capacity(1 << 20, f),
        offset: 0,
    };
    let mut magic = [0u8; 13];
    if rec.fill(&mut magic, &shown)? < 13 || magic != *b"#ROSBAG V2.0\n" {
        return Err(BagError::UnknownContainer {
            file: shown,
            what: "it does not start with '#ROSBAG V2.0'".into(),
        });
    }
    let mut st = State {
        file: shown.clone(),
        by_id: HashMap::new(),
        end: ScanEnd::default(),
        on_message,
    };
    loop {
        match rec.next(&shown)? {
            Next::End => break,
            Next::Record {
                op,
                header,
                data,
                start,
            } => match op {
                op::CHUNK => {
                    if let Some(c) = st.chunk(&header, &data, start, None)? {
                        st.end.cut = Some(c);
                        break;
                    }
                }
                op::CONNECTION => st.connection(&header, &data, start)?,
                op::MSG_DATA => st.message(&header, &data, start)?,
                _ => {}
            },
            Next::Cut(cut, partial) => {
                let mut cut = cut;
                if let Some((op::CHUNK, header, data, start)) = partial
                    && let Some(c) = st.chunk(&header, &data, start, Some(rec.offset))?
                {
                    cut = c;
                }
                st.end.cut = Some(cut);
                break;
            }
        }
    }
    st.end.bytes = rec.offset;
    Ok(st.end)
}
