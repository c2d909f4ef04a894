//! A small, fast CSV splitter with exact line and column numbers.
//!
//! Handles a UTF-8 BOM, LF and CRLF line ends, double-quoted fields with `""`
//! escapes (which may span lines), blank lines (skipped, line numbers kept),
//! and trims spaces and tabs around unquoted fields. Fields are slices of the
//! one input buffer; only quoted fields with escapes are copied (into a
//! reused scratch buffer), so a row costs no allocation.
//!
//! Columns are found by name (trimmed, case-sensitive), in any order; unknown
//! columns are ignored; a repeated name is an error, and so is a row whose
//! field count differs from the header's.
//!
//! A table splits either one text in memory ([`Table::new`]) or a stream
//! ([`Table::stream`]): then the buffer holds whole lines from the row being
//! split on (a [`crate::feed::Feed`] refills it), so memory stays at about
//! one chunk whatever the file's size, and rows, positions and errors are
//! the same as for the whole text.

use std::borrow::Cow;
use std::collections::HashMap;

use tagtwin_core::Epc;

use crate::error::IoError;
use crate::feed::Feed;
use crate::input::char_col;
use crate::ranges::Range;

/// Where one field sits.
#[derive(Clone, Copy, Debug)]
struct Span {
    /// Content range, in `text` or (when `scratch`) in the scratch buffer.
    start: usize,
    end: usize,
    scratch: bool,
    quoted: bool,
    /// Byte offset where the cell's content (or opening quote) starts.
    cell: usize,
    /// 1-based line and byte offset of that line's start.
    line: usize,
    line_start: usize,
}

/// A CSV table being read row by row.
pub(crate) struct Table<'a> {
    name: &'a str,
    /// The text, or (streaming) the lines from the current row on.
    text: Cow<'a, str>,
    /// Refills `text` when streaming; `None` for a text in memory.
    feed: Option<Feed<'a>>,
    pos: usize,
    line: usize,
    line_start: usize,
    header: Vec<String>,
    index: HashMap<String, usize>,
    spans: Vec<Span>,
    scratch: String,
    row_line: usize,
}

fn is_space(c: u8) -> bool {
    c == b' ' || c == b'\t'
}

/// What splitting one record found.
enum Split {
    /// A record (possibly blank) is in `spans`.
    Record,
    /// The end of the input.
    End,
    /// A quoted field runs past the buffered lines: refill and split again.
    Incomplete,
}

impl<'a> Table<'a> {
    /// Split the header of `text` (BOM already stripped). No header → `Empty`.
    pub(crate) fn new(name: &'a str, text: &'a str) -> Result<Self, IoError> {
        let text = text.strip_prefix('\u{feff}').unwrap_or(text);
        Self::build(name, Cow::Borrowed(text), None)
    }

    /// Split the header of the text `feed` delivers (a BOM is stripped;
    /// nothing but whitespace → `Empty`, invalid UTF-8 → `NotUtf8`).
    pub(crate) fn stream(name: &'a str, mut feed: Feed<'a>) -> Result<Self, IoError> {
        let mut text = String::new();
        feed.start(&mut text)?;
        Self::build(name, Cow::Owned(text), Some(feed))
    }

    fn build(name: &'a str, text: Cow<'a, str>, feed: Option<Feed<'a>>) -> Result<Self, IoError> {
        let mut t = Table {
            name,
            text,
            feed,
            pos: 0,
            line: 1,
            line_start: 0,
            header: Vec::new(),
            index: HashMap::new(),
            spans: Vec::with_capacity(16),
            scratch: String::new(),
            row_line: 1,
        };
        if !t.next_record()? {
            return Err(IoError::Empty { file: name.into() });
        }
        let mut header = Vec::with_capacity(t.spans.len());
        for i in 0..t.spans.len() {
            let h = t.cell(i).trim().to_string();
            if !h.is_empty() {
                if t.index.contains_key(&h) {
                    let s = t.spans[i];
                    return Err(IoError::DuplicateColumn {
                        file: name.into(),
                        column: h,
                        line: s.line,
                        col: char_col(&t.text, s.line_start, s.cell),
                    });
                }
                t.index.insert(h.clone(), i);
            }
            header.push(h);
        }
        t.header = header;
        Ok(t)
    }

