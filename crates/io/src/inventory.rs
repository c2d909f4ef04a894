//! inventory.csv and inventory.json: every tag with the zone it was filed
//! under and the confidence (docs/FORMATS.md, "inventory").
//!
//! CSV columns: `epc,zone,zone_kind,confidence,distance_to_zone_m,x,y,z,
//! sigma_x,sigma_y,sigma_z,n_reads,method,in_twin,note`. The JSON holds
//! the same rows under `items` plus a per-zone count under `zones`.

use std::collections::BTreeMap;
use std::io::Write;
use std::path::Path;

use serde_json::{Value, json};
use tagtwin_core::InventoryItem;

use crate::csvx::{Table, opt_num, push_cell};
use crate::error::IoError;
use crate::input::text;
use crate::ranges;
use crate::tags::triple;

/// The header of inventory.csv.
pub const INVENTORY_HEADER: &str = "epc,zone,zone_kind,confidence,distance_to_zone_m,x,y,z,sigma_x,sigma_y,sigma_z,n_reads,method,in_twin,note";

/// Write inventory.csv.
pub fn write_inventory(mut w: impl Write, items: &[InventoryItem]) -> std::io::Result<()> {
    writeln!(w, "{INVENTORY_HEADER}")?;
    let mut line = String::new();
    for it in items {
        line.clear();
        line.push_str(&it.epc.to_string());
        line.push(',');
        push_cell(&mut line, it.zone.as_deref().unwrap_or(""));
        line.push(',');
        push_cell(&mut line, &it.zone_kind);
        for v in [it.confidence, it.distance_to_zone_m] {
            line.push(',');
            line.push_str(&opt_num(v));
        }
        for v in [it.position, it.sigma] {
            for k in 0..3 {
                line.push(',');
                line.push_str(&opt_num(v.map(|v| v[k])));
            }
        }
        line.push(',');
        line.push_str(&it.n_reads.to_string());
        line.push(',');
        push_cell(&mut line, &it.method);
        line.push(',');
        line.push_str(if it.in_twin { "true" } else { "false" });
        line.push(',');
        push_cell(&mut line, it.note.as_deref().unwrap_or(""));
        line.push('\n');
        w.write_all(line.as_bytes())?;
    }
    w.flush()
}

/// Parse inventory.csv (what [`write_inventory`] writes; columns by name).
pub fn parse_inventory(bytes: &[u8], name: &str) -> Result<Vec<InventoryItem>, IoError> {
    let text = text(bytes, name)?;
    let mut t = Table::new(name, text)?;
    let c_epc = t.require("epc")?;
    let c_zone = t.require("zone")?;
    let c_kind = t.find("zone_kind");
    let c_conf = t.find("confidence");
    let c_dist = t.find("distance_to_zone_m");
    let c_pos = [t.find("x"), t.find("y"), t.find("z")];
    let c_sig = [t.find("sigma_x"), t.find("sigma_y"), t.find("sigma_z")];
    let c_n = t.find("n_reads");
    let c_m = t.find("method");
    let c_in = t.find("in_twin");
    let c_note = t.find("note");
    let opt_text = |t: &Table<'_>, c: Option<usize>| {
        c.map(|i| t.cell(i))
            .filter(|s| !s.is_empty())
            .map(str::to_string)
    };
    let mut out = Vec::new();
    while t.next_row()? {
        let in_twin = match c_in.map(|i| t.cell(i)) {
            None | Some("true") => true,
            Some("false") => false,
            Some(s) => {
                return Err(t.bad(
                    c_in.unwrap_or(0),
                    format!("'{s}' is not true or false"),
                    "write true or false",
                ));
            }
        };
        let confidence = t.f64_opt(c_conf)?;
        if let Some(c) = confidence.filter(|c| !(0.0..=1.0).contains(c)) {
            return Err(t.bad(
                c_conf.unwrap_or(0),
                format!("confidence {c} is outside 0..1"),
                "write a probability between 0 and 1, or leave the cell empty",
            ));
        }
        out.push(InventoryItem {
            epc: t.epc(c_epc)?,
            zone: opt_text(&t, Some(c_zone)),
            zone_kind: opt_text(&t, c_kind).unwrap_or_default(),
            confidence,
            distance_to_zone_m: t.f64_opt_in(c_dist, &ranges::LENGTH_M)?,
            position: triple(&t, c_pos, "the position x, y, z", &ranges::COORD_M)?,
            sigma: triple(
                &t,
                c_sig,
                "the uncertainty sigma_x, sigma_y, sigma_z",
                &ranges::SIGMA_M,
            )?,
            n_reads: t.u64_opt(c_n)?.unwrap_or(0) as usize,
            method: opt_text(&t, c_m).unwrap_or_default(),
            in_twin,
            note: opt_text(&t, c_note),
        });
    }
    Ok(out)
}

