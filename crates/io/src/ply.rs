//! PLY point clouds: reads `ascii 1.0`, `binary_little_endian 1.0` and
//! `binary_big_endian 1.0`; takes `x y z` (`float` or `double`, within the
//! coordinate range of `crate::ranges`) and
//! `red green blue` (`uchar`/`uint8`) from the `vertex` element and skips
//! every other property and element (faces with list properties included).
//! Writes ASCII or binary with `float` positions and optional `uchar` colour.

use std::io::{Read as IoRead, Write};
use std::path::Path;

use tagtwin_core::PointCloud;

use crate::atomic::write_atomic;
use crate::error::IoError;
use crate::input::{read_all, read_input};
use crate::ranges;

/// How a PLY body is encoded.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum PlyEncoding {
    /// `format ascii 1.0`: text, one element per line.
    Ascii,
    /// `format binary_little_endian 1.0`: what most tools write.
    #[default]
    BinaryLittleEndian,
    /// `format binary_big_endian 1.0`.
    BinaryBigEndian,
}

#[derive(Clone, Copy, Debug, PartialEq)]
enum Scalar {
    I8,
    U8,
    I16,
    U16,
    I32,
    U32,
    F32,
    F64,
}

impl Scalar {
    fn parse(s: &str) -> Option<Scalar> {
        Some(match s {
            "char" | "int8" => Scalar::I8,
            "uchar" | "uint8" => Scalar::U8,
            "short" | "int16" => Scalar::I16,
            "ushort" | "uint16" => Scalar::U16,
            "int" | "int32" => Scalar::I32,
            "uint" | "uint32" => Scalar::U32,
            "float" | "float32" => Scalar::F32,
            "double" | "float64" => Scalar::F64,
            _ => return None,
        })
    }

    /// Whether integer `v` fits the type.
    fn holds(self, v: f64) -> bool {
        let (lo, hi) = match self {
            Scalar::I8 => (-128.0, 127.0),
            Scalar::U8 => (0.0, 255.0),
            Scalar::I16 => (-32768.0, 32767.0),
            Scalar::U16 => (0.0, 65535.0),
            Scalar::I32 => (-2_147_483_648.0, 2_147_483_647.0),
            Scalar::U32 => (0.0, 4_294_967_295.0),
            Scalar::F32 | Scalar::F64 => return true,
        };
        (lo..=hi).contains(&v)
    }

    fn size(self) -> usize {
        match self {
            Scalar::I8 | Scalar::U8 => 1,
            Scalar::I16 | Scalar::U16 => 2,
            Scalar::I32 | Scalar::U32 | Scalar::F32 => 4,
            Scalar::F64 => 8,
        }
    }
}

#[derive(Clone, Debug)]
enum Prop {
    Scalar(Scalar),
    List(Scalar, Scalar),
}

#[derive(Clone, Debug)]
struct Element {
    name: String,
    count: usize,
    line: usize,
    props: Vec<(String, Prop)>,
}

struct Ctx<'a> {
    name: &'a str,
}

impl Ctx<'_> {
    fn bad(
        &self,
        line: usize,
        column: Option<&str>,
        message: impl Into<String>,
        hint: &str,
    ) -> IoError {
        IoError::Bad {
            file: self.name.into(),
            line,
            col: 1,
            column: column.map(str::to_string),
            message: message.into(),
            hint: Some(hint.into()),
        }
    }
}

const HEADER_HINT: &str = "write a PLY header: 'ply', 'format ascii 1.0' (or binary_little_endian / binary_big_endian), 'element vertex N', 'property float x' (y, z), then 'end_header'";

/// Read a PLY point cloud from `r`; `name` is used in error messages.
pub fn read_ply(r: impl IoRead, name: &str) -> Result<PointCloud, IoError> {
    parse_ply(&read_all(r, name)?, name)
}

/// Read a PLY file.
pub fn read_ply_file(path: impl AsRef<Path>) -> Result<PointCloud, IoError> {
    let path = path.as_ref();
    parse_ply(&read_input(path)?, &path.display().to_string())
}

