//! Message definitions as bags carry them (ROS 1 `message_definition`,
//! MCAP `ros1msg` / `ros2msg` schemas, rosbag2 `message_definitions`): the
//! main type's fields, then each dependency after a line of `=` and
//! `MSG: pkg/Type` (wiki.ros.org/msg, design.ros2.org "Interface
//! definition"); and a decoder of any message from them into [`Value`]s.

use std::collections::HashMap;

use crate::known::base_type;
use crate::wire::{Cursor, WireError};

/// A primitive field type.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Prim {
    /// bool
    Bool,
    /// int8, byte (ROS 1)
    I8,
    /// uint8, char (ROS 1), byte (ROS 2)
    U8,
    /// int16
    I16,
    /// uint16
    U16,
    /// int32
    I32,
    /// uint32
    U32,
    /// int64
    I64,
    /// uint64
    U64,
    /// float32
    F32,
    /// float64
    F64,
    /// string (bounded or not)
    Str,
    /// ROS 1 time
    Time,
    /// ROS 1 duration
    Duration,
}

fn prim(t: &str) -> Option<Prim> {
    Some(match t {
        "bool" => Prim::Bool,
        "int8" => Prim::I8,
        "uint8" | "char" => Prim::U8,
        "byte" => Prim::U8,
        "int16" => Prim::I16,
        "uint16" => Prim::U16,
        "int32" => Prim::I32,
        "uint32" => Prim::U32,
        "int64" => Prim::I64,
        "uint64" => Prim::U64,
        "float32" => Prim::F32,
        "float64" => Prim::F64,
        "time" => Prim::Time,
        "duration" => Prim::Duration,
        s if s == "string" || s.starts_with("string<=") => Prim::Str,
        _ => return None,
    })
}

/// A field's type.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum Kind {
    /// A primitive.
    Prim(Prim),
    /// A message, by its `pkg/Type` name.
    Msg(String),
}

/// One value or an array.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Arity {
    /// A single value.
    One,
    /// `T[N]`.
    Fixed(usize),
    /// `T[]` or `T[<=N]`.
    Seq,
}

/// One field of a message.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Field {
    /// Its name.
    pub name: String,
    /// Its type.
    pub kind: Kind,
    /// Scalar or array.
    pub arity: Arity,
    /// The type as written.
    pub written: String,
}

/// The definitions of a type and its dependencies.
#[derive(Clone, Debug, Default)]
pub struct Registry {
    /// Fields per `pkg/Type`.
    pub defs: HashMap<String, Vec<Field>>,
}

const ROS1_HEADER: &str = "uint32 seq\ntime stamp\nstring frame_id";
const ROS2_HEADER: &str = "builtin_interfaces/Time stamp\nstring frame_id";
const ROS2_TIME: &str = "int32 sec\nuint32 nanosec";

impl Registry {
    /// Parse the definition text of `main_type` (`ros2 = true` for ROS 2's
    /// header and time).
    pub fn parse(main_type: &str, text: &str, ros2: bool) -> Result<Registry, String> {
        let mut reg = Registry::default();
        let mut name = base_type(main_type);
        let mut body = String::new();
        let mut sections = Vec::new();
        for line in text.lines() {
            let t = line.trim();
            if t.len() >= 3 && t.chars().all(|c| c == '=') {
                sections.push((name.clone(), std::mem::take(&mut body)));
                name = String::new();
                continue;
            }
            if name.is_empty() {
                if let Some(n) = t.strip_prefix("MSG:") {
                    name = base_type(n.trim());
                    continue;
                }
                if t.is_empty() {
                    continue;
                }
                return Err(format!(
                    "a section after '===' without 'MSG: pkg/Type': '{t}'"
                ));
            }
            body.push_str(line);
            body.push('\n');
        }
        sections.push((name, body));
        for (n, b) in sections {
            if !n.is_empty() {
                let f = parse_fields(&n, &b)?;
                reg.defs.insert(n, f);
            }
        }
        let builtins: [(&str, &str); 2] = if ros2 {
            [
                ("std_msgs/Header", ROS2_HEADER),
                ("builtin_interfaces/Time", ROS2_TIME),
            ]
        } else {
            [("std_msgs/Header", ROS1_HEADER), ("", "")]
        };
        for (n, b) in builtins {
            if !n.is_empty() && !reg.defs.contains_key(n) {
                reg.defs.insert(n.into(), parse_fields(n, b)?);
            }
        }
        if ros2 && !reg.defs.contains_key("builtin_interfaces/Duration") {
            reg.defs.insert(
                "builtin_interfaces/Duration".into(),
                parse_fields("builtin_interfaces/Duration", ROS2_TIME)?,
            );
        }
        reg.check(&base_type(main_type))?;
        Ok(reg)
    }

