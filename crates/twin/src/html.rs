//! `index.html`: one self-contained file that opens from disk with no
//! network. The viewer (assets/viewer.js, viewer.css), three.js r160 and
//! its OrbitControls (assets/vendor/three, MIT, licence beside them) are
//! compiled into the binary and inlined, and the twin itself is inlined as
//! JSON (schema `tagtwin-twin/1`, below) in a
//! `<script type="application/json">` element.
//!
//! The data: `bounds`, `cloud` (`positions`: base64 of little-endian f32
//! xyz, `colors`: base64 of u8 rgb or null, `voxel_m`, `source_points`),
//! `trajectory.positions`, `tags` (epc, position, sigma, n_reads, method,
//! zone, confidence, truth, error_m, note), `zones` (name, kind, center,
//! size, yaw_rad), `skipped` (what, reason), `color_scale` (the stops of
//! [`crate::colour`] and the sigma at its loose end).

use serde_json::{Value, json};
use tagtwin_core::text::escape_html;

use crate::{Twin, colour};

const TEMPLATE: &str = include_str!("../assets/template.html");
const STYLE: &str = include_str!("../assets/viewer.css");
const THREE: &str = include_str!("../assets/vendor/three/three.min.js");
const CONTROLS: &str = include_str!("../assets/vendor/three/OrbitControls.js");
const VIEWER: &str = include_str!("../assets/viewer.js");

/// The placeholders of template.html, each present exactly once.
pub const PLACEHOLDERS: [&str; 6] = [
    "@TAGTWIN_TITLE@",
    "/*@TAGTWIN_STYLE@*/",
    "/*@TAGTWIN_THREE@*/",
    "/*@TAGTWIN_CONTROLS@*/",
    "/*@TAGTWIN_VIEWER@*/",
    "@TAGTWIN_DATA@",
];

/// Standard base64 (RFC 4648, with padding).
pub fn base64(bytes: &[u8]) -> String {
    const A: &[u8; 64] = b"ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789+/";
    let mut out = String::with_capacity(bytes.len().div_ceil(3) * 4);
    for c in bytes.chunks(3) {
        let b = [c[0], *c.get(1).unwrap_or(&0), *c.get(2).unwrap_or(&0)];
        let n = (u32::from(b[0]) << 16) | (u32::from(b[1]) << 8) | u32::from(b[2]);
        for k in 0..4 {
            if k <= c.len() {
                out.push(A[((n >> (18 - 6 * k)) & 63) as usize] as char);
            } else {
                out.push('=');
            }
        }
    }
    out
}

fn r6(x: f64) -> f64 {
    (x * 1e6).round() / 1e6
}

fn v3(v: &nalgebra::Vector3<f64>) -> [f64; 3] {
    [r6(v.x), r6(v.y), r6(v.z)]
}

/// The twin as the viewer's JSON.
pub fn viewer_data(twin: &Twin) -> Value {
    let cloud = (!twin.cloud.is_empty()).then(|| {
        let pos: Vec<u8> = twin
            .cloud
            .points
            .iter()
            .flat_map(|p| p.iter().flat_map(|v| v.to_le_bytes()))
            .collect();
        let colours = twin
            .cloud
            .colours
            .as_ref()
            .map(|c| base64(&c.iter().flatten().copied().collect::<Vec<u8>>()));
        json!({
            "count": twin.cloud.len(),
            "positions": base64(&pos),
            "colors": colours,
            "voxel_m": twin.voxel_m,
            "source_points": twin.source_points,
        })
    });
    let tags: Vec<Value> = twin
        .tags
        .iter()
        .map(|t| {
            json!({
                "epc": t.epc,
                "position": v3(&t.position),
                "sigma": v3(&t.sigma),
                "n_reads": t.n_reads,
                "method": t.method,
                "zone": t.zone.map(|z| twin.zones[z].name.as_str()),
                "confidence": t.confidence.map(r6),
                "truth": t.truth.as_ref().map(v3),
                "error_m": t.truth.map(|g| r6((g - t.position).norm())),
                "note": t.note,
            })
        })
        .collect();
    let zones: Vec<Value> = twin
        .zones
        .iter()
        .map(|z| {
            json!({"name": z.name, "kind": z.kind, "center": v3(&z.center),
                   "size": v3(&z.size), "yaw_rad": z.yaw_rad})
        })
        .collect();
    json!({
        "schema": "tagtwin-twin/1",
        "title": twin.title,
        "generator": format!("tagtwin {}", env!("CARGO_PKG_VERSION")),
        "bounds": {"min": v3(&twin.bounds[0]), "max": v3(&twin.bounds[1])},
        "cloud": cloud,
        "trajectory": (twin.trajectory.len() >= 2).then(|| json!({
            "positions": twin.trajectory.iter().map(v3).collect::<Vec<_>>(),
        })),
        "tags": tags,
        "zones": zones,
        "skipped": twin.skipped,
        "marker_radius_m": twin.marker_radius_m,
        "color_scale": {"stops": colour::stops(), "sigma_max_m": twin.sigma_scale_m},
    })
}

/// Put each placeholder's content in its place. Every placeholder must
/// occur exactly once in `template` (checked by the tests on the compiled-in
/// template); contents are never searched, so they may hold anything.
fn fill(template: &str, parts: &[(&str, &str)]) -> String {
    let mut at: Vec<(usize, &str, &str)> = parts
        .iter()
        .filter_map(|(ph, content)| template.find(ph).map(|i| (i, *ph, *content)))
        .collect();
    at.sort_by_key(|a| a.0);
    let mut out =
        String::with_capacity(template.len() + parts.iter().map(|p| p.1.len()).sum::<usize>());
    let mut pos = 0;
    for (i, ph, content) in at {
        out.push_str(&template[pos..i]);
        out.push_str(content);
        pos = i + ph.len();
    }
    out.push_str(&template[pos..]);
    out
}

/// The whole page.
pub fn write_html(twin: &Twin) -> String {
    // `<` only occurs inside JSON strings, where \u003c means the same and
    // cannot close the script element.
    let data = viewer_data(twin).to_string().replace('<', "\\u003c");
    let title = escape_html(&twin.title);
    fill(
        TEMPLATE,
        &[
            (PLACEHOLDERS[0], &title),
            (PLACEHOLDERS[1], STYLE),
            (PLACEHOLDERS[2], THREE),
            (PLACEHOLDERS[3], CONTROLS),
            (PLACEHOLDERS[4], VIEWER),
            (PLACEHOLDERS[5], &data),
        ],
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn base64_matches_rfc4648_vectors() {
        for (i, o) in [
            ("", ""),
            ("f", "Zg=="),
            ("fo", "Zm8="),
            ("foo", "Zm9v"),
            ("foob", "Zm9vYg=="),
            ("fooba", "Zm9vYmE="),
            ("foobar", "Zm9vYmFy"),
        ] {
            assert_eq!(base64(i.as_bytes()), o);
        }
    }

    #[test]
    fn template_has_each_placeholder_once() {
        for ph in PLACEHOLDERS {
            assert_eq!(TEMPLATE.matches(ph).count(), 1, "{ph}");
        }
    }

    #[test]
    fn fill_never_searches_inserted_content() {
        let out = fill("a[X]b[Y]c", &[("[Y]", "[X]"), ("[X]", "</script>")]);
        assert_eq!(out, "a</script>b[X]c");
    }
}