/// inventory.json: `{"items": [...], "zones": {"name": count, ...},
/// "unzoned": count}`.
pub fn inventory_json(items: &[InventoryItem]) -> Value {
    let v3 = |v: Option<nalgebra::Vector3<f64>>| v.map(|v| [v.x, v.y, v.z]);
    let mut zones: BTreeMap<&str, usize> = BTreeMap::new();
    let mut unzoned = 0;
    let rows: Vec<Value> = items
        .iter()
        .map(|it| {
            match &it.zone {
                Some(z) => *zones.entry(z.as_str()).or_default() += 1,
                None => unzoned += 1,
            }
            json!({
                "epc": it.epc.to_string(),
                "zone": it.zone,
                "zone_kind": it.zone_kind,
                "confidence": it.confidence,
                "distance_to_zone_m": it.distance_to_zone_m,
                "position": v3(it.position),
                "sigma": v3(it.sigma),
                "n_reads": it.n_reads,
                "method": it.method,
                "in_twin": it.in_twin,
                "note": it.note,
            })
        })
        .collect();
    json!({"items": rows, "zones": zones, "unzoned": unzoned})
}

/// Write inventory.csv and inventory.json into memory (for a writer that
/// places several files at once).
pub fn inventory_bytes(items: &[InventoryItem]) -> (Vec<u8>, Vec<u8>) {
    let mut csv = Vec::new();
    let mut js = Vec::new();
    // Writing into a Vec cannot fail.
    let _ = write_inventory(&mut csv, items);
    let _ = crate::json::write_json(&mut js, &inventory_json(items));
    (csv, js)
}

/// Write an inventory.csv file atomically.
pub fn write_inventory_file(
    path: impl AsRef<Path>,
    items: &[InventoryItem],
) -> Result<(), IoError> {
    crate::atomic::write_atomic(path.as_ref(), |w| write_inventory(w, items))
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;
    use nalgebra::Vector3;

    fn items() -> Vec<InventoryItem> {
        vec![
            InventoryItem {
                epc: "3034abcd".parse().unwrap(),
                zone: Some("rack, left".into()),
                zone_kind: "rack".into(),
                confidence: Some(0.875),
                distance_to_zone_m: Some(0.0),
                position: Some(Vector3::new(1.25, -0.5, 0.75)),
                sigma: Some(Vector3::new(0.1, 0.2, 0.05)),
                n_reads: 42,
                method: "pf".into(),
                in_twin: true,
                note: None,
            },
            InventoryItem {
                epc: "3034abce".parse().unwrap(),
                zone: None,
                zone_kind: String::new(),
                confidence: None,
                distance_to_zone_m: None,
                position: None,
                sigma: None,
                n_reads: 1,
                method: "pf".into(),
                in_twin: false,
                note: Some("not localized: \"one read\"".into()),
            },
        ]
    }

    #[test]
    fn csv_round_trip_and_json_counts() {
        let it = items();
        let (csv, js) = inventory_bytes(&it);
        assert_eq!(parse_inventory(&csv, "inventory.csv").unwrap(), it);
        let v: Value = serde_json::from_slice(&js).unwrap();
        assert_eq!(v["zones"]["rack, left"], 1);
        assert_eq!(v["unzoned"], 1);
        assert_eq!(v["items"][0]["position"][0], 1.25);
    }

    #[test]
    fn bad_cells_are_located() {
        let csv = format!("{INVENTORY_HEADER}\n3034abcd,r,,1.5,,,,,,,,1,pf,true,\n");
        let e = parse_inventory(csv.as_bytes(), "inv.csv")
            .unwrap_err()
            .to_string();
        assert!(
            e.starts_with("inv.csv:2:13 (column 'confidence'): confidence 1.5 is outside 0..1"),
            "{e}"
        );
        let csv = format!("{INVENTORY_HEADER}\n3034abcd,r,,,,,,,,,,1,pf,yes,\n");
        let e = parse_inventory(csv.as_bytes(), "inv.csv")
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("(column 'in_twin'): 'yes' is not true or false"),
            "{e}"
        );
    }
}
