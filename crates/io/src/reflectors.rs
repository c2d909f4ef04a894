//! reflectors.json: known planar reflectors (metal shelf boards, back
//! panels, floor, walls) for `localize --method sar --reflectors`, or the
//! `scene.reflectors` of a scene.json written by `tagtwin simulate`.
//!
//! ```json
//! {"reflectors": [
//!   {"name": "board-1-top", "origin": [0, 0.2, 0.3], "normal": [0, 0, 1],
//!    "u": [1, 0, 0], "half_extent": [0.7, 0.2], "coefficient": -0.6,
//!    "transmission_loss_db": 6}
//! ]}
//! ```
//!
//! `name`, `u`, `half_extent` (`null`: unbounded) and
//! `transmission_loss_db` (0) are optional. Normals and `u` are normalized
//! (`u` projected into the plane); a zero normal, a `u` along the normal, a
//! coefficient outside [-1, 1], a non-positive half extent or a negative
//! loss is an error at the reflector's line and column.

use std::io::{Read as IoRead, Write};
use std::path::Path;

use nalgebra::Vector3;
use serde::{Deserialize, Serialize};
use tagtwin_rf::Reflector;

use crate::atomic::write_atomic;
use crate::error::IoError;
use crate::input::{read_all, read_input, text};

const HINT: &str = "see reflectors.json in docs/FORMATS.md";

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct ReflectorJson {
    #[serde(default)]
    name: Option<String>,
    origin: [f64; 3],
    normal: [f64; 3],
    #[serde(default)]
    u: Option<[f64; 3]>,
    #[serde(default)]
    half_extent: Option<[f64; 2]>,
    coefficient: f64,
    #[serde(default)]
    transmission_loss_db: f64,
}

/// Either `{"reflectors": [...]}` or a scene.json (`{"scene": {"reflectors": [...]}, ...}`).
#[derive(Deserialize)]
struct FileJson {
    #[serde(default)]
    reflectors: Option<Vec<ReflectorJson>>,
    #[serde(default)]
    scene: Option<SceneJson>,
}

#[derive(Deserialize)]
struct SceneJson {
    #[serde(default)]
    reflectors: Option<Vec<ReflectorJson>>,
}

#[derive(Serialize)]
struct OutFile<'a> {
    reflectors: &'a [Reflector],
}

/// Read reflectors.json (or a scene.json) from a path.
pub fn read_reflectors_file(path: impl AsRef<Path>) -> Result<Vec<Reflector>, IoError> {
    let path = path.as_ref();
    let name = path.display().to_string();
    parse_reflectors(&read_input(path)?, &name)
}

/// Read reflectors.json from a reader; `name` is used in messages.
pub fn read_reflectors(r: impl IoRead, name: &str) -> Result<Vec<Reflector>, IoError> {
    parse_reflectors(&read_all(r, name)?, name)
}

