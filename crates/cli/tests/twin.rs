//! `tagtwin twin` end to end: a simulated rack localized and turned into a
//! twin, and every bad input of issue 7 (PLY with unknown properties or
//! truncated, tags outside the map, empty tags.csv, unlocalized rows).

#![allow(clippy::unwrap_used)]

mod common;

use std::fs;
use std::path::Path;

use common::*;
use serde_json::Value;

fn s(p: &Path) -> &str {
    p.to_str().unwrap()
}

/// The JSON inlined in an index.html.
pub fn page_data(html: &str) -> Value {
    let start = html
        .find("<script id=\"tagtwin-data\" type=\"application/json\">{")
        .expect("the page has its data element");
    let body = &html[start..];
    let open = body.find('>').unwrap() + 1;
    let close = body.find("</script>").unwrap();
    serde_json::from_str(&body[open..close]).unwrap()
}

/// A 3 x 3 m floor, 31 x 31 points, ASCII PLY with an extra property.
fn floor_ply(extra: bool) -> String {
    let n = 31 * 31;
    let mut s = format!(
        "ply\nformat ascii 1.0\nelement vertex {n}\nproperty float x\nproperty float y\nproperty float z\n{}property uchar red\nproperty uchar green\nproperty uchar blue\nend_header\n",
        if extra {
            "property float intensity\n"
        } else {
            ""
        }
    );
    for i in 0..31 {
        for j in 0..31 {
            let (x, y) = (f64::from(i) * 0.1, f64::from(j) * 0.1);
            if extra {
                s.push_str(&format!("{x} {y} 0 0.5 90 90 90\n"));
            } else {
                s.push_str(&format!("{x} {y} 0 90 90 90\n"));
            }
        }
    }
    s
}

const TAGS: &str = "epc,x,y,z,sigma_x,sigma_y,sigma_z,n_reads,method,note\n\
    3034000000000000000000a1,1.0,1.0,0.5,0.1,0.1,0.1,20,pf,\n\
    3034000000000000000000a2,2.0,1.5,0.8,0.2,0.2,0.1,12,pf,\n\
    3034000000000000000000a3,,,,,,,1,pf,only one read\n\
    3034000000000000000000a4,50.0,1.0,0.5,0.1,0.1,0.1,9,pf,\n";

const ZONES: &str = "name,kind,x,y,z,size_x,size_y,size_z\nshelf-1,shelf,1.0,1.0,0.5,1.0,0.5,1.0\n";

#[test]
fn twin_lists_skipped_tags_and_unused_ply_properties() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let cloud = write(d, "map.ply", floor_ply(true));
    let tags = write(d, "tags.csv", TAGS);
    let zones = write(d, "zones.csv", ZONES);
    let out = d.join("twin");
    let r = ok([
        "twin",
        "--cloud",
        s(&cloud),
        "--tags",
        s(&tags),
        "--zones",
        s(&zones),
        "--out",
        s(&out),
    ]);
    r.stderr_has(&["note: the map's vertex property 'intensity' is not used"]);
    r.stdout_has(&[
        "961 map points, 2 tags shown, 2 skipped items, 1 zones (1 of 4 tags filed under one)",
        "skipped tag 3034000000000000000000a3: not localized: only one read",
        "skipped tag 3034000000000000000000a4: outside the map: 47.00 m beyond its bounds",
        "index.html in a browser",
    ]);
    assert_eq!(
        entries(&out),
        ["index.html", "inventory.csv", "inventory.json", "twin.glb"]
    );
    assert_no_tmp(&out);
    // Every tag row is in the inventory; the first is on shelf-1.
    assert_eq!(data_lines(&out.join("inventory.csv")), 4);
    let inv: Value =
        serde_json::from_slice(&fs::read(out.join("inventory.json")).unwrap()).unwrap();
    assert_eq!(inv["items"][0]["zone"], "shelf-1");
    assert!(inv["items"][0]["confidence"].as_f64().unwrap() > 0.9);
    assert_eq!(inv["items"][3]["in_twin"], false);
    assert_eq!(inv["zones"]["shelf-1"], 1);
    assert_eq!(inv["unzoned"], 3);
    // The page holds the two shown tags and lists the two skipped.
    let data = page_data(&fs::read_to_string(out.join("index.html")).unwrap());
    assert_eq!(data["tags"].as_array().unwrap().len(), 2);
    assert_eq!(data["skipped"].as_array().unwrap().len(), 2);
    assert_eq!(data["cloud"]["count"], 961);
    let glb = fs::read(out.join("twin.glb")).unwrap();
    assert_eq!(&glb[0..4], b"glTF");
    assert_eq!(
        u32::from_le_bytes(glb[8..12].try_into().unwrap()) as usize,
        glb.len()
    );
}

#[test]
fn truncated_binary_ply_is_an_error_and_the_old_twin_stays() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let tags = write(d, "tags.csv", TAGS);
    let out = d.join("twin");
    let good = write(d, "good.ply", floor_ply(false));
    ok([
        "twin",
        "--cloud",
        s(&good),
        "--tags",
        s(&tags),
        "--out",
        s(&out),
    ]);
    let before = fs::read(out.join("index.html")).unwrap();
    let mut bin = b"ply\nformat binary_little_endian 1.0\nelement vertex 3\nproperty float x\nproperty float y\nproperty float z\nend_header\n".to_vec();
    bin.extend_from_slice(&[0u8; 12 * 2 + 5]);
    let bad = write(d, "cut.ply", bin);
    let r = fails([
        "twin",
        "--cloud",
        s(&bad),
        "--tags",
        s(&tags),
        "--out",
        s(&out),
    ]);
    r.stderr_has(&["cut.ply", "vertex 2"]);
    assert_eq!(fs::read(out.join("index.html")).unwrap(), before);
    assert_no_tmp(&out);
}

