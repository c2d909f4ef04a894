#![allow(clippy::unwrap_used)]

use approx::assert_relative_eq;
use nalgebra::{Isometry3, Vector3};
use serde_json::Value;
use tagtwin_core::{Epc, PointCloud, TagEstimate, Trajectory, TruthTag, Zone};

use super::*;

fn epc(i: u32) -> Epc {
    format!("3034{i:08x}").parse().unwrap()
}

fn tag(i: u32, p: Option<[f64; 3]>, s: f64) -> TagEstimate {
    TagEstimate {
        epc: epc(i),
        position: p.map(Vector3::from),
        sigma: p.map(|_| Vector3::new(s, s, s)),
        n_reads: 10 + i as usize,
        method: "pf".into(),
        flags: Vec::new(),
    }
}

/// A 4 x 2 m floor sampled every 1 cm (80 000 points) plus a NaN point.
fn floor_cloud() -> PointCloud {
    let mut points = Vec::new();
    let mut colours = Vec::new();
    for i in 0..400 {
        for j in 0..200 {
            points.push([i as f32 * 0.01, j as f32 * 0.01, 0.0]);
            colours.push([(i % 256) as u8, 100, 200]);
        }
    }
    points.push([f32::NAN, 0.0, 0.0]);
    colours.push([0, 0, 0]);
    PointCloud {
        points,
        colours: Some(colours),
    }
}

fn zones() -> Vec<Zone> {
    vec![
        Zone {
            name: "shelf-a".into(),
            kind: "shelf".into(),
            center: Vector3::new(1.0, 1.0, 0.5),
            size: Vector3::new(1.0, 0.4, 1.0),
            yaw_rad: 0.0,
        },
        Zone {
            name: "shelf-b".into(),
            kind: "shelf".into(),
            center: Vector3::new(3.0, 1.0, 0.5),
            size: Vector3::new(1.0, 0.4, 1.0),
            yaw_rad: 0.0,
        },
    ]
}

fn sample() -> Twin {
    let cloud = floor_cloud();
    let tags = vec![
        tag(1, Some([1.1, 1.0, 0.5]), 0.05),
        tag(2, Some([2.9, 1.05, 0.6]), 0.1),
        tag(3, None, 0.0),
        tag(1, Some([0.0, 0.0, 0.0]), 0.0),
        tag(4, Some([40.0, 1.0, 0.5]), 0.1),
        tag(5, Some([2.0, 1.9, 0.2]), 0.02),
    ];
    let truth = vec![
        TruthTag::new(epc(1), Vector3::new(1.0, 1.0, 0.5)),
        TruthTag::new(epc(2), Vector3::new(3.0, 1.0, 0.5)),
    ];
    let traj = Trajectory::new(
        (0..101).map(f64::from).collect(),
        (0..101)
            .map(|i| Isometry3::translation(0.04 * f64::from(i), 0.2, 1.0))
            .collect(),
    )
    .unwrap();
    let z = zones();
    let input = TwinInput {
        title: "test <twin>",
        cloud: Some(&cloud),
        tags: &tags,
        trajectory: Some(&traj),
        truth: &truth,
        zones: &z,
    };
    let opts = TwinOptions {
        max_points: 20_000,
        trajectory_max_points: 30,
        ..TwinOptions::default()
    };
    Twin::build(&input, &opts).unwrap()
}