/// Parse reflectors.json (or a scene.json's `scene.reflectors`).
pub fn parse_reflectors(bytes: &[u8], name: &str) -> Result<Vec<Reflector>, IoError> {
    let src = text(bytes, name)?;
    let file: FileJson = serde_json::from_str(src).map_err(|e| IoError::Bad {
        file: name.into(),
        line: e.line().max(1),
        col: e.column().max(1),
        column: None,
        message: format!("not a reflectors file: {e}"),
        hint: Some(format!(
            "write {{\"reflectors\": [...]}} or give the scene.json that `tagtwin simulate` writes; {HINT}"
        )),
    })?;
    let (list, key) = match (file.reflectors, file.scene.and_then(|s| s.reflectors)) {
        (Some(l), _) => (l, "reflectors"),
        (None, Some(l)) => (l, "scene.reflectors"),
        (None, None) => {
            return Err(IoError::Bad {
                file: name.into(),
                line: 1,
                col: 1,
                column: Some("reflectors".into()),
                message: "the JSON has neither 'reflectors' nor 'scene.reflectors'".into(),
                hint: Some(HINT.into()),
            });
        }
    };
    if list.is_empty() {
        let (line, col) = line_col(src, key_offset(src, "reflectors").unwrap_or(0));
        return Err(IoError::Bad {
            file: name.into(),
            line,
            col,
            column: Some(key.into()),
            message: "the list of reflectors is empty".into(),
            hint: Some("list at least one plane, or leave --reflectors out".into()),
        });
    }
    let starts = object_starts(src, key_offset(src, "reflectors").unwrap_or(0));
    let mut out = Vec::with_capacity(list.len());
    for (i, r) in list.into_iter().enumerate() {
        let at = starts.get(i).copied().unwrap_or(0);
        let bad = |field: &str, message: String, hint: &str| {
            let off = field_offset(src, at, field).unwrap_or(at);
            let (line, col) = line_col(src, off);
            IoError::Bad {
                file: name.into(),
                line,
                col,
                column: Some(format!("{key}[{i}].{field}")),
                message,
                hint: Some(hint.into()),
            }
        };
        let finite = |v: &[f64]| v.iter().all(|x| x.is_finite());
        if !finite(&r.origin) {
            return Err(bad(
                "origin",
                "origin is not finite".into(),
                "give a point on the plane in metres, world frame",
            ));
        }
        let Some(n) = unit(Vector3::from(r.normal), 1e-9).filter(|v| finite(v.as_slice())) else {
            return Err(bad(
                "normal",
                format!("normal {:?} is zero or not finite", r.normal),
                "give the plane's normal, pointing to the side that reflects",
            ));
        };
        let u = match r.u {
            Some(u) => {
                let u = Vector3::from(u);
                let along = u.dot(&n);
                let p = if along.abs() < 1e-12 {
                    u
                } else {
                    u - n * along
                };
                match unit(p, 1e-6).filter(|v| finite(v.as_slice())) {
                    Some(p) => p,
                    None => {
                        return Err(bad(
                            "u",
                            format!(
                                "u {:?} is zero, not finite or along the normal",
                                r.u.unwrap_or_default()
                            ),
                            "give a direction within the plane (the first axis of half_extent)",
                        ));
                    }
                }
            }
            None => {
                let a = if n.x.abs() < 0.9 {
                    Vector3::x()
                } else {
                    Vector3::y()
                };
                (a - n * a.dot(&n)).normalize()
            }
        };
        if let Some(h) = r.half_extent
            && !(h.iter().all(|v| v.is_finite() && *v > 0.0))
        {
            return Err(bad(
                "half_extent",
                format!("half extents {h:?} must be positive"),
                "give half the panel's size along u and along normal x u in metres, or null for an unbounded plane",
            ));
        }
        if !(r.coefficient.is_finite() && (-1.0..=1.0).contains(&r.coefficient)) {
            return Err(bad(
                "coefficient",
                format!(
                    "reflection coefficient {} is outside [-1, 1]",
                    r.coefficient
                ),
                "metal is about -0.9, a concrete floor about -0.4, a wooden board about -0.3",
            ));
        }
        if !(r.transmission_loss_db.is_finite() && r.transmission_loss_db >= 0.0) {
            return Err(bad(
                "transmission_loss_db",
                format!(
                    "transmission loss {} dB is negative or not finite",
                    r.transmission_loss_db
                ),
                "give the loss of a ray through the panel in dB (>= 0; 0 for a surface nothing is behind)",
            ));
        }
        out.push(Reflector {
            name: r.name.unwrap_or_else(|| format!("reflector-{i}")),
            origin: r.origin,
            normal: [n.x, n.y, n.z],
            u: [u.x, u.y, u.z],
            half_extent: r.half_extent,
            coefficient: r.coefficient,
            transmission_loss_db: r.transmission_loss_db,
        });
    }
    Ok(out)
}

