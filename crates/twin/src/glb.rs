//! `twin.glb`: the twin as one glTF 2.0 binary file (Khronos glTF 2.0
//! specification, "GLB File Format Specification"): a 12-byte header, a
//! JSON chunk and a BIN chunk, each padded to 4 bytes.
//!
//! Scene graph (glTF is y-up; the root node turns tagtwin's z-up `W` into
//! it with a -90 degree rotation about x, so every child keeps `W`
//! coordinates):
//! - `map`: the point cloud, POINTS with `COLOR_0` (RGBA8, normalised; RGB8
//!   would break the spec's 4-byte vertex alignment), unlit;
//! - `tags`: one node per tag, named by its EPC, with a small sphere
//!   coloured by uncertainty (8 bins of the viewer's colour scale) and a
//!   child `sigma` node: a unit sphere scaled to the one-sigma ellipsoid;
//!   each tag node's `extras` carry EPC, sigma, reads, method, zone,
//!   confidence (Blender shows them as custom properties);
//! - `trajectory`: LINE_STRIP; `errors`: LINES from estimate to truth;
//!   `zones`: the twelve edges of every zone box, LINES.

use nalgebra::Vector3;
use serde_json::{Value, json};

use crate::{Twin, colour};

const ARRAY_BUFFER: u32 = 34962;
const ELEMENT_ARRAY_BUFFER: u32 = 34963;
const FLOAT: u32 = 5126;
const UNSIGNED_BYTE: u32 = 5121;
const UNSIGNED_SHORT: u32 = 5123;
const MODE_POINTS: u32 = 0;
const MODE_LINES: u32 = 1;
const MODE_LINE_STRIP: u32 = 3;
const MODE_TRIANGLES: u32 = 4;

/// Number of colour bins of the tag markers.
pub const COLOUR_BINS: usize = 8;

#[derive(Default)]
struct Bin {
    data: Vec<u8>,
    views: Vec<Value>,
    accessors: Vec<Value>,
}

impl Bin {
    fn view(&mut self, bytes: &[u8], target: u32, stride: Option<usize>) -> usize {
        while !self.data.len().is_multiple_of(4) {
            self.data.push(0);
        }
        let mut v = json!({
            "buffer": 0,
            "byteOffset": self.data.len(),
            "byteLength": bytes.len(),
            "target": target,
        });
        if let Some(s) = stride {
            v["byteStride"] = json!(s);
        }
        self.data.extend_from_slice(bytes);
        self.views.push(v);
        self.views.len() - 1
    }

    fn accessor(&mut self, a: Value) -> usize {
        self.accessors.push(a);
        self.accessors.len() - 1
    }

    /// A VEC3 float accessor with the min/max that POSITION requires.
    fn positions(&mut self, pts: &[[f32; 3]]) -> usize {
        let mut bytes = Vec::with_capacity(pts.len() * 12);
        let (mut lo, mut hi) = ([f32::INFINITY; 3], [f32::NEG_INFINITY; 3]);
        for p in pts {
            for i in 0..3 {
                bytes.extend_from_slice(&p[i].to_le_bytes());
                lo[i] = lo[i].min(p[i]);
                hi[i] = hi[i].max(p[i]);
            }
        }
        let view = self.view(&bytes, ARRAY_BUFFER, None);
        self.accessor(json!({
            "bufferView": view, "componentType": FLOAT, "count": pts.len(),
            "type": "VEC3", "min": lo, "max": hi,
        }))
    }

    fn vec3(&mut self, v: &[[f32; 3]]) -> usize {
        let mut bytes = Vec::with_capacity(v.len() * 12);
        for p in v {
            for c in p {
                bytes.extend_from_slice(&c.to_le_bytes());
            }
        }
        let view = self.view(&bytes, ARRAY_BUFFER, None);
        self.accessor(json!({
            "bufferView": view, "componentType": FLOAT, "count": v.len(), "type": "VEC3",
        }))
    }

