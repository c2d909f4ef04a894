//! The tagged objects found in a scan, from a tag-indexed object database
//! (Deyle et al., Fig. 7; `tagtwin objects`): which database objects the
//! scan read, how often, their bearing, as JSON and as a small
//! self-contained HTML page with their pictures.

use std::collections::{BTreeMap, HashSet};

use serde_json::{Value, json};
use tagtwin_core::ReadLog;
use tagtwin_core::text::escape_html;
use tagtwin_io::ObjectEntry;
use tagtwin_rfvision::bearing::BearingEstimate;

/// A database object the scan read.
#[derive(Clone, Debug)]
pub struct FoundObject<'a> {
    /// Its database entry.
    pub entry: &'a ObjectEntry,
    /// Reads of its tag.
    pub reads: usize,
    /// Its bearing, when bearings were estimated and it has one.
    pub bearing: Option<&'a BearingEstimate>,
}

/// What a scan found of a database.
#[derive(Clone, Debug)]
pub struct ObjectsInScan<'a> {
    /// The database objects read, in database order.
    pub found: Vec<FoundObject<'a>>,
    /// Objects in the database.
    pub in_database: usize,
    /// Tags read that the database does not have.
    pub not_in_database: usize,
}

/// Match the tags read in `log` with the database `db`; `bearings` (any
/// order, may be empty) gives each its bearing.
pub fn objects_in_scan<'a>(
    log: &ReadLog,
    db: &'a [ObjectEntry],
    bearings: &'a [BearingEstimate],
) -> ObjectsInScan<'a> {
    let mut counts: BTreeMap<String, usize> = BTreeMap::new();
    for r in &log.reads {
        *counts
            .entry(log.epcs[r.tag.0 as usize].to_string())
            .or_default() += 1;
    }
    let found = db
        .iter()
        .filter_map(|o| {
            let epc = o.epc.to_string();
            Some(FoundObject {
                entry: o,
                reads: *counts.get(&epc)?,
                bearing: bearings.iter().find(|b| b.epc.to_string() == epc),
            })
        })
        .collect();
    let in_db: HashSet<String> = db.iter().map(|o| o.epc.to_string()).collect();
    ObjectsInScan {
        found,
        in_database: db.len(),
        not_in_database: counts.keys().filter(|e| !in_db.contains(*e)).count(),
    }
}

impl ObjectsInScan<'_> {
    /// objects.json: the scan's name, per object its EPC, name, picture
    /// (`thumbnail(entry)`, e.g. its path), reads and bearing, and how many
    /// tags the database lacks.
    pub fn json(&self, scan: &str, thumbnail: impl Fn(&ObjectEntry) -> String) -> Value {
        let found: Vec<Value> = self
            .found
            .iter()
            .map(|f| {
                let b = f.bearing;
                json!({
                    "epc": f.entry.epc.to_string(),
                    "name": f.entry.name,
                    "thumbnail": thumbnail(f.entry),
                    "reads": f.reads,
                    "bearing_rad": b.and_then(|b| b.azimuth_rad),
                    "bearing_sigma_rad": b.and_then(|b| b.sigma_rad),
                    "bearing_note": b.and_then(|b| b.note.clone()),
                })
            })
            .collect();
        json!({"scan": scan, "objects": found, "tags_not_in_database": self.not_in_database})
    }

    /// objects.html: a card per object with its picture inlined (`pngs`,
    /// one PNG per found object, in order), name, EPC, reads and bearing;
    /// no external resources.
    pub fn html(&self, pngs: &[Vec<u8>]) -> String {
        let mut cards = String::new();
        for (f, png) in self.found.iter().zip(pngs) {
            let bearing = match (f.bearing.and_then(|b| b.azimuth_rad), f.bearing) {
                (Some(az), _) => format!("{:.1}&deg;", az.to_degrees()),
                (None, Some(b)) => escape_html(b.note.as_deref().unwrap_or("no bearing")),
                (None, None) => "-".into(),
            };
            cards.push_str(&format!(
                "<figure><img alt=\"{name}\" src=\"data:image/png;base64,{img}\"><figcaption><b>{name}</b><br><code>{epc}</code><br>{n} reads &middot; bearing {bearing}</figcaption></figure>\n",
                name = escape_html(&f.entry.name),
                img = tagtwin_twin::html::base64(png),
                epc = f.entry.epc,
                n = f.reads,
            ));
        }
        format!(
            "<!doctype html><html lang=\"en\"><head><meta charset=\"utf-8\"><title>tagged objects</title>\
<meta http-equiv=\"Content-Security-Policy\" content=\"default-src 'none'; img-src data:; style-src 'unsafe-inline'\">\
<style>body{{font-family:sans-serif;margin:1.5em;background:#f6f6f6}}figure{{display:inline-block;margin:.6em;padding:.6em;background:#fff;border-radius:6px;box-shadow:0 1px 3px #0003;text-align:center;width:210px}}img{{width:200px;height:200px;object-fit:contain}}code{{font-size:.75em}}</style></head>\
<body><h1>Tagged objects in the scan</h1><p>{} of {} database objects were read; {} other tags.</p>\n{cards}</body></html>\n",
            self.found.len(),
            self.in_database,
            self.not_in_database
        )
    }
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;
    use tagtwin_core::{Epc, Read, TagId};

    #[test]
    fn objects_read_are_found_in_database_order_and_the_rest_counted() {
        let epc = |s: &str| -> Epc { s.parse().unwrap() };
        let mut log = ReadLog::new();
        for (e, n) in [("3034bb", 2), ("3034aa", 1), ("3034cc", 3)] {
            for _ in 0..n {
                log.push(&epc(e), Read::new(0.0, TagId(0)));
            }
        }
        let entry = |e: &str, name: &str| ObjectEntry {
            epc: epc(e),
            name: name.into(),
            image: format!("{name}.png"),
        };
        let db = [
            entry("3034aa", "cup <1>"),
            entry("3034dd", "box"),
            entry("3034bb", "can"),
        ];
        let o = objects_in_scan(&log, &db, &[]);
        let found: Vec<(&str, usize)> = o
            .found
            .iter()
            .map(|f| (f.entry.name.as_str(), f.reads))
            .collect();
        assert_eq!(found, [("cup <1>", 1), ("can", 2)]);
        assert_eq!((o.in_database, o.not_in_database), (3, 1));
        let js = o.json("reads.csv", |e| format!("db/{}", e.image));
        assert_eq!(js["objects"][1]["thumbnail"], "db/can.png");
        assert_eq!(js["objects"][0]["bearing_rad"], Value::Null);
        assert_eq!(js["tags_not_in_database"], 1);
        let html = o.html(&[vec![1, 2, 3], vec![4]]);
        assert!(html.contains("<b>cup &lt;1&gt;</b>"), "{html}");
        assert!(html.contains("2 of 3 database objects were read; 1 other tags."));
        assert_eq!(html.matches("<figure>").count(), 2);
    }
}