/// Write reflectors.json.
pub fn write_reflectors(mut w: impl Write, reflectors: &[Reflector]) -> std::io::Result<()> {
    serde_json::to_writer_pretty(&mut w, &OutFile { reflectors })?;
    w.write_all(b"\n")?;
    w.flush()
}

/// Write reflectors.json to `path`, atomically.
pub fn write_reflectors_file(
    path: impl AsRef<Path>,
    reflectors: &[Reflector],
) -> Result<(), IoError> {
    write_atomic(path.as_ref(), |w| write_reflectors(w, reflectors))
}

/// `v` scaled to unit length (kept bit for bit when it already is one, so
/// files round-trip); `None` when shorter than `min`.
fn unit(v: Vector3<f64>, min: f64) -> Option<Vector3<f64>> {
    let n = v.norm();
    if n.is_nan() || n <= min {
        return None;
    }
    Some(if (n - 1.0).abs() < 1e-12 { v } else { v / n })
}

/// 1-based line and character column of byte offset `off`.
fn line_col(src: &str, off: usize) -> (usize, usize) {
    let before = &src[..off.min(src.len())];
    let line = before.matches('\n').count() + 1;
    let col = before.rsplit('\n').next().map_or(0, |l| l.chars().count()) + 1;
    (line, col)
}

/// Walk the JSON text from `from`, calling `f(offset, byte)` on every byte
/// outside string literals and on the opening quote of each (the inside of
/// a string is skipped); `f` returns false to stop.
fn scan(src: &str, from: usize, mut f: impl FnMut(usize, u8) -> bool) {
    let b = src.as_bytes();
    let mut i = from;
    while i < b.len() {
        if b[i] == b'"' {
            if !f(i, b'"') {
                return;
            }
            i += 1;
            while i < b.len() && b[i] != b'"' {
                i += if b[i] == b'\\' { 2 } else { 1 };
            }
            i += 1;
            continue;
        }
        if !f(i, b[i]) {
            return;
        }
        i += 1;
    }
}

/// Offset of the first key `"key"` (followed by a colon).
fn key_offset(src: &str, key: &str) -> Option<usize> {
    let pat = format!("\"{key}\"");
    let mut found = None;
    scan(src, 0, |i, c| {
        if c == b'"'
            && src[i..].starts_with(&pat)
            && src[i + pat.len()..].trim_start().starts_with(':')
        {
            found = Some(i);
            return false;
        }
        true
    });
    found
}

/// Offsets of the objects that are direct elements of the array after
/// the key at `key_at`.
fn object_starts(src: &str, key_at: usize) -> Vec<usize> {
    let mut out = Vec::new();
    let mut depth = 0i32;
    let mut started = false;
    // From the key itself: its string is skipped like any other.
    scan(src, key_at, |i, c| {
        match c {
            b'[' | b'{' => {
                if c == b'[' && !started {
                    started = true;
                    depth = 1;
                    return true;
                }
                if started {
                    if c == b'{' && depth == 1 {
                        out.push(i);
                    }
                    depth += 1;
                }
            }
            b']' | b'}' if started => {
                depth -= 1;
                if depth == 0 {
                    return false;
                }
            }
            _ => {}
        }
        true
    });
    out
}

/// Offset of `"field"` inside the object starting at `at`.
fn field_offset(src: &str, at: usize, field: &str) -> Option<usize> {
    let pat = format!("\"{field}\"");
    let mut depth = 0i32;
    let mut found = None;
    scan(src, at, |i, c| {
        match c {
            b'{' | b'[' => depth += 1,
            b'}' | b']' => {
                depth -= 1;
                if depth <= 0 {
                    return false;
                }
            }
            b'"' if depth == 1 && src[i..].starts_with(&pat) => {
                found = Some(i);
                return false;
            }
            _ => {}
        }
        true
    });
    found
}

#[cfg(test)]
mod tests {
    use super::*;