    fn check(&self, ty: &str) -> Result<(), String> {
        let mut stack = vec![ty.to_string()];
        let mut seen = std::collections::HashSet::new();
        while let Some(t) = stack.pop() {
            if !seen.insert(t.clone()) {
                continue;
            }
            let fields = self
                .defs
                .get(&t)
                .ok_or_else(|| format!("the definition lacks the type '{t}'"))?;
            for f in fields {
                if let Kind::Msg(m) = &f.kind {
                    stack.push(m.clone());
                }
            }
        }
        Ok(())
    }

    /// Every field path of `ty` with its written type (arrays as `name[]`).
    pub fn field_paths(&self, ty: &str) -> Vec<(String, String)> {
        let mut out = Vec::new();
        self.paths_into(&base_type(ty), "", &mut out, 0);
        out
    }

    fn paths_into(&self, ty: &str, prefix: &str, out: &mut Vec<(String, String)>, depth: usize) {
        let Some(fields) = self.defs.get(ty) else {
            return;
        };
        for f in fields {
            let arr = if f.arity == Arity::One { "" } else { "[]" };
            let p = format!("{prefix}{}{arr}", f.name);
            out.push((p.clone(), f.written.clone()));
            if let Kind::Msg(m) = &f.kind
                && depth < 8
            {
                self.paths_into(m, &format!("{p}."), out, depth + 1);
            }
        }
    }

    /// Decode a message of type `ty`.
    pub fn decode(&self, ty: &str, c: &mut Cursor<'_>) -> Result<Value, WireError> {
        self.decode_msg(&base_type(ty), c)
    }

    fn decode_msg(&self, ty: &str, c: &mut Cursor<'_>) -> Result<Value, WireError> {
        let Some(fields) = self.defs.get(ty) else {
            return Err(WireError {
                offset: c.offset(),
                what: format!("no definition of '{ty}'"),
            });
        };
        let mut out = Vec::with_capacity(fields.len());
        for f in fields {
            let v = match f.arity {
                Arity::One => self.decode_one(&f.kind, c)?,
                Arity::Fixed(n) => self.decode_array(&f.kind, n, c)?,
                Arity::Seq => {
                    let n = c.u32()? as usize;
                    if n > c.remaining() {
                        return Err(WireError {
                            offset: c.offset(),
                            what: format!(
                                "field '{}' has {n} elements, more than bytes left",
                                f.name
                            ),
                        });
                    }
                    self.decode_array(&f.kind, n, c)?
                }
            };
            out.push((f.name.clone(), v));
        }
        Ok(Value::Msg(out))
    }

    fn decode_array(&self, k: &Kind, n: usize, c: &mut Cursor<'_>) -> Result<Value, WireError> {
        if *k == Kind::Prim(Prim::U8) {
            return Ok(Value::Bytes(c.bytes(n)?.to_vec()));
        }
        let mut v = Vec::with_capacity(n.min(1 << 16));
        for _ in 0..n {
            v.push(self.decode_one(k, c)?);
        }
        Ok(Value::List(v))
    }

    fn decode_one(&self, k: &Kind, c: &mut Cursor<'_>) -> Result<Value, WireError> {
        Ok(match k {
            Kind::Msg(m) => self.decode_msg(m, c)?,
            Kind::Prim(p) => match p {
                Prim::Bool => Value::Bool(c.u8()? != 0),
                Prim::I8 => Value::Int(c.i8()? as i64),
                Prim::U8 => Value::Int(c.u8()? as i64),
                Prim::I16 => Value::Int(c.i16()? as i64),
                Prim::U16 => Value::Int(c.u16()? as i64),
                Prim::I32 => Value::Int(c.i32()? as i64),
                Prim::U32 => Value::Int(c.u32()? as i64),
                Prim::I64 => Value::Int(c.i64()?),
                Prim::U64 => Value::Int(c.u64()? as i64),
                Prim::F32 => Value::Float(c.f32()? as f64),
                Prim::F64 => Value::Float(c.f64()?),
                Prim::Str => Value::Str(c.string()?.to_string()),
                Prim::Time | Prim::Duration => {
                    let s = c.i32()? as i64;
                    let n = c.u32()? as i64;
                    Value::Time(s * 1_000_000_000 + n)
                }
            },
        })
    }
}

fn parse_fields(owner: &str, body: &str) -> Result<Vec<Field>, String> {
    let pkg = owner.split('/').next().unwrap_or("");
    let mut out = Vec::new();
    for (i, line) in body.lines().enumerate() {
        let t = line.split('#').next().unwrap_or("").trim();
        if t.is_empty() {
            continue;
        }
        let mut it = t.split_whitespace();
        let (Some(ty), Some(rest)) = (it.next(), it.next()) else {
            return Err(format!("{owner}, line {}: '{t}' is not 'type name'", i + 1));
        };
        // Constants: `int32 X=1` / `string S = a`.
        if rest.contains('=') || it.clone().next().is_some_and(|x| x.starts_with('=')) {
            continue;
        }
        let (base, arity) = match ty.find('[') {
            Some(b) => {
                let inner = ty[b + 1..].trim_end_matches(']');
                let ar = if inner.is_empty() || inner.starts_with("<=") {
                    Arity::Seq
                } else {
                    Arity::Fixed(inner.parse().map_err(|_| {
                        format!("{owner}, line {}: bad array size in '{ty}'", i + 1)
                    })?)
                };
                (&ty[..b], ar)
            }
            None => (ty, Arity::One),
        };
        let kind = match prim(base) {
            Some(p) => Kind::Prim(p),
            None if base == "wstring" || base.starts_with("wstring<=") => {
                return Err(format!("{owner}: wstring fields are not supported"));
            }
            None if base == "Header" => Kind::Msg("std_msgs/Header".into()),
            None if base.contains('/') => Kind::Msg(base_type(base)),
            None => Kind::Msg(format!("{pkg}/{base}")),
        };
        out.push(Field {
            name: rest.to_string(),
            kind,
            arity,
            written: ty.to_string(),
        });
    }
    Ok(out)
}