#[test]
fn build_keeps_the_valid_and_lists_the_skipped() {
    let t = sample();
    assert!(
        t.cloud.len() <= 20_000 && t.cloud.len() > 10_000,
        "{}",
        t.cloud.len()
    );
    assert_eq!(t.source_points, 80_000);
    assert!(t.voxel_m.is_some());
    let shown: Vec<&str> = t.tags.iter().map(|t| t.epc.as_str()).collect();
    assert_eq!(shown, ["303400000001", "303400000002", "303400000005"]);
    let reasons: Vec<String> = t
        .skipped
        .iter()
        .map(|s| format!("{}: {}", s.what, s.reason))
        .collect();
    assert_eq!(reasons.len(), 4, "{reasons:?}");
    assert!(
        reasons[0].starts_with("1 map points: non-finite"),
        "{reasons:?}"
    );
    assert!(
        reasons[1].starts_with("tag 303400000003: not localized"),
        "{reasons:?}"
    );
    assert!(reasons[2].contains("listed again"), "{reasons:?}");
    // 40 m is 36 m beyond the 4 m wide map.
    assert!(reasons[3].contains("outside the map: 36.0"), "{reasons:?}");
    // The inventory has every distinct tag row, in order, the skipped ones
    // marked as not in the twin.
    let inv: Vec<(String, bool)> = t
        .inventory
        .iter()
        .map(|i| (i.epc.to_string(), i.in_twin))
        .collect();
    assert_eq!(inv.len(), 5);
    assert_eq!(inv[2], ("303400000003".into(), false));
    assert_eq!(inv[3], ("303400000004".into(), false));
    // Zones: tag 1 inside shelf-a, tag 2 inside shelf-b, tag 5 0.7 m from
    // both: none.
    assert_eq!(t.inventory[0].zone.as_deref(), Some("shelf-a"));
    assert_eq!(t.inventory[1].zone.as_deref(), Some("shelf-b"));
    assert_eq!(t.inventory[4].zone, None);
    assert!(t.inventory[0].confidence.unwrap() > 0.9);
    // Trajectory decimated to at most 30 + the last pose, ending on it.
    assert!(t.trajectory.len() <= 31);
    assert_relative_eq!(t.trajectory.last().unwrap().x, 4.0, epsilon = 1e-12);
    // Bounds hold the map, tags and trajectory but not the skipped tag.
    assert!(t.bounds[1].x < 4.5 && t.bounds[1].z >= 1.0);
    // The summary says the same in words.
    let s = t.summary(std::path::Path::new("out"));
    let lines: Vec<&str> = s.lines().collect();
    assert!(
        lines[0].starts_with(&format!(
            "twin: {} of 80000 map points (voxel ",
            t.cloud.len()
        )) && lines[0]
            .ends_with("3 tags shown, 4 skipped items, 2 zones (2 of 5 tags filed under one)"),
        "{s}"
    );
    assert_eq!(lines.len(), 6, "{s}");
    assert!(
        lines[2].starts_with("  skipped tag 303400000003: not localized"),
        "{s}"
    );
    assert_eq!(lines[5], "open out/index.html in a browser (works offline)");
}

#[test]
fn bad_options_are_refused() {
    let input = TwinInput {
        title: "x",
        cloud: None,
        tags: &[],
        trajectory: None,
        truth: &[],
        zones: &[],
    };
    for o in [
        TwinOptions {
            max_points: 0,
            ..Default::default()
        },
        TwinOptions {
            voxel_m: Some(-1.0),
            ..Default::default()
        },
        TwinOptions {
            zone_margin_m: f64::NAN,
            ..Default::default()
        },
    ] {
        assert!(matches!(
            Twin::build(&input, &o),
            Err(TwinError::BadOption(_))
        ));
    }
    // Nothing at all still builds: an empty twin.
    let t = Twin::build(&input, &TwinOptions::default()).unwrap();
    assert!(t.tags.is_empty() && t.cloud.is_empty());
}

/// A GLB split into its JSON and BIN chunks, checking the container.
fn parse_glb(b: &[u8]) -> (Value, Vec<u8>) {
    let u = |o: usize| u32::from_le_bytes(b[o..o + 4].try_into().unwrap()) as usize;
    assert_eq!(&b[0..4], b"glTF");
    assert_eq!(u(4), 2);
    assert_eq!(u(8), b.len());
    let jl = u(12);
    assert_eq!(&b[16..20], b"JSON");
    assert_eq!(jl % 4, 0);
    let json: Value = serde_json::from_slice(&b[20..20 + jl]).unwrap();
    let bo = 20 + jl;
    let bl = u(bo);
    assert_eq!(&b[bo + 4..bo + 8], b"BIN\0");
    assert_eq!(bl % 4, 0);
    assert_eq!(bo + 8 + bl, b.len());
    (json, b[bo + 8..bo + 8 + bl].to_vec())
}

fn accessor_f32(json: &Value, bin: &[u8], a: usize) -> Vec<[f32; 3]> {
    let acc = &json["accessors"][a];
    let view = &json["bufferViews"][acc["bufferView"].as_u64().unwrap() as usize];
    let off = view["byteOffset"].as_u64().unwrap() as usize;
    let n = acc["count"].as_u64().unwrap() as usize;
    (0..n)
        .map(|i| {
            std::array::from_fn(|k| {
                let o = off + 12 * i + 4 * k;
                f32::from_le_bytes(bin[o..o + 4].try_into().unwrap())
            })
        })
        .collect()
}

