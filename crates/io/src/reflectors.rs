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
//! loss is an error at the line and column of the offending value.

use std::io::{Read as IoRead, Write};
use std::path::Path;

use nalgebra::Vector3;
use serde::{Deserialize, Serialize};
use serde_json::value::RawValue;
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

/// [`FileJson`] with each list left as JSON text, to find where a reflector
/// or one of its fields stands in the file once the typed parse has passed.
#[derive(Deserialize)]
struct FileRaw<'a> {
    #[serde(borrow, default)]
    reflectors: Option<&'a RawValue>,
    #[serde(borrow, default)]
    scene: Option<SceneRaw<'a>>,
}

#[derive(Deserialize)]
struct SceneRaw<'a> {
    #[serde(borrow, default)]
    reflectors: Option<&'a RawValue>,
}

/// Which key holds the list of reflectors.
#[derive(Clone, Copy)]
enum ListKey {
    /// `reflectors` (a reflectors.json).
    Top,
    /// `scene.reflectors` (a scene.json).
    Scene,
}

impl ListKey {
    /// The key's path, as messages name it.
    fn name(self) -> &'static str {
        match self {
            ListKey::Top => "reflectors",
            ListKey::Scene => "scene.reflectors",
        }
    }
}

/// Where the list of reflectors, and each reflector, stands in the text.
struct Positions<'a> {
    list: Option<&'a RawValue>,
    items: Vec<&'a RawValue>,
}

impl<'a> Positions<'a> {
    /// The raw list at `key` and its elements; empty when the text does not
    /// parse (which the typed parse before this has ruled out).
    fn find(src: &'a str, key: ListKey) -> Self {
        let file: Option<FileRaw<'a>> = serde_json::from_str(src).ok();
        let list = file.and_then(|f| match key {
            ListKey::Top => f.reflectors,
            ListKey::Scene => f.scene.and_then(|s| s.reflectors),
        });
        let items = list
            .and_then(|l| serde_json::from_str::<Vec<&'a RawValue>>(l.get()).ok())
            .unwrap_or_default();
        Positions { list, items }
    }

    /// Byte offset of the list's `[` (0 when unknown).
    fn list_offset(&self, src: &str) -> usize {
        self.list.map_or(0, |l| offset_in(src, l.get()))
    }

    /// Byte offset of the value of `field` of reflector `i`, else of the
    /// reflector's `{`, else 0.
    fn field_offset(&self, src: &str, i: usize, field: &str) -> usize {
        let Some(item) = self.items.get(i) else {
            return 0;
        };
        serde_json::from_str::<std::collections::BTreeMap<String, &RawValue>>(item.get())
            .ok()
            .and_then(|fields| fields.get(field).map(|v| offset_in(src, v.get())))
            .unwrap_or_else(|| offset_in(src, item.get()))
    }
}

/// Byte offset of `part`, a slice borrowed from `src`, within `src`.
fn offset_in(src: &str, part: &str) -> usize {
    (part.as_ptr() as usize)
        .checked_sub(src.as_ptr() as usize)
        .filter(|off| *off <= src.len())
        .unwrap_or(0)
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
        (Some(l), _) => (l, ListKey::Top),
        (None, Some(l)) => (l, ListKey::Scene),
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
    let at = Positions::find(src, key);
    let key = key.name();
    if list.is_empty() {
        let (line, col) = line_col(src, at.list_offset(src));
        return Err(IoError::Bad {
            file: name.into(),
            line,
            col,
            column: Some(key.into()),
            message: "the list of reflectors is empty".into(),
            hint: Some("list at least one plane, or leave --reflectors out".into()),
        });
    }
    let mut out = Vec::with_capacity(list.len());
    for (i, r) in list.into_iter().enumerate() {
        let bad = |field: &str, message: String, hint: &str| {
            let (line, col) = line_col(src, at.field_offset(src, i, field));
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
        if !r.origin.iter().all(|x| crate::ranges::COORD_M.contains(*x)) {
            return Err(bad(
                "origin",
                format!(
                    "origin {:?} is not finite or more than 10 km from the world origin",
                    r.origin
                ),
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
            // The error points at the field's value on that line.
            let key = format!("\"{}\": ", field.rsplit('.').next().unwrap());
            let text = src.lines().nth(line - 1).unwrap();
            let value_col = text.find(&key).unwrap() + key.len() + 1;
            match e {
                IoError::Bad {
                    line: l,
                    col,
                    column: Some(c),
                    ..
                } => {
                    assert_eq!((l, col, c.as_str()), (line, value_col, field), "{msg}");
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
        assert!(e.contains("empty") && e.starts_with("r.json:1:16 "), "{e}");
        let e = parse_reflectors(b"{\"scene\": {\"reflectors\":\n  []}}", "r.json")
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("empty") && e.starts_with("r.json:2:3 (column 'scene.reflectors')"),
            "{e}"
        );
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