/// A decoded value.
#[derive(Clone, Debug, PartialEq)]
pub enum Value {
    /// bool
    Bool(bool),
    /// Any integer.
    Int(i64),
    /// float32 / float64
    Float(f64),
    /// string
    Str(String),
    /// uint8[] / uint8[N]
    Bytes(Vec<u8>),
    /// time / duration / builtin_interfaces Time, ns
    Time(i64),
    /// Other arrays.
    List(Vec<Value>),
    /// A message: its fields in order.
    Msg(Vec<(String, Value)>),
}

impl Value {
    /// The field `name` of a message value.
    pub fn get(&self, name: &str) -> Option<&Value> {
        match self {
            Value::Msg(f) => f.iter().find(|x| x.0 == name).map(|x| &x.1),
            _ => None,
        }
    }

    /// A dotted path (`a.b.c`).
    pub fn path(&self, path: &str) -> Option<&Value> {
        let mut v = self;
        for p in path.split('.').filter(|p| !p.is_empty()) {
            v = v.get(p)?;
        }
        Some(v)
    }

    /// As a number (ints, floats, bools; times as seconds).
    pub fn as_f64(&self) -> Option<f64> {
        match self {
            Value::Int(i) => Some(*i as f64),
            Value::Float(f) => Some(*f),
            Value::Bool(b) => Some(*b as u8 as f64),
            Value::Time(t) => Some(crate::known::stamp_s(*t)),
            Value::Msg(_) => {
                // builtin_interfaces/Time as a message
                match (self.get("sec")?, self.get("nanosec")?) {
                    (Value::Int(s), Value::Int(n)) => s
                        .checked_mul(1_000_000_000)
                        .and_then(|ns| ns.checked_add(*n))
                        .map(crate::known::stamp_s),
                    (s, n) => Some(s.as_f64()? + n.as_f64()? * 1e-9),
                }
            }
            _ => None,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::wire::Encoding;

    #[test]
    fn parses_ros1_definition_with_dependencies_and_constants() {
        let text = "Header header\nuint8 KIND=3\nTagRead[] tags\nstring reader # comment\n\
================================================================================\n\
MSG: std_msgs/Header\nuint32 seq\ntime stamp\nstring frame_id\n\
================================================================================\n\
MSG: rfid_msgs/TagRead\nuint8[] epc\nfloat32 rssi\nint32[2] pair\n";
        let reg = Registry::parse("rfid_msgs/Reads", text, false).expect("parses");
        let paths: Vec<String> = reg
            .field_paths("rfid_msgs/Reads")
            .into_iter()
            .map(|p| p.0)
            .collect();
        assert!(paths.contains(&"tags[].rssi".to_string()), "{paths:?}");
        assert!(!paths.iter().any(|p| p.contains("KIND")));
        // one message: seq 1, stamp 2.5 s, frame "a", 1 tag (epc 0xab 0xcd, rssi -50, pair 1 2), reader "r"
        let mut b = Vec::new();
        for v in [1u32, 2, 500_000_000, 1] {
            b.extend_from_slice(&v.to_le_bytes());
        }
        b.push(b'a');
        b.extend_from_slice(&1u32.to_le_bytes());
        b.extend_from_slice(&2u32.to_le_bytes());
        b.extend_from_slice(&[0xab, 0xcd]);
        b.extend_from_slice(&(-50.0f32).to_le_bytes());
        b.extend_from_slice(&1i32.to_le_bytes());
        b.extend_from_slice(&2i32.to_le_bytes());
        b.extend_from_slice(&1u32.to_le_bytes());
        b.push(b'r');
        let mut c = Cursor::new(&b, Encoding::Ros1).expect("cursor");
        let v = reg.decode("rfid_msgs/Reads", &mut c).expect("decodes");
        assert_eq!(c.remaining(), 0);
        assert_eq!(v.path("header.stamp").and_then(Value::as_f64), Some(2.5));
        let Some(Value::List(tags)) = v.get("tags") else {
            panic!("tags")
        };
        assert_eq!(tags[0].get("epc"), Some(&Value::Bytes(vec![0xab, 0xcd])));
        assert_eq!(tags[0].get("rssi").and_then(Value::as_f64), Some(-50.0));
    }
}