    fn colours(&mut self, c: &[[u8; 3]]) -> usize {
        let mut bytes = Vec::with_capacity(c.len() * 4);
        for p in c {
            bytes.extend_from_slice(&[p[0], p[1], p[2], 255]);
        }
        let view = self.view(&bytes, ARRAY_BUFFER, Some(4));
        self.accessor(json!({
            "bufferView": view, "componentType": UNSIGNED_BYTE, "normalized": true,
            "count": c.len(), "type": "VEC4",
        }))
    }

    fn indices(&mut self, idx: &[u16]) -> usize {
        let bytes: Vec<u8> = idx.iter().flat_map(|i| i.to_le_bytes()).collect();
        let view = self.view(&bytes, ELEMENT_ARRAY_BUFFER, None);
        self.accessor(json!({
            "bufferView": view, "componentType": UNSIGNED_SHORT, "count": idx.len(),
            "type": "SCALAR",
        }))
    }
}

/// A unit icosphere: the icosahedron with each face split `levels` times,
/// vertices pushed onto the sphere. Returns positions (= normals) and
/// triangle indices.
pub fn icosphere(levels: u32) -> (Vec<[f32; 3]>, Vec<u16>) {
    let t = (1.0 + 5f64.sqrt()) / 2.0;
    let mut v: Vec<Vector3<f64>> = [
        (-1.0, t, 0.0),
        (1.0, t, 0.0),
        (-1.0, -t, 0.0),
        (1.0, -t, 0.0),
        (0.0, -1.0, t),
        (0.0, 1.0, t),
        (0.0, -1.0, -t),
        (0.0, 1.0, -t),
        (t, 0.0, -1.0),
        (t, 0.0, 1.0),
        (-t, 0.0, -1.0),
        (-t, 0.0, 1.0),
    ]
    .iter()
    .map(|&(x, y, z)| Vector3::new(x, y, z).normalize())
    .collect();
    let mut f: Vec<[usize; 3]> = vec![
        [0, 11, 5],
        [0, 5, 1],
        [0, 1, 7],
        [0, 7, 10],
        [0, 10, 11],
        [1, 5, 9],
        [5, 11, 4],
        [11, 10, 2],
        [10, 7, 6],
        [7, 1, 8],
        [3, 9, 4],
        [3, 4, 2],
        [3, 2, 6],
        [3, 6, 8],
        [3, 8, 9],
        [4, 9, 5],
        [2, 4, 11],
        [6, 2, 10],
        [8, 6, 7],
        [9, 8, 1],
    ];
    for _ in 0..levels {
        let mut mid = std::collections::HashMap::new();
        let mut split = |a: usize, b: usize, v: &mut Vec<Vector3<f64>>| -> usize {
            *mid.entry((a.min(b), a.max(b))).or_insert_with(|| {
                v.push(((v[a] + v[b]) * 0.5).normalize());
                v.len() - 1
            })
        };
        let mut next = Vec::with_capacity(f.len() * 4);
        for [a, b, c] in f {
            let ab = split(a, b, &mut v);
            let bc = split(b, c, &mut v);
            let ca = split(c, a, &mut v);
            next.extend([[a, ab, ca], [b, bc, ab], [c, ca, bc], [ab, bc, ca]]);
        }
        f = next;
    }
    let pos = v
        .iter()
        .map(|p| [p.x as f32, p.y as f32, p.z as f32])
        .collect();
    // At most 642 vertices for the levels used here: u16 indices suffice.
    let idx = f.iter().flatten().map(|&i| i as u16).collect();
    (pos, idx)
}

fn f32x3(v: &Vector3<f64>) -> [f32; 3] {
    [v.x as f32, v.y as f32, v.z as f32]
}

fn material(name: &str, rgba: [f64; 4], unlit: bool, blend: bool) -> Value {
    let mut m = json!({
        "name": name,
        "pbrMetallicRoughness": {"baseColorFactor": rgba, "metallicFactor": 0.0, "roughnessFactor": 0.7},
    });
    if unlit {
        m["extensions"] = json!({"KHR_materials_unlit": {}});
    }
    if blend {
        m["alphaMode"] = json!("BLEND");
        m["doubleSided"] = json!(true);
    }
    m
}