    /// Index of column `name`, if the header has it.
    pub(crate) fn find(&self, name: &str) -> Option<usize> {
        self.index.get(name).copied()
    }

    /// Index of column `name`, or `MissingColumn`.
    pub(crate) fn require(&self, name: &str) -> Result<usize, IoError> {
        self.find(name).ok_or_else(|| IoError::MissingColumn {
            file: self.name.into(),
            column: name.into(),
            found: self
                .header
                .iter()
                .filter(|h| !h.is_empty())
                .cloned()
                .collect(),
        })
    }

    /// 1-based line where the current row starts.
    pub(crate) fn row_line(&self) -> usize {
        self.row_line
    }

    /// Advance to the next non-blank row. `Ok(false)` at the end.
    pub(crate) fn next_row(&mut self) -> Result<bool, IoError> {
        loop {
            if !self.next_record()? {
                return Ok(false);
            }
            if self.spans.len() == 1
                && !self.spans[0].quoted
                && self.spans[0].start == self.spans[0].end
            {
                continue; // blank line
            }
            let (n, m) = (self.spans.len(), self.header.len());
            if n > m {
                let s = self.spans[m];
                return Err(IoError::Bad {
                    file: self.name.into(),
                    line: s.line,
                    col: char_col(&self.text, s.line_start, s.cell),
                    column: None,
                    message: format!("this row has {n} fields but the header has {m} columns"),
                    hint: Some("remove the extra cells, or put a cell that contains a comma in double quotes".into()),
                });
            }
            if n < m {
                let s = self.spans[n - 1];
                let end = if s.scratch {
                    s.cell
                } else {
                    s.end + usize::from(s.quoted)
                };
                return Err(IoError::Bad {
                    file: self.name.into(),
                    line: s.line,
                    col: char_col(&self.text, s.line_start, end.max(s.cell)),
                    column: Some(self.header[n].clone()),
                    message: format!("this row has {n} fields but the header has {m} columns"),
                    hint: Some(
                        "add the missing cells; an empty cell is nothing between two commas".into(),
                    ),
                });
            }
            return Ok(true);
        }
    }

    /// The text of field `i` of the current row (trimmed when unquoted).
    pub(crate) fn cell(&self, i: usize) -> &str {
        match self.spans.get(i) {
            Some(s) if s.scratch => &self.scratch[s.start..s.end],
            Some(s) => &self.text[s.start..s.end],
            None => "",
        }
    }

    /// An error about field `i` of the current row.
    pub(crate) fn bad(
        &self,
        i: usize,
        message: impl Into<String>,
        hint: impl Into<String>,
    ) -> IoError {
        let (line, col) = match self.spans.get(i) {
            Some(s) => (s.line, char_col(&self.text, s.line_start, s.cell)),
            None => (self.row_line, 1),
        };
        let hint: String = hint.into();
        IoError::Bad {
            file: self.name.into(),
            line,
            col,
            column: self.header.get(i).filter(|h| !h.is_empty()).cloned(),
            message: message.into(),
            hint: (!hint.is_empty()).then_some(hint),
        }
    }

    /// An optional finite number; empty cell or absent column → `None`.
    pub(crate) fn f64_opt(&self, col: Option<usize>) -> Result<Option<f64>, IoError> {
        let Some(i) = col else { return Ok(None) };
        let s = self.cell(i).trim();
        if s.is_empty() {
            return Ok(None);
        }
        self.parse_f64(
            i,
            s,
            "write a decimal number such as -61.5, or leave the cell empty",
        )
        .map(Some)
    }