    const GOOD: &str = r#"{"reflectors": [
  {"name": "floor", "origin": [0, 0, 0], "normal": [0, 0, 2], "coefficient": -0.4},
  {"name": "back", "origin": [0, 0.4, 0.9], "normal": [0, -1, 0], "u": [1, 0, 0.5],
   "half_extent": [0.7, 0.9], "coefficient": -0.7, "transmission_loss_db": 20}
]}"#;

    #[test]
    fn reads_normalizes_and_round_trips() {
        let r = parse_reflectors(GOOD.as_bytes(), "r.json").unwrap();
        assert_eq!(r.len(), 2);
        assert_eq!(r[0].normal, [0.0, 0.0, 1.0]);
        assert_eq!(r[0].half_extent, None);
        assert_eq!(r[0].transmission_loss_db, 0.0);
        // u projected into the plane of normal -y.
        assert_eq!(r[1].u, [1.0 / 1.25f64.sqrt(), 0.0, 0.5 / 1.25f64.sqrt()]);
        let mut buf = Vec::new();
        write_reflectors(&mut buf, &r).unwrap();
        assert_eq!(parse_reflectors(&buf, "out.json").unwrap(), r);
    }

    #[test]
    fn scene_json_reflectors_are_read() {
        let js = r#"{"scenario": "x", "scene": {"fixtures": [], "reflectors": [
            {"name": "floor", "origin": [0,0,0], "normal": [0,0,1], "u": [1,0,0],
             "half_extent": null, "coefficient": -0.4, "transmission_loss_db": 0.0}]}}"#;
        let r = parse_reflectors(js.as_bytes(), "scene.json").unwrap();
        assert_eq!(r[0].name, "floor");
    }

    #[test]
    fn bad_values_name_line_column_and_field() {
        let cases = [
            (
                GOOD.replace("[0, 0, 2]", "[0, 0, 0]"),
                2,
                "reflectors[0].normal",
                "zero",
            ),
            (
                GOOD.replace("-0.7", "-1.7"),
                4,
                "reflectors[1].coefficient",
                "outside",
            ),
            (
                GOOD.replace("[0.7, 0.9]", "[0.7, 0]"),
                4,
                "reflectors[1].half_extent",
                "positive",
            ),
            (
                GOOD.replace("\"u\": [1, 0, 0.5]", "\"u\": [0, 2, 0]"),
                3,
                "reflectors[1].u",
                "along",
            ),
            (
                GOOD.replace(": 20}", ": -3}"),
                4,
                "reflectors[1].transmission_loss_db",
                "negative",
            ),
        ];
        for (src, line, field, word) in cases {
            let e = parse_reflectors(src.as_bytes(), "r.json").unwrap_err();
            let msg = e.to_string();
            match e {
                IoError::Bad {
                    line: l,
                    column: Some(c),
                    ..
                } => {
                    assert_eq!((l, c.as_str()), (line, field), "{msg}");
                }
                other => panic!("{other}"),
            }
            assert!(msg.contains(word) && msg.starts_with("r.json:"), "{msg}");
        }
    }

    #[test]
    fn syntax_errors_empty_lists_and_missing_keys() {
        let e = parse_reflectors(b"{\"reflectors\": [\n {\"origin\": [0,0,0], \"normal\": [0,0,1], \"coefficient\": -0.4, \"colour\": 1}]}", "r.json")
            .unwrap_err()
            .to_string();
        assert!(e.starts_with("r.json:2:") && e.contains("colour"), "{e}");
        let e = parse_reflectors(b"{\"reflectors\": []}", "r.json")
            .unwrap_err()
            .to_string();
        assert!(e.contains("empty"), "{e}");
        let e = parse_reflectors(b"{\"scene\": {}}", "r.json")
            .unwrap_err()
            .to_string();
        assert!(e.contains("neither"), "{e}");
        let e = parse_reflectors(b"[1, 2", "r.json")
            .unwrap_err()
            .to_string();
        assert!(e.starts_with("r.json:1:"), "{e}");
    }
}
