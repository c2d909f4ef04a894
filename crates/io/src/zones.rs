//! Zones for the inventory: zones.csv (`name,kind,x,y,z,size_x,size_y,size_z,yaw_rad`)
//! or the fixtures of a `scene.json` written by `tagtwin simulate`.

use std::collections::HashMap;
use std::io::Write;
use std::path::Path;

use nalgebra::Vector3;
use serde::Deserialize;
use tagtwin_core::Zone;

use crate::atomic::write_atomic;
use crate::csvx::{Table, push_cell};
use crate::error::IoError;
use crate::input::{read_input, text};
use crate::ranges;

const SIZE_HINT: &str = "write the box's full extent along its own x, y, z in metres (>= 0)";

/// Read zones from a file: a `.json` path is read as a scene.json (its
/// `scene.zones` when there are any, else `scene.fixtures`, or a top-level
/// `fixtures`), anything else as zones.csv.
pub fn read_zones_file(path: impl AsRef<Path>) -> Result<Vec<Zone>, IoError> {
    let path = path.as_ref();
    let name = path.display().to_string();
    let bytes = read_input(path)?;
    let is_json = path
        .extension()
        .is_some_and(|e| e.eq_ignore_ascii_case("json"));
    if is_json {
        parse_scene_zones(&bytes, &name)
    } else {
        parse_zones(&bytes, &name)
    }
}

/// Parse zones.csv. `name`, `x,y,z` and `size_x,size_y,size_z` are
/// required; `kind` defaults to "" and `yaw_rad` to 0. Names must be unique
/// and sizes non-negative.
pub fn parse_zones(bytes: &[u8], name: &str) -> Result<Vec<Zone>, IoError> {
    let text = text(bytes, name)?;
    let mut t = Table::new(name, text)?;
    let c_name = t.require("name")?;
    let mut c = [0usize; 6];
    for (k, n) in ["x", "y", "z", "size_x", "size_y", "size_z"]
        .iter()
        .enumerate()
    {
        c[k] = t.require(n)?;
    }
    let (c_kind, c_yaw) = (t.find("kind"), t.find("yaw_rad"));
    let mut first: HashMap<String, usize> = HashMap::new();
    let mut out = Vec::new();
    while t.next_row()? {
        let zname = t.cell(c_name).to_string();
        if zname.is_empty() {
            return Err(t.bad(
                c_name,
                "the zone has no name",
                "give every zone a unique name",
            ));
        }
        if let Some(l) = first.get(&zname) {
            return Err(t.bad(
                c_name,
                format!("zone '{zname}' is listed twice (first on line {l})"),
                "keep one row per zone, or rename one of them",
            ));
        }
        first.insert(zname.clone(), t.row_line());
        let mut v = [0.0; 6];
        for k in 0..6 {
            v[k] = t.f64_req_in(c[k], &ranges::COORD_M)?;
        }
        for k in 3..6 {
            if v[k] < 0.0 {
                return Err(t.bad(c[k], format!("size {} m is negative", v[k]), SIZE_HINT));
            }
        }
        out.push(Zone {
            name: zname,
            kind: c_kind.map(|i| t.cell(i).to_string()).unwrap_or_default(),
            center: Vector3::new(v[0], v[1], v[2]),
            size: Vector3::new(v[3], v[4], v[5]),
            yaw_rad: t.f64_opt_in(c_yaw, &ranges::ANGLE_RAD)?.unwrap_or(0.0),
        });
    }
    Ok(out)
}

#[derive(Deserialize)]
struct SceneFile {
    scene: Option<FixtureList>,
    fixtures: Option<Vec<FixtureJson>>,
}

#[derive(Deserialize)]
struct FixtureList {
    fixtures: Vec<FixtureJson>,
    #[serde(default)]
    zones: Vec<FixtureJson>,
}

#[derive(Deserialize)]
struct FixtureJson {
    name: String,
    #[serde(default)]
    kind: String,
    center: [f64; 3],
    size: [f64; 3],
    #[serde(default)]
    yaw_rad: f64,
}

/// Parse the fixtures of a scene.json as zones.
pub fn parse_scene_zones(bytes: &[u8], name: &str) -> Result<Vec<Zone>, IoError> {
    let file: SceneFile = serde_json::from_str(text(bytes, name)?).map_err(|e| IoError::Bad {
        file: name.into(),
        line: e.line().max(1),
        col: e.column().max(1),
        column: None,
        message: format!("not a scene description: {e}"),
        hint: Some(
            "give the scene.json that `tagtwin simulate` writes, or a zones.csv (docs/FORMATS.md)"
                .into(),
        ),
    })?;
    // A scene's finer inventory zones (shelf levels) win over its fixtures.
    let from_scene = file.scene.map(|s| {
        if s.zones.is_empty() {
            s.fixtures
        } else {
            s.zones
        }
    });
    let Some(fixtures) = from_scene.or(file.fixtures) else {
        return Err(IoError::Bad {
            file: name.into(),
            line: 1,
            col: 1,
            column: Some("fixtures".into()),
            message: "the JSON has neither 'scene.fixtures' nor 'fixtures'".into(),
            hint: Some("give the scene.json that `tagtwin simulate` writes".into()),
        });
    };
    let mut seen: HashMap<String, usize> = HashMap::new();
    let mut out = Vec::with_capacity(fixtures.len());
    for (i, f) in fixtures.into_iter().enumerate() {
        let bad = |message: String, hint: &str| IoError::Bad {
            file: name.into(),
            line: 1,
            col: 1,
            column: Some(format!("fixtures[{i}]")),
            message,
            hint: Some(hint.into()),
        };
        if let Some(j) = seen.insert(f.name.clone(), i) {
            return Err(bad(
                format!("fixture '{}' is listed twice (also fixtures[{j}])", f.name),
                "give every fixture a unique name",
            ));
        }
        let values = f.center.iter().map(|v| (v, &ranges::COORD_M));
        let values = values.chain(f.size.iter().map(|v| (v, &ranges::LENGTH_M)));
        let values = values.chain(std::iter::once((&f.yaw_rad, &ranges::ANGLE_RAD)));
        if let Some((m, r)) = values
            .filter_map(|(v, r)| r.check(*v).err().map(|m| (m, r)))
            .next()
        {
            return Err(bad(format!("fixture '{}': {m}", f.name), r.hint));
        }
        if f.size.iter().any(|s| *s < 0.0) {
            return Err(bad(
                format!("fixture '{}' has a negative size {:?}", f.name, f.size),
                SIZE_HINT,
            ));
        }
        out.push(Zone {
            name: f.name,
            kind: f.kind,
            center: f.center.into(),
            size: f.size.into(),
            yaw_rad: f.yaw_rad,
        });
    }
    Ok(out)
}