#[test]
fn glb_round_trips_the_cloud_tags_and_lines() {
    let t = sample();
    let (json, bin) = parse_glb(&t.glb());
    assert_eq!(json["asset"]["version"], "2.0");
    assert!(json["buffers"][0]["byteLength"].as_u64().unwrap() as usize <= bin.len());
    for v in json["bufferViews"].as_array().unwrap() {
        assert_eq!(v["byteOffset"].as_u64().unwrap() % 4, 0);
    }
    let nodes = json["nodes"].as_array().unwrap();
    let node = |name: &str| nodes.iter().find(|n| n["name"] == name).unwrap();
    // The map: POSITION equals the downsampled cloud, colours RGBA8.
    let map = &json["meshes"][node("map")["mesh"].as_u64().unwrap() as usize]["primitives"][0];
    assert_eq!(map["mode"], 0);
    let pos = accessor_f32(
        &json,
        &bin,
        map["attributes"]["POSITION"].as_u64().unwrap() as usize,
    );
    assert_eq!(pos, t.cloud.points);
    let col = &json["accessors"][map["attributes"]["COLOR_0"].as_u64().unwrap() as usize];
    assert_eq!(
        (col["type"].as_str(), col["normalized"].as_bool()),
        (Some("VEC4"), Some(true))
    );
    // One node per shown tag, named by EPC, at its position, with extras.
    let n1 = node("303400000001");
    assert_eq!(n1["translation"], serde_json::json!([1.1, 1.0, 0.5]));
    assert_eq!(n1["extras"]["zone"], "shelf-a");
    assert_eq!(n1["extras"]["n_reads"], 11);
    let tags = node("tags")["children"].as_array().unwrap();
    assert_eq!(tags.len(), 3);
    // The sigma child scales the unit sphere to sigma (parent scale r).
    let sig = &nodes[n1["children"][0].as_u64().unwrap() as usize];
    let r = t.marker_radius_m;
    assert_relative_eq!(sig["scale"][0].as_f64().unwrap() * r, 0.05, epsilon = 1e-5);
    // Error lines: two tags with truth, two segments.
    let err = &json["meshes"][node("estimate-to-truth errors")["mesh"].as_u64().unwrap() as usize];
    let e = accessor_f32(
        &json,
        &bin,
        err["primitives"][0]["attributes"]["POSITION"]
            .as_u64()
            .unwrap() as usize,
    );
    assert_eq!(e.len(), 4);
    assert_eq!(e[1], [1.0, 1.0, 0.5]);
    // The root turns z-up into glTF's y-up.
    let root = &nodes[json["scenes"][0]["nodes"][0].as_u64().unwrap() as usize];
    assert_relative_eq!(
        root["rotation"][0].as_f64().unwrap(),
        -std::f64::consts::FRAC_1_SQRT_2
    );
}

#[test]
fn html_inlines_everything_and_the_data_parses() {
    let t = sample();
    let html = t.html();
    assert!(html.contains("<title>test &lt;twin&gt;</title>"));
    for ph in html::PLACEHOLDERS {
        assert!(!html.contains(ph), "{ph} left in the page");
    }
    let start = html
        .find("<script id=\"tagtwin-data\" type=\"application/json\">{")
        .unwrap();
    let body = &html[start..];
    let open = body.find('>').unwrap() + 1;
    let close = body.find("</script>").unwrap();
    let data: Value = serde_json::from_str(&body[open..close]).unwrap();
    assert_eq!(data["schema"], "tagtwin-twin/1");
    assert_eq!(data["title"], "test <twin>");
    assert_eq!(data["tags"].as_array().unwrap().len(), 3);
    assert_eq!(data["skipped"].as_array().unwrap().len(), 4);
    assert_relative_eq!(
        data["tags"][0]["error_m"].as_f64().unwrap(),
        0.1,
        epsilon = 1e-6
    );
    assert_eq!(
        data["cloud"]["count"].as_u64().unwrap() as usize,
        t.cloud.len()
    );
    let b64 = data["cloud"]["positions"].as_str().unwrap();
    assert_eq!(b64.len(), (t.cloud.len() * 12).div_ceil(3) * 4);
}