    /// A required finite number.
    pub(crate) fn f64_req(&self, i: usize) -> Result<f64, IoError> {
        let s = self.cell(i).trim();
        if s.is_empty() {
            return Err(self.bad(
                i,
                "empty cell, but a number is required here",
                "write a decimal number such as 12.25",
            ));
        }
        self.parse_f64(i, s, "write a decimal number such as 12.25")
    }

    /// An optional number within the physical range `r`.
    pub(crate) fn f64_opt_in(&self, col: Option<usize>, r: &Range) -> Result<Option<f64>, IoError> {
        match (col, self.f64_opt(col)?) {
            (Some(i), Some(v)) => self.in_range(i, v, r).map(Some),
            _ => Ok(None),
        }
    }

    /// A required number within the physical range `r`.
    pub(crate) fn f64_req_in(&self, i: usize, r: &Range) -> Result<f64, IoError> {
        let v = self.f64_req(i)?;
        self.in_range(i, v, r)
    }

    /// `v`, the value of field `i`, checked against `r`.
    pub(crate) fn in_range(&self, i: usize, v: f64, r: &Range) -> Result<f64, IoError> {
        r.check(v).map_err(|m| self.bad(i, m, r.hint))
    }

    fn parse_f64(&self, i: usize, s: &str, hint: &str) -> Result<f64, IoError> {
        match s.trim().parse::<f64>() {
            Ok(v) if v.is_finite() => Ok(v),
            Ok(_) => Err(self.bad(i, format!("'{s}' is not a finite number"), hint)),
            Err(_) => Err(self.bad(i, format!("'{s}' is not a number"), hint)),
        }
    }

    /// An optional non-negative integer.
    pub(crate) fn u64_opt(&self, col: Option<usize>) -> Result<Option<u64>, IoError> {
        let Some(i) = col else { return Ok(None) };
        let s = self.cell(i).trim();
        if s.is_empty() {
            return Ok(None);
        }
        s.parse::<u64>().map(Some).map_err(|_| {
            self.bad(
                i,
                format!("'{s}' is not a non-negative integer"),
                "write a whole number such as 0, 1, 2, or leave the cell empty",
            )
        })
    }

    /// An optional positive 32-bit integer (antenna ports, ids > 0).
    pub(crate) fn u32_pos_opt(&self, col: Option<usize>) -> Result<Option<u32>, IoError> {
        let Some(i) = col else { return Ok(None) };
        let s = self.cell(i).trim();
        if s.is_empty() {
            return Ok(None);
        }
        match s.parse::<u32>() {
            Ok(v) if v > 0 => Ok(Some(v)),
            _ => Err(self.bad(
                i,
                format!("'{s}' is not a positive integer"),
                "write a whole number such as 1, 2, 3, or leave the cell empty",
            )),
        }
    }

    /// A required non-negative 32-bit integer.
    pub(crate) fn u32_req(&self, i: usize) -> Result<u32, IoError> {
        let s = self.cell(i).trim();
        s.parse::<u32>().map_err(|_| {
            self.bad(
                i,
                format!("'{s}' is not a non-negative integer"),
                "write a whole number such as 0, 1, 2",
            )
        })
    }

    /// A required EPC in hex.
    pub(crate) fn epc(&self, i: usize) -> Result<Epc, IoError> {
        self.epc_str(i, self.cell(i).trim())
    }

    /// Parse `s` (the text of field `i`, possibly cut) as an EPC.
    pub(crate) fn epc_str(&self, i: usize, s: &str) -> Result<Epc, IoError> {
        if s.is_empty() {
            return Err(self.bad(
                i,
                "empty cell, but an EPC is required here",
                "write the tag id in hex, e.g. 3034abcd0000000000000001",
            ));
        }
        Epc::parse_hex(s).map_err(|e| {
            self.bad(i, e.to_string(), "write the tag id as an even number of hex digits (0-9, a-f), e.g. 3034abcd0000000000000001")
        })
    }