/// Write zones.csv.
pub fn write_zones(mut w: impl Write, zones: &[Zone]) -> std::io::Result<()> {
    writeln!(w, "name,kind,x,y,z,size_x,size_y,size_z,yaw_rad")?;
    let mut line = String::new();
    for z in zones {
        line.clear();
        push_cell(&mut line, &z.name);
        line.push(',');
        push_cell(&mut line, &z.kind);
        let (c, s) = (z.center, z.size);
        writeln!(
            w,
            "{line},{},{},{},{},{},{},{}",
            c.x, c.y, c.z, s.x, s.y, s.z, z.yaw_rad
        )?;
    }
    w.flush()
}

/// Write a zones.csv file atomically.
pub fn write_zones_file(path: impl AsRef<Path>, zones: &[Zone]) -> Result<(), IoError> {
    write_atomic(path.as_ref(), |w| write_zones(w, zones))
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;

    fn zone(name: &str, yaw: f64) -> Zone {
        Zone {
            name: name.into(),
            kind: "shelf, metal".into(),
            center: Vector3::new(1.5, -2.0, 0.75),
            size: Vector3::new(1.2, 0.4, 1.5),
            yaw_rad: yaw,
        }
    }

    #[test]
    fn csv_round_trip() {
        let zones = vec![zone("a", 0.0), zone("b \"x\"", 0.3)];
        let mut buf = Vec::new();
        write_zones(&mut buf, &zones).unwrap();
        assert_eq!(parse_zones(&buf, "zones.csv").unwrap(), zones);
    }

    #[test]
    fn csv_errors_name_line_and_column() {
        let e = parse_zones(
            b"name,x,y,z,size_x,size_y,size_z\nr,0,0,0,1,-1,1\n",
            "z.csv",
        )
        .unwrap_err()
        .to_string();
        assert!(
            e.starts_with("z.csv:2:11 (column 'size_y'): size -1 m is negative"),
            "{e}"
        );
        let e = parse_zones(
            b"name,x,y,z,size_x,size_y,size_z\nr,0,0,0,1,1,1\nr,1,1,1,1,1,1\n",
            "z.csv",
        )
        .unwrap_err()
        .to_string();
        assert!(
            e.contains("z.csv:3:1") && e.contains("listed twice (first on line 2)"),
            "{e}"
        );
        let e = parse_zones(b"name,x,y,z,size_x,size_y\n", "z.csv")
            .unwrap_err()
            .to_string();
        assert!(e.contains("missing required column 'size_z'"), "{e}");
    }

    #[test]
    fn scene_json_fixtures_become_zones() {
        let json = br#"{"scenario":"x","scene":{"fixtures":[
            {"name":"rack","kind":"rack","center":[1,2,0.5],"size":[2,0.4,1],"yaw_rad":0.5}],
            "tags":[]}}"#;
        let z = parse_scene_zones(json, "scene.json").unwrap();
        assert_eq!(z.len(), 1);
        // Finer zones, when the scene has them, win.
        let with_zones = br#"{"scene":{"fixtures":[
            {"name":"rack","center":[0,0,1],"size":[1,1,2]}],
            "zones":[{"name":"rack/shelf-1","kind":"shelf","center":[0,0,0.5],"size":[1,1,1]},
                     {"name":"rack/shelf-2","kind":"shelf","center":[0,0,1.5],"size":[1,1,1]}]}}"#;
        let zz = parse_scene_zones(with_zones, "scene.json").unwrap();
        assert_eq!(zz.len(), 2);
        assert_eq!(zz[1].name, "rack/shelf-2");
        assert_eq!(z[0].name, "rack");
        assert_eq!(z[0].size, Vector3::new(2.0, 0.4, 1.0));
        assert_eq!(z[0].yaw_rad, 0.5);
        let e = parse_scene_zones(b"{\"scene\":{\"fixtures\":[{\"name\":1}]}}", "s.json")
            .unwrap_err()
            .to_string();
        assert!(e.starts_with("s.json:1:"), "{e}");
        let e = parse_scene_zones(b"{\"a\":1}", "s.json")
            .unwrap_err()
            .to_string();
        assert!(e.contains("neither 'scene.fixtures' nor 'fixtures'"), "{e}");
    }
}