fn round(x: f64) -> f64 {
    (x * 1e6).round() / 1e6
}

/// The GLB bytes of a twin.
pub fn write_glb(twin: &Twin) -> Vec<u8> {
    let mut bin = Bin::default();
    let mut meshes: Vec<Value> = Vec::new();
    let mut nodes: Vec<Value> = vec![json!({
        "name": "tagtwin world W (z up)",
        "rotation": [-std::f64::consts::FRAC_1_SQRT_2, 0.0, 0.0, std::f64::consts::FRAC_1_SQRT_2],
        "children": [],
    })];
    let mut materials = vec![
        material("map", [1.0, 1.0, 1.0, 1.0], true, false),
        material("trajectory", [1.0, 0.55, 0.0, 1.0], true, false),
        material("error", [0.9, 0.1, 0.1, 1.0], true, false),
        material("zone", [0.35, 0.55, 0.85, 1.0], true, false),
        material("sigma", [0.3, 0.6, 1.0, 0.22], false, true),
    ];
    let top = |nodes: &mut Vec<Value>, n: Value| {
        nodes.push(n);
        let k = nodes.len() - 1;
        if let Some(c) = nodes[0]["children"].as_array_mut() {
            c.push(json!(k));
        }
        k
    };
    let line_mesh = |bin: &mut Bin,
                     meshes: &mut Vec<Value>,
                     name: &str,
                     pts: &[[f32; 3]],
                     mode: u32,
                     mat| {
        let a = bin.positions(pts);
        meshes.push(json!({"name": name, "primitives": [{"attributes": {"POSITION": a}, "mode": mode, "material": mat}]}));
        meshes.len() - 1
    };

    if !twin.cloud.is_empty() {
        let a = bin.positions(&twin.cloud.points);
        let mut attrs = json!({"POSITION": a});
        if let Some(c) = &twin.cloud.colours {
            attrs["COLOR_0"] = json!(bin.colours(c));
        }
        meshes.push(json!({"name": "map", "primitives": [{"attributes": attrs, "mode": MODE_POINTS, "material": 0}]}));
        top(&mut nodes, json!({"name": "map", "mesh": meshes.len() - 1}));
    }
    if twin.trajectory.len() >= 2 {
        let pts: Vec<[f32; 3]> = twin.trajectory.iter().map(f32x3).collect();
        let m = line_mesh(
            &mut bin,
            &mut meshes,
            "trajectory",
            &pts,
            MODE_LINE_STRIP,
            1,
        );
        top(&mut nodes, json!({"name": "trajectory", "mesh": m}));
    }
    let errors: Vec<[f32; 3]> = twin
        .tags
        .iter()
        .filter_map(|t| t.truth.map(|g| [f32x3(&t.position), f32x3(&g)]))
        .flatten()
        .collect();
    if !errors.is_empty() {
        let m = line_mesh(&mut bin, &mut meshes, "errors", &errors, MODE_LINES, 2);
        top(
            &mut nodes,
            json!({"name": "estimate-to-truth errors", "mesh": m}),
        );
    }
    if !twin.zones.is_empty() {
        let edges = [
            (0, 1),
            (1, 2),
            (2, 3),
            (3, 0),
            (4, 5),
            (5, 6),
            (6, 7),
            (7, 4),
            (0, 4),
            (1, 5),
            (2, 6),
            (3, 7),
        ];
        let mut pts = Vec::with_capacity(twin.zones.len() * 24);
        for z in &twin.zones {
            let c = z.corners();
            for (a, b) in edges {
                pts.push(f32x3(&c[a]));
                pts.push(f32x3(&c[b]));
            }
        }
        let m = line_mesh(&mut bin, &mut meshes, "zones", &pts, MODE_LINES, 3);
        let names: Vec<&str> = twin.zones.iter().map(|z| z.name.as_str()).collect();
        top(
            &mut nodes,
            json!({"name": "zones", "mesh": m, "extras": {"zones": names}}),
        );
    }
    if !twin.tags.is_empty() {
        let (sphere, idx) = icosphere(1);
        let pos = bin.positions(&sphere);
        let nrm = bin.vec3(&sphere);
        let ind = bin.indices(&idx);
        let prim = |mat: usize| json!({"attributes": {"POSITION": pos, "NORMAL": nrm}, "indices": ind, "mode": MODE_TRIANGLES, "material": mat});
        let first_bin_mesh = meshes.len();
        for k in 0..COLOUR_BINS {
            let c = colour::uncertainty((k as f64 + 0.5) / COLOUR_BINS as f64);
            materials.push(material(
                &format!("uncertainty-{k}"),
                [c[0], c[1], c[2], 1.0],
                false,
                false,
            ));
            meshes.push(
                json!({"name": format!("tag-{k}"), "primitives": [prim(materials.len() - 1)]}),
            );
        }
        meshes.push(json!({"name": "sigma", "primitives": [prim(4)]}));
        let sigma_mesh = meshes.len() - 1;
        let group = top(&mut nodes, json!({"name": "tags", "children": []}));
        let r = twin.marker_radius_m;
        let scale = twin.sigma_scale_m;
        for t in &twin.tags {
            let s = t.sigma.norm();
            let k = ((s / scale * COLOUR_BINS as f64) as usize).min(COLOUR_BINS - 1);
            let mut children = Vec::new();
            if t.sigma.iter().all(|v| *v > 0.0) {
                nodes.push(json!({
                    "name": "sigma",
                    "mesh": sigma_mesh,
                    "scale": [round(t.sigma.x / r), round(t.sigma.y / r), round(t.sigma.z / r)],
                }));
                children.push(nodes.len() - 1);
            }
            let zone = t.zone.map(|z| twin.zones[z].name.as_str());
            let mut node = json!({
                "name": t.epc,
                "mesh": first_bin_mesh + k,
                "translation": [round(t.position.x), round(t.position.y), round(t.position.z)],
                "scale": [r, r, r],
                "extras": {
                    "epc": t.epc, "sigma_m": [round(t.sigma.x), round(t.sigma.y), round(t.sigma.z)],
                    "n_reads": t.n_reads, "method": t.method, "zone": zone,
                    "confidence": t.confidence.map(round),
                },
            });
            if !children.is_empty() {
                node["children"] = json!(children);
            }
            nodes.push(node);
            let k = nodes.len() - 1;
            if let Some(c) = nodes[group]["children"].as_array_mut() {
                c.push(json!(k));
            }
        }
    }

    let doc = json!({
        "asset": {"version": "2.0", "generator": format!("tagtwin {}", env!("CARGO_PKG_VERSION"))},
        "extensionsUsed": ["KHR_materials_unlit"],
        "scene": 0,
        "scenes": [{"name": twin.title, "nodes": [0]}],
        "nodes": nodes,
        "meshes": meshes,
        "materials": materials,
        "accessors": bin.accessors,
        "bufferViews": bin.views,
        "buffers": [{"byteLength": bin.data.len()}],
    });
    // Serialising a Value built here cannot fail.
    let mut json = serde_json::to_vec(&doc).unwrap_or_default();
    while !json.len().is_multiple_of(4) {
        json.push(b' ');
    }
    let mut data = bin.data;
    while !data.len().is_multiple_of(4) {
        data.push(0);
    }
    let total = 12 + 8 + json.len() + 8 + data.len();
    let mut out = Vec::with_capacity(total);
    out.extend_from_slice(b"glTF");
    out.extend_from_slice(&2u32.to_le_bytes());
    out.extend_from_slice(&(total as u32).to_le_bytes());
    out.extend_from_slice(&(json.len() as u32).to_le_bytes());
    out.extend_from_slice(b"JSON");
    out.extend_from_slice(&json);
    out.extend_from_slice(&(data.len() as u32).to_le_bytes());
    out.extend_from_slice(b"BIN\0");
    out.extend_from_slice(&data);
    out
}