    /// Split the next record (possibly blank) into `spans`. `Ok(false)` at EOF.
    fn next_record(&mut self) -> Result<bool, IoError> {
        loop {
            if self.pos >= self.text.len() && !self.refill()? {
                return Ok(false);
            }
            match self.split()? {
                Split::Record => return Ok(true),
                Split::End => return Ok(false),
                Split::Incomplete => {
                    // A quoted field runs past the buffered lines: bound
                    // how far (an unclosed quote would read the file).
                    if let Some(max) = self.feed.as_ref().map(Feed::max_line)
                        && self.text.len() - self.pos > max
                    {
                        return Err(crate::feed::long_line(self.name, self.line, max));
                    }
                    self.refill()?;
                }
            }
        }
    }

    /// Streaming: drop the text before the current record and append the
    /// next lines. `Ok(false)` when nothing was added (the end of the input,
    /// or a text in memory).
    fn refill(&mut self) -> Result<bool, IoError> {
        let Some(feed) = self.feed.as_mut() else {
            return Ok(false);
        };
        let Cow::Owned(text) = &mut self.text else {
            return Ok(false);
        };
        // Records start at line starts, so `line_start == pos` here.
        text.drain(..self.pos);
        self.line_start -= self.pos.min(self.line_start);
        self.pos = 0;
        let before = text.len();
        feed.fill(text, self.line)?;
        Ok(text.len() > before)
    }

    /// Whether the input may hold more than the buffer: a stream not read
    /// to its end.
    fn more_to_come(&self) -> bool {
        self.feed.as_ref().is_some_and(|f| !f.at_end())
    }

    /// Split the record at `pos` into `spans`. A stream's buffer always
    /// ends with a line break until its last line, so only a quoted field
    /// with line breaks can run past it ([`Split::Incomplete`]).
    fn split(&mut self) -> Result<Split, IoError> {
        let more = self.more_to_come();
        let text: &str = &self.text;
        let b = text.as_bytes();
        let n = b.len();
        self.spans.clear();
        self.scratch.clear();
        if self.pos >= n {
            return Ok(Split::End);
        }
        self.row_line = self.line;
        let (line0, line_start0) = (self.line, self.line_start);
        let mut pos = self.pos;
        loop {
            while pos < n && is_space(b[pos]) {
                pos += 1;
            }
            let cell = pos;
            let (line, line_start) = (self.line, self.line_start);
            if pos < n && b[pos] == b'"' {
                pos += 1;
                let start = pos;
                let mut escaped = false;
                let end;
                loop {
                    if pos >= n {
                        if more {
                            self.line = line0;
                            self.line_start = line_start0;
                            return Ok(Split::Incomplete);
                        }
                        return Err(IoError::Bad {
                            file: self.name.into(),
                            line,
                            col: char_col(text, line_start, cell),
                            column: self.header.get(self.spans.len()).cloned(),
                            message: "a quoted field is never closed".into(),
                            hint: Some("add the closing double quote; write a quote inside a quoted field as \"\"".into()),
                        });
                    }
                    match b[pos] {
                        b'"' if pos + 1 < n && b[pos + 1] == b'"' => {
                            escaped = true;
                            pos += 2;
                        }
                        b'"' => {
                            end = pos;
                            pos += 1;
                            break;
                        }
                        b'\n' => {
                            pos += 1;
                            self.line += 1;
                            self.line_start = pos;
                        }
                        _ => pos += 1,
                    }
                }
                let span = if escaped {
                    let s0 = self.scratch.len();
                    self.scratch
                        .push_str(&text[start..end].replace("\"\"", "\""));
                    Span {
                        start: s0,
                        end: self.scratch.len(),
                        scratch: true,
                        quoted: true,
                        cell,
                        line,
                        line_start,
                    }
                } else {
                    Span {
                        start,
                        end,
                        scratch: false,
                        quoted: true,
                        cell,
                        line,
                        line_start,
                    }
                };
                self.spans.push(span);
                while pos < n && is_space(b[pos]) {
                    pos += 1;
                }
                if pos < n && b[pos] == b'\r' && (pos + 1 == n || b[pos + 1] == b'\n') {
                    pos += 1;
                }
                if pos < n && b[pos] != b',' && b[pos] != b'\n' {
                    let (l, ls) = (self.line, self.line_start);
                    return Err(IoError::Bad {
                        file: self.name.into(),
                        line: l,
                        col: char_col(text, ls, pos),
                        column: self.header.get(self.spans.len() - 1).cloned(),
                        message: "text after the closing quote of a quoted field".into(),
                        hint: Some("put the whole cell inside the quotes, and write a quote inside it as \"\"".into()),
                    });
                }
            } else {
                let start = pos;
                while pos < n && b[pos] != b',' && b[pos] != b'\n' {
                    pos += 1;
                }
                let mut end = pos;
                if end > start && b[end - 1] == b'\r' && (end == n || b[end] == b'\n') {
                    end -= 1;
                }
                while end > start && is_space(b[end - 1]) {
                    end -= 1;
                }
                self.spans.push(Span {
                    start,
                    end,
                    scratch: false,
                    quoted: false,
                    cell,
                    line,
                    line_start,
                });
            }
            if pos >= n {
                break;
            }
            if b[pos] == b',' {
                pos += 1;
                if pos >= n {
                    // A trailing comma at the very end: one more empty field.
                    self.spans.push(Span {
                        start: pos,
                        end: pos,
                        scratch: false,
                        quoted: false,
                        cell: pos,
                        line: self.line,
                        line_start: self.line_start,
                    });
                    break;
                }
                continue;
            }
            // b[pos] == b'\n'
            pos += 1;
            self.line += 1;
            self.line_start = pos;
            break;
        }
        self.pos = pos;
        Ok(Split::Record)
    }
}