/// Parse a PLY point cloud from bytes.
pub fn parse_ply(bytes: &[u8], name: &str) -> Result<PointCloud, IoError> {
    parse_ply_report(bytes, name).map(|(cloud, _)| cloud)
}

/// Read a PLY file and say what of it was not used.
pub fn read_ply_file_report(path: impl AsRef<Path>) -> Result<(PointCloud, Vec<String>), IoError> {
    let path = path.as_ref();
    parse_ply_report(&read_input(path)?, &path.display().to_string())
}

/// Parse a PLY point cloud from bytes, and list what was read but not
/// used: vertex properties other than `x y z red green blue` (normals,
/// alpha, intensity, ...) and elements other than `vertex` (faces, edges).
pub fn parse_ply_report(bytes: &[u8], name: &str) -> Result<(PointCloud, Vec<String>), IoError> {
    let cx = Ctx { name };
    if bytes.is_empty() {
        return Err(IoError::Empty { file: name.into() });
    }
    // Header: ASCII lines up to and including "end_header".
    let mut pos = 0usize;
    let mut line_no = 0usize;
    let mut encoding = None;
    let mut elements: Vec<Element> = Vec::new();
    let mut ended = false;
    while pos < bytes.len() {
        let end = bytes[pos..]
            .iter()
            .position(|&c| c == b'\n')
            .map_or(bytes.len(), |i| pos + i);
        let raw = &bytes[pos..end];
        pos = (end + 1).min(bytes.len());
        line_no += 1;
        let Ok(line) = std::str::from_utf8(raw) else {
            return Err(cx.bad(
                line_no,
                None,
                "the PLY header line is not text",
                HEADER_HINT,
            ));
        };
        let line = line.trim();
        let words: Vec<&str> = line.split_ascii_whitespace().collect();
        if line_no == 1 {
            if line != "ply" {
                return Err(cx.bad(
                    1,
                    None,
                    format!(
                        "the file does not start with 'ply' (found '{}')",
                        truncate(line)
                    ),
                    HEADER_HINT,
                ));
            }
            continue;
        }
        match words.first().copied() {
            None | Some("comment") | Some("obj_info") => {}
            Some("format") => {
                encoding = Some(match (words.get(1).copied(), words.get(2).copied()) {
                    (Some("ascii"), Some("1.0")) => PlyEncoding::Ascii,
                    (Some("binary_little_endian"), Some("1.0")) => PlyEncoding::BinaryLittleEndian,
                    (Some("binary_big_endian"), Some("1.0")) => PlyEncoding::BinaryBigEndian,
                    _ => return Err(cx.bad(line_no, None, format!("unsupported PLY format '{}'", truncate(line)), "use 'format ascii 1.0', 'format binary_little_endian 1.0' or 'format binary_big_endian 1.0'")),
                });
            }
            Some("element") => {
                let (Some(n), Some(c), None) = (words.get(1), words.get(2), words.get(3)) else {
                    return Err(cx.bad(
                        line_no,
                        None,
                        format!("bad element line '{}'", truncate(line)),
                        "write 'element <name> <count>', e.g. 'element vertex 1000'",
                    ));
                };
                let Ok(count) = c.parse::<usize>() else {
                    return Err(cx.bad(
                        line_no,
                        None,
                        format!("element count '{}' is not a whole number", truncate(c)),
                        "write 'element <name> <count>', e.g. 'element vertex 1000'",
                    ));
                };
                elements.push(Element {
                    name: n.to_string(),
                    count,
                    line: line_no,
                    props: Vec::new(),
                });
            }
            Some("property") => {
                let Some(el) = elements.last_mut() else {
                    return Err(cx.bad(
                        line_no,
                        None,
                        "a property line before any element line",
                        HEADER_HINT,
                    ));
                };
                let prop = match words.as_slice() {
                    [_, "list", ct, it, n] => match (Scalar::parse(ct), Scalar::parse(it)) {
                        (Some(c), Some(i)) if !matches!(c, Scalar::F32 | Scalar::F64) => (n.to_string(), Prop::List(c, i)),
                        _ => return Err(cx.bad(line_no, Some(n), format!("bad list property types in '{}'", truncate(line)), "write e.g. 'property list uchar int vertex_indices'")),
                    },
                    [_, t, n] => match Scalar::parse(t) {
                        Some(s) => (n.to_string(), Prop::Scalar(s)),
                        None => return Err(cx.bad(line_no, Some(n), format!("unknown property type '{}'", truncate(t)), "use one of char uchar short ushort int uint float double (or int8 .. float64)")),
                    },
                    _ => return Err(cx.bad(line_no, None, format!("bad property line '{}'", truncate(line)), "write 'property <type> <name>' or 'property list <count type> <item type> <name>'")),
                };
                el.props.push(prop);
            }
            Some("end_header") => {
                ended = true;
                break;
            }
            Some(w) => {
                return Err(cx.bad(
                    line_no,
                    None,
                    format!("unknown PLY header keyword '{}'", truncate(w)),
                    HEADER_HINT,
                ));
            }
        }
    }
    if !ended {
        return Err(cx.bad(
            line_no.max(1),
            None,
            "the PLY header has no 'end_header' line",
            HEADER_HINT,
        ));
    }
    let Some(encoding) = encoding else {
        return Err(cx.bad(2, None, "the PLY header has no 'format' line", HEADER_HINT));
    };
    let Some(vi) = elements.iter().position(|e| e.name == "vertex") else {
        return Err(cx.bad(
            line_no,
            None,
            "the PLY file has no 'vertex' element",
            "add 'element vertex N' with x, y, z properties",
        ));
    };
    let vert = &elements[vi];
    let find = |n: &str| vert.props.iter().position(|(pn, _)| pn == n);
    let mut xyz = [0usize; 3];
    for (k, n) in ["x", "y", "z"].iter().enumerate() {
        match find(n) {
            Some(i) if matches!(vert.props[i].1, Prop::Scalar(Scalar::F32 | Scalar::F64)) => xyz[k] = i,
            Some(i) if matches!(vert.props[i].1, Prop::Scalar(_)) => return Err(cx.bad(vert.line, Some(n), format!("vertex property '{n}' is an integer type; coordinates must be float or double"), "declare 'property float x' (y, z), or double, and write the coordinates in metres")),
            _ => return Err(cx.bad(vert.line, Some(n), format!("the vertex element has no scalar '{n}' property"), "add 'property float x', 'property float y', 'property float z' after 'element vertex N'")),
        }
    }
    let rgb = match (find("red"), find("green"), find("blue")) {
        (Some(r), Some(g), Some(b)) => {
            for i in [r, g, b] {
                if !matches!(vert.props[i].1, Prop::Scalar(Scalar::U8)) {
                    return Err(cx.bad(
                        vert.line,
                        Some(&vert.props[i].0),
                        "colour properties must be uchar (0..255)",
                        "declare 'property uchar red' (green, blue), with values 0..255",
                    ));
                }
            }
            Some([r, g, b])
        }
        _ => None,
    };
    let mut unused = Vec::new();
    for (ei, el) in elements.iter().enumerate() {
        if ei != vi {
            unused.push(format!("element '{}' ({} items)", el.name, el.count));
            continue;
        }
        for (pi, (pname, _)) in el.props.iter().enumerate() {
            if !xyz.contains(&pi) && !rgb.is_some_and(|c| c.contains(&pi)) {
                unused.push(format!("vertex property '{pname}'"));
            }
        }
    }
    let body = &bytes[pos..];
    // The body's first line: the one after end_header's, when that ends
    // with a line break (a file cut right after `end_header` has none).
    let body_line = if bytes.get(pos.wrapping_sub(1)) == Some(&b'\n') {
        line_no + 1
    } else {
        line_no
    };
    let cap = vert.count.min(body.len());
    let mut points = Vec::with_capacity(cap);
    let mut colours = rgb.map(|_| Vec::with_capacity(cap));
    let mut values = vec![0.0f64; vert.props.len()];
    let mut src = match encoding {
        PlyEncoding::Ascii => {
            let Ok(text) = std::str::from_utf8(body) else {
                return Err(cx.bad(
                    body_line,
                    None,
                    "the ASCII PLY body is not text",
                    "write numbers separated by spaces, one element per line",
                ));
            };
            Source::Ascii {
                text,
                pos: 0,
                line: body_line,
            }
        }
        PlyEncoding::BinaryLittleEndian => Source::Bin {
            data: body,
            pos: 0,
            big: false,
        },
        PlyEncoding::BinaryBigEndian => Source::Bin {
            data: body,
            pos: 0,
            big: true,
        },
    };
    for (ei, el) in elements.iter().enumerate() {
        if el.props.is_empty() {
            continue;
        }
        for idx in 0..el.count {
            for (pi, (pname, prop)) in el.props.iter().enumerate() {
                let what = |m: String, line: usize| {
                    cx.bad(
                        line,
                        Some(pname),
                        format!("{} {idx} (property '{pname}'): {m}", el.name),
                        "check that the body holds as many elements as the header says, in the declared types",
                    )
                };
                match prop {
                    Prop::Scalar(s) => {
                        let r = src.scalar(*s);
                        let v = r.map_err(|m| what(m, src.line(el.line)))?;
                        if ei == vi {
                            values[pi] = v;
                        }
                    }
                    Prop::List(c, it) => {
                        let r = src.scalar(*c);
                        let n = r.map_err(|m| what(m, src.line(el.line)))?;
                        if !(n >= 0.0 && n.fract() == 0.0) {
                            return Err(what(
                                format!("list length {n} is not a non-negative integer"),
                                src.line(el.line),
                            ));
                        }
                        for _ in 0..(n as usize) {
                            let r = src.scalar(*it);
                            r.map_err(|m| what(m, src.line(el.line)))?;
                        }
                    }
                }
            }
            if ei == vi {
                for (k, &i) in xyz.iter().enumerate() {
                    if let Err(m) = ranges::COORD_M.check(values[i]) {
                        let n = ["x", "y", "z"][k];
                        return Err(cx.bad(
                            src.line(el.line),
                            Some(n),
                            format!("vertex {idx} (property '{n}'): {m}"),
                            ranges::COORD_M.hint,
                        ));
                    }
                }
                points.push([
                    values[xyz[0]] as f32,
                    values[xyz[1]] as f32,
                    values[xyz[2]] as f32,
                ]);
                if let (Some(c), Some([r, g, b])) = (colours.as_mut(), rgb) {
                    c.push([values[r] as u8, values[g] as u8, values[b] as u8]);
                }
            }
        }
    }
    let trailing = src.rest();
    if trailing > 0 {
        unused.push(format!(
            "{trailing} trailing byte(s) after the last element the header declares"
        ));
    }
    Ok((PointCloud { points, colours }, unused))
}

