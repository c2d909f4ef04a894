//! RFID reads from a driver's own message type: the type is decoded from
//! the definition the log carries, and `--reads-map` names which field
//! fills which reads.csv column (`epc=tag.epc,rssi_dbm=tag.rssi,...`). A
//! field under an array (`tags[].epc`) gives one read per element.

use tagtwin_core::{Epc, Read, ReadLog, TagId};

use crate::bag::Connection;
use crate::error::BagError;
use crate::msgdef::{Registry, Value};
use crate::wire::{Cursor, Encoding, WireError};

/// The reads.csv columns a field can fill.
pub const COLUMNS: &[&str] = &[
    "time_s",
    "epc",
    "antenna",
    "rssi_dbm",
    "phase_rad",
    "frequency_hz",
    "tx_power_dbm",
    "round",
];

/// `column=field` pairs.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct ReadsMap {
    /// In the order given.
    pub pairs: Vec<(String, String)>,
}

impl std::str::FromStr for ReadsMap {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        let mut pairs: Vec<(String, String)> = Vec::new();
        for part in s.split(',').map(str::trim).filter(|p| !p.is_empty()) {
            let Some((col, field)) = part.split_once('=') else {
                return Err(format!("'{part}' is not column=field"));
            };
            let (col, field) = (col.trim(), field.trim());
            if !COLUMNS.contains(&col) {
                return Err(format!(
                    "'{col}' is not a reads.csv column this can fill ({})",
                    COLUMNS.join(", ")
                ));
            }
            if pairs.iter().any(|p| p.0 == col) {
                return Err(format!("column '{col}' is mapped twice"));
            }
            if field.is_empty() {
                return Err(format!("column '{col}' has no field"));
            }
            pairs.push((col.into(), field.into()));
        }
        if !pairs.iter().any(|p| p.0 == "epc") {
            return Err("the map needs epc=FIELD".into());
        }
        Ok(ReadsMap { pairs })
    }
}

/// A compiled map for one topic.
#[derive(Clone, Debug)]
pub struct ReadsDecoder {
    registry: Registry,
    type_name: String,
    encoding: Encoding,
    /// The array the per-read fields sit under (`tags`), if any.
    array: Option<String>,
    /// `(column, path relative to the array element or the message)`.
    fields: Vec<(String, String, bool)>,
    header_stamp: bool,
}

impl ReadsDecoder {
    /// Check the map against the topic's definition.
    pub fn new(file: &str, c: &Connection, map: &ReadsMap) -> Result<ReadsDecoder, BagError> {
        let def_err = |m: String| BagError::Definition {
            file: file.into(),
            topic: c.topic.clone(),
            type_name: c.type_name.clone(),
            message: m,
        };
        let text = c.definition.as_deref().ok_or_else(|| {
            def_err(
                "the log carries no definition of this type (ROS 2 sqlite bags before Iron store none; record with a newer rosbag2 or as MCAP)"
                    .into(),
            )
        })?;
        let registry =
            Registry::parse(&c.type_name, text, c.encoding == Encoding::Cdr).map_err(def_err)?;
        let paths = registry.field_paths(&c.type_name);
        let listing = paths
            .iter()
            .map(|(p, t)| format!("  {p} ({t})"))
            .collect::<Vec<_>>()
            .join("\n");
        let field_err = |m: String| BagError::Field {
            file: file.into(),
            topic: c.topic.clone(),
            type_name: c.type_name.clone(),
            message: m,
            fields: listing.clone(),
        };
        let mut array: Option<String> = None;
        let mut fields = Vec::new();
        for (col, path) in &map.pairs {
            let Some((_, ty)) = paths.iter().find(|p| &p.0 == path) else {
                return Err(field_err(format!(
                    "--reads-map {col}={path}: the message has no field '{path}'"
                )));
            };
            let numeric = !matches!(ty.as_str(), "string")
                && !ty.starts_with("string<=")
                && !ty.ends_with(']');
            let time_like = ty == "time" || ty.ends_with("Time");
            let ok = match col.as_str() {
                "epc" => ty == "string" || ty.starts_with("uint8[") || ty.starts_with("char["),
                "time_s" => time_like || matches!(ty.as_str(), "float64" | "float32"),
                _ => numeric && !time_like,
            };
            if !ok {
                return Err(field_err(format!(
                    "--reads-map {col}={path}: field '{path}' is {ty}, which cannot fill {col} (epc: string or uint8[]; time_s: time or float seconds; others: numbers)"
                )));
            }
            let (arr, rel, under) = match path.rsplit_once("[].") {
                Some((a, r)) => (Some(a.to_string()), r.to_string(), true),
                None => (None, path.clone(), false),
            };
            if arr.as_deref().is_some_and(|a| a.contains("[]")) {
                return Err(field_err(format!(
                    "--reads-map {col}={path}: only one array level is supported"
                )));
            }
            if let Some(a) = arr {
                if array.as_ref().is_some_and(|x| x != &a) {
                    return Err(field_err(format!(
                        "--reads-map {col}={path}: fields under two different arrays"
                    )));
                }
                array = Some(a);
            }
            fields.push((col.clone(), rel, under));
        }
        let header_stamp = paths.iter().any(|p| p.0 == "header.stamp");
        Ok(ReadsDecoder {
            registry,
            type_name: c.type_name.clone(),
            encoding: c.encoding,
            array,
            fields,
            header_stamp,
        })
    }