/// Append `s` to `out` as a CSV cell, quoted when it holds a comma, quote,
/// line break, or leading/trailing space.
pub(crate) fn push_cell(out: &mut String, s: &str) {
    let needs = s.bytes().any(|c| matches!(c, b',' | b'"' | b'\n' | b'\r'))
        || s.starts_with([' ', '\t'])
        || s.ends_with([' ', '\t']);
    if needs {
        out.push('"');
        out.push_str(&s.replace('"', "\"\""));
        out.push('"');
    } else {
        out.push_str(s);
    }
}

/// A cell for an optional number: empty when `None`, else `{}` (shortest
/// round-trip form).
pub(crate) fn opt_num(v: Option<f64>) -> String {
    v.map(|x| x.to_string()).unwrap_or_default()
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;

    #[test]
    fn splits_quotes_crlf_blank() {
        let text = "a, b ,\"c\"\r\n\r\n1,\"x,\"\"y\"\"\" , 3 \r\n\n\"multi\nline\",2,3\n";
        let mut t = Table::new("t.csv", text).unwrap();
        assert_eq!(t.find("b"), Some(1));
        assert!(t.next_row().unwrap());
        assert_eq!(t.row_line(), 3);
        assert_eq!((t.cell(0), t.cell(1), t.cell(2)), ("1", "x,\"y\"", "3"));
        assert!(t.next_row().unwrap());
        assert_eq!(t.row_line(), 5);
        assert_eq!(t.cell(0), "multi\nline");
        let e = t.bad(1, "m", "h");
        assert_eq!(e.position(), Some((6, 7)));
        assert!(!t.next_row().unwrap());
    }

    #[test]
    fn unclosed_quote() {
        let mut t = Table::new("t.csv", "a,b\n1,\"oops\n").unwrap();
        let e = t.next_row().unwrap_err();
        assert_eq!(e.position(), Some((2, 3)));
    }

    #[test]
    fn push_cell_quotes() {
        let mut s = String::new();
        push_cell(&mut s, "a,\"b\"");
        assert_eq!(s, "\"a,\"\"b\"\"\"");
    }
}