fn truncate(s: &str) -> String {
    s.chars().take(60).collect()
}

enum Source<'a> {
    Ascii {
        text: &'a str,
        pos: usize,
        line: usize,
    },
    Bin {
        data: &'a [u8],
        pos: usize,
        big: bool,
    },
}

impl Source<'_> {
    /// Bytes left unread after the last element (ASCII: not counting
    /// white space).
    fn rest(&self) -> usize {
        match self {
            Source::Ascii { text, pos, .. } => text.get(*pos..).map_or(0, |t| {
                t.bytes().filter(|c| !c.is_ascii_whitespace()).count()
            }),
            Source::Bin { data, pos, .. } => data.len().saturating_sub(*pos),
        }
    }

    fn line(&self, header_line: usize) -> usize {
        match self {
            Source::Ascii { line, .. } => *line,
            Source::Bin { .. } => header_line,
        }
    }

    fn scalar(&mut self, s: Scalar) -> Result<f64, String> {
        match self {
            Source::Ascii { text, pos, line } => {
                let b = text.as_bytes();
                while *pos < b.len() && b[*pos].is_ascii_whitespace() {
                    if b[*pos] == b'\n' {
                        *line += 1;
                    }
                    *pos += 1;
                }
                if *pos >= b.len() {
                    return Err("the file ends early".into());
                }
                let start = *pos;
                while *pos < b.len() && !b[*pos].is_ascii_whitespace() {
                    *pos += 1;
                }
                let tok = &text[start..*pos];
                let v: f64 = tok
                    .parse()
                    .map_err(|_| format!("'{}' is not a number", truncate(tok)))?;
                match s {
                    Scalar::F32 | Scalar::F64 => Ok(v),
                    _ if v.fract() != 0.0 => Err(format!("'{}' is not an integer", truncate(tok))),
                    _ if !s.holds(v) => Err(format!(
                        "'{}' is outside the range of its type {s:?}",
                        truncate(tok)
                    )),
                    _ => Ok(v),
                }
            }
            Source::Bin { data, pos, big } => {
                let n = s.size();
                let Some(b) = data.get(*pos..*pos + n) else {
                    return Err("the file ends early".into());
                };
                *pos += n;
                let mut a = [0u8; 8];
                a[..n].copy_from_slice(b);
                if *big {
                    a[..n].reverse();
                }
                Ok(match s {
                    Scalar::I8 => f64::from(a[0] as i8),
                    Scalar::U8 => f64::from(a[0]),
                    Scalar::I16 => f64::from(i16::from_le_bytes([a[0], a[1]])),
                    Scalar::U16 => f64::from(u16::from_le_bytes([a[0], a[1]])),
                    Scalar::I32 => f64::from(i32::from_le_bytes([a[0], a[1], a[2], a[3]])),
                    Scalar::U32 => f64::from(u32::from_le_bytes([a[0], a[1], a[2], a[3]])),
                    Scalar::F32 => f64::from(f32::from_le_bytes([a[0], a[1], a[2], a[3]])),
                    Scalar::F64 => f64::from_le_bytes(a),
                })
            }
        }
    }
}