#[test]
fn empty_and_header_only_tags() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let cloud = write(d, "map.ply", floor_ply(false));
    let empty = write(d, "empty.csv", "");
    let out = d.join("twin");
    fails([
        "twin",
        "--cloud",
        s(&cloud),
        "--tags",
        s(&empty),
        "--out",
        s(&out),
    ])
    .stderr_has(&["empty.csv: the file is empty"]);
    let header = write(d, "header.csv", "epc,x,y,z\n");
    ok([
        "twin",
        "--cloud",
        s(&cloud),
        "--tags",
        s(&header),
        "--out",
        s(&out),
    ])
    .stderr_has(&["note: the tags file has no rows; the twin shows the map only"])
    .stdout_has(&["0 tags shown"]);
    let data = page_data(&fs::read_to_string(out.join("index.html")).unwrap());
    assert_eq!(data["tags"].as_array().unwrap().len(), 0);
}

#[test]
fn missing_inputs_say_what_to_give() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    fails(["twin", "--dataset", s(d), "--out", s(&d.join("t"))])
        .stderr_has(&["no tags: give --tags", "run `tagtwin localize` into"]);
    let tags = write(d, "tags.csv", TAGS);
    fails([
        "twin",
        "--tags",
        s(&tags),
        "--cloud",
        s(&d.join("nope.ply")),
        "--out",
        s(&d.join("t")),
    ])
    .stderr_has(&["nope.ply: no such file"]);
    let bad_zone = write(
        d,
        "z.csv",
        "name,x,y,z,size_x,size_y,size_z\nz,0,0,0,1,1,abc\n",
    );
    fails([
        "twin",
        "--tags",
        s(&tags),
        "--zones",
        s(&bad_zone),
        "--out",
        s(&d.join("t")),
    ])
    .stderr_has(&["z.csv:2:13 (column 'size_z'): 'abc' is not a number"]);
    fails([
        "twin",
        "--tags",
        s(&tags),
        "--max-points",
        "0",
        "--out",
        s(&d.join("t")),
    ])
    .stderr_has(&["max_points must be at least 1"]);
}

#[test]
fn map_from_world_moves_tags_into_the_map_frame() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let tags = write(d, "tags.csv", TAGS);
    // W sits 1 m along the map's x, turned a quarter about z.
    let t = write(
        d,
        "t.toml",
        "translation = [1, 0, 0]\nx_axis = [0, 1, 0]\ny_axis = [-1, 0, 0]\nz_axis = [0, 0, 1]\n",
    );
    let out = d.join("twin");
    ok([
        "twin",
        "--tags",
        s(&tags),
        "--map-from-world",
        s(&t),
        "--out",
        s(&out),
    ]);
    let data = page_data(&fs::read_to_string(out.join("index.html")).unwrap());
    // (1, 1, 0.5) in W -> (1 - 1, 1, 0.5) in the map; sigma (0.2, 0.2, 0.1)
    // of the second tag stays, swapped x/y.
    assert_eq!(
        data["tags"][0]["position"],
        serde_json::json!([0.0, 1.0, 0.5])
    );
    assert_eq!(
        data["tags"][1]["position"],
        serde_json::json!([-0.5, 2.0, 0.8])
    );
    assert_eq!(data["tags"][1]["sigma"], serde_json::json!([0.2, 0.2, 0.1]));
}

#[test]
fn true_positions_are_filed_on_their_true_shelf() {
    // Noise-free: the simulated tags at their true positions (sigma 2 cm)
    // must all land in the shelf level they sit on (retail-rack's scene.json
    // has the five levels as zones).
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path().join("rack");
    ok(["simulate", "retail-rack", "--out", s(&d), "--seed", "5"]);
    let truth = tagtwin_io::read_truth_file(d.join("truth.csv")).unwrap();
    let mut csv = String::from("epc,x,y,z,sigma_x,sigma_y,sigma_z,n_reads,method\n");
    for t in &truth {
        let p = t.position;
        csv.push_str(&format!(
            "{},{},{},{},0.02,0.02,0.02,1,truth\n",
            t.epc, p.x, p.y, p.z
        ));
    }
    write(&d, "tags.csv", csv);
    let out = d.join("twin");
    ok(["twin", "--dataset", s(&d), "--out", s(&out)]).stdout_has(&["5 zones (40 of 40 tags"]);
    let scene: Value = serde_json::from_slice(&fs::read(d.join("scene.json")).unwrap()).unwrap();
    let inv: Value =
        serde_json::from_slice(&fs::read(out.join("inventory.json")).unwrap()).unwrap();
    let items = inv["items"].as_array().unwrap();
    assert_eq!(items.len(), 40);
    for t in scene["scene"]["tags"].as_array().unwrap() {
        let it = items.iter().find(|i| i["epc"] == t["epc"]).unwrap();
        assert_eq!(it["zone"], t["fixture"], "{it}");
        assert!(it["confidence"].as_f64().unwrap() > 0.9, "{it}");
    }
}