    /// Decode one message into reads (one, or one per array element).
    pub fn decode(&self, data: &[u8], log_ns: u64, log: &mut ReadLog) -> Result<(), WireError> {
        let mut c = Cursor::new(data, self.encoding)?;
        let msg = self.registry.decode(&self.type_name, &mut c)?;
        let bad = |what: String| WireError { offset: 0, what };
        let default_time = if self.header_stamp {
            msg.path("header.stamp").and_then(Value::as_f64)
        } else {
            None
        }
        .unwrap_or(log_ns as f64 * 1e-9);
        let elements: Vec<&Value> = match &self.array {
            Some(a) => match msg.path(a) {
                Some(Value::List(v)) => v.iter().collect(),
                _ => Vec::new(),
            },
            None => vec![&msg],
        };
        for el in elements {
            let mut read = Read::new(default_time, TagId(0));
            let mut epc: Option<Epc> = None;
            for (col, rel, under) in &self.fields {
                let src = if *under { el } else { &msg };
                let Some(v) = src.path(rel) else {
                    return Err(bad(format!("field '{rel}' missing in the decoded message")));
                };
                if col == "epc" {
                    epc = Some(match v {
                        Value::Str(s) => Epc::parse_hex(s.trim())
                            .map_err(|e| bad(format!("epc '{s}' is not hex: {e}")))?,
                        Value::Bytes(b) => Epc::from_bytes(b),
                        _ => return Err(bad(format!("epc field '{rel}' is not text or bytes"))),
                    });
                    continue;
                }
                let Some(x) = v.as_f64().filter(|x| x.is_finite()) else {
                    return Err(bad(format!("field '{rel}' is not a finite number")));
                };
                match col.as_str() {
                    "time_s" => read.time_s = x,
                    "antenna" => read.antenna = x.max(1.0) as u32,
                    "rssi_dbm" => read.rssi_dbm = Some(x),
                    "phase_rad" => read.phase_rad = Some(x),
                    "frequency_hz" => read.frequency_hz = Some(x),
                    "tx_power_dbm" => read.tx_power_dbm = Some(x),
                    "round" if x >= 0.0 => read.round = Some(x as u64),
                    "round" => return Err(bad(format!("round field '{rel}' is negative: {x}"))),
                    _ => {}
                }
            }
            if let Some(e) = epc {
                log.push(&e, read);
            }
        }
        Ok(())
    }
}