/// Write a PLY point cloud: `float` x y z, plus `uchar` red green blue when
/// the cloud has colours.
pub fn write_ply(
    mut w: impl Write,
    cloud: &PointCloud,
    encoding: PlyEncoding,
) -> std::io::Result<()> {
    let colours = cloud
        .colours
        .as_ref()
        .filter(|c| c.len() == cloud.points.len());
    let fmt = match encoding {
        PlyEncoding::Ascii => "ascii",
        PlyEncoding::BinaryLittleEndian => "binary_little_endian",
        PlyEncoding::BinaryBigEndian => "binary_big_endian",
    };
    writeln!(w, "ply\nformat {fmt} 1.0\ncomment written by tagtwin")?;
    writeln!(w, "element vertex {}", cloud.points.len())?;
    writeln!(w, "property float x\nproperty float y\nproperty float z")?;
    if colours.is_some() {
        writeln!(
            w,
            "property uchar red\nproperty uchar green\nproperty uchar blue"
        )?;
    }
    writeln!(w, "end_header")?;
    for (i, p) in cloud.points.iter().enumerate() {
        let c = colours.map(|c| c[i]);
        match encoding {
            PlyEncoding::Ascii => {
                write!(w, "{} {} {}", p[0], p[1], p[2])?;
                if let Some([r, g, b]) = c {
                    write!(w, " {r} {g} {b}")?;
                }
                writeln!(w)?;
            }
            PlyEncoding::BinaryLittleEndian | PlyEncoding::BinaryBigEndian => {
                let big = encoding == PlyEncoding::BinaryBigEndian;
                for v in p {
                    w.write_all(&if big {
                        v.to_be_bytes()
                    } else {
                        v.to_le_bytes()
                    })?;
                }
                if let Some(rgb) = c {
                    w.write_all(&rgb)?;
                }
            }
        }
    }
    w.flush()
}

/// Write a PLY file atomically.
pub fn write_ply_file(
    path: impl AsRef<Path>,
    cloud: &PointCloud,
    encoding: PlyEncoding,
) -> Result<(), IoError> {
    write_atomic(path.as_ref(), |w| write_ply(w, cloud, encoding))
}
